"""ADL trackers: how the controller smooths the ADL over recognitions.

:class:`ADLFilter` (default) is a sticky forward filter over ADLs fed by the EMG recognizer and,
when weighted, the accelerometer ADL classifier; :class:`ADLHysteresis` switches after ``n``
consecutive recognitions of a new ADL (the paper's). Like the sub-task trackers they are
parameter objects; ``start`` gives the per-stream state.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator

from shared_control._numbers import check_number

__all__ = ["CHANGE_CONFIDENCE", "ADLFilter", "ADLHysteresis"]

#: Probability of another ADL on the change watch's recent frames that restarts the EMG window
#: (0.9 and 0.99 restarted on the recent window's mistakes, 0.9999 was later;
#: docs/tuning-log.md).
CHANGE_CONFIDENCE = 0.999


class ADLFilter(BaseEstimator):
    """A sticky forward filter over ADLs.

    The ADL changes rarely (``switch_prob`` per recognition), so one odd window does not flip
    the ADL and reset the sub-task tracking.

    Parameters
    ----------
    switch_prob : float
        Prior probability that the ADL changes between two recognitions, in [0, 1).
    acc_weight : float
        Exponent of the accelerometer ADL classifier's posterior fused with the EMG one
        (0: EMG only); used when the layers provide that classifier and a full window.
    change_frames : int or None
        Change watch, for a user who goes on to the next ADL without a reset: between the
        recognitions the controller also recognises the ADL of the last ``change_frames``
        EMG frames alone; when that gives another ADL than the tracked one a probability of
        at least :data:`CHANGE_CONFIDENCE`, it restarts its EMG window, so the new frames are
        recognised on their own, on partial windows as after a reset, instead of after they
        fill the whole window. None: no watch. The default (30 frames, 0.999) was chosen on
        the tuning subjects of the twin streamed as sessions of six ADLs without a reset;
        lower confidences restart on the recent window's mistakes (docs/tuning-log.md).
    held_switch_prob : float or None
        ``switch_prob`` while the hand holds an object (a grip confirmed for
        ``HOLD_CONFIRM_FRAMES``): an ADL of the profile begins with a reach of the empty hand
        and ends with a release, so a recognizer that sees another ADL then is more likely
        wrong than the user has moved on. While holding, the change watch does not restart
        the window either. None: ``switch_prob`` always. 1e-5 was chosen on the tuning
        subjects of the twin (docs/tuning-log.md).
    """

    def __init__(self, switch_prob: float = 0.02,
                 acc_weight: float = 1.0, change_frames: int | None = 30,
                 held_switch_prob: float | None = 1e-5) -> None:
        self.switch_prob = switch_prob
        self.acc_weight = acc_weight
        self.change_frames = change_frames
        self.held_switch_prob = held_switch_prob

    def check(self, window_frames: int | None = None) -> None:
        """Validate the parameters (ValueError naming the bad one); the change watch must fit
        in the controller's ``window_frames``."""
        check_number(self.switch_prob, "switch_prob", low=0.0, high=1.0, high_open=True)
        check_number(self.acc_weight, "acc_weight", low=0.0, high=100.0)
        if self.change_frames is not None:
            check_number(self.change_frames, "change_frames", low=1, high=1000, integer=True)
            if window_frames is not None and self.change_frames > window_frames:
                raise ValueError(f"adl_tracker.change_frames ({self.change_frames}) must not "
                                 f"exceed window_frames ({window_frames})")
        if self.held_switch_prob is not None:
            check_number(self.held_switch_prob, "held_switch_prob", low=0.0, high=1.0,
                         high_open=True)

    def terms(self) -> frozenset[str]:
        """The evidence sources this tracker weighs: ``"acc"`` (the accelerometer ADL
        classifier, fitted and saved only then) when ``acc_weight`` > 0."""
        return frozenset({"acc"}) if float(self.acc_weight) > 0.0 else frozenset()

    def start(self, n_adls: int) -> _ADLFilterRun:
        """A fresh stream state over ``n_adls`` ADLs."""
        held = None if self.held_switch_prob is None else float(self.held_switch_prob)
        watch = None if self.change_frames is None else (int(self.change_frames),
                                                         CHANGE_CONFIDENCE)
        return _ADLFilterRun(float(self.switch_prob), float(self.acc_weight), n_adls, held,
                             watch)


