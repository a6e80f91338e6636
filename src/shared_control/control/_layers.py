"""Layers 1-3 as the controller sees them: the :class:`Layers` surface and its fitted form.

The controller never calls the estimators of ``recognition``, ``intent`` and ``recall``
directly: it talks to a :class:`Layers` object, :class:`FittedLayers` (built by
:func:`fit_layers` from the public API of those packages) or a small fake in the tests. Every
sub-task vector is ordered like ``profile.subtasks(adl)``; every ADL vector like
``Layers.adls``.

Training (:func:`~shared_control.control.fit_layers`, in ``_fit.py``):

- ADL recognizer: :class:`~shared_control.recognition.ADLRecognizer` on EMG windows of
  ``window_frames`` (100) every ``adl_every_frames`` (40) frames of each trial (the paper's 5 s
  window shifted by 2 s), with its EMG last-repetition indicator sharing the encoder.
- Sub-task classifier: one :class:`~shared_control.recognition.SubtaskClassifier` per ADL on
  accelerometer windows of ``window_frames`` frames, compiled to its run-time form: with
  ``subtask_windows="current"`` windows ending every ``CURRENT_STEP_FRAMES`` (20) frames
  labelled with the sub-task of their last frame (what a frame tracker sees at any tick);
  with ``"segments"`` the windows ending at each segment end.
- Layer 2: :class:`~shared_control.intent.IntentModel` on ``dataset.sequences()`` and
  ``dataset.indicators()`` with the profile's vocabulary.
- Layer 3: :class:`~shared_control.recall.ReactiveRecall` on the profile.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from shared_control import state
from shared_control.control._checks import (
    check_trials,
    count_tables,
    float_list,
    nested_models,
)
from shared_control.control._consistency import check_layers
from shared_control.control._filter import LoopHazard
from shared_control.control._implausible import hold_implausible
from shared_control.control._sensors import SensorRanges, SignalStats
from shared_control.data import FORCE_STATES
from shared_control.errors import DataFormatError, ModelFormatError, UnknownLabelError
from shared_control.intent import IntentModel
from shared_control.recall import ReactiveRecall
from shared_control.recognition import ADLRecognizer, CompiledSubtask, EMGSubtaskClassifier

__all__ = ["AccStream", "AdlModels", "EmgStream", "FittedLayers", "Layers"]


class EmgStream(Protocol):
    """Per-stream EMG state of layer 1 (the ADL recognizer and the last-repetition indicator):
    ``push`` once per frame and cheap (an incremental encoder), queries on the schedule."""

    #: Frames pushed before the first (partial-window) answer.
    min_frames: int

    def reset(self) -> None:
        """Forget every frame."""

    def push(self, frame: np.ndarray) -> None:
        """Add one EMG frame ``(n_channels,)`` and drop the one that left the window."""

    def adl_proba(self) -> np.ndarray:
        """Posterior over ``Layers.adls`` for the current window, shape ``(n_adls,)``."""

    def recent_adl_proba(self, frames: int) -> np.ndarray:
        """Posterior over ``Layers.adls`` of the last ``frames`` frames alone (change watch)."""

    def indicator_states(self, adl: str, labels) -> np.ndarray:
        """For each sub-task in ``labels``: the probability that the segment ending now, if it
        is that sub-task, is the last repetition of its loop (0 for sub-tasks that never
        recur)."""


class AccStream(Protocol):
    """An accelerometer classifier fed one frame at a time (``SubtaskStream``): a query gives
    what the classifier gives on the whole window of the newest frames."""

    def reset(self) -> None:
        """Forget every frame."""

    def fill(self, frames: np.ndarray, next_query_in: int | None = None) -> None:
        """Start over from the frames ``(n, 3)``; the next query ``next_query_in`` frames on."""

    def push(self, frame: np.ndarray, prepare: bool = True) -> None:
        """Add one frame ``(3,)`` (``prepare=False``: leave the next query's share of the work
        to the next frame)."""

    def predict_proba(self) -> np.ndarray:
        """Posterior over the classifier's labels of the newest window."""


