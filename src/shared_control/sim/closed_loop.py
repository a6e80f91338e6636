"""Closed loop: a controller's actuation drives the simulated hand, the force state comes back.

Every controller frame (50 ms at 20 Hz) the loop

1. reads the force state the simulation detected at the end of the previous frame,
2. asks the controller ``controller.step(emg_frame, acc_frame, force_state)`` for a decision
   (any object whose ``step`` returns something with an ``.actuation`` attribute works: the fitted
   ``SharedController`` or the scripted :class:`ReplayController`),
3. drives that actuation for one frame (``frame_s / control_dt_s`` simulation steps), and
4. moves the user's arm as the user would in the current (true) sub-task: the profile's
   ``motion`` hint of the sub-task (``reach``: toward the object, stopping 12 mm past the
   first contact; ``lift``/``carry``/``pull``: palm up by :data:`LIFT_M`, but only once the
   hand holds the object (see :func:`hand_holds`: a user does not lift an empty hand away from
   the object, they wait for the grip); ``lower``: back down; ``retract``: back away; other
   motions leave the arm still: the wrist and fingers are the prosthesis' job).

A grasp **succeeds** when the object stays held up for at least :data:`HOLD_S` (1 s) without
interruption: its base more than ``LIFT_HEIGHT_M`` (3 cm) above the table top, touching the hand
and nothing else (a toppled object lying on its side does not count).

A controller that raises (any exception) or returns an actuation the hand does not know is
answered with the profile's safe actuation for that frame; the trace records the fault.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from shared_control.errors import UnknownLabelError
from shared_control.sim._env import ACTUATIONS, REACH_GAP_M, ShadowHandADLEnv

__all__ = [
    "HOLD_S",
    "LIFT_M",
    "Controller",
    "EpisodeResult",
    "ReplayController",
    "ReplayDecision",
    "arm_motion",
    "episode_frames",
    "hand_holds",
    "run_episode",
    "scripted_episode",
]

#: How long the object must stay lifted for a grasp to count as a success (s).
HOLD_S = 1.0
#: How high the user lifts the hand in ``lift`` / ``carry`` sub-tasks (m).
LIFT_M = 0.08
#: Reach travel of the scripted grasp: the 2 cm gap to the object plus 3 mm of light press.
REACH_M = REACH_GAP_M + 0.003
#: Longest reach of an episode's ``reach`` motion (m); it stops earlier, at the first contact.
REACH_MAX_M = REACH_GAP_M + 0.02
#: How far past the first contact the reach goes on (m): a light press.
REACH_PRESS_M = 0.005
#: Fraction of a segment the user takes to complete an arm motion.
_MOTION_FRACTION = 0.7
#: Arm motions that raise the hand (and wait for the grip).
_LIFTS = ("lift", "carry", "pull")
#: Finger postures that do not close on an object (a touch with these is no grip).
_OPEN_SHAPES = frozenset({"open_hand", "relax", "open_pinch", "finger_point", "l_grip"})


class Controller(Protocol):
    """What the closed loop needs from a controller."""

    def step(self, emg_frame, acc_frame, force_state): ...  # pragma: no cover


@dataclass(frozen=True)
class ReplayDecision:
    """The decision of :class:`ReplayController` (same attribute names as ``Decision``)."""

    frame: int
    actuation: str
    adl: str
    subtask: str
    force_state: str
    safe: bool = False
    reason: str = ""


class ReplayController:
    """A scripted stand-in controller: replays a sub-task sequence through the profile.

    At frame ``i`` it takes the sub-task of that frame and answers
    ``profile.actuation(adl, subtask, force_state)`` for the force state it is given, i.e. what a
    perfect controller would do. It needs no EMG (the frames are ignored).

    Parameters
    ----------
    profile : Profile
    adl : str
    subtasks : sequence of str
        The sub-task of every frame.
    """

    def __init__(self, profile, adl: str, subtasks) -> None:
        self.profile = profile
        self.adl = adl
        self.subtasks = [str(s) for s in subtasks]
        known = set(profile.subtasks(adl))  # raises UnknownLabelError for an unknown ADL
        bad = sorted(set(self.subtasks) - known)
        if bad:
            raise UnknownLabelError(f"sub-tasks {bad} are not in ADL {adl!r} of the profile")
        self._frame = 0

    @classmethod
    def from_trial(cls, trial, profile) -> ReplayController:
        """Replay the ground-truth sub-task labels of a recorded ``trial``."""
        return cls(profile, trial.adl, list(trial.subtask))

    @classmethod
    def habitual(cls, profile, adl: str, frame_rate_hz: float = 20.0,
                 repeats=None) -> ReplayController:
        """Replay the profile's habitual order, each segment lasting its ``duration_s`` hint."""
        return cls(profile, adl, habitual_frames(profile, adl, frame_rate_hz, repeats))

    def reset(self) -> None:
        self._frame = 0

    def step(self, emg_frame, acc_frame, force_state) -> ReplayDecision:
        i = min(self._frame, len(self.subtasks) - 1)
        self._frame += 1
        sub = self.subtasks[i]
        return ReplayDecision(i, self.profile.actuation(self.adl, sub, force_state), self.adl,
                              sub, force_state)


