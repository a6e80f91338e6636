"""The ShadowHandADL environment: registration, spaces, postures and scripted force states."""

import gymnasium
import numpy as np
import pytest

from shared_control.data import default_profile
from shared_control.errors import UnknownLabelError
from shared_control.sim import (
    ACTUATIONS,
    ACTUATOR_NAMES,
    CAMERAS,
    ENV_ID,
    MAX_EPISODE_STEPS,
    POSTURES,
    ShadowHandADLEnv,
    object_for_adl,
)
from shared_control.sim._script import LIFT_M, REACH_M


@pytest.fixture(scope="module")
def env():
    e = ShadowHandADLEnv()
    yield e
    e.close()


def test_registered_and_makes():
    e = gymnasium.make(ENV_ID)
    try:
        assert isinstance(e.unwrapped, ShadowHandADLEnv)
        assert e.spec.max_episode_steps == MAX_EPISODE_STEPS == 30_000  # 300 s of 10 ms steps
    finally:
        e.close()


def test_model_has_20_hand_actuators_plus_roll(env):
    m = env.model
    hand = [m.actuator(i).name for i in range(m.nu) if m.actuator(i).name.startswith("robot0:A_")]
    assert len(hand) == 20
    assert env.action_space.shape == (21,) == (len(ACTUATOR_NAMES),)


def test_check_env(env):
    from gymnasium.utils.env_checker import check_env

    check_env(env, skip_render_check=True)


def test_profile_actuations_all_known(env):
    profile = default_profile()
    assert set(profile.actuations) == set(ACTUATIONS)
    with pytest.raises(UnknownLabelError, match="unknown actuation"):
        env.actuate("moonwalk")


def test_reset_places_adl_object_near_palm_with_seeded_jitter(env):
    for adl in default_profile().adls:
        obs, info = env.reset(seed=3, options={"adl": adl})
        assert info["object"] == object_for_adl(adl)
        assert info["force_state"] == "no_contact"
        assert abs(info["object_height_m"]) < 0.005  # standing on the table
        assert np.linalg.norm(obs["object_pos"]) < 0.2
    a = env.reset(seed=1, options={"adl": "open_jar"})[0]["object_pos"]
    b = env.reset(seed=1, options={"adl": "open_jar"})[0]["object_pos"]
    c = env.reset(seed=2, options={"adl": "open_jar"})[0]["object_pos"]
    np.testing.assert_allclose(a, b)
    assert not np.allclose(a, c)
    with pytest.raises(UnknownLabelError):
        env.reset(options={"object": "piano"})


def test_actuate_ramps_to_posture_then_holds(env):
    env.reset(seed=0, options={"object": "none"})
    env.actuate("power_grasp", n_steps=3)
    mid = env.targets["FFJ2"]
    goal = POSTURES["power_grasp"]["FFJ2"]
    assert 0.0 < mid < goal  # 30 ms into a 300 ms ramp
    env.actuate("power_grasp", n_steps=40)
    assert env.targets["FFJ2"] == pytest.approx(goal)
    q = env.data.qpos[env.model.joint("robot0:FFJ2").qposadr[0]]
    assert q > 0.6 * goal  # the joint followed its target
    before = env.targets
    env.actuate("hold", n_steps=10)
    assert env.targets == before


def test_tighten_release_relax_and_wrist(env):
    env.reset(seed=0, options={"object": "none"})
    env.actuate("spherical_grip", n_steps=40)
    grip = env.targets
    env.actuate("tighten_grip", n_steps=40)
    tight = env.targets
    assert tight["FFJ2"] > grip["FFJ2"] and tight["MFJ1"] > grip["MFJ1"]
    assert tight["FFJ3"] == grip["FFJ3"]  # abduction untouched
    env.actuate("wrist_pronate", n_steps=40)
    pron = env.targets
    assert pron["ROLL"] == pytest.approx(POSTURES["wrist_pronate"]["ROLL"])
    assert pron["FFJ2"] == tight["FFJ2"]  # fingers kept
    env.actuate("release", n_steps=40)
    rel = env.targets
    assert rel["FFJ2"] == pytest.approx(POSTURES["open_hand"]["FFJ2"])
    assert rel["ROLL"] == pron["ROLL"]  # release leaves the forearm
    env.actuate("relax", n_steps=40)
    assert env.targets["ROLL"] == 0.0 and env.targets["WRJ0"] == 0.0


def test_step_with_raw_action(env):
    env.reset(seed=0)
    info = env.step(np.zeros(21, dtype=np.float32))[4]
    lo, hi = env.model.actuator_ctrlrange[env.scene.hand_actuators].T
    np.testing.assert_allclose(env.data.ctrl[env.scene.hand_actuators], (lo + hi) / 2)
    assert info["actuation"] is None and info["contact_force_n"] >= 0.0
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(20))


