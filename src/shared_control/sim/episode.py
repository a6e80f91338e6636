"""The closed loop: a controller's actuations drive the simulated hand, the force state comes back.

:func:`run_episode` is the one episode runner of the project. It plays a whole trial (or any
:class:`EpisodePlan`) on an environment made by ``gymnasium.make(ENV_ID)``, whose registered
time limit applies, through :class:`ClosedLoopEnv`, the wrapper that drives named actuations and
the user's arm. Every controller frame (50 ms at 20 Hz) it

1. moves the user's arm as the user would in the frame's true sub-task
   (:class:`UserArm`: reach, lift once the hand holds, put down,
   retract);
2. asks the driver ``driver.step(emg_frame, acc_frame, force_state)`` for a decision
   (anything whose ``step`` returns an object with an ``actuation`` attribute: a session of
   the fitted ``SharedController``, or the :class:`OracleController`), giving it the force state the
   simulation detected during the previous frame;
3. drives that actuation for one frame (5 steps of 10 ms), or the profile's safe actuation
   when the controller raised or answered a name the hand does not know (a *fault*);
4. scores the frame against the profile: the true actuation, whether the object is held up,
   and whether it fell while the profile has it carried (a *drop*);
5. calls ``on_frame(frame_index, env, decision, truth)`` when given (video recording).

The episode ends with the plan, or earlier when the environment terminates (the object fell off
the table) or truncates (its time limit).

**Carry stretches and drops.** The profile carries the object in *carry stretches*
(:func:`carry_plan`): from a sub-task whose motion lifts until a sub-task whose actuation for a
gripped object opens the hand. Once held up in a stretch (base > 3 cm above the table,
touching the hand and nothing else), the object must stay in the hand until the stretch ends.
Out of the hand for :data:`DROP_S` (or, during the put-down, its ``lower`` sub-tasks, out of
the hand and off the table more than :data:`PUT_DOWN_M` above it for :data:`FALL_S`) is a
drop; a bulb that the socket holds is never dropped. Releases the profile makes (the end of a
stretch) are never drops.

**Success (lenient), ``success``.** Held up during the first carry stretch and never dropped.
A plan without a carry stretch does not succeed. This is the figure of the earlier reports.

**Strict success, ``strict_success``.** All of:

1. the whole plan played (not ended by the environment: no fall off the table, no time limit);
2. every *scored* carry stretch picked up (held up) and held to its end (``held_to_end``: at
   its last frame held up in the hand, in its fixture, or in the put-down set down on the
   table), no drop anywhere in the episode. A stretch is not scored when its first sub-task
   names a part the scene does not model (:attr:`ObjectSpec.unmodelled_parts`:
   ``place_cap``, the jar's cap being part of the jar); a plan without a scored stretch does
   not succeed;
3. ``placed``: the object ends where the activity leaves it (``place_kind``, read from the
   profile's sub-tasks by the last one played):

   * ``"hand"``, the plan ends inside a carry stretch or with a contact sub-task that keeps a
     gripped object in the hand (``open_jar`` ends pouring): at the last frame the object
     touches the hand and is not below the table top by more than :data:`PLACE_REST_M`;
   * ``"socket"``, the object has a fixture (``screw_lightbulb``): the bulb is held by the
     socket's thread and no longer touches the hand;
   * ``"table"``, otherwise (``comb_hair``, ``drink_from_cup``, ``brush_teeth`` put it down,
     ``tie_shoelaces`` lets the lace end go): the object rests on the table (touching it; for
     an object put down upright, :attr:`ObjectSpec.placed_upright`, the mug, its base within
     :data:`PLACE_REST_M` of the table top and tilted at most :data:`PLACE_TILT_DEG`), at
     rest (slower than :data:`PLACE_SPEED_M_S`), not touching the hand, and its grasp point
     within :data:`PLACE_DIST_M` (horizontally) of where it was taken from: its grasp point
     when it last stood on the table before it was first held up.

   Before ``socket`` and ``table`` are judged the user takes the hand away (after the last
   frame, no more decisions): the arm backs off by :data:`WITHDRAW_M` (and moves as much up
   from the table, or down from the socket) over :data:`WITHDRAW_S`, the hand keeping its
   last actuation, and the object is left :data:`SETTLE_S` to settle. A hand that never
   opened carries the object away; an object leaning on the hand falls.

``place_error_m`` is the distance behind ``near`` (``table``) or of the bulb's base from the
socket's thread point (``socket``); ``place_checks`` holds each fact.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np

from shared_control._numbers import check_number
from shared_control.control import SharedController
from shared_control.data import FORCE_STATES
from shared_control.errors import UnknownLabelError
from shared_control.sim._script import (
    LIFT_M,
    CarryPlan,
    UserArm,
    _opens,
    carry_plan,
    grasp_and_lift,
    hand_holds,
)
from shared_control.sim._wrapper import ClosedLoopEnv

__all__ = [
    "DROP_S",
    "FALL_S",
    "LIFT_M",
    "PLACE_DIST_M",
    "PLACE_REST_M",
    "PLACE_SPEED_M_S",
    "PLACE_TILT_DEG",
    "PUT_DOWN_M",
    "SETTLE_S",
    "WITHDRAW_M",
    "WITHDRAW_S",
    "CarryPlan",
    "ClosedLoopEnv",
    "EpisodePlan",
    "EpisodeResult",
    "FrameDecision",
    "FrameTruth",
    "OracleController",
    "OracleDecision",
    "UserArm",
    "carry_plan",
    "grasp_and_lift",
    "habitual_plan",
    "hand_holds",
    "run_episode",
    "scripted_episode",
]

#: A carried object out of the hand for this long is dropped (s).
DROP_S = 0.25
#: During a put-down, an object that leaves the hand higher than PUT_DOWN_M above the table and
#: stays out of the hand and off the table for this long fell (s); lower, it was set down.
FALL_S = 0.05
#: See :data:`FALL_S` (m).
PUT_DOWN_M = 0.02
#: Strict placing on the table: the object's grasp point within this horizontal distance of
#: where the activity took it from (its grasp point when it last stood on the table before it
#: was first held up), m ...
PLACE_DIST_M = 0.05
#: ... standing within this tilt of upright when the activity sets it down (degrees).
PLACE_TILT_DEG = 15.0
#: ... resting on the table: its base at most this far above the table top (m) ...
PLACE_REST_M = 0.005
#: ... and at rest: moving slower than this (m/s).
PLACE_SPEED_M_S = 0.05
#: Before placing is judged, the user takes the hand away: back by this much (m), and as much up
#: from an object on the table, or down from the bulb's socket (above the hand) ...
WITHDRAW_M = 0.05
#: ... over this long (s) ...
WITHDRAW_S = 0.5
#: ... then the object is left to settle for this long (s).
SETTLE_S = 0.5


@dataclass(frozen=True)
class EpisodePlan:
    """What an episode plays: the ADL, the true sub-task of every frame, and the sensor frames.

    Attributes
    ----------
    adl : str
    subtasks : tuple of str
        The true sub-task of every 50 ms frame (moves the user's arm, scores the frame).
    emg, acc : ndarray or None
        Per-frame EMG (n_frames, n_channels) and accelerometer (n_frames, 3) given to the
        controller; zeros when None.
    subject, trial : str or int or None
        Where the plan comes from (reported in the result).
    """

    adl: str
    subtasks: tuple[str, ...]
    emg: np.ndarray | None = None
    acc: np.ndarray | None = None
    subject: str | None = None
    trial: int | None = None

    def __post_init__(self) -> None:
        subs = tuple(str(s) for s in self.subtasks)
        object.__setattr__(self, "subtasks", subs)
        if not subs:
            raise ValueError("the episode plan has no frames")
        for name in ("emg", "acc"):
            arr = getattr(self, name)
            if arr is not None and len(arr) < len(subs):
                raise ValueError(f"{name} has {len(arr)} frames for {len(subs)} sub-task labels")

    @classmethod
    def from_trial(cls, trial) -> EpisodePlan:
        """The plan of a recorded trial (its ``adl``, ``subtask``, ``emg``, ``acc``)."""
        return cls(str(trial.adl), tuple(trial.subtask), trial.emg, trial.acc,
                   getattr(trial, "subject", None), getattr(trial, "trial", None))

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.subtasks)

    def head(self, n_frames: int) -> EpisodePlan:
        """The first ``n_frames`` frames of the plan."""
        n = check_number(n_frames, "n_frames", low=1, integer=True)
        return EpisodePlan(self.adl, self.subtasks[:n],
                           None if self.emg is None else self.emg[:n],
                           None if self.acc is None else self.acc[:n], self.subject, self.trial)


def habitual_plan(profile, adl: str, frame_rate_hz: float = 20.0, repeats=None) -> EpisodePlan:
    """The profile's habitual order of ``adl``, each segment lasting its ``duration_s`` hint."""
    labels: list[str] = []
    for sub, _ in profile.habitual_segments(adl, repeats):
        dur = float(profile.subtask_spec(adl, sub).hints.get("duration_s", 1.0))
        labels.extend([sub] * max(1, round(dur * frame_rate_hz)))
    return EpisodePlan(adl, tuple(labels))


@dataclass(frozen=True)
class OracleDecision:
    """A decision of :class:`OracleController` (attribute names as the controller's)."""

    frame: int
    actuation: str
    adl: str
    subtask: str
    force_state: str
    safe: bool = False
    reason: str = ""


class OracleController:
    """A perfect controller: the profile's actuation for each frame's true sub-task.

    At frame ``i`` it answers ``profile.actuation(adl, subtasks[i], force_state)`` for the force
    state it is given. It ignores the sensor frames. It measures what the simulation and the
    profile allow, not what a controller learns.

    Parameters
    ----------
    profile : Profile
    plan : EpisodePlan or Trial
        The true sub-task of every frame.

    Raises
    ------
    UnknownLabelError
        If the ADL or a sub-task is not in the profile.
    """

    def __init__(self, profile, plan) -> None:
        if not isinstance(plan, EpisodePlan):
            plan = EpisodePlan.from_trial(plan)
        self.profile = profile
        self.adl = plan.adl
        self.subtasks = plan.subtasks
        known = set(profile.subtasks(self.adl))  # raises UnknownLabelError for an unknown ADL
        bad = sorted(set(self.subtasks) - known)
        if bad:
            raise UnknownLabelError(f"sub-tasks {bad} are not in ADL {self.adl!r} of the profile")
        self._frame = 0

    def reset(self) -> None:
        """Start again at frame 0."""
        self._frame = 0

    def step(self, emg_frame, acc_frame, force_state: str) -> OracleDecision:
        """The profile's actuation for the current frame's true sub-task and ``force_state``."""
        i = min(self._frame, len(self.subtasks) - 1)
        self._frame += 1
        sub = self.subtasks[i]
        return OracleDecision(i, self.profile.actuation(self.adl, sub, force_state), self.adl,
                              sub, force_state)


@dataclass(frozen=True)
class FrameTruth:
    """What the frame should have been, from the profile and the simulation.

    Attributes
    ----------
    adl, subtask : str
        The true ADL and sub-task.
    force_state : str
        The simulated force state given to the controller.
    actuation : str or None
        ``profile.actuation(adl, subtask, force_state)`` (None for a label the profile lacks).
    carried : bool
        Whether the frame is in one of the profile's carry stretches.
    """

    adl: str
    subtask: str
    force_state: str
    actuation: str | None
    carried: bool


@dataclass(frozen=True)
class FrameDecision:
    """What the hand did in a frame, and why.

    Attributes
    ----------
    actuation : str
        The actuation driven (the safe actuation on a fault).
    adl, subtask : str or None
        The controller's recognised ADL and predicted sub-task, when it says.
    safe : bool
        The controller chose its safe actuation itself (its fail-safe).
    reasons : tuple of str
        Its reasons for the fail-safe.
    fault : str
        Empty, or why the loop overrode the controller (``controller_error: ...`` or
        ``unknown_actuation: ...``).
    raw : object
        The controller's own decision object (None when it raised).
    """

    actuation: str
    adl: str | None
    subtask: str | None
    safe: bool
    reasons: tuple[str, ...]
    fault: str
    raw: Any = None


@dataclass
class EpisodeResult:
    """Outcome of one closed-loop episode.

    Attributes
    ----------
    adl, object : str
    subject, trial, seed
        Where the plan came from and the placement seed.
    success : bool
        Lenient: held up during the first carry stretch and no drop (see the module
        docstring).
    strict_success : bool
        Strict: the whole plan played, every scored carry stretch picked up and held to its
        end, no drop, and the object placed where the activity leaves it (``placed``).
    placed : bool or None
        Whether the object ends where the activity leaves it (``place_kind``); None when the
        plan carries nothing in the scene (no scored stretch).
    place_kind : str or None
        ``"table"`` (let go on the table where it was taken from; standing on its base for
        the mug), ``"socket"`` (left in its fixture) or ``"hand"`` (the activity ends with
        the object in the hand).
    place_error_m : float or None
        At the end: horizontal distance of the grasp point from where it was after reset
        (``table``), or distance of the base from the socket's thread point (m).
    place_tilt_deg : float or None
        At the end: the object's tilt from upright (degrees).
    place_checks : dict
        The facts behind ``placed``, each a bool (``in_hand``, ``on_table``, ``at_rest``,
        ``upright``, ``near``, ``in_fixture``, as the kind needs).
    picked_up : bool
        Whether the object was held up during the first carry stretch.
    drops : int
        Drops: the object fell while the profile has it carried.
    drop_frames : list of int
        First frame of each drop.
    stretches : list of dict
        Per carry stretch: ``first_subtask``, ``start``, ``end`` (frames), ``picked_up``,
        ``drops``, ``held_to_end`` (held up in the hand, or set down or in its fixture, at
        the stretch's last frame) and ``scored`` (False for a stretch that carries a part the
        scene does not model, such as the jar's cap).
    lifted, held, carried : ndarray of bool, (n_frames,)
        Per frame: the object held up; the object touching the hand; the frame in a carry
        stretch of the profile.
    safe_reasons : Counter
        Frames on which the controller chose its fail-safe, by reason (a frame may carry
        several).
    fault_kinds : Counter
        Frames the loop overrode, by kind (``controller_error``, ``unknown_actuation``).
    n_frames, n_plan_frames : int
        Frames played, and frames of the plan.
    terminated, truncated : bool
        The object fell off the table; the environment's time limit ended the episode.
    sim_time_s, wall_time_s, max_lifted_s, max_height_m : float
    actuation_agreement : float or None
        Share of frames whose actuation equals the true one.
    force_state_counts : dict
        Frames per force state.
    trace : list of dict
        One row per frame: ``frame``, ``time_s``, ``subtask`` (true), ``force_state``,
        ``truth`` (true actuation), ``actuation`` (driven), ``pred_adl``, ``pred_subtask``,
        ``safe`` (reasons joined by ``+``), ``fault``, ``object_height_m``,
        ``contact_force_n``, ``lifted``, ``carried``.
    """

    adl: str
    object: str
    subject: str | None
    trial: int | None
    seed: int | None
    success: bool
    strict_success: bool
    placed: bool | None
    place_kind: str | None
    place_error_m: float | None
    place_tilt_deg: float | None
    place_checks: dict[str, bool]
    picked_up: bool
    drops: int
    drop_frames: list[int]
    stretches: list[dict[str, Any]]
    lifted: np.ndarray
    held: np.ndarray
    carried: np.ndarray
    safe_reasons: Counter
    fault_kinds: Counter
    n_frames: int
    n_plan_frames: int
    terminated: bool
    truncated: bool
    sim_time_s: float
    wall_time_s: float
    max_lifted_s: float
    max_height_m: float
    actuation_agreement: float | None
    force_state_counts: dict[str, int]
    trace: list[dict[str, Any]] = field(default_factory=list)

    @property
    def n_faults(self) -> int:
        """Frames the loop overrode with the safe actuation."""
        return int(sum(self.fault_kinds.values()))

    @property
    def n_safe(self) -> int:
        """Frames on which the controller chose its fail-safe."""
        return sum(1 for row in self.trace if row["safe"])

    def to_dict(self, with_trace: bool = True) -> dict[str, Any]:
        """Plain JSON-serialisable data (per-frame arrays as lists)."""
        d = {k: getattr(self, k) for k in (
            "adl", "object", "subject", "trial", "seed", "success", "strict_success", "placed",
            "place_kind", "place_error_m", "place_tilt_deg", "place_checks", "picked_up", "drops",
            "drop_frames", "stretches", "n_frames", "n_plan_frames", "terminated", "truncated",
            "sim_time_s", "wall_time_s", "max_lifted_s", "max_height_m", "actuation_agreement",
            "force_state_counts")}
        d.update(safe_reasons=dict(self.safe_reasons.most_common()),
                 fault_kinds=dict(self.fault_kinds.most_common()), n_faults=self.n_faults)
        if with_trace:
            d["trace"] = list(self.trace)
        return d


def _decide(controller, emg, acc, force_state: str, safe_actuation: str,
            known: tuple[str, ...]) -> FrameDecision:
    try:
        raw = controller.step(emg, acc, force_state)
    except Exception as exc:  # a crashing controller is a fault like any other
        return FrameDecision(safe_actuation, None, None, False, (),
                             f"controller_error: {type(exc).__name__}: {exc}")
    act = getattr(raw, "actuation", None)
    adl, sub = getattr(raw, "adl", None), getattr(raw, "subtask", None)
    if act not in known:
        return FrameDecision(safe_actuation, adl, sub, False, (),
                             f"unknown_actuation: {act!r}", raw)
    safe = bool(getattr(raw, "safe", False))
    reasons: tuple[str, ...] = ()
    if safe:
        given = getattr(raw, "reasons", None)
        if given is None:
            given = str(getattr(raw, "reason", "") or "").split("+")
        reasons = tuple(str(r) for r in given if r) or ("unspecified",)
    return FrameDecision(str(act), adl, sub, safe, reasons, "", raw)


def _carries_the_object(first_subtask: str, spec) -> bool:
    """Whether a carry stretch carries something the scene models.

    A stretch whose first sub-task names a part the stand-in lacks (``place_cap``: the jar's
    cap is part of the jar) carries nothing in the scene: it cannot be picked up, so it is
    reported but not scored.
    """
    words = set(first_subtask.split("_"))
    return not any(part in words for part in getattr(spec, "unmodelled_parts", ()))


def _place_kind(profile, adl: str, labels, stretch: np.ndarray, spec) -> str | None:
    """Where the played plan leaves the object, read from the profile's sub-tasks.

    * ``"hand"``: the plan ends inside a carry stretch, or its last sub-task is a contact
      sub-task (``contact`` hint) whose answer to a gripped object keeps the hand closed
      (``pour_contents`` of ``open_jar``): the activity ends with the object in the hand;
    * ``"socket"``: the object has a fixture (the bulb): it is left in it;
    * ``"table"``: otherwise the object is let go over the table (put down, or released
      where it hangs, as the lace end is): it must rest on the table where it was taken
      from, standing on its base if it is an object put down upright (the mug).
    """
    if not len(labels):
        return None
    last = labels[-1]
    try:
        contact = bool(profile.subtask_spec(adl, last).hints.get("contact", False))
    except (UnknownLabelError, AttributeError):
        contact = False
    if stretch[-1] >= 0 or (contact and not _opens(profile, adl, last)):
        return "hand"
    if getattr(spec, "fixture", None):
        return "socket"
    return "table"


def _withdraw(loop: ClosedLoopEnv, actuation: str, up: bool) -> tuple[bool, bool]:
    """After the plan, the user takes the hand away from an object let go of.

    The arm backs off by :data:`WITHDRAW_M` and moves as much up from an object on the table
    (``up``), or down from the bulb in its socket above the hand, over :data:`WITHDRAW_S`,
    the hand keeping the last actuation driven (no further decisions), then waits
    :data:`SETTLE_S`. An object put down stays; one still gripped
    comes away with the hand; one leaning on the hand falls. Returns the last step's
    ``(terminated, truncated)``.
    """
    # From where the arm is, not from its target: a put-down that ended pressing on the table
    # leaves the target below the hand.
    reach, lift = loop.arm_position
    loop.move_arm(reach_m=reach - WITHDRAW_M, lift_m=lift + (WITHDRAW_M if up else -WITHDRAW_M),
                  duration_s=WITHDRAW_S)
    n = max(1, round((WITHDRAW_S + SETTLE_S) / loop.control_dt_s))
    out = loop.actuate(actuation, n)
    return bool(out[2]), bool(out[3])


def _placement(loop: ClosedLoopEnv, kind: str | None, terminated: bool,
               pickup: np.ndarray | None = None) -> dict[str, Any]:
    """Whether the object is where ``kind`` says, at the end of the episode (the facts)."""
    height = float(loop.object_height_m)
    tilt = float(np.degrees(loop.object_tilt_rad))
    in_hand = bool(loop.object_in_hand)
    checks: dict[str, bool] = {}
    error: float | None = None
    if kind == "hand":
        checks["in_hand"] = in_hand
        checks["on_or_above_table"] = height > -PLACE_REST_M and not terminated
    elif kind == "socket":
        fixture = loop.fixture_position
        checks["in_fixture"] = bool(loop.object_fixed)
        checks["released"] = not in_hand
        if fixture is not None:
            error = float(np.linalg.norm(loop.object_position - fixture))
    elif kind == "table":
        # The grasp point, where the hand held it, lands under the hand whatever the object's
        # tilt: the distance does not grow with the length of a comb laid down.
        ref = loop.grasp_point_start if pickup is None else pickup
        error = float(np.hypot(*(loop.grasp_point[:2] - ref[:2])))
        supported = bool(loop.object_supported) and not terminated
        if getattr(loop.object_spec, "placed_upright", False):
            checks["on_table"] = supported and abs(height) <= PLACE_REST_M
            checks["upright"] = tilt <= PLACE_TILT_DEG
        else:
            checks["on_table"] = supported and height > -PLACE_REST_M
        checks["at_rest"] = float(loop.object_speed_m_s) < PLACE_SPEED_M_S
        checks["released"] = not in_hand
        checks["near"] = error <= PLACE_DIST_M
    placed = bool(checks) and all(checks.values())
    return {"placed": placed if kind else None,
            "error_m": None if error is None else round(error, 4),
            "tilt_deg": round(tilt, 2), "checks": checks}


def run_episode(
    env: gymnasium.Env,
    controller,
    trial_or_plan,
    *,
    profile,
    on_frame=None,
    seed: int | None = 0,
    reset_options: dict | None = None,
    frame_s: float = 0.05,
    max_frames: int | None = None,
    safe_actuation: str | None = None,
    reset_driver: bool = True,
) -> EpisodeResult:
    """Run ``controller`` in closed loop with the simulated hand for one trial or plan.

    Parameters
    ----------
    env : gymnasium.Env
        ``gymnasium.make("shared_control/ShadowHandADL-v0")`` (its time limit applies), a
        :class:`ClosedLoopEnv`, or a bare :class:`ShadowHandADLEnv`.
    controller : SharedController or object
        A fitted controller (streamed in a new session), or any driver whose
        ``step(emg_frame, acc_frame, force_state)`` returns an object with an ``actuation``
        attribute (and optionally ``adl``, ``subtask``, ``safe``, and ``reasons`` or
        ``reason``); its ``reset()`` is called first when it exists, unless
        ``reset_driver`` is False.
    trial_or_plan : Trial or EpisodePlan
        The ADL, the true sub-task of every frame and the sensor frames.
    profile : Profile
        Arm motions, true actuations, carry stretches and the safe actuation.
    on_frame : callable, optional
        ``on_frame(frame_index, env, decision, truth)`` after every frame, with the
        :class:`ClosedLoopEnv`, the :class:`FrameDecision` and the :class:`FrameTruth`.
    seed : int, optional
        Seed of the reset (object placement jitter).
    reset_options : dict, optional
        Extra options for ``env.reset`` (``friction``, ``jitter_m``).
    frame_s : float
        Controller frame period (s), a multiple of the environment's step.
    max_frames : int, optional
        Play only the first ``max_frames`` frames.
    safe_actuation : str, optional
        Driven on a fault; default the profile's.
    reset_driver : bool, default True
        Start the driver afresh: ``controller.reset()`` when it has one (a fitted
        ``SharedController`` always gets a new session). With False the driver is stepped as
        it is, so one stream (a ``ControllerSession``) continues across several episodes,
        as a hand worn through a session of activities would; the environment is reset
        either way.

    Returns
    -------
    EpisodeResult

    Raises
    ------
    ValueError
        For a frame period that is not a multiple of the step, or an empty plan; for
        ``reset_driver=False`` with a fitted ``SharedController``, which has no stream of
        its own to continue (pass its session).
    UnknownLabelError
        For a safe actuation the hand does not know.
    """
    plan = trial_or_plan if isinstance(trial_or_plan, EpisodePlan) else \
        EpisodePlan.from_trial(trial_or_plan)
    if max_frames is not None:
        plan = plan.head(max_frames)
    loop = env if isinstance(env, ClosedLoopEnv) else ClosedLoopEnv(env)
    steps = round(frame_s / loop.control_dt_s)
    if steps < 1 or abs(steps * loop.control_dt_s - frame_s) > 1e-9:
        raise ValueError(f"frame_s ({frame_s}) must be a multiple of the environment's step "
                         f"({loop.control_dt_s})")
    safe_actuation = safe_actuation or getattr(profile, "safe_actuation", None) or "hold"
    hand_actuations = loop.actuations
    if safe_actuation not in hand_actuations:
        raise UnknownLabelError(f"safe actuation {safe_actuation!r} is not a hand actuation")
    adl, labels, n = plan.adl, plan.subtasks, plan.n_frames
    carry = carry_plan(profile, adl, labels)
    known = set(profile.subtasks(adl)) if adl in profile.adls else set()
    truth_of = {(s, f): (profile.actuation(adl, s, f) if s in known else None)
                for s in set(labels) for f in FORCE_STATES}
    zeros_emg, zeros_acc = np.zeros(1), np.zeros(3)

    if isinstance(controller, SharedController) and not reset_driver:
        raise ValueError("reset_driver=False continues a stream, and a fitted "
                         "SharedController has none: pass controller.session() and keep "
                         "passing that session")
    loop.reset(seed=seed, options={"adl": adl, **(reset_options or {})})
    if isinstance(controller, SharedController):
        controller = controller.session()
    elif reset_driver and hasattr(controller, "reset"):
        controller.reset()
    arm = UserArm(loop, profile, adl, labels, frame_s)
    drop_frames_carry = max(1, round(DROP_S / frame_s))
    drop_frames_fall = max(1, round(FALL_S / frame_s))
    lifted = np.zeros(n, dtype=bool)
    held = np.zeros(n, dtype=bool)
    trace: list[dict[str, Any]] = []
    safe_reasons: Counter = Counter()
    faults: Counter = Counter()
    counts = dict.fromkeys(FORCE_STATES, 0)
    spec = loop.object_spec
    stretches = [{"first_subtask": s, "start": None, "end": None, "picked_up": False, "drops": 0,
                  "held_to_end": False, "scored": _carries_the_object(s, spec)}
                 for s in carry.first_subtask]
    drops: list[int] = []
    agree = n_truth = 0
    run_s = max_lifted = max_height = 0.0
    current, up, miss = -1, False, 0
    pickup: np.ndarray | None = None
    taken = False
    terminated = truncated = False
    t0 = time.perf_counter()
    for i in range(n):
        arm.before_frame(i)
        force_state = loop.force_state
        e = plan.emg[i] if plan.emg is not None else zeros_emg
        a = plan.acc[i] if plan.acc is not None else zeros_acc
        decision = _decide(controller, e, a, force_state, safe_actuation, hand_actuations)
        _, _, terminated, truncated, info = loop.actuate(decision.actuation, steps)
        sub = labels[i]
        truth = FrameTruth(adl, sub, force_state, truth_of[(sub, force_state)],
                           bool(carry.stretch[i] >= 0))
        counts[force_state] += 1
        if truth.actuation is not None:
            n_truth += 1
            agree += truth.actuation == decision.actuation
        if decision.fault:
            faults[decision.fault.split(":", 1)[0]] += 1
        safe_reasons.update(decision.reasons)
        lifted[i] = info["lifted"]
        held[i] = info["n_contacts"] > 0
        height = float(info["object_height_m"])
        max_height = max(max_height, height)
        run_s = run_s + frame_s if lifted[i] else 0.0
        max_lifted = max(max_lifted, run_s)

        if not taken and loop.object_supported:
            # Where the activity took the object from: its grasp point when it last stood on
            # the table before it was first held up in a scored stretch.
            pickup = loop.grasp_point
        # Drops: once held up in a carry stretch, the object must stay in the hand (or, during
        # the put-down, in the hand or on the table) until the stretch ends.
        k = int(carry.stretch[i])
        if k != current:
            current, up, miss = k, False, 0
            if k >= 0 and stretches[k]["start"] is None:
                stretches[k]["start"] = i
        if k >= 0:
            stretches[k]["end"] = i + 1
            if carry.lowering[i]:
                bad = (not (held[i] or loop.object_supported or loop.object_fixed)
                       and height > PUT_DOWN_M)
                limit = drop_frames_fall
            else:
                if i and carry.lowering[i - 1]:
                    up = False  # lifting again after a put-down: held up once more first
                # A bulb the socket holds is not falling when the hand lets go of it.
                bad, limit = not (held[i] or loop.object_fixed), drop_frames_carry
            if lifted[i]:
                up = True
                if stretches[k]["scored"]:
                    taken = True
                stretches[k]["picked_up"] = True
            # Where the object is at the stretch's last frame decides held_to_end: held up in
            # the hand (touching it is not enough: a lace end fallen back onto the table still
            # touches the fingertips above it), in its fixture, or set down in the put-down.
            stretches[k]["held_to_end"] = bool(
                lifted[i] or loop.object_fixed
                or (carry.lowering[i] and loop.object_supported and height <= PUT_DOWN_M))
            if up and bad:
                miss += 1
                if miss >= limit:
                    drops.append(i - limit + 1)
                    stretches[k]["drops"] += 1
                    up, miss = False, 0
            else:
                miss = 0

        trace.append({
            "frame": i,
            "time_s": round(float(info["time_s"]), 4),
            "subtask": sub,
            "force_state": force_state,
            "truth": truth.actuation,
            "actuation": decision.actuation,
            "pred_adl": decision.adl,
            "pred_subtask": decision.subtask,
            "safe": "+".join(decision.reasons),
            "fault": decision.fault,
            "object_height_m": round(height, 5),
            "contact_force_n": round(float(info["contact_force_n"]), 4),
            "lifted": bool(lifted[i]),
            "carried": truth.carried,
        })
        if on_frame is not None:
            on_frame(i, loop, decision, truth)
        if terminated or truncated:
            break
    wall = time.perf_counter() - t0
    m = len(trace)
    picked = bool(stretches and stretches[0]["picked_up"])  # nothing to carry: no success
    scored = [st for st in stretches if st["scored"]]
    kind = _place_kind(profile, adl, labels[:m], carry.stretch[:m], spec)
    fell = bool(terminated)
    if scored and kind in ("table", "socket") and m == n and not (terminated or truncated):
        # The episode's own terminated / truncated stay those of the plan's frames.
        fell = _withdraw(loop, trace[-1]["actuation"], kind == "table")[0]
    place = _placement(loop, kind, fell, pickup) if scored else {
        "placed": None, "error_m": None, "tilt_deg": None, "checks": {}}
    strict = bool(
        m == n and not terminated and not truncated and scored and not drops
        and all(st["picked_up"] and st["held_to_end"] and not st["drops"] for st in scored)
        and place["placed"] is True)
    return EpisodeResult(
        adl=adl, object=loop.object_name, subject=None if plan.subject is None else
        str(plan.subject), trial=None if plan.trial is None else int(plan.trial), seed=seed,
        success=bool(picked and not drops), strict_success=strict, placed=place["placed"],
        place_kind=kind if scored else None, place_error_m=place["error_m"],
        place_tilt_deg=place["tilt_deg"], place_checks=place["checks"],
        picked_up=picked, drops=len(drops),
        drop_frames=drops, stretches=stretches, lifted=lifted[:m], held=held[:m],
        carried=carry.stretch[:m] >= 0, safe_reasons=safe_reasons, fault_kinds=faults,
        n_frames=m, n_plan_frames=n, terminated=bool(terminated), truncated=bool(truncated),
        sim_time_s=round(loop.time_s, 4), wall_time_s=round(wall, 4),
        max_lifted_s=round(max_lifted, 4), max_height_m=round(max_height, 5),
        actuation_agreement=(agree / n_truth) if n_truth else None,
        force_state_counts=counts, trace=trace,
    )


def scripted_episode(env: gymnasium.Env, profile, adl: str, *, seed: int | None = 0,
                     repeats=None, frame_s: float = 0.05,
                     reset_options: dict | None = None) -> EpisodeResult:
    """The ADL's habitual order acted out by the :class:`OracleController` (no learning).

    Each segment lasts its ``duration_s`` hint.
    """
    plan = habitual_plan(profile, adl, 1.0 / frame_s, repeats)
    return run_episode(env, OracleController(profile, plan), plan, profile=profile,
                       seed=seed, frame_s=frame_s, reset_options=reset_options)
