"""Joint targets of the prosthesis: named actuations turned into ramps of position targets.

:class:`PostureDriver` keeps the commanded :class:`~shared_control.data.HandState` of the posture
truth and the 21 actuator targets of the simulated hand. Every actuation is applied to the hand
state by :meth:`PostureTable.step <shared_control.data.PostureTable.step>` (the one definition
of what ``hold``, ``tighten_grip`` and ``release`` do, shared with the hardware driver); the
joints it changes are mapped by :func:`~shared_control.sim._postures.shadow_targets` and reached
by linear interpolation over ``ramp_s`` seconds of simulated time, as a prosthesis motor
controller would. ``tighten_grip`` repeated closes one more step every ``2 * ramp_s``; a step
closes each flexion joint of the digits the truth engages by :data:`TIGHTEN_RAD` (the truth's
``TIGHTEN_STEP`` is "about 0.2 rad per Shadow finger joint").
"""

from __future__ import annotations

import numpy as np

from shared_control.data import (
    ENGAGED_MIN,
    FINGERS,
    TIGHTEN_MAX_STEPS,
    HandPosture,
    HandState,
    PostureTable,
)
from shared_control.sim._postures import ACTUATOR_NAMES, shadow_targets

__all__ = ["PostureDriver"]

#: The fields a change of grip closure moves (the thumb's opposition keeps the little finger's
#: cupping where it is).
_FLEXION_FIELDS = (*FINGERS, "thumb_opposition")
#: One ``tighten_grip`` step on the Shadow hand: each flexion joint of an engaged digit closes
#: by this much (rad), the truth's ``TIGHTEN_STEP`` of 0.125 of a digit's range.
TIGHTEN_RAD = 0.2
#: The flexion joints of each digit, with the sign that closes them.
_DIGIT_JOINTS = {
    "thumb": (("THJ3", 1.0), ("THJ0", -1.0)),
    "index": (("FFJ2", 1.0), ("FFJ1", 1.0)),
    "middle": (("MFJ2", 1.0), ("MFJ1", 1.0)),
    "ring": (("RFJ2", 1.0), ("RFJ1", 1.0)),
    "little": (("LFJ2", 1.0), ("LFJ1", 1.0)),
}


class PostureDriver:
    """Hand state and joint targets (rad) of the 21 prosthesis actuators, driven by names.

    Parameters
    ----------
    ctrl_low, ctrl_high : ndarray of shape (21,)
        Control range of each actuator (rad), in :data:`ACTUATOR_NAMES` order.
    ramp_s : float
        Seconds over which a new posture is reached.
    table : PostureTable
        What each actuation does (the posture truth, with the user's overrides).
    """

    def __init__(self, ctrl_low: np.ndarray, ctrl_high: np.ndarray, ramp_s: float,
                 table: PostureTable) -> None:
        self.low = np.asarray(ctrl_low, dtype=np.float64)
        self.high = np.asarray(ctrl_high, dtype=np.float64)
        self.ramp_s = float(ramp_s)
        self.table = table
        self.index = {a: i for i, a in enumerate(ACTUATOR_NAMES)}
        self.reset(table.start())

    def reset(self, state: HandState) -> None:
        """Hold the targets of ``state`` (complete) with no actuation or ramp in force."""
        self.state = state
        self.targets = self.posture_vector(np.zeros(len(ACTUATOR_NAMES)), state.posture)
        self._from = self.targets.copy()
        self._to = self.targets.copy()
        self._t0 = 0.0
        self._dur = 0.0
        self.dirty = True
        #: The actuation last commanded (None after raw targets).
        self.actuation: str | None = None
        self._tighten_due = 0.0

    @property
    def grip(self) -> str | None:
        """The finger posture in force (None after ``release``)."""
        return self.state.grip_name

    @property
    def ramping(self) -> bool:
        """Whether a ramp is under way."""
        return self._dur > 0

    def posture_vector(self, base: np.ndarray, posture: HandPosture,
                       fields=None) -> np.ndarray:
        """``base`` with the joints of ``posture`` (only of ``fields`` when given) replaced."""
        if fields is not None:
            posture = HandPosture(**{f: getattr(posture, f) for f in fields})
        out = np.array(base, dtype=np.float64)
        for joint, value in shadow_targets(posture).items():
            out[self.index[joint]] = value
        return np.clip(out, self.low, self.high)

    def set_targets(self, goal: np.ndarray, now: float) -> None:
        """Raw targets (rad), applied at once; the named actuation is forgotten."""
        self.actuation = None
        self._ramp(goal, 0.0, now)

    def _ramp(self, goal: np.ndarray, duration_s: float, now: float) -> None:
        self._from = self.targets.copy()
        self._to = np.clip(goal, self.low, self.high)
        self._t0 = now
        self._dur = float(duration_s)
        self.dirty = True
        if duration_s <= 0:
            self.targets = self._to.copy()

    def advance(self, now: float) -> None:
        """Move the targets along the ramp to simulated time ``now`` (s)."""
        self.dirty = False
        if self._dur > 0:
            a = min(1.0, (now - self._t0) / self._dur)
            self.targets = self._from + a * (self._to - self._from)
            if a >= 1.0:
                self._dur = 0.0

    def goal(self) -> np.ndarray:
        """The targets being moved to (the ramp's end), or the current ones."""
        return self._to.copy() if self._dur > 0 else self.targets.copy()

    def command(self, name: str, now: float) -> None:
        """Drive the actuation ``name`` of the table.

        Repeating the name continues the motion under way; ``tighten_grip`` closes the grip a
        step on entry, then one step every ``2 * ramp_s`` while it is repeated.

        Raises
        ------
        UnknownLabelError
            For a name the table does not know.
        """
        new = name != self.actuation
        relative = self.table.relative(name)
        if relative == "hold":
            pass  # keep the commanded targets; a ramp under way completes
        elif relative == "tighten_grip":
            if new:
                self._tighten_due = now
            if now >= self._tighten_due and self.state.tightened < TIGHTEN_MAX_STEPS:
                self._tighten_due = now + 2 * self.ramp_s
                self._apply(self.table.step(self.state, name), _FLEXION_FIELDS, now)
        elif relative == "release":
            if new:
                self._apply(self.table.step(self.state, name), _FLEXION_FIELDS, now)
        elif new:
            entry = self.table[name]
            self._apply(self.table.step(self.state, name), tuple(entry.to_dict()), now)
        if new:
            self.actuation = name

    def _apply(self, state: HandState, fields, now: float) -> None:
        self.state = state
        goal = self.posture_vector(self.goal(), state.posture, fields)
        if state.tightened and state.grip is not None:
            # A tightened grip: the grip's own joints, each flexion joint of an engaged digit
            # closed by TIGHTEN_RAD per step (the same closure on every joint, as a position-
            # controlled hand closes on an object it already touches).
            grip = self.posture_vector(goal, state.grip, _FLEXION_FIELDS)
            for digit, joints in _DIGIT_JOINTS.items():
                flexion = getattr(state.grip, digit)
                if flexion is None or flexion < ENGAGED_MIN:
                    continue
                for joint, sign in joints:
                    k = self.index[joint]
                    goal[k] = grip[k] + sign * TIGHTEN_RAD * state.tightened
        self._ramp(np.clip(goal, self.low, self.high), self.ramp_s, now)
