"""Joint targets of the prosthesis: named actuations turned into ramps of position targets.

:class:`PostureDriver` keeps the 21 actuator targets of the simulated hand and moves them the way
a prosthesis motor controller would: a new posture is reached by linear interpolation over
``ramp_s`` seconds of simulated time, and the relative actuations (``hold``, ``tighten_grip``,
``release``) act on the grip in force. The environment asks it for the targets at every physics
step (:meth:`PostureDriver.advance`) and writes them to ``data.ctrl``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from shared_control.sim._postures import (
    ACTUATOR_NAMES,
    GRIP_FLEXION,
    POSTURES,
    TIGHTEN_MAX_STEPS,
    TIGHTEN_STEP_RAD,
    WRIST_ACTUATORS,
)

__all__ = ["PostureDriver"]


class PostureDriver:
    """Targets (rad) of the 21 prosthesis actuators, driven by actuation names.

    Parameters
    ----------
    ctrl_low, ctrl_high : ndarray of shape (21,)
        Control range of each actuator (rad), in :data:`ACTUATOR_NAMES` order.
    ramp_s : float
        Seconds over which a new posture is reached.
    """

    def __init__(self, ctrl_low: np.ndarray, ctrl_high: np.ndarray, ramp_s: float) -> None:
        self.low = np.asarray(ctrl_low, dtype=np.float64)
        self.high = np.asarray(ctrl_high, dtype=np.float64)
        self.ramp_s = float(ramp_s)
        self.index = {a: i for i, a in enumerate(ACTUATOR_NAMES)}
        self._flex_idx = np.array([self.index[a] for a in GRIP_FLEXION])
        self._flex_sign = np.array(list(GRIP_FLEXION.values()))
        self.reset(np.zeros(len(ACTUATOR_NAMES)))

    def reset(self, targets: np.ndarray) -> None:
        """Hold ``targets`` (rad) with no actuation, grip or ramp in force."""
        self.targets = np.clip(np.asarray(targets, dtype=np.float64), self.low, self.high)
        self._from = self.targets.copy()
        self._to = self.targets.copy()
        self._t0 = 0.0
        self._dur = 0.0
        self.dirty = True
        #: The actuation last commanded (None after raw targets).
        self.actuation: str | None = None
        #: The finger posture in force (None after ``release``).
        self.grip: str | None = None
        self._grip_targets: np.ndarray | None = None
        self._tighten = 0
        self._tighten_due = 0.0

    @property
    def ramping(self) -> bool:
        """Whether a ramp is under way."""
        return self._dur > 0

    def posture_vector(self, base: np.ndarray, posture: Mapping[str, float]) -> np.ndarray:
        """``base`` with the joints of ``posture`` replaced, clipped to the control range."""
        out = np.array(base, dtype=np.float64)
        for joint, value in posture.items():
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
        """Drive the actuation ``name`` (a key of :data:`POSTURES` or a relative actuation).

        Repeating the name continues the motion under way; ``tighten_grip`` closes the grip a
        step on entry, then one step every ``2 * ramp_s`` while it is repeated.
        """
        new = name != self.actuation
        if name == "hold":
            pass  # keep the commanded targets; a ramp under way completes
        elif name == "tighten_grip":
            if new:
                self._tighten_due = now
            if now >= self._tighten_due and self._tighten < TIGHTEN_MAX_STEPS:
                self._tighten_due = now + 2 * self.ramp_s
                base = self._grip_targets if self._grip_targets is not None else self.goal()
                self._tighten += 1
                goal = self.goal()
                goal[self._flex_idx] = (base[self._flex_idx]
                                        + self._flex_sign * TIGHTEN_STEP_RAD * self._tighten)
                self._ramp(goal, self.ramp_s, now)
        elif name == "release":
            if new:
                goal = self.goal()
                open_t = self.posture_vector(goal, POSTURES["open_hand"])
                goal[self._flex_idx] = open_t[self._flex_idx]
                self._grip_targets = None
                self.grip = None
                self._tighten = 0
                self._ramp(goal, self.ramp_s, now)
        elif new:
            posture = POSTURES[name]
            goal = self.posture_vector(self.goal(), posture)
            if any(j not in WRIST_ACTUATORS for j in posture):
                # A finger posture: the grip that tighten_grip / release refer to.
                self._grip_targets = goal.copy()
                if name == self.grip and self._tighten:
                    # Re-commanding the grip in force keeps the closure tighten_grip added.
                    goal[self._flex_idx] += self._flex_sign * TIGHTEN_STEP_RAD * self._tighten
                else:
                    self._tighten = 0
                self.grip = name
            self._ramp(goal, self.ramp_s, now)
        if new:
            self.actuation = name
