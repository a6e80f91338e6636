"""Closed loop with scripted controllers: actuation drives the sim, the force state comes back."""

import numpy as np
import pytest

from shared_control.data import default_profile
from shared_control.errors import SharedControlError, UnknownLabelError
from shared_control.sim import ShadowHandADLEnv
from shared_control.sim.closed_loop import (
    HOLD_S,
    ReplayController,
    episode_frames,
    grasp_and_lift,
    habitual_frames,
    run_episode,
    scripted_episode,
)


@pytest.fixture(scope="module")
def env():
    e = ShadowHandADLEnv()
    yield e
    e.close()


@pytest.fixture(scope="module")
def profile():
    return default_profile()


def _cup_frames(profile):
    # reach, align, grasp, lift and raise the cup: drink_from_cup up to the segment after the
    # first lift.
    frames = habitual_frames(profile, "drink_from_cup")
    return frames[: episode_frames(profile, "drink_from_cup", frames)]


class _Recorder:
    """Replays a profile, recording the force states it is given."""

    def __init__(self, inner):
        self.inner, self.seen, self.resets = inner, [], 0

    def reset(self):
        self.resets += 1
        self.inner.reset()

    def step(self, emg, acc, force_state):
        self.seen.append(force_state)
        return self.inner.step(emg, acc, force_state)


def test_replay_controller_closes_the_loop_on_the_cup(env, profile):
    subs = _cup_frames(profile)
    ctrl = _Recorder(ReplayController(profile, "drink_from_cup", subs))
    res = run_episode(env, ctrl, profile=profile, adl="drink_from_cup", subtasks=subs, seed=0)
    assert ctrl.resets == 1 and res.n_frames == len(subs) == len(ctrl.seen)
    # The force state fed back changes as the hand reaches and closes.
    assert ctrl.seen[0] == "no_contact" and "gripping" in ctrl.seen
    assert res.actuation_agreement == 1.0 and res.n_faults == 0
    assert res.success and res.max_lifted_s >= HOLD_S
    acts = {row["actuation"] for row in res.trace}
    # align_handle pinches the handle and supinates; grasp_handle then keeps that grip.
    assert {"open_hand", "closed_pinch", "wrist_supinate"} <= acts
    row = res.trace[-1]
    assert set(row) >= {"frame", "time_s", "true_subtask", "actuation", "force_state",
                        "contact_force_n", "object_height_m", "fault"}
    d = res.to_dict()
    assert d["adl"] == "drink_from_cup" and d["object"] == "cup" and len(d["trace"]) == len(subs)
    # 50 ms frames = 5 simulation steps of 10 ms.
    assert row["time_s"] == pytest.approx(0.05 * len(subs))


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
    res = run_episode(env, _Faulty(), profile=profile, adl="open_jar",
                      subtasks=["reach_jar"] * 9, seed=0)
    acts = [r["actuation"] for r in res.trace]
    assert acts[0] == profile.safe_actuation == "hold"  # unknown actuation
    assert acts[1] == "open_hand"
    assert acts[2] == "hold"  # the controller raised
    assert res.n_faults == 6 and "sensor unplugged" in res.trace[2]["fault"]


def test_replay_rejects_unknown_subtasks(profile):
    with pytest.raises(UnknownLabelError):
        ReplayController(profile, "open_jar", ["reach_jar", "fly"])
    with pytest.raises(UnknownLabelError):
        ReplayController(profile, "juggling", ["reach_jar"])


def test_run_episode_with_a_trial_like_object(env, profile):
    subs = ["reach_toothbrush"] * 10 + ["grasp_toothbrush"] * 10

    class Trial:
        adl = "brush_teeth"
        subtask = np.array(subs)
        emg = np.zeros((20, 59))
        acc = np.zeros((20, 3))

    ctrl = ReplayController.from_trial(Trial, profile)
    res = run_episode(env, ctrl, Trial, profile=profile)
    assert res.object == "toothbrush" and res.n_frames == 20
    assert not res.success  # never lifted: lift_toothbrush was not part of the trial
    with pytest.raises(ValueError, match="multiple"):
        run_episode(env, ctrl, Trial, profile=profile, frame_s=0.033)


def test_scripted_episode_and_grasp(env, profile):
    res = scripted_episode(env, profile, "comb_hair", seed=0)
    assert res.success and res.force_state_counts["gripping"] > 0
    g = grasp_and_lift(env, obj="bulb", seed=1)
    assert g["grip"] == "tripod_grip" and g["success"]
    # The mug hangs from its handle in the hook grip (the handle's top strut on the fingers).
    g = grasp_and_lift(env, obj="cup", seed=1)
    assert g["grip"] == "hook_grip" and g["success"] and g["final_height_m"] > 0.05
    assert g["force_states_seen"][0] == "no_contact" and "gripping" in g["force_states_seen"]


class _Always:
    def __init__(self, name):
        self.name = name

    def step(self, emg, acc, force_state):
        class D:
            actuation = self.name

        return D()


def test_the_user_lifts_only_a_held_object(env, profile):
    subs = ["reach_toothbrush"] * 30 + ["lift_toothbrush"] * 20
    # An open hand never holds the object: the arm stays down through the lift segment.
    run_episode(env, _Always("open_hand"), profile=profile, adl="brush_teeth", subtasks=subs)
    assert env.arm_target[1] == 0.0
    # A power grasp holds it: the arm rises during the lift segment.
    res = run_episode(env, _Always("power_grasp"), profile=profile, adl="brush_teeth",
                      subtasks=subs)
    assert env.arm_target[1] > 0.0 and res.max_height_m > 0.01


def test_no_slip_reported_while_the_object_stands_on_the_table(env, profile):
    # While the fingers close on the jar standing on the table it moves: the detector alone
    # calls that a slip; the environment reports touch or gripping instead.
    frames = habitual_frames(profile, "open_jar")
    frames = frames[: episode_frames(profile, "open_jar", frames)]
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
    try:
        run_episode(env, ReplayController(profile, "open_jar", frames), profile=profile,
                    adl="open_jar", subtasks=frames, seed=0)
    finally:
        del env.detector.read, env._observe_contacts
    assert ("slipping", True) in raw  # the case arises...
    assert ("slipping", True) not in reported  # ...and is not reported as a slip
    assert any(s == "gripping" for s, _ in reported)


def test_object_friction_governs_the_grasp(env):
    # Contact priorities: the object's friction, not the hand's larger one, holds it.
    assert grasp_and_lift(env, obj="toothbrush", seed=0)["success"]
    slippery = grasp_and_lift(env, obj="toothbrush", seed=0, reset_options={"friction": 0.1})
    assert not slippery["success"]
