"""Frame cutting on LSL timestamps (no streams opened here)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from shared_control.data import mav
from shared_control.live import FrameAssembler, StreamLayout

FS = 1000.0
RATE = 20.0
N_CH = 4


def _assembler(acc_rate=FS, force=None, **kw):
    return FrameAssembler(StreamLayout("emg", N_CH, FS), StreamLayout("acc", 3, acc_rate),
                          force, RATE, **kw)


def _feed(asm, role, x, t, chunks, now=0.0):
    out = []
    edges = np.concatenate([[0], np.sort(chunks), [len(t)]])
    for a, b in itertools.pairwise(edges):
        asm.add(role, x[a:b], t[a:b], now)
        out += asm.ready(now)
    return out


def _signals(rng, n_frames, t0=1000.0):
    n = n_frames * 50
    t = t0 + np.arange(n) / FS
    return rng.standard_normal((n, N_CH)), rng.standard_normal((n, 3)), t


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_raw_emg_frames_are_the_offline_mav_whatever_the_chunks(seed):
    rng = np.random.default_rng(seed)
    emg, acc, t = _signals(rng, 30)
    asm = _assembler()
    asm.add("acc", acc, t, 0.0)  # the accelerometer first, in one chunk
    frames = _feed(asm, "emg", emg, t, rng.integers(1, len(t), 12))
    frames += asm.ready(0.0)
    assert [f.index for f in frames] == list(range(30))
    np.testing.assert_array_equal(np.vstack([f.emg for f in frames]), mav(emg, FS))
    np.testing.assert_allclose(np.vstack([f.acc for f in frames]),
                               acc.reshape(30, 50, 3).mean(axis=1))
    assert all(f.n_emg_samples == 50 and not f.missing for f in frames)


def test_jitter_below_half_a_sample_and_late_chunks_do_not_move_samples():
    rng = np.random.default_rng(3)
    emg, acc, t = _signals(rng, 10)
    jittered = t + rng.uniform(-0.4, 0.4, t.size) / FS
    ref = _assembler()
    ref.add("acc", acc, t, 0.0)
    ref.add("emg", emg, t, 0.0)
    a = ref.ready(0.0)
    late = _assembler()
    # the EMG arrives first, the accelerometer later (within max_lag_s): frames wait for it
    late.add("emg", emg, jittered, 0.0)
    assert late.ready(0.1) == []
    late.add("acc", acc, jittered, 0.1)
    b = late.ready(0.1)
    assert [f.index for f in a] == [f.index for f in b] == list(range(10))
    for fa, fb in zip(a, b, strict=True):
        np.testing.assert_array_equal(fa.emg, fb.emg)
        np.testing.assert_array_equal(fa.acc, fb.acc)


def test_a_silent_accelerometer_is_missing_after_max_lag():
    rng = np.random.default_rng(4)
    emg, acc, t = _signals(rng, 5)
    asm = _assembler(max_lag_s=0.25)
    asm.add("acc", acc[:100], t[:100], 0.0)  # frames 0 and 1 only
    asm.add("emg", emg, t, 0.0)
    assert [f.index for f in asm.ready(0.1)] == [0, 1]  # acc of frame 2 is awaited
    late = asm.ready(0.5)  # silent for longer than max_lag_s
    assert [f.index for f in late] == [2, 3, 4]
    assert all(np.isnan(f.acc).all() and f.missing == ("acc",) for f in late)


def test_a_gap_in_the_emg_skips_frames_on_the_grid():
    rng = np.random.default_rng(5)
    emg, acc, t = _signals(rng, 10)
    keep = (t < t[0] + 0.2) | (t >= t[0] + 0.35)  # frames 4, 5 and 6 never arrive
    asm = _assembler()
    asm.add("acc", acc, t, 0.0)
    asm.add("emg", emg[keep], t[keep], 0.0)
    assert [f.index for f in asm.ready(0.0)] == [0, 1, 2, 3, 7, 8, 9]


def test_a_clock_jumping_back_continues_after_more_than_a_window():
    rng = np.random.default_rng(6)
    emg, acc, t = _signals(rng, 20)
    t = t.copy()
    t[500:] -= 30.0  # frame 10 on: the clock went back 30 s
    asm = _assembler(jump_gap_frames=101)
    asm.add("acc", acc, t, 0.0)
    asm.add("emg", emg, t, 0.0)
    frames = asm.ready(0.0)
    idx = [f.index for f in frames]
    assert idx[:10] == list(range(10))
    assert idx[10] >= 9 + 101 and idx[10:] == list(range(idx[10], idx[10] + 10))
    assert not any(f.missing for f in frames)  # the accelerometer followed the same jump
    assert {j.stream for j in asm.jumps} == {"emg", "acc"}
    assert abs(frames[10].lsl_time_s - frames[9].lsl_time_s + 30.0) < 0.1


def test_nan_samples_make_a_nan_frame_not_a_lost_one():
    rng = np.random.default_rng(7)
    emg, acc, t = _signals(rng, 4)
    emg[60] = np.nan
    asm = _assembler()
    asm.add("acc", acc, t, 0.0)
    asm.add("emg", emg, t, 0.0)
    frames = asm.ready(0.0)
    assert [f.index for f in frames] == [0, 1, 2, 3]
    assert np.isnan(frames[1].emg).all() and np.isfinite(frames[0].emg).all()


def test_mav_streams_force_states_and_pressure():
    t = 5.0 + np.arange(6) / RATE
    emg = np.arange(6 * N_CH, dtype=float).reshape(6, N_CH)
    states = np.array([[0], [1], [3], [2], [9], [1]], dtype=float)
    asm = FrameAssembler(StreamLayout("emg", N_CH, RATE), StreamLayout("acc", 3, RATE),
                         StreamLayout("force_state", 1, RATE), RATE)
    asm.add("acc", np.zeros((6, 3)), t, 0.0)
    asm.add("force", states, t, 0.0)
    asm.add("emg", emg, t, 0.0)
    frames = asm.ready(0.0)
    np.testing.assert_array_equal(np.vstack([f.emg for f in frames]), emg)
    assert [f.force_state for f in frames] == ["no_contact", "touch", "gripping", "slipping",
                                              "invalid", "touch"]
    seen = []
    asm = FrameAssembler(StreamLayout("emg", N_CH, RATE), StreamLayout("acc", 3, RATE),
                         StreamLayout("pressure", 2, RATE), RATE,
                         force_estimator=lambda p: seen.append(p.copy()) or "touch")
    asm.add("acc", np.zeros((6, 3)), t, 0.0)
    asm.add("force", np.full((6, 2), 1.5), t, 0.0)
    asm.add("emg", emg, t, 0.0)
    assert [f.force_state for f in asm.ready(0.0)] == ["touch"] * 6 and len(seen) == 6


def test_an_emg_rate_without_whole_samples_per_frame_is_refused():
    with pytest.raises(ValueError, match="whole number of samples"):
        FrameAssembler(StreamLayout("emg", 4, 1111.0), StreamLayout("acc", 3, 100.0), None, RATE)
