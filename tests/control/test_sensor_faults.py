"""Sustained sensor faults (issue 32, round two): each is flagged with its reason within 1 s.

Every stream is a held-out twin trial (trial 2, not seen by ``tiny_controller``): 60 clean
frames, then 400 faulty ones. A fault counts as flagged on a frame when the frame's reasons
hold the expected code; from the 21st faulty frame on, at least 95% of the frames must be.
The faults the checks do not reliably tell from the user's own signals (the accelerometer's
x and z axes swapped, the array shifted, reversed or permuted, EMG at 4x) only have to pass
without an exception here; docs/reliability.md gives what they cost
(``benchmarks/results/dead_channels.json``) and why no check of the window catches them
without false alarms on real recordings (``benchmarks/results/pattern_checks.json``).
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from shared_control.control import SharedController
from shared_control.control._sensors import DEAD_TOLERATED, SensorCheck, SensorRanges

N_CLEAN, N_FAULT, GRACE = 60, 400, 20


def _ch(e, cols, value):
    e = e.copy()
    e[:, cols] = value
    return e


# name -> (fault of (emg, acc, ranges, rng), the reasons any one of which flags it)
FAULTS = {
    "one channel stuck at a constant": (
        lambda e, a, r, g: (_ch(e, 7, e[:, 7].mean()), a), {"stuck_emg"}),
    "one dead channel": (lambda e, a, r, g: (_ch(e, 7, 0.0), a), {"dead_channel"}),
    "one dead channel, noise floor 1e-6": (
        lambda e, a, r, g: (_ch(e, 7, 1e-6 * g.random(len(e))), a), {"dead_channel"}),
    "as many dead channels as tolerated": (
        lambda e, a, r, g: (_ch(e, slice(3, 3 + DEAD_TOLERATED), 0.0), a), {"dead_channel"}),
    "one dead channel more than tolerated": (
        lambda e, a, r, g: (_ch(e, slice(3, 4 + DEAD_TOLERATED), 0.0), a), {"dead_emg"}),
    "half the channels dead": (lambda e, a, r, g: (_ch(e, slice(0, 30), 0.0), a),
                               {"dead_emg"}),
    "all but one channel zero": (lambda e, a, r, g: (_ch(e, slice(1, None), 0.0), a),
                                 {"dead_emg"}),
    "EMG near zero": (lambda e, a, r, g: (e * 0.01, a), {"dead_emg"}),
    "saturated at the training maximum": (
        lambda e, a, r, g: (np.full_like(e, r.emg_max / 1.5), a), {"saturated_emg"}),
    "saturated at 4.9x with noise": (
        lambda e, a, r, g: (4.9 * r.emg_max * (1 + 0.01 * g.standard_normal(e.shape)), a),
        {"saturated_emg", "implausible_emg"}),
    "frozen EMG with a 1e-9 dither": (
        lambda e, a, r, g: (np.tile(e[:1], (len(e), 1)) + 1e-9 * g.random(e.shape), a),
        {"stuck_emg"}),
    "uniform noise inside the range": (
        lambda e, a, r, g: (g.uniform(0.0, r.emg_max, e.shape), a),
        {"emg_pattern", "implausible_emg"}),
    "accelerometer frozen": (lambda e, a, r, g: (e, np.tile(a[:1], (len(a), 1))),
                             {"stuck_acc"}),
    "accelerometer all zero": (lambda e, a, r, g: (e, np.zeros_like(a)), {"acc_gravity"}),
    "accelerometer at 2x": (lambda e, a, r, g: (e, 2.0 * a), {"acc_gravity"}),
    "accelerometer sign flipped": (lambda e, a, r, g: (e, -a), {"acc_posture"}),
}

# Measured, not asserted (see the module docstring and docs/reliability.md).
MEASURED = {
    "channels reversed": lambda e, a, r, g: (e[:, ::-1], a),
    "channels permuted": lambda e, a, r, g: (e[:, g.permutation(e.shape[1])], a),
    "EMG at 4x": lambda e, a, r, g: (4.0 * e, a),
    "accelerometer x and z swapped": lambda e, a, r, g: (e, a[:, [2, 1, 0]]),
    "array shifted by one electrode": lambda e, a, r, g: (np.roll(e, 1, axis=1), a),
}


def _stream(ctrl, trial, fault=None, seed=0):
    """Decisions of the first N_CLEAN frames of ``trial`` clean, then N_FAULT faulty ones."""
    emg, acc = np.asarray(trial.emg, float), np.asarray(trial.acc, float)
    n = min(trial.n_frames, N_CLEAN + N_FAULT)
    if fault is not None:
        e, a = fault(emg[N_CLEAN:n].copy(), acc[N_CLEAN:n].copy(),
                     ctrl.layers_.sensor_ranges(), np.random.default_rng(seed))
        emg, acc = np.r_[emg[:N_CLEAN], e], np.r_[acc[:N_CLEAN], a]
    s = ctrl.session()
    return [s.step(emg[i], acc[i], str(trial.force_state[i]), timestamp_s=i * 0.05)
            for i in range(n)]


def _share(decisions, reasons):
    return float(np.mean([bool(reasons & set(d.reasons)) for d in decisions]))


@pytest.fixture(scope="module")
def held_out(tiny_twin):
    return list(tiny_twin.select(trials=[2]).trials)


@pytest.mark.parametrize("name", sorted(FAULTS))
def test_a_sustained_fault_is_flagged_within_one_second(tiny_controller, held_out, name):
    fault, reasons = FAULTS[name]
    for trial in held_out:
        ds = _stream(tiny_controller, trial, fault)
        late = ds[N_CLEAN + GRACE:]
        assert len(late) >= 300
        share = _share(late, reasons)
        assert share >= 0.95, (name, trial.adl, share)
        if reasons == {"dead_channel"}:
            # degraded, not stopped: the warning rides on decisions that still act
            assert not all(d.safe for d in late), (name, trial.adl)
        else:
            assert all(d.safe for d in late if reasons & set(d.reasons)), (name, trial.adl)


@pytest.mark.parametrize("name", sorted(MEASURED))
def test_the_faults_the_checks_cannot_tell_never_raise(tiny_controller, held_out, name):
    for trial in held_out:
        ds = _stream(tiny_controller, trial, MEASURED[name])
        assert len(ds) == min(trial.n_frames, N_CLEAN + N_FAULT)
        assert all(d.actuation for d in ds)


def test_a_clean_held_out_trial_is_never_flagged(tiny_controller, held_out):
    new = {"dead_channel", "dead_emg", "saturated_emg", "emg_pattern", "stuck_acc",
           "acc_gravity", "acc_posture", "stuck_emg", "implausible_emg", "implausible_acc"}
    for trial in held_out:
        s = tiny_controller.session()
        flagged = [i for i in range(trial.n_frames)
                   if new & set(s.step(trial.emg[i], trial.acc[i], str(trial.force_state[i]),
                                       timestamp_s=i * 0.05).reasons)]
        assert flagged == [], (trial.adl, flagged[:5])


def test_a_resting_arm_between_activities_is_never_flagged(tiny_controller):
    # A continuous twin session: the held-out activities with rests and idle movements
    # between them, whose EMG falls far below anything of the training trials; the resting
    # arm must not read as dead, stuck or misplaced channels (it rests, docs/control.md).
    from shared_control.data.synthetic import generate_sessions

    new = {"dead_channel", "dead_emg", "saturated_emg", "emg_pattern", "stuck_acc",
           "acc_gravity", "acc_posture", "stuck_emg", "implausible_emg", "implausible_acc"}
    session = generate_sessions(tiny_controller.profile, n_subjects=1, n_sessions=1, seed=0,
                                first_trial=2, adls=["open_jar", "drink_from_cup"])[0]
    s = tiny_controller.session()
    rest = session.rest
    flagged, resting = [], 0
    for i in range(session.n_frames):
        fs = "no_contact" if rest[i] else str(session.force_state[i])
        d = s.step(session.emg[i], session.acc[i], fs, timestamp_s=i * 0.05)
        if new & set(d.reasons):
            flagged.append(i)
        resting += bool(rest[i] and d.resting)
    assert flagged == [], flagged[:5]
    assert resting > 0.5 * rest.sum()  # and it did rest


def test_the_checks_recover_after_the_fault(tiny_controller, held_out):
    trial = held_out[0]
    emg, acc = np.asarray(trial.emg, float), np.asarray(trial.acc, float)
    s = tiny_controller.session()
    out = []
    for i in range(min(trial.n_frames, 500)):
        e = emg[i] * 0.01 if 100 <= i < 200 else emg[i]  # 5 s near zero, then clean again
        out.append(s.step(e, acc[i], str(trial.force_state[i]), timestamp_s=i * 0.05))
    assert all("dead_emg" in d.reasons for d in out[120:200])
    assert not any("dead_emg" in d.reasons for d in out[215:])


def test_reset_forgets_the_windows(tiny_controller, held_out):
    trial = held_out[0]
    s = tiny_controller.session()
    for i in range(30):
        s.step(np.zeros(trial.emg.shape[1]) + 1e-6, trial.acc[i], "no_contact")
    s.reset()
    ds = [s.step(trial.emg[i], trial.acc[i], str(trial.force_state[i])) for i in range(30)]
    assert not any({"dead_emg", "stuck_emg"} & set(d.reasons) for d in ds)


def test_the_statistics_are_saved_and_an_old_model_runs_without_them(
        tiny_controller, held_out, tmp_path):
    tiny_controller.save(tmp_path / "m")
    back = SharedController.load(tmp_path / "m")
    r = back.layers_.sensor_ranges()
    assert r.signals is not None
    assert r == tiny_controller.layers_.sensor_ranges()
    # the model of tests/control/data, saved before the windowed checks: frame checks only
    old = SharedController.load(Path(__file__).parent / "data" / "model_a2f0904")
    assert old.layers_.sensor_ranges().signals is None
    run = SensorCheck().start(old.layers_.sensor_ranges())
    assert all(run.emg(np.full(old.layers_.n_emg_channels, 0.02) * (1 + 0.1 * k)) == ""
               for k in range(20))


_RESULTS = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "dead_channels.json"


def test_the_dead_channel_tolerance_follows_its_measured_rule():
    """``DEAD_TOLERATED`` is the largest measured count of dead channels whose every draw,
    acting without them on twin seed 0, keeps the per-frame accuracy within 1 point of the
    clean stream's and the harmful frames at most twice its (benchmarks/dead_channels.py)."""
    res = json.loads(_RESULTS.read_text())
    table = res["table"]
    clean = table["clean"]
    chosen = 0
    for k in sorted({r["n_dead"] for r in table.values() if r["kind"] == "dead"}):
        rows = [r for r in table.values()
                if r["kind"] == "dead" and r["n_dead"] == k and r["mode"] == "acting"]
        assert len(rows) >= 2, k
        if not all(r["accuracy"] >= clean["accuracy"] - 0.01
                   and r["harmful_frames"] <= 2 * clean["harmful_frames"] for r in rows):
            break
        chosen = k
    assert res["dead_tolerated_shipped"] == DEAD_TOLERATED
    assert chosen == DEAD_TOLERATED, (chosen, DEAD_TOLERATED)
    # and above it the shipped controller fails safe on (nearly) every frame
    above = [r for r in table.values() if r["kind"] == "dead" and r["mode"] == "shipped"]
    assert above and all(r["safe_share"] > 0.99 and r["harmful_frames"] == 0 for r in above)


