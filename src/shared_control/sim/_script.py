"""The user's side of a closed-loop episode: the arm's motion per sub-task, and what is carried.

The prosthesis moves the fingers and the wrist; the user moves the arm. :class:`UserArm` plays
the arm as the user would during each (true) sub-task, from the profile's ``motion`` hint:

* ``reach``: toward the object, stopping :data:`REACH_PRESS_M` past the first contact (when
  the hand is up and the object is not in it, the user first backs off and goes down to the
  object's height, over :data:`RETAKE_S`);
* ``lift``, ``carry``, ``pull``: up by :data:`LIFT_M`, once the hand holds the object
  (:func:`hand_holds`), over the rest of the segment;
* ``lower``: the put-down. With the object in the hand and in the air, down until it stands on
  the table (at most to :data:`LOWER_MIN_M` below the start height, within
  :data:`PUT_DOWN_S`), the arm turning against the prosthesis's forearm roll so that the hand
  comes down as it took the object (held so until the next ``reach``); else back to the start
  height (from the bulb left in its socket, the hand first backs away by
  :data:`WITHDRAW_BACK_M`);
* ``retract``: back away;
* ``push`` in a contact sub-task (``insert_bulb``): with the object in the hand and a fixture
  to put it into (the bulb's socket), the user aims: the arm moves so that the object's base
  meets the fixture's point (in y and z, at most :data:`PUSH_MAX_M` each, within
  :data:`PUSH_S`; along x the socket stands where the arm brings the bulb, see
  :meth:`ShadowHandADLEnv.align_fixture`);
* any other motion leaves the arm still; but when a contact sub-task follows a let-go (a
  sub-task whose answer to a gripped object opens the hand) with the object out of the hand,
  and the hand is up or the object is in its socket, the user takes hold of it again: the
  hand goes back down to the start height when the object lies on the table, then reaches as
  in ``reach`` (``grab_loop`` after ``push_through``, ``screw_in`` after ``regrip_bulb``).

:func:`carry_plan` reads from the profile where the object is carried: a *carry stretch* starts
at a sub-task whose motion lifts, and lasts until a sub-task whose actuation for a gripped object
opens the hand (:data:`OPENING`); the ``lower`` sub-tasks of a stretch put the object down.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from shared_control.errors import UnknownLabelError
from shared_control.sim._env import REACH_GAP_M

__all__ = [
    "LIFTS",
    "LIFT_EPS_M",
    "LIFT_M",
    "LOWER_MIN_M",
    "OPENING",
    "PUSH_MAX_M",
    "PUSH_S",
    "PUT_DOWN_S",
    "REACH_M",
    "REACH_MAX_M",
    "REACH_PRESS_M",
    "RETAKE_S",
    "WITHDRAW_BACK_M",
    "CarryPlan",
    "UserArm",
    "arm_motion",
    "carry_plan",
    "grasp_and_lift",
    "hand_holds",
    "segment_lengths",
]

#: How high the user lifts the hand in ``lift`` / ``carry`` / ``pull`` sub-tasks (m).
LIFT_M = 0.08
#: Reach travel of the scripted grasp: the 2 cm gap to the object plus 3 mm of light press.
REACH_M = REACH_GAP_M + 0.003
#: Longest reach of an episode's ``reach`` motion (m); it stops earlier, at the first contact.
REACH_MAX_M = REACH_GAP_M + 0.02
#: How far past the first contact the reach goes on (m): a light press.
REACH_PRESS_M = 0.005
#: Lowest arm height of a put-down, relative to the start height (m; the slide's limit).
LOWER_MIN_M = -0.05
#: Fraction of a segment the user takes to complete an arm motion.
MOTION_FRACTION = 0.7
#: Longest put-down of a held object (s): a user sets an object down in about a second rather
#: than over most of a 5 s segment. (Lowered over 0.7 of the segment, the lifted jar was held in
#: the air 2-3 s longer and slid out of the power grasp before it reached the table in 7 of 12
#: whole-trial oracle episodes; with 1 s, 0 of 12.)
PUT_DOWN_S = 1.0
#: Longest aim of a ``push`` into a fixture (s).
PUSH_S = 0.8
#: Longest correction the user makes when aiming into a fixture, per axis (m).
PUSH_MAX_M = 0.10
#: Time the user takes to bring the hand back down to an object let go of (s).
RETAKE_S = 0.5
#: How far the user backs the hand away from the bulb in its socket before lowering it (m).
WITHDRAW_BACK_M = 0.05
#: The arm counts as raised above the object's grasp height beyond this lift (m).
LIFT_EPS_M = 0.01
#: Arm motions that raise the hand (and wait for the grip).
LIFTS = ("lift", "carry", "pull")
#: Sub-task postures (the profile's ``posture`` hint) in which the user's forearm is thumb up,
#: as at the grasp (the twin's forearm roll: neutral 1.45, raised 1.2 rad; pronated 0.35,
#: supinated 2.55, low 0.7). In them the user keeps a held object that is carried level
#: (:attr:`ObjectSpec.kept_level`, the mug) as the hand took it, turning the arm against the
#: prosthesis's forearm roll (see :class:`UserArm`).
LEVEL_POSTURES = ("neutral", "raised")
#: Time the user takes to turn the arm to a new orientation of the hand (s).
LEVEL_S = 0.5
#: Actuations that let go of an object: a sub-task whose actuation for a gripped object is one of
#: these ends a carry stretch. The postures keep no finger closed on the object.
OPENING = frozenset({"release", "open_hand", "relax", "open_pinch", "finger_point", "l_grip"})


def arm_motion(profile, adl: str, subtask: str) -> str:
    """The user's arm motion during ``subtask``: its ``motion`` hint, else guessed from its name."""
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


