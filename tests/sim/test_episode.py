"""The closed loop (sim.episode): scripted controllers drive the hand, the force state returns."""

from collections import Counter

import gymnasium
import numpy as np
import pytest

from shared_control.errors import SharedControlError, UnknownLabelError
from shared_control.sim import (
    ENV_ID,
    ClosedLoopEnv,
    EpisodePlan,
    FrameDecision,
    FrameTruth,
    OracleController,
    ShadowHandADLEnv,
    run_episode,
)
from shared_control.sim._script import carry_plan, grasp_and_lift
from shared_control.sim.episode import habitual_plan, scripted_episode


def _head(plan, first_subtask_after_lift):
    """The plan up to the first frame of ``first_subtask_after_lift``."""
    return plan.head(plan.subtasks.index(first_subtask_after_lift))


class _Recorder:
    """Wraps a controller, recording the force states it is given."""

    def __init__(self, inner):
        self.inner, self.seen, self.resets = inner, [], 0

    def reset(self):
        self.resets += 1
        self.inner.reset()

    def step(self, emg, acc, force_state):
        self.seen.append(force_state)
        return self.inner.step(emg, acc, force_state)


def test_oracle_closes_the_loop_on_the_cup(env, profile):
    plan = _head(habitual_plan(profile, "drink_from_cup"), "tilt_cup")
    ctrl = _Recorder(OracleController(profile, plan))
    calls = []

    def on_frame(i, loop, decision, truth):
        calls.append((i, type(loop), type(decision), type(truth)))

    res = run_episode(env, ctrl, plan, profile=profile, seed=0, on_frame=on_frame)
    assert ctrl.resets == 1 and res.n_frames == plan.n_frames == len(ctrl.seen) == len(calls)
    assert calls[0] == (0, ClosedLoopEnv, FrameDecision, FrameTruth)
    assert ctrl.seen[0] == "no_contact" and "gripping" in ctrl.seen
    assert res.actuation_agreement == 1.0 and res.n_faults == 0 and not res.safe_reasons
    assert res.success and res.picked_up and res.drops == 0
    assert res.stretches[0]["first_subtask"] == "lift_cup" and res.stretches[0]["picked_up"]
    assert res.lifted.shape == res.held.shape == res.carried.shape == (plan.n_frames,)
    assert res.carried[plan.subtasks.index("lift_cup")] and not res.carried[0]
    acts = {row["actuation"] for row in res.trace}
    assert {"open_hand", "closed_pinch", "wrist_supinate"} <= acts
    row = res.trace[-1]
    assert set(row) >= {"frame", "time_s", "subtask", "force_state", "truth", "actuation",
                        "pred_subtask", "safe", "fault", "object_height_m", "lifted", "carried"}
    d = res.to_dict()
    assert d["adl"] == "drink_from_cup" and d["object"] == "cup"
    assert len(d["trace"]) == len(plan.subtasks)
    assert row["time_s"] == pytest.approx(0.05 * plan.n_frames)  # 50 ms frames


class _Faulty:
    def __init__(self):
        self.n = 0

    def step(self, emg, acc, force_state):
        self.n += 1
        if self.n % 3 == 0:
            raise SharedControlError("sensor unplugged")

        class D:
            actuation = "moonwalk" if self.n % 3 == 1 else "open_hand"

        return D()


def test_faults_fall_back_to_the_safe_actuation(env, profile):
    plan = EpisodePlan("open_jar", ("reach_jar",) * 9)
    res = run_episode(env, _Faulty(), plan, profile=profile, seed=0)
    acts = [r["actuation"] for r in res.trace]
    assert acts[:3] == [profile.safe_actuation, "open_hand", profile.safe_actuation]
    assert res.fault_kinds == Counter({"unknown_actuation": 3, "controller_error": 3})
    assert res.n_faults == 6 and "sensor unplugged" in res.trace[2]["fault"]


class _SafeFirst:
    """Fails safe for 4 frames (reasons as a '+' string, then as a tuple), then opens."""

    def __init__(self):
        self.n = 0

    def reset(self):
        self.n = 0

    def step(self, emg, acc, force_state):
        self.n += 1

        class D:
            actuation = "hold" if self.n <= 4 else "open_hand"
            safe = self.n <= 4
            reason = "warming_up+low_confidence" if self.n <= 2 else "no_subtask"

        if self.n in (3, 4):
            D.reasons = ("no_subtask",)
        return D()


