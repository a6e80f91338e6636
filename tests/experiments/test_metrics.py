"""User-level metrics on hand-made decision streams, each with exact expected numbers.

The trial (ADL ``pick`` of a four-step profile, 20 Hz, 40 frames = 2 s)::

    frames   sub-task  force state            true actuation
    0-9      reach     no_contact             open_hand
    10-11    grasp     no_contact             open_hand
    12-13    grasp     touch                  power_grasp
    14-19    grasp     gripping               hold
    20-29    carry     gripping               wrist_flex
    30-31    release   gripping               release
    32-39    release   no_contact             release

True changes: frames 12, 14, 20, 30 (4). Sub-task boundaries: 10 (no actuation change: not a
transition), 20 and 30 (transitions). Release sub-tasks: reach (open_hand whatever the force)
and release.
"""

from __future__ import annotations

import numpy as np
import pytest

from shared_control.control import Decision
from shared_control.data import Profile, default_profile
from shared_control.experiments import metrics
from shared_control.experiments.metrics import DecisionStream, TrialTruth

GRIP = {"no_contact": "open_hand", "touch": "power_grasp", "slipping": "tighten_grip"}
PROFILE = Profile.from_dict({
    "name": "tiny",
    "actuations": ["open_hand", "power_grasp", "tighten_grip", "hold", "wrist_flex",
                   "release"],
    "safe_actuation": "hold",
    "adl": [{"name": "pick", "subtask": [
        {"name": "reach", "actuation": "open_hand"},
        {"name": "grasp", "actuation": GRIP | {"gripping": "hold"}},
        {"name": "carry", "actuation": GRIP | {"gripping": "wrist_flex"}},
        {"name": "release", "actuation": "release"},
    ]}],
})

SUB = ["reach"] * 10 + ["grasp"] * 10 + ["carry"] * 10 + ["release"] * 10
FS = (["no_contact"] * 12 + ["touch"] * 2 + ["gripping"] * 6 + ["gripping"] * 10
      + ["gripping"] * 2 + ["no_contact"] * 8)
TRUTH = TrialTruth(adl="pick", subtask=tuple(SUB), force_state=tuple(FS), subject="S1")
WANT = ["open_hand"] * 12 + ["power_grasp"] * 2 + ["hold"] * 6 + ["wrist_flex"] * 10 \
    + ["release"] * 10


def stream(edits: dict[int, dict] | None = None) -> DecisionStream:
    """The perfect stream with some frames replaced (keys: DecisionStream field names)."""
    rows = [{"actuation": w, "safe": False, "reason": "", "adl": "pick", "subtask": s,
             "recalled": w} for w, s in zip(WANT, SUB, strict=True)]
    for f, change in (edits or {}).items():
        rows[f] = rows[f] | change
    return DecisionStream(**{k: tuple(r[k] for r in rows) for k in rows[0]})


def test_truth_is_the_profile_actuation():
    assert metrics.true_actuations(PROFILE, TRUTH) == tuple(WANT)
    assert metrics.release_subtasks(PROFILE, "pick") == {"reach", "release"}


def test_perfect_stream():
    m = metrics.evaluate(stream(), TRUTH, PROFILE)
    assert (m.n_correct, m.n_frames, m.accuracy) == (40, 40, 1.0)
    assert (m.changes, m.true_changes) == (4, 4)
    assert m.latencies_ms.tolist() == [0.0, 0.0]
    assert m.missed.tolist() == [False, False]
    assert (m.harmful_frames, m.harmful_events) == (0, 0)
    assert m.causes == dict.fromkeys(metrics.CAUSES, 0)
    assert m.frame_cause == ("",) * 40
    s = metrics.summarize([m])
    assert s["changes_ratio"] == 1.0
    assert s["changes_per_min"] == pytest.approx(120.0)  # 4 changes in 2 s
    assert (s["latency_ms_p50"], s["latency_ms_p90"], s["n_missed"]) == (0.0, 0.0, 0)