def habitual_frames(profile, adl: str, frame_rate_hz: float = 20.0, repeats=None) -> list[str]:
    """Per-frame sub-task labels of the habitual order (segment length: ``duration_s`` hint)."""
    out: list[str] = []
    for sub, _ in profile.habitual_segments(adl, repeats):
        dur = float(profile.subtask_spec(adl, sub).hints.get("duration_s", 1.0))
        out.extend([sub] * max(1, round(dur * frame_rate_hz)))
    return out


def arm_motion(profile, adl: str, subtask: str) -> str:
    """The user's arm motion during ``subtask``: its ``motion`` hint, else guessed from its name."""
    motion = None
    if profile is not None:
        try:
            motion = profile.subtask_spec(adl, subtask).hints.get("motion")
        except (UnknownLabelError, AttributeError):
            motion = None
    if motion:
        return str(motion)
    for key in ("reach", "lift", "lower", "retract", "carry", "place"):
        if key in subtask:
            return {"place": "lower"}.get(key, key)
    return "still"


def hand_holds(env: ShadowHandADLEnv) -> bool:
    """Whether the user would see the object held: gripping or slipping, or touched while the
    hand's finger posture is a closing grip (a hook grip holds a handle without squeezing it
    from opposite sides)."""
    state = env.force_state
    if state in ("gripping", "slipping"):
        return True
    return state == "touch" and env.grip is not None and env.grip not in _OPEN_SHAPES


def episode_frames(profile, adl: str, subtasks, extra_segments: int = 1) -> int:
    """Frames up to the end of the segment(s) after the first lifting segment of ``subtasks``.

    A trial can last two minutes while its grasp and lift take its first 15-30 s; playing
    only this prefix keeps closed-loop runs short without cutting the grasp short. The first
    segment whose arm motion lifts (``lift``, ``carry`` or ``pull``) and ``extra_segments``
    segments after it are kept (the user lifts once the hand holds, which may be late in the
    lift segment, and success needs 1 s held). Without a lifting segment, every frame.
    """
    labels = [str(x) for x in subtasks]
    seen_lift = False
    left = int(extra_segments)
    for i, sub in enumerate(labels):
        if i and sub != labels[i - 1]:
            if seen_lift:
                if left == 0:
                    return i
                left -= 1
            elif arm_motion(profile, adl, labels[i - 1]) in _LIFTS:
                seen_lift = True
                if left == 0:
                    return i
                left -= 1
    return len(labels)


