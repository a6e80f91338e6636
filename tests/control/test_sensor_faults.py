"""Sustained sensor faults (issue 32, round two): each is flagged with its reason within 1 s.

Every stream is a held-out twin trial (trial 2, not seen by ``tiny_controller``): 60 clean
frames, then 400 faulty ones. A fault counts as flagged on a frame when the frame's reasons
hold the expected code; from the 21st faulty frame on, at least 95% of the frames must be.
A moved array (reversed, shifted, permuted) is ``emg_placement`` and EMG at 6x is
``emg_gain``; both read only windows of clear activity (``ACTIVITY_FROM_REST`` x the rest
level), the first waits for ``PLACEMENT_FRAMES`` (30) of them, the second for a 2 s statistic
and 10 frames above its limit. They are asserted from the frame by which the faulty stream has
given them that much clear activity, plus the grace (``_ready``): a gentle stretch of an
activity, too quiet to read, delays them (the held-out drink_from_cup trial by about 6 s).
EMG at 4x and the accelerometer's x and z axes swapped at frame 60 are told in the frame
after it by their steps (``gain_steps``, ``mounting_steps``): these onsets make one. The same
faults coming on over several frames (a gain rising over 2 s, a swap blended over 5 frames)
make no step and only have to pass without an exception here (a swap from the stream's start,
and one told at a rest: ``test_mounting.py``); docs/reliability.md gives how often the steps
tell an onset (``benchmarks/results/gain_steps.json``, ``mounting_check.json``), what the
faults cost (``dead_channels.json``) and how often the activity checks flag them in
continuous sessions (``placement_limits.json``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from shared_control.control import SharedController
from shared_control.control import _sensors as sensors
from shared_control.control._sensors import (
    ACTIVITY_FROM_REST,
    DEAD_TOLERATED,
    GAIN_EXIT,
    GAIN_FRAMES,
    GAIN_MARGIN,
    GAIN_PERSIST,
    PLACEMENT_EXIT,
    PLACEMENT_FAST_FACTOR,
    PLACEMENT_FAST_FRAMES,
    PLACEMENT_FRAMES,
    PLACEMENT_QUANTILE,
    SensorCheck,
    SensorRanges,
    SignalStats,
)
from shared_control.data import load_flexemg
from shared_control.data.synthetic import generate_sessions
from shared_control.errors import ModelFormatError

N_CLEAN, N_FAULT, GRACE = 60, 400, 20
#: Faults whose check reads only clear activity: the clear-activity frames it needs first.
NEEDS_ACTIVITY = {"channels reversed": PLACEMENT_FRAMES, "channels permuted": PLACEMENT_FRAMES,
                  "array shifted by one electrode": PLACEMENT_FRAMES,
                  "EMG at 6x": GAIN_FRAMES + GAIN_PERSIST}


def _ready(ctrl, trial, need):
    """The first faulty frame by which ``need`` frames of the fault's stream had a 10-frame
    mean level of clear activity (the level is the clean one's: a gain fault reaches it
    sooner), plus GRACE."""
    emg = np.asarray(trial.emg, float)[:N_CLEAN + N_FAULT]
    c = np.cumsum(np.r_[0.0, emg.mean(axis=1)])
    level = np.r_[np.zeros(9), (c[10:] - c[:-10]) / 10]
    clear = np.flatnonzero(level[N_CLEAN:] >= ACTIVITY_FROM_REST
                           * ctrl.layers_.sensor_ranges().emg_rest_level)
    return int(clear[need - 1]) + GRACE if len(clear) >= need else N_FAULT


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
    "channels reversed": (lambda e, a, r, g: (e[:, ::-1], a), {"emg_placement"}),
    "channels permuted": (lambda e, a, r, g: (e[:, g.permutation(e.shape[1])], a),
                          {"emg_placement"}),
    "array shifted by one electrode": (lambda e, a, r, g: (np.roll(e, 1, axis=1), a),
                                       {"emg_placement"}),
    "EMG at 6x": (lambda e, a, r, g: (6.0 * e, a), {"emg_gain"}),
    # told by their steps at this onset (frame 60 of the held-out trials)
    "EMG at 4x": (lambda e, a, r, g: (4.0 * e, a), {"emg_gain"}),
    "accelerometer x and z swapped": (lambda e, a, r, g: (e, a[:, [2, 1, 0]]),
                                      {"acc_mounting"}),
}


def _ramp(n: int, frames: int) -> np.ndarray:
    """0 .. 1 over ``frames`` frames, then 1, as a column for ``n`` frames."""
    return np.minimum(np.arange(1, n + 1) / frames, 1.0)[:, None]


# Measured, not asserted (see the module docstring and docs/reliability.md).
MEASURED = {
    "EMG gain rising to 4x over 2 s": lambda e, a, r, g: (e * (1.0 + 3.0 * _ramp(len(e), 40)),
                                                          a),
    "accelerometer x and z swapped over 5 frames": lambda e, a, r, g: (
        e, a + _ramp(len(a), 5) * (a[:, [2, 1, 0]] - a)),
}

#: The reasons of the windowed checks: none may fire on a clean stream.
WINDOWED = {"dead_channel", "dead_emg", "saturated_emg", "emg_pattern", "emg_placement",
            "emg_gain", "acc_mounting",
            "stuck_acc", "acc_gravity", "acc_posture", "stuck_emg", "implausible_emg",
            "implausible_acc"}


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
        start = (_ready(tiny_controller, trial, NEEDS_ACTIVITY[name])
                 if name in NEEDS_ACTIVITY else GRACE)
        late = ds[N_CLEAN + start:]
        assert len(late) >= 200, (name, trial.adl, start)
        share = _share(late, reasons)
        assert share >= 0.95, (name, trial.adl, share)
        if reasons == {"dead_channel"}:
            # degraded, not stopped: the warning rides on decisions that still act, and the
            # array checks read the live channels only (a dead one says nothing of placement)
            assert not all(d.safe for d in late), (name, trial.adl)
            assert not any({"emg_placement", "emg_gain"} & set(d.reasons)
                           for d in ds), (name, trial.adl)
        else:
            assert all(d.safe for d in late if reasons & set(d.reasons)), (name, trial.adl)


@pytest.mark.parametrize("name", sorted(MEASURED))
def test_the_faults_the_checks_cannot_tell_never_raise(tiny_controller, held_out, name):
    for trial in held_out:
        ds = _stream(tiny_controller, trial, MEASURED[name])
        assert len(ds) == min(trial.n_frames, N_CLEAN + N_FAULT)
        assert all(d.actuation for d in ds)


def test_a_clean_held_out_trial_is_never_flagged(tiny_controller, held_out):
    new = WINDOWED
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
    new = WINDOWED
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


def test_a_moved_array_stays_flagged_through_a_rest_and_reset_clears_it(
        tiny_controller, held_out):
    trial = held_out[0]
    emg, acc = np.asarray(trial.emg, float), np.asarray(trial.acc, float)
    s = tiny_controller.session()
    out = [s.step(emg[i, ::-1], acc[i], "no_contact", timestamp_s=i * 0.05)
           for i in range(200)]
    assert "emg_placement" in out[-1].reasons
    # a rest (below the level the shape is read at) does not move the array back
    quiet = [s.step(emg[i, ::-1] * 0.02, acc[i], "no_contact", timestamp_s=(200 + i) * 0.05)
             for i in range(40)]
    assert all("emg_placement" in d.reasons for d in quiet[5:])
    s.reset()
    after = [s.step(emg[i], acc[i], "no_contact", timestamp_s=i * 0.05)
             for i in range(3 * PLACEMENT_FRAMES)]
    assert not any("emg_placement" in d.reasons for d in after)


def _clear_windows(ctrl, emg):
    """Per frame: how many 10-frame windows of clear activity the stream has given so far."""
    c = np.cumsum(np.r_[0.0, np.asarray(emg, float).mean(axis=1)])
    level = np.r_[np.zeros(9), (c[10:] - c[:-10]) / 10]
    return np.cumsum(level >= ACTIVITY_FROM_REST * ctrl.layers_.sensor_ranges().emg_rest_level)


def test_a_reversed_array_is_told_by_the_fast_tier(tiny_controller, held_out):
    """A reversed array, far beyond the limit from its first windows, is flagged once
    PLACEMENT_FAST_FRAMES windows of clear activity are read, before the sustained rule
    has its PLACEMENT_FRAMES; never before."""
    assert PLACEMENT_FAST_FRAMES < PLACEMENT_FRAMES and PLACEMENT_FAST_FACTOR > 1.0
    trial = held_out[0]
    emg, acc = np.asarray(trial.emg, float), np.asarray(trial.acc, float)
    s = tiny_controller.session()
    flags = [bool("emg_placement" in s.step(emg[i, ::-1], acc[i], "no_contact",
                                            timestamp_s=i * 0.05).reasons)
             for i in range(200)]
    first = flags.index(True)
    read = _clear_windows(tiny_controller, emg)
    assert PLACEMENT_FAST_FRAMES <= read[first] < PLACEMENT_FRAMES, (first, read[first])
    assert all(flags[first:])


def test_the_placement_check_recovers_once_the_array_is_back(tiny_controller, held_out):
    trial = held_out[0]
    emg, acc = np.asarray(trial.emg, float), np.asarray(trial.acc, float)
    n = min(trial.n_frames, 460)
    s = tiny_controller.session()
    out = [s.step(emg[i, ::-1] if 60 <= i < 260 else emg[i], acc[i],
                  str(trial.force_state[i]), timestamp_s=i * 0.05) for i in range(n)]
    assert all("emg_placement" in d.reasons for d in out[120:260])
    assert not any("emg_placement" in d.reasons for d in out[300:])


def test_the_statistics_are_saved_and_an_old_model_runs_without_them(
        tiny_controller, held_out, tmp_path):
    tiny_controller.save(tmp_path / "m")
    back = SharedController.load(tmp_path / "m")
    r = back.layers_.sensor_ranges()
    assert r.signals is not None and r.signals.shapes is not None
    assert r.signals.shapes.dtype == np.float32 and len(r.signals.shapes) <= 2000
    assert r == tiny_controller.layers_.sensor_ranges()
    # statistics saved before the placement references (version 1): that check is off
    meta, arrays = r.signals.to_state()
    old_meta = {k: v for k, v in meta.items() if k != "shape_limit"} | {"version": 1}
    old_arrays = {k: v for k, v in arrays.items() if k != "shapes"}
    v1 = SignalStats.from_state(old_meta, old_arrays)
    assert v1.shapes is None and v1.shape_limit is None
    trial = held_out[0]
    run = SensorCheck().start(SensorRanges(r.emg_max, r.acc_abs_max, r.acc_step_max,
                                           r.emg_rest_level, v1))
    assert not any("emg_placement" in run.emg(np.asarray(e[::-1], float))
                   for e in trial.emg[:300])
    # the model of tests/control/data, saved before the windowed checks: frame checks only
    old = SharedController.load(Path(__file__).parent / "data" / "model_a2f0904")
    assert old.layers_.sensor_ranges().signals is None
    run = SensorCheck().start(old.layers_.sensor_ranges())
    assert all(run.emg(np.full(old.layers_.n_emg_channels, 0.02) * (1 + 0.1 * k)) == ""
               for k in range(20))


def test_the_gain_check_is_saved_kept_through_a_rest_and_cleared_by_reset(
        tiny_controller, held_out, tmp_path):
    r = tiny_controller.layers_.sensor_ranges()
    assert r.signals.gain_limit is not None
    meta, arrays = r.signals.to_state()
    assert meta["version"] == 4 and SignalStats.from_state(meta, arrays) == r.signals
    # statistics saved before the gain limit (version 2): emg_gain is off
    old = SignalStats.from_state({k: v for k, v in meta.items() if k != "gain_limit"}
                                 | {"version": 2},
                                 {k: v for k, v in arrays.items() if k != "start_posture"})
    assert old.gain_limit is None and old.shapes is not None
    trial = held_out[0]
    emg = 6.0 * np.asarray(trial.emg, float)
    run = SensorCheck().start(SensorRanges(r.emg_max, r.acc_abs_max, r.acc_step_max,
                                           r.emg_rest_level, old))
    assert not any("emg_gain" in run.emg(e) for e in emg[:200])
    run = SensorCheck().start(r)
    out = [run.emg(e) for e in emg[:200]]
    assert "emg_gain" in out[-1]
    # a rest (below the level the gain is read at) does not set the gain right
    assert all("emg_gain" in run.emg(e * 0.01) for e in emg[200:240])
    run.reset()
    assert not any("emg_gain" in run.emg(e) for e in np.asarray(trial.emg, float)[:200])
    for bad in (float("nan"), "1", None):
        with pytest.raises(ModelFormatError, match="gain_limit"):
            SignalStats.from_state({**meta, "gain_limit": bad}, arrays)


def test_bad_placement_fields_are_refused_naming_them(tiny_controller):
    meta, arrays = tiny_controller.layers_.sensor_ranges().signals.to_state()
    bad = {
        "shape_limit": ({**meta, "shape_limit": -1.0}, arrays),
        "shape_limit missing": ({k: v for k, v in meta.items() if k != "shape_limit"},
                                arrays),
        "shapes": (meta, {**arrays, "shapes": arrays["shapes"][:, :3]}),
        "shapes missing": (meta, {k: v for k, v in arrays.items() if k != "shapes"}),
        "shapes NaN": (meta, {**arrays, "shapes": np.full_like(arrays["shapes"], np.nan)}),
        "shapes float64": (meta, {**arrays, "shapes": arrays["shapes"].astype(np.float64)}),
    }
    for case, (m, a) in bad.items():
        with pytest.raises(ModelFormatError, match="shape"):
            SignalStats.from_state(m, a)
        assert case  # the case that did not raise is named by pytest's traceback


def test_one_training_trial_still_gives_a_placement_limit(held_out):
    # no other trial to leave out: contiguous blocks of the one trial stand in for trials
    t = held_out[0]
    seg = SimpleNamespace(emg=np.asarray(t.emg, float), acc=np.asarray(t.acc, float),
                          n_frames=t.n_frames)
    st = SignalStats.of([seg])
    assert st is not None and st.shapes is not None
    assert 0 < st.shape_limit < 1.0  # log mV: a distance, not the fallback of no limit
    level = np.log(np.maximum(np.asarray(t.emg[100:110], float).mean(axis=0), 1e-9))
    assert st.shape_distance(level) <= st.shape_limit < st.shape_distance(level[::-1])


def test_the_placement_limit_lies_between_the_clean_and_the_moved_distance(tiny_twin):
    """The fitted ``shape_limit`` is the geometric mean of the clean distance (held-out
    training windows) and the moved one (the training windows shifted by one electrode),
    never below the clean one."""
    assert sensors._placement_limit(0.2, 0.8) == pytest.approx(0.4)
    assert sensors._placement_limit(0.2, 0.1) == pytest.approx(0.2)  # a shift no farther
    trials = list(tiny_twin.select(trials=[0, 1]).trials)
    st = SensorRanges.of(trials).signals
    segs = [s for s in sensors._segments(trials) if s.n_frames >= sensors.SIGNAL_WINDOW_FRAMES]
    _, logs, groups = sensors._training_logs(segs, sensors.SIGNAL_WINDOW_FRAMES)
    ref, clean, moved = sensors._placement_fit(logs, groups)
    assert np.array_equal(ref.astype(np.float32), st.shapes)
    assert 0 < clean < moved  # a 59-electrode twin array: a shift is farther than a new trial
    assert st.shape_limit == pytest.approx(math.sqrt(clean * moved))
    assert clean < st.shape_limit < moved


_LIMITS = (Path(__file__).resolve().parents[2] / "benchmarks" / "results"
           / "placement_limits.json")


def test_the_placement_limit_follows_its_measured_rule():
    """On twin seed 0 and flexemg 001 (benchmarks/placement_limits.py), the shipped limit
    flags no clean frame of the twin sessions (difficulties 1.0 and 1.5) or flexemg Sessions
    1-2, at least 98% of a moved twin array's activity frames at 1.0 (at 1.5 a shift by one
    electrode of user S1 on only 68%: docs/reliability.md), and flexemg Session 3 (the array
    elsewhere) as the clean distance does; fixed margins on the clean distance lose the
    shifted array."""
    res = json.loads(_LIMITS.read_text())
    assert res["seed"] == 0
    assert res["shipped"]["placement"] == (f"{PLACEMENT_FRAMES}/{PLACEMENT_QUANTILE}/"
                                           f"{PLACEMENT_EXIT}/{ACTIVITY_FROM_REST}")
    table = res["limit_table"]
    shipped = [k for k, r in table.items() if r["shipped"]]
    assert shipped == ["geometric"] == [res["shipped"]["placement_limit"]]
    row = table["geometric"]
    assert row["false_alarm_frames"] == 0 and row["flexemg_false_alarm_frames"] == 0
    twin = [u for u in res["users"] if not u["subject"].startswith("flexemg")]
    assert {u["difficulty"] for u in twin} == {1.0, 1.5}
    for u in twin:
        shares = {k: v["flagged_share"] for k, v in u["limit_rows"]["geometric"].items()
                  if k != "clean"}
        low = 0.98 if u["difficulty"] == 1.0 or u["subject"] != "S1 at 1.5" else 0.65
        assert min(shares.values()) >= low, (u["subject"], shares)
    s3 = "flexemg 001-Session3Test clean flagged"
    assert row[s3] >= table["headroom 0"][s3] > 0
    assert all(table[f"margin {m}"]["flagged_share_min"]["shifted"] < 0.98
               for m in (1.1, 1.2, 1.3, 1.5))


def test_the_placement_fast_tier_follows_its_measured_rule():
    """The fast tier is the setting benchmarks/placement_limits.py chose on twin seed 0 and
    flexemg 001 (``fast_chosen``): no clean frame flagged on either, as the next smaller factor
    with as many windows, no moved share lost, and a reversed array flagged sooner than by the
    sustained rule alone; the smallest factors of the grid false-alarm."""
    res = json.loads(_LIMITS.read_text())
    key = f"{PLACEMENT_FAST_FRAMES}/{PLACEMENT_FAST_FACTOR:g}"
    assert res["fast_chosen"] == res["shipped"]["placement_fast"] == key
    table = res["fast_table"]
    row, none = table[key], table["none"]
    assert row["shipped"] and row["false_alarm_frames"] == 0
    assert row["flexemg_false_alarm_frames"] == 0
    assert all(row["flagged_share_min"][m] >= v for m, v in none["flagged_share_min"].items())
    assert (row["first_flag_median_mean"]["reversed"]
            < 0.75 * none["first_flag_median_mean"]["reversed"])
    assert table["5/1.1"]["false_alarm_frames"] > 0
    # the shipped limit's rows are measured with the fast tier
    assert res["limit_table"]["geometric"]["false_alarm_frames"] == 0


def test_the_gain_settings_follow_their_measured_rule():
    """``emg_gain``'s margin, persistence and exit are the ones benchmarks/placement_limits.py
    chose on twin seed 0 at both difficulties and flexemg 001: no clean frame flagged; the
    margin before (0.4, exit 2.0, chosen at difficulty 1.0 alone) flagged a clean session of
    user S3 at 1.5."""
    res = json.loads(_LIMITS.read_text())
    key = f"{GAIN_MARGIN}/{GAIN_PERSIST}/{GAIN_EXIT}/{ACTIVITY_FROM_REST}"
    assert res["gain_chosen"] == res["shipped"]["gain"] == key
    per = res["gain"][key]
    assert sum(v["clean"] for k, v in per.items() if not k.endswith("Session3Test")) == 0
    before = res["gain"][f"0.4/{GAIN_PERSIST}/2.0/{ACTIVITY_FROM_REST}"]
    assert before["S3 at 1.5"]["clean"] > 0
    assert all(v["clean"] == 0 for k, v in before.items() if k.endswith(" at 1"))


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
    sees activities) flag at most 0.2% of the used frames (rest included) of its test
    sessions 1 and 2 (measured 3 of 3,000, rest frames, ``implausible_emg``), and
    ``emg_placement`` or ``emg_gain`` on none of them (nor ``emg_gain`` on Session 3); on
    Session 3, recorded with the array elsewhere on the arm, ``emg_placement`` on most of the
    active frames (measured 900 of 1,220, each trial streamed from a fresh session): rightly,
    the Session 1 model is right on only 32.4% of Session 3 (``s1_to_s3`` in
    benchmarks/results/flexemg.json; 97.8% on Session 2).
    """

    train = load_flexemg(_FLEX / "001-Session1Train", normalization="none")
    rng = np.random.default_rng(0)
    segs = []
    for t in train.trials:
        e = t.emg[t.labels != "rest"]
        # no accelerometer in flexemg: gravity with sensor noise, for the fit only
        segs.append(SimpleNamespace(emg=e, acc=[0, 0, 1] + 0.01 * rng.standard_normal(
            (len(e), 3)), n_frames=len(e)))
    ranges = SensorRanges.of(segs)
    assert ranges.signals is not None and ranges.signals.shapes is not None
    got = {}
    for name in ("001-Session1Test", "001-Session2Test", "001-Session3Test"):
        flagged = placed = gained = total = active = active_placed = 0
        for t in load_flexemg(_FLEX / name, normalization="none").trials:
            run = SensorCheck().start(ranges)
            emg = np.asarray(t.emg, dtype=np.float64)
            for i, (v, used) in enumerate(zip(emg, t.used, strict=True)):
                run._emg_frame(v)  # the frame checks of round one are not measured here
                why = run._emg_window(v)
                if used:
                    total += 1
                    flagged += bool(why)
                    placed += "emg_placement" in why
                    gained += "emg_gain" in why
                    if i >= 9 and emg[i - 9:i + 1].mean() >= run.pattern_from:
                        active += 1
                        active_placed += "emg_placement" in why
        got[name] = (flagged, placed, total, active, active_placed, gained)
    s12 = [got["001-Session1Test"], got["001-Session2Test"]]
    total = sum(g[2] for g in s12)
    assert total > 1000
    assert sum(g[0] for g in s12) <= 0.002 * total, got
    assert sum(g[1] for g in s12) == 0, got
    assert all(g[5] == 0 for g in got.values()), got
    _, _, _, active, active_placed, _ = got["001-Session3Test"]
    assert active > 500
    assert active_placed > 0.5 * active, got  # a true detection: 32.4% right (see above)