def test_chattering_stream():
    # During carry the hand flips wrist_flex <-> hold every frame: frames 21 and 23 recall the
    # wrong actuation for the right sub-task, frames 25, 27, 29 still track the grasp.
    edits = {f: {"actuation": "hold", "recalled": "hold"} for f in (21, 23)}
    edits |= {f: {"actuation": "hold", "recalled": "hold", "subtask": "grasp"}
              for f in (25, 27, 29)}
    m = metrics.evaluate(stream(edits), TRUTH, PROFILE)
    assert m.n_correct == 35
    assert (m.changes, m.true_changes) == (13, 4)  # 12, 14, 20..29 (10), 30
    assert m.causes == {"warmup": 0, "failsafe": 0, "policy": 0, "adl": 0, "lag": 3, "intent": 0,
                        "recall": 2}
    # the carry's wrist_flex is right on every other frame but never stays for SETTLE_FRAMES
    # (5) frames before the segment ends: missed; the release is reached at once
    assert m.latencies_ms.tolist() == [metrics.DEFAULT_LATENCY_CAP_MS, 0.0]
    assert m.missed.tolist() == [True, False]
    assert m.harmful_frames == 0
    s = metrics.summarize([m])
    assert s["changes_ratio"] == 3.25
    assert s["changes_per_min"] == pytest.approx(390.0)
    assert s["true_changes_per_min"] == pytest.approx(120.0)
    assert s["accuracy"] == 0.875


def test_late_stream():
    # 1 s warm-up is 4 frames here; the hand follows each transition late: hold until frame 25
    # (5 frames = 250 ms after the carry starts), wrist_flex until frame 33 (150 ms).
    edits = {f: {"actuation": "hold", "safe": True, "reason": "warming_up", "adl": None,
                 "subtask": None, "recalled": None} for f in range(4)}
    edits |= {f: {"actuation": "hold", "recalled": "hold", "subtask": "grasp"}
              for f in range(20, 25)}
    edits |= {f: {"actuation": "wrist_flex", "recalled": "wrist_flex", "subtask": "carry"}
              for f in range(30, 33)}
    m = metrics.evaluate(stream(edits), TRUTH, PROFILE)
    assert m.n_correct == 28
    assert m.latencies_ms.tolist() == [250.0, 150.0]
    assert m.missed.tolist() == [False, False]
    assert m.causes == {"warmup": 4, "failsafe": 0, "policy": 0, "adl": 0, "lag": 8, "intent": 0,
                        "recall": 0}
    assert m.frame_cause[:5] == ("warmup",) * 4 + ("",)
    assert (m.changes, m.n_safe) == (5, 4)  # 4, 12, 14, 25, 33
    s = metrics.summarize([m])
    assert s["latency_ms_p50"] == pytest.approx(200.0)
    assert s["latency_ms_p90"] == pytest.approx(240.0)
    assert s["changes_ratio"] == 1.25
    assert s["accuracy"] == 0.7
    assert s["cause_share"]["lag"] == pytest.approx(0.2)


def test_drop_stream():
    # Frame 16: the hand releases the grasped object (decided sub-task "release", ahead);
    # frames 24-26: the ADL is lost and the hand opens mid-carry; frames 30-39: the release is
    # withheld by a low-confidence fail-safe although the recall was right (never released).
    edits = {16: {"actuation": "release", "recalled": "release", "subtask": "release"}}
    edits |= {f: {"actuation": "open_hand", "recalled": "open_hand", "adl": "other",
                  "subtask": "reach"} for f in (24, 25, 26)}
    edits |= {f: {"actuation": "hold", "safe": True, "reason": "low_confidence"}
              for f in range(30, 40)}
    m = metrics.evaluate(stream(edits), TRUTH, PROFILE)
    assert (m.harmful_frames, m.harmful_events) == (4, 2)
    assert m.causes == {"warmup": 0, "failsafe": 10, "policy": 0, "adl": 3, "lag": 0, "intent": 1,
                        "recall": 0}
    assert m.harmful_causes == {"warmup": 0, "failsafe": 0, "policy": 0, "adl": 3, "lag": 0,
                                "intent": 1, "recall": 0}
    assert m.n_correct == 26
    assert m.changes == 8  # 12, 14, 16, 17, 20, 24, 27, 30
    # carry starts right but the ADL is lost at frame 24: the right actuation stays from frame
    # 27 to the segment's end (350 ms); the release never comes: missed, counted at the cap.
    assert m.latencies_ms.tolist() == [350.0, metrics.DEFAULT_LATENCY_CAP_MS]
    assert m.missed.tolist() == [False, True]
    s = metrics.summarize([m])
    assert (s["n_missed"], s["harmful_frames"], s["harmful_events"]) == (1, 4, 2)
    assert s["latency_ms_p50"] == pytest.approx(2675.0)  # of [350, 5000]
    assert s["wrong_frames"] == 14
    assert s["changes_ratio"] == 2.0