class Layers(Protocol):
    """Fitted layers 1-3 seen through what a controller session needs: every member is
    required; a missing evidence model is None, never a missing method."""

    adls: tuple[str, ...]
    n_emg_channels: int
    #: Frames the EMG stream needs before its first (partial-window) answer.
    min_emg_frames: int
    #: Length of the trailing accelerometer window of the sub-task classifier (frames).
    subtask_window_frames: int
    #: Window of the recent-motion classifier (frames), None without one.
    recent_window_frames: int | None
    #: Frame rate of the training recordings, Hz (the stream's nominal rate).
    frame_rate_hz: float

    def emg_stream(self, window_frames: int) -> EmgStream:
        """A fresh :class:`EmgStream` over windows of ``window_frames`` frames."""

    def subtask_stream(self, adl: str, query_every: int) -> AccStream:
        """The sub-task classifier of ``adl`` fed frame by frame, queried every
        ``query_every`` frames on the last ``subtask_window_frames`` frames."""

    def recent_subtask_stream(self, adl: str, query_every: int) -> AccStream | None:
        """The recent-motion classifier of ``adl`` as a stream on its own window, or None."""

    def acc_adl_stream(self, query_every: int) -> AccStream | None:
        """The accelerometer ADL classifier (posterior over ``adls``) as a stream on
        full windows, or None."""

    def emg_subtask_frames(self) -> int | None:
        """Trailing EMG frames :meth:`emg_subtask_likelihood` reads, or None without it."""

    def emg_subtask_likelihood(self, adl: str, emg_frames: np.ndarray) -> np.ndarray | None:
        """Scaled likelihood ``P(sub-task | EMG) / P(sub-task)`` ``(n_subtasks,)`` of the last
        EMG frames ``(n_frames, n_channels)``, or None."""

    def duration(self, adl: str) -> np.ndarray:
        """Mean duration of each sub-task of the ADL in the training data, frames."""

    def duration_std(self, adl: str) -> np.ndarray | None:
        """Standard deviation of each sub-task's duration in the training data, frames."""

    def class_prior(self, adl: str) -> np.ndarray:
        """Training class prior of the sub-task classifier (for scaled likelihoods)."""

    def recent_class_prior(self, adl: str) -> np.ndarray | None:
        """Training class prior of the recent-motion classifier, or None."""

    def initial(self, adl: str) -> np.ndarray:
        """Distribution of the first sub-task of the ADL."""

    def loop_hazard(self, adl: str) -> LoopHazard | None:
        """The ADL's :class:`LoopHazard` (None without loops)."""

    def indicator_prior(self, adl: str) -> np.ndarray:
        """``P(indicator = 1 | sub-task)`` of the DBN (how often each sub-task is a last one)."""

    def transition(self, adl: str, indicator: float) -> np.ndarray:
        """``T[i, j] = P(next = j | previous = i)`` for an indicator probability in [0, 1]."""

    def force_likelihood(self, adl: str) -> np.ndarray | None:
        """``P(force state | sub-task)``, ``(n_subtasks, len(FORCE_STATES))``, or None."""

    def held_likelihood(self, adl: str) -> np.ndarray | None:
        """``P(hold so far | sub-task)``, ``(n_subtasks, 2)`` (column 0: no hold confirmed
        yet in the trial, column 1: one was; ``held_so_far``), or None."""

    def recall(self, adl: str, subtask: str, force_state: str) -> tuple[str, float]:
        """Layer 3: the actuation and its confidence."""

    def sensor_ranges(self) -> SensorRanges | None:
        """What the training recordings spanned (None: no plausibility limits)."""

    def warm_up(self) -> None:
        """Run every kernel once so the first real frame is fast."""


