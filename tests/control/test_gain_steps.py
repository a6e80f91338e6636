"""``emg_gain`` told at once by a gain step: every channel multiplied in one frame (issue 32).

A contraction raises the active channels over several frames; a gain switched in use
multiplies every channel in one frame, between steady ones. The 2 s statistic of
``emg_gain`` stays for gains that come on otherwise (``test_sensor_faults.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from shared_control.control._sensors import (
    GAIN_STEP_FROM_REST,
    GAIN_STEP_LOG,
    GAIN_STEP_LOW,
    GAIN_STEP_SMOOTH,
    SensorCheck,
    gain_steps,
)

_RESULTS = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "gain_steps.json"
ONSET = 60


def _flat(n: int = 12, c: int = 59, seed: int = 0) -> np.ndarray:
    """Steady EMG frames (mV) with frame-to-frame noise of 5%."""
    rng = np.random.default_rng(seed)
    return 0.05 * np.exp(rng.normal(0.0, 0.05, (n, c)))


def test_a_gain_step_is_judged_in_the_frame_after_it():
    e = _flat()
    e[6:] *= 4.0
    got = gain_steps(e)
    assert got[7] == 1 and np.count_nonzero(got) == 1
    e[9:] /= 4.0  # and back: a step down
    assert gain_steps(e)[10] == -1


@pytest.mark.parametrize("case", ["ramp", "half the channels", "noisy neighbours", "x2",
                                  "from rest"])
def test_what_is_no_gain_step(case):
    e = _flat()
    active_from = 0.0
    if case == "ramp":  # a contraction rising over 3 frames
        e[6:] *= 4.0 ** np.minimum(np.arange(1, 7) / 3.0, 1.0)[:, None]
    elif case == "half the channels":  # the active muscles only
        e[6:, ::2] *= 4.0
    elif case == "noisy neighbours":  # the frames on either side move as much as a step
        e[6:] *= 4.0
        e[5] *= np.exp(1.5 * GAIN_STEP_SMOOTH)
    elif case == "x2":  # below the limit
        e[6:] *= 0.9 * np.exp(GAIN_STEP_LOG)
    else:  # an arm at rest (below the active level) starting an activity in one frame
        e[6:] *= 4.0
        active_from = 0.06
    assert not (gain_steps(e, active_from) > 0).any()
    if case == "from rest":
        assert gain_steps(e, 0.04)[7] == 1  # the same from an active arm is a step


def test_a_gain_step_needs_accepted_frames(tiny_controller):
    r = tiny_controller.layers_.sensor_ranges()
    n = r.signals.n_channels
    e = _flat(40, n) * np.exp(r.signals.emg_log_mean - np.log(0.05))  # typical levels
    run = SensorCheck().start(r)
    for v in e[:10]:
        run.emg(v)
    run.emg(-e[10])  # rejected (negative): the run of frames breaks here
    for v in 4.0 * e[11:14]:
        assert "emg_gain" not in run.emg(v)
    run = SensorCheck().start(r)
    for v in e[:10]:
        assert "emg_gain" not in run.emg(v)
    assert "emg_gain" not in run.emg(4.0 * e[10])  # the step: judged at the next frame
    assert all("emg_gain" in run.emg(4.0 * v) for v in e[11:30])
    assert "emg_gain" in run.emg(e[30])  # the step back ...
    assert "emg_gain" not in run.emg(e[31])  # ... judged here: cleared
    run.reset()
    assert "emg_gain" not in run.emg(4.0 * e[32])


def test_a_gain_switched_during_an_activity_is_flagged_from_the_next_frame(
        tiny_controller, tiny_twin):
    active = GAIN_STEP_FROM_REST * tiny_controller.layers_.sensor_ranges().emg_rest_level
    for t in tiny_twin.select(trials=[2]).trials:
        emg = np.asarray(t.emg, float).copy()
        # from frame 60, or the first frame after it that follows an active one
        onset = ONSET + int(np.flatnonzero(emg[ONSET - 1:].mean(axis=1) >= active)[0])
        emg[onset:] *= 4.0
        s = tiny_controller.session()
        got = np.array(["emg_gain" in s.step(emg[i], t.acc[i], str(t.force_state[i]),
                                             timestamp_s=i * 0.05).reasons
                        for i in range(t.n_frames)])
        assert not got[:onset + 1].any() and got[onset + 1:].mean() >= 0.95, t.adl


def test_the_gain_step_settings_follow_their_measured_rule():
    """The shipped limits are the ones ``benchmarks/gain_steps.py`` chose on twin seed 0 and
    flexemg: no step in any clean stream, and the looser neighbours found some."""
    res = json.loads(_RESULTS.read_text())
    assert res["seed"] == 0 and res["tuning"] and res["flexemg"]
    key = f"{GAIN_STEP_LOG:g}/{GAIN_STEP_LOW:g}/{GAIN_STEP_SMOOTH:g}/{GAIN_STEP_FROM_REST:g}"
    assert res["chosen"] == res["shipped"] == key
    table = res["table"]
    assert table[key]["clean_steps"] == 0 and table[key]["gain 4 told_mean"] >= 0.8
    # without the activity before a step, the activities started from a deep rest are steps
    ungated = "/".join([*key.split("/")[:3], "0"])
    assert table[ungated]["clean_steps"] > 0
    # the shipped rule replayed frame by frame: the steps add no clean frame to emg_gain's
    for u in res["users"]:
        with_, without = u["shipped"]["with steps"], u["shipped"]["without steps"]
        assert with_["clean_flagged"] == without["clean_flagged"], u["subject"]
