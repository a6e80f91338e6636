"""HDC classifier of multichannel time series: spatial + temporal (n-gram) encoder, prototypes.

Encoding of one window ``x`` of shape ``(n_channels, n_frames)``:

1. Quantise: channel ``c``'s value ``v`` goes to level
   ``floor(clip((v - low_c) / (high_c - low_c), 0, 1) * (n_levels - 1) + 0.5)``, where
   ``low_c`` / ``high_c`` are the ``clip_quantile`` / ``1 - clip_quantile`` quantiles of channel
   ``c`` over every training frame (``clip_quantile=0`` gives min / max). A channel that was flat
   in training maps every value to level 0.
2. Spatial vector of frame ``t``: majority over channels of ``channel_c XOR level(v_tc)``
   (ties, possible with an even channel count, take the bits of a fixed random vector).
3. N-gram ``g_t = rho^(N-1)(s_t) XOR rho^(N-2)(s_(t+1)) XOR ... XOR s_(t+N-1)`` with ``rho`` the
   cyclic rotation by one bit over D bits (:func:`shared_control.hdc.permute` with shift 1).
4. Window vector: majority of its ``n_frames - N + 1`` n-grams (ties from a fixed random vector).

Class prototypes are the majority of their windows' vectors (:class:`hdc.AssociativeMemory`,
which keeps integer bit counts, so :meth:`HDCClassifier.partial_fit` adds examples without
re-encoding old ones). Prediction is the prototype of highest Hamming similarity.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, column_or_1d

from shared_control import hdc
from shared_control._rng import as_generator
from shared_control.errors import ModelFormatError, UnknownLabelError
from shared_control.recognition import _kernels
from shared_control.recognition._persist import (
    check_hv_array,
    check_params,
    labels_from_meta,
    labels_to_meta,
)
from shared_control.recognition._validation import check_int, check_panel, check_real
from shared_control.state import check_array, check_field, check_keys, check_type, nest, unnest

__all__ = ["HDCClassifier", "StreamingEncoder"]


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def _check_labels(y, n: int) -> np.ndarray:
    if y is None:
        raise ValueError("HDCClassifier requires y to be passed, but the target y is None")
    y = column_or_1d(y, warn=True)
    if y.shape[0] != n:
        raise ValueError(f"X has {n} cases but y has {y.shape[0]} labels")
    if y.dtype == object:
        for v in y:
            if v is None or (isinstance(v, float) and not np.isfinite(v)):
                raise ValueError(f"y contains an invalid label {v!r}")
    check_classification_targets(y)
    return y


class HDCClassifier(ClassifierMixin, BaseEstimator):
    """Hyperdimensional classifier of windows ``(n_cases, n_channels, n_frames)``.

    Parameters
    ----------
    dim : int, default=10_000
        Hypervector dimension D (bits).
    n_levels : int, default=21
        Quantisation levels of a channel value.
    ngram : int, default=3
        N-gram length N in frames; windows must have at least N frames.
    clip_quantile : float, default=0.01
        Per-channel value range learned in ``fit``: the ``q`` and ``1 - q`` quantiles of the
        training frames (0 means min and max). Values outside clip to the end levels.
    temperature : float, default=0.01
        Softmax temperature on the similarities for :meth:`predict_proba`.
    missing_value : float or None, default=None
        A value that marks a dead channel (e.g. ``0.0`` for EMG MAV, which is never exactly
        zero on a live electrode): such channels are left out of that frame's spatial majority
        instead of voting for the lowest level. None: every value is data.
    random_state : None, int, Generator or RandomState
        Seeds the channel, level and tie-break vectors.

    Attributes
    ----------
    classes_ : ndarray
        Sorted class labels (or the ``classes`` given to the first ``partial_fit``).
    n_channels_ : int
    channel_low_, channel_high_ : (n_channels,) float64
        The learned value range of each channel.
    channel_vectors_ : (n_channels, n_words) uint64
    level_vectors_ : (n_levels, n_words) uint64
    memory_ : shared_control.hdc.AssociativeMemory
        Keyed by class index into ``classes_``.
    n_examples_ : (n_classes,) int64
        Training windows seen per class.
    """

    def __init__(self, dim: int = 10_000, n_levels: int = 21, ngram: int = 3,
                 clip_quantile: float = 0.01, temperature: float = 0.01,
                 missing_value: float | None = None, random_state=None) -> None:
        self.dim = dim
        self.missing_value = missing_value
        self.n_levels = n_levels
        self.ngram = ngram
        self.clip_quantile = clip_quantile
        self.temperature = temperature
        self.random_state = random_state

    # ----------------------------------------------------------------- parameters and encoder
    def _check_params(self) -> None:
        check_int(self.dim, "dim", 1)
        check_int(self.n_levels, "n_levels", 2)
        check_int(self.ngram, "ngram", 1)
        check_real(self.clip_quantile, "clip_quantile", 0.0, 0.49)
        check_real(self.temperature, "temperature", 0.0, low_open=True)
        if self.missing_value is not None:
            check_real(self.missing_value, "missing_value")

    def init_encoder(self, frames: np.ndarray) -> HDCClassifier:
        """Draw the item memories and learn the per-channel value range from training frames.

        Parameters
        ----------
        frames : (n_frames, n_channels) float
            Every training frame (all windows stacked along time).
        """
        self._check_params()
        frames = np.asarray(frames, dtype=np.float64)
        if frames.ndim != 2 or frames.shape[0] == 0 or frames.shape[1] == 0:
            raise ValueError(f"frames must be (n_frames, n_channels), got shape {frames.shape}")
        if not np.isfinite(frames).all():
            raise ValueError("training frames contain NaN or infinite values")
        dim = int(self.dim)
        n_ch = frames.shape[1]
        gen = as_generator(self.random_state)
        q = float(self.clip_quantile)
        if self.missing_value is not None:
            # dead-channel readings do not count towards the value range
            data = np.where(frames == float(self.missing_value), np.nan, frames)
            empty = np.isnan(data).all(axis=0)
            data[:, empty] = 0.0
        else:
            data = frames
        if q > 0:
            low, high = np.nanquantile(data, [q, 1.0 - q], axis=0)
        else:
            low, high = np.nanmin(data, axis=0), np.nanmax(data, axis=0)
        span = high - low
        self.channel_low_ = np.ascontiguousarray(low, dtype=np.float64)
        self.channel_high_ = np.ascontiguousarray(high, dtype=np.float64)
        self._inv_span = np.where(span > 0, 1.0 / np.where(span > 0, span, 1.0), 0.0)
        self.channel_vectors_ = hdc.random(n_ch, dim, gen)
        self.level_vectors_ = hdc.LevelMemory(int(self.n_levels), dim, random_state=gen).vectors
        self._table = np.ascontiguousarray(
            self.channel_vectors_[:, None, :] ^ self.level_vectors_[None, :, :]
        )
        ties = hdc.random(2, dim, gen)
        self._spatial_tie, self._window_tie = ties[0].copy(), ties[1].copy()
        self.n_channels_ = n_ch
        self.n_features_in_ = n_ch
        return self

    def _ensure_table(self) -> None:
        # Rebuilt after unpickling / loading without the derived table.
        if getattr(self, "_table", None) is None:
            self._table = np.ascontiguousarray(
                self.channel_vectors_[:, None, :] ^ self.level_vectors_[None, :, :]
            )

    def _missing(self) -> tuple[bool, float]:
        mv = self.missing_value
        return (False, 0.0) if mv is None else (True, float(mv))

    @property
    def n_words_(self) -> int:
        """Words per hypervector."""
        return hdc.n_words(int(self.dim))

    def encode_frames(self, frames: np.ndarray) -> np.ndarray:
        """Spatial hypervectors of consecutive frames.

        Parameters
        ----------
        frames : (n_frames, n_channels) float, finite

        Returns
        -------
        (n_frames, n_words) uint64
        """
        self._ensure_table()
        frames = np.ascontiguousarray(frames, dtype=np.float64)
        levels = np.empty(frames.shape, dtype=np.intp)
        use, miss = self._missing()
        _kernels.quantize_frames(frames, self.channel_low_, self._inv_span, int(self.n_levels),
                                 use, miss, levels)
        out = np.empty((frames.shape[0], self.n_words_), dtype=np.uint64)
        _kernels.spatial_encode(levels, self._table, self._spatial_tie, out)
        return out

    def ngrams(self, spatial: np.ndarray) -> np.ndarray:
        """N-gram hypervectors ``(n_frames - ngram + 1, n_words)`` of consecutive spatial ones."""
        n = int(self.ngram)
        if spatial.shape[0] < n:
            raise ValueError(f"need at least ngram={n} frames, got {spatial.shape[0]}")
        out = np.empty((spatial.shape[0] - n + 1, spatial.shape[1]), dtype=np.uint64)
        _kernels.ngrams(np.ascontiguousarray(spatial), n, int(self.dim), out)
        return out

    def bundle_windows(self, ngrams: np.ndarray, starts, n_ngrams: int) -> np.ndarray:
        """Window vectors: majority of ``ngrams[s : s + n_ngrams]`` for each start ``s``."""
        starts = np.ascontiguousarray(starts, dtype=np.intp)
        if starts.size and (starts.min() < 0 or starts.max() + n_ngrams > ngrams.shape[0]):
            raise ValueError("window starts run past the encoded sequence")
        out = np.empty((starts.shape[0], ngrams.shape[1]), dtype=np.uint64)
        _kernels.window_majority(np.ascontiguousarray(ngrams), starts, int(n_ngrams),
                                 self._window_tie, out)
        return out

    def encode_sequence(self, frames: np.ndarray, window_frames: int, step_frames: int,
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Window vectors of a long recording, encoding each frame only once.

        Parameters
        ----------
        frames : (n_frames, n_channels) float
        window_frames, step_frames : int
            Window length and shift (frames); windows start at 0, step, 2 step, ... and must
            lie inside the recording.

        Returns
        -------
        vectors : (n_windows, n_words) uint64
        starts : (n_windows,) intp
            First frame of each window.
        """
        check_is_fitted(self, "channel_vectors_")
        frames = self._check_frames(frames)
        if window_frames < int(self.ngram):
            raise ValueError(f"window_frames={window_frames} is shorter than ngram={self.ngram}")
        starts = np.arange(0, frames.shape[0] - window_frames + 1, step_frames, dtype=np.intp)
        if starts.size == 0:
            return np.empty((0, self.n_words_), dtype=np.uint64), starts
        g = self.ngrams(self.encode_frames(frames))
        return self.bundle_windows(g, starts, window_frames - int(self.ngram) + 1), starts

    def _check_frames(self, frames) -> np.ndarray:
        frames = np.asarray(frames, dtype=np.float64)
        if frames.ndim != 2:
            raise ValueError(f"frames must be (n_frames, n_channels), got shape {frames.shape}")
        if frames.shape[1] != self.n_channels_:
            raise ValueError(
                f"frames have {frames.shape[1]} channels, but the model was fitted with "
                f"{self.n_channels_}"
            )
        if not np.isfinite(frames).all():
            t = int(np.argwhere(~np.isfinite(frames))[0, 0])
            raise ValueError(f"frames contain NaN or infinite values (first at frame {t})")
        return frames

    def encode(self, X) -> np.ndarray:
        """Window hypervectors ``(n_cases, n_words)`` of ``(n_cases, n_channels, n_frames)``."""
        check_is_fitted(self, "channel_vectors_")
        X = check_panel(X, "X", self.n_channels_, int(self.ngram))
        return self._transform(X)

    def _transform(self, X: np.ndarray) -> np.ndarray:
        n, c, t = X.shape
        frames = np.ascontiguousarray(X.transpose(0, 2, 1).reshape(n * t, c))
        spatial = self.encode_frames(frames).reshape(n, t, -1)
        m = t - int(self.ngram) + 1
        out = np.empty((n, self.n_words_), dtype=np.uint64)
        zero = np.zeros(1, dtype=np.intp)
        for i in range(n):
            out[i] = self.bundle_windows(self.ngrams(spatial[i]), zero, m)[0]
        return out

    # ------------------------------------------------------------------------------ training
    def fit(self, X, y) -> HDCClassifier:
        """Learn the value range, draw the item memories and build one prototype per class.

        Parameters
        ----------
        X : (n_cases, n_channels, n_frames) float
        y : (n_cases,) labels
        """
        self._check_params()
        X = check_panel(X, "X", None, int(self.ngram))
        y = _check_labels(y, X.shape[0])
        for attr in ("classes_", "memory_"):
            if hasattr(self, attr):
                delattr(self, attr)
        self.init_encoder(X.transpose(0, 2, 1).reshape(-1, X.shape[1]))
        self.classes_ = np.unique(y)
        self._start_memory()
        self.add_encoded(self._transform(X), y)
        return self

    def _start_memory(self) -> None:
        self.memory_ = hdc.AssociativeMemory(int(self.dim), random_state=self._window_tie[0])
        self.n_examples_ = np.zeros(len(self.classes_), dtype=np.int64)

    def partial_fit(self, X, y, classes=None) -> HDCClassifier:
        """Add training windows to the prototypes without revisiting earlier data.

        The first call (on an unfitted model) learns the value range from this batch and fixes
        the label set: ``classes`` if given, else the labels of ``y``. Later calls keep the
        encoder unchanged and raise :class:`UnknownLabelError` for labels outside ``classes_``.
        """
        if not hasattr(self, "memory_"):
            self._check_params()
            X = check_panel(X, "X", None, int(self.ngram))
            y = _check_labels(y, X.shape[0])
            self.init_encoder(X.transpose(0, 2, 1).reshape(-1, X.shape[1]))
            self.classes_ = np.unique(y if classes is None else np.asarray(classes))
            self._start_memory()
        else:
            X = check_panel(X, "X", self.n_channels_, int(self.ngram))
            y = _check_labels(y, X.shape[0])
            if classes is not None and not np.array_equal(np.unique(classes), self.classes_):
                raise ValueError(
                    f"classes={list(np.unique(classes))} differs from classes_ of the first "
                    f"partial_fit call {list(self.classes_)}"
                )
        self.add_encoded(self._transform(X), y)
        return self

    def add_encoded(self, vectors: np.ndarray, y) -> None:
        """Add already encoded window vectors ``(n, n_words)`` with labels ``y`` to the memory."""
        y = _check_labels(y, vectors.shape[0])
        idx = np.searchsorted(self.classes_, y)
        idx = np.clip(idx, 0, len(self.classes_) - 1)
        bad = self.classes_[idx] != y
        if bad.any():
            raise UnknownLabelError(
                f"unknown label(s) {sorted({str(v) for v in y[bad]})}; "
                f"known: {[str(c) for c in self.classes_]}"
            )
        for k in np.unique(idx):
            self.memory_.add(int(k), vectors[idx == k])
            self.n_examples_[k] += int(np.sum(idx == k))

    # ---------------------------------------------------------------------------- prediction
    def similarity_encoded(self, vectors: np.ndarray) -> np.ndarray:
        """Similarity ``(n, n_classes)`` of window vectors to each prototype, ``classes_`` order.

        A class without any example yet gets similarity 0 (it can never win).
        """
        check_is_fitted(self, "memory_")
        sims_am = self.memory_.similarity(np.atleast_2d(vectors))
        out = np.zeros((sims_am.shape[0], len(self.classes_)))
        out[:, np.asarray(self.memory_.classes, dtype=np.intp)] = sims_am
        return out

    def similarity(self, X) -> np.ndarray:
        """Similarity (1 - normalised Hamming distance) of windows to each class prototype."""
        return self.similarity_encoded(self.encode(X))

    def decision_function(self, X) -> np.ndarray:
        """Similarities ``(n_cases, n_classes)``; for two classes ``sim[:, 1] - sim[:, 0]``."""
        check_is_fitted(self, "memory_")
        s = self.similarity(X)
        return s[:, 1] - s[:, 0] if len(self.classes_) == 2 else s

    def predict_proba(self, X) -> np.ndarray:
        """``softmax(similarity / temperature)`` over classes, ordered by ``classes_``."""
        return self.proba_encoded(self.encode(X))

    def proba_encoded(self, vectors: np.ndarray) -> np.ndarray:
        """:meth:`predict_proba` of encoded window vectors."""
        return _softmax(self.similarity_encoded(vectors) / float(self.temperature))

    def predict(self, X) -> np.ndarray:
        """Label of the nearest prototype for each window."""
        check_is_fitted(self, "memory_")
        return self.classes_[np.argmax(self.similarity(X), axis=1)]

    def predict_encoded(self, vectors: np.ndarray) -> np.ndarray:
        """Labels of already encoded window vectors."""
        check_is_fitted(self, "memory_")
        return self.classes_[np.argmax(self.similarity_encoded(vectors), axis=1)]

    def streaming_encoder(self, window_frames: int) -> StreamingEncoder:
        """A frame-by-frame encoder that keeps the bundle of the last ``window_frames`` frames."""
        check_is_fitted(self, "memory_")
        return StreamingEncoder(self, window_frames)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        tags.input_tags.two_d_array = False
        return tags

    # --------------------------------------------------------------------------- persistence
    def _adopt_encoder(self, other: HDCClassifier) -> None:
        # Share (not copy) the item memories and value range of another fitted classifier.
        for a in _ENCODER_ATTRS:
            setattr(self, a, getattr(other, a))

    def to_state(self, *, include_encoder: bool = True) -> tuple[dict, dict[str, np.ndarray]]:
        """The fitted model as JSON-able metadata and plain arrays (see :meth:`from_state`).

        Parameters
        ----------
        include_encoder : bool, default=True
            Store the encoder (value range, item memories, tie vectors). False stores the
            prototypes only, for a classifier that shares another one's encoder (the
            :class:`ADLRecognizer` indicators); restore it with ``encoder_from``.

        Returns
        -------
        meta : dict
            ``type``, ``version``, ``params`` (every constructor parameter but
            ``random_state``), ``classes``, ``n_channels``, ``encoder`` (``"own"`` or
            ``"shared"``) and the nested ``memory`` state.
        arrays : dict of str to ndarray
            ``n_examples`` int64 and ``memory/*``; with the encoder also ``channel_low``,
            ``channel_high`` float64 ``(n_channels,)``, ``channel_vectors`` uint64
            ``(n_channels, n_words)``, ``level_vectors`` uint64 ``(n_levels, n_words)``,
            ``spatial_tie``, ``window_tie`` uint64 ``(n_words,)``.
        """
        check_is_fitted(self, "memory_")
        meta: dict = {"type": "HDCClassifier", "version": _STATE_VERSION,
                      "params": {k: getattr(self, k) for k in _PARAM_KINDS},
                      "classes": labels_to_meta(self.classes_),
                      "n_channels": int(self.n_channels_),
                      "encoder": "own" if include_encoder else "shared"}
        arrays = {"n_examples": np.asarray(self.n_examples_, dtype=np.int64).copy()}
        if include_encoder:
            arrays.update(channel_low=self.channel_low_.copy(),
                          channel_high=self.channel_high_.copy(),
                          channel_vectors=self.channel_vectors_.copy(),
                          level_vectors=self.level_vectors_.copy(),
                          spatial_tie=self._spatial_tie.copy(),
                          window_tie=self._window_tie.copy())
        m, a = nest("memory", *self.memory_.to_state())
        meta.update(m)
        arrays.update(a)
        return meta, arrays

    @classmethod
    def from_state(cls, meta: dict, arrays: dict[str, np.ndarray], *,
                   encoder_from: HDCClassifier | None = None) -> HDCClassifier:
        """Rebuild a fitted classifier from :meth:`to_state` output, checking every field.

        Parameters
        ----------
        meta, arrays
            The state.
        encoder_from : HDCClassifier, optional
            The fitted classifier whose encoder a state saved with ``include_encoder=False``
            shares (required for such a state, refused for one with its own encoder).

        Raises
        ------
        ModelFormatError
            Naming the field or array that is missing, mistyped, out of range, of the wrong
            shape, non-finite or inconsistent with the others.
        """
        check_type(meta, "HDCClassifier", (_STATE_VERSION,))
        check_keys(meta, ("params", "classes", "n_channels", "encoder", "memory"))
        clf = check_params(meta, cls, _PARAM_KINDS)
        dim, n_levels = int(clf.dim), int(clf.n_levels)
        classes = labels_from_meta(meta, "classes")
        n_ch = check_field(meta, "n_channels", int, low=1)
        kind = check_field(meta, "encoder", str, choices=("own", "shared"))
        if kind == "shared":
            if encoder_from is None:
                raise ModelFormatError("state field 'encoder': this classifier shares another "
                                       "one's encoder; pass encoder_from")
            check_is_fitted(encoder_from, "channel_vectors_")
            for k in ("dim", "n_levels", "clip_quantile", "missing_value"):
                if getattr(encoder_from, k) != getattr(clf, k):
                    raise ModelFormatError(f"state field 'params': {k}={getattr(clf, k)!r} "
                                           "differs from the shared encoder's "
                                           f"{getattr(encoder_from, k)!r}")
            if int(encoder_from.n_channels_) != n_ch:
                raise ModelFormatError(f"state field 'n_channels': {n_ch}, the shared encoder "
                                       f"has {encoder_from.n_channels_}")
            clf._adopt_encoder(encoder_from)
        else:
            if encoder_from is not None:
                raise ModelFormatError("state field 'encoder': the state has its own encoder")
            low = check_array(arrays, "channel_low", dtype=np.float64, shape=(n_ch,),
                              finite=True)
            high = check_array(arrays, "channel_high", dtype=np.float64, shape=(n_ch,),
                               finite=True)
            if np.any(high < low):
                raise ModelFormatError("array 'channel_high': below channel_low")
            clf.channel_low_ = np.ascontiguousarray(low, dtype=np.float64).copy()
            clf.channel_high_ = np.ascontiguousarray(high, dtype=np.float64).copy()
            span = clf.channel_high_ - clf.channel_low_
            clf._inv_span = np.where(span > 0, 1.0 / np.where(span > 0, span, 1.0), 0.0)
            if not np.isfinite(clf._inv_span).all():
                raise ModelFormatError("array 'channel_high': value range too small")
            clf.channel_vectors_ = check_hv_array(arrays, "channel_vectors", dim, n_ch).copy()
            clf.level_vectors_ = check_hv_array(arrays, "level_vectors", dim, n_levels).copy()
            clf._spatial_tie = check_hv_array(arrays, "spatial_tie", dim).copy()
            clf._window_tie = check_hv_array(arrays, "window_tie", dim).copy()
            clf._table = None
            clf._ensure_table()
            clf.n_channels_ = clf.n_features_in_ = n_ch
        if classes.size > 1 and not np.all(classes[:-1] < classes[1:]):
            raise ModelFormatError("state field 'classes': labels must be sorted")
        k = len(classes)
        n_ex = check_array(arrays, "n_examples", dtype=np.int64, shape=(k,), low=0)
        memory = hdc.AssociativeMemory.from_state(*unnest("memory", meta, arrays))
        if memory.dim != dim:
            raise ModelFormatError(f"state field 'memory/dim': {memory.dim}, expected {dim}")
        keys = list(memory.classes)
        if not keys or any(not isinstance(c, int) or not 0 <= c < k for c in keys):
            raise ModelFormatError(f"state field 'memory/classes': expected class indices in "
                                   f"[0, {k}), at least one, got {keys}")
        if not np.array_equal(memory.n_examples, n_ex[keys]) or np.any(
                np.delete(n_ex, keys) != 0):
            raise ModelFormatError("array 'n_examples': does not match the memory's counts")
        clf.classes_ = classes
        clf.memory_ = memory
        clf.n_examples_ = n_ex.astype(np.int64).copy()
        return clf