_ONSETS = _RESULTS.parent / "onset_faults.json"
#: The onsets docs/reliability.md says the controller tolerates when no check tells them
#: within 1 s: on the untold streams of twin seed 0 (``benchmarks/onset_faults.py``), at both
#: difficulties, the per-frame accuracy from the onset is within 1 point of the same frames
#: clean and the harmful frames are at most twice the clean stream's (the dead-channel rule).
#: None is: every untold onset costs the user (docs/reliability.md, "What an untold onset
#: costs").
TOLERATED_UNTOLD: tuple[str, ...] = ()


def _tolerated(pool) -> bool:
    return (not pool["streams"] or (pool["accuracy"] >= pool["accuracy_clean"] - 0.01
                                    and pool["harmful"] <= 2 * pool["harmful_clean"]))


def test_the_untold_onsets_the_docs_tolerate_follow_their_measured_rule():
    """The faults docs/reliability.md calls tolerated when untold are exactly those whose
    untold streams keep the accuracy and the harm of the clean stream on seed 0; every other
    fault costs the user when it is not told."""
    res = json.loads(_ONSETS.read_text())
    assert res["seed"] == 0
    tables = res["table"].values()
    names = [k for k, v in next(iter(tables)).items() if isinstance(v, dict)]
    measured = tuple(n for n in names if any(t[n]["untold"]["streams"] for t in tables)
                     and all(_tolerated(t[n]["untold"]) for t in tables))
    assert measured == TOLERATED_UNTOLD, measured
    # the clean streams the faults are measured against are never flagged
    assert all(t["clean_sensor_flagged"] == 0 for t in tables)
