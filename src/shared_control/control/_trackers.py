"""Trackers: how the controller follows the ADL and the current sub-task over a frame stream.

A tracker is a parameter object (scikit-learn style: its ``__init__`` only stores parameters,
so ``SharedController(subtask_tracker=FrameTracker(emg_weight=0.5))`` and
``set_params(subtask_tracker__emg_weight=0.5)`` both work). ``start(...)`` returns the
per-stream state of one ADL (a *run*), which the controller feeds and reads.

Sub-task trackers (every probability vector is ordered like ``profile.subtasks(adl)``):

- :class:`FrameTracker` (default): an explicit-duration HMM over the current sub-task,
  advanced once per classifier period; a sub-task lasts a gamma distribution of the learned
  mean and spread, moving on follows the DBN. The classifier is trained on windows labelled with the
  sub-task of their last frame, so its posterior is evidence about the current sub-task.
- :class:`SegmentTracker`: the paper's pipeline. The classifier recognises the segment that has
  just ended; a label change that persists for ``hysteresis`` classifications marks a segment
  end, at which the DBN predicts the next sub-task. With ``correction=True`` the segments are
  forward-filtered (docs/control.md), else the DBN is queried with the recognised label and
  the hard EMG indicator as in the paper.

The ADL trackers are in :mod:`shared_control.control._adl_trackers`, the segment tracker in
:mod:`shared_control.control._segment_tracker`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import gamma
from sklearn.base import BaseEstimator

from shared_control._numbers import check_number
from shared_control.control._filter import PROB_FLOOR, LoopHazard
from shared_control.control._letgo import letgo_predecessors, own_grip_force

__all__ = [
    "FLOOR",
    "MIN_SPREAD",
    "AdlView",
    "FrameTracker",
    "Timing",
]

#: Uniform floor mixed into the sub-task tracker's per-period transition (0.0001 to 0.03 were
#: no better on the twin's tuning subjects; docs/tuning-log.md).
FLOOR = 0.01

#: Smallest coefficient of variation of a sub-task duration in the tracker (0.15 won the
#: replay but dropped a held-out object in the closed loop; docs/tuning-log.md).
MIN_SPREAD = 0.3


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
    held : (n, 2) float or None
        ``P(hold so far | sub-task)`` of the training frames (column 0: no hold confirmed yet
        in the trial, column 1: one was), None when the layers do not provide it.
    recent_prior : (n,) float or None
        Training class prior of the recent-motion classifier, None without one.
    letgo : (n,) bool or None
        The let-go sub-tasks (:func:`letgo_subtasks`), None when the view was read without
        the profile's opening actuations.
    letgo_after : (n,) int or None
        For each let-go sub-task the held sub-task it follows (-1 for the others;
        ``letgo_predecessors``), None with ``letgo``.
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
    held: np.ndarray | None = None
    recent_prior: np.ndarray | None = None
    letgo: np.ndarray | None = None
    letgo_after: np.ndarray | None = None
    _hmm: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_layers(cls, layers, adl: str, labels, profile=None, opening=None) -> AdlView:
        """Read the view of ``adl`` from fitted layers (see ``control.Layers``); with the
        ``profile`` and its ``opening`` actuations, the let-go sub-tasks too."""
        f = np.float64
        v = cls(tuple(labels), np.asarray(layers.initial(adl), dtype=f),
                np.asarray(layers.transition(adl, 0.0), dtype=f),
                np.asarray(layers.transition(adl, 1.0), dtype=f),
                np.asarray(layers.indicator_prior(adl), dtype=f),
                np.asarray(layers.duration(adl), dtype=f),
                np.asarray(layers.class_prior(adl), dtype=f),
                layers.loop_hazard(adl), layers.force_likelihood(adl),
                layers.duration_std(adl), layers.held_likelihood(adl),
                layers.recent_class_prior(adl))
        if profile is not None and opening is not None and v.force is not None:
            opens = [profile.actuation(adl, lab, "gripping") in opening for lab in v.labels]
            v.letgo_after = letgo_predecessors(opens, v.t0, v.t1, v.force)
            v.letgo = v.letgo_after >= 0
        return v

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
    needs_recent = False

    def __init__(self, view: AdlView) -> None:
        self.view = view
        self.started = False  # a classification has been folded in
        self.current: int | None = None  # the predicted current sub-task
        self.last: int | None = None  # the recognised previous sub-task
        self.last_conf = 0.0
        self.sub_conf = 0.0
        self.int_conf = 0.0
        self.history: list[int] = []  # estimates of the closed segments
        self.held: bool | None = None  # a hold confirmed in this ADL yet (None: unknown)

    def skip(self, n_pushed: int) -> None:
        """A classifier period passed without a classification (the default: nothing)."""

    def observe_hold(self, held: bool | None) -> None:
        """Whether the hand has held an object since this ADL began: False (not yet, known
        because the stream started with it), True (a hold was confirmed), None (unknown)."""
        self.held = held

    def assume_first(self) -> None:
        """Before any classification: the ADL is in its first sub-task (the DBN's initial)."""
        init = self.view.initial
        self.current = int(np.argmax(init))
        self.sub_conf = self.int_conf = float(init[self.current])


class FrameTracker(BaseEstimator):
    """Per-frame HMM over the current sub-task (see the module docstring).

    The belief is over (sub-task, ticks spent in it): each sub-task lasts a discretised gamma
    distribution with the learned mean and spread (so the tracker expects a boundary near the
    usual duration, not at a constant rate); moving on follows the DBN (the average of its two
    indicator matrices). Each classification is folded in with the evidence terms below, each
    a likelihood raised to its weight (0: the term is not used).

    Parameters
    ----------
    force_weight : float
        Weight of the force-state likelihood ``P(force state | sub-task)`` of the training
        frames: contact onsets and releases mark the boundaries of grasping and releasing
        sub-tasks.
    emg_weight : float
        Weight of the EMG sub-task model's scaled likelihood (``Layers.
        emg_subtask_likelihood``: which muscles work in the last frames), beside the
        accelerometer's.
    held_weight : float
        Weight of ``P(hold so far | sub-task)`` (``Layers.held_likelihood``), while the
        controller knows whether the hand has held an object since the ADL began: a release or
        a carry cannot come before the first grasp, a reach for the object not after it.
    recent_weight : float
        Weight of the recent-motion classifier's scaled likelihood (``Layers.
        recent_subtask_stream``: the current sub-task from the last ``recent_window_frames``
        of the accelerometer, which the 5 s window dilutes).
    own_grip : float in [0, 1]
        How far a held force state stops counting against a let-go sub-task
        (:func:`letgo_subtasks`): there its ``P(held state | sub-task)`` becomes
        ``P ** (1 - own_grip) * P_max ** own_grip``, ``P_max`` the largest of the other
        sub-tasks (never lower than ``P``), once the tracker has reached the held sub-task
        the let-go one follows (before it, a grip is not the one being let go). The training
        frames come from a hand that let go by itself as the release began, so they make a
        grip strong evidence against the release; a prosthesis grips until the controller
        opens it. 0: the training likelihood as is; 1: a grip says nothing there.
    onset_frames : int
        Onset windows of the sub-task classifier this tracker reads: it also learns from
        the windows ending at each of the first this many frames of every sub-task,
        labelled with the new sub-task, so it knows a sub-task just after its start (0:
        none; 3 cut the transition latency on the twin, docs/tuning-log.md).

    Notes
    -----
    Two constants of the model were measured and are not settings: the uniform
    :data:`FLOOR` mixed into every transition (a wrong belief can always recover) and the
    smallest coefficient of variation of a duration, :data:`MIN_SPREAD` (a sub-task seen
    with nearly constant durations in training is not held to them). Layers without learned
    duration spreads (``Layers.duration_std`` None) get the memoryless stay probability
    ``exp(-period / duration)`` instead of the gamma durations.
    """

    def __init__(self, force_weight: float = 0.5, emg_weight: float = 0.35,
                 held_weight: float = 1.0, recent_weight: float = 0.7,
                 own_grip: float = 0.5, onset_frames: int = 3) -> None:
        self.force_weight = force_weight
        self.emg_weight = emg_weight
        self.held_weight = held_weight
        self.recent_weight = recent_weight
        self.own_grip = own_grip
        self.onset_frames = onset_frames

    #: Which training windows the sub-task classifier needs: ending at every tick.
    windows = "current"

    def training(self) -> dict:
        """The ``fit_layers`` arguments of the sub-task classifier this tracker reads."""
        return {"subtask_windows": self.windows, "subtask_onset_frames": int(self.onset_frames)}

    def terms(self) -> frozenset[str]:
        """The evidence sources this tracker weighs (``"emg"``, ``"recent"``, ``"force"``,
        ``"held"``): the controller fits and saves the models of these only."""
        return frozenset(name for name in ("force", "emg", "held", "recent")
                         if float(getattr(self, f"{name}_weight")) > 0.0)

    def check(self) -> None:
        """Validate the parameters (ValueError naming the bad one)."""
        for name in ("force_weight", "emg_weight", "held_weight", "recent_weight"):
            check_number(getattr(self, name), name, low=0.0, high=100.0)
        check_number(self.own_grip, "own_grip", low=0.0, high=1.0)
        check_number(self.onset_frames, "onset_frames", low=0, high=1000, integer=True)

    def start(self, view: AdlView, timing: Timing) -> _FrameRun:
        """The stream state of one ADL."""
        if view.duration_std is not None:
            return _DurationRun(self, view, timing)
        return _FrameRun(self, view, timing)


class _FrameRun(_Run):
    def __init__(self, tracker: FrameTracker, view: AdlView, timing: Timing) -> None:
        super().__init__(view)
        self.floor = FLOOR
        self.trans = view.hmm(timing.period, self.floor)
        self.timing = timing
        self.force_weight = float(tracker.force_weight) if view.force is not None else 0.0
        # The grip stops counting against a let-go sub-task once the tracker has reached the
        # held sub-task it follows: before that a grip is not the one being let go.
        self.force = view.force
        self._own = own_grip_force(view.force, view.letgo, float(tracker.own_grip))
        self._armed = None if self._own is view.force else np.full(
            len(view.labels), view.letgo_after is None)  # unknown predecessors: armed
        self.emg_weight = float(tracker.emg_weight)
        self.held_weight = float(tracker.held_weight) if view.held is not None else 0.0
        self.recent_weight = (float(tracker.recent_weight) if view.recent_prior is not None
                              else 0.0)
        self.needs_recent = self.recent_weight > 0.0
        self._class_prior = np.maximum(np.asarray(view.class_prior, dtype=np.float64),
                                       PROB_FLOOR)
        self._recent_prior = None if view.recent_prior is None else np.maximum(
            np.asarray(view.recent_prior, dtype=np.float64), PROB_FLOOR)
        self.needs_emg = self.emg_weight > 0.0
        self.belief: np.ndarray | None = None

    def _prior(self, n_pushed: int) -> np.ndarray:
        """Predict: the belief over the current sub-task before this tick's evidence."""
        if self.belief is None:
            return self._first(n_pushed)
        return self.belief @ self.trans

    def _first(self, n_pushed: int) -> np.ndarray:
        prior = self.view.initial
        if n_pushed - self.timing.window >= self.timing.adl_period:
            # The ADL changed mid-stream: where the user is in its sequence is unknown.
            prior = 0.5 * prior + 0.5 / prior.size
        return prior

    def _evidence(self, post: np.ndarray, force: int | None, emg: np.ndarray | None = None,
                  recent: np.ndarray | None = None) -> np.ndarray:
        # Unnormalised scaled likelihoods (the update normalises the belief): the
        # ``scaled_likelihood`` arithmetic without its per-call normalisation and clipping.
        v = self.view
        lik = np.maximum(np.asarray(post, dtype=np.float64), PROB_FLOOR) / self._class_prior
        if self.force_weight and force is not None:
            col = self.force[:, force]
            if self._armed is not None and self._armed.any():
                col = np.where(self._armed, self._own[:, force], col)
            lik = lik * col ** self.force_weight
        if self.emg_weight and emg is not None:
            lik = lik * emg ** self.emg_weight
        if self.held_weight and self.held is not None:
            lik = lik * v.held[:, int(self.held)] ** self.held_weight
        if self.recent_weight and recent is not None:
            lik = lik * (np.maximum(np.asarray(recent, dtype=np.float64), PROB_FLOOR)
                         / self._recent_prior) ** self.recent_weight
        return lik

    def _update(self, lik: np.ndarray, prior: np.ndarray) -> np.ndarray:
        b = prior * lik
        s = b.sum()
        self.belief = b / s if s > 0 and np.isfinite(s) else prior
        return self.belief

    def skip(self, n_pushed: int) -> None:
        """A period without a classification: predict only, so the clock of the durations
        keeps time (the tracked sub-task stays until the next evidence)."""
        if self.belief is not None:
            self.belief = self._prior(n_pushed)

    def tick(self, post: np.ndarray, n_pushed: int, force: int | None = None,
             emg: np.ndarray | None = None, recent: np.ndarray | None = None) -> None:
        """Predict with the HMM, update with the classifier posterior of the newest window
        (and the force state ``force``, an index into ``FORCE_STATES``, the EMG sub-task
        likelihood ``emg`` and the recent-motion posterior ``recent``, when weighted)."""
        prior = self._prior(n_pushed)
        b = self._update(self._evidence(post, force, emg, recent), prior)
        cur = int(np.argmax(b))
        if self.current is not None and cur != self.current and self.started:
            # The tracked sub-task changed: the one before is the recognised previous one.
            self.last = self.current
            self.last_conf = self.sub_conf
            self.history.append(self.last)
        self.started = True
        self.current = cur
        if self._armed is not None and self.view.letgo_after is not None:
            self._armed |= self.view.letgo_after == cur
        self.sub_conf = float(b[cur])
        self.int_conf = float(prior[cur])


class _DurationRun(_FrameRun):
    """The frame tracker with explicit durations: a belief over (sub-task, ticks spent in it)."""

    def __init__(self, tracker: FrameTracker, view: AdlView, timing: Timing) -> None:
        super().__init__(tracker, view, timing)
        k = float(timing.period)
        mu = np.maximum(view.duration / k, 1.0)
        sd = np.maximum(view.duration_std / k, MIN_SPREAD * mu)
        n_ticks = int(min(400, np.ceil(np.max(mu + 4.0 * sd))))
        d = np.arange(n_ticks + 1, dtype=np.float64)
        cdf = gamma.cdf(d[None, :], (mu / sd)[:, None] ** 2, scale=(sd ** 2 / mu)[:, None])
        surv = np.clip(1.0 - cdf[:, :-1], 1e-12, None)  # P(duration >= d), d = 1..n_ticks
        # Hazard of ending after the d-th tick; the last column is an absorbing tail.
        self.hazard = np.clip((cdf[:, 1:] - cdf[:, :-1]) / surv, 0.0, 1.0)
        self.hazard[:, -1] = np.maximum(self.hazard[:, -1], 0.5)
        self.joint: np.ndarray | None = None  # (n, n_ticks)
        # Moving on: the DBN's two indicator matrices averaged; segments of the same
        # sub-task follow each other in loops, so the diagonal stays.
        m = 0.5 * (view.t0 + view.t1)
        rows = m.sum(axis=1, keepdims=True)
        self._move = m / np.where(rows > 0, rows, 1.0)

    def _prior(self, n_pushed: int) -> np.ndarray:
        n, n_ticks = self.hazard.shape
        if self.joint is None:
            j = np.zeros((n, n_ticks))
            # The stream has been in its first sub-task since it started, as far as it knows.
            j[:, max(1, min(n_pushed // self.timing.period, n_ticks)) - 1] = self._first(n_pushed)
        else:
            ends = self.joint * self.hazard
            stay = self.joint - ends
            leave = ends.sum(axis=1)
            j = np.zeros_like(self.joint)
            j[:, 1:] = stay[:, :-1]
            j[:, -1] += stay[:, -1]
            j[:, 0] += leave @ self._move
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
