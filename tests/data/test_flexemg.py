"""flexemg loader: real recordings (when ../shared/data is present) and malformed files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io as sio

from shared_control.data._flexemg import (
    FLEXEMG_LABELS,
    envelope,
    flexemg_windows,
    load_flexemg,
    load_prefilter,
)
from shared_control.errors import DataFormatError

FLEX = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "flexemg"


def _need(folder: str) -> Path:
    path = FLEX / folder
    if not path.is_dir():
        pytest.skip(f"flexemg recordings not found at {path}")
    return path


def _fake_trial(path: Path, seq=(3, 4, 2, 1), n=28000, **override):
    rng = np.random.default_rng(0)
    raw = (10000 + 50 * rng.standard_normal((n, 96))).astype(np.uint16)
    raw[:, 64:] = 0
    p = {"lsbmV": 0.0030517578125, "labelnames": np.array(["Fist", "Raise", "Lower", "Open"],
                                                          dtype=object),
         "numlabels": 4, "sequence": np.array(seq, dtype=np.uint8), "reps": 1,
         "timegest": 5000, "timerest": 5000}
    p.update(override)
    sio.savemat(path, {"raw": raw, "p": p})


def test_real_session_layout_and_labels():
    folder = _need("001-Session1Train")
    assert len(list(folder.glob("001-0*.mat"))) == 10
    s = load_flexemg(folder, trials=[1, 2])
    assert [t.trial for t in s.trials] == [1, 2]
    t = s.trials[0]
    assert t.emg.shape == (280, 64) and t.frame_rate_hz == 10.0
    assert t.sequence == ("lower", "open", "raise", "fist")  # p.sequence = [3 4 2 1]
    assert set(t.labels) <= set(FLEXEMG_LABELS)
    # timeline: frames 0-49 rest, 50-99 lower, ..., 250-279 rest
    assert t.labels[49] == "rest" and t.labels[50] == "lower" and t.labels[249] == "fist"
    # unused: first 1000 samples, +-1000 around every transition, last 3000 samples
    assert not t.used[:10].any() and t.used[10:40].all() and not t.used[40:60].any()
    assert t.used[60:90].all() and not t.used[250:].any()
    used = np.concatenate([x.emg[x.used] for x in s.trials])
    np.testing.assert_allclose(used.min(axis=0), 0.0)
    np.testing.assert_allclose(used.max(axis=0), 1.0)
    test = load_flexemg(_need("001-Session1Test"), trials=[1],
                        normalization=(s.channel_min, s.channel_max))
    np.testing.assert_array_equal(test.channel_min, s.channel_min)
    X, y = flexemg_windows(s, 5)
    assert X.shape[1:] == (64, 5) and set(y) == set(FLEXEMG_LABELS)
    assert len(y) == 2 * 5 * 26  # 30 used frames per class and trial -> 26 windows of 5


def test_prefilter_file_matches_scipy_design():
    if not (FLEX / "prefilter.mat").is_file():
        pytest.skip(f"prefilter.mat not found in {FLEX}")
    f = load_prefilter(FLEX / "prefilter.mat")
    g = load_prefilter(None)
    for k in ("notch", "bandpass", "average"):
        np.testing.assert_allclose(f[k][0], g[k][0], atol=1e-9)
        np.testing.assert_allclose(f[k][1], g[k][1], atol=1e-9)


def test_envelope_of_a_sine_burst():
    fs = 1000
    t = np.arange(4000) / fs
    x = np.where((t > 1) & (t < 3), np.sin(2 * np.pi * 50 * t), 0.0)[:, None]
    env = envelope(x, load_prefilter(None))
    assert env.shape == (40, 1)
    assert env[20, 0] == pytest.approx(2 / np.pi, rel=0.05)  # mean |sin|
    assert env[5, 0] < 0.05 and env[37, 0] < 0.05


def test_synthetic_folder_and_bad_files(tmp_path):
    good = tmp_path / "009-Session1Train"
    good.mkdir()
    _fake_trial(good / "009-001.mat")
    s = load_flexemg(good)  # no prefilter.mat next to it: filters designed by scipy
    assert s.trials[0].subject == "009" and s.trials[0].trial == 1
    assert s.trials[0].emg.shape == (280, 64)

    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "001-001.mat").write_bytes(b"not a mat file")
    with pytest.raises(DataFormatError, match=r"001-001\.mat"):
        load_flexemg(bad)
    (bad / "001-001.mat").unlink()
    sio.savemat(bad / "001-002.mat", {"x": np.zeros(3)})
    with pytest.raises(DataFormatError, match=r"001-002\.mat.*'raw' and 'p'"):
        load_flexemg(bad)
    (bad / "001-002.mat").unlink()
    _fake_trial(bad / "001-003.mat", seq=(1, 2, 7, 3))
    with pytest.raises(DataFormatError, match=r"001-003\.mat.*sequence"):
        load_flexemg(bad)
    (bad / "001-003.mat").unlink()
    _fake_trial(bad / "001-004.mat", n=20000)
    with pytest.raises(DataFormatError, match=r"001-004\.mat.*timeline"):
        load_flexemg(bad)
    with pytest.raises(DataFormatError, match="not a directory"):
        load_flexemg(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DataFormatError, match="no trial files"):
        load_flexemg(empty)
    with pytest.raises(ValueError, match="normalization"):
        load_flexemg(good, normalization="zscore")


def test_arraymap(tmp_path):
    from shared_control.data import load_flexemg_arraymap

    if (FLEX / "arraymap.mat").is_file():
        grid = load_flexemg_arraymap(FLEX / "arraymap.mat")
        assert grid.shape == (16, 4)
        assert sorted(grid.ravel().tolist()) == list(range(64))
        assert grid[7].tolist() == [0, 1, 2, 3]  # row 8 of the map holds electrodes 1..4
    good = tmp_path / "map.mat"
    sio.savemat(good, {"arraymap": np.arange(1, 65).reshape(16, 4)})
    assert load_flexemg_arraymap(good)[0, 0] == 0
    for name, value in (("dup.mat", np.ones((16, 4))), ("zero.mat", np.zeros((2, 2))),
                        ("frac.mat", np.full((1, 2), 1.5))):
        sio.savemat(tmp_path / name, {"arraymap": value})
        with pytest.raises(DataFormatError, match=name):
            load_flexemg_arraymap(tmp_path / name)
    sio.savemat(tmp_path / "other.mat", {"x": np.ones(2)})
    with pytest.raises(DataFormatError, match="arraymap"):
        load_flexemg_arraymap(tmp_path / "other.mat")
    (tmp_path / "junk.mat").write_bytes(b"not a mat file")
    with pytest.raises(DataFormatError, match="junk"):
        load_flexemg_arraymap(tmp_path / "junk.mat")