@dataclass
class AdlModels:
    """What was fitted for one ADL (arrays in the profile's sub-task order).

    Attributes
    ----------
    subtask : CompiledSubtask
        The run-time sub-task classifier.
    duration, class_prior : (n,) float
        Mean sub-task duration in the training data (frames) and the classifier's class prior.
    loop_counts : dict
        Per loop (keyed by its last sub-task), the turns of each training trial.
    duration_std : (n,) float or None
        Standard deviation of each sub-task's duration, frames.
    force_counts : (n, len(FORCE_STATES)) float or None
        Training frames per (sub-task, force state).
    held_counts : (n, 2) float or None
        Training frames of each sub-task before and after the trial's first confirmed hold
        (``held_so_far``).
    sequences : list of list of str
        The segment labels of each training trial (the user's habits).
    recent : CompiledSubtask or None
        The recent-motion classifier (the current sub-task from the last
        ``recent_window_frames`` accelerometer frames), with its class prior ``recent_prior``.
    recent_prior : (n,) float or None
    emg_subtask : EMGSubtaskClassifier or None
        The current sub-task from the last EMG frames.
    """

    subtask: Any
    duration: np.ndarray
    class_prior: np.ndarray
    loop_counts: dict = field(default_factory=dict)
    duration_std: np.ndarray | None = None
    force_counts: np.ndarray | None = None
    held_counts: np.ndarray | None = None
    sequences: list = field(default_factory=list)
    recent: Any = None
    recent_prior: np.ndarray | None = None
    emg_subtask: Any = None

    def __post_init__(self) -> None:
        f = np.float64
        self.duration = np.asarray(self.duration, dtype=f)
        self.class_prior = np.asarray(self.class_prior, dtype=f)
        self.loop_counts = {k: [int(n) for n in v] for k, v in self.loop_counts.items()}
        for name in ("duration_std", "force_counts", "held_counts", "recent_prior"):
            v = getattr(self, name)
            if v is not None:
                setattr(self, name, np.asarray(v, dtype=f))
        self.sequences = [[str(x) for x in seq] for seq in self.sequences]