def _states(env, plan):
    seen = [env.force_state]
    for kind, arg, n in plan:
        if kind == "arm":
            env.move_arm(**arg)
        elif kind == "push":
            env.push_object(arg)
        else:
            for _ in range(n):
                s = env.actuate(arg)[4]["force_state"]
                if s != seen[-1]:
                    seen.append(s)
    return seen


def test_scripted_touch(env):
    env.reset(seed=0, options={"object": "jar"})
    seen = _states(env, [("arm", {"reach_m": REACH_M, "duration_s": 0.3}, 0),
                         ("act", "open_hand", 60)])
    assert seen[0] == "no_contact" and "touch" in seen
    assert "gripping" not in seen and env.force_state == "touch"


def test_scripted_grip_then_slip(env):
    env.reset(seed=0, options={"object": "toothbrush"})
    seen = _states(env, [("arm", {"reach_m": REACH_M, "duration_s": 0.3}, 0),
                         ("act", "open_hand", 40), ("act", "power_grasp", 80),
                         ("arm", {"lift_m": LIFT_M, "duration_s": 0.5}, 0), ("act", "hold", 80)])
    assert env.force_state == "gripping", seen
    info = env.actuate("hold")[4]
    assert info["lifted"] and info["contact_force_n"] > 1.0
    # Pull the held object down: it slides through the fingers.
    seen = _states(env, [("push", (0.0, 0.0, -5.0), 0), ("act", "hold", 10)])
    assert "slipping" in seen


def test_actuation_names_go_through_step_and_the_wrappers():
    e = gymnasium.make(ENV_ID, max_episode_steps=3)
    try:
        e.reset(seed=0, options={"object": "none"})
        out = [e.step("power_grasp") for _ in range(3)]
        assert [o[3] for o in out] == [False, False, True]  # the time limit counted them
        assert out[-1][4]["actuation"] == "power_grasp"
        assert e.unwrapped.targets["FFJ2"] > 0.0
        with pytest.raises(UnknownLabelError):
            e.step("moonwalk")
    finally:
        e.close()


def test_named_cameras():
    assert set(CAMERAS) == {"grasp", "front", "side", "top"}
    assert ShadowHandADLEnv().camera == "grasp"  # the default shows the grasp
    with pytest.raises(ValueError, match="unknown camera"):
        ShadowHandADLEnv(camera="selfie")


def test_postures_are_the_data_layer_truth_mapped_to_the_joints():
    from shared_control.data import DEFAULT_POSTURES, HandPosture
    from shared_control.sim import _postures

    assert set(ACTUATIONS) == set(DEFAULT_POSTURES)
    for name, posture in DEFAULT_POSTURES.items():
        if isinstance(posture, HandPosture):
            assert dict(POSTURES[name]) == _postures.shadow_targets(posture)
    assert not hasattr(_postures, "_TABLE")  # no second table of joint targets
    # Wrist motions map to wrist joints only, finger grips to finger joints only.
    assert set(POSTURES["wrist_pronate"]) == {"ROLL"} and POSTURES["wrist_pronate"]["ROLL"] < 0
    assert not set(POSTURES["power_grasp"]) & {"WRJ0", "WRJ1", "ROLL"}


def test_user_posture_overrides_reach_the_hand():
    from shared_control.data import HandPosture
    from shared_control.sim._postures import shadow_targets

    soft = {"index": 0.2, "middle": 0.7, "thumb": 0.5, "description": "a softer grasp"}
    e = ShadowHandADLEnv(postures={"power_grasp": soft})
    try:
        e.reset(seed=0, options={"object": "none"})
        e.actuate("power_grasp", n_steps=40)
        mapped = shadow_targets(HandPosture(index=0.2, middle=0.7, thumb=0.5))
        for joint in ("FFJ2", "MFJ1", "THJ3"):
            assert e.targets[joint] == pytest.approx(mapped[joint])
        assert e.targets["RFJ2"] == 0.0  # a field the override leaves unset keeps the hand
        assert e.postures.description("power_grasp") == "a softer grasp"
        # tighten_grip follows the truth: engaged digits (flexion >= 0.3) close by 0.125.
        state = e._drive.state
        e.actuate("tighten_grip", n_steps=1)
        assert e._drive.state.posture.middle == pytest.approx(state.posture.middle + 0.125)
        assert e._drive.state.posture.index == pytest.approx(0.2)  # not engaged: unchanged
    finally:
        e.close()
