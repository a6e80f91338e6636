"""Real layers 1-3 behind the controller's :class:`~shared_control.control._layers.Layers` surface.

Training (``fit_layers``):

- ADL recognizer: :class:`~shared_control.recognition.HDCClassifier` on EMG windows of
  ``window_frames`` (100) every ``adl_every_frames`` (40) frames of each trial (the paper's 5 s
  window shifted by 2 s), labelled with the trial's ADL.
- EMG last-repetition indicator: per ADL, two prototypes (last repetition or not) of the EMG
  windows ending at every segment end, encoded **with the ADL recognizer's encoder**, so the
  stream encodes each EMG frame once (one incremental encoder serves both; see
  docs/control.md).
- Sub-task classifier: one :class:`~shared_control.recognition.SubtaskClassifier` per ADL on the
  accelerometer windows of ``window_frames`` frames: with ``tracking="frames"`` (default) windows
  ending every ``CURRENT_STEP_FRAMES`` (20) frames labelled with the sub-task of their last frame
  (what the stream sees at any tick); with ``tracking="segments"`` the windows ending at each
  segment end (what the stream sees when a segment has just ended).
- Layer 2: :class:`~shared_control.intent.IntentModel` on ``dataset.sequences()`` and
  ``dataset.indicators()`` with the profile's vocabulary.
- Layer 3: :class:`~shared_control.recall.ReactiveRecall` on the profile.

At run time the sub-task classifier's MiniRocket features are computed by aeon's numba kernel on
the stored parameters, and the scaler and logistic regression by two numpy lines: the same
numbers as ``SubtaskClassifier.predict_proba`` without the per-call validation overhead
(about 0.2 ms of the 2 ms budget).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shared_control import hdc
from shared_control.errors import ModelFormatError

__all__ = ["RealLayers", "acc_window", "current_windows", "emg_window", "fit_layers",
           "segment_windows"]


# ---------------------------------------------------------------------------------- windows
def _trailing(x: np.ndarray, stop: int, n_frames: int) -> np.ndarray:
    """Frames ``[stop - n_frames, stop)`` of ``x``, edge-padded before frame 0."""
    start = stop - n_frames
    if start >= 0:
        return x[start:stop]
    pad = np.repeat(x[:1], -start, axis=0)
    return np.concatenate([pad, x[:stop]], axis=0)


def acc_window(trial, stop: int, n_frames: int = 100) -> np.ndarray:
    """Accelerometer window ``(3, n_frames)`` ending at frame ``stop`` (exclusive)."""
    return np.ascontiguousarray(_trailing(trial.acc, stop, n_frames).T)


def emg_window(trial, stop: int, n_frames: int = 100) -> np.ndarray:
    """EMG window ``(n_channels, n_frames)`` ending at frame ``stop`` (exclusive)."""
    return np.ascontiguousarray(_trailing(trial.emg, stop, n_frames).T)


def segment_windows(trial, n_frames: int = 100) -> tuple[np.ndarray, np.ndarray, list]:
    """Accelerometer and EMG windows ending at each segment's end, and the segments.

    Returns ``acc (n_segments, 3, n_frames)``, ``emg (n_segments, n_channels, n_frames)``,
    ``segments``.
    """
    segs = trial.segments()
    acc = np.stack([acc_window(trial, s.stop, n_frames) for s in segs])
    emg = np.stack([emg_window(trial, s.stop, n_frames) for s in segs])
    return acc, emg, segs


#: Spacing of the "current sub-task" training windows, frames (20: 1 s; 10 gave no better
#: accuracy on subjects 1-2 for twice the training time).
CURRENT_STEP_FRAMES = 20


def current_windows(trial, n_frames: int = 100, step: int = CURRENT_STEP_FRAMES
                    ) -> tuple[np.ndarray, list[str]]:
    """Accelerometer windows ending every ``step`` frames, labelled by their last frame's sub-task.

    The windows end at frames ``n_frames, n_frames + step, ...`` (exclusive; only full
    windows, as the stream classifies only full windows). Returns ``acc (n, 3, n_frames)`` and
    the labels: what the ``"frames"`` tracker's classifier sees at every tick.
    """
    stops = range(n_frames, trial.n_frames + 1, int(step))
    if not stops:
        stops = [trial.n_frames]
    acc = np.stack([acc_window(trial, f, n_frames) for f in stops])
    return acc, [str(trial.subtask[f - 1]) for f in stops]


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


# ---------------------------------------------------------------------------- sub-task model
class FastSubtask:
    """A fitted SubtaskClassifier reduced to arrays: MiniRocket parameters + linear model.

    ``proba(windows)`` returns posteriors over ``labels`` (the ADL's sub-tasks in profile
    order; sub-tasks absent from training get probability 0).
    """

    _PARAM_KEYS = ("n_channels_per_combination", "channel_indices", "dilations",
                   "n_features_per_dilation", "biases")

    def __init__(self, labels, classes, parameters, mean, scale, coef, intercept,
                 features=("raw",), std_frames: int = 10, kind: str = "logistic",
                 temperature: float = 1.0) -> None:
        from shared_control.recognition import derived_channels

        self.features = tuple(str(f) for f in features)
        self.std_frames = int(std_frames)
        if kind not in ("logistic", "ridge"):
            raise ModelFormatError(f"unknown linear model kind {kind!r}")
        if not (np.isfinite(temperature) and temperature > 0):
            raise ModelFormatError(f"temperature must be positive, got {temperature!r}")
        self.kind = kind
        self.temperature = float(temperature)
        self._derive = derived_channels
        self.labels = tuple(labels)
        self.classes = tuple(str(c) for c in classes)
        self.parameters = tuple(np.ascontiguousarray(p) for p in parameters)
        self.mean = np.asarray(mean, dtype=np.float64)
        self.scale = np.asarray(scale, dtype=np.float64)
        self.coef = np.ascontiguousarray(coef, dtype=np.float64)
        self.intercept = np.asarray(intercept, dtype=np.float64)
        index = {s: i for i, s in enumerate(self.labels)}
        missing = [c for c in self.classes if c not in index]
        if missing:
            raise ModelFormatError(f"sub-task classifier classes {missing} not in {self.labels}")
        self._cols = np.array([index[c] for c in self.classes], dtype=np.intp)
        self._coef_t = np.ascontiguousarray(self.coef.T / self.scale[:, None])
        self._offset = self.intercept - (self.mean / self.scale) @ self.coef.T
        from aeon.transformations.collection.convolution_based import _minirocket as mr

        self._transform = mr._static_transform_multi
        self._indices = mr.MiniRocket._indices

    @classmethod
    def from_classifier(cls, clf, labels) -> FastSubtask:
        """The fast path of a fitted MiniRocket + logistic ``SubtaskClassifier``."""
        if clf.kernel != "minirocket":
            raise ValueError("the fast path supports the MiniRocket kernel only")
        feats = (clf.features,) if isinstance(clf.features, str) else tuple(clf.features)
        est = clf.estimator_
        return cls(labels, clf.classes_, clf.transformer_.parameters, clf.scaler_.mean_,
                   clf.scaler_.scale_, np.atleast_2d(est.coef_), np.atleast_1d(est.intercept_),
                   feats, clf.std_frames, clf.classifier, getattr(clf, "temperature_", 1.0))

    def transform(self, windows: np.ndarray) -> np.ndarray:
        """MiniRocket features of windows ``(n, 3, n_frames)`` (derived channels added)."""
        z = self._derive(np.asarray(windows, dtype=np.float64), self.features, self.std_frames)
        return self._kernel(z)

    def _kernel(self, z: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(z, dtype=np.float32)
        import numba

        prev = numba.get_num_threads()
        if prev != 1:
            # One window is too little work to share: thread start-up costs more than it saves.
            numba.set_num_threads(1)
        try:
            return self._transform(x, self.parameters, self._indices)
        finally:
            if prev != 1:
                numba.set_num_threads(prev)

    def proba(self, windows: np.ndarray) -> np.ndarray:
        """Posteriors ``(n, len(labels))`` of windows ``(n, 3, n_frames)``."""
        f = self.transform(windows).astype(np.float64)
        z = f @ self._coef_t + self._offset
        if z.shape[1] == 1:  # binary: one column for classes[1]
            z = np.concatenate([-z if self.kind == "ridge" else np.zeros_like(z), z], axis=1)
        p = _softmax(z / self.temperature)
        out = np.zeros((p.shape[0], len(self.labels)))
        out[:, self._cols] = p
        return out

    def to_state(self, prefix: str) -> tuple[dict, dict[str, np.ndarray]]:
        arrays = {f"{prefix}/{k}": v for k, v in zip(self._PARAM_KEYS, self.parameters,
                                                     strict=True)}
        arrays.update({f"{prefix}/mean": self.mean, f"{prefix}/scale": self.scale,
                       f"{prefix}/coef": self.coef, f"{prefix}/intercept": self.intercept})
        return {"labels": list(self.labels), "classes": list(self.classes),
                "features": list(self.features), "std_frames": self.std_frames,
                "kind": self.kind, "temperature": self.temperature}, arrays

    @classmethod
    def from_state(cls, prefix: str, meta: dict, arrays: dict) -> FastSubtask:
        params = tuple(_get(arrays, f"{prefix}/{k}") for k in cls._PARAM_KEYS)
        want = (np.int32, np.int32, np.int32, np.int32, np.float32)
        for k, p, dt in zip(cls._PARAM_KEYS, params, want, strict=True):
            if p.dtype != dt or p.ndim != 1:
                raise ModelFormatError(f"{prefix}/{k}: expected a 1-D {np.dtype(dt)} array")
        mean, scale = _get(arrays, f"{prefix}/mean"), _get(arrays, f"{prefix}/scale")
        coef, intercept = _get(arrays, f"{prefix}/coef"), _get(arrays, f"{prefix}/intercept")
        n_feat = coef.shape[-1] if coef.ndim == 2 else -1
        if not (mean.shape == scale.shape == (n_feat,) and intercept.shape == (coef.shape[0],)):
            raise ModelFormatError(f"{prefix}: linear model arrays have inconsistent shapes")
        if not np.all(scale > 0):
            raise ModelFormatError(f"{prefix}/scale: must be positive")
        return cls(meta["labels"], meta["classes"], params, mean, scale, coef, intercept,
                   meta["features"], meta["std_frames"], meta["kind"], meta["temperature"])


def fit_subtask(X: np.ndarray, y, labels, n_kernels: int, seed: int | None) -> FastSubtask:
    """``recognition.SubtaskClassifier`` (its defaults) on windows ``X``, as a fast path."""
    from shared_control.recognition import SubtaskClassifier

    clf = SubtaskClassifier(n_kernels=int(n_kernels), random_state=seed)
    return FastSubtask.from_classifier(clf.fit(X, np.asarray(y)), labels)


def _get(arrays: dict, key: str) -> np.ndarray:
    try:
        return arrays[key]
    except KeyError:
        raise ModelFormatError(f"arrays.npz: missing entry {key!r}") from None


# ------------------------------------------------------------------------------ EMG layer
class EmgStream:
    """Incremental EMG state: one spatial vector and n-gram count update per frame.

    The ADL query thresholds the maintained n-gram counts (no re-encoding); the last-repetition
    indicator goes through the recognizer's public ``predict_last_rep_proba`` on the buffered
    window (it encodes only the window's short tail, ``indicator_frames``).
    """

    def __init__(self, layers: RealLayers, window_frames: int) -> None:
        from shared_control.control._buffer import RingBuffer

        self.layers = layers
        self.encoder = layers.adl.classifier_.streaming_encoder(window_frames)
        self.frames = RingBuffer(window_frames, layers.n_emg_channels)

    def reset(self) -> None:
        self.encoder.reset()
        self.frames.clear()

    def push(self, frame: np.ndarray) -> None:
        self.encoder.push(frame)
        self.frames.push(frame)

    def adl_proba(self) -> np.ndarray:
        enc = self.encoder
        if enc.ready:
            vec = enc.window_vector()
        else:
            # A partial window (the controller's shortened warm-up): the majority of the
            # n-grams seen so far, the same bundling as a full window over fewer n-grams.
            from shared_control.recognition import _kernels

            n = enc.n_frames - enc.n + 1
            if n < 1:
                raise ValueError(f"only {enc.n_frames} EMG frames, an n-gram needs {enc.n}")
            vec = np.empty(enc.classifier.n_words_, dtype=np.uint64)
            _kernels.counts_majority(enc._counts, n, enc.classifier._window_tie, vec)
        return self.layers.adl.proba_encoded(vec[None, :])[0]

    def indicator_states(self, adl: str) -> np.ndarray:
        return indicator_states(self.layers.adl, self.frames.window().T, adl,
                                self.layers.profile.subtasks(adl))


#: Separator of the ADLRecognizer's prototype names ("adl::subtask", "subtask::0/1").
SEP = "::"


def indicator_states(rec, emg_window: np.ndarray, adl: str, labels) -> np.ndarray:
    """P(last repetition) of the segment ending with ``emg_window``, for every sub-task.

    Element ``i`` is ``rec.predict_last_rep_proba(emg_window, adl, subtask=labels[i])`` (0 for
    sub-tasks that never recur), computed with one encoding of the window's tail instead of
    one per sub-task: the per-state evidence the Bayesian filter needs.

    Parameters
    ----------
    rec : ADLRecognizer
    emg_window : (n_channels, n_frames) float
    adl : str
    labels : sequence of str
        The ADL's sub-tasks (profile order).
    """
    out = np.zeros(len(labels))
    ind = rec.indicators_.get(adl)
    if ind is None:
        return out
    tail = np.ascontiguousarray(emg_window[:, -int(rec.indicator_frames):])[None]
    encode = getattr(ind, "encode", None) or ind.transform  # renamed during development
    sims = ind.similarity_encoded(encode(tail))[0]
    names = [str(c).rsplit(SEP, 1) for c in ind.classes_]
    temp = float(rec.temperature)
    for i, lab in enumerate(labels):
        keep = np.array([nm[0] == lab for nm in names])
        if not keep.any():
            continue
        last = np.array([nm[-1] == "1" for nm in names])[keep]
        z = sims[keep] / temp
        e = np.exp(z - z.max())
        out[i] = float(e[last].sum() / e.sum())
    return out


_ENCODER_KEYS = ("channel_low_", "channel_high_", "channel_vectors_", "level_vectors_",
                 "_spatial_tie", "_window_tie")


def _hdc_state(clf, prefix: str, encoder: bool) -> tuple[dict, dict[str, np.ndarray]]:
    """Arrays of a fitted HDCClassifier (encoder optional) and its JSON metadata."""
    arrays = {}
    if encoder:
        arrays = {f"{prefix}/{k.strip('_')}": np.asarray(getattr(clf, k)) for k in _ENCODER_KEYS}
    mem = clf.memory_
    arrays[f"{prefix}/counts"] = np.asarray(mem.counts, dtype=np.int64)
    arrays[f"{prefix}/n_examples"] = np.asarray(clf.n_examples_, dtype=np.int64)
    arrays[f"{prefix}/memory_tie"] = np.asarray(mem._tie)
    meta = {"classes": [c.item() if isinstance(c, np.generic) else c for c in clf.classes_],
            "memory_classes": [int(k) for k in mem.classes],
            "params": {k: v for k, v in clf.get_params().items() if k != "random_state"}}
    return meta, arrays


def _hdc_restore(clf, prefix: str, meta: dict, arrays: dict, encoder_from=None) -> None:
    """Fill an unfitted HDCClassifier from :func:`_hdc_state` output (checks every array)."""
    clf._check_params()
    dim = int(clf.dim)
    if encoder_from is None:
        for k in ("channel_low_", "channel_high_"):
            v = _get(arrays, f"{prefix}/{k.strip('_')}")
            if v.dtype != np.float64 or v.ndim != 1 or not np.isfinite(v).all():
                raise ModelFormatError(f"{prefix}/{k.strip('_')}: expected finite 1-D float64")
            setattr(clf, k, np.ascontiguousarray(v))
        n_ch = clf.channel_low_.shape[0]
        if clf.channel_high_.shape != (n_ch,):
            raise ModelFormatError(f"{prefix}: channel ranges differ in length")
        for k, rows in (("channel_vectors_", n_ch), ("level_vectors_", int(clf.n_levels))):
            v = _get(arrays, f"{prefix}/{k.strip('_')}")
            hdc.check_hv(v, f"{prefix}/{k.strip('_')}", dim, 2)
            if v.shape[0] != rows:
                raise ModelFormatError(f"{prefix}/{k.strip('_')}: {v.shape[0]} rows, need {rows}")
            setattr(clf, k, np.ascontiguousarray(v))
        for k in ("_spatial_tie", "_window_tie"):
            v = _get(arrays, f"{prefix}/{k.strip('_')}")
            hdc.check_hv(v, f"{prefix}/{k.strip('_')}", dim, 1)
            setattr(clf, k, np.ascontiguousarray(v))
        span = clf.channel_high_ - clf.channel_low_
        clf._inv_span = np.where(span > 0, 1.0 / np.where(span > 0, span, 1.0), 0.0)
        clf._table = None
        clf._ensure_table()
        clf.n_channels_ = clf.n_features_in_ = n_ch
    else:
        for k in (*_ENCODER_KEYS, "_inv_span", "_table", "n_channels_", "n_features_in_"):
            setattr(clf, k, getattr(encoder_from, k))
    classes = list(meta["classes"])
    clf.classes_ = np.array(classes)
    mem_classes = [int(k) for k in meta["memory_classes"]]
    counts = _get(arrays, f"{prefix}/counts")
    n_ex = _get(arrays, f"{prefix}/n_examples")
    if counts.dtype != np.int64 or counts.shape != (len(mem_classes), dim):
        raise ModelFormatError(f"{prefix}/counts: expected int64 ({len(mem_classes)}, {dim})")
    if n_ex.shape != (len(classes),) or any(not 0 <= k < len(classes) for k in mem_classes):
        raise ModelFormatError(f"{prefix}: n_examples / memory classes do not match the classes")
    clf._start_memory()
    mem = clf.memory_
    mem.classes = mem_classes
    mem._index = {k: i for i, k in enumerate(mem_classes)}
    mem.counts = counts.copy()
    mem.n_examples = n_ex[mem_classes].astype(np.int64)
    mem._tie = hdc.check_hv(_get(arrays, f"{prefix}/memory_tie"), f"{prefix}/memory_tie", dim)
    mem._prototypes = None
    clf.n_examples_ = n_ex.astype(np.int64)


# ---------------------------------------------------------------------------------- layers
class RealLayers:
    """Fitted layers 1-3 with the surface the controller needs (see ``_layers.Layers``)."""

    def __init__(self, profile, adl, subtask: dict, intent, recall, durations: dict,
                 class_priors: dict, subtask_window_frames: int, loop_counts: dict) -> None:
        self.profile = profile
        self.adl = adl  # a fitted recognition.ADLRecognizer (ADL + last-repetition indicators)
        self.adls = tuple(str(c) for c in adl.classes_)
        self.n_emg_channels = int(adl.n_channels_)
        #: Frames the EMG encoder needs before its first (partial-window) answer.
        self.min_emg_frames = int(adl.classifier_.ngram)
        self.subtask = subtask
        self.intent = intent
        self.recall_model = recall
        self.durations = {a: np.asarray(v, dtype=np.float64) for a, v in durations.items()}
        self.class_priors = {a: np.asarray(v, dtype=np.float64) for a, v in class_priors.items()}
        self.subtask_window_frames = int(subtask_window_frames)
        self.loop_counts = {a: {k: [int(n) for n in v] for k, v in c.items()}
                            for a, c in loop_counts.items()}
        from shared_control.control._filter import LoopHazard

        self._hazards = {a: LoopHazard(profile.subtasks(a), profile.loops(a),
                                       self.loop_counts.get(a, {}))
                         for a in self.adls if profile.loops(a)}
        self._order: dict[str, np.ndarray] = {}
        for adl in self.adls:
            labels, _ = intent.transition_matrix(adl, 0.0)
            want = tuple(profile.subtasks(adl))
            if tuple(labels) != want:
                # The intent model orders labels by the vocabulary we gave it; re-index anyway
                # so a reordered model can never silently permute sub-tasks.
                pos = {s: i for i, s in enumerate(labels)}
                self._order[adl] = np.array([pos[s] for s in want], dtype=np.intp)

    def emg_stream(self, window_frames: int) -> EmgStream:
        return EmgStream(self, window_frames)

    def subtask_proba(self, adl: str, acc_window: np.ndarray) -> np.ndarray:
        return self.subtask[adl].proba(np.ascontiguousarray(acc_window.T)[None])[0]

    def class_prior(self, adl: str) -> np.ndarray:
        return self.class_priors[adl]

    def duration(self, adl: str) -> np.ndarray:
        return self.durations[adl]

    def _reorder(self, adl: str, v: np.ndarray) -> np.ndarray:
        o = self._order.get(adl)
        if o is None:
            return v
        return v[np.ix_(o, o)] if v.ndim == 2 else v[o]

    def initial(self, adl: str) -> np.ndarray:
        return self._reorder(adl, np.asarray(self.intent.initial_[adl], dtype=np.float64))

    def loop_hazard(self, adl: str):
        return self._hazards.get(adl)

    def indicator_prior(self, adl: str) -> np.ndarray:
        return self._reorder(adl, np.asarray(self.intent.indicator_prior_[adl], dtype=np.float64))

    def transition(self, adl: str, indicator: float) -> np.ndarray:
        _, m = self.intent.transition_matrix(adl, float(indicator))
        return self._reorder(adl, m)

    def recall(self, adl: str, subtask: str, force_state: str) -> tuple[str, float]:
        return self.recall_model.recall(adl, subtask, force_state)

    # ------------------------------------------------------------------ persistence
    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        rec = self.adl
        meta, arrays = _hdc_state(rec.classifier_, "adl", encoder=True)
        state: dict[str, Any] = {
            "adl": {"params": {k: v for k, v in rec.get_params().items() if k != "random_state"},
                    "classifier": meta, "n_channels": int(rec.n_channels_),
                    "recurrent": {a: list(v) for a, v in rec.recurrent_.items()},
                    "indicators": {}},
            "subtask": {},
            "intent": self.intent.to_dict(),
            "durations": {a: v.tolist() for a, v in self.durations.items()},
            "class_priors": {a: v.tolist() for a, v in self.class_priors.items()},
            "subtask_window_frames": self.subtask_window_frames,
            "loop_counts": self.loop_counts,
        }
        for i, (adl, ind) in enumerate(rec.indicators_.items()):
            m, arr = _hdc_state(ind, f"indicator{i}", encoder=False)
            state["adl"]["indicators"][adl] = {"key": f"indicator{i}", **m}
            arrays.update(arr)
        for i, (adl, sub) in enumerate(self.subtask.items()):
            m, arr = sub.to_state(f"subtask{i}")
            state["subtask"][adl] = {"key": f"subtask{i}", **m}
            arrays.update(arr)
        for k, v in self.recall_model.to_arrays().items():
            arrays[f"recall/{k}"] = v
        return state, arrays

    @classmethod
    def from_state(cls, profile, state: dict, arrays: dict) -> RealLayers:
        from shared_control.intent import IntentModel
        from shared_control.recall import ReactiveRecall
        from shared_control.recognition import ADLRecognizer, HDCClassifier

        try:
            a = state["adl"]
            rec = ADLRecognizer(**a["params"])
            rec._check_params()
            clf = HDCClassifier(**a["classifier"]["params"])
            _hdc_restore(clf, "adl", a["classifier"], arrays)
            rec.classifier_ = clf
            rec.prototype_adl_ = np.array([str(c).split(SEP)[0] for c in clf.classes_])
            rec.classes_ = np.unique(rec.prototype_adl_)
            rec._proto_index = np.searchsorted(rec.classes_, rec.prototype_adl_)
            rec.n_channels_ = int(a["n_channels"])
            rec.recurrent_ = {k: tuple(v) for k, v in a["recurrent"].items()}
            rec.indicators_ = {}
            for adl, m in a["indicators"].items():
                ind = HDCClassifier(**m["params"])
                _hdc_restore(ind, m["key"], m, arrays, encoder_from=clf)
                rec.indicators_[adl] = ind
            subtask = {adl: FastSubtask.from_state(m["key"], m, arrays)
                       for adl, m in state["subtask"].items()}
            intent = IntentModel.from_dict(state["intent"])
            rec_arrays = {k[len("recall/"):]: v for k, v in arrays.items()
                          if k.startswith("recall/")}
            recall = ReactiveRecall.from_arrays(rec_arrays, source="arrays.npz (recall)")
            layers = cls(profile, rec, subtask, intent, recall, state["durations"],
                         state["class_priors"], state["subtask_window_frames"],
                         state["loop_counts"])
        except ModelFormatError:
            raise
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise ModelFormatError(f"saved controller layers are malformed: {exc!r}") from None
        for adl in layers.adls:
            n = len(profile.subtasks(adl))
            if adl not in layers.subtask or len(layers.durations.get(adl, ())) != n or len(
                    layers.class_priors.get(adl, ())) != n:
                raise ModelFormatError(f"saved controller: layers of ADL {adl!r} are incomplete")
        return layers


# ------------------------------------------------------------------------------------ fit
def _check_dataset(dataset, profile) -> None:
    from shared_control.errors import DataFormatError

    trials = list(getattr(dataset, "trials", dataset))
    if not trials:
        raise DataFormatError("dataset has no trials to fit the controller on")
    known = set(profile.adls)
    for t in trials:
        if t.adl not in known:
            raise DataFormatError(f"trial {t.subject}/{t.adl}/{t.trial}: ADL {t.adl!r} is not "
                                  f"in profile {profile.name!r}")
        subs = set(profile.subtasks(t.adl))
        bad = sorted({str(s) for s in np.unique(t.subtask)} - subs)
        if bad:
            raise DataFormatError(f"trial {t.subject}/{t.adl}/{t.trial}: sub-tasks {bad} are not "
                                  f"in the profile's {t.adl!r}")


def fit_layers(ctrl, dataset, adl_rec=None, subtask_models=None, recall=None) -> RealLayers:
    """Train every layer of the controller ``ctrl`` on ``dataset``.

    ``adl_rec`` (an ADLRecognizer), ``subtask_models`` (dict by ADL of :class:`FastSubtask`)
    and ``recall`` may be given already fitted (experiments reuse them within a fold).
    """
    from shared_control._rng import as_generator
    from shared_control.intent import IntentModel
    from shared_control.recall import ReactiveRecall

    profile = ctrl.profile
    _check_dataset(dataset, profile)
    trials = list(dataset.trials)
    gen = as_generator(ctrl.random_state)
    seeds = [int(s) for s in gen.integers(0, 2**31 - 1, size=4)]
    w = int(ctrl.window_frames)
    if adl_rec is None:
        from shared_control.recognition import ADLRecognizer

        adl_rec = ADLRecognizer(dim=int(ctrl.dim), window_frames=w,
                            step_frames=int(ctrl.adl_every_frames), random_state=seeds[0])
        adl_rec.fit(trials)

    frames = getattr(ctrl, "tracking", "segments") == "frames"
    by_adl: dict[str, list] = {}
    for t in trials:
        by_adl.setdefault(t.adl, []).append(t)
    subtask: dict[str, FastSubtask] = dict(subtask_models or {})
    durations: dict[str, list[float]] = {}
    priors: dict[str, list[float]] = {}
    for adl, ts in by_adl.items():
        labels = tuple(profile.subtasks(adl))
        acc, y = [], []
        length = {s: [] for s in labels}
        for t in ts:
            a, _, segs = segment_windows(t, w)
            if frames:
                a, lab = current_windows(t, w, CURRENT_STEP_FRAMES)
                y += lab
            else:
                y += [s.label for s in segs]
            acc.append(a)
            for s in segs:
                length[s.label].append(s.stop - s.start)
        acc_x = np.concatenate(acc)
        y_arr = np.array(y, dtype=object)
        if adl not in subtask:
            if len(set(y)) < 2:
                raise ValueError(f"ADL {adl!r}: need at least two sub-tasks in training")
            subtask[adl] = fit_subtask(acc_x, y_arr, labels, int(ctrl.n_kernels), seeds[1])
        overall = float(np.mean([v for vs in length.values() for v in vs]))
        durations[adl] = [float(np.mean(length[s])) if length[s] else overall for s in labels]
        counts = np.array([y.count(s) for s in labels], dtype=np.float64)
        priors[adl] = (counts / counts.sum()).tolist()

    loop_counts = {adl: {loop.last: [seq.count(loop.last) for a, seq in dataset.sequences()
                                     if a == adl] for loop in profile.loops(adl)}
                   for adl in by_adl}
    intent = IntentModel(alpha=0.1).fit(
        dataset.sequences(), dataset.indicators(),
        labels={a: profile.subtasks(a) for a in by_adl},
    )
    if recall is None:
        recall = ReactiveRecall(variant=ctrl.recall_variant, dim=int(ctrl.dim),
                                random_state=seeds[3]).fit(profile)
    return RealLayers(profile, adl_rec, subtask, intent, recall, durations, priors, w,
                      loop_counts)
