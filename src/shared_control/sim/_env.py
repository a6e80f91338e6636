"""The gymnasium environment ``shared_control/ShadowHandADL-v0``.

A Shadow hand on a table-top scene (see :mod:`shared_control.sim._scene`) with one object per
ADL. The prosthesis controls 21 actuators: the Shadow hand's 20 plus a forearm roll (pronation
and supination, which the Shadow hand lacks). The user's own arm (reach toward the object, lift)
is not part of the action: episode scripts move it with :meth:`ShadowHandADLEnv.move_arm`.

* ``reset(seed=, options={"adl": "drink_from_cup"})`` puts that ADL's object in front of the
  palm, 2 cm away, with seeded jitter (options: ``adl``, ``object``, ``friction``,
  ``jitter_m``).
* ``step(action)``: ``action`` in [-1, 1]^21 are joint targets normalised to each actuator's
  control range, applied at once.
* ``actuate(name)``: a named actuation of the profile (see :mod:`shared_control.sim._postures`),
  reached by interpolating the targets over 0.3 s of simulated time; returns the step tuple.

Each step advances ``control_dt_s`` (default 10 ms = 5 physics steps of 2 ms). ``info`` carries
``force_state`` (one of ``FORCE_STATES``), ``contact_force_n`` (N), the slip speed, the object
height above the table and whether it is lifted.
"""

from __future__ import annotations

import copy
import math
from functools import lru_cache
from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from shared_control._numbers import check_number
from shared_control.data import FORCE_STATES
from shared_control.errors import UnknownLabelError
from shared_control.sim._drive import PostureDriver
from shared_control.sim._force import ForceReading, ForceStateDetector
from shared_control.sim._postures import ACTUATOR_NAMES, POSTURE_DOCS, RAMP_S, posture_table
from shared_control.sim._scene import (
    OBJECTS,
    TABLE_TOP_Z,
    SceneModel,
    build_scene,
    object_for_adl,
)
from shared_control.sim._sensing import LIFT_HEIGHT_M, ContactSensing

__all__ = [
    "ACTUATIONS",
    "CAMERAS",
    "ENV_ID",
    "LIFT_HEIGHT_M",
    "MAX_EPISODE_STEPS",
    "REACH_GAP_M",
    "SOCKET_CAPTURE_M",
    "SOCKET_RISE_M",
    "ShadowHandADLEnv",
]

#: The registered gymnasium id (registered by importing :mod:`shared_control.sim`).
ENV_ID = "shared_control/ShadowHandADL-v0"
#: Episode limit of the registered environment: 300 s at the default 10 ms step, longer than
#: any trial of the synthetic twin (the longest lasts 134 s). Pass ``max_episode_steps`` to
#: ``gymnasium.make`` for another limit.
MAX_EPISODE_STEPS = 30_000
#: The scene's named cameras (``render_image(name)``, the ``camera`` argument).
CAMERAS: dict[str, str] = {
    "grasp": "the default: rides with the user's arm, from the fingertips' side and above the "
             "object, aimed at the palm; shows the fingers closing on the object",
    "front": "fixed, from behind the forearm and above; the back of the hand, the table",
    "side": "fixed, across the table facing the palm; the object in front of the hand",
    "top": "fixed, straight down on the hand and the object",
}

#: Every actuation name of the default posture table (the 19 of the paper's profile).
ACTUATIONS: tuple[str, ...] = tuple(POSTURE_DOCS)
#: Gap between the palm and the object's near face after reset (m).
REACH_GAP_M = 0.02
#: The bulb's socket: its thread point (where the bulb's base must reach) stands this high
#: above the base of the bulb as it stood after reset (m): 4 cm above the 8 cm lift of the
#: carry, so that only ``insert_bulb``'s push, which aims the bulb at it, brings the base
#: there.
SOCKET_RISE_M = 0.12
#: The socket's thread catches the bulb when its base comes this close to the thread point (m).
#: The tilt is not checked: the wrist extension of ``raise_to_socket`` tilts the upright bulb
#: by up to about 45 degrees, and the user's arm in the scene, which would align it with the
#: socket, has no rotation.
SOCKET_CAPTURE_M = 0.015
_SETTLE_S = 0.1