def test_safe_reasons_are_counted_structurally(env, profile):
    res = run_episode(env, _SafeFirst(), EpisodePlan("open_jar", ("reach_jar",) * 6),
                      profile=profile)
    assert res.safe_reasons == Counter({"warming_up": 2, "low_confidence": 2, "no_subtask": 2})
    assert res.n_safe == 4 and res.n_faults == 0
    assert [r["safe"] for r in res.trace][:3] == ["warming_up+low_confidence"] * 2 + ["no_subtask"]


def test_oracle_rejects_unknown_labels(profile):
    with pytest.raises(UnknownLabelError):
        OracleController(profile, EpisodePlan("open_jar", ("reach_jar", "fly")))
    with pytest.raises(UnknownLabelError):
        OracleController(profile, EpisodePlan("juggling", ("reach_jar",)))
    with pytest.raises(ValueError, match="no frames"):
        EpisodePlan("open_jar", ())


def test_trial_like_objects_and_frame_period(env, profile):
    subs = ["reach_toothbrush"] * 10 + ["grasp_toothbrush"] * 10

    class Trial:
        adl, subject, trial = "brush_teeth", "S9", 3
        subtask = np.array(subs)
        emg = np.zeros((20, 59))
        acc = np.zeros((20, 3))

    res = run_episode(env, OracleController(profile, Trial), Trial, profile=profile)
    assert res.object == "toothbrush" and res.n_frames == 20
    assert (res.subject, res.trial) == ("S9", 3)
    assert not res.success and not res.picked_up  # never lifted: no lift in the plan
    with pytest.raises(ValueError, match="multiple"):
        run_episode(env, OracleController(profile, Trial), Trial, profile=profile,
                    frame_s=0.033)


def test_carry_plan_from_the_profile(profile):
    labels = (["reach_jar"] * 2 + ["grasp_jar"] * 2 + ["lift_jar"] * 3 + ["place_jar"] * 2
              + ["release_jar"] * 2 + ["reach_cap"] + ["grasp_cap"] + ["untwist"] * 2
              + ["realign"] + ["place_cap"] * 2 + ["release_cap"])
    plan = carry_plan(profile, "open_jar", labels)
    # Stretch 0: lift_jar .. place_jar (its put-down); realign opens the hand (gripping ->
    # release), place_cap (a carry) starts stretch 1, release_cap ends it.
    assert plan.first_subtask == ("lift_jar", "place_cap")
    assert list(plan.stretch) == [-1] * 4 + [0] * 5 + [-1] * 7 + [1] * 2 + [-1]
    assert list(np.flatnonzero(plan.lowering)) == [7, 8]


class _OpenWhenCarrying:
    """The oracle, except that it opens the hand in ``carry_bulb`` (a premature release)."""

    def __init__(self, profile, plan):
        self.oracle = OracleController(profile, plan)

    def reset(self):
        self.oracle.reset()

    def step(self, emg, acc, force_state):
        d = self.oracle.step(emg, acc, force_state)
        if d.subtask == "carry_bulb" and d.frame >= self.oracle.subtasks.index("carry_bulb") + 10:
            return type(d)(d.frame, "release", d.adl, d.subtask, force_state)
        return d


def test_a_dropped_object_is_a_failure(env, profile):
    # The bulb is held up for more than 1 s after lift_bulb, then let go while the profile
    # carries it: the old criterion (held up >= 1 s once) called that a success.
    plan = _head(habitual_plan(profile, "screw_lightbulb"), "raise_to_socket")
    plan = EpisodePlan(plan.adl, plan.subtasks + ("carry_bulb",) * 40)
    good = run_episode(env, OracleController(profile, plan), plan, profile=profile, seed=1)
    assert good.success and good.drops == 0
    bad = run_episode(env, _OpenWhenCarrying(profile, plan), plan, profile=profile, seed=1)
    assert bad.max_lifted_s >= 1.0  # the old test's success
    assert not bad.success and bad.picked_up and bad.drops == 1
    assert plan.subtasks[bad.drop_frames[0]] == "carry_bulb"


class _Always:
    def __init__(self, name):
        self.name = name

    def step(self, emg, acc, force_state):
        class D:
            actuation = self.name

        return D()