def _apply_motion(env: ShadowHandADLEnv, motion: str, duration_s: float) -> None:
    dur = max(0.2, _MOTION_FRACTION * duration_s)
    if motion == "reach":
        env.move_arm(reach_m=REACH_MAX_M, duration_s=dur)
    elif motion in _LIFTS:
        env.move_arm(lift_m=LIFT_M, duration_s=dur)
    elif motion == "lower":
        env.move_arm(lift_m=0.0, duration_s=dur)
    elif motion == "retract":
        env.move_arm(reach_m=0.0, duration_s=dur)


@dataclass
class EpisodeResult:
    """Outcome of one closed-loop episode.

    Attributes
    ----------
    adl, object : str
    success : bool
        The object stayed held up (base > 3 cm above the table, touching only the hand) for at
        least ``HOLD_S`` without interruption.
    max_lifted_s : float
        Longest uninterrupted lifted time (s).
    max_height_m : float
        Highest object base height above the table (m).
    n_frames : int
    sim_time_s, wall_time_s : float
    n_faults : int
        Frames answered with the safe actuation because of a controller fault.
    actuation_agreement : float or None
        Fraction of frames whose actuation equals the profile's actuation for the true
        sub-task and the simulated force state (None without ground truth).
    force_state_counts : dict
        Frames per force state.
    trace : list of dict
        One row per frame: ``frame``, ``time_s``, ``true_subtask``, ``subtask`` and ``adl``
        (the controller's), ``actuation``, ``force_state`` (the one given to the controller),
        ``contact_force_n``, ``object_height_m``, ``fault``.
    """

    adl: str
    object: str
    success: bool
    max_lifted_s: float
    max_height_m: float
    n_frames: int
    sim_time_s: float
    wall_time_s: float
    n_faults: int
    actuation_agreement: float | None
    force_state_counts: dict[str, int]
    trace: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self, with_trace: bool = True) -> dict[str, Any]:
        """Plain JSON-serialisable data."""
        d = {k: getattr(self, k) for k in (
            "adl", "object", "success", "max_lifted_s", "max_height_m", "n_frames", "sim_time_s",
            "wall_time_s", "n_faults", "actuation_agreement", "force_state_counts")}
        if with_trace:
            d["trace"] = list(self.trace)
        return d


