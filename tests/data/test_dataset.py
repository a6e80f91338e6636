"""Tests of MAV framing, Trial, Dataset and the HDF5 file format."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from shared_control.data import (
    FORMAT_NAME,
    Dataset,
    Segment,
    Trial,
    default_profile,
    load_sequences,
    mav,
    save_sequences,
)
from shared_control.errors import (
    DataFormatError,
    OutputExistsError,
    SharedControlError,
    UnknownLabelError,
)


@pytest.fixture(scope="module")
def profile():
    return default_profile()


def make_trial(profile, adl="open_jar", trial=0, subject="s1", repeats=None, seg_frames=4,
               seed=0, raw=False, n_emg=6):  # fmt: skip
    """A small valid trial following the profile's habitual order."""
    rng = np.random.default_rng(seed)
    segs = profile.habitual_segments(adl, repeats)
    labels, index, last = [], [], []
    for k, (name, rep) in enumerate(segs):
        labels += [name] * seg_frames
        index += [k] * seg_frames
        last += [rep] * seg_frames
    n = len(labels)
    force = np.array(["no_contact", "touch", "gripping", "slipping"])[np.arange(n) % 4]
    kw = {}
    if raw:
        kw = {
            "raw_emg": rng.normal(size=(n * 50, n_emg)),
            "raw_acc": rng.normal(size=(n * 50, 3)),
            "raw_rate_hz": 1000.0,
        }
    return Trial(subject, adl, trial, rng.random((n, n_emg)), rng.normal(size=(n, 3)),
                 labels, index, force, last, **kw)  # fmt: skip


def fields(t: Trial) -> dict:
    return {
        "subject": t.subject, "adl": t.adl, "trial": t.trial, "emg": t.emg, "acc": t.acc,
        "subtask": t.subtask, "segment": t.segment, "force_state": t.force_state,
        "last_rep": t.last_rep, "frame_rate_hz": t.frame_rate_hz,
    }  # fmt: skip


# -- mav --------------------------------------------------------------------------------------


def test_mav_values_and_partial_window():
    raw = np.array([[1.0, -2.0], [-3.0, 4.0], [5.0, 0.0], [-1.0, 1.0], [9.0, 9.0]])
    out = mav(raw, fs=100.0, window_s=0.02)  # 2-sample windows; trailing sample dropped
    np.testing.assert_allclose(out, [[2.0, 3.0], [3.0, 0.5]])
    assert mav(np.ones((999, 3)), 1000.0).shape == (19, 3)  # 50 ms at 1 kHz, 20 Hz frames
    assert mav(np.ones((10, 3)), 1000.0).shape == (0, 3)


@pytest.mark.parametrize(
    ("fs", "window_s"), [(0, 0.05), (-1, 0.05), (1000, 0), (float("nan"), 0.05), (10, 0.01),
                         ("1000", 0.05), (True, 0.05)],
)  # fmt: skip
def test_mav_bad_rate_or_window(fs, window_s):
    with pytest.raises(ValueError):
        mav(np.ones((100, 2)), fs, window_s)


def test_mav_bad_input():
    with pytest.raises(ValueError, match="2-D"):
        mav(np.ones(100), 1000.0)
    with pytest.raises(ValueError, match="NaN"):
        mav(np.full((100, 2), np.nan), 1000.0)
    with pytest.raises(ValueError, match="numeric"):
        mav(np.array([["a", "b"]] * 100), 1000.0)


# -- Trial ------------------------------------------------------------------------------------


def test_trial_segments(profile):
    t = make_trial(profile, repeats={0: 3}, seg_frames=3)
    assert t.id == "s1/open_jar/0"
    order = profile.habitual_order("open_jar", {0: 3})
    assert t.labels() == order
    assert t.n_frames == 3 * len(order)
    assert t.duration_s == pytest.approx(t.n_frames / 20.0)
    segs = t.segments()
    assert segs[0] == Segment("reach_jar", 0, 3, False)
    assert all(b.start == a.stop for a, b in itertools.pairwise(segs))
    assert segs[-1].stop == t.n_frames
    # The last untwist/realign pair is the last repetition.
    assert [s.last_rep for s in segs if s.label == "untwist"] == [False, False, True]
    assert t.emg.dtype == np.float64 and t.segment.dtype == np.int64 and t.last_rep.dtype == bool


