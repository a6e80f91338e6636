"""The paper's sub-task pipeline as a tracker: segment ends from label changes, the DBN at each
end (see :mod:`shared_control.control._trackers` for the frame tracker and the shared runs)."""

from __future__ import annotations

from collections import deque

import numpy as np
from sklearn.base import BaseEstimator

from shared_control._numbers import check_number
from shared_control.control._filter import (
    indicator_posterior,
    mixed_transition,
    scaled_likelihood,
)
from shared_control.control._trackers import AdlView, Timing, _Run

__all__ = ["SegmentTracker"]


class SegmentTracker(BaseEstimator):
    """Segment ends from label changes, the DBN at each end (the paper's pipeline).

    Parameters
    ----------
    hysteresis : int
        Consecutive classifications a new label needs before it counts as a segment end
        (1 = at once).
    correction : bool
        Forward-filter the segments (the classifier posterior as a scaled likelihood, the DBN
        as the prior, the EMG indicator as soft per-state evidence with the loop hazard as its
        prior); False: the DBN queried with the recognised label and the hard indicator.
    evidence_weight : float
        Exponent of the classifier likelihood in the filter (with ``correction``).
    """

    def __init__(self, hysteresis: int = 2, correction: bool = True,
                 evidence_weight: float = 0.5) -> None:
        self.hysteresis = hysteresis
        self.correction = correction
        self.evidence_weight = evidence_weight

    #: Which training windows the sub-task classifier needs: ending at each segment end.
    windows = "segments"

    def training(self) -> dict:
        """The ``fit_layers`` arguments of the sub-task classifier this tracker reads."""
        return {"subtask_windows": self.windows, "subtask_onset_frames": 0}

    def terms(self) -> frozenset[str]:
        """The evidence sources this tracker weighs: the EMG indicator only (always fitted)."""
        return frozenset()

    def check(self) -> None:
        """Validate the parameters (ValueError naming the bad one)."""
        check_number(self.hysteresis, "hysteresis", low=1, high=1000, integer=True)
        if not isinstance(self.correction, bool | np.bool_):
            raise ValueError(f"correction must be a bool, got {self.correction!r}")
        check_number(self.evidence_weight, "evidence_weight", low=0.0, high=100.0,
                     low_open=True)

    def start(self, view: AdlView, timing: Timing) -> _SegmentRun:
        """The stream state of one ADL."""
        return _SegmentRun(self, view, timing)


