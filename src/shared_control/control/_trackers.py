"""Trackers: how the controller follows the ADL and the current sub-task over a frame stream.

A tracker is a parameter object (scikit-learn style: its ``__init__`` only stores parameters,
so ``SharedController(subtask_tracker=FrameTracker(evidence_weight=0.8))`` and
``set_params(subtask_tracker__evidence_weight=0.8)`` both work). ``start(...)`` returns the
per-stream state of one ADL (a *run*), which the controller feeds and reads.

Sub-task trackers (every probability vector is ordered like ``profile.subtasks(adl)``):

- :class:`FrameTracker` (default): an HMM over the current sub-task, advanced once per
  classifier period; staying has probability ``exp(-period / duration)`` (the learned mean
  duration), moving on follows the DBN. The classifier is trained on windows labelled with the
  sub-task of their last frame, so its posterior is evidence about the current sub-task.
- :class:`SegmentTracker`: the paper's pipeline. The classifier recognises the segment that has
  just ended; a label change that persists for ``hysteresis`` classifications marks a segment
  end, at which the DBN predicts the next sub-task. With ``correction=True`` the segments are
  forward-filtered (docs/control.md), else the DBN is queried with the recognised label and
  the hard EMG indicator as in the paper.

The ADL trackers are in :mod:`shared_control.control._adl_trackers`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from numbers import Integral, Real

import numpy as np
from sklearn.base import BaseEstimator

from shared_control.control._filter import (
    LoopHazard,
    indicator_posterior,
    mixed_transition,
    scaled_likelihood,
)

__all__ = [
    "AdlView",
    "FrameTracker",
    "SegmentTracker",
    "Timing",
]


def _positive(value, name: str, high: float = 100.0) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not 0.0 < float(value) <= high:
        raise ValueError(f"{name} must be a number in (0, {high:g}], got {value!r}")
    return float(value)


def _fraction(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not 0.0 <= float(value) < 1.0:
        raise ValueError(f"{name} must be in [0, 1), got {value!r}")
    return float(value)


def _count(value, name: str, high: int = 1000) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or not 1 <= value <= high:
        raise ValueError(f"{name} must be an integer in [1, {high}], got {value!r}")
    return int(value)


# ------------------------------------------------------------------------------ the ADL model
@dataclass(eq=False)
class AdlView:
    """What the sub-task trackers need of one ADL's fitted layers (arrays in state order).

    Attributes
    ----------
    labels : tuple of str
        The ADL's sub-tasks.
    initial : (n,) float
        Distribution of the first sub-task.
    t0, t1 : (n, n) float
        The DBN's transitions given indicator 0 and 1.
    indicator_prior : (n,) float
        The DBN's ``P(indicator = 1 | sub-task)``.
    duration : (n,) float
        Mean sub-task duration in the training data, frames.
    class_prior : (n,) float
        Training class prior of the sub-task classifier.
    hazard : LoopHazard or None
        Count-dependent indicator prior of the ADL's loops.
    force : (n, n_force_states) float or None
        ``P(force state | sub-task)`` of the training frames (columns ordered like
        ``data.FORCE_STATES``), None when the layers do not provide it.
    duration_std : (n,) float or None
        Standard deviation of each sub-task's duration in the training data, frames.
    """

    labels: tuple[str, ...]
    initial: np.ndarray
    t0: np.ndarray
    t1: np.ndarray
    indicator_prior: np.ndarray
    duration: np.ndarray
    class_prior: np.ndarray
    hazard: LoopHazard | None
    force: np.ndarray | None = None
    duration_std: np.ndarray | None = None
    _hmm: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_layers(cls, layers, adl: str, labels) -> AdlView:
        """Read the view of ``adl`` from fitted layers (see ``control.Layers``)."""
        f = np.float64
        return cls(tuple(labels), np.asarray(layers.initial(adl), dtype=f),
                   np.asarray(layers.transition(adl, 0.0), dtype=f),
                   np.asarray(layers.transition(adl, 1.0), dtype=f),
                   np.asarray(layers.indicator_prior(adl), dtype=f),
                   np.asarray(layers.duration(adl), dtype=f),
                   np.asarray(layers.class_prior(adl), dtype=f),
                   layers.loop_hazard(adl), layers.force_likelihood(adl),
                   layers.duration_std(adl))

    def hmm(self, period_frames: int, floor: float) -> np.ndarray:
        """Transition of the current sub-task over one classifier period (cached).

        Stay with probability ``exp(-period / duration)`` (a geometric duration with the learned
        mean), otherwise move on as the DBN says (the average of its two indicator matrices,
        self-transitions removed: a repetition of the same sub-task has the same actuation),
        plus a uniform ``floor`` so a wrong belief can always recover.
        """
        key = (int(period_frames), float(floor))
        a = self._hmm.get(key)
        if a is None:
            a = self._hmm[key] = self.period_transition(0.5 * (self.t0 + self.t1),
                                                        period_frames, floor)
        return a

    def period_transition(self, move: np.ndarray, period_frames: int,
                          floor: float) -> np.ndarray:
        """The per-period HMM transition for a DBN transition ``move`` (see :meth:`hmm`)."""
        move = np.array(move, dtype=np.float64)
        np.fill_diagonal(move, 0.0)
        rows = move.sum(axis=1, keepdims=True)
        n = move.shape[0]
        move = np.where(rows > 0, move / np.where(rows > 0, rows, 1.0), 1.0 / n)
        stay = np.exp(-float(period_frames) / np.maximum(self.duration, 1.0))
        a = np.diag(stay) + (1.0 - stay)[:, None] * move
        return (1.0 - floor) * a + floor / n


@dataclass(frozen=True)
class Timing:
    """The controller's schedule, as the trackers need it (all in frames).

    Attributes
    ----------
    period : int
        Frames between two sub-task classifications.
    window : int
        Length of the controller's windows.
    subtask_window : int
        Length of the accelerometer window given to the sub-task classifier.
    adl_period : int
        Frames between two ADL recognitions on full windows.
    """

    period: int
    window: int
    subtask_window: int
    adl_period: int


# --------------------------------------------------------------------------- sub-task runs
class _Run:
    """Outputs shared by the sub-task runs (indices into ``view.labels``)."""

    needs_indicator = False
    needs_emg = False

    def __init__(self, view: AdlView) -> None:
        self.view = view
        self.started = False  # a classification has been folded in
        self.current: int | None = None  # the predicted current sub-task
        self.last: int | None = None  # the recognised previous sub-task
        self.last_conf = 0.0
        self.sub_conf = 0.0
        self.int_conf = 0.0
        self.history: list[int] = []  # estimates of the closed segments

    def assume_first(self) -> None:
        """Before any classification: the ADL is in its first sub-task (the DBN's initial)."""
        init = self.view.initial
        self.current = int(np.argmax(init))
        self.sub_conf = self.int_conf = float(init[self.current])


class FrameTracker(BaseEstimator):
    """Per-frame HMM over the current sub-task (see the module docstring).

    Parameters
    ----------
    evidence_weight : float
        Exponent of the classifier's scaled likelihood (1 = plain Bayes).
    floor : float
        Uniform floor mixed into the per-period transition, in [0, 1).
    force_weight : float
        Exponent of the force-state likelihood ``P(force state | sub-task)`` of the training
        frames, folded in at every tick (0: the force state is not evidence). Contact onsets
        and releases mark the boundaries of grasping and releasing sub-tasks.
    indicator_weight : float or None
        With a number, the EMG last-repetition indicator (likelihood ratio tempered by this
        exponent) and the loop hazard choose, per state, between the DBN's "loop again" and
        "loop ends" transitions; None: their average.
    durations : {"geometric", "gamma"}
        How long a sub-task lasts: ``"geometric"`` (the HMM's memoryless stay probability with
        the learned mean) or ``"gamma"`` (an explicit-duration model: a discretised gamma
        distribution with the learned mean and spread, so the tracker expects a boundary near
        the usual duration instead of at a constant rate).
    min_spread : float
        With ``"gamma"``: the smallest coefficient of variation of a duration (a sub-task seen
        with nearly constant durations in training is not held to them).
    emg_weight : float
        Exponent of the EMG sub-task model's scaled likelihood (``Layers.
        emg_subtask_likelihood``: which muscles work in the last frames), folded in at every
        tick beside the accelerometer's; 0: the EMG is not sub-task evidence.
    """

    def __init__(self, evidence_weight: float = 1.0, floor: float = 0.01,
                 force_weight: float = 1.0, indicator_weight: float | None = None,
                 durations: str = "gamma", min_spread: float = 0.3,
                 emg_weight: float = 0.35) -> None:
        self.evidence_weight = evidence_weight
        self.floor = floor
        self.force_weight = force_weight
        self.indicator_weight = indicator_weight
        self.durations = durations
        self.min_spread = min_spread
        self.emg_weight = emg_weight

    #: Which training windows the sub-task classifier needs: ending at every tick.
    windows = "current"

    def check(self) -> None:
        """Validate the parameters (ValueError naming the bad one)."""
        _positive(self.evidence_weight, "evidence_weight")
        _fraction(self.floor, "floor")
        for name in ("force_weight", "emg_weight"):
            w = getattr(self, name)
            if isinstance(w, bool) or not isinstance(w, Real) or not 0.0 <= float(w) <= 100.0:
                raise ValueError(f"{name} must be in [0, 100], got {w!r}")
        if self.indicator_weight is not None:
            _positive(self.indicator_weight, "indicator_weight")
        if self.durations not in ("geometric", "gamma"):
            raise ValueError(f"durations must be 'geometric' or 'gamma', got {self.durations!r}")
        _positive(self.min_spread, "min_spread", high=10.0)

    def start(self, view: AdlView, timing: Timing) -> _FrameRun:
        """The stream state of one ADL."""
        if self.durations == "gamma" and view.duration_std is not None:
            return _DurationRun(self, view, timing)
        return _FrameRun(self, view, timing)


class _FrameRun(_Run):
    def __init__(self, tracker: FrameTracker, view: AdlView, timing: Timing) -> None:
        super().__init__(view)
        self.weight = float(tracker.evidence_weight)
        self.floor = float(tracker.floor)
        self.trans = view.hmm(timing.period, self.floor)
        self.timing = timing
        self.force_weight = float(tracker.force_weight) if view.force is not None else 0.0
        self.emg_weight = float(tracker.emg_weight)
        self.needs_emg = self.emg_weight > 0.0
        self.indicator_weight = tracker.indicator_weight
        self.needs_indicator = tracker.indicator_weight is not None
        self.indicator: np.ndarray | None = None
        self.belief: np.ndarray | None = None

    def observe_indicator(self, n_pushed: int, states: np.ndarray) -> None:
        """The per-state EMG indicator of the window ending now (used at the next tick)."""
        self.indicator = np.asarray(states, dtype=np.float64)

    def _transition(self) -> np.ndarray:
        if self.indicator is None:
            return self.trans
        v = self.view
        pi = v.indicator_prior if v.hazard is None else v.hazard.prior(v.indicator_prior,
                                                                        self.history)
        q = indicator_posterior(self.indicator, pi, float(self.indicator_weight))
        return v.period_transition(mixed_transition(v.t0, v.t1, q), self.timing.period,
                                   self.floor)

    def _prior(self, n_pushed: int) -> np.ndarray:
        """Predict: the belief over the current sub-task before this tick's evidence."""
        if self.belief is None:
            return self._first(n_pushed)
        return self.belief @ self._transition()

    def _first(self, n_pushed: int) -> np.ndarray:
        prior = self.view.initial
        if n_pushed - self.timing.window >= self.timing.adl_period:
            # The ADL changed mid-stream: where the user is in its sequence is unknown.
            prior = 0.5 * prior + 0.5 / prior.size
        return prior

    def _evidence(self, post: np.ndarray, force: int | None,
                  emg: np.ndarray | None = None) -> np.ndarray:
        v = self.view
        lik = scaled_likelihood(post, v.class_prior, self.weight)
        if self.force_weight and force is not None:
            lik = lik * v.force[:, force] ** self.force_weight
        if self.emg_weight and emg is not None:
            lik = lik * emg ** self.emg_weight
        return lik

    def _update(self, lik: np.ndarray, prior: np.ndarray) -> np.ndarray:
        b = prior * lik
        s = b.sum()
        self.belief = b / s if s > 0 and np.isfinite(s) else prior
        return self.belief

    def tick(self, post: np.ndarray, n_pushed: int, force: int | None = None,
             emg: np.ndarray | None = None) -> None:
        """Predict with the HMM, update with the classifier posterior of the newest window
        (and the force state ``force``, an index into ``FORCE_STATES``, and the EMG sub-task
        likelihood ``emg``, when weighted)."""
        prior = self._prior(n_pushed)
        b = self._update(self._evidence(post, force, emg), prior)
        cur = int(np.argmax(b))
        if self.current is not None and cur != self.current and self.started:
            # The tracked sub-task changed: the one before is the recognised previous one.
            self.last = self.current
            self.last_conf = self.sub_conf
            self.history.append(self.last)
        self.started = True
        self.current = cur
        self.sub_conf = float(b[cur])
        self.int_conf = float(prior[cur])


class _DurationRun(_FrameRun):
    """The frame tracker with explicit durations: a belief over (sub-task, ticks spent in it)."""

    def __init__(self, tracker: FrameTracker, view: AdlView, timing: Timing) -> None:
        super().__init__(tracker, view, timing)
        from scipy.stats import gamma

        k = float(timing.period)
        mu = np.maximum(view.duration / k, 1.0)
        sd = np.maximum(view.duration_std / k, float(tracker.min_spread) * mu)
        n_ticks = int(min(400, np.ceil(np.max(mu + 4.0 * sd))))
        d = np.arange(n_ticks + 1, dtype=np.float64)
        cdf = gamma.cdf(d[None, :], (mu / sd)[:, None] ** 2, scale=(sd ** 2 / mu)[:, None])
        surv = np.clip(1.0 - cdf[:, :-1], 1e-12, None)  # P(duration >= d), d = 1..n_ticks
        # Hazard of ending after the d-th tick; the last column is an absorbing tail.
        self.hazard = np.clip((cdf[:, 1:] - cdf[:, :-1]) / surv, 0.0, 1.0)
        self.hazard[:, -1] = np.maximum(self.hazard[:, -1], 0.5)
        self.joint: np.ndarray | None = None  # (n, n_ticks)

    def _move(self) -> np.ndarray:
        v = self.view
        if self.indicator is None:
            m = 0.5 * (v.t0 + v.t1)
        else:
            pi = v.indicator_prior if v.hazard is None else v.hazard.prior(v.indicator_prior,
                                                                            self.history)
            q = indicator_posterior(self.indicator, pi, float(self.indicator_weight))
            m = mixed_transition(v.t0, v.t1, q)
        # Segments of the same sub-task follow each other in loops: keep the diagonal.
        return m / np.where(m.sum(axis=1, keepdims=True) > 0, m.sum(axis=1, keepdims=True), 1.0)

    def _prior(self, n_pushed: int) -> np.ndarray:
        n, n_ticks = self.hazard.shape
        if self.joint is None:
            j = np.zeros((n, n_ticks))
            # The stream has been in its first sub-task since it started, as far as it knows.
            j[:, max(1, min(n_pushed // self.timing.period, n_ticks)) - 1] = self._first(n_pushed)
        else:
            stay = self.joint * (1.0 - self.hazard)
            leave = (self.joint * self.hazard).sum(axis=1)
            j = np.zeros_like(self.joint)
            j[:, 1:] = stay[:, :-1]
            j[:, -1] += stay[:, -1]
            j[:, 0] += leave @ self._move()
            j = (1.0 - self.floor) * j
            j[:, 0] += self.floor / n
        self.joint = j
        return j.sum(axis=1)

    def _update(self, lik: np.ndarray, prior: np.ndarray) -> np.ndarray:
        j = self.joint * lik[:, None]
        s = j.sum()
        if s > 0 and np.isfinite(s):
            self.joint = j / s
        self.belief = self.joint.sum(axis=1)
        return self.belief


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

    def check(self) -> None:
        """Validate the parameters (ValueError naming the bad one)."""
        _count(self.hysteresis, "hysteresis")
        if not isinstance(self.correction, bool | np.bool_):
            raise ValueError(f"correction must be a bool, got {self.correction!r}")
        _positive(self.evidence_weight, "evidence_weight")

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
