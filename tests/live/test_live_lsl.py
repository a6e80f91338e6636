"""``stream`` and ``live`` over LSL, each test in a network namespace of its own (conftest)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from shared_control.cli import main
from shared_control.control import replay
from shared_control.data import Dataset
from shared_control.live import load_recording, replay_recording

pytest.importorskip("pylsl", reason="pylsl is not installed")

from _scenario import FAULT_AT, JUMP_BACK_S, NAN_FRAMES, STALL_S


def _result(work):
    return json.loads((work / "result.json").read_text(encoding="utf-8"))


def _ran(p, work):
    assert p.returncode == 0, p.stderr[-3000:]
    return _result(work)


def _dicts(decisions):
    return [d.to_dict() for d in decisions]


def test_stream_then_live_decides_frame_by_frame_as_run_replay(scenario, live_files,
                                                               tiny_controller):
    p, work = scenario("equivalence")
    r = _ran(p, work)
    assert r["stream_rc"] == 0, r["stream_stderr"][-2000:]
    assert r["live_rc"] == 0, r["live_stderr"][-2000:]
    trial = Dataset.load(live_files[1]).trials[0]
    expected = _dicts(replay(tiny_controller, trial))  # what `run --replay` steps
    rec = load_recording(work / "rec.h5")
    got = _dicts(rec.decisions)
    assert len(got) == trial.n_frames
    first_bad = next((i for i, (a, b) in enumerate(zip(expected, got, strict=True)) if a != b),
                     None)
    assert first_bad is None, (first_bad, expected[first_bad], got[first_bad])
    assert sum(not d["safe"] for d in got) > 0  # the comparison is not of safe decisions only
    # --truth: every printed decision carries its frame's label
    lines = r["live_stdout"].splitlines()
    assert len(lines) == trial.n_frames
    assert all(ln.endswith(f"| true {trial.adl} {trial.subtask[int(ln.split()[0])]}")
               for ln in lines)
    # the recording is a dataset file: `run --replay` on it reproduces the live decisions
    ds = Dataset.load(work / "rec.h5")
    assert len(ds) == 1 and ds.trials[0].n_frames == trial.n_frames
    assert _dicts(replay(tiny_controller, ds.trials[0])) == got
    assert main(["run", "--model", str(live_files[0]), "--replay", str(work / "rec.h5"),
                 "--every", "100000"]) == 0  # the command reads it (labels are valid)
    assert _dicts(replay_recording(tiny_controller, rec)) == got
    # closed cleanly: the dataset file was rewritten with its checksums
    with h5py.File(work / "rec.h5", "r") as f:
        assert "sha256" in f.attrs
    # the raw streams are there with their LSL timestamps
    x, t = rec.streams["emg"]
    assert x.shape == (trial.n_frames, trial.emg.shape[1]) and (t[1:] > t[:-1]).all()


def test_markers_label_the_recording_so_adapt_takes_it(scenario, live_files):
    p, work = scenario("markers")
    r = _ran(p, work)
    assert r["stream_rc"] == 0, r["stream_stderr"][-2000:]
    assert r["live_rc"] == 0, r["live_stderr"][-2000:]
    trial = Dataset.load(live_files[1]).trials[0]
    ds = Dataset.load(work / "rec.h5")
    got = ds.trials[0]
    assert ds.meta["labels"] == "markers" and got.adl == trial.adl
    # each frame carries the label its marker gave (published at the frame's timestamp)
    assert list(got.subtask) == list(trial.subtask)
    assert (np.diff(got.segment) >= 0).all()
    # labelled, the recording recalibrates a saved model as any trial would
    from shared_control.control import SharedController

    ctrl = SharedController.load(live_files[0])
    ctrl.adapt(ds)
    assert ctrl.session().step(got.emg[0], got.acc[0], "no_contact").frame == 0


def test_wrong_channel_count_exits_2_naming_the_stream_and_both_counts(scenario,
                                                                       tiny_controller):
    p, work = scenario("mismatch")
    r = _ran(p, work)
    assert r["live_rc"] == 2
    line = r["live_stderr"].strip().splitlines()[-1]
    n = tiny_controller.n_emg_channels_
    assert "tEMG" in line and f"{r['n_emg']} channels" in line and f"expects {n}" in line
    assert not (work / "rec.h5").exists()  # nothing started


def _recovered_after(decisions, start):
    return any(not d.safe for d in decisions[start:])


def test_stream_stall_gives_safe_actuation_then_recovers(scenario, tiny_controller):
    p, work = scenario("stall")
    r = _ran(p, work)
    assert r["live_rc"] == 0
    rec = load_recording(work / "rec.h5")
    n = len(rec.decisions)
    assert n == r["n_frames"]
    idx = rec.frames["index"]
    gap = round(STALL_S * rec.frame_rate_hz)
    # the frames after the stall sit 2 s later on the grid, not shifted back onto it
    assert idx[FAULT_AT] - idx[FAULT_AT - 1] == gap + 1
    assert "missing_frames" in rec.decisions[FAULT_AT].reasons
    # the hand got the safe actuation while the stream was silent (and the event says so)
    stalls = [e for e in rec.events if e[1].startswith("no frame for")]
    assert len(stalls) == 1
    arrived = rec.frames["arrived_s"]
    assert arrived[FAULT_AT - 1] < arrived[FAULT_AT]
    assert _recovered_after(rec.decisions, FAULT_AT + 1)
    assert _dicts(replay_recording(tiny_controller, rec)) == _dicts(rec.decisions)


def test_clock_jumping_back_restarts_the_windows_and_recovers(scenario):
    # (with --hand sim: the MuJoCo hand is driven every frame)
    p, work = scenario("jump")
    r = _ran(p, work)
    assert r["live_rc"] == 0
    rec = load_recording(work / "rec.h5")
    assert len(rec.decisions) == r["n_frames"]
    assert any("went back" in e[1] for e in rec.events)
    idx = rec.frames["index"]
    assert (idx[1:] > idx[:-1]).all()  # never a frame twice or backwards
    assert idx[FAULT_AT] - idx[FAULT_AT - 1] > 100  # more than a window: the windows restart
    assert rec.decisions[FAULT_AT].safe
    assert abs(rec.frames["lsl_time_s"][FAULT_AT] - rec.frames["lsl_time_s"][FAULT_AT - 1]
               + JUMP_BACK_S) < 1.0
    assert _recovered_after(rec.decisions, FAULT_AT + 1)


def test_nan_samples_give_safe_decisions_then_recover(scenario):
    p, work = scenario("nan")
    _ran(p, work)
    rec = load_recording(work / "rec.h5")
    bad = rec.decisions[FAULT_AT:FAULT_AT + NAN_FRAMES]
    assert all(d.safe and "nan_emg" in d.reasons for d in bad)
    assert not rec.decisions[FAULT_AT - 1].safe or "nan_emg" not in rec.decisions[FAULT_AT - 1]
    assert _recovered_after(rec.decisions, FAULT_AT + NAN_FRAMES)
    # the dataset file holds finite frames only, and still loads
    ds = Dataset.load(work / "rec.h5")
    assert ds.trials[0].n_frames == len(rec.decisions)
    try:
        import rerun  # noqa: F401
    except ImportError:
        return
    assert (work / "rec.rrd").stat().st_size > 10_000  # --view --view-save wrote the view


def test_hand_that_stops_answering_does_not_stop_the_session(scenario):
    p, work = scenario("mute", timeout=150)
    r = _ran(p, work)
    assert r["live_rc"] == 0
    rec = load_recording(work / "rec.h5")
    assert len(rec.decisions) == r["n_frames"]  # every frame decided while the hand was mute
    err = p.stderr
    assert "the hand does not answer" in err and "answers again" in err
    # the session ends with the safe posture on the hand
    assert r["commands"][-1] == ["S", r["safe_angles"]]


def test_sigterm_mid_session_sends_safe_posture_closes_the_file_and_exits_0(scenario):
    p, work = scenario("sigterm", timeout=150)
    r = _ran(p, work)
    assert r["live_rc"] == 0, r["live_stderr"][-2000:]
    assert r["commands"][-1] == ["S", r["safe_angles"]]
    ds = Dataset.load(work / "rec.h5")
    rec = load_recording(work / "rec.h5")
    assert 0 < ds.trials[0].n_frames == len(rec.decisions) < r["n_frames"]
    with h5py.File(work / "rec.h5", "r") as f:
        assert "sha256" in f.attrs  # closed, not cut off


@pytest.mark.parametrize("bad", ["", "a'b"])
def test_unusable_stream_names_are_refused(bad):
    from shared_control.live import StreamError, open_stream

    with pytest.raises(StreamError, match="not a usable stream name"):
        open_stream("emg", "--emg", bad, wait_s=0.1, n_channels=4, frame_rate_hz=20.0)


def test_pressure_stream_calibrated_then_read_as_force_states(scenario, live_files):
    p, work = scenario("pressure")
    r = _ran(p, work)
    assert r["calibrate_rc"] == 0 and r["live_rc"] == 0, p.stderr[-2000:]
    cal = json.loads((work / "cal.json").read_text(encoding="utf-8"))
    assert 0.0 < cal["touch_n"] < 1.0 < cal["grip_n"] <= 6.0  # between the published levels
    rec = load_recording(work / "rec.h5")
    truth = Dataset.load(live_files[1]).trials[0].force_state
    got = rec.frames["force_state"]
    assert len(got) == len(truth)
    agree = sum(a == b for a, b in zip(got, truth, strict=True)) / len(truth)
    assert agree > 0.9, agree