class _ADLFilterRun:
    def __init__(self, switch: float, acc_weight: float, n: int,
                 held_switch: float | None = None,
                 watch: tuple[int, float] | None = None) -> None:
        self.switch, self.acc_weight = switch, acc_weight
        self.hold_rule = held_switch is not None
        self.held_switch = switch if held_switch is None else held_switch
        self.watch = watch
        self.belief = np.full(n, 1.0 / n)
        self.adl: int | None = None

    def change_seen(self, emg_stream, holding: bool) -> bool:
        """The change watch: whether the last ``change_frames`` EMG frames alone give another
        ADL than the tracked one with at least :data:`CHANGE_CONFIDENCE` (never while the
        hand holds an object under the hold rule). True: restart the EMG window."""
        if self.watch is None or (self.hold_rule and holding):
            return False
        frames, confidence = self.watch
        p = emg_stream.recent_adl_proba(frames)
        j = int(np.argmax(p))
        return j != self.adl and p[j] >= confidence

    def update(self, proba: np.ndarray, acc_proba: np.ndarray | None = None,
               holding: bool = False) -> tuple[int, float]:
        """Fold in one recognition (and the accelerometer's ADL posterior, when weighted);
        ``holding``: the hand holds an object now. Return the tracked ADL index and its
        probability."""
        n = proba.size
        lik = np.clip(proba, 1e-6, None)
        if self.acc_weight and acc_proba is not None:
            lik = lik * np.clip(acc_proba, 1e-6, None) ** self.acc_weight
        switch = self.held_switch if holding and self.adl is not None else self.switch
        b = ((1.0 - switch) * self.belief + switch / n) * lik
        self.belief = b = b / b.sum()
        self.adl = int(np.argmax(b))
        return self.adl, float(b[self.adl])


class ADLHysteresis(BaseEstimator):
    """Switch to a new ADL after ``n`` consecutive recognitions of it.

    Parameters
    ----------
    n : int
        Recognitions a new ADL needs (1 = follow the recognizer).
    """

    def __init__(self, n: int = 2) -> None:
        self.n = n

    def check(self, window_frames: int | None = None) -> None:
        """Validate the parameters (ValueError naming the bad one)."""
        check_number(self.n, "n", low=1, high=1000, integer=True)

    def terms(self) -> frozenset[str]:
        """The evidence sources this tracker weighs: the EMG recognizer alone."""
        return frozenset()

    def start(self, n_adls: int) -> _ADLHysteresisRun:
        """A fresh stream state (``n_adls`` is not needed)."""
        return _ADLHysteresisRun(int(self.n))


class _ADLHysteresisRun:
    def __init__(self, n: int) -> None:
        self.n = n
        self.adl: int | None = None
        self.cand: int | None = None
        self.count = 0

    def change_seen(self, emg_stream, holding: bool) -> bool:
        """No change watch: the ADL follows the recognitions alone."""
        return False

    def update(self, proba: np.ndarray, acc_proba: np.ndarray | None = None,
               holding: bool = False) -> tuple[int, float]:
        """Fold in one recognition (``acc_proba`` and ``holding`` are not used); return the
        tracked ADL index and its probability."""
        i = int(np.argmax(proba))
        if self.adl is None or i == self.adl:
            self.adl, self.cand, self.count = i, None, 0
        else:
            if i == self.cand:
                self.count += 1
            else:
                self.cand, self.count = i, 1
            if self.count >= self.n:
                self.adl, self.cand, self.count = i, None, 0
        return self.adl, float(proba[self.adl])
