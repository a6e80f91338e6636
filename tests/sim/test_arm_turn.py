"""The user's arm turn (``arm:turn``): the put-down with the prosthesis's wrist turned."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from shared_control.sim import ClosedLoopEnv, OracleController, run_episode
from shared_control.sim._env import ShadowHandADLEnv
from shared_control.sim.episode import EpisodePlan


@pytest.fixture(scope="module")
def bare():
    e = ShadowHandADLEnv()
    yield e
    e.close()


def _palm_normal(loop: ClosedLoopEnv) -> np.ndarray:
    sim = loop.unwrapped
    return sim.data.xmat[sim.scene.palm_body].reshape(3, 3)[:, 1].copy()


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


def test_the_user_puts_an_object_down_with_the_hand_as_it_took_it(env, profile):
    # comb_hair's switch_side pronates the forearm (-1.2 rad) and the put-down's `hold` keeps
    # it; the user turns the arm against it, so the hand comes down as it took the comb.
    seg = (("reach_comb", 30), ("grasp_comb", 20), ("lift_comb", 20), ("switch_side", 20),
           ("lower_comb", 30), ("place_comb", 20))
    plan = EpisodePlan("comb_hair", tuple(s for s, n in seg for _ in range(n)))
    loop = ClosedLoopEnv(env)
    seen = {}

    def on_frame(i, lp, decision, truth):
        if truth.subtask == "reach_comb":
            seen["start"] = _palm_normal(lp)
        if truth.subtask == "switch_side":
            seen["turned"] = _palm_normal(lp)
        seen["end"] = _palm_normal(lp)
        seen["roll"] = lp.forearm_roll_rad
        seen["turn"] = lp.arm_turn_rad

    r = run_episode(loop, OracleController(profile, plan), plan, profile=profile, seed=0,
                    on_frame=on_frame)
    assert r.picked_up and not r.drops
    assert seen["roll"] < -1.0  # the prosthesis's wrist is still pronated ...
    assert seen["turn"] > 1.0  # ... and the user's arm turned against it
    assert _angle_deg(seen["turned"], seen["start"]) > 50  # the pronation turned the hand
    assert _angle_deg(seen["end"], seen["start"]) < 10  # the put-down brought it back
    assert loop.object_supported


def test_turn_arm_moves_the_hand_not_the_prosthesis(bare):
    bare.reset(seed=0, options={"object": "none"})
    n_qpos = bare.observation_space["qpos"].shape
    # 3 cm up: at the reset height the forearm housing rests on the table and drags the roll.
    bare.move_arm(lift_m=0.03, duration_s=0.0)
    bare.actuate("open_hand", 20)
    bare.turn_arm(0.8, duration_s=0.2)
    assert bare.arm_turning
    bare.actuate("open_hand", 60)
    assert not bare.arm_turning
    assert bare.arm_turn_rad == pytest.approx(0.8, abs=0.03)
    assert abs(bare.forearm_roll_rad) < 0.05
    assert bare.action_space.shape == (21,)  # the prosthesis's action is unchanged
    assert bare._obs()["qpos"].shape == n_qpos
    assert mujoco.mj_name2id(bare.model, mujoco.mjtObj.mjOBJ_JOINT, "arm:turn") >= 0


def test_reset_turns_the_arm_back(bare):
    bare.reset(seed=0, options={"object": "none"})
    bare.move_arm(lift_m=0.03, duration_s=0.0)
    bare.turn_arm(1.0, duration_s=0.0)
    bare.actuate("open_hand", 60)
    assert bare.arm_turn_rad > 0.9
    bare.reset(seed=0, options={"object": "none"})
    assert not bare.arm_turning
    bare.actuate("open_hand", 5)
    assert abs(bare.arm_turn_rad) < 0.05


@pytest.mark.parametrize("kwargs", [{"turn_rad": float("nan")},
                                    {"turn_rad": 0.5, "duration_s": -1.0},
                                    {"turn_rad": 0.5, "duration_s": float("inf")},
                                    {"turn_rad": "0.5"}])
def test_turn_arm_refuses_bad_numbers(bare, kwargs):
    bare.reset(seed=0, options={"object": "none"})
    name = "duration_s" if "duration_s" in kwargs else "turn_rad"
    with pytest.raises(ValueError, match=name):
        bare.turn_arm(**kwargs)
    assert not bare.arm_turning