def test_opening_during_a_release_subtask_is_not_harmful():
    # Releasing at frames 30-31 is right (release sub-task, still gripping); opening during the
    # reach is not harmful either (nothing held).
    m = metrics.evaluate(stream({0: {"actuation": "release", "recalled": "release"}}), TRUTH,
                         PROFILE)
    assert m.harmful_frames == 0
    assert m.causes["recall"] == 1


def test_a_dwell_holding_a_right_recall_is_the_policy():
    # The recall already answers wrist_flex at frame 20, the sent actuation stays hold for 2
    # frames (a 3-frame dwell): 100 ms of latency charged to the policy, not to a layer.
    edits = {f: {"actuation": "hold"} for f in (20, 21)}
    m = metrics.evaluate(stream(edits), TRUTH, PROFILE)
    assert m.causes["policy"] == 2 and sum(m.causes.values()) == 2
    assert m.latencies_ms.tolist() == [100.0, 0.0]


def test_latency_cap_turns_a_slow_transition_into_a_miss():
    edits = {f: {"actuation": "hold", "recalled": "hold", "subtask": "grasp"}
             for f in range(20, 25)}
    m = metrics.evaluate(stream(edits), TRUTH, PROFILE, latency_cap_ms=200.0)
    assert m.latencies_ms.tolist() == [200.0, 0.0]
    assert m.missed.tolist() == [True, False]


def test_pooling_is_a_sum_over_trials_and_subjects():
    late = {f: {"actuation": "hold", "recalled": "hold", "subtask": "grasp"}
            for f in range(20, 25)}
    other = TrialTruth(adl="pick", subtask=tuple(SUB), force_state=tuple(FS), subject="S2",
                       trial=1)
    ms = [metrics.evaluate(stream(), TRUTH, PROFILE),
          metrics.evaluate(stream(late), other, PROFILE)]
    s = metrics.summarize(ms)
    assert (s["n_trials"], s["n_frames"], s["duration_s"]) == (2, 80, 4.0)
    assert s["accuracy"] == 75 / 80
    assert (s["changes"], s["true_changes"]) == (8, 8)
    assert s["n_transitions"] == 4
    assert s["latency_ms_p50"] == 0.0
    assert s["latency_ms_p90"] == pytest.approx(175.0)  # [0, 0, 0, 250]
    assert s["causes"]["lag"] == 5
    assert s["accuracy"] + sum(s["cause_share"].values()) == pytest.approx(1.0)
    per = metrics.by_subject(ms)
    assert list(per) == ["S1", "S2"]
    assert (per["S1"]["accuracy"], per["S2"]["accuracy"]) == (1.0, 35 / 40)
    assert metrics.by_adl(ms)["pick"]["n_frames"] == 80


def test_empty_summary_is_nan_not_an_error():
    s = metrics.summarize([])
    assert s["n_frames"] == 0
    assert np.isnan(s["accuracy"]) and np.isnan(s["latency_ms_p50"])


def test_decisions_are_read_from_controller_decisions():
    ds = [Decision(frame=f, actuation=w, safe=False, adl="pick", subtask=s,
                   recalled_actuation=w) for f, (w, s) in enumerate(zip(WANT, SUB, strict=True))]
    ds[3] = Decision(frame=3, actuation="hold", safe=True, reason="bad_emg+low_confidence",
                     adl="pick", subtask="reach", recalled_actuation="open_hand")
    m = metrics.evaluate(ds, TRUTH, PROFILE)
    assert m.n_correct == 39 and m.causes["failsafe"] == 1 and m.n_safe == 1


def test_truth_from_a_trial_keeps_repeated_segments_apart():
    # Two segments of the same sub-task: the boundary between them is a segment boundary.
    t = TrialTruth(adl="pick", subtask=("carry",) * 4, force_state=("gripping",) * 2
                   + ("touch",) * 2, segment=(0, 0, 1, 1))
    m = metrics.evaluate(stream_of(["wrist_flex", "wrist_flex", "wrist_flex", "power_grasp"]),
                         t, PROFILE)
    assert m.latencies_ms.tolist() == [50.0]
    default_seg = TrialTruth(adl="pick", subtask=("carry",) * 4, force_state=("gripping",) * 4)
    assert default_seg.segment == (0, 0, 0, 0)