@lru_cache(maxsize=2)
def _shared_scene(objects: tuple[str, ...]) -> SceneModel:
    return build_scene(objects)


class ShadowHandADLEnv(ContactSensing, gymnasium.Env):
    """Shadow hand + ADL objects in MuJoCo, with force-state feedback.

    Parameters
    ----------
    adl : str, optional
        Default ADL for :meth:`reset` when ``options`` gives none (default: ``"open_jar"``).
    control_dt_s : float, default 0.01
        Simulated seconds per :meth:`step` (a multiple of the 2 ms physics step).
    ramp_s : float, default 0.3
        Seconds over which :meth:`actuate` moves the targets to a new posture.
    detector : ForceStateDetector, optional
        Force-state thresholds (defaults of :class:`ForceStateDetector`).
    force_window_s : float, default 0.05
        The reported force state is the most severe one detected over this window (one 50 ms
        controller frame), in the order no_contact < touch < gripping < slipping: contact
        chatter (an object bouncing on the palm for a step) must not flicker the state.
    render_mode : {None, "rgb_array"}
    width, height : int
        Rendered image size (pixels).
    camera : str
        Camera of the scene used by :meth:`render`, one of :data:`CAMERAS` (default
        ``grasp``).
    postures : PostureTable or dict, optional
        What each actuation does: a :class:`shared_control.data.PostureTable`, or the user's
        overrides of the default postures (``{name: {field: value}}``, see
        :func:`shared_control.data.resolve_postures`). Default: the posture truth's defaults.
    """

    #: One rendered frame per 10 ms step is real time at 100 frames per second.
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(
        self,
        adl: str | None = None,
        control_dt_s: float = 0.01,
        ramp_s: float = RAMP_S,
        detector: ForceStateDetector | None = None,
        force_window_s: float = 0.05,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        camera: str = "grasp",
        postures=None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}; known: {', '.join(CAMERAS)}")
        width = check_number(width, "width", low=16, integer=True)  # pixels
        height = check_number(height, "height", low=16, integer=True)
        scene = _shared_scene(tuple(OBJECTS))
        # Each environment owns its model copy: friction and other options are edited per episode.
        self.scene = scene
        self.model = copy.deepcopy(scene.model)
        self.data = mujoco.MjData(self.model)
        n_sub = round(control_dt_s / self.model.opt.timestep)
        if n_sub < 1 or not math.isclose(n_sub * self.model.opt.timestep, control_dt_s):
            raise ValueError(f"control_dt_s must be a multiple of 0.002 s, got {control_dt_s!r}")
        self.n_substeps = int(n_sub)
        self.control_dt_s = float(control_dt_s)
        self.ramp_s = check_number(ramp_s, "ramp_s", low=0.0)
        self.detector = detector or ForceStateDetector()
        force_window_s = check_number(force_window_s, "force_window_s", low=0.0)
        self._window = max(1, round(force_window_s / control_dt_s))
        self.default_adl = adl or "open_jar"
        self.render_mode = render_mode
        self.width, self.height, self.camera = width, height, camera
        self._renderer: mujoco.Renderer | None = None

        m = self.model
        self._act = scene.hand_actuators
        self._ctrl_lo = m.actuator_ctrlrange[self._act, 0].copy()
        self._ctrl_hi = m.actuator_ctrlrange[self._act, 1].copy()
        table = posture_table(postures)
        self._drive = PostureDriver(self._ctrl_lo, self._ctrl_hi, self.ramp_s, table)
        opened = table.get("open_hand")
        self._open_state = table.start(opened if not isinstance(opened, str) else None)
        hand_joints = [j for j in range(m.njnt)
                       if m.joint(j).name.startswith("robot0:") or m.joint(j).name == "arm:roll"]
        self._hand_qpos = np.array([m.jnt_qposadr[j] for j in hand_joints])
        self._hand_dof = np.array([m.jnt_dofadr[j] for j in hand_joints])
        self._act_qpos = m.jnt_qposadr[m.actuator_trnid[self._act, 0]]
        self._reach_q = int(m.jnt_qposadr[m.joint("arm:reach").id])
        self._lift_q = int(m.jnt_qposadr[m.joint("arm:lift").id])
        self._arm_act = np.array([scene.arm_actuators["reach"], scene.arm_actuators["lift"]])
        self._turn_act = int(scene.arm_actuators["turn"])
        self._turn_q = int(m.jnt_qposadr[m.joint("arm:turn").id])
        self._roll_q = int(m.jnt_qposadr[m.joint("arm:roll").id])
        self._geom_object = np.full(m.ngeom, -1, dtype=np.int64)
        for k, name in enumerate(scene.object_names):
            self._geom_object[scene.object_geoms[name]] = k
        self._is_hand_geom = np.zeros(m.ngeom, dtype=bool)
        self._is_hand_geom[scene.hand_geoms] = True
        self._base_friction = m.geom_friction.copy()
        self._base_contype = m.geom_contype.copy()
        # The objects' table pairs with rolling friction (the brush): plain until the object is
        # first lifted (rolling friction at the end of the standing brush's handle changed how
        # the closing fingers tipped it into the grasp), then rolling, so that it lies still.
        self._base_pair_dim = m.pair_dim.copy()
        self._rolling_pairs = {
            n: np.array([i for i in range(m.npair)
                         if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_PAIR, i) or ""
                             ).startswith(f"{n}:table") and m.pair_dim[i] == 6], dtype=np.int64)
            for n in scene.object_names}
        self._rolling_on = False
        self._base_conaffinity = m.geom_conaffinity.copy()
        self._grasp_sites = {n: m.site(f"{n}:grasp").id for n in scene.object_names}
        self._grasp_site = self._grasp_sites["jar"]
        self._object_k = 0

        n_h = len(self._hand_qpos)
        n_t = len(scene.touch_sensors)
        box = lambda n, lo=-np.inf: spaces.Box(lo, np.inf, (n,), np.float64)  # noqa: E731
        self.observation_space = spaces.Dict({
            "qpos": box(n_h),
            "qvel": box(n_h),
            "touch": box(n_t, 0.0),
            "object_pos": box(3),
            "object_quat": spaces.Box(-1.0, 1.0, (4,), np.float64),
            "contact_force": box(1, 0.0),
            "force_state": spaces.Discrete(len(FORCE_STATES)),
        })  # fmt: skip
        self.action_space = spaces.Box(-1.0, 1.0, (len(self._act),), np.float32)

        self._object = "jar"
        self._adl = self.default_adl
        self._reset_state()
        self._arm_home = np.zeros(2)

    # ------------------------------------------------------------------ state helpers
    def _reset_state(self) -> None:
        self._drive.reset(self._open_state)
        self._arm_from = np.zeros(2)
        self._arm_to = np.zeros(2)
        self._arm_t0 = 0.0
        self._arm_dur = 0.0
        self._turn = (0.0, 0.0, 0.0, 0.0)  # from, to (rad), start time, duration (s)
        self._hold: tuple[float, float, float, float] | None = None  # as _turn, hand's roll
        self._arm_dirty = True
        self._last_rel: np.ndarray | None = None
        self._reading = ForceReading("no_contact", 0.0, 0, False, 0.0)
        self._recent: list[int] = []
        self._state = "no_contact"
        self._lifted_since: float | None = None
        self._on_support = False
        self._fixture_pos: np.ndarray | None = None
        self._caught = False
        self._start_pos = np.zeros(3)
        self._start_grasp = np.zeros(3)

    @property
    def time_s(self) -> float:
        """Simulated time since reset (s)."""
        return float(self.data.time)

    @property
    def object_name(self) -> str:
        """Name of the object of the current episode."""
        return self._object

    @property
    def adl(self) -> str:
        """ADL of the current episode."""
        return self._adl

    @property
    def actuation(self) -> str | None:
        """The actuation last driven by :meth:`actuate` (None after a raw :meth:`step`)."""
        return self._drive.actuation

    @property
    def postures(self):
        """The :class:`~shared_control.data.PostureTable` the hand follows."""
        return self._drive.table

    @property
    def actuations(self) -> tuple[str, ...]:
        """The actuation names this hand knows (its posture table's)."""
        return tuple(self._drive.table)

    @property
    def grip(self) -> str | None:
        """The finger posture in force (the last finger actuation; None after ``release``)."""
        return self._drive.grip

    @property
    def targets(self) -> dict[str, float]:
        """Current (interpolated) joint targets per actuator name (rad)."""
        t = self._drive.targets
        return {a: float(t[i]) for i, a in enumerate(ACTUATOR_NAMES)}

    def _update_targets(self) -> None:
        drive = self._drive
        if not (drive.dirty or drive.ramping or self._arm_dur > 0 or self._arm_dirty
                or self._turn[3] > 0):
            if self._hold is not None:
                self.data.ctrl[self._turn_act] = self._turn_now()  # follows the roll
            return  # ctrl already holds the other targets
        self._arm_dirty = False
        drive.advance(self.time_s)
        if self._arm_dur > 0:
            a = min(1.0, (self.time_s - self._arm_t0) / self._arm_dur)
            arm = self._arm_from + a * (self._arm_to - self._arm_from)
            if a >= 1.0:
                self._arm_dur = 0.0
        else:
            arm = self._arm_to
        self.data.ctrl[self._act] = drive.targets
        self.data.ctrl[self._arm_act] = self._arm_home + arm
        self.data.ctrl[self._turn_act] = self._turn_now()
        if self._turn[3] > 0 and self.time_s >= self._turn[2] + self._turn[3]:
            self._turn = (self._turn[1], self._turn[1], self._turn[2], 0.0)

    def _turn_now(self) -> float:
        if self._hold is not None:
            # The turn that keeps the hand's roll (prosthesis roll + arm turn) where the user
            # holds it, against the roll as it is at this step.
            start, goal, t0, dur = self._hold
            a = 1.0 if dur <= 0 else min(1.0, (self.time_s - t0) / dur)
            net = start + a * (goal - start)
            return float(np.clip(net - self.data.qpos[self._roll_q], -1.6, 1.6))
        start, goal, t0, dur = self._turn
        if dur <= 0:
            return goal
        return start + min(1.0, (self.time_s - t0) / dur) * (goal - start)

    def hold_hand_roll(self, roll_rad: float = 0.0, duration_s: float = 0.5) -> None:
        """Keep the hand's orientation about the forearm axis, whatever the prosthesis's roll.

        From now on the user's arm turn follows the prosthesis's forearm roll at every physics
        step, so that the hand's roll in space (forearm roll plus arm turn) moves from where it
        is to ``roll_rad`` over ``duration_s`` and stays there, until :meth:`turn_arm` is
        called or the episode is reset. A user carrying a mug of drink keeps it so while the
        wrist turns. Limited by the arm turn's range (+-1.6 rad).

        Parameters
        ----------
        roll_rad : float
            The hand's roll to hold (rad, from the reset orientation; supination positive).
        duration_s : float
            Time to get there (s, linear interpolation; 0 at once).

        Raises
        ------
        ValueError
            ``roll_rad`` or ``duration_s`` is not a finite number, or ``duration_s`` < 0.
        """
        goal = float(check_number(roll_rad, "roll_rad"))
        duration = float(check_number(duration_s, "duration_s", low=0.0))
        now = float(self.data.qpos[self._roll_q] + self.data.qpos[self._turn_q])
        self._hold = (now, goal, self.time_s, duration)
        self._arm_dirty = True

    @property
    def holding_hand_roll(self) -> bool:
        """Whether the user's arm keeps the hand's roll (:meth:`hold_hand_roll`)."""
        return self._hold is not None

    def turn_arm(self, turn_rad: float, duration_s: float = 0.5) -> None:
        """Turn the user's arm about the forearm axis (not the prosthesis's roll).

        Parameters
        ----------
        turn_rad : float
            The turn from the reset orientation (rad, the sign of the forearm roll:
            supination positive); clipped to +-1.6 rad, the joint's range.
        duration_s : float
            Time to get there (s, linear interpolation; 0 sets the target at once).

        Raises
        ------
        ValueError
            ``turn_rad`` or ``duration_s`` is not a finite number, or ``duration_s`` < 0.
        """
        goal = float(np.clip(check_number(turn_rad, "turn_rad"), -1.6, 1.6))
        duration = float(check_number(duration_s, "duration_s", low=0.0))
        self._turn = (self._turn_now(), goal, self.time_s, duration)
        self._hold = None  # a turn of its own ends a hold of the hand's roll
        self._arm_dirty = True

    @property
    def arm_turning(self) -> bool:
        """Whether a turn of the user's arm (:meth:`turn_arm`) is under way."""
        return self._turn[3] > 0 and self.time_s < self._turn[2] + self._turn[3]

    @property
    def arm_turn_rad(self) -> float:
        """The user's arm turn about the forearm axis (rad), as it is."""
        return float(self.data.qpos[self._turn_q])

    @property
    def forearm_roll_rad(self) -> float:
        """The prosthesis's forearm roll (rad, supination positive), as it is."""
        return float(self.data.qpos[self._roll_q])

    @property
    def forearm_roll_target_rad(self) -> float:
        """The prosthesis's commanded forearm roll (rad, supination positive): the current,
        ramped target of its roll servo, which the roll itself follows under load."""
        return float(self._drive.targets[-1])

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode with the ADL's object in front of the open hand.

        Parameters
        ----------
        seed : int, optional
            Seeds the placement jitter.
        options : dict, optional
            ``adl`` (str): the ADL, whose object is chosen by :func:`object_for_adl`;
            ``object`` (str): an object of :data:`OBJECTS` instead (``"none"``: no object in
            front of the hand); ``friction`` (float):
            sliding friction of the object (default its own, 1.0); ``jitter_m`` (float):
            placement jitter half-range (default 0.005 m).
        """
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"adl", "object", "friction", "jitter_m"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}")
        self._adl = str(options.get("adl", self.default_adl))
        obj = options.get("object") or object_for_adl(self._adl)
        if obj != "none" and obj not in OBJECTS:
            raise UnknownLabelError(f"unknown object {obj!r}; known: {', '.join(OBJECTS)}")
        self._object = obj
        # "none": every object stays parked (the first one is tracked for the observation).
        spec = OBJECTS[obj if obj != "none" else "jar"]
        jitter = float(options.get("jitter_m", 0.005))
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._reset_state()
        m.geom_friction[:] = self._base_friction
        if obj == "none":
            self._object = self.scene.object_names[0]
        self._grasp_site = self._grasp_sites[self._object]
        self._object_k = self.scene.object_names.index(self._object)
        # Parked objects neither collide nor fall (gravity-compensated, contacts off): the physics
        # then only pays for the object in use.
        m.geom_contype[:] = self._base_contype
        m.pair_dim[:] = self._base_pair_dim
        for rows in self._rolling_pairs.values():
            m.pair_dim[rows] = 3
        self._rolling_on = False
        m.geom_conaffinity[:] = self._base_conaffinity
        for name in self.scene.object_names:
            active = obj != "none" and name == self._object
            m.body_gravcomp[self.scene.object_bodies[name]] = 0.0 if active else 1.0
            if not active:
                m.geom_contype[self.scene.object_geoms[name]] = 0
                m.geom_conaffinity[self.scene.object_geoms[name]] = 0
        if "friction" in options:
            mu = check_number(options["friction"], "friction", low=0.0)
            m.geom_friction[self.scene.object_geoms[self._object], 0] = mu

        # Hand open, wrist neutral, arm at the object's grasp height.
        self._drive.reset(self._open_state)
        d.qpos[self._act_qpos] = self._drive.targets
        self._arm_home = np.array([0.0, spec.grasp_height_m])
        d.qpos[self._reach_q] = 0.0
        d.qpos[self._lift_q] = spec.grasp_height_m
        for name in self.scene.object_names:
            adr = self.scene.object_qpos[name]
            d.qpos[adr : adr + 3] = self.scene.park_pos[name]
            d.qpos[adr + 3 : adr + 7] = (1, 0, 0, 0)
        mujoco.mj_forward(m, d)
        palm_y = self._palm_surface_y()
        rng = self.np_random
        dx, dy = rng.uniform(-jitter, jitter, 2)
        yaw = rng.uniform(-0.1, 0.1)
        if obj != "none":
            adr = self.scene.object_qpos[self._object]
            d.qpos[adr : adr + 3] = (
                self._palm_center()[0] + spec.grasp_x_m + dx,
                palm_y + REACH_GAP_M + spec.near_face_m + abs(dy),
                TABLE_TOP_Z + 0.0005,
            )
            d.qpos[adr + 3 : adr + 7] = (math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
        self._place_fixture(spec if obj != "none" else None)
        self._update_targets()
        mujoco.mj_forward(m, d)
        for _ in range(round(_SETTLE_S / m.opt.timestep)):
            mujoco.mj_step(m, d)
        d.time = 0.0
        self._start_pos = self.object_position.copy()
        self._start_grasp = self.grasp_point.copy()
        self._last_rel = None
        self._observe_contacts(first=True)
        return self._obs(), self._info()

    def step(self, action):
        """One control step: normalised joint targets, or the name of an actuation.

        Parameters
        ----------
        action : array of shape (21,) or str
            Joint targets normalised to each actuator's control range, in [-1, 1] (values
            outside are clipped), applied at once; or an actuation name of :data:`ACTUATIONS`,
            driven for one step as :meth:`actuate` does. Passing names through ``step`` lets
            the wrappers of ``gymnasium.make`` (the time limit) see every step.

        Raises
        ------
        UnknownLabelError
            For an actuation name the hand does not know.
        ValueError
            For an array of the wrong shape or with NaN or infinity.
        """
        if isinstance(action, str):
            self._drive.command(action, self.time_s)  # UnknownLabelError for unknown names
            return self._advance()
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action contains NaN or infinity")
        a = np.clip(a, -1.0, 1.0)
        goal = self._ctrl_lo + (a + 1.0) * 0.5 * (self._ctrl_hi - self._ctrl_lo)
        self._drive.set_targets(goal, self.time_s)
        return self._advance()

    def actuate(self, name: str, n_steps: int = 1):
        """Drive the named actuation for ``n_steps`` control steps (``step(name)`` repeated).

        Calling it again with the same name continues the motion already under way (a
        controller repeats its actuation every frame); a new name starts a new ramp from the
        current targets. See :data:`POSTURE_DOCS` for what each name does. Called on the bare
        environment, the steps bypass the wrappers of ``gymnasium.make``; the closed loop
        drives names through :class:`shared_control.sim.ClosedLoopEnv` instead.

        Returns
        -------
        tuple
            ``(observation, reward, terminated, truncated, info)`` of the last step.

        Raises
        ------
        UnknownLabelError
            If ``name`` is not one of :data:`ACTUATIONS`.
        """
        if name not in self._drive.table:
            raise UnknownLabelError(
                f"unknown actuation {name!r}; known: {', '.join(self._drive.table)}"
            )
        n_steps = check_number(n_steps, "n_steps", low=1, integer=True)
        out = None
        for _ in range(n_steps):
            out = self.step(name)
        return out

    def move_arm(
        self, reach_m: float | None = None, lift_m: float | None = None, duration_s: float = 0.5
    ) -> None:
        """Move the user's arm (not the prosthesis) over ``duration_s`` seconds.

        Parameters
        ----------
        reach_m : float, optional
            Travel toward the object from the reset position (m; the object is
            :data:`REACH_GAP_M` away). None keeps the current target.
        lift_m : float, optional
            Height of the palm above its reset height (m). None keeps the current target.
        duration_s : float
            Time to get there (linear interpolation).
        """
        goal = self._arm_to.copy()
        if reach_m is not None:
            goal[0] = float(reach_m)
        if lift_m is not None:
            goal[1] = float(lift_m)
        if not np.all(np.isfinite(goal)):
            raise ValueError("arm targets must be finite")
        cur = self._arm_now()
        self._arm_from = cur
        self._arm_to = goal
        self._arm_t0 = self.time_s
        self._arm_dur = max(float(duration_s), 0.0)
        self._arm_dirty = True

    def _arm_now(self) -> np.ndarray:
        if self._arm_dur > 0:
            a = min(1.0, (self.time_s - self._arm_t0) / self._arm_dur)
            return self._arm_from + a * (self._arm_to - self._arm_from)
        return self._arm_to.copy()

    @property
    def arm_position(self) -> tuple[float, float]:
        """Actual (reach_m, lift_m) of the user's arm, relative to its reset position."""
        q = self.data.qpos
        return (float(q[self._reach_q] - self._arm_home[0]),
                float(q[self._lift_q] - self._arm_home[1]))

    @property
    def arm_target(self) -> tuple[float, float]:
        """Current (reach_m, lift_m) target of the user's arm."""
        r, z = self._arm_now()
        return float(r), float(z)

    def push_object(self, force_n=(0.0, 0.0, 0.0)) -> None:
        """Apply a constant external force (N, world frame) to the object until changed."""
        f = np.asarray(force_n, dtype=np.float64).reshape(3)
        self.data.xfrc_applied[:] = 0.0
        self.data.xfrc_applied[self.scene.object_bodies[self._object], :3] = f

    # ------------------------------------------------------------------ the object's fixture
    def _place_fixture(self, spec) -> None:
        """Put the object's fixture (the bulb's socket) above its spot, its thread off."""
        scene, m, d = self.scene, self.model, self.data
        self._caught = False
        self._fixture_pos = None
        if scene.thread_eq >= 0:
            d.eq_active[scene.thread_eq] = 0
        if scene.socket_body < 0:
            return
        if spec is not None and spec.fixture == "socket":
            adr = scene.object_qpos[self._object]
            self._fixture_pos = d.qpos[adr : adr + 3].copy()
            self._fixture_pos[2] = TABLE_TOP_Z + SOCKET_RISE_M
            m.body_pos[scene.socket_body] = self._fixture_pos
        else:
            m.body_pos[scene.socket_body] = (1.5, -0.5, 0.0)  # out of sight, out of the way

    def _catch(self) -> None:
        """Engage the socket's thread once the bulb's base reaches its thread point.

        The weld keeps the bulb where it was caught (its pose relative to the fitting then), so
        engaging it moves nothing; from then on the bulb stays in the socket whatever the hand
        does (unscrewing is not modelled).
        """
        if self._caught or self._fixture_pos is None:
            return
        if np.linalg.norm(self.object_position - self._fixture_pos) > SOCKET_CAPTURE_M:
            return
        scene, m, d = self.scene, self.model, self.data
        b1, b2 = scene.socket_body, scene.object_bodies[self._object]
        qinv = np.empty(4)
        mujoco.mju_negQuat(qinv, d.xquat[b1])
        rel = np.empty(3)
        mujoco.mju_rotVecQuat(rel, d.xpos[b2] - d.xpos[b1], qinv)
        qrel = np.empty(4)
        mujoco.mju_mulQuat(qrel, qinv, d.xquat[b2])
        # Weld data: anchor (3), then body2's pose in body1's frame (position 3, quaternion 4).
        m.eq_data[scene.thread_eq, 0:3] = 0.0
        m.eq_data[scene.thread_eq, 3:6] = rel
        m.eq_data[scene.thread_eq, 6:10] = qrel
        d.eq_active[scene.thread_eq] = 1
        self._caught = True

    def align_fixture(self) -> None:
        """Slide the fixture along world x (the fingers' direction) to the object's base.

        The user's arm in the scene moves only in y (reach) and z (lift), and a bulb can slide
        along the fingers in the hand by several centimetres. A user aims along x too; instead
        of an x slide for the arm (an extra compliant degree of freedom that changes every
        grasp), the socket, which nothing touches, stands where the arm's x brings the bulb.
        Called when the user starts pushing the bulb into it; a no-op once it holds the bulb.
        """
        if self._fixture_pos is None or self._caught:
            return
        self._fixture_pos[0] = self.object_position[0]
        self.model.body_pos[self.scene.socket_body] = self._fixture_pos

    @property
    def fixture_position(self) -> np.ndarray | None:
        """World position of the object's fixture point (the socket's thread), or None (m)."""
        return None if self._fixture_pos is None else self._fixture_pos.copy()

    @property
    def object_fixed(self) -> bool:
        """Whether the object is held by its fixture (the bulb caught by the socket's thread)."""
        return self._caught

    @property
    def object_position(self) -> np.ndarray:
        """World position of the object's body origin, the centre of its base (m)."""
        adr = self.scene.object_qpos[self._object]
        return self.data.qpos[adr : adr + 3].copy()

    @property
    def object_start(self) -> np.ndarray:
        """Where the object's base stood after reset (world, m): where the activity found it."""
        return self._start_pos.copy()

    @property
    def grasp_point(self) -> np.ndarray:
        """World position of the object's grasp point, where the hand takes it (m)."""
        return self.data.site_xpos[self._grasp_site].copy()

    @property
    def grasp_point_start(self) -> np.ndarray:
        """Where the object's grasp point was after reset (world, m)."""
        return self._start_grasp.copy()

    @property
    def object_tilt_rad(self) -> float:
        """Angle between the object's axis and the vertical (rad; 0 = standing upright)."""
        adr = self.scene.object_qpos[self._object]
        q = self.data.qpos[adr + 3 : adr + 7]
        # The z component of the body's z axis in the world: 1 - 2(x^2 + y^2) / |q|^2.
        cos_t = 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2) / max(float(q @ q), 1e-12)
        return float(math.acos(min(1.0, max(-1.0, cos_t))))

    @property
    def object_speed_m_s(self) -> float:
        """Linear speed of the object's body origin (m/s)."""
        dof = self.scene.object_dof[self._object]
        return float(np.linalg.norm(self.data.qvel[dof : dof + 3]))

    def _advance(self):
        m, d = self.model, self.data
        for _ in range(self.n_substeps):
            self._update_targets()
            mujoco.mj_step(m, d)
        self._catch()
        self._observe_contacts()
        if not self._rolling_on and self._lifted_since is not None:
            rows = self._rolling_pairs[self._object]
            m.pair_dim[rows] = self._base_pair_dim[rows]
            self._rolling_on = True
        obs, info = self._obs(), self._info()
        height = info["object_height_m"]
        reward = 1.0 if (info["lifted"] and info["force_state"] == "gripping") else 0.0
        terminated = bool(height < -0.05)  # dropped off the table
        return obs, reward, terminated, False, info

    # ------------------------------------------------------------------ rendering
    def render(self):
        """An RGB image (H, W, 3) uint8 of the scene from ``camera`` (render_mode rgb_array)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without render_mode='rgb_array'")
            return None
        return self.render_image()

    def render_image(self, camera: str | mujoco.MjvCamera | None = None) -> np.ndarray:
        """Render the scene now, whatever the render mode, as (height, width, 3) uint8 RGB.

        Parameters
        ----------
        camera : str or mujoco.MjvCamera, optional
            A name of :data:`CAMERAS` or a free camera; default the environment's ``camera``.

        Raises
        ------
        RuntimeError
            When no OpenGL context can be created (no display and no EGL or OSMesa).
        """
        if isinstance(camera, str) and camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}; known: {', '.join(CAMERAS)}")
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            except Exception as exc:
                raise RuntimeError(
                    f"cannot render: no OpenGL context ({type(exc).__name__}: {exc}). On a "
                    "machine without a display, install libEGL or OSMesa, or set MUJOCO_GL "
                    "before mujoco is imported") from exc
        self._renderer.update_scene(self.data, camera=camera or self.camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
