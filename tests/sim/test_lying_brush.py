"""The toothbrush laid down on the table lies still (rolling friction of its table contacts)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from shared_control.sim import OBJECTS
from shared_control.sim._env import ShadowHandADLEnv
from shared_control.sim._script import grasp_and_lift


@pytest.fixture(scope="module")
def bare():
    e = ShadowHandADLEnv()
    yield e
    e.close()


def _lay_down_rolling(env: ShadowHandADLEnv, spin_rad_s: float) -> np.ndarray:
    """Lift the brush, then put it on its side 8 cm beyond its spot, turning about its axis,
    the hand open 8 cm above; return where it was put."""
    assert grasp_and_lift(env, obj="toothbrush", seed=0)["success"]
    env.actuate("open_hand", 30)
    m, d = env.model, env.data
    adr = env.scene.object_qpos["toothbrush"]
    dof = env.scene.object_dof["toothbrush"]
    d.qpos[adr : adr + 3] = env.object_start + np.array([0.0, 0.08, 0.03])
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.array([0.0, 1.0, 0.0]), math.pi / 2)  # axis along x
    d.qpos[adr + 3 : adr + 7] = quat
    d.qvel[dof : dof + 6] = 0.0
    d.qvel[dof + 3] = spin_rad_s  # about world x, its own axis: a roll
    mujoco.mj_forward(m, d)
    return env.object_position.copy()


def test_a_brush_laid_on_its_side_does_not_roll_away(bare):
    # The capsule handle, laid down, rolled on the table: 6 cm in 1.8 s from a turn of 2 rad/s
    # (4 cm/s at its surface) and still rolling, where a real, flat handle lies still. In the
    # oracle's put-downs it rolled up to 40 cm, off the table.
    start = _lay_down_rolling(bare, 2.0)
    bare.actuate("open_hand", 180)  # 1.8 s; the hand stays open above
    assert bare.object_supported and not bare.object_in_hand
    assert math.degrees(bare.object_tilt_rad) > 80  # it lies on its side
    moved = float(np.linalg.norm(bare.object_position[:2] - start[:2]))
    assert moved < 0.01, moved
    assert bare.object_speed_m_s < 0.002, bare.object_speed_m_s


def test_only_the_brush_has_rolling_friction_on_the_table(bare):
    # The other objects keep the table's own contacts (their episodes are unchanged).
    rolling = {name: spec.table_rolling_m for name, spec in OBJECTS.items()}
    assert rolling.pop("toothbrush") == (0.005, 0.005)
    assert not any(any(v) for v in rolling.values())
    m = bare.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_PAIR, i) for i in range(m.npair)]
    ours = [n for n in names if n]
    assert ours == ["toothbrush:table0", "toothbrush:table1"]
    for g in (0, 1):
        i = names.index(f"toothbrush:table{g}")
        assert m.pair_friction[i, 3] == pytest.approx(0.005)


def test_the_rolling_friction_starts_once_the_brush_is_lifted(bare):
    # Standing on the table before the grasp, the brush has the table's plain contacts (the
    # rounded end of its handle touches the table, and rolling friction there changed how
    # the closing fingers tipped it into the grasp); lifted once, it rolls no more.
    m = bare.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_PAIR, i) for i in range(m.npair)]
    rows = [i for i, n in enumerate(names) if n and n.startswith("toothbrush:table")]
    bare.reset(seed=0, options={"object": "toothbrush"})
    assert all(m.pair_dim[i] == 3 for i in rows)
    assert grasp_and_lift(bare, obj="toothbrush", seed=0)["success"]
    assert all(m.pair_dim[i] == 6 for i in rows)
    bare.reset(seed=0, options={"object": "toothbrush"})
    assert all(m.pair_dim[i] == 3 for i in rows)