def run_episode(
    env: ShadowHandADLEnv,
    controller,
    trial=None,
    *,
    profile=None,
    adl: str | None = None,
    subtasks=None,
    emg=None,
    acc=None,
    frame_s: float = 0.05,
    seed: int | None = 0,
    reset_options: dict | None = None,
    safe_actuation: str | None = None,
    max_frames: int | None = None,
) -> EpisodeResult:
    """Run ``controller`` in closed loop with the simulation for one trial.

    Parameters
    ----------
    env : ShadowHandADLEnv
        The environment (``gymnasium.make(...).unwrapped`` or a direct instance).
    controller : object
        ``controller.step(emg_frame, acc_frame, force_state)`` returning an object with an
        ``actuation`` attribute (and optionally ``adl``, ``subtask``, ``safe``, ``reason``).
        ``reset()`` is called first when it exists.
    trial : Trial, optional
        Gives ``adl``, per-frame ``emg``, ``acc`` and the true ``subtask`` labels (which drive the
        user's arm and the agreement score). Without a trial give ``adl`` and ``subtasks``.
    profile : Profile, optional
        Arm-motion hints, ground-truth actuations and the safe actuation.
    frame_s : float
        Controller frame period (s), a multiple of ``env.control_dt_s``.
    seed : int, optional
        Seed of the reset (object placement jitter).
    reset_options : dict, optional
        Extra options for ``env.reset`` (``friction``, ``jitter_m``).
    safe_actuation : str, optional
        Used on controller faults; default the profile's, else ``"hold"``.
    max_frames : int, optional
        Play only the first ``max_frames`` frames.

    Returns
    -------
    EpisodeResult
    """
    import time

    if trial is not None:
        adl = trial.adl
        subtasks = list(trial.subtask)
        emg, acc = trial.emg, trial.acc
    if adl is None or subtasks is None:
        raise ValueError("run_episode needs a trial, or both adl and subtasks")
    subtasks = [str(s) for s in subtasks]
    if max_frames is not None:
        if max_frames < 1:
            raise ValueError(f"max_frames must be >= 1, got {max_frames!r}")
        subtasks = subtasks[: int(max_frames)]
    n = len(subtasks)
    if n == 0:
        raise ValueError("the episode has no frames")
    steps = round(frame_s / env.control_dt_s)
    if steps < 1 or abs(steps * env.control_dt_s - frame_s) > 1e-9:
        raise ValueError(f"frame_s ({frame_s}) must be a multiple of control_dt_s "
                         f"({env.control_dt_s})")
    if safe_actuation is None:
        safe_actuation = getattr(profile, "safe_actuation", None) or "hold"
    if safe_actuation not in ACTUATIONS:
        raise UnknownLabelError(f"safe actuation {safe_actuation!r} is not a hand actuation")
    zeros_emg = np.zeros(1)
    zeros_acc = np.zeros(3)

    options = {"adl": adl, **(reset_options or {})}
    env.reset(seed=seed, options=options)
    if hasattr(controller, "reset"):
        controller.reset()
    t0 = time.perf_counter()
    trace: list[dict[str, Any]] = []
    counts = dict.fromkeys(("no_contact", "touch", "slipping", "gripping"), 0)
    agree = n_truth = faults = 0
    lifted_run = max_lifted = max_height = 0.0
    prev_sub = None
    reaching = False
    lift_due = 0  # frame at which a pending lift's segment ends (0: no pending lift)
    seg_len = _segment_lengths(subtasks)
    for i in range(n):
        sub = subtasks[i]
        if sub != prev_sub:
            motion = arm_motion(profile, adl, sub)
            lift_due = 0
            if motion in _LIFTS and not hand_holds(env) and env.arm_target[1] < LIFT_M:
                lift_due = i + seg_len[i]  # wait for the grip, within this segment
            else:
                _apply_motion(env, motion, seg_len[i] * frame_s)
            reaching = motion == "reach"
            prev_sub = sub
        if lift_due and hand_holds(env):
            _apply_motion(env, "lift", (lift_due - i) * frame_s)
            lift_due = 0
        if reaching and env.force_state != "no_contact":
            # The user stops the reach on contact, keeping a light press (REACH_PRESS_M) so the
            # contact lasts, instead of shoving the object away.
            env.move_arm(reach_m=min(env.arm_position[0] + REACH_PRESS_M, REACH_MAX_M),
                         duration_s=0.1)
            reaching = False
        force_state = env.force_state
        fault = ""
        e = emg[i] if emg is not None else zeros_emg
        a = acc[i] if acc is not None else zeros_acc
        try:
            decision = controller.step(e, a, force_state)
            act = getattr(decision, "actuation", None)
        except Exception as exc:  # a crashing controller is a fault like any other
            decision, act = None, None
            fault = f"controller error: {type(exc).__name__}: {exc}"
        if act not in ACTUATIONS:
            fault = fault or f"unknown actuation {act!r}"
            act = safe_actuation
        elif getattr(decision, "safe", False):
            fault = "safe: " + str(getattr(decision, "reason", ""))
        _, _, terminated, _, info = env.actuate(act, n_steps=steps)
        counts[force_state] = counts.get(force_state, 0) + 1
        if profile is not None:
            try:
                truth = profile.actuation(adl, sub, force_state)
                n_truth += 1
                agree += truth == act
            except UnknownLabelError:
                pass
        h = info["object_height_m"]
        max_height = max(max_height, h)
        lifted_run = lifted_run + frame_s if info["lifted"] else 0.0
        max_lifted = max(max_lifted, lifted_run)
        faults += bool(fault) and not fault.startswith("safe:")
        trace.append({
            "frame": i,
            "time_s": round(info["time_s"], 4),
            "true_subtask": sub,
            "adl": getattr(decision, "adl", None),
            "subtask": getattr(decision, "subtask", None),
            "actuation": act,
            "force_state": force_state,
            "contact_force_n": round(float(info["contact_force_n"]), 4),
            "object_height_m": round(float(h), 5),
            "fault": fault,
        })
        if terminated:
            break
    wall = time.perf_counter() - t0
    return EpisodeResult(
        adl=adl,
        object=env.object_name,
        success=max_lifted >= HOLD_S - 1e-9,
        max_lifted_s=round(max_lifted, 4),
        max_height_m=round(max_height, 5),
        n_frames=len(trace),
        sim_time_s=round(env.time_s, 4),
        wall_time_s=round(wall, 4),
        n_faults=int(faults),
        actuation_agreement=(agree / n_truth) if n_truth else None,
        force_state_counts=counts,
        trace=trace,
    )