def stream_of(actuations: list[str]) -> DecisionStream:
    return DecisionStream(actuation=tuple(actuations))


class TwoTrials:
    """A stand-in dataset of one subject with trial numbers 0 and 1."""

    subjects = ("S1",)
    trials = tuple(type("T", (), {"trial": k, "subject": "S1"}) for k in (0, 1))

    def select(self, subject=None):
        return self

    def __len__(self):
        return 2


def test_bad_inputs_name_the_problem():
    with pytest.raises(ValueError, match="decision stream has 39 frames"):
        metrics.evaluate(stream_of(WANT[:-1]), TRUTH, PROFILE)
    with pytest.raises(ValueError, match="safe has 2 frames"):
        DecisionStream(actuation=("hold",), safe=(True, False))
    with pytest.raises(ValueError, match=r"actuation\[0\]"):
        DecisionStream(actuation=(None,))
    with pytest.raises(ValueError, match="force_state has 1 frames"):
        TrialTruth(adl="pick", subtask=("reach", "reach"), force_state=("touch",))
    with pytest.raises(ValueError, match="frame_rate_hz"):
        TrialTruth(adl="pick", subtask=("reach",), force_state=("touch",), frame_rate_hz=0)
    with pytest.raises(ValueError, match="latency_cap_ms"):
        metrics.evaluate(stream(), TRUTH, PROFILE, latency_cap_ms=-1)
    with pytest.raises(ValueError, match="folds"):
        metrics.stream_folds(TwoTrials(), None, folds="kfold")


def test_release_subtasks_of_the_paper_profile():
    rel = metrics.release_subtasks(default_profile(), "open_jar")
    assert {"place_jar", "release_jar", "realign", "place_cap", "release_cap"} <= rel
    assert not {"grasp_jar", "lift_jar", "untwist", "pour_contents"} & rel


def test_plot_of_a_sweep(tmp_path):
    result = {"levels": [1.0, 2.0], "report_subjects": ["S3", "S4"], "results": {
        "paper": [{"difficulty": 1.0, "accuracy": 0.6}, {"difficulty": 2.0, "accuracy": 0.4}],
        "ours": [{"difficulty": 1.0, "accuracy": 0.8}, {"difficulty": 2.0, "accuracy": 0.7}]}}
    path = tmp_path / "sweep.png"
    metrics.plot(result, path)
    assert path.stat().st_size > 1000


# --------------------------------------------------------------------- real controller, tiny
TINY = {"dim": 512, "n_kernels": 84, "random_state": 0}
TWO_ADLS = ("drink_from_cup", "brush_teeth")


def test_stream_folds_replays_every_held_out_trial():
    from shared_control.data.synthetic import generate

    profile = default_profile()
    data = generate(profile, n_subjects=1, n_trials=2, seed=0, adls=TWO_ADLS)
    parts = metrics.stream_folds(data, profile, folds="loto", controller_params=TINY,
                                 on_fold=lambda ctrl, test, subject: len(test))
    assert [(p["subject"], p["test_trials"], p["extra"]) for p in parts] == \
        [("S1", [0], 2), ("S1", [1], 2)]
    ms = [m for p in parts for m in p["metrics"]]
    assert sorted((m.adl, m.trial) for m in ms) == sorted(
        (a, k) for a in TWO_ADLS for k in (0, 1))
    for m in ms:
        assert m.n_frames == data.select(adl=m.adl, trials=[m.trial]).trials[0].n_frames
        assert m.n_correct + sum(m.causes.values()) == m.n_frames
    with pytest.raises(ValueError, match="S9"):
        metrics.stream_folds(data, profile, ["S9"], controller_params=TINY)


def _fold_end(ctrl, test, subject):
    import time

    return time.time()