class _SegmentRun(_Run):
    needs_indicator = True

    def __init__(self, tracker: SegmentTracker, view: AdlView, timing: Timing) -> None:
        super().__init__(view)
        self.hysteresis = int(tracker.hysteresis)
        self.correction = bool(tracker.correction)
        self.weight = float(tracker.evidence_weight)
        k = timing.period
        # Frames between a segment's start and its detection: the label flips once the newest
        # half of the classifier window is the new segment, on average half a period after
        # that, plus the hysteresis ticks.
        self.lag = timing.subtask_window // 2 + k // 2 + (self.hysteresis - 1) * k
        # Per-state EMG indicator evidence of recent ticks: (pushed frame, (n,) vector).
        self.indicators: deque[tuple[int, np.ndarray]] = deque(
            maxlen=2 + (self.lag + timing.window) // k)
        self.stable: int | None = None  # raw label of the observed segment
        self.post_sum: np.ndarray | None = None
        self.n_post = 0
        self.prior: np.ndarray | None = None
        self.seg_end = 0  # expected end of the observed segment, in pushed frames
        self.cand: int | None = None  # a new label waiting for its hysteresis
        self.cand_count = 0
        self.cand_post: list[np.ndarray] = []

    def observe_indicator(self, n_pushed: int, states: np.ndarray) -> None:
        """Record the per-state EMG indicator evidence of the window ending now."""
        self.indicators.append((n_pushed, np.asarray(states, dtype=np.float64)))

    def _indicator_at(self, frame: int) -> np.ndarray | None:
        """Indicator evidence of the tick nearest to ``frame`` (the estimated segment end)."""
        if not self.indicators:
            return None
        return min(self.indicators, key=lambda e: abs(e[0] - frame))[1]

    def tick(self, post: np.ndarray, n_pushed: int, force: int | None = None) -> None:
        """Fold in one classification of the window ending at ``n_pushed`` (``force`` is not
        used by this tracker)."""
        label = int(np.argmax(post))
        if label == self.stable:
            self.post_sum += post
            self.n_post += 1
            self.cand, self.cand_count, self.cand_post = None, 0, []
        else:
            if label == self.cand:
                self.cand_count += 1
            else:
                self.cand, self.cand_count, self.cand_post = label, 1, []
            self.cand_post.append(post)
            if self.cand_count >= self.hysteresis:
                # A segment end: the new label has been seen long enough.
                if self.stable is None:
                    self.prior = self.view.initial
                else:
                    self._close(n_pushed - self.lag)
                self._open(self.cand, n_pushed - self.lag, np.sum(self.cand_post, axis=0),
                           len(self.cand_post))
                self.cand, self.cand_count, self.cand_post = None, 0, []
        if self.stable is not None:
            self.started = True
            self._outputs(n_pushed)

    def _open(self, label: int, start: int, post_sum: np.ndarray, n: int) -> None:
        self.stable = label
        self.post_sum = np.array(post_sum, dtype=np.float64)
        self.n_post = n
        self.seg_end = start + max(1, round(float(self.view.duration[label])))

    def _estimate(self) -> np.ndarray:
        """Belief over the observed segment's sub-task (one-hot raw label without correction)."""
        if not self.correction:
            b = np.zeros(len(self.view.labels))
            b[self.stable] = 1.0
            return b
        b = self.prior * scaled_likelihood(self.post_sum / self.n_post, self.view.class_prior,
                                           self.weight)
        return b / b.sum()

    def _next_prior(self, belief: np.ndarray, end: int) -> np.ndarray:
        """Distribution of the segment after the observed one, which ends at frame ``end``."""
        v = self.view
        ev = self._indicator_at(end)
        if ev is None:
            ev = np.zeros(v.t0.shape[0])
        if self.correction:
            pi = v.indicator_prior if v.hazard is None else v.hazard.prior(v.indicator_prior,
                                                                            self.history)
            p = belief @ mixed_transition(v.t0, v.t1, indicator_posterior(ev, pi))
        else:
            # The paper's DBN query: the hard indicator of the recognised sub-task.
            p = belief @ (v.t1 if ev[self.stable] >= 0.5 else v.t0)
        return p / p.sum()

    def _conf_of(self, belief: np.ndarray, i: int) -> float:
        if self.correction:
            return float(belief[i])
        return float(self.post_sum[i] / self.n_post)

    def _close(self, end: int) -> None:
        """The observed segment ended at ``end``: fix its estimate, move the prior on."""
        belief = self._estimate()
        self.last = int(np.argmax(belief))
        self.last_conf = self._conf_of(belief, self.last)
        self.prior = self._next_prior(belief, end)
        self.history.append(self.last)

    def _outputs(self, n_pushed: int) -> None:
        belief = self._estimate()
        if n_pushed < self.seg_end:
            # Layer 1 still sees the segment: the current sub-task is the observed one.
            cur = int(np.argmax(belief))
            self.current = cur
            self.sub_conf = (self._conf_of(belief, cur) if self.last is None
                             else self.last_conf)
            self.int_conf = float(self.prior[cur])
            return
        # Past the segment's expected duration: layer 2 anticipates the next sub-task.
        nxt = self._next_prior(belief, self.seg_end)
        obs = int(np.argmax(belief))
        ahead = int(np.argmax(nxt))
        if ahead == self.stable:
            # The DBN expects the same sub-task again (a loop on itself): the classifier cannot
            # see that boundary, so the duration splits the segment.
            self._close(self.seg_end)
            self._open(self.stable, self.seg_end, self.post_sum / self.n_post, 1)
            self._outputs(n_pushed)
            return
        self.last = obs
        self.last_conf = self._conf_of(belief, obs)
        self.sub_conf = self.last_conf
        self.current = ahead
        self.int_conf = float(nxt[ahead])