def _segment_lengths(labels: list[str]) -> list[int]:
    """For every frame, the length (frames) of the run of equal labels it belongs to."""
    out = [0] * len(labels)
    start = 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            out[start:i] = [i - start] * (i - start)
            start = i
    return out


def scripted_episode(
    env: ShadowHandADLEnv,
    profile,
    adl: str,
    *,
    seed: int | None = 0,
    repeats=None,
    frame_s: float = 0.05,
    reset_options: dict | None = None,
) -> EpisodeResult:
    """The ADL's habitual sub-task sequence acted out with the profile's actuations (no learning).

    Each segment lasts its ``duration_s`` hint; every frame the actuation is
    ``profile.actuation(adl, subtask, force_state)`` for the simulated force state.
    """
    controller = ReplayController.habitual(profile, adl, 1.0 / frame_s, repeats)
    return run_episode(env, controller, profile=profile, adl=adl,
                       subtasks=controller.subtasks, frame_s=frame_s, seed=seed,
                       reset_options=reset_options)


#: The canonical grasp of each scene object (used by :func:`grasp_and_lift`).
CANONICAL_GRIPS = {
    "jar": "power_grasp",
    "cup": "hook_grip",
    "bulb": "tripod_grip",
    "comb": "key_grip",
    "lace": "closed_pinch",
    "toothbrush": "power_grasp",
}


def grasp_and_lift(
    env: ShadowHandADLEnv,
    adl: str | None = None,
    grip: str | None = None,
    *,
    obj: str | None = None,
    seed: int | None = 0,
    lift_s: float = 1.0,
    hold_s: float = 1.5,
    reset_options: dict | None = None,
) -> dict[str, Any]:
    """A short scripted grasp: reach, close ``grip``, lift by ``LIFT_M``, hold.

    Returns a dict with ``success`` (lifted for at least ``HOLD_S``), the force states seen and
    the final height. About 4 s of simulated time.
    """
    options = dict(reset_options or {})
    if adl is not None:
        options["adl"] = adl
    if obj is not None:
        options["object"] = obj
    env.reset(seed=seed, options=options)
    grip = grip or CANONICAL_GRIPS.get(env.object_name, "power_grasp")
    seen: list[str] = []
    run = best = 0.0
    info: dict[str, Any] = {}

    def go(name: str, seconds: float) -> None:
        nonlocal run, best, info
        for _ in range(max(1, round(seconds / env.control_dt_s))):
            info = env.actuate(name)[4]
            if not seen or seen[-1] != info["force_state"]:
                seen.append(info["force_state"])
            run = run + env.control_dt_s if info["lifted"] else 0.0
            best = max(best, run)

    env.move_arm(reach_m=REACH_M, duration_s=0.5)
    go("open_hand", 0.6)
    go(grip, 1.0)
    env.move_arm(lift_m=LIFT_M, duration_s=lift_s)
    go("hold", lift_s + hold_s)
    return {
        "object": env.object_name,
        "grip": grip,
        "success": best >= HOLD_S,
        "max_lifted_s": round(best, 3),
        "final_height_m": round(float(info["object_height_m"]), 4),
        "force_states_seen": seen,
        "lifted": bool(info["lifted"]),
    }