_STATE_VERSION = 1
#: Constructor parameters stored in a state (``random_state`` only draws the vectors in fit).
_PARAM_KINDS = {"dim": int, "n_levels": int, "ngram": int, "clip_quantile": float,
                "temperature": float, "missing_value": (float, type(None))}
_ENCODER_ATTRS = ("channel_low_", "channel_high_", "_inv_span", "channel_vectors_",
                  "level_vectors_", "_table", "_spatial_tie", "_window_tie", "n_channels_",
                  "n_features_in_")


class StreamingEncoder:
    """Incremental window encoding for the controller: one frame in, O(D) work.

    Keeps a ring of the last ``ngram`` spatial vectors, a ring of the n-grams of the current
    window and the integer bit counts of those n-grams: each new frame adds its n-gram and
    subtracts the one leaving the window, so the window vector (the majority of the counts)
    equals :meth:`HDCClassifier.encode` of the last ``window_frames`` frames.

    Parameters
    ----------
    classifier : HDCClassifier
        A fitted classifier.
    window_frames : int
        Window length (frames), at least the classifier's ``ngram``.
    """

    def __init__(self, classifier: HDCClassifier, window_frames: int) -> None:
        check_is_fitted(classifier, "channel_vectors_")
        classifier._ensure_table()
        self.classifier = classifier
        self.window_frames = check_int(window_frames, "window_frames", int(classifier.ngram))
        self.n = int(classifier.ngram)
        self.dim = int(classifier.dim)
        nw = classifier.n_words_
        self.n_ngrams = self.window_frames - self.n + 1
        self._spatial = np.zeros((self.n, nw), dtype=np.uint64)
        self._grams = np.zeros((self.n_ngrams, nw), dtype=np.uint64)
        self._counts = np.zeros(self.dim, dtype=np.int32)
        self._tmp = np.empty((2, nw), dtype=np.uint64)
        self.reset()

    def reset(self) -> None:
        """Forget every frame pushed so far."""
        self.n_frames = 0
        self._counts[:] = 0

    @property
    def ready(self) -> bool:
        """Whether a full window of frames has been pushed."""
        return self.n_frames >= self.window_frames

    def push(self, frame) -> np.ndarray:
        """Encode one frame ``(n_channels,)`` and update the window; returns its spatial vector.

        Raises
        ------
        ValueError
            For a frame of the wrong shape or with NaN / infinite values.
        """
        clf = self.classifier
        f = np.asarray(frame, dtype=np.float64)
        if f.shape != (clf.n_channels_,):
            raise ValueError(f"frame must have shape ({clf.n_channels_},), got {f.shape}")
        if not np.isfinite(f).all():
            raise ValueError(f"frame {self.n_frames} contains NaN or infinite values")
        slot = self.n_frames % self.n
        use, miss = clf._missing()
        _kernels.encode_frame(f, clf.channel_low_, clf._inv_span, int(clf.n_levels), use, miss,
                              clf._table, clf._spatial_tie, self._spatial[slot])
        self.n_frames += 1
        if self.n_frames >= self.n:
            k = self.n_frames - self.n  # index of this n-gram since the start
            gslot = k % self.n_ngrams
            new = self._tmp[0]
            _kernels.ngram_ring(self._spatial, self.n_frames % self.n, self.dim, new)
            if k >= self.n_ngrams:
                _kernels.swap_bits(self._counts, self._grams[gslot], new)
            else:
                _kernels.add_bits(self._counts, new, 1)
            self._grams[gslot] = new
        return self._spatial[slot]

    def window_vector(self) -> np.ndarray:
        """The current window's hypervector ``(n_words,)`` (needs :attr:`ready`)."""
        if not self.ready:
            raise ValueError(
                f"only {self.n_frames} frames pushed, a window needs {self.window_frames}"
            )
        out = np.empty(self.classifier.n_words_, dtype=np.uint64)
        _kernels.counts_majority(self._counts, self.n_ngrams, self.classifier._window_tie, out)
        return out

    def partial_vector(self) -> np.ndarray:
        """The window vector so far ``(n_words,)``: the majority of the n-grams pushed.

        Equals :meth:`window_vector` once the window is full; before that it bundles the
        ``n_frames - ngram + 1`` n-grams seen since :meth:`reset` (the same majority over
        fewer n-grams, ties from the same vector).

        Raises
        ------
        ValueError
            Before the first n-gram (fewer than ``ngram`` frames pushed).
        """
        if self.ready:
            return self.window_vector()
        m = self.n_frames - self.n + 1
        if m < 1:
            raise ValueError(f"only {self.n_frames} frames pushed, an n-gram needs {self.n}")
        out = np.empty(self.classifier.n_words_, dtype=np.uint64)
        _kernels.counts_majority(self._counts, m, self.classifier._window_tie, out)
        return out

    def predict_proba(self) -> np.ndarray:
        """Class probabilities of the current window, ordered by ``classes_``."""
        return self.classifier.proba_encoded(self.window_vector()[None, :])[0]

    def predict(self):
        """Label of the current window."""
        return self.classifier.predict_encoded(self.window_vector()[None, :])[0]
