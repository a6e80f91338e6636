"""The gymnasium wrapper the closed loop runs on (:class:`ClosedLoopEnv`)."""

from __future__ import annotations

import gymnasium
import numpy as np

from shared_control._numbers import check_number
from shared_control.sim._env import ShadowHandADLEnv
from shared_control.sim._scene import OBJECTS

__all__ = ["ClosedLoopEnv"]


class ClosedLoopEnv(gymnasium.Wrapper):
    """The wrapper the closed loop runs on: named actuations, the user's arm and the readings.

    Wraps an environment made by ``gymnasium.make("shared_control/ShadowHandADL-v0")`` (or a
    bare :class:`ShadowHandADLEnv`). Named actuations go through ``step`` of the wrapped stack,
    so its time limit counts them.

    Raises
    ------
    TypeError
        If the wrapped environment is not the Shadow-hand ADL environment.
    """

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, ShadowHandADLEnv):
            raise TypeError(f"ClosedLoopEnv wraps the ShadowHandADL environment, got "
                            f"{type(env.unwrapped).__name__}")
        self._sim: ShadowHandADLEnv = env.unwrapped

    def actuate(self, name: str, n_steps: int = 1):
        """Drive actuation ``name`` for up to ``n_steps`` steps through the wrapped stack.

        Stops early when a step terminates or truncates. Returns the last step's
        ``(observation, reward, terminated, truncated, info)``.
        """
        n_steps = check_number(n_steps, "n_steps", low=1, integer=True)
        out = None
        for _ in range(n_steps):
            out = self.env.step(name)
            if out[2] or out[3]:
                break
        return out

    def move_arm(self, reach_m: float | None = None, lift_m: float | None = None,
                 duration_s: float = 0.5) -> None:
        """Move the user's arm (see :meth:`ShadowHandADLEnv.move_arm`)."""
        self._sim.move_arm(reach_m=reach_m, lift_m=lift_m, duration_s=duration_s)

    def turn_arm(self, turn_rad: float, duration_s: float = 0.5) -> None:
        """Turn the user's arm about the forearm axis (see :meth:`ShadowHandADLEnv.turn_arm`)."""
        self._sim.turn_arm(turn_rad, duration_s)

    def hold_hand_roll(self, roll_rad: float = 0.0, duration_s: float = 0.5) -> None:
        """Keep the hand's roll against the prosthesis's (see
        :meth:`ShadowHandADLEnv.hold_hand_roll`)."""
        self._sim.hold_hand_roll(roll_rad, duration_s)

    @property
    def holding_hand_roll(self) -> bool:
        """Whether the user's arm keeps the hand's roll."""
        return self._sim.holding_hand_roll

    @property
    def arm_turning(self) -> bool:
        """Whether a turn of the user's arm is under way."""
        return self._sim.arm_turning

    @property
    def arm_turn_rad(self) -> float:
        """The user's arm turn about the forearm axis (rad)."""
        return self._sim.arm_turn_rad

    @property
    def forearm_roll_rad(self) -> float:
        """The prosthesis's forearm roll (rad, supination positive)."""
        return self._sim.forearm_roll_rad

    @property
    def forearm_roll_target_rad(self) -> float:
        """The prosthesis's commanded forearm roll (rad, supination positive)."""
        return self._sim.forearm_roll_target_rad

    def align_fixture(self) -> None:
        """Slide the fixture along x to the object (see :meth:`ShadowHandADLEnv.align_fixture`)."""
        self._sim.align_fixture()

    def render_image(self, camera=None) -> np.ndarray:
        """An RGB image (H, W, 3) of the scene from ``camera`` (default: the env's camera)."""
        return self._sim.render_image(camera)

    @property
    def control_dt_s(self) -> float:
        """Simulated seconds per step."""
        return self._sim.control_dt_s

    @property
    def time_s(self) -> float:
        """Simulated time since reset (s)."""
        return self._sim.time_s

    @property
    def actuations(self) -> tuple[str, ...]:
        """The actuation names the hand knows."""
        return self._sim.actuations

    @property
    def force_state(self) -> str:
        """The force state reported at the last step."""
        return self._sim.force_state

    @property
    def grip(self) -> str | None:
        """The finger posture in force."""
        return self._sim.grip

    @property
    def arm_target(self) -> tuple[float, float]:
        """Current (reach_m, lift_m) target of the user's arm."""
        return self._sim.arm_target

    @property
    def arm_position(self) -> tuple[float, float]:
        """Actual (reach_m, lift_m) of the user's arm."""
        return self._sim.arm_position

    @property
    def object_name(self) -> str:
        """The object of the episode."""
        return self._sim.object_name

    @property
    def object_in_hand(self) -> bool:
        """Whether the object touches the hand."""
        return self._sim.object_in_hand

    @property
    def object_supported(self) -> bool:
        """Whether the object touches anything but the hand."""
        return self._sim.object_supported

    @property
    def object_height_m(self) -> float:
        """Height of the object's base above the table top (m)."""
        return self._sim.object_height_m

    @property
    def object_fixed(self) -> bool:
        """Whether the object is held by its fixture (the bulb in the socket's thread)."""
        return self._sim.object_fixed

    @property
    def fixture_position(self) -> np.ndarray | None:
        """World position of the object's fixture point, or None when it has none (m)."""
        return self._sim.fixture_position

    @property
    def object_position(self) -> np.ndarray:
        """World position of the centre of the object's base (m)."""
        return self._sim.object_position

    @property
    def object_start(self) -> np.ndarray:
        """Where the object's base stood after reset (world, m)."""
        return self._sim.object_start

    @property
    def grasp_point(self) -> np.ndarray:
        """World position of the object's grasp point (m)."""
        return self._sim.grasp_point

    @property
    def grasp_point_start(self) -> np.ndarray:
        """Where the object's grasp point was after reset (world, m)."""
        return self._sim.grasp_point_start

    @property
    def object_tilt_rad(self) -> float:
        """Angle between the object's axis and the vertical (rad)."""
        return self._sim.object_tilt_rad

    @property
    def object_speed_m_s(self) -> float:
        """Linear speed of the object (m/s)."""
        return self._sim.object_speed_m_s

    @property
    def object_spec(self):
        """The :class:`~shared_control.sim._scene.ObjectSpec` of the episode's object."""
        return OBJECTS[self._sim.object_name]