def test_the_user_lifts_only_a_held_object(env, profile):
    plan = EpisodePlan("brush_teeth", ("reach_toothbrush",) * 30 + ("lift_toothbrush",) * 20)
    loop = ClosedLoopEnv(env)
    run_episode(loop, _Always("open_hand"), plan, profile=profile)
    assert loop.arm_target[1] == 0.0  # an open hand never holds: the arm stays down
    res = run_episode(loop, _Always("power_grasp"), plan, profile=profile)
    assert loop.arm_target[1] > 0.0 and res.max_height_m > 0.01


def test_the_put_down_lowers_the_held_object_onto_the_table(env, profile):
    plan = _head(habitual_plan(profile, "brush_teeth"), "hold_out_brush")
    plan = EpisodePlan(plan.adl, plan.subtasks + ("place_toothbrush",) * 40)
    loop = ClosedLoopEnv(env)
    res = run_episode(loop, OracleController(profile, plan), plan, profile=profile, seed=0)
    assert res.success and res.carried[-1]
    assert loop.object_in_hand and loop.object_supported and loop.object_height_m < 0.02


def test_the_registered_time_limit_ends_the_episode(profile):
    short = gymnasium.make(ENV_ID, max_episode_steps=7)
    try:
        res = run_episode(short, _Always("hold"), EpisodePlan("open_jar", ("reach_jar",) * 5),
                          profile=profile)
    finally:
        short.close()
    assert res.truncated and not res.terminated and res.n_frames == 2 and res.n_plan_frames == 5


def test_no_slip_reported_while_the_object_stands_on_the_table(profile):
    # While the fingers close on the jar standing on the table it moves: the detector alone
    # calls that a slip; the environment reports touch or gripping instead.
    env = ShadowHandADLEnv()
    raw, reported = [], []
    detect, observe = env.detector.read, env._observe_contacts

    def read(forces, slip):
        out = detect(forces, slip)
        raw.append((out.state, env._on_support))
        return out

    def observed(first=False):
        observe(first)
        reported.append((env._reading.state, env._on_support))

    env.detector.read, env._observe_contacts = read, observed
    plan = _head(habitual_plan(profile, "open_jar"), "place_jar")
    run_episode(env, OracleController(profile, plan), plan, profile=profile, seed=0)
    env.close()
    assert ("slipping", True) in raw  # the case arises...
    assert ("slipping", True) not in reported  # ...and is not reported as a slip
    assert any(s == "gripping" for s, _ in reported)


def test_scripted_episode_and_grasps(env, profile):
    res = scripted_episode(env, profile, "comb_hair", seed=0)
    assert res.success and res.force_state_counts["gripping"] > 0
    base = env.unwrapped
    g = grasp_and_lift(base, obj="bulb", seed=1)
    assert g["grip"] == "tripod_grip" and g["success"]
    # The mug hangs from its handle in the hook grip (the handle's top strut on the fingers).
    g = grasp_and_lift(base, obj="cup", seed=1)
    assert g["grip"] == "hook_grip" and g["success"] and g["final_height_m"] > 0.05
    assert g["force_states_seen"][0] == "no_contact" and "gripping" in g["force_states_seen"]
    # Contact priorities: the object's friction, not the hand's larger one, holds it.
    assert grasp_and_lift(base, obj="toothbrush", seed=0)["success"]
    slippery = grasp_and_lift(base, obj="toothbrush", seed=0, reset_options={"friction": 0.1})
    assert not slippery["success"]


def test_the_oracle_holds_the_brush_through_raise_to_mouth(env, profile):
    # The profile's own actuations (l_grip to hold the brush out, hold during the paste, then
    # wrist_flex) keep the brush through raise_to_mouth over placement seeds, also with the
    # synthetic trials' long paste (3x the habitual segments). With the handle 20 mm from the
    # palm centre the folded fingers pushed it out of their curl (seed 3 of the habitual plan).
    subs = list(habitual_plan(profile, "brush_teeth").subtasks)
    subs = subs[:subs.index("brush_front")]
    for k in (1, 3):
        frames = [s for s in subs for _ in range(k if s in ("hold_out_brush",
                                                             "apply_toothpaste") else 1)]
        plan = EpisodePlan("brush_teeth", tuple(frames + ["brush_front"] * 20))
        for seed in range(6):
            res = run_episode(env, OracleController(profile, plan), plan, profile=profile,
                              seed=seed)
            assert res.success and res.drops == 0, (k, seed, res.drop_frames)
