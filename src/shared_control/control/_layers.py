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

from typing import Any, Protocol

import numpy as np

from shared_control import state
from shared_control.control._checks import (
    check_trials,
    count_tables,
    float_list,
    nested_models,
)
from shared_control.control._filter import LoopHazard
from shared_control.control._sensors import SensorRanges
from shared_control.data import FORCE_STATES
from shared_control.errors import DataFormatError, ModelFormatError, UnknownLabelError

__all__ = ["AccStream", "EmgStream", "FittedLayers", "Layers"]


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


class FittedLayers:
    """Fitted layers 1-3 with the surface the controller needs (see :class:`Layers`).

    Parameters
    ----------
    profile : Profile
    adl_recognizer : ADLRecognizer
        Fitted, with its last-repetition indicators.
    subtask_models : dict of str to CompiledSubtask
        Per ADL, the run-time sub-task classifier; its columns follow the profile's order.
    intent : IntentModel
    recall_model : ReactiveRecall
    durations, class_priors : dict of str to array_like
        Per ADL, the mean sub-task duration (frames) and the classifier's class prior.
    subtask_window_frames : int
        Accelerometer window of the sub-task classifiers, frames.
    loop_counts : dict
        Per ADL and loop (keyed by its last sub-task), the turns of each training trial.
    ranges : SensorRanges or None
        What the training recordings spanned.
    force_counts : dict of str to array_like, optional
        Per ADL, training frames per (sub-task, force state), ``(n_subtasks, 4)``.
    duration_stds : dict of str to array_like, optional
        Per ADL, the standard deviation of each sub-task's duration, frames.
    acc_adl_model : CompiledSubtask, optional
        A MiniRocket classifier of the ADL from accelerometer windows (columns ordered like
        ``adls``): evidence the ADL tracker may fuse with the EMG recognizer's.
    emg_subtask_models : dict of str to EMGSubtaskClassifier, optional
        Per ADL, the current sub-task from the last EMG frames (classes among the ADL's
        sub-tasks): evidence the sub-task tracker may fuse with the accelerometer's.
    sequences : dict of str to list of list of str, optional
        Per ADL, the segment labels of each training trial (the user's habits).
    held_counts : dict of str to array_like, optional
        Per ADL, ``(n_subtasks, 2)`` training frames of each sub-task before and after the
        trial's first confirmed hold (``held_so_far``).
    recent_models : dict of str to CompiledSubtask, optional
        Per ADL, the recent-motion classifier (the current sub-task from the last
        ``recent_window_frames`` accelerometer frames).
    recent_priors : dict of str to array_like, optional
        Their training class priors (state order).
    recent_window_frames : int, optional
        Their window, frames (required with ``recent_models``).
    frame_rate_hz : float
        Frame rate of the training recordings, Hz.
    """

    def __init__(self, profile, adl_recognizer, subtask_models: dict, intent, recall_model,
                 durations: dict, class_priors: dict, subtask_window_frames: int,
                 loop_counts: dict, ranges: SensorRanges | None = None,
                 force_counts: dict | None = None, acc_adl_model=None,
                 duration_stds: dict | None = None,
                 emg_subtask_models: dict | None = None,
                 sequences: dict | None = None, held_counts: dict | None = None,
                 recent_models: dict | None = None, recent_priors: dict | None = None,
                 recent_window_frames: int | None = None,
                 frame_rate_hz: float = 20.0) -> None:
        self.profile = profile
        self.adl_recognizer = adl_recognizer
        self.adls = tuple(str(c) for c in adl_recognizer.classes_)
        self.n_emg_channels = int(adl_recognizer.n_channels_)
        self.subtask_models = dict(subtask_models)
        self.intent = intent
        self.recall_model = recall_model
        self.durations = {a: np.asarray(v, dtype=np.float64) for a, v in durations.items()}
        self.class_priors = {a: np.asarray(v, dtype=np.float64) for a, v in class_priors.items()}
        self.subtask_window_frames = int(subtask_window_frames)
        self.frame_rate_hz = float(frame_rate_hz)
        if not 0.0 < self.frame_rate_hz < 1e4:
            raise ValueError(f"frame_rate_hz must be in (0, 10000), got {frame_rate_hz!r}")
        self.loop_counts = {a: {k: [int(n) for n in v] for k, v in c.items()}
                            for a, c in loop_counts.items()}
        self.ranges = ranges
        self.force_counts = {a: np.asarray(v, dtype=np.float64)
                             for a, v in (force_counts or {}).items()}
        self.min_emg_frames = int(adl_recognizer.stream().min_frames)
        self.acc_adl_model = acc_adl_model
        self.duration_stds = {a: np.asarray(v, dtype=np.float64)
                              for a, v in (duration_stds or {}).items()}
        self.emg_subtask_models = dict(emg_subtask_models or {})
        self.sequences = {a: [[str(x) for x in seq] for seq in v]
                          for a, v in (sequences or {}).items()}
        self.held_counts = {a: np.asarray(v, dtype=np.float64)
                            for a, v in (held_counts or {}).items()}
        self.recent_models = dict(recent_models or {})
        self.recent_priors = {a: np.asarray(v, dtype=np.float64)
                              for a, v in (recent_priors or {}).items()}
        self.recent_window_frames = (None if recent_window_frames is None
                                     else int(recent_window_frames))
        if self.recent_models and not (self.recent_window_frames is not None
                                       and 9 <= self.recent_window_frames <= 100_000):
            raise ValueError("recent-motion classifiers need a window of 9 frames or more")
        self._emg_cols: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        frames = {int(m.frames) for m in self.emg_subtask_models.values()}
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
            want = tuple(profile.subtasks(adl))
            recent = self.recent_models.get(adl)
            for name, got in (("intent model", tuple(intent.labels(adl))),
                              ("sub-task classifier", tuple(self.subtask_models[adl].labels)),
                              ("recent-motion classifier",
                               want if recent is None else tuple(recent.labels))):
                if got != want:
                    raise UnknownLabelError(f"{name} of ADL {adl!r} has sub-tasks {list(got)}, "
                                            f"the profile {list(want)}")
            rp = self.recent_priors.get(adl)
            if (recent is None) != (rp is None) or (rp is not None and (
                    rp.shape != (len(want),) or not np.all(np.isfinite(rp)) or (rp < 0).any())):
                raise ValueError(f"recent-motion classifier of ADL {adl!r}: needs its class "
                                 f"prior of {len(want)} finite values >= 0")
            if self.durations[adl].shape != (len(want),) or self.class_priors[adl].shape != (
                    len(want),):
                raise ValueError(f"durations / class priors of ADL {adl!r} need {len(want)} "
                                 "values")
            ds = self.duration_stds.get(adl)
            if ds is not None and (ds.shape != (len(want),) or not np.all(np.isfinite(ds))
                                   or (ds < 0).any()):
                raise ValueError(f"duration spreads of ADL {adl!r} need {len(want)} finite "
                                 "values >= 0")
            unknown = {x for seq in self.sequences.get(adl, ()) for x in seq} - set(want)
            if unknown:
                raise UnknownLabelError(f"training sequences of ADL {adl!r} hold sub-tasks "
                                        f"{sorted(unknown)} not in the profile")
            em = self.emg_subtask_models.get(adl)
            if em is not None:
                index = {c: i for i, c in enumerate(want)}
                bad = [c for c in em.classes_ if str(c) not in index]
                if bad or int(em.n_channels_) != self.n_emg_channels:
                    raise UnknownLabelError(f"EMG sub-task model of ADL {adl!r}: classes {bad} "
                                            f"not in the profile or {em.n_channels_} channels")
                cols = np.array([index[str(c)] for c in em.classes_], dtype=np.intp)
                # Sub-tasks the model never saw get likelihood 1 (no opinion).
                self._emg_cols[adl] = (cols, np.asarray(em.priors_, dtype=np.float64),
                                       np.ones(len(want)))
            for what, table, cols in (("force", self.force_counts, len(FORCE_STATES)),
                                      ("hold", self.held_counts, 2)):
                c = table.get(adl)
                if c is not None and (c.shape != (len(want), cols) or not np.all(
                        np.isfinite(c)) or (c < 0).any()):
                    raise ValueError(f"{what} counts of ADL {adl!r} must be {len(want)} x "
                                     f"{cols} finite counts >= 0")
        self._hazards = {a: LoopHazard(profile.subtasks(a), profile.loops(a),
                                       self.loop_counts.get(a, {}))
                         for a in self.adls if profile.loops(a)}

    # ------------------------------------------------------------------ the Layers surface
    def emg_stream(self, window_frames: int):
        return self.adl_recognizer.stream(window_frames)

    def subtask_proba(self, adl: str, acc_window: np.ndarray) -> np.ndarray:
        return self.subtask_models[adl].predict_proba(np.ascontiguousarray(acc_window.T)[None])[0]

    def class_prior(self, adl: str) -> np.ndarray:
        return self.class_priors[adl]

    def duration(self, adl: str) -> np.ndarray:
        return self.durations[adl]

    def duration_std(self, adl: str) -> np.ndarray | None:
        return self.duration_stds.get(adl)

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
        return self.subtask_models[adl].stream(self.subtask_window_frames,
                                               query_every=int(query_every))

    def emg_subtask_likelihood(self, adl: str, emg_frames: np.ndarray) -> np.ndarray | None:
        m = self.emg_subtask_models.get(adl)
        if m is None:
            return None
        cols, prior, ones = self._emg_cols[adl]
        f = np.log(np.maximum(emg_frames[-int(m.frames):], float(m.floor))).mean(axis=0)
        out = ones.copy()
        out[cols] = m.proba_of_features(f)[0] / prior
        return out

    def recent_subtask_stream(self, adl: str, query_every: int):
        m = self.recent_models.get(adl)
        if m is None:
            return None
        return m.stream(self.recent_window_frames, query_every=int(query_every))

    def recent_class_prior(self, adl: str) -> np.ndarray | None:
        return self.recent_priors.get(adl)

    def recent_subtask_proba(self, adl: str, acc_window: np.ndarray) -> np.ndarray | None:
        m = self.recent_models.get(adl)
        if m is None:
            return None
        w = np.ascontiguousarray(acc_window[-self.recent_window_frames:].T)
        return m.predict_proba(w[None])[0]


    def force_likelihood(self, adl: str) -> np.ndarray | None:
        c = self.force_counts.get(adl)
        if c is None:
            return None
        c = c + 1.0  # one pseudo-frame per cell: a state never seen is rare, not impossible
        return c / c.sum(axis=1, keepdims=True)

    def held_likelihood(self, adl: str) -> np.ndarray | None:
        c = self.held_counts.get(adl)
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
        firsts = [(next(iter(self.subtask_models.values()), None), self.subtask_window_frames),
                  (next(iter(self.recent_models.values()), None), self.recent_window_frames)]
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
        self.adl_recognizer.adapt(trials, weight=weight)

    # ------------------------------------------------------------------ state
    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        meta: dict[str, Any] = {
            "type": "FittedLayers", "version": 1,
            "adls": list(self.adls),
            "durations": {a: v.tolist() for a, v in self.durations.items()},
            "duration_stds": {a: v.tolist() for a, v in self.duration_stds.items()},
            "class_priors": {a: v.tolist() for a, v in self.class_priors.items()},
            "subtask_window_frames": self.subtask_window_frames,
            "frame_rate_hz": self.frame_rate_hz,
            "loop_counts": self.loop_counts,
            "ranges": None if self.ranges is None else self.ranges.to_list(),
            "force_counts": {a: v.tolist() for a, v in self.force_counts.items()},
            "sequences": self.sequences,
            "held_counts": {a: v.tolist() for a, v in self.held_counts.items()},
            "recent_window_frames": self.recent_window_frames,
            "recent_priors": {a: v.tolist() for a, v in self.recent_priors.items()},
            "subtask": {},
        }
        arrays: dict[str, np.ndarray] = {}
        for name, part in (("adl", self.adl_recognizer), ("intent", self.intent),
                           ("recall", self.recall_model)):
            m, a = state.nest(name, *part.to_state())
            meta.update(m)
            arrays.update(a)
        if self.acc_adl_model is not None:
            m, a = state.nest("acc_adl", *self.acc_adl_model.to_state())
            meta.update(m)
            arrays.update(a)
        for i, adl in enumerate(self.adls):
            m, a = state.nest(f"subtask{i}", *self.subtask_models[adl].to_state())
            meta["subtask"][adl] = f"subtask{i}"
            meta.update(m)
            arrays.update(a)
            if adl in self.recent_models:
                m, a = state.nest(f"recent{i}", *self.recent_models[adl].to_state())
                meta.setdefault("recent", {})[adl] = f"recent{i}"
                meta.update(m)
                arrays.update(a)
            if adl in self.emg_subtask_models:
                m, a = state.nest(f"emg_subtask{i}", *self.emg_subtask_models[adl].to_state())
                meta.setdefault("emg_subtask", {})[adl] = f"emg_subtask{i}"
                meta.update(m)
                arrays.update(a)
        return meta, arrays

    @classmethod
    def from_state(cls, profile, meta: dict, arrays: dict) -> FittedLayers:
        """Rebuild the layers of ``to_state``; ModelFormatError naming any bad field."""
        from shared_control.intent import IntentModel
        from shared_control.recall import ReactiveRecall
        from shared_control.recognition import (
            ADLRecognizer,
            CompiledSubtask,
            EMGSubtaskClassifier,
        )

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
            if r is None or r.shape != (3,) or not np.isfinite(r).all() or (r < 0).any():
                raise ModelFormatError("state field 'ranges': expected 3 finite numbers >= 0")
            ranges = SensorRanges(*map(float, r))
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
            return cls(profile, rec, subtask, intent, recall, durations, priors, window,
                       loop_counts, ranges, fcounts, acc_adl, stds, emg_sub, seqs, hcounts,
                       recent, rpriors, rwin, rate)
        except (UnknownLabelError, ValueError, KeyError) as exc:
            raise ModelFormatError(f"saved layers do not fit the profile: {exc}") from None
