"""``sc_step`` decides as ``ControllerSession.step``: trackers, filter, policy, rest watch."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shared_control.control import SharedController
from shared_control.data import FORCE_STATES
from shared_control.device import HostLibrary, export_controller
from shared_control.device._host import reason_names

#: The share of frames on which the C decision must equal the Python one (issue 31).
AGREEMENT = 0.999
CONFIDENCES = ("adl_confidence", "subtask_confidence", "intent_confidence",
               "recall_confidence")


def _names(lib, d):
    """A C decision in the Python Decision's terms."""
    m = lib.manifest
    adl = None if d.adl < 0 else m["adls"][d.adl]
    sub = None if d.subtask < 0 else m["subtasks"][d.adl][d.subtask]
    last = None if d.last_subtask < 0 else m["subtasks"][d.adl][d.last_subtask]
    return (m["actuations"][d.actuation], bool(d.safe), adl, sub, last,
            reason_names(d.reasons), bool(d.resting))


def _python(d):
    return (d.actuation, d.safe, d.adl, d.subtask, d.last_subtask, frozenset(d.reasons),
            d.resting)


def _one_stream(trials):
    """The trials back to back, as one stream without a reset."""
    return SimpleNamespace(
        id="held-out trials in one stream",
        emg=np.concatenate([t.emg for t in trials]),
        acc=np.concatenate([t.acc for t in trials]),
        force_state=[fs for t in trials for fs in t.force_state])


def _compare(ctl, lib, trials):
    """Step both over each trial from a reset; (per-frame equality, worst confidence gap,
    the Python decisions)."""
    same, gap, decisions = [], 0.0, []
    for trial in trials:
        session = ctl.session()
        lib.reset()
        for t in range(trial.emg.shape[0]):
            fs = trial.force_state[t]
            want = session.step(trial.emg[t], trial.acc[t], fs)
            rc, got = lib.step(trial.emg[t], trial.acc[t], FORCE_STATES.index(fs))
            assert rc == 0, (trial.id, t, rc)
            same.append(_names(lib, got) == _python(want))
            if same[-1]:
                gap = max(gap, *(abs(getattr(got, k) - getattr(want, k)) for k in CONFIDENCES))
            decisions.append(want)
    return np.array(same), gap, decisions


def test_step_decides_as_the_session_on_held_out_trials(tiny_controller, host_lib, held_out):
    same, gap, decisions = _compare(tiny_controller, host_lib, held_out)
    assert same.mean() >= AGREEMENT, np.flatnonzero(~same)[:20]
    assert gap < 1e-4  # the trackers' float64 arithmetic, ties broken the same way
    # a real comparison: tracked sub-tasks, several actuations, safe and recalled frames
    assert len({d.actuation for d in decisions}) >= 4
    assert len({d.subtask for d in decisions}) >= 8
    assert any(d.safe for d in decisions) and not all(d.safe for d in decisions)
    assert any("protect_grip" in d.reasons for d in decisions) or any(
        "low_confidence" in d.reasons for d in decisions)


def test_step_follows_adl_changes_without_a_reset(tiny_controller, host_lib, held_out):
    """The held-out trials back to back in one stream: the ADL filter, its change watch and
    the start of a new sub-task run mid-stream."""
    stream = _one_stream(held_out)
    same, _, decisions = _compare(tiny_controller, host_lib, [stream])
    assert same.mean() >= AGREEMENT, np.flatnonzero(~same)[:20]
    adls = [d.adl for d in decisions if d.adl is not None]
    assert len(set(adls)) == 2 and adls[-1] == held_out[-1].adl


def test_rest_watch_as_in_python(tiny_controller, host_lib, held_out):
    """Quiet frames with nothing in the hand rest the C session when RestWatch says so; the
    windows start afresh after it (the warm-up again)."""
    trial = held_out[0]
    level = tiny_controller.layers_.sensor_ranges().emg_rest_level
    quiet = trial.emg[200:260] * (0.5 * level / trial.emg[200:260].mean())
    emg = np.concatenate([trial.emg[:200], quiet, trial.emg[260:400]])
    acc = trial.acc[:400]
    force = [FORCE_STATES.index(s) for s in trial.force_state[:400]]
    force[200:260] = [0] * 60
    watch = tiny_controller.rest_watch_.start(level)
    host_lib.reset()
    resting, warming = [], []
    for t in range(400):
        want = watch.update(emg[t], force[t] != 0) or watch.resting
        rc, d = host_lib.step(emg[t], acc[t], force[t])
        assert rc == 0
        assert bool(d.resting) == want, t
        resting.append(want)
        warming.append("warming_up" in reason_names(d.reasons))
        if d.resting:
            assert host_lib.manifest["actuations"][d.actuation] == \
                tiny_controller.profile.rest_actuation and not d.safe
    assert 200 < resting.index(True) < 230 and not resting[-1]
    end = len(resting) - resting[::-1].index(True)
    assert warming[end] and not warming[end + 40]


