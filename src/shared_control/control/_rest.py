"""Rest between activities: the hand sent to the profile's resting actuation, the windows
started afresh for the next activity.

A user does not perform activities back to back: between them the arm rests and the muscles
are nearly silent. The EMG level of a frame (the mean MAV over the channels) then falls well
below anything of the training activities. :class:`RestWatch` compares the mean level of the
last ``enter_frames`` frames with ``level_ratio`` times the user's low training level (the 1st
percentile of the same mean over every training frame, ``SensorRanges.emg_rest_level``):

- below it, with nothing in the hand (force state ``no_contact`` throughout), the session is
  **at rest**: the windows and trackers restart (what they held belonged to the activity that
  ended), frames are not pushed, and the decision is the profile's ``rest_actuation`` (not a
  safe decision: nothing is wrong);
- the mean of the last ``exit_frames`` frames back at or above it ends the rest: the next
  activity starts from empty windows, as a trial does from a reset (the warm-up sends the
  start actuation).

A controller loaded from a file fitted before rest detection has no rest level and never
rests.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from sklearn.base import BaseEstimator

from shared_control._numbers import check_number

__all__ = ["REST_QUANTILE", "RestWatch", "rest_level"]

#: Percentile of the training frames' level that the threshold scales (1st percentile).
REST_QUANTILE = 1.0
#: Frames of the mean level the fitted rest level is taken on (0.5 s).
_LEVEL_FRAMES = 10


def rest_level(trials) -> float:
    """The :data:`REST_QUANTILE` percentile of the ``_LEVEL_FRAMES``-frame mean EMG level over
    the frames of ``trials`` (``emg`` arrays, MAV), mV."""
    levels = []
    for t in trials:
        x = np.asarray(t.emg, dtype=np.float64).mean(axis=1)
        if len(x) >= _LEVEL_FRAMES:
            c = np.cumsum(np.r_[0.0, x])
            levels.append((c[_LEVEL_FRAMES:] - c[:-_LEVEL_FRAMES]) / _LEVEL_FRAMES)
    if not levels:
        return float("nan")
    return float(np.percentile(np.concatenate(levels), REST_QUANTILE))


class RestWatch(BaseEstimator):
    """When the user rests between activities (see the module docstring).

    Parameters
    ----------
    level_ratio : float
        The rest threshold as a share of the user's low training level, in [0, 1]; 0 never
        rests (every frame is part of an activity, as in the paper).
    enter_frames : int
        Frames whose mean level must be below the threshold (with no contact) to rest.
    exit_frames : int
        Frames whose mean level at or above the threshold end the rest.
    """

    def __init__(self, level_ratio: float = 0.8, enter_frames: int = 10,
                 exit_frames: int = 2) -> None:
        self.level_ratio = level_ratio
        self.enter_frames = enter_frames
        self.exit_frames = exit_frames

    def check(self) -> None:
        """Validate the parameters (ValueError naming the bad one)."""
        check_number(self.level_ratio, "level_ratio", low=0.0, high=1.0)
        check_number(self.enter_frames, "enter_frames", low=1, high=10_000, integer=True)
        check_number(self.exit_frames, "exit_frames", low=1, high=10_000, integer=True)

    def start(self, level: float | None) -> _RestRun | None:
        """The watch of one stream, for the fitted rest ``level`` (None or nan: no rest)."""
        if (level is None or not np.isfinite(level) or level <= 0
                or float(self.level_ratio) == 0.0):
            return None
        return _RestRun(float(level) * float(self.level_ratio), int(self.enter_frames),
                        int(self.exit_frames))


class _RestRun:
    """One stream's rest state."""

    def __init__(self, threshold: float, enter: int, exit_: int) -> None:
        self.threshold = threshold
        self._enter, self._exit = enter, exit_
        self._levels: deque[float] = deque(maxlen=max(enter, exit_))
        self._contact = 0  # frames since the last contact
        self.resting = False

    def reset(self) -> None:
        self._levels.clear()
        self._contact = 0
        self.resting = False

    def update(self, emg: np.ndarray | None, contact: bool) -> bool:
        """Fold in one frame (its checked EMG, None when bad; whether the hand touches
        anything); True on the frame the rest begins."""
        if emg is None:
            return False  # a bad frame neither starts nor ends a rest
        self._levels.append(float(emg.mean()))
        self._contact = 0 if contact else self._contact + 1
        lv = self._levels
        if self.resting:
            recent = list(lv)[-self._exit:]
            if len(recent) == self._exit and sum(recent) / self._exit >= self.threshold:
                self.resting = False
                # a new rest needs enter_frames quiet frames of its own
                self._levels.clear()
            return False
        if (self._contact >= self._enter and len(lv) >= self._enter
                and sum(list(lv)[-self._enter:]) / self._enter < self.threshold):
            self.resting = True
            return True
        return False