def hand_holds(env) -> bool:
    """Whether the user would see the object held: gripping or slipping, or touched while the
    hand's finger posture is a closing grip (a hook grip holds a handle without squeezing it
    from opposite sides)."""
    state = env.force_state
    if state in ("gripping", "slipping"):
        return True
    return state == "touch" and env.grip is not None and env.grip not in OPENING


def segment_lengths(labels) -> np.ndarray:
    """For every frame, the length (frames) of the run of equal labels it belongs to."""
    out = np.zeros(len(labels), dtype=np.int64)
    start = 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            out[start:i] = i - start
            start = i
    return out


@dataclass(frozen=True)
class CarryPlan:
    """Where the profile has the object carried, frame by frame.

    Attributes
    ----------
    stretch : ndarray of int
        Per frame, the index of its carry stretch, or -1 outside any stretch.
    lowering : ndarray of bool
        Per frame, whether the stretch is in its put-down (from a ``lower`` sub-task on, until
        the next lift).
    first_subtask : tuple of str
        The sub-task that starts each stretch.
    """

    stretch: np.ndarray
    lowering: np.ndarray
    first_subtask: tuple[str, ...]


def _opens(profile, adl: str, subtask: str) -> bool:
    try:
        return profile.actuation(adl, subtask, "gripping") in OPENING
    except UnknownLabelError:
        return False


def carry_plan(profile, adl: str, labels) -> CarryPlan:
    """The carry stretches of a per-frame sub-task sequence (see the module docstring)."""
    labels = [str(x) for x in labels]
    n = len(labels)
    stretch = np.full(n, -1, dtype=np.int64)
    lowering = np.zeros(n, dtype=bool)
    firsts: list[str] = []
    current, lowered = -1, False
    start = 0
    for i in range(1, n + 1):
        if i < n and labels[i] == labels[start]:
            continue
        sub = labels[start]
        motion = arm_motion(profile, adl, sub)
        if _opens(profile, adl, sub):
            current = -1
        elif motion in LIFTS:
            if current < 0:
                firsts.append(sub)
                current = len(firsts) - 1
            lowered = False
        if current >= 0 and motion == "lower":
            lowered = True
        stretch[start:i] = current
        lowering[start:i] = current >= 0 and lowered
        start = i
    return CarryPlan(stretch, lowering, tuple(firsts))


