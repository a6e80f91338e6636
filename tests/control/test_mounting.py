"""``acc_mounting``: an accelerometer mounted or wired with swapped or turned axes (issue 32).

The check reads the arm's posture where it is known: the first frame after a reset (every
training trial starts with the forearm at rest) and the last rest frames (the rest watch's).
During activity a swapped accelerometer's directions lie among the training postures: a swap
that appears in the middle of an activity is told at once only when the reading turns in one
frame into its image (a mounting step), else at the next rest.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from shared_control.control import SharedController
from shared_control.control import _sensors as sensors
from shared_control.control._sensors import (
    MOUNT_IMAGE_DEG,
    MOUNT_LIMIT_DEG,
    MOUNT_NEAR_MARGIN_DEG,
    MOUNT_REST_FRAMES,
    MOUNT_STEP_JUMP_G,
    MOUNT_STEP_MATCH_G,
    MOUNT_STEP_SMOOTH_G,
    NEAR_START_FRAMES,
    START_FRAMES,
    SensorCheck,
    SensorRanges,
    SignalStats,
)
from shared_control.data.synthetic import generate_sessions
from shared_control.errors import ModelFormatError

GRACE = 20
SWAP = [2, 1, 0]
_RESULTS = (Path(__file__).resolve().parents[2] / "benchmarks" / "results"
            / "mounting_check.json")


def _steps(ctrl, emg, acc, force, rest=None, session=None):
    s = session or ctrl.session()
    out = []
    for i in range(len(emg)):
        fs = "no_contact" if rest is not None and rest[i] else str(force[i])
        out.append(s.step(emg[i], acc[i], fs, timestamp_s=i * 0.05))
    return out


def _flagged(decisions):
    return np.array(["acc_mounting" in d.reasons for d in decisions])


@pytest.fixture(scope="module")
def session(tiny_controller):
    # the held-out activities (trial 2) with rests and idle movement between them
    return generate_sessions(tiny_controller.profile, n_subjects=1, n_sessions=1, seed=0,
                             first_trial=2, adls=["open_jar", "drink_from_cup"])[0]


def test_the_start_posture_is_fitted_from_the_training_trials(tiny_controller, tiny_twin):
    st = tiny_controller.layers_.sensor_ranges().signals
    ref = st.start_posture
    assert ref is not None and abs(float(ref @ ref) - 1.0) < 1e-9
    starts = [np.asarray(t.acc[:START_FRAMES], float).mean(axis=0)
              for t in tiny_twin.select(trials=[0, 1]).trials]
    starts = [v / np.linalg.norm(v) for v in starts]
    assert min(float(v @ ref) for v in starts) > np.cos(np.radians(sensors.START_SPREAD_DEG))
    # the x/z swap of the twin's rest posture is one of the mountings the check knows
    images = sensors.mounting_images(ref)
    assert len(images) and float((images @ ref[SWAP]).max()) > 1 - 1e-9
    assert (images @ ref < np.cos(np.radians(MOUNT_LIMIT_DEG))).all()


def test_trials_that_start_in_different_postures_leave_the_check_off(tiny_twin):
    segs = []
    for k, t in enumerate(tiny_twin.select(trials=[0, 1]).trials):
        acc = np.asarray(t.acc, float)
        if k % 2:  # every other trial starts with the forearm turned a quarter
            acc = np.c_[acc[:, 0], -acc[:, 2], acc[:, 1]]
        segs.append(SimpleNamespace(emg=np.asarray(t.emg, float), acc=acc,
                                    n_frames=t.n_frames, trial=k, start=0))
    assert sensors._start_posture(segs) is None
    assert sensors._start_posture(segs[::2]) is None  # too few trials (< 3) to fit on
    assert sensors._start_posture([*segs[::2], *segs[::2]]) is not None
    # a run of frames that does not begin its trial says nothing of the start
    assert sensors._start_posture([SimpleNamespace(**{**vars(g), "start": 5})
                                   for g in [*segs[::2], *segs[::2]]]) is None


@pytest.mark.parametrize("mounting", ["x and z swapped", "turned about the forearm"])
def test_a_swapped_accelerometer_from_the_start_is_flagged_within_one_second(
        tiny_controller, tiny_twin, mounting):
    for t in tiny_twin.select(trials=[2]).trials:
        acc = np.asarray(t.acc, float)
        acc = acc[:, SWAP] if mounting == "x and z swapped" else np.c_[
            acc[:, 0], -acc[:, 2], acc[:, 1]]
        ds = _steps(tiny_controller, t.emg, acc, t.force_state)
        flagged = _flagged(ds)
        assert flagged[GRACE:].mean() >= 0.95, (t.adl, flagged[GRACE:].mean())
        assert all(d.safe for d, f in zip(ds, flagged, strict=True) if f)
        clean = _flagged(_steps(tiny_controller, t.emg, np.asarray(t.acc, float),
                                t.force_state))
        assert not clean.any(), t.adl


def _swap_frames(session, stepped: bool) -> list[int]:
    """Frames of the first activity, from its 60th on, where swapping x and z from there on
    makes a mounting step (``stepped``), or turns the reading by too little for one."""
    acc = np.asarray(session.acc, float)
    act = np.flatnonzero(session.activity == 0)
    out = []
    for k in act[60:-30]:
        b = acc.copy()
        b[k:] = b[k:, SWAP]
        hit = sensors.mounting_steps(b[k - 3:k + 2])[-1] >= 0
        if hit == stepped and (stepped or np.linalg.norm(b[k] - acc[k]) < MOUNT_STEP_JUMP_G):
            out.append(int(k))
    return out


def test_a_swap_in_a_continuous_session_is_told_at_the_next_rest_and_kept(
        tiny_controller, session):
    rest = session.rest
    acc = np.asarray(session.acc, float).copy()
    # the axes swapped in the middle of the first activity, where x and z read nearly the
    # same: the reading hardly turns, no step tells it
    k = _swap_frames(session, stepped=False)[0]
    acc[k:] = acc[k:, SWAP]
    ds = _steps(tiny_controller, session.emg, acc, session.force_state, rest)
    flagged = _flagged(ds)
    assert not flagged[:k].any()
    on = int(np.flatnonzero(flagged)[0])
    # told after MOUNT_REST_FRAMES rest frames of the swapped stream (the rest watch's)
    rests_before = int(rest[k:on].sum())
    assert MOUNT_REST_FRAMES <= rests_before <= MOUNT_REST_FRAMES + 40, rests_before
    # and kept from then on, through the next activity
    assert flagged[on:].all()
    later = session.activity[on:] >= 0
    assert later.any() and all(d.safe for d in np.asarray(ds, dtype=object)[on:][later])
    # a reset forgets it: the next stream is judged from its own start
    s = tiny_controller.session()
    _steps(tiny_controller, session.emg[:on + 5], acc[:on + 5], session.force_state, rest,
           session=s)
    s.reset()
    again = _steps(tiny_controller, session.emg[:200], np.asarray(session.acc, float)[:200],
                   session.force_state, rest, session=s)
    assert not _flagged(again).any()


def test_a_swap_during_an_activity_is_told_by_its_step_and_undone_by_the_step_back(
        tiny_controller, session):
    rest = session.rest
    clean = np.asarray(session.acc, float)
    ks = _swap_frames(session, stepped=True)
    assert len(ks) >= 10  # most of an activity's frames make a step (x and z differ)
    k = ks[0]
    acc = clean.copy()
    acc[k:] = acc[k:, SWAP]
    ds = _steps(tiny_controller, session.emg, acc, session.force_state, rest)
    flagged = _flagged(ds)
    # flagged from the frame after the step (1 frame, 50 ms) to the end of the activity (the
    # rest after it is judged as any rest)
    end = int(np.flatnonzero(session.activity == 0)[-1])
    assert not flagged[:k + 1].any() and flagged[k + 1:end + 1].all()
    assert all(d.safe for d in ds[k + 1:end + 1])
    # swapped back later in the same activity, where that is a step too: cleared from the
    # frame after it
    back = next(j for j in ks if j > k + 5 and j in _back_steps(clean, k))
    acc[back:] = clean[back:]
    flagged = _flagged(_steps(tiny_controller, session.emg, acc, session.force_state, rest))
    assert flagged[k + 1:back + 1].all() and not flagged[back + 1:].any()


def _back_steps(clean: np.ndarray, k: int) -> set[int]:
    """Frames j after k where swapping back (clean from j on, swapped from k) is a step."""
    out = set()
    for j in range(k + 4, min(len(clean) - 2, k + 200)):
        b = clean[j - 3:j + 2].copy()
        b[:3] = b[:3, SWAP]
        if sensors.mounting_steps(b)[-1] >= 0:
            out.add(j)
    return out


def test_a_mounting_step_needs_steady_accepted_frames(tiny_controller):
    r = tiny_controller.layers_.sensor_ranges()
    ref = r.signals.start_posture * 0.98
    turned = ref[SWAP]
    assert np.linalg.norm(turned - ref) > MOUNT_STEP_JUMP_G
    run = SensorCheck().start(r)
    run.acc(ref)  # the start: right
    # a step with a rejected frame before it is no step (the run of frames breaks)
    for v in [ref, ref, 99.0 * ref, turned, turned, turned]:
        run.acc(v)
    assert "acc_mounting" not in run.acc(turned)
    run = SensorCheck().start(r)
    # a reading that moves on either side of the jump is a movement, not a step
    wobble = ref + np.array([MOUNT_STEP_SMOOTH_G, 0.0, 0.0])
    for v in [ref, ref, wobble, turned, turned]:
        run.acc(v)
    assert "acc_mounting" not in run.acc(turned)
    # nor is a jump to a reading no mounting makes of the frame before
    run = SensorCheck().start(r)
    for v in [ref, ref, ref, turned + 2 * MOUNT_STEP_MATCH_G, turned + 2 * MOUNT_STEP_MATCH_G]:
        run.acc(v)
    assert "acc_mounting" not in run.acc(turned + 2 * MOUNT_STEP_MATCH_G)
    # the same step on steady frames is one
    run = SensorCheck().start(r)
    for v in [ref, ref, ref, turned]:
        assert "acc_mounting" not in run.acc(v)
    assert "acc_mounting" in run.acc(turned)


def test_a_rest_in_another_posture_is_no_mounting_fault(tiny_controller, session):
    # the user rests standing, the arm hanging (gravity along -x): unlike the training
    # trials' start, and unlike any swapped or turned mounting of it
    rest = session.rest
    acc = np.asarray(session.acc, float).copy()
    rng = np.random.default_rng(0)
    hang = np.array([-1.0, 0.0, 0.0]) + 0.02 * rng.standard_normal((int(rest.sum()), 3))
    acc[rest] = hang
    ref = tiny_controller.layers_.sensor_ranges().signals.start_posture
    images = sensors.mounting_images(ref)
    assert float((images @ [-1.0, 0.0, 0.0]).max()) < np.cos(np.radians(MOUNT_IMAGE_DEG))
    ds = _steps(tiny_controller, session.emg, acc, session.force_state, rest)
    assert not _flagged(ds).any()


def test_a_rest_back_at_the_start_posture_clears_the_flag(tiny_controller, session):
    r = tiny_controller.layers_.sensor_ranges()
    run = SensorCheck().start(r)
    ref = r.signals.start_posture
    assert "acc_mounting" in run.acc(ref[SWAP])  # the first frame after a reset
    assert all("acc_mounting" in run.acc(ref[SWAP]) for _ in range(30))
    for _ in range(MOUNT_REST_FRAMES - 1):
        # a rest: the mean of the ring is still near the image (the step back to the right
        # reading does not clear a mounting the start told)
        assert "acc_mounting" in run.acc(ref)
        run.observe_rest(ref)
    assert "acc_mounting" in run.acc(ref)
    for _ in range(MOUNT_REST_FRAMES):
        run.observe_rest(ref)
        run.acc(ref)
    assert "acc_mounting" not in run.acc(ref)
    run.observe_rest(None)  # a rest frame with no acceleration read: nothing changes
    assert "acc_mounting" not in run.acc(ref)


def test_the_start_posture_is_saved_and_an_older_model_runs_without_it(
        tiny_controller, tmp_path):
    r = tiny_controller.layers_.sensor_ranges()
    tiny_controller.save(tmp_path / "m")
    back = SharedController.load(tmp_path / "m").layers_.sensor_ranges().signals
    assert np.array_equal(back.start_posture, r.signals.start_posture)
    meta, arrays = r.signals.to_state()
    assert meta["version"] == 4
    v3 = SignalStats.from_state(meta | {"version": 3},
                                {k: v for k, v in arrays.items() if k != "start_posture"})
    assert v3.start_posture is None and v3.gain_limit == r.signals.gain_limit
    run = SensorCheck().start(SensorRanges(r.emg_max, r.acc_abs_max, r.acc_step_max,
                                           r.emg_rest_level, v3))
    assert not any("acc_mounting" in run.acc(r.signals.start_posture[SWAP])
                   for _ in range(50))
    bad = {"not a unit vector": 2.0 * arrays["start_posture"],
           "NaN": np.full(3, np.nan), "two axes": arrays["start_posture"][:2]}
    for case, value in bad.items():
        with pytest.raises(ModelFormatError, match="start"):
            SignalStats.from_state(meta, {**arrays, "start_posture": value})
        assert case


def test_the_mounting_settings_follow_their_measured_rule():
    """The shipped settings are the ones ``benchmarks/mounting_check.py`` chose on twin seed
    0: no clean frame flagged, and the x/z swap flagged on at least 94% of every user's
    continuous-session frames and 95% of the per-trial frames from the 21st on."""
    res = json.loads(_RESULTS.read_text())
    assert res["seed"] == 0 and res["tuning"]
    key = f"{MOUNT_LIMIT_DEG:g}/{MOUNT_IMAGE_DEG:g}/{MOUNT_REST_FRAMES}/{START_FRAMES}"
    assert res["chosen"] == res["shipped"] == key
    row = res["table"][key]
    assert row["clean_flagged"] == 0
    assert row["trials_x_z_min"] >= 0.95 and row["sessions_x_z_min"] >= 0.94, row
    # a smaller image limit or fewer rest frames took clean rests for a mounting
    assert res["table"][f"{MOUNT_LIMIT_DEG:g}/15/{MOUNT_REST_FRAMES}/{START_FRAMES}"][
        "clean_flagged"] > 0
    assert res["table"][f"{MOUNT_LIMIT_DEG:g}/{MOUNT_IMAGE_DEG:g}/20/{START_FRAMES}"][
        "clean_flagged"] > 0
    # the mounting steps: chosen with the start and rest settings shipped, no clean frame
    # flagged by the whole rule, and looser limits that took clean movements for steps
    step = f"{MOUNT_STEP_JUMP_G:g}/{MOUNT_STEP_SMOOTH_G:g}/{MOUNT_STEP_MATCH_G:g}"
    assert res["step_chosen"] == res["step_shipped"] == step
    rows = res["step_table"]
    assert rows[step]["clean_flagged"] == 0
    assert rows[step]["x and z swapped mid-activity_mean"] >= 0.5, rows[step]
    assert rows[step]["x and z swapped_min"] >= row["sessions_x_z_min"]
    loose = [f"{MOUNT_STEP_JUMP_G:g}/0.15/{MOUNT_STEP_MATCH_G:g}",
             f"{MOUNT_STEP_JUMP_G:g}/{MOUNT_STEP_SMOOTH_G:g}/0.1"]
    assert all(rows[k]["clean_flagged"] > 0 for k in loose), [rows[k] for k in loose]
    # the near images (a y/z swap from the start): chosen last, with everything else shipped
    near = f"{MOUNT_NEAR_MARGIN_DEG:g}/clear/starts"
    assert res["near_chosen"] == res["near_shipped"] == near
    rows = res["near_table"]
    assert rows[near]["clean_flagged"] == 0
    assert rows[near]["trials y and z swapped_min"] >= 0.95, rows[near]
    assert rows["off"]["trials y and z swapped_mean"] == 0.0
    # rests that set the flag by a near image took clean rests for one, and so did the last
    # rest frames before the activities
    assert rows[f"{MOUNT_NEAR_MARGIN_DEG:g}/flag/starts"]["clean_flagged"] > 0
    assert rows[f"{MOUNT_NEAR_MARGIN_DEG:g}/clear/onsets"]["clean_flagged"] > 0


def test_a_near_image_is_judged_against_the_start_posture_by_its_margin():
    ref = np.array([0.03, 0.566, 0.824])
    ref /= np.linalg.norm(ref)
    yz = ref[[0, 2, 1]]  # about 21 degrees from ref: within MOUNT_LIMIT_DEG, a near image
    near = sensors.mounting_near_images(ref)
    assert float((near @ yz).max()) > 1 - 1e-9
    # a near image closer than twice the margin cannot be told and is left out (x flipped)
    assert float((near @ (ref * [-1.0, 1.0, 1.0])).max()) < 1 - 1e-6
    images = sensors.mounting_images(ref)

    def judge(u, **kw):
        return int(sensors.mounting_judgements(u, ref, images, near, **kw)[0])

    def toward(a, b, share):  # the direction a share of the way from a to b
        v = (1 - share) * a + share * b
        return v / np.linalg.norm(v)

    assert judge(ref) == 0 and judge(yz) == 2
    assert judge(toward(ref, yz, 0.5)) == -1  # halfway: says nothing either way
    assert judge(toward(ref, yz, 0.3)) == 0 and judge(toward(ref, yz, 0.7)) == 2
    assert judge(yz, near_flags=False) == -1  # a rest never sets it by a near image
    assert judge(np.array([-1.0, 0.0, 0.0])) == -1  # far from both: an unusual posture
    # without the near images the y/z image is within MOUNT_LIMIT_DEG: "mounted right"
    assert int(sensors.mounting_judgements(yz, ref, images)[0]) == 0


def test_a_y_z_swap_from_the_start_of_an_activity_is_flagged_within_one_second(
        tiny_controller, session):
    ref = tiny_controller.layers_.sensor_ranges().signals.start_posture
    near = sensors.mounting_near_images(ref)
    yz = [0, 2, 1]
    assert len(near) and float((near @ ref[yz]).max()) > 1 - 1e-9
    for trial in session.activities:  # held-out activities, each from a reset
        acc = np.asarray(trial.acc, float)
        ds = _steps(tiny_controller, trial.emg, acc[:, yz], trial.force_state)
        flagged = _flagged(ds)
        # judged once the first second held no rest: from its 20th frame
        assert not flagged[:NEAR_START_FRAMES - 1].any()
        assert flagged[NEAR_START_FRAMES - 1:].all(), trial.adl
        assert all(d.safe for d in ds[NEAR_START_FRAMES - 1:])
        clean = _steps(tiny_controller, trial.emg, acc, trial.force_state)
        assert not _flagged(clean).any()


def test_a_stream_that_begins_at_rest_is_not_judged_by_a_near_image(tiny_controller,
                                                                    session):
    # a continuous session begins at rest, in an idle posture: its start says nothing of a
    # near image (the docs' limit), and a rest never sets the flag by one
    rest = session.rest
    assert rest[:NEAR_START_FRAMES - 1].any()
    acc = np.asarray(session.acc, float)[:, [0, 2, 1]]
    ds = _steps(tiny_controller, session.emg, acc, session.force_state, rest)
    assert not _flagged(ds).any()