def test_trial_accepts_repeated_label_as_separate_segments():
    t = Trial("s", "comb_hair", 1, np.ones((4, 2)), np.zeros((4, 3)),
              ["comb_through"] * 4, [0, 0, 1, 1], ["touch"] * 4, [0, 0, 1, 1])  # fmt: skip
    assert t.segments() == [Segment("comb_through", 0, 2, False),
                            Segment("comb_through", 2, 4, True)]  # fmt: skip


@pytest.mark.parametrize(
    ("change", "field", "message"),
    [
        ({"acc": np.zeros((5, 3))}, "acc", "frames but emg has"),
        ({"emg": np.full((8, 6), np.nan)}, "emg", "NaN"),
        ({"emg": np.full((8, 6), np.inf)}, "emg", "NaN or infinite"),
        ({"emg": np.array([["x"] * 6] * 8)}, "emg", "numeric"),
        ({"emg": np.ones(8)}, "emg", "2-D"),
        ({"emg": np.ones((8, 6), dtype=complex)}, "emg", "numeric"),
        ({"subtask": [1] * 8}, "subtask", "expected a string"),
        ({"subtask": np.ones(8)}, "subtask", "must hold strings"),
        ({"subtask": ["a"] * 7 + [3]}, "subtask", "expected a string"),
        ({"subtask": "reach_jar"}, "subtask", "single string"),
        ({"subtask": ["reach_jar"] * 7 + [""]}, "subtask", "empty label"),
        ({"segment": [1] * 8}, "segment", "start at 0"),
        ({"segment": [0, 0, 2, 2, 3, 3, 4, 4]}, "segment", "steps of 0 or 1"),
        ({"segment": [0, 0, 1, 1, 0, 0, 1, 1]}, "segment", "steps of 0 or 1"),
        ({"segment": np.zeros(8, dtype=float)}, "segment", "integers"),
        ({"segment": [0, 0, 0, 0, 0, 1, 1, 1]}, "subtask", "more than one sub-task"),
        ({"last_rep": [0, 1, 0, 0, 0, 0, 0, 0]}, "last_rep", "changes inside segment"),
        ({"last_rep": [2] * 8}, "last_rep", "0/1"),
        ({"force_state": ["touch"] * 7 + ["squeeze"]}, "force_state", "unknown force state"),
        ({"frame_rate_hz": 0}, "frame_rate_hz", "must be a number in [0.01, 10000]"),
        ({"trial": -1}, "trial", "must be an integer in [0, inf)"),
        ({"trial": 1.5}, "trial", "must be an integer in [0, inf)"),
        ({"subject": ""}, "subject", "non-empty"),
        ({"raw_emg": np.ones((100, 6))}, "raw_rate_hz", "required"),
        ({"raw_emg": np.ones((100, 5)), "raw_rate_hz": 1000.0}, "raw_emg", "channels"),
        ({"raw_acc": np.ones((100, 2)), "raw_rate_hz": 1000.0}, "raw_acc", "axes"),
    ],
)
def test_trial_validation_names_trial_and_field(change, field, message):
    base = {
        "subject": "s2", "adl": "open_jar", "trial": 3, "emg": np.ones((8, 6)),
        "acc": np.zeros((8, 3)), "subtask": ["reach_jar"] * 4 + ["grasp_jar"] * 4,
        "segment": [0] * 4 + [1] * 4, "force_state": ["touch"] * 8, "last_rep": [False] * 8,
    }  # fmt: skip
    Trial(**base)  # the base is valid
    base.update(change)
    with pytest.raises(DataFormatError) as info:
        Trial(**base)
    text = str(info.value)
    assert f"{field}:" in text and message in text, text
    assert f"trial {base['subject']}/open_jar/{base['trial']}" in text


def test_validate_against(profile):
    t = make_trial(profile)
    t.validate_against(profile)
    bad = Trial("s", "open_jar", 0, np.ones((2, 2)), np.ones((2, 3)), ["reach_jar", "fly"],
                [0, 1], ["touch"] * 2, [0, 0])  # fmt: skip
    with pytest.raises(UnknownLabelError, match=r"trial s/open_jar/0: subtask: 'fly'"):
        bad.validate_against(profile)
    other = Trial("s", "bake", 0, np.ones((2, 2)), np.ones((2, 3)), ["a", "b"], [0, 1],
                  ["touch"] * 2, [0, 0])  # fmt: skip
    with pytest.raises(UnknownLabelError, match="'bake' is not an ADL"):
        other.validate_against(profile)