def test_faults_fail_safe(tiny_controller, host_lib, held_out):
    trial = held_out[1]
    acts = host_lib.manifest["actuations"]
    safe = tiny_controller.profile.safe_actuation
    host_lib.reset()
    for t in range(150):
        host_lib.step(trial.emg[t], trial.acc[t], FORCE_STATES.index(trial.force_state[t]))
    emg, acc = np.array(trial.emg[150]), np.array(trial.acc[150])

    def step(e, a, f=1):
        rc, d = host_lib.step(e, a, f)
        assert d.safe and acts[d.actuation] == safe
        return rc, reason_names(d.reasons)

    bad = emg.copy()
    bad[4] = np.nan
    assert step(bad, acc) == (-1, {"nan_emg"})
    assert step(emg, [0.0, np.inf, 0.0]) == (-1, {"nan_acc"})
    assert step(emg, acc, 7) == (-2, {"unknown_force_state"})
    neg = emg.copy()
    neg[0] = -0.1
    assert step(neg, acc)[1] == {"implausible_emg"}
    assert step(np.zeros_like(emg), acc)[1] == {"stuck_emg"}
    for _ in range(3):
        host_lib.step(emg * 1.01, acc, 1)
    assert step(emg * 1.01, acc)[1] == {"stuck_emg"}  # the fourth identical frame
    assert step(trial.emg[151], acc + 5.0)[1] == {"implausible_acc"}  # a jump
    host_lib.step(trial.emg[152], trial.acc[152], 1)  # and back: a jump too
    # the session goes on: a good frame after the faults is decided normally
    rc, d = host_lib.step(trial.emg[153], trial.acc[153], 1)
    assert rc == 0 and not reason_names(d.reasons) & {"nan_emg", "implausible_acc"}
    assert d.adl >= 0 and d.subtask >= 0


@pytest.mark.parametrize("part, value", [("adl_tracker", "ADLHysteresis"),
                                         ("subtask_tracker", "SegmentTracker")])
def test_export_refuses_trackers_it_does_not_run(tiny_controller, tmp_path, part, value):
    import copy

    from shared_control import control
    from shared_control.device import export_controller
    from shared_control.errors import ModelFormatError

    ctl = copy.copy(tiny_controller)
    setattr(ctl, part + "_", getattr(control, value)())
    with pytest.raises(ModelFormatError, match=value):
        export_controller(ctl, tmp_path / "x")


def test_step_refuses_a_frame_of_the_wrong_shape(host_lib, held_out):
    """``HostLibrary.step`` copies the frames into its buffers: a scalar or a frame of the
    wrong length is an error, not a value broadcast over the channels."""
    trial = held_out[0]
    emg, acc = trial.emg[30], trial.acc[30]
    host_lib.reset()
    for bad in (1.0, emg[:-1], emg[None, :]):
        with pytest.raises(ValueError, match="shape"):
            host_lib.step(bad, acc, 0)
    with pytest.raises(ValueError, match="shape"):
        host_lib.step(emg, acc[:2], 0)
    # a list and float32 values are frames too
    rc, d = host_lib.step(list(emg), acc.astype(np.float32), 0)
    assert rc == 0 and d.actuation >= 0


def test_refill_frames_delay_a_new_adls_first_query_and_spread_its_refill(
        tiny_controller, tiny_profile, held_out, tmp_path):
    """With ``refill_frames``, the first query of a new ADL's classifier waits that many frames
    in Python and in C alike, and the C library counts the refill on the light frames in
    between: the query finds none of it left, and no frame counts all of it."""
    params = tiny_controller.get_params(deep=False)
    params.pop("profile")
    ctl = SharedController.from_layers(tiny_profile, tiny_controller.layers_,
                                       **(params | {"refill_frames": 6}))
    export_controller(ctl, tmp_path / "export")
    lib = HostLibrary(tmp_path / "export", tmp_path / "build")
    stream = _one_stream(held_out)
    same, _, _ = _compare(ctl, lib, [stream])
    assert same.mean() >= AGREEMENT, np.flatnonzero(~same)[:20]
    lib.reset()
    prev, change, spread = -1, None, 0
    for t in range(stream.emg.shape[0]):
        _, d = lib.step(stream.emg[t], stream.acc[t],
                        FORCE_STATES.index(stream.force_state[t]))
        pending = lib.stream_pending(0) + lib.stream_pending(1)
        if d.adl >= 0 and d.adl != prev and pending > 0 and t > 100:
            change, start, last = t, pending, pending
        elif change is not None and not d.work & 4:
            assert last - pending < start, t  # never the whole refill on one frame
            last = pending
        elif change is not None:
            assert t - change >= 6, "the new ADL's classifier answered within its refill"
            assert last == 0 and pending == 0, (t, last)
            spread, change = spread + 1, None
        prev = d.adl
    assert spread >= 1