class UserArm:
    """Moves the user's arm during an episode, frame by frame, from the true sub-tasks.

    Parameters
    ----------
    env : ClosedLoopEnv or ShadowHandADLEnv
        Anything with ``move_arm``, ``arm_target``, ``arm_position``, ``force_state``, ``grip``,
        ``object_in_hand``, ``object_supported`` and ``object_height_m``.
    profile : Profile
    adl : str
    labels : sequence of str
        The true sub-task of every frame.
    frame_s : float
        Frame period (s).
    """

    def __init__(self, env, profile, adl: str, labels, frame_s: float) -> None:
        self.env, self.frame_s = env, float(frame_s)
        self.labels = [str(x) for x in labels]
        self.seg_len = segment_lengths(self.labels)
        self._motion = {s: arm_motion(profile, adl, s) for s in set(self.labels)}
        self._contact = {s: _contact_hint(profile, adl, s) for s in set(self.labels)}
        self._opening = {s: _opens(profile, adl, s) for s in set(self.labels)}
        self._steady = {s: _posture_hint(profile, adl, s) in LEVEL_POSTURES
                        for s in set(self.labels)}
        self._prev: str | None = None
        self._reaching = self._lowering = False
        self._lift_due = 0
        self._reach_due = -1
        self._then: tuple[int, dict] | None = None
        self._level = False
        self._keep = False
        self._turn_goal = 0.0
        # Objects the user carries level (the mug): see LEVEL_POSTURES.
        self._kept_level = bool(getattr(getattr(env, "object_spec", None), "kept_level",
                                        False))

    def before_frame(self, i: int) -> None:
        """Move the arm for frame ``i`` (call before the frame's hand actuation)."""
        env, sub = self.env, self.labels[i]
        if sub != self._prev:
            let_go = self._prev is not None and self._opening[self._prev]
            self._prev = sub
            motion = self._motion[sub]
            self._lift_due = 0
            self._reach_due = -1
            self._then = None
            duration = max(0.2, MOTION_FRACTION * self.seg_len[i] * self.frame_s)
            self._reaching = motion == "reach"
            self._lowering = False
            if self._keep and not self._steady[sub]:
                # The sub-task turns the forearm (pronated, supinated, low): the user lets the
                # prosthesis's roll turn the hand and brings the arm back.
                self._keep = False
                self._turn(0.0, LEVEL_S)
            if (let_go and self._contact[sub] and motion not in (*LIFTS, "reach", "lower",
                                                                   "retract")
                    and not env.object_in_hand
                    and (env.arm_target[1] > LIFT_EPS_M or getattr(env, "object_fixed", False))):
                # Let go of up in the air (the lace end falls back to the table, the bulb
                # stays in its socket): the user takes hold of it again. At the table the
                # object is still at the fingers, and reaching again would only push it away.
                self._retake(i)
            if motion in LIFTS:
                if hand_holds(env) or env.arm_target[1] >= LIFT_M:
                    env.move_arm(lift_m=LIFT_M, duration_s=duration)
                else:
                    self._lift_due = i + int(self.seg_len[i])  # wait for the grip, in this segment
            elif motion == "reach":
                if (env.arm_target[1] > LIFT_EPS_M and not env.object_in_hand
                        and not getattr(env, "object_fixed", False)):
                    # The hand is up (a carry lifted it, or it let go in the air) and the
                    # object stands below: the user goes back down to it before reaching.
                    self._reaching = False
                    self._retake(i)
                else:
                    env.move_arm(reach_m=REACH_MAX_M, duration_s=duration)
                    self._untwist(duration)
            elif motion == "lower":
                fixed = bool(getattr(env, "object_fixed", False))
                if (env.object_in_hand and not env.object_supported and not fixed
                        and env.object_height_m > 0):
                    # Lower by the object's height above the table, plus 5 mm of press, and
                    # stop when it stands on the table.
                    goal = env.arm_target[1] - env.object_height_m - 0.005
                    env.move_arm(lift_m=max(LOWER_MIN_M, goal),
                                 duration_s=min(duration, PUT_DOWN_S))
                    self._lowering = True
                    if hasattr(env, "turn_arm"):
                        # The user sets the object down the way the hand took it, turning
                        # the arm against whatever roll the prosthesis's wrist keeps, and
                        # keeps the hand so until reaching for something again.
                        self._turn(-env.forearm_roll_rad, min(duration, PUT_DOWN_S), True)
                        self._level = True
                        self._keep = False
                elif fixed:
                    # Away from the bulb left in its socket: first back (the bulb's base stands
                    # in the hand's opening, above the opposed thumb, and lowering at once
                    # catches the thumb under it), then down to the start height.
                    back = min(RETAKE_S, duration / 2)
                    env.move_arm(reach_m=env.arm_target[0] - WITHDRAW_BACK_M, duration_s=back)
                    self._then = (i + max(1, round(back / self.frame_s)),
                                  {"lift_m": 0.0, "duration_s": duration - back})
                else:
                    env.move_arm(lift_m=0.0, duration_s=duration)
            elif motion == "retract":
                env.move_arm(reach_m=0.0, duration_s=duration)
            elif motion == "push" and self._contact[sub]:
                self._aim(duration)
        if self._level and not env.arm_turning:
            # Holding the hand level: the user's arm follows the prosthesis's roll (a frame
            # behind, as a user reacting to what they see).
            self._turn(-env.forearm_roll_rad, self.frame_s, True)
        elif (self._kept_level and not self._level and not self._keep and self._steady[sub]
              and hasattr(env, "hold_hand_roll")
              and hand_holds(env) and not getattr(env, "object_fixed", False)):
            # Holding the object with the forearm thumb up: the user keeps it as the hand
            # took it (a mug upright), the arm turning against the prosthesis's roll as it
            # is, every physics step (following the commanded ramp instead, which the loaded
            # roll lags by up to a second, turned the hand up to 1 rad and tipped the mug
            # 55-60 degrees in level_cup); a roll already there is undone over LEVEL_S.
            self._keep = True
            env.hold_hand_roll(0.0, LEVEL_S)
            self._turn_goal = float("nan")  # the next turn of the arm's own is sent
        if self._then is not None and self._then[0] == i:
            env.move_arm(**self._then[1])
            self._then = None
        if self._reach_due == i:
            # As far as the object has been pushed away since the start, beyond the usual
            # reach: the user reaches for where the object is now.
            moved = 0.0
            if hasattr(env, "object_position") and hasattr(env, "object_start"):
                moved = max(0.0, float(env.object_position[1] - env.object_start[1]))
            env.move_arm(reach_m=REACH_MAX_M + moved, duration_s=max(0.2, MOTION_FRACTION * (
                self.seg_len[i] - (i - self._seg_start(i))) * self.frame_s))
            self._reaching = True
            self._reach_due = -1
        if self._lift_due and hand_holds(env):
            env.move_arm(lift_m=LIFT_M, duration_s=max(0.2, MOTION_FRACTION * (
                self._lift_due - i) * self.frame_s))
            self._lift_due = 0
        if self._reaching and env.force_state != "no_contact":
            # The user stops the reach on contact, keeping a light press so that the contact
            # lasts, instead of shoving the object away.
            env.move_arm(reach_m=min(env.arm_position[0] + REACH_PRESS_M,
                                     max(REACH_MAX_M, env.arm_target[0])), duration_s=0.1)
            self._reaching = False
        if self._lowering and env.object_supported:
            # The object stands on the table: the put-down is done.
            env.move_arm(lift_m=env.arm_position[1], duration_s=0.05)
            self._lowering = False


    def _untwist(self, duration: float) -> None:
        """The user's arm turns back to its reset orientation (reaching for the object)."""
        self._level = self._keep = False
        self._turn(0.0, duration, True)

    def _turn(self, goal: float, duration: float, always: bool = False) -> None:
        """Turn the user's arm to ``goal`` (rad), unless it is already going there and not
        ``always``."""
        if hasattr(self.env, "turn_arm") and (always or goal != self._turn_goal):
            self.env.turn_arm(goal, duration)
            self._turn_goal = goal

    def _seg_start(self, i: int) -> int:
        j = i
        while j > 0 and self.labels[j - 1] == self.labels[i]:
            j -= 1
        return j

    def _retake(self, i: int) -> None:
        """Take hold of the object again after a let-go: down to it if it lies on the table,
        then reach (the reach stops at the first contact, as in ``reach``)."""
        env = self.env
        fixed = bool(getattr(env, "object_fixed", False))
        if not fixed and env.arm_target[1] > LIFT_EPS_M:
            # Back to where the hand started, clear of the object's top, then reach again.
            env.move_arm(reach_m=0.0, lift_m=0.0, duration_s=RETAKE_S)
            self._untwist(RETAKE_S)
            self._reach_due = i + max(1, round(RETAKE_S / self.frame_s))
        else:
            self._reach_due = i
        if self._reach_due >= i + int(self.seg_len[i]):
            self._reach_due = -1  # no time left in the segment

    def _aim(self, duration: float) -> None:
        """Move the held object's base onto its fixture's point (the bulb into its socket)."""
        env = self.env
        goal = getattr(env, "fixture_position", None)
        if goal is None or not env.object_in_hand or getattr(env, "object_fixed", False):
            return
        if hasattr(env, "align_fixture"):
            env.align_fixture()  # the x aim: the arm has no x slide (see align_fixture)
            goal = env.fixture_position
        dy, dz = np.clip((np.asarray(goal) - env.object_position)[1:], -PUSH_MAX_M, PUSH_MAX_M)
        reach, lift = env.arm_target
        env.move_arm(reach_m=reach + float(dy), lift_m=lift + float(dz),
                     duration_s=min(duration, PUSH_S))


def _posture_hint(profile, adl: str, subtask: str) -> str | None:
    try:
        return profile.subtask_spec(adl, subtask).hints.get("posture")
    except (UnknownLabelError, AttributeError):
        return None


def _contact_hint(profile, adl: str, subtask: str) -> bool:
    try:
        return bool(profile.subtask_spec(adl, subtask).hints.get("contact", False))
    except (UnknownLabelError, AttributeError):
        return False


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
    env,
    adl: str | None = None,
    grip: str | None = None,
    *,
    obj: str | None = None,
    seed: int | None = 0,
    lift_s: float = 1.0,
    hold_s: float = 1.5,
    reset_options: dict | None = None,
) -> dict[str, Any]:
    """A short scripted grasp on the bare environment: reach, close ``grip``, lift, hold.

    Returns a dict with ``success`` (lifted for at least 1 s without interruption), the force
    states seen and the final height. About 4 s of simulated time.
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
        "success": best >= 1.0 - 1e-9,
        "max_lifted_s": round(best, 3),
        "final_height_m": round(float(info["object_height_m"]), 4),
        "force_states_seen": seen,
        "lifted": bool(info["lifted"]),
    }