# -- Dataset ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dataset(profile):
    trials = []
    for subject in ("s2", "s1"):
        for adl in ("comb_hair", "open_jar"):
            for k in range(3):
                trials.append(make_trial(profile, adl, k, subject, {0: 3 + k}, 2, seed=k))
    return Dataset(trials, profile=profile, meta={"source": "test"})


def test_dataset_views(dataset, profile):
    assert len(dataset) == 12
    assert dataset.subjects == ("s2", "s1")
    assert dataset.adls == ("open_jar", "comb_hair")  # profile order
    assert Dataset(dataset.trials).adls == ("comb_hair", "open_jar")  # first appearance
    assert [t.id for t in dataset][:2] == ["s2/comb_hair/0", "s2/comb_hair/1"]
    sub = dataset.select(subject="s1", adl="open_jar")
    assert [t.id for t in sub] == ["s1/open_jar/0", "s1/open_jar/1", "s1/open_jar/2"]
    assert sub.profile is profile and sub.meta == {"source": "test"}
    assert len(dataset.select(trials=[0, 2])) == 8
    assert len(dataset.exclude(trials=0)) == 8
    assert len(dataset.select(adl=["open_jar", "comb_hair"], subject={"s1", "s2"})) == 12
    assert len(dataset.select(adl="brush_teeth")) == 0  # in the profile, no trials
    with pytest.raises(UnknownLabelError, match="s9"):
        dataset.select(subject="s9")
    with pytest.raises(UnknownLabelError, match="bake"):
        dataset.select(adl="bake")


def test_select_channels(dataset, profile):
    sub = dataset.select_channels([4, 0, 2])
    assert [t.id for t in sub] == [t.id for t in dataset]
    assert sub.profile is profile and sub.meta == {"source": "test"}
    for a, b in zip(dataset, sub, strict=True):
        np.testing.assert_array_equal(b.emg, a.emg[:, [4, 0, 2]])
        np.testing.assert_array_equal(b.acc, a.acc)
        assert b.labels() == a.labels()
    raw = Dataset([make_trial(profile, raw=True)]).select_channels(range(0, 6, 3))
    assert raw[0].emg.shape[1] == 2 and raw[0].raw_emg.shape[1] == 2
    with pytest.raises(ValueError, match="s2/comb_hair/0: has 6 EMG channels, channel 6"):
        dataset.select_channels([0, 6])
    for bad, message in (([], "at least one"), ([1, 1], "repeat"), ([0.5], "integers"),
                         ([True], "integers"), ("01", "integers"), ([-1], "channel -1")):
        with pytest.raises(ValueError, match=message):
            dataset.select_channels(bad)


def test_sequences_and_indicators(dataset, profile):
    seqs, inds = dataset.sequences(), dataset.indicators()
    assert len(seqs) == len(inds) == 12
    adl, labels = seqs[3]
    assert adl == "open_jar"
    assert labels == profile.habitual_order("open_jar", {0: 3})
    assert len(inds[3]) == len(labels)
    assert inds[3] == [int(r) for _, r in profile.habitual_segments("open_jar", {0: 3})]
    assert set(inds[3]) == {0, 1}


def test_dataset_rejects_duplicates_and_unknown_labels(profile):
    t = make_trial(profile)
    with pytest.raises(DataFormatError, match="duplicate"):
        Dataset([t, make_trial(profile)])
    odd = Trial("s", "bake", 0, np.ones((2, 2)), np.ones((2, 3)), ["a", "b"], [0, 1],
                ["touch"] * 2, [0, 0])  # fmt: skip
    Dataset([odd])  # fine without a profile
    with pytest.raises(UnknownLabelError):
        Dataset([odd], profile=profile)
    with pytest.raises(TypeError):
        Dataset(["not a trial"])
    with pytest.raises(ValueError, match="JSON"):
        Dataset([t], meta={"x": object()})


# -- HDF5 round trip --------------------------------------------------------------------------


def test_round_trip(dataset, tmp_path):
    path = tmp_path / "d.h5"
    dataset.save(path)
    back = Dataset.load(path)
    assert back.trials == dataset.trials
    assert back.profile == dataset.profile
    assert back.meta == dataset.meta
    assert back.sequences() == dataset.sequences()
    assert not list(tmp_path.glob(".*.tmp"))  # the temporary file was renamed away
    with h5py.File(path, "r") as f:
        assert f.attrs["format"].decode() == FORMAT_NAME
        assert int(f.attrs["format_version"]) == 1
        g = f["trials/00000"]
        assert g["subtask"].asstr()[0] == "reach_comb"
        assert g["emg"].dtype == np.float64