def test_stream_folds_dispatches_the_marked_folds_first_and_keeps_the_order():
    from shared_control.data.synthetic import generate

    profile = default_profile()
    data = generate(profile, n_subjects=1, n_trials=3, seed=0, adls=TWO_ADLS)
    parts = metrics.stream_folds(data, profile, folds="loto", controller_params=TINY, n_jobs=2,
                                 on_fold=_fold_end, first=lambda s, trials: trials == [2])
    assert [p["test_trials"] for p in parts] == [[0], [1], [2]]
    # two workers: trial 2's fold starts with trial 0's, trial 1's waits for one of them
    assert parts[1]["extra"] > parts[2]["extra"]
    assert [{m.trial for m in p["metrics"]} for p in parts] == [{0}, {1}, {2}]


def test_difficulty_sweep_returns_plain_data(tmp_path):
    result = metrics.difficulty_sweep((1.0, 2.0), n_subjects=1, n_trials=2,
                                      tuning_subjects=(), report_subjects=("S1",),
                                      controller_params=TINY, adls=TWO_ADLS)
    assert result["levels"] == [1.0, 2.0] and result["pipelines"] == ["paper", "ours"]
    for rows in result["results"].values():
        assert [r["difficulty"] for r in rows] == [1.0, 2.0]
        assert all(0.0 <= r["accuracy"] <= 1.0 for r in rows)
        assert all(r["per_subject"]["S1"] == r["accuracy"] for r in rows)
    metrics.plot(result, tmp_path / "sweep.png")
    assert (tmp_path / "sweep.png").exists()


def test_letgo_transitions_are_the_openings_of_a_held_object():
    # Of the two transitions (20: carry, wrist_flex; 30: release while still gripping) only the
    # release opens a held object.
    m = metrics.evaluate(stream(), TRUTH, PROFILE)
    assert m.letgo.tolist() == [False, True]
    s = metrics.summarize([m])
    assert (s["n_letgo"], s["n_letgo_missed"], s["letgo_ms_p50"]) == (1, 0, 0.0)


def test_a_hand_that_waits_to_let_go_is_late_and_one_that_never_does_is_missed():
    # Closed-loop style: the hand keeps gripping into the release. Late: hold until frame 36
    # (300 ms); never: hold to the end of the trial (missed, at the cap).
    late = {f: {"actuation": "hold", "recalled": "hold", "subtask": "carry"}
            for f in range(30, 36)}
    never = {f: {"actuation": "hold", "recalled": "hold", "subtask": "carry"}
             for f in range(30, 40)}
    ms = [metrics.evaluate(stream(late), TRUTH, PROFILE),
          metrics.evaluate(stream(never), TRUTH, PROFILE)]
    assert ms[0].latencies_ms.tolist() == [0.0, 300.0]
    assert ms[1].missed.tolist() == [False, True]
    s = metrics.summarize(ms)
    assert (s["n_letgo"], s["n_letgo_missed"]) == (2, 1)
    assert s["letgo_ms_p50"] == pytest.approx((300.0 + metrics.DEFAULT_LATENCY_CAP_MS) / 2)
    # The carry transitions (0 ms) are in the overall figures, not in the let-go ones.
    assert s["n_transitions"] == 4 and s["latency_ms_p50"] == pytest.approx(150.0)


def test_opening_after_the_recorded_hand_let_go_is_not_a_letgo():
    # The recorded hand opened before the sub-task's first frame: nothing held at b - 1.
    fs = list(FS)
    fs[29] = "touch"
    truth = TrialTruth(adl="pick", subtask=tuple(SUB), force_state=tuple(fs), subject="S1")
    want = metrics.true_actuations(PROFILE, truth)
    assert want[29] == "power_grasp"
    edits = {29: {"actuation": "power_grasp", "recalled": "power_grasp"}}
    m = metrics.evaluate(stream(edits), truth, PROFILE)
    assert m.letgo.tolist() == [False, False]
    assert np.isnan(metrics.summarize([m])["letgo_ms_p50"])


def test_a_stream_inside_one_segment_has_no_transition():
    # The first 10 frames (a closed-loop smoke run cut short): reach only.
    truth = TrialTruth(adl="pick", subtask=tuple(SUB[:10]), force_state=tuple(FS[:10]),
                       subject="S1")
    rows = stream()
    short = DecisionStream(**{k: getattr(rows, k)[:10] for k in
                              ("actuation", "safe", "reason", "adl", "subtask", "recalled")})
    m = metrics.evaluate(short, truth, PROFILE)
    assert m.latencies_ms.size == m.letgo.size == 0 and m.accuracy == 1.0