_FLEX = Path(__file__).resolve().parents[3] / "shared" / "data" / "flexemg"


@pytest.mark.slow
@pytest.mark.skipif(not _FLEX.is_dir(), reason="no flexemg recordings")
def test_no_false_alarm_on_the_real_flexemg_recordings():
    """The windowed EMG checks fitted on the gesture frames of 001-Session1Train (as ``fit``
    sees activities) flag at most 0.2% of the used frames (rest included) of its three test
    sessions: measured 8 of 4,500, all rest frames (``implausible_emg``, a quarter of the
    channels above twice their top), none from the pattern or dead / stuck checks."""
    from shared_control.data import load_flexemg

    train = load_flexemg(_FLEX / "001-Session1Train", normalization="none")
    rng = np.random.default_rng(0)
    segs = []
    for t in train.trials:
        e = t.emg[t.labels != "rest"]
        # no accelerometer in flexemg: gravity with sensor noise, for the fit only
        segs.append(SimpleNamespace(emg=e, acc=[0, 0, 1] + 0.01 * rng.standard_normal(
            (len(e), 3)), n_frames=len(e)))
    ranges = SensorRanges.of(segs)
    assert ranges.signals is not None
    flagged = total = 0
    for name in ("001-Session1Test", "001-Session2Test", "001-Session3Test"):
        for t in load_flexemg(_FLEX / name, normalization="none").trials:
            run = SensorCheck().start(ranges)
            for e, used in zip(t.emg, t.used, strict=True):
                v = np.asarray(e, dtype=np.float64)
                run._emg_frame(v)  # the frame checks of round one are not measured here
                why = run._emg_window(v)
                if used:
                    total += 1
                    flagged += bool(why)
    assert total > 1000
    assert flagged <= 0.002 * total, f"{flagged} of {total} real frames flagged"