def test_round_trip_raw_and_no_profile(profile, tmp_path):
    ds = Dataset([make_trial(profile, raw=True), make_trial(profile, trial=1)])
    ds.save(tmp_path / "r.h5")
    back = Dataset.load(tmp_path / "r.h5")
    assert back.profile is None and back.meta == {}
    assert back.trials == ds.trials
    assert back[0].raw_rate_hz == 1000.0 and back[0].raw_emg.shape == (back[0].n_frames * 50, 6)
    assert back[1].raw_emg is None and back[1].raw_rate_hz is None


def write_by_hand(path, n=6, **override):
    """A file written the way docs/data-format.md tells researchers to (no checksum)."""
    data = {
        "emg": np.abs(np.random.default_rng(0).normal(size=(n, 4))),
        "acc": np.tile([0.0, 0.0, 1.0], (n, 1)),  # gravity: an all-zero one is warned about
        "subtask": ["reach_jar"] * 3 + ["grasp_jar"] * 3,
        "segment": [0, 0, 0, 1, 1, 1],
        "force_state": ["no_contact"] * 3 + ["touch"] * 3,
        "last_rep": np.zeros(n, dtype=np.uint8),
    }
    data.update(override)
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "shared-control-dataset"
        f.attrs["format_version"] = 1
        g = f.create_group("trials/0")
        g.attrs.update({"subject": "p01", "adl": "open_jar", "trial": 0, "frame_rate_hz": 20.0})
        for key, value in data.items():
            if value is None:
                continue
            if key in ("subtask", "force_state") and isinstance(value, list):
                g.create_dataset(key, data=value, dtype=h5py.string_dtype())
            else:
                g.create_dataset(key, data=value)
    return path


def test_hand_written_file_loads(tmp_path):
    ds = Dataset.load(write_by_hand(tmp_path / "h.h5"))
    assert ds[0].id == "p01/open_jar/0" and ds[0].labels() == ["reach_jar", "grasp_jar"]
    assert ds.profile is None


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"emg": None}, "missing dataset 'emg'"),
        ({"acc": np.zeros((5, 3))}, "differ in length"),
        ({"emg": np.full((6, 4), np.nan)}, "emg: contains NaN"),
        ({"segment": np.zeros(6)}, "segment: wrong dtype"),
        ({"subtask": np.arange(6)}, "subtask: must hold UTF-8 strings"),
        ({"force_state": ["touch"] * 5 + ["hard"]}, "unknown force state 'hard'"),
        ({"last_rep": np.full(6, 0.5)}, "last_rep: wrong dtype"),
        ({"emg": np.ones((6, 4, 1))}, "emg: must be 2-D"),
    ],
)
def test_bad_hand_written_files(tmp_path, override, message):
    path = write_by_hand(tmp_path / "bad.h5", **override)
    with pytest.raises(DataFormatError) as info:
        Dataset.load(path)
    text = str(info.value)
    assert str(path) in text and message in text, text
    assert "p01/open_jar/0" in text


def test_labels_must_match_embedded_profile(dataset, profile, tmp_path):
    path = tmp_path / "d.h5"
    dataset.save(path)
    with h5py.File(path, "r+") as f:
        data = f["trials/00000/subtask"][()]
        data[:2] = b"fly"  # the whole first segment
        del f["trials/00000/subtask"]
        f["trials/00000"].create_dataset("subtask", data=data)
        del f["trials/00000"].attrs["sha256"]
    with pytest.raises(DataFormatError, match=r"d\.h5.*s2/comb_hair/0.*'fly'"):
        Dataset.load(path)


def test_checksum_detects_silent_edit(dataset, tmp_path):
    path = tmp_path / "d.h5"
    dataset.save(path)
    with h5py.File(path, "r+") as f:
        f["trials/00001/emg"][0, 0] += 1.0  # a plausible value, valid in every other way
    with pytest.raises(DataFormatError, match=r"s2/comb_hair/1.*checksum mismatch"):
        Dataset.load(path)