class FittedLayers:
    """Fitted layers 1-3 with the surface the controller needs (see :class:`Layers`).

    Parameters
    ----------
    profile : Profile
    adl_recognizer : ADLRecognizer
        Fitted, with its last-repetition indicators.
    intent : IntentModel
    recall_model : ReactiveRecall
    per_adl : dict of str to AdlModels
        What was fitted for each ADL of the recognizer.
    subtask_window_frames : int
        Accelerometer window of the sub-task classifiers, frames.
    ranges : SensorRanges or None
        What the training recordings spanned.
    acc_adl_model : CompiledSubtask, optional
        A MiniRocket classifier of the ADL from accelerometer windows (columns ordered like
        ``adls``): evidence the ADL tracker may fuse with the EMG recognizer's.
    recent_window_frames : int, optional
        Window of the recent-motion classifiers, frames (required with them).
    frame_rate_hz : float
        Frame rate of the training recordings, Hz.
    """

    def __init__(self, profile, adl_recognizer, intent, recall_model,
                 per_adl: dict[str, AdlModels], *, subtask_window_frames: int,
                 ranges: SensorRanges | None = None, acc_adl_model=None,
                 recent_window_frames: int | None = None,
                 frame_rate_hz: float = 20.0) -> None:
        self.profile = profile
        self.adl_recognizer = adl_recognizer
        self.adls = tuple(str(c) for c in adl_recognizer.classes_)
        self.n_emg_channels = int(adl_recognizer.n_channels_)
        self.intent = intent
        self.recall_model = recall_model
        self.per_adl = dict(per_adl)
        self.subtask_window_frames = int(subtask_window_frames)
        self.frame_rate_hz = float(frame_rate_hz)
        if not 0.0 < self.frame_rate_hz < 1e4:
            raise ValueError(f"frame_rate_hz must be in (0, 10000), got {frame_rate_hz!r}")
        self.ranges = ranges
        self.min_emg_frames = int(adl_recognizer.stream().min_frames)
        self.acc_adl_model = acc_adl_model
        self.recent_window_frames = (None if recent_window_frames is None
                                     else int(recent_window_frames))
        has_recent = any(m.recent is not None for m in self.per_adl.values())
        if has_recent and not (self.recent_window_frames is not None
                               and 9 <= self.recent_window_frames <= 100_000):
            raise ValueError("recent-motion classifiers need a window of 9 frames or more")
        self._emg_cols: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        frames = {int(m.emg_subtask.frames) for m in self.per_adl.values()
                  if m.emg_subtask is not None}
        if len(frames) > 1:
            raise ValueError(f"the EMG sub-task models read different frame counts {frames}")
        self._emg_frames = frames.pop() if frames else None
        if acc_adl_model is not None and tuple(acc_adl_model.labels) != self.adls:
            raise UnknownLabelError(f"the accelerometer ADL classifier has classes "
                                    f"{list(acc_adl_model.labels)}, the recognizer "
                                    f"{list(self.adls)}")
        for adl in self.adls:
            if adl not in profile.adls:
                raise UnknownLabelError(f"ADL {adl!r} of the recognizer is not in profile "
                                        f"{profile.name!r}")
            if adl not in self.per_adl:
                raise ValueError(f"no fitted models for ADL {adl!r}")
            self._check_adl(adl, self.per_adl[adl], tuple(profile.subtasks(adl)))
        self._hazards = {a: LoopHazard(profile.subtasks(a), profile.loops(a),
                                       self.per_adl[a].loop_counts)
                         for a in self.adls if profile.loops(a)}

    def _check_adl(self, adl: str, m: AdlModels, want: tuple[str, ...]) -> None:
        n = len(want)
        for name, got in (("intent model", tuple(self.intent.labels(adl))),
                          ("sub-task classifier", tuple(m.subtask.labels)),
                          ("recent-motion classifier",
                           want if m.recent is None else tuple(m.recent.labels))):
            if got != want:
                raise UnknownLabelError(f"{name} of ADL {adl!r} has sub-tasks {list(got)}, "
                                        f"the profile {list(want)}")
        rp = m.recent_prior
        if (m.recent is None) != (rp is None) or (rp is not None and (
                rp.shape != (n,) or not np.all(np.isfinite(rp)) or (rp < 0).any())):
            raise ValueError(f"recent-motion classifier of ADL {adl!r}: needs its class "
                             f"prior of {n} finite values >= 0")
        if m.duration.shape != (n,) or m.class_prior.shape != (n,):
            raise ValueError(f"durations / class priors of ADL {adl!r} need {n} values")
        ds = m.duration_std
        if ds is not None and (ds.shape != (n,) or not np.all(np.isfinite(ds))
                               or (ds < 0).any()):
            raise ValueError(f"duration spreads of ADL {adl!r} need {n} finite values >= 0")
        unknown = {x for seq in m.sequences for x in seq} - set(want)
        if unknown:
            raise UnknownLabelError(f"training sequences of ADL {adl!r} hold sub-tasks "
                                    f"{sorted(unknown)} not in the profile")
        em = m.emg_subtask
        if em is not None:
            index = {c: i for i, c in enumerate(want)}
            bad = [c for c in em.classes_ if str(c) not in index]
            if bad or int(em.n_channels_) != self.n_emg_channels:
                raise UnknownLabelError(f"EMG sub-task model of ADL {adl!r}: classes {bad} "
                                        f"not in the profile or {em.n_channels_} channels")
            cols = np.array([index[str(c)] for c in em.classes_], dtype=np.intp)
            # Sub-tasks the model never saw get likelihood 1 (no opinion).
            self._emg_cols[adl] = (cols, np.asarray(em.priors_, dtype=np.float64), np.ones(n))
        for what, c, cols in (("force", m.force_counts, len(FORCE_STATES)),
                              ("hold", m.held_counts, 2)):
            if c is not None and (c.shape != (n, cols) or not np.all(np.isfinite(c))
                                  or (c < 0).any()):
                raise ValueError(f"{what} counts of ADL {adl!r} must be {n} x {cols} finite "
                                 "counts >= 0")

    # ------------------------------------------------------------------ the Layers surface
    def emg_stream(self, window_frames: int):
        return self.adl_recognizer.stream(window_frames)

    def subtask_proba(self, adl: str, acc_window: np.ndarray) -> np.ndarray:
        return self.per_adl[adl].subtask.predict_proba(
            np.ascontiguousarray(acc_window.T)[None])[0]

    def class_prior(self, adl: str) -> np.ndarray:
        return self.per_adl[adl].class_prior

    def duration(self, adl: str) -> np.ndarray:
        return self.per_adl[adl].duration

    def duration_std(self, adl: str) -> np.ndarray | None:
        return self.per_adl[adl].duration_std

    def initial(self, adl: str) -> np.ndarray:
        return np.asarray(self.intent.initial_[adl], dtype=np.float64)

    def loop_hazard(self, adl: str) -> LoopHazard | None:
        return self._hazards.get(adl)

    def indicator_prior(self, adl: str) -> np.ndarray:
        return np.asarray(self.intent.indicator_prior_[adl], dtype=np.float64)

    def transition(self, adl: str, indicator: float) -> np.ndarray:
        return self.intent.transition_matrix(adl, float(indicator))[1]

    def recall(self, adl: str, subtask: str, force_state: str) -> tuple[str, float]:
        return self.recall_model.recall(adl, subtask, force_state)

    def sensor_ranges(self) -> SensorRanges | None:
        return self.ranges

    def acc_adl_proba(self, acc_window: np.ndarray) -> np.ndarray | None:
        if self.acc_adl_model is None:
            return None
        return self.acc_adl_model.predict_proba(np.ascontiguousarray(acc_window.T)[None])[0]

    def emg_subtask_frames(self) -> int | None:
        return self._emg_frames

    def acc_adl_stream(self, query_every: int):
        """The accelerometer ADL classifier fed frame by frame (None without it)."""
        if self.acc_adl_model is None:
            return None
        return self.acc_adl_model.stream(int(self.adl_recognizer.window_frames),
                                         query_every=int(query_every))

    def subtask_stream(self, adl: str, query_every: int):
        return self.per_adl[adl].subtask.stream(self.subtask_window_frames,
                                                query_every=int(query_every))

    def emg_subtask_likelihood(self, adl: str, emg_frames: np.ndarray) -> np.ndarray | None:
        m = self.per_adl[adl].emg_subtask
        if m is None:
            return None
        cols, prior, ones = self._emg_cols[adl]
        f = np.log(np.maximum(emg_frames[-int(m.frames):], float(m.floor))).mean(axis=0)
        out = ones.copy()
        out[cols] = m.proba_of_features(f)[0] / prior
        return out

    def recent_subtask_stream(self, adl: str, query_every: int):
        m = self.per_adl[adl].recent
        if m is None:
            return None
        return m.stream(self.recent_window_frames, query_every=int(query_every))

    def recent_class_prior(self, adl: str) -> np.ndarray | None:
        return self.per_adl[adl].recent_prior

    def recent_subtask_proba(self, adl: str, acc_window: np.ndarray) -> np.ndarray | None:
        m = self.per_adl[adl].recent
        if m is None:
            return None
        w = np.ascontiguousarray(acc_window[-self.recent_window_frames:].T)
        return m.predict_proba(w[None])[0]


    def force_likelihood(self, adl: str) -> np.ndarray | None:
        c = self.per_adl[adl].force_counts
        if c is None:
            return None
        c = c + 1.0  # one pseudo-frame per cell: a state never seen is rare, not impossible
        return c / c.sum(axis=1, keepdims=True)

    def held_likelihood(self, adl: str) -> np.ndarray | None:
        c = self.per_adl[adl].held_counts
        if c is None:
            return None
        c = c + 1.0  # as for the force: never seen is rare, not impossible
        return c / c.sum(axis=1, keepdims=True)

    def warm_up(self) -> None:
        """Run the numba kernels once (compilation and caches) before the first real frame."""
        s = self.emg_stream(self.subtask_window_frames)
        for _ in range(max(self.min_emg_frames, 1)):
            s.push(np.full(self.n_emg_channels, 1e-3))
        s.adl_proba()
        rng = np.random.default_rng(0)
        models = list(self.per_adl.values())
        firsts = [(models[0].subtask if models else None, self.subtask_window_frames),
                  (next((m.recent for m in models if m.recent is not None), None),
                   self.recent_window_frames)]
        for first, w in firsts:
            if first is None:
                continue
            first.predict_proba(np.zeros((1, 3, w)))
            # The stream's kernels too, prepared pushes included (any schedule compiles them).
            st = first.stream(w, query_every=5)
            st.fill(rng.uniform(0.5, 1.5, (w, 3)))
            for _ in range(10):
                st.push(rng.uniform(0.5, 1.5, 3))
            st.predict_proba()
        if self.acc_adl_model is not None:
            self.acc_adl_model.predict_proba(np.zeros((1, 3, self.adl_recognizer.window_frames)))

    def adapt(self, dataset, *, weight: float | None = 0.5) -> None:
        """Recalibrate the EMG recognizer in place from the trials of ``dataset``."""
        trials = list(getattr(dataset, "trials", dataset))
        check_trials(trials, self.profile, 1)
        n_ch = int(trials[0].emg.shape[1])
        if n_ch != self.n_emg_channels:
            raise DataFormatError(f"the new session has {n_ch} EMG channels, the model "
                                  f"{self.n_emg_channels}")
        unknown = sorted({t.adl for t in trials} - set(self.adls))
        if unknown:
            raise UnknownLabelError(f"ADLs {unknown} were not in the training data of this "
                                    f"model ({list(self.adls)})")
        # A glitch of 1e300 would stretch the encoder's channel ranges: held, as in fit.
        self.adl_recognizer.adapt(hold_implausible(trials), weight=weight)

    # ------------------------------------------------------------------ state
    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        per = [(a, self.per_adl[a]) for a in self.adls]

        def table(name: str) -> dict[str, list]:
            return {a: getattr(m, name).tolist() for a, m in per
                    if getattr(m, name) is not None}

        meta: dict[str, Any] = {
            "type": "FittedLayers", "version": 1,
            "adls": list(self.adls),
            "durations": table("duration"),
            "duration_stds": table("duration_std"),
            "class_priors": table("class_prior"),
            "subtask_window_frames": self.subtask_window_frames,
            "frame_rate_hz": self.frame_rate_hz,
            "loop_counts": {a: m.loop_counts for a, m in per},
            "ranges": None if self.ranges is None else self.ranges.to_list(),
            "force_counts": table("force_counts"),
            "sequences": {a: m.sequences for a, m in per},
            "held_counts": table("held_counts"),
            "recent_window_frames": self.recent_window_frames,
            "recent_priors": table("recent_prior"),
            "subtask": {},
        }
        arrays: dict[str, np.ndarray] = {}
        for name, part in (("adl", self.adl_recognizer), ("intent", self.intent),
                           ("recall", self.recall_model)):
            m, a = state.nest(name, *part.to_state())
            meta.update(m)
            arrays.update(a)
        if self.ranges is not None and self.ranges.signals is not None:
            m, a = state.nest("signals", *self.ranges.signals.to_state())
            meta.update(m)
            arrays.update(a)
        if self.acc_adl_model is not None:
            m, a = state.nest("acc_adl", *self.acc_adl_model.to_state())
            meta.update(m)
            arrays.update(a)
        for i, (adl, models) in enumerate(per):
            m, a = state.nest(f"subtask{i}", *models.subtask.to_state())
            meta["subtask"][adl] = f"subtask{i}"
            meta.update(m)
            arrays.update(a)
            for key, part in (("recent", models.recent), ("emg_subtask", models.emg_subtask)):
                if part is not None:
                    m, a = state.nest(f"{key}{i}", *part.to_state())
                    meta.setdefault(key, {})[adl] = f"{key}{i}"
                    meta.update(m)
                    arrays.update(a)
        return meta, arrays

    @classmethod
    def from_state(cls, profile, meta: dict, arrays: dict) -> FittedLayers:
        """Rebuild the layers of ``to_state``; ModelFormatError naming any bad field."""
        state.check_type(meta, "FittedLayers")
        adls = state.check_field(meta, "adls", list)
        if not adls or any(a not in profile.adls for a in adls):
            raise ModelFormatError(f"state field 'adls': {adls!r} must be ADLs of the profile")
        rec = ADLRecognizer.from_state(*state.unnest("adl", meta, arrays))
        intent = IntentModel.from_state(*state.unnest("intent", meta, arrays))
        recall = ReactiveRecall.from_state(*state.unnest("recall", meta, arrays))
        keys = state.check_field(meta, "subtask", dict)
        durations, priors, subtask, stds = {}, {}, {}, {}
        for adl in adls:
            n = len(profile.subtasks(adl))
            key = keys.get(adl)
            if not isinstance(key, str) or "/" in key or not key:
                raise ModelFormatError(f"state field 'subtask': no classifier for ADL {adl!r}")
            subtask[adl] = CompiledSubtask.from_state(*state.unnest(key, meta, arrays))
            durations[adl] = float_list(state.check_field(meta, "durations", dict), adl, n,
                                        low=1e-9, field="durations")
            priors[adl] = float_list(state.check_field(meta, "class_priors", dict), adl, n,
                                     field="class_priors")
            spread = state.check_field(meta, "duration_stds", dict, optional=True, default={})
            if adl in spread:
                stds[adl] = float_list(spread, adl, n, field="duration_stds")
        window = state.check_field(meta, "subtask_window_frames", int, low=1, high=100_000)
        counts = state.check_field(meta, "loop_counts", dict)
        loop_counts = {}
        for adl, per in counts.items():
            if adl not in adls or not isinstance(per, dict):
                raise ModelFormatError(f"state field 'loop_counts': bad entry {adl!r}")
            loop_counts[adl] = {}
            for k, v in per.items():
                if not isinstance(v, list) or any(
                        isinstance(x, bool) or not isinstance(x, int) or not 0 <= x <= 10**6
                        for x in v):
                    raise ModelFormatError(f"state field 'loop_counts.{adl}.{k}': expected "
                                           "counts")
                loop_counts[adl][k] = v
        ranges = state.check_field(meta, "ranges", list, optional=True)
        if ranges is not None:
            r = np.asarray(ranges, dtype=np.float64) if all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in ranges) else None
            if r is None or r.shape not in ((3,), (4,)) or not np.isfinite(r).all() or (
                    r < 0).any():
                raise ModelFormatError("state field 'ranges': expected 3 or 4 finite numbers "
                                       ">= 0")
            # a model saved before the windowed checks has no statistics: they are off
            signals = (SignalStats.from_state(*state.unnest("signals", meta, arrays))
                       if meta.get("signals") is not None else None)
            if signals is not None and signals.n_channels != int(rec.n_channels_):
                raise ModelFormatError("state field 'signals': channel count differs from the "
                                       "ADL recognizer's")
            ranges = SensorRanges(*map(float, r), signals=signals)
        acc_adl = (CompiledSubtask.from_state(*state.unnest("acc_adl", meta, arrays))
                   if meta.get("acc_adl") is not None else None)
        fcounts = count_tables(meta, "force_counts", adls)
        hcounts = count_tables(meta, "held_counts", adls)
        if tuple(str(c) for c in rec.classes_) != tuple(adls):
            raise ModelFormatError("state field 'adls' does not match the ADL recognizer")
        seqs = state.check_field(meta, "sequences", dict, optional=True, default={})
        for adl, v in seqs.items():
            if adl not in adls or not isinstance(v, list) or len(v) > 100_000 or any(
                    not isinstance(q, list) or len(q) > 100_000
                    or any(not isinstance(x, str) for x in q) for q in v):
                raise ModelFormatError(f"state field 'sequences': bad entry {adl!r}")
        emg_sub = nested_models(meta, arrays, "emg_subtask", adls, EMGSubtaskClassifier)
        recent = nested_models(meta, arrays, "recent", adls, CompiledSubtask)
        rpriors = {}
        spread = state.check_field(meta, "recent_priors", dict, optional=True, default={})
        for adl in spread:
            if adl not in adls:
                raise ModelFormatError(f"state field 'recent_priors': bad entry {adl!r}")
            rpriors[adl] = float_list(spread, adl, len(profile.subtasks(adl)),
                                      field="recent_priors")
        rwin = state.check_field(meta, "recent_window_frames", int, optional=True, low=9,
                                 high=100_000)
        # A boundary detector saved by an earlier version is not read: nothing uses it.
        # Earlier versions saved no frame rate: theirs was the controller's 20 Hz default.
        rate = state.check_field(meta, "frame_rate_hz", float, optional=True, default=20.0,
                                 low=1e-3, high=1e4)
        try:
            per_adl = {a: AdlModels(
                subtask=subtask[a], duration=durations[a], class_prior=priors[a],
                loop_counts=loop_counts.get(a, {}), duration_std=stds.get(a),
                force_counts=fcounts.get(a), held_counts=hcounts.get(a),
                sequences=seqs.get(a, []), recent=recent.get(a), recent_prior=rpriors.get(a),
                emg_subtask=emg_sub.get(a)) for a in adls}
            layers = cls(profile, rec, intent, recall, per_adl, subtask_window_frames=window,
                         ranges=ranges, acc_adl_model=acc_adl, recent_window_frames=rwin,
                         frame_rate_hz=rate)
        except (UnknownLabelError, ValueError, KeyError) as exc:
            raise ModelFormatError(f"saved layers do not fit the profile: {exc}") from None
        # Parts valid each on its own can still disagree (axes, windows, the recall's table).
        check_layers(layers, profile, {"subtask": dict(keys),
                                       "recent": dict(meta.get("recent") or {})})
        return layers
