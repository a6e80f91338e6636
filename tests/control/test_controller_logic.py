"""Fail-safe, scheduling and tracking logic of SharedController, on fake layers (no training)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from control_fakes import N_CH, SUBTASKS, FakeLayers, FakeProfile, stream
from sklearn.exceptions import NotFittedError

from shared_control.control import (
    REASONS,
    ADLFilter,
    ADLHysteresis,
    Decision,
    FrameTracker,
    SegmentTracker,
    SensorCheck,
    SharedController,
)
from shared_control.control._windows import HOLD_CONFIRM_FRAMES


def make(layers=None, **params):
    """A session of a controller around fake layers."""
    return SharedController.from_layers(FakeProfile(), layers or FakeLayers(),
                                        **params).session()


def run(ctrl, emg, acc, force="touch"):
    return [ctrl.step(emg[i], acc[i], force, timestamp_s=i * 0.05) for i in range(len(emg))]


def test_a_session_before_fit_raises_not_fitted():
    ctrl = SharedController(FakeProfile())
    with pytest.raises(NotFittedError):
        ctrl.session()


def test_warm_up_is_safe_then_tracks_subtasks():
    # The paper-style pipeline: full-window warm-up, segment ends from label changes.
    ctrl = make(subtask_tracker=SegmentTracker(), warmup_frames=None, subtask_every_frames=10)
    emg, acc, labels = stream(0)
    out = run(ctrl, emg, acc)
    assert all(d.safe and d.reason == "warming_up" for d in out[:99])
    assert all(d.actuation == "hold" for d in out[:99])
    assert out[-1].adl == "pour"
    # Late in every segment (after the lag of the detector) the prediction is the truth.
    names = SUBTASKS["pour"]
    for start in range(100 + 30, len(labels), 30):
        d = out[start + 20]
        assert d.subtask == names[labels[start + 20]], start
        assert not d.safe
        assert d.actuation == FakeProfile().actuation("pour", d.subtask, "touch")
    hits = [d.subtask == names[s] for d, s in zip(out[130:], labels[130:], strict=True)]
    assert np.mean(hits) > 0.75
    assert [d.frame for d in out] == list(range(len(out)))


def test_short_warm_up_and_frame_tracking():
    # Defaults (20-frame warm-up, first sub-task, "frames" tracking) but the classifier every 5
    # frames: the fake classifier repeats the same evidence at every tick, so ticks every 3
    # frames make the fake's belief stickier than new windows would.
    ctrl = make(subtask_every_frames=5)
    emg, acc, labels = stream(0)
    out = run(ctrl, emg, acc)
    assert all(d.safe and d.reason == "warming_up" for d in out[:19])
    assert out[19].reason != "warming_up"
    # From the 20th frame the ADL comes from the partial window and the sub-task is the DBN's
    # first one (the trial starts there), so the hand already acts.
    assert all(d.adl == "pour" and d.subtask == "reach" for d in out[19:100])
    # ... once the sticky ADL filter is confident enough (a few partial-window recognitions);
    # before that it is the low-confidence fail-safe
    assert all(d.reason == "low_confidence" and d.unsure == ("adl",) for d in out[19:100]
               if d.safe)
    assert all(not d.safe for d in out[70:100])
    assert out[80].actuation == FakeProfile().actuation("pour", "reach", "touch")
    names = SUBTASKS["pour"]
    # The frame tracker follows the classifier within a few ticks of every boundary.
    for start in range(100 + 30, len(labels), 30):
        d = out[start + 15]
        assert d.subtask == names[labels[start + 15]], start
        assert d.last_subtask == names[labels[start - 1]], start
    hits = [d.subtask == names[s] for d, s in zip(out[100:], labels[100:], strict=True)]
    assert np.mean(hits) > 0.8


def test_frame_tracking_resists_one_wrong_classification():
    # The classifier reports "tilt" for "grasp" windows: the DBN (reach -> grasp) and the
    # duration keep the belief honest only while the evidence is weak, so with a confident
    # wrong classifier the tracker follows it, but never leaves a valid sub-task.
    ctrl = make(FakeLayers(confusion={("pour", 1): 2}, sub_conf=0.5))
    emg, acc, _labels = stream(0)
    out = run(ctrl, emg, acc)
    assert all(d.subtask in SUBTASKS["pour"] for d in out[19:])
    assert 0.0 < out[-1].confidence <= 1.0


def test_emg_subtask_evidence_corrects_a_confused_classifier():
    # The accelerometer classifier calls every "grasp" window "tilt"; the EMG evidence knows
    # better. With emg_weight 0 the tracker believes the classifier, with 1 it follows the EMG.
    def grasp_share(weight):
        layers = FakeLayers(confusion={("pour", 1): 2}, sub_conf=0.6)
        layers.emg_frames = 5
        layers.ranges = type(layers.ranges)(emg_max=5.0, acc_abs_max=2.0, acc_step_max=1.0)
        ctrl = make(layers, subtask_tracker=FrameTracker(emg_weight=weight))
        emg, acc, labels = stream(0, emg_subtask=True)
        out = run(ctrl, emg, acc)
        grasp = [d.subtask == "grasp" for d, lab in zip(out, labels, strict=True)
                 if lab == 1 and d.frame >= 110]
        return float(np.mean(grasp))

    assert grasp_share(0.0) < 0.3
    assert grasp_share(1.0) > 0.6


def test_recent_motion_evidence_corrects_a_confused_classifier():
    # The long-window classifier calls every "grasp" window "tilt"; the recent-motion one
    # (whole-window fallback: the fake layers have no streams) sees the newest frames right.
    def grasp_share(weight):
        layers = FakeLayers(confusion={("pour", 1): 2}, sub_conf=0.6)
        layers.recent_window_frames = 10
        ctrl = make(layers, subtask_tracker=FrameTracker(recent_weight=weight))
        emg, acc, labels = stream(0)
        out = run(ctrl, emg, acc)
        return float(np.mean([d.subtask == "grasp" for d, lab in zip(out, labels, strict=True)
                              if lab == 1 and d.frame >= 110]))

    assert grasp_share(0.0) < 0.3
    assert grasp_share(1.0) > 0.6
    with pytest.raises(ValueError, match="recent_weight"):
        make(subtask_tracker=FrameTracker(recent_weight=-0.5)).check_params()


def _held_layers(confusion):
    layers = FakeLayers(confusion=confusion, sub_conf=0.6)
    # reach only before the first hold, tilt only after it, grasp either side
    table = [[0.99, 0.01], [0.5, 0.5], [0.01, 0.99]]
    layers.held = {"pour": table, "wipe": table}
    return layers


def test_held_evidence_keeps_a_reach_from_jumping_to_a_carrying_subtask():
    # Every reach window is called "tilt"; no hold has happened since the stream started, so
    # tilt (seen only after a hold in training) is out of the question with held_weight > 0.
    def reach_share(weight):
        ctrl = make(_held_layers({("pour", 0): 2}),
                    subtask_tracker=FrameTracker(held_weight=weight))
        emg, acc, _ = stream(0)
        out = run(ctrl, emg, acc)
        return float(np.mean([d.subtask == "reach" for d in out[100:130]]))

    assert reach_share(0.0) < 0.5
    assert reach_share(1.0) > 0.9


@pytest.mark.parametrize("n_held, left_reach", [(HOLD_CONFIRM_FRAMES - 1, False),
                                                 (HOLD_CONFIRM_FRAMES, True)])
def test_a_hold_counts_once_confirmed(n_held, left_reach):
    # The classifier is right (reach); after a confirmed hold reach is implausible.
    ctrl = make(_held_layers({}))
    emg, acc, _ = stream(0)
    force = ["touch"] * len(emg)
    force[105:105 + n_held] = ["gripping"] * n_held
    out = [ctrl.step(emg[i], acc[i], force[i], timestamp_s=i * 0.05) for i in range(130)]
    assert out[104].subtask == "reach"
    assert (out[125].subtask != "reach") is left_reach


def test_an_adl_begun_after_a_hold_does_not_know_whether_it_held():
    # A hold during "pour", then "wipe" begins: its reach is not ruled out by the hold of the
    # ADL before (the tracker has no hold information for it until its own first hold).
    ctrl = make(_held_layers({}))
    e0, a0, _ = stream(0, n_cycles=1)
    e1, a1, _ = stream(1, n_cycles=1, warm=300)  # a long reach: the ADL filter is sticky
    emg, acc = np.concatenate([e0, e1]), np.concatenate([a0, a1])
    force = ["touch"] * len(emg)
    force[140:150] = ["gripping"] * 10
    out = [ctrl.step(emg[i], acc[i], force[i], timestamp_s=i * 0.05) for i in range(len(emg))]
    start = len(e0)
    wipe = [d for d in out[start:start + 300] if d.adl == "wipe"]
    assert wipe, "the ADL did not switch"
    assert np.mean([d.subtask == "reach" for d in wipe]) > 0.8


def _switch_frames(held_switch_prob, grip_frames):
    # "pour", then "wipe" streamed without a reset while the hand still grips for the first
    # ``grip_frames`` of it: the frames of wipe before the ADL is wipe.
    ctrl = make(adl_tracker=ADLFilter(held_switch_prob=held_switch_prob))
    e0, a0, _ = stream(0, n_cycles=2)
    e1, a1, _ = stream(1, n_cycles=2)
    emg, acc = np.concatenate([e0, e1]), np.concatenate([a0, a1])
    force = ["gripping" if len(e0) - 100 <= i < len(e0) + grip_frames else "touch"
             for i in range(len(emg))]
    out = [ctrl.step(emg[i], acc[i], force[i], timestamp_s=i * 0.05) for i in range(len(emg))]
    return next(i for i in range(len(e0), len(emg)) if out[i].adl == "wipe") - len(e0)


def test_the_adl_does_not_change_while_the_hand_holds_an_object():
    free = _switch_frames(None, 0)
    assert _switch_frames(None, 150) == free  # off: the grip does not matter
    # Released as the next ADL begins: at most one recognition (40 frames) later, the one
    # that brings back the switch probability.
    released = _switch_frames(1e-9, 0)
    held = _switch_frames(1e-9, 150)
    # Held on: neither the filter nor the change watch follow the new ADL until the release,
    # and then within two recognitions.
    assert free <= released <= free + 40 and 150 <= held <= 150 + 80, (free, released, held)
    with pytest.raises(ValueError, match="held_switch_prob"):
        make(adl_tracker=ADLFilter(held_switch_prob=1.0))


def test_evidence_weights_are_checked():
    with pytest.raises(ValueError, match="emg_weight"):
        make(subtask_tracker=FrameTracker(emg_weight=-1.0)).check_params()
    with pytest.raises(ValueError, match="held_weight"):
        make(subtask_tracker=FrameTracker(held_weight=-1.0)).check_params()


def test_correction_off_uses_dbn_next_of_recognised_label():
    ctrl = make(adl_tracker=ADLHysteresis(), subtask_tracker=SegmentTracker(correction=False),
                subtask_every_frames=10)
    emg, acc, _labels = stream(1)
    out = run(ctrl, emg, acc)
    names = SUBTASKS["wipe"]
    d = out[100 + 30 + 15]
    assert d.adl == "wipe"
    assert d.last_subtask == names[0] and d.subtask == names[1]
    assert 0.0 < d.confidence <= 1.0


def test_scheduling_and_recall_cache():
    layers = FakeLayers()
    ctrl = make(layers)
    emg, acc, _ = stream(0, n_cycles=4)
    k_of_calls = []
    for i in range(len(emg)):
        before = layers.n_subtask_calls
        ctrl.step(emg[i], acc[i], "touch", timestamp_s=i * 0.05)
        k_of_calls += [i + 1 - 100] * (layers.n_subtask_calls - before)
    n_after = len(emg) - 100
    # every 3 frames, half a period after the EMG indicator; an ADL frame (every 40) skips
    # its classification, so the next one keeps the schedule its streams prepared for
    want = [k for k in range(1, n_after + 1, 3) if k % 40 != 0]
    assert k_of_calls == want
    assert 40 not in k_of_calls and 43 in k_of_calls and 41 not in k_of_calls
    # recall is a function of (adl, sub-task, force): one call per distinct input
    assert layers.n_recall_calls == 3


@pytest.mark.parametrize(
    ("emg", "acc", "force", "reason"),
    [
        (np.full(N_CH, np.nan), np.zeros(3), "touch", "nan_emg"),
        (np.zeros(N_CH + 1), np.zeros(3), "touch", "bad_emg"),
        ("garbage", np.zeros(3), "touch", "bad_emg"),
        (None, np.zeros(3), "touch", "bad_emg"),
        (np.zeros((2, N_CH)), np.zeros(3), "touch", "bad_emg"),
        (np.full(N_CH, 1j), np.zeros(3), "touch", "bad_emg"),
        (np.ma.masked_array(np.ones(N_CH), mask=True), np.zeros(3), "touch", "bad_emg"),
        ([10**400] * N_CH, np.zeros(3), "touch", "bad_emg"),
        ("good", np.array([0, np.inf, 0]), "touch", "nan_acc"),
        ("good", np.zeros(2), "touch", "bad_acc"),
        ("good", np.array([0.0, 1e6, 0.0]), "touch", "implausible_acc"),
        ("good", np.zeros(3), "squeezing", "unknown_force_state"),
        ("good", np.zeros(3), None, "unknown_force_state"),
        ("good", np.zeros(3), 3, "unknown_force_state"),
        (-np.ones(N_CH), np.zeros(3), "touch", "implausible_emg"),
        (np.zeros(N_CH), np.zeros(3), "touch", "stuck_emg"),
    ],
)
def test_bad_inputs_give_safe_actuation_with_reason(emg, acc, force, reason):
    ctrl = make()
    e, a, _ = stream(0)
    out = run(ctrl, e[:160], a[:160])
    if isinstance(emg, str) and emg == "good":
        emg = e[160] + 1e-3
    assert not out[-1].safe
    d = ctrl.step(emg, acc, force, timestamp_s=160 * 0.05)
    assert d.safe and d.actuation == "hold"
    assert reason in d.reasons and d.reason.split("+")[0] == reason
    # the next good frame is fine again (one held frame is tolerated)
    d2 = ctrl.step(e[160], a[160], "touch", timestamp_s=161 * 0.05)
    assert not d2.safe, d2.reason


def test_timestamps_stale_missing_and_bad():
    ctrl = make()
    e, a, _ = stream(0)
    run(ctrl, e[:160], a[:160])
    t = 159 * 0.05
    assert ctrl.step(e[0], a[0], "touch", timestamp_s=t).reason == "stale_frame"
    assert ctrl.step(e[0], a[0], "touch", timestamp_s=t - 1).reason == "stale_frame"
    assert ctrl.step(e[1], a[1], "touch", timestamp_s=float("nan")).reason == "bad_timestamp"
    assert ctrl.step(e[2], a[2], "touch", timestamp_s="x").reason == "bad_timestamp"
    for bad in (1.7e308, 10**400, -1e300):
        assert ctrl.step(e[3], a[3], "touch", timestamp_s=bad).reason == "bad_timestamp"
    # 2 periods is still fine, more is a fault; the gap is held so the schedule keeps time
    assert not ctrl.step(e[160], a[160], "touch", timestamp_s=t + 0.1).safe
    n = ctrl._n_pushed
    d = ctrl.step(e[161], a[161], "touch", timestamp_s=t + 0.1 + 0.2)
    assert d.safe and d.reason == "missing_frames"
    assert ctrl._n_pushed == n + 4
    # timestamps are optional
    assert not ctrl.step(e[162], a[162], "touch").safe


def test_long_gap_restarts_the_windows():
    # A jump of a window or more is taken once the next frame follows it: the first frame
    # after a 60 s pause is a bad timestamp, the second restarts the windows.
    ctrl = make()
    e, a, _ = stream(0)
    run(ctrl, e[:160], a[:160])
    t = 160 * 0.05 + 60.0
    assert ctrl.step(e[160], a[160], "touch", timestamp_s=t).reason == "bad_timestamp"
    d = ctrl.step(e[161], a[161], "touch", timestamp_s=t + 0.05)
    assert d.reasons == ("missing_frames", "warming_up")
    assert d.adl is None and d.subtask is None


@pytest.mark.parametrize("glitch", [3600.0, 1e9, 1e12])
def test_one_forward_timestamp_glitch_costs_one_frame(glitch):
    ctrl = make()
    e, a, _ = stream(0)
    out = run(ctrl, e[:100], a[:100])
    d = ctrl.step(e[100], a[100], "touch", timestamp_s=glitch)
    assert d.reason == "bad_timestamp" and d.adl == out[-1].adl
    later = [ctrl.step(e[i], a[i], "touch", timestamp_s=i * 0.05) for i in range(101, 160)]
    assert not any("stale_frame" in d.reasons or "missing_frames" in d.reasons for d in later)
    assert not later[-1].safe


def test_many_held_frames_degrade_the_window():
    ctrl = make(max_held_frames=3)
    e, a, _ = stream(0)
    run(ctrl, e[:160], a[:160])
    bad = np.full(N_CH, np.nan)
    reasons = [ctrl.step(bad, a[0], "touch").reason for _ in range(5)]
    assert reasons[:3] == ["nan_emg"] * 3
    assert reasons[3] == "nan_emg+degraded_window"
    good = [ctrl.step(e[160 + i], a[160], "touch") for i in range(100)]
    assert good[0].reason == "degraded_window"
    assert not good[-1].safe


def test_low_confidence_names_the_unsure_layers():
    ctrl = make(FakeLayers(sub_conf=0.6, recall_conf=0.7),
                confidence_threshold={"recall": 0.8, "adl": 0.5})
    e, a, _ = stream(0)
    d = run(ctrl, e, a)[-1]
    assert d.safe and d.reason == "low_confidence"
    assert d.unsure == ("recall",)
    assert d.recalled_actuation is not None and d.actuation == "hold"
    ok = make(FakeLayers(recall_conf=0.7), confidence_threshold=0.5)
    assert not run(ok, e, a)[-1].safe


def test_unknown_force_state_still_feeds_the_windows():
    ctrl = make()
    e, a, _ = stream(0)
    out = [ctrl.step(e[i], a[i], "bogus") for i in range(len(e))]
    assert all(d.safe for d in out)
    assert out[-1].reason == "unknown_force_state"
    assert out[-1].subtask is not None  # the layers kept running


def test_invalid_parameters_raise():
    with pytest.raises(ValueError, match="confidence_threshold"):
        make(confidence_threshold=1.5)
    with pytest.raises(ValueError, match="unknown layers"):
        make(confidence_threshold={"bogus": 0.1})
    with pytest.raises(ValueError, match="hysteresis"):
        make(subtask_tracker=SegmentTracker(hysteresis=0))
    with pytest.raises(ValueError, match="subtask_tracker"):
        make(subtask_tracker="hmm")
    with pytest.raises(ValueError, match="warmup_frames"):
        make(warmup_frames=101)
    with pytest.raises(ValueError, match="recent_weight"):
        make(subtask_tracker=FrameTracker(recent_weight=-1.0))
    with pytest.raises(ValueError, match="stuck_frames"):
        make(sensor_check=SensorCheck(stuck_frames=1))
    for bad in (-1, 1001, 2.5, None):
        with pytest.raises(ValueError, match="onset_frames"):
            make(subtask_tracker=FrameTracker(onset_frames=bad))
    assert make(subtask_tracker=FrameTracker(onset_frames=0)).controller.layer_params()[
        "subtask_onset_frames"] == 0  # 0: off
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="change_frames"):
            make(adl_tracker=ADLFilter(change_frames=bad))
    with pytest.raises(ValueError, match=r"change_frames \(101\) must not exceed"):
        make(adl_tracker=ADLFilter(change_frames=101))
    for bad in ((), ("raw", "raw"), ("fft",), "mean", 3, [("raw",)]):
        with pytest.raises(ValueError, match="acc_features"):
            make(acc_features=bad)
    for good, fit in (("auto", "auto"), ("raw", ("raw",)), (["raw", "jerk"], ("raw", "jerk"))):
        assert make(acc_features=good).controller.layer_params()["acc_features"] == fit
    for bad in ((), (2, 1), (-1, 0), (0, 0), (0.0, 1), "01", (True, 2), 3):
        with pytest.raises(ValueError, match="electrodes"):
            make(electrodes=bad)
    with pytest.raises(ValueError, match=f"names 1 EMG channels; the layers read {N_CH}"):
        make(electrodes=[0])


def test_tracker_parameters_are_nested_sklearn_parameters():
    ctrl = SharedController(FakeProfile(), subtask_tracker=SegmentTracker())
    ctrl.set_params(subtask_tracker__hysteresis=3, adl_tracker=ADLHysteresis(n=4))
    params = ctrl.get_params()
    assert params["subtask_tracker__hysteresis"] == 3 and params["adl_tracker__n"] == 4
    fitted = make(**{k: v for k, v in ctrl.get_params(deep=False).items() if k != "profile"})
    assert fitted.controller.subtask_tracker_.hysteresis == 3
    assert fitted.controller.subtask_tracker_ is not ctrl.subtask_tracker  # cloned, never mutated


def test_decision_is_frozen_and_json_serialisable():
    ctrl = make()
    e, a, _ = stream(0)
    d = run(ctrl, e, a)[-1]
    assert isinstance(d, Decision)
    with pytest.raises(AttributeError):
        d.actuation = "x"
    back = json.loads(json.dumps(d.to_dict()))
    assert back["actuation"] == d.actuation and back["frame"] == d.frame
    assert math.isclose(back["confidence"], d.confidence)


def test_reset_restarts_the_frame_index():
    ctrl = make()
    e, a, _ = stream(0)
    run(ctrl, e[:120], a[:120])
    ctrl.reset()
    d = ctrl.step(e[0], a[0], "touch")
    assert d.frame == 0 and d.reason == "warming_up"


def test_every_reason_is_documented():
    from pathlib import Path

    doc = Path(__file__).resolve().parents[2] / "docs" / "control.md"
    if not doc.exists():
        pytest.skip("docs/control.md not written yet")
    text = doc.read_text(encoding="utf-8")
    missing = [r for r in REASONS if f"`{r}`" not in text]
    assert not missing


@pytest.mark.parametrize(
    ("fault", "reason"),
    [
        (lambda e, i: e + 21.0, "implausible_emg"),  # 10x the training maximum (2.1)
        (lambda e, i: -e, "implausible_emg"),  # negative MAV
        (lambda e, i: np.full_like(e, 0.3), "stuck_emg"),  # a frozen frame
        (lambda e, i: np.zeros_like(e), "stuck_emg"),  # all-zero EMG
    ],
)
def test_sustained_implausible_emg_is_safe_within_one_second_and_recovers(fault, reason):
    ctrl = make()
    e, a, _ = stream(0, n_cycles=12)
    ok = run(ctrl, e[:200], a[:200])
    assert not ok[-1].safe
    bad = [ctrl.step(fault(e[i], i), a[i], "touch", timestamp_s=i * 0.05)
           for i in range(200, 600)]  # 20 s of the fault
    # safe from at most 1 s (20 frames) after the onset to the end, with the reason named
    assert all(d.safe and d.actuation == "hold" for d in bad[20:])
    assert all(reason in d.reasons for d in bad[20:])
    good = [ctrl.step(e[i], a[i], "touch", timestamp_s=i * 0.05) for i in range(600, 900)]
    # the held frames leave the 5 s window, then the controller acts again
    assert not any(d.safe for d in good[110:])


def test_implausible_acc_jump_and_range():
    ctrl = make()
    e, a, _ = stream(0, n_cycles=8)
    run(ctrl, e[:200], a[:200])
    far = [ctrl.step(e[i], a[i] + np.array([0.0, 0.0, 1e6]), "touch") for i in range(200, 260)]
    assert all("implausible_acc" in d.reasons for d in far)
    good = [ctrl.step(e[i], a[i], "touch") for i in range(260, 520)]
    assert not any(d.safe for d in good[110:])


class _Raises:
    """An input whose conversion throws something other than the usual errors."""

    def __float__(self):
        raise RuntimeError("no float")

    def __array__(self, dtype=None, copy=None):
        raise RuntimeError("no array")

    def __len__(self):
        return N_CH


class _HugeList(list):
    """A frame of 10 million values: refused on its length, never converted."""

    def __len__(self):
        return 10_000_000

    def __array__(self, dtype=None, copy=None):
        raise AssertionError("converted a frame of the wrong length")


class _BadHash(str):
    def __hash__(self):
        raise RuntimeError("no hash")

    def __eq__(self, other):
        raise RuntimeError("no eq")


def test_a_frame_whose_reading_throws_is_a_bad_frame_never_an_exception():
    ctrl = make()
    e, a, _ = stream(0)
    run(ctrl, e[:130], a[:130])
    assert ctrl.step(_Raises(), a[130], "touch", timestamp_s=6.5).reason == "bad_emg"
    assert ctrl.step([_Raises()] * N_CH, a[131], "touch", timestamp_s=6.55).reason == "bad_emg"
    assert ctrl.step(e[132], _Raises(), "touch", timestamp_s=6.6).reason == "bad_acc"
    assert ctrl.step(e[133], a[133], "touch", timestamp_s=_Raises()).reason == "bad_timestamp"
    assert ctrl.step(_HugeList(), a[134], "touch", timestamp_s=6.7).reason == "bad_emg"
    # a str subclass is read as the plain string it holds, whatever its own methods do
    d = ctrl.step(e[135], a[135], _BadHash("touch"), timestamp_s=6.75)
    assert d.force_state == "touch" and "unknown_force_state" not in d.reasons
    d = ctrl.step(e[136], a[136], _BadHash("squeeze"), timestamp_s=6.8)
    assert "unknown_force_state" in d.reasons