def test_root_checks(dataset, tmp_path):
    path = tmp_path / "d.h5"
    dataset.save(path)
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = 2
    with pytest.raises(DataFormatError, match="format_version 2 is not supported"):
        Dataset.load(path)
    with h5py.File(path, "r+") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(DataFormatError, match="expected 'shared-control-dataset'"):
        Dataset.load(path)
    with h5py.File(tmp_path / "empty.h5", "w"):
        pass
    with pytest.raises(DataFormatError, match="missing attribute 'format'"):
        Dataset.load(tmp_path / "empty.h5")


def test_truncated_missing_and_non_hdf5_files(dataset, tmp_path):
    path = tmp_path / "d.h5"
    dataset.save(path)
    raw = path.read_bytes()
    for cut in (0, 100, len(raw) // 2, len(raw) - 1):
        (tmp_path / "cut.h5").write_bytes(raw[:cut])
        with pytest.raises(DataFormatError, match=r"cut\.h5"):
            Dataset.load(tmp_path / "cut.h5")
    with pytest.raises(DataFormatError, match="no such file"):
        Dataset.load(tmp_path / "nope.h5")
    (tmp_path / "text.h5").write_text("hello")
    with pytest.raises(DataFormatError, match="not a readable HDF5"):
        Dataset.load(tmp_path / "text.h5")
    assert issubclass(DataFormatError, SharedControlError)


def test_corrupt_embedded_profile(dataset, tmp_path):
    path = tmp_path / "d.h5"
    dataset.save(path)
    with h5py.File(path, "r+") as f:
        del f["profile_json"]
        f.create_dataset("profile_json", data='{"name": "p", "actuations": []}')
        del f.attrs["sha256"]
    with pytest.raises(DataFormatError, match=r"profile_json.*actuations"):
        Dataset.load(path)


def test_docs_examples_write_loadable_files(tmp_path, monkeypatch):
    """The h5py examples in docs/data-format.md produce files Dataset.load accepts."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "data-format.md").read_text("utf-8")
    blocks = [b.split("```", 1)[0] for b in doc.split("```python\n")[1:]]
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(blocks[0], namespace)  # the hand-written h5py file
    ds = Dataset.load(tmp_path / "my_recordings.h5")
    assert ds[0].id == "p01/open_jar/0" and ds[0].emg.shape == (120, 59)
    assert ds[0].labels() == ["reach_jar", "grasp_jar", "lift_jar"]
    assert ds[0].raw_emg.shape == (6000, 59)
    exec(blocks[1], namespace)  # the same recording through Trial / Dataset.save
    again = Dataset.load(tmp_path / "my_recordings.h5")
    assert again.trials == ds.trials and again.profile is not None
    assert again.meta == {"site": "lab A"}


def test_unknown_attribute_or_dataset_rejected(tmp_path):
    path = write_by_hand(tmp_path / "u.h5")
    with h5py.File(path, "r+") as f:
        f["trials/0"].attrs["frame_rate"] = 20.0
    with pytest.raises(DataFormatError, match="unknown attribute 'frame_rate'"):
        Dataset.load(path)
    path = write_by_hand(tmp_path / "v.h5")
    with h5py.File(path, "r+") as f:
        f["trials/0/emgs"] = np.ones((6, 4))
    with pytest.raises(DataFormatError, match="unknown dataset 'emgs'"):
        Dataset.load(path)


def test_public_api_resolves():
    import shared_control.data as data

    for name in data.__all__:
        assert getattr(data, name) is not None, name


# -- faults in writing and reading files (issue 15) ------------------------------------------


def test_save_never_writes_through_a_symlink(dataset, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (tmp_path / "d.h5").symlink_to(victim)
    with pytest.raises(OutputExistsError, match="symbolic link"):
        dataset.save(tmp_path / "d.h5")
    assert victim.read_text() == "keep me" and (tmp_path / "d.h5").is_symlink()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_save_refuses_to_overwrite_when_asked(dataset, tmp_path):
    path = tmp_path / "d.h5"
    dataset.save(path)
    before = path.read_bytes()
    with pytest.raises(OutputExistsError, match="exists"):
        dataset.save(path, overwrite=False)
    assert path.read_bytes() == before
    dataset.save(path)  # the default replaces, atomically


@pytest.mark.parametrize("mask", [0o022, 0o002])
def test_saved_files_follow_the_umask(dataset, tmp_path, mask):
    old = os.umask(mask)
    try:
        dataset.save(tmp_path / "d.h5")
        save_sequences(dataset, tmp_path / "c.jsonl")
    finally:
        os.umask(old)
    for name in ("d.h5", "c.jsonl"):
        assert ((tmp_path / name).stat().st_mode & 0o777) == 0o666 & ~mask, name


KILLED_SAVE = """
import sys
import numpy as np
from shared_control.data import Dataset, Trial
n = 40_000
trial = Trial("s", "a", 0, np.ones((n, 59)), np.ones((n, 3)), ["x"] * n, np.zeros(n, int),
              ["touch"] * n, np.zeros(n, bool))
ds = Dataset([trial])
print("ready", flush=True)
while True:
    ds.save(sys.argv[1])
"""


def test_temporaries_of_killed_saves_are_removed(dataset, tmp_path):
    path = tmp_path / "d.h5"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    left = 0
    for delay in (0.05, 0.15, 0.3):
        p = subprocess.Popen([sys.executable, "-c", KILLED_SAVE, str(path)],
                             stdout=subprocess.PIPE, env=env)  # fmt: skip
        assert p.stdout.readline() == b"ready\n"
        time.sleep(delay)
        p.kill()
        p.wait()
        p.stdout.close()
        left += len([q for q in tmp_path.iterdir() if q.name.endswith(".tmp")])
        if path.exists():
            assert Dataset.load(path).trials[0].n_frames == 40_000  # old or new, complete
    # 0.1-style leftovers (no pid in the name) go once they are old.
    legacy = tmp_path / ".d.h5.abcd_123.tmp"
    legacy.write_bytes(b"x" * 100)
    os.utime(legacy, (time.time() - 7 * 3600,) * 2)
    dataset.save(path)
    assert [q.name for q in tmp_path.iterdir()] == ["d.h5"]
    assert left >= 1  # the kills really left temporaries behind


def _bomb(path, n_trials=20, n_frames=60_000):
    """A small file whose chunked, never-written datasets declare n_trials * 33 MB."""
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "shared-control-dataset"
        f.attrs["format_version"] = 1
        for k in range(n_trials):
            g = f.create_group(f"trials/{k}")
            g.attrs.update({"subject": "p01", "adl": "open_jar", "trial": k, "frame_rate_hz": 20.0})
            layout = [  # fill values make every trial valid once read
                ("emg", (n_frames, 64), "f8", 0.5),
                ("acc", (n_frames, 3), "f8", 0.0),
                ("subtask", (n_frames,), "S9", b"reach_jar"),
                ("segment", (n_frames,), "i8", 0),
                ("force_state", (n_frames,), "S5", b"touch"),
                ("last_rep", (n_frames,), "u1", 0),
            ]
            for key, shape, dtype, fill in layout:
                g.create_dataset(key, shape=shape, dtype=dtype, chunks=True, compression="gzip",
                                 fillvalue=np.array(fill, dtype=dtype))  # fmt: skip
    return path


def test_declared_sizes_are_checked_before_reading(tmp_path):
    path = _bomb(tmp_path / "bomb.h5")
    size = path.stat().st_size
    assert size < 2 * 2**20  # a small file declaring ~640 MB
    start = time.perf_counter()
    with pytest.raises(DataFormatError, match=r"bomb\.h5: /trials: the arrays declare more"):
        Dataset.load(path)
    assert time.perf_counter() - start < 1.0


def test_load_sequences_streams_and_caps_lines(tmp_path):
    from shared_control.data._io import MAX_LINE_BYTES

    good = json.dumps({"trial": "t", "subject": "s", "activity": "a", "segments": [["x", 1]]})
    path = tmp_path / "c.jsonl"
    # A bad first line is reported without the rest of the file being read or decoded.
    path.write_bytes(b"{broken\n" + b"\xff" * 1000 + b"\n")
    with pytest.raises(DataFormatError, match="line 1: not valid JSON"):
        load_sequences(path)
    path.write_bytes((good + "\n").encode() + b"\xff\n")
    with pytest.raises(DataFormatError, match="line 2: not UTF-8"):
        load_sequences(path)
    long = json.dumps({"trial": "t", "subject": "s", "activity": "a",
                       "segments": [["x" * 100, 1]] * (MAX_LINE_BYTES // 100)})  # fmt: skip
    path.write_text(good + "\r\n" + long + "\n")
    with pytest.raises(DataFormatError, match=f"line 2: longer than {MAX_LINE_BYTES} bytes"):
        load_sequences(path)
    path.write_text(good + "\r\n\n" + good)  # CRLF and a last line without newline
    assert load_sequences(path) == [("a", ["x"]), ("a", ["x"])]


def test_io_does_not_import_dataset():
    """data._io is the file layer: it must not import data._dataset (no import circle)."""
    import ast

    import shared_control.data._io as io_module

    tree = ast.parse(Path(io_module.__file__).read_text("utf-8"))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module)
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    assert "shared_control.data._dataset" not in imported
    assert not {m for m in imported if m.startswith("shared_control.data") and m != (
        "shared_control.data._profile")}  # fmt: skip


# -- implausible values (defect 7): refused when they cannot be right, warned about otherwise --


def _hand_written(tmp_path, attrs=None, **override):
    path = write_by_hand(tmp_path / "v.h5", **override)
    with h5py.File(path, "r+") as f:
        f["trials/0"].attrs.update(attrs or {})
    return path


@pytest.mark.parametrize(
    ("attrs", "override", "message"),
    [
        ({"frame_rate_hz": 1e300}, {}, "frame_rate_hz: must be a number in [0.01, 10000]"),
        ({"frame_rate_hz": 0.0}, {}, "frame_rate_hz: must be a number in [0.01, 10000]"),
        ({"subject": "p01\nWARNING: ok"}, {},
         r"subject: 'p01\\nWARNING: ok' contains the control character U+000A at position 3"),
        ({"adl": "open_jar\x1b[2J"}, {}, "adl: 'open_jar\\\\x1b[2J' contains the control"),
        ({}, {"subtask": ["reach_jar"] * 3 + ["grasp\rjar"] * 3},
         "subtask: frame 3: 'grasp\\\\rjar' contains the control character U+000D"),
        ({}, {"emg": -np.ones((6, 4))}, "emg: negative values in 6 frames (first at frame 0) "
         "of 6: not mean-absolute-value frames (raw EMG?"),
    ],
)
def test_values_that_cannot_be_right_are_refused_naming_trial_and_field(
        tmp_path, attrs, override, message):  # fmt: skip
    path = _hand_written(tmp_path, attrs, **override)
    with pytest.raises(DataFormatError) as info:
        Dataset.load(path)
    text = str(info.value)
    assert str(path) in text and message in text, text
    assert "\n" not in text and "\x1b" not in text and "\r" not in text


def test_implausible_values_are_loaded_with_a_warning_naming_trial_field_and_frames(tmp_path):
    emg = np.abs(np.random.default_rng(0).normal(size=(60, 4)))
    acc = np.tile([0.0, 0.0, 1.0], (60, 1))
    labels = ["reach_jar"] * 30 + ["grasp_jar"] * 30
    kw = {"subtask": labels, "segment": [0] * 30 + [1] * 30, "force_state": ["touch"] * 60,
          "last_rep": np.zeros(60, dtype=np.uint8)}
    cases = [
        ({"emg": np.where(np.arange(60)[:, None] == 7, -0.5, emg)},
         "emg: negative values (MAV is never negative) in 1 frame (first at frame 7)"),
        ({"emg": np.where(np.arange(60)[:, None] == 9, 1e308, emg)},
         "emg: values above 10 mV (beyond any surface-EMG amplifier) in 1 frame (first at "
         "frame 9), up to 1e+308"),
        ({"acc": np.where(np.arange(60)[:, None] >= 50, 1e30, acc)},
         "acc: an axis beyond 16 g in 10 frames (first at frame 50), up to 1e+30"),
        ({"acc": np.zeros((60, 3))}, "acc: all zero over its 60 frames"),
    ]
    for change, message in cases:
        path = write_by_hand(tmp_path / "w.h5", n=60, **{"emg": emg, "acc": acc, **kw, **change})
        with pytest.warns(UserWarning) as caught:
            ds = Dataset.load(path)
        texts = [str(w.message) for w in caught]
        assert any(message in t and str(path) in t and "trial p01/open_jar/0" in t
                   for t in texts), texts
        assert len(ds) == 1  # loaded: the fit drops the implausible frames
    import warnings

    path = write_by_hand(tmp_path / "clean.h5", n=60, emg=emg, acc=acc, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Dataset.load(path)  # plausible data: no warning


def test_the_physical_bounds_are_the_controllers():
    from shared_control.control import _sensors
    from shared_control.data import _dataset

    assert _dataset._EMG_MAX_MV == _sensors.EMG_MAX_MV
    assert _dataset._ACC_MAX_G == _sensors.ACC_MAX_G
