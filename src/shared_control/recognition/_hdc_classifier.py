"""HDC classifier of multichannel time series: spatial + temporal (n-gram) encoder, prototypes.

Encoding of one window ``x`` of shape ``(n_channels, n_frames)``:

1. Quantise: channel ``c``'s value ``v`` goes to level ``floor(clip((v - low_c) / (high_c -
   low_c), 0, 1) * (n_levels - 1) + 0.5)`` (``low_c`` / ``high_c``: the ``clip_quantile`` /
   ``1 - clip_quantile`` quantiles of the training frames; flat channels map to level 0).
2. Spatial vector of frame ``t``: ``"level"`` (the paper's): majority over channels of
   ``channel_c XOR level(v_tc)``; ``"weighted"`` (flexemg's, plus an anchor):
   ``sign(a * A + sum_c l_tc * B_c)``, ``B_c`` the bipolar ``channel_c``, ``l_tc`` the level as
   an integer weight, computed exactly with bit-sliced counters. Ties use a fixed vector.
3. N-gram ``g_t = rho^(N-1)(s_t) XOR ... XOR s_(t+N-1)``, ``rho`` the one-bit cyclic rotation.
4. Window vector: majority of its ``n_frames - N + 1`` n-grams (ties from a fixed random vector).

Class prototypes are the majority of their windows' vectors (:class:`hdc.AssociativeMemory`,
which keeps integer bit counts, so :meth:`HDCClassifier.partial_fit` adds examples without
re-encoding old ones). Prediction is the prototype of highest Hamming similarity.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from shared_control import hdc
from shared_control._rng import as_generator
from shared_control.errors import UnknownLabelError
from shared_control.recognition import _kernels
from shared_control.recognition._adapt import blend_memory, check_grid, choose_shift, value_range
from shared_control.recognition._persist import hdc_from_state, hdc_to_state
from shared_control.recognition._streaming import StreamingEncoder
from shared_control.recognition._validation import (
    check_int,
    check_labels,
    check_panel,
    check_real,
    softmax,
)

__all__ = ["ENCODERS", "HDCClassifier"]

#: The spatial encoders of :class:`HDCClassifier`.
ENCODERS = ("level", "weighted")
#: Quantisation levels used when ``n_levels=None``, per encoder (measured, docs/recognition.md).
DEFAULT_LEVELS = {"level": 21, "weighted": 256}
#: Largest ``n_levels`` per encoder (the level table holds n_channels x n_levels vectors).
MAX_LEVELS = {"level": 1024, "weighted": 1 << 16}


class HDCClassifier(ClassifierMixin, BaseEstimator):
    """Hyperdimensional classifier of windows ``(n_cases, n_channels, n_frames)``.

    Parameters
    ----------
    dim : int, default=10_000
        Hypervector dimension D (bits).
    n_levels : int or None, default=None
        Quantisation levels of a channel value (for ``encoder="weighted"``: the integer
        weights ``0 .. n_levels - 1``). None: 21 for ``"level"`` (the paper's) and 256 for
        ``"weighted"``, both chosen by measurement (docs/recognition.md); the fitted value is
        :attr:`n_levels_`.
    ngram : int, default=3
        N-gram length N in frames; windows must have at least N frames.
    clip_quantile : float, default=0.0
        Per-channel value range learned in ``fit``: the ``q`` and ``1 - q`` quantiles of the
        training frames (0 means min and max). Values outside clip to the end levels. With
        the weighted encoder, clipping the top 1 % costs 14 points on the flexemg recordings
        (the strongest contractions saturate); the level encoder is 2.5 points better on the
        twin with 0.01 (docs/recognition.md).
    temperature : float, default=0.01
        Softmax temperature on the similarities for :meth:`predict_proba`.
    missing_value : float or None, default=None
        A value that marks a dead channel (e.g. ``0.0`` for EMG MAV, which is never exactly
        zero on a live electrode): such channels are left out of that frame's spatial majority
        instead of voting for the lowest level. None: every value is data.
    encoder : {"weighted", "level"}, default="weighted"
        Spatial encoder (see the module docstring): the channel vectors weighted by the
        channel values (flexemg's), or the paper's channel x level binding. The default was
        chosen by measurement: more accurate on the real flexemg recordings (98.8 % vs 96.7 %
        within session) and on the twin (Fig. 3a 95.3 % vs 93.5 %), docs/recognition.md.
    anchor : float, default=0.04
        Weighted encoder only: weight of a constant anchor vector added to every frame's
        sum, as a fraction of the mean total weight of the training frames (0 gives the
        published encoder). The sign of a weighted sum is blind to a gain common to all
        channels, so rest and a weak contraction of the same shape encode alike; the anchor
        pulls low-activity frames towards one vector and leaves strong ones unchanged.
        0.04 lies between the values cross-validated on the flexemg training sessions (0.06)
        and on the twin (0.02), docs/recognition.md.
    random_state : None, int, Generator or RandomState
        Seeds the channel, level, tie-break and anchor vectors.

    Attributes
    ----------
    classes_ : ndarray
        Sorted class labels (or the ``classes`` given to the first ``partial_fit``).
    n_channels_ : int
    channel_low_, channel_high_ : (n_channels,) float64
        The learned value range of each channel.
    channel_vectors_ : (n_channels, n_words) uint64
    level_vectors_ : (n_levels_, n_words) uint64
        The level item memory (no rows for the weighted encoder).
    anchor_vector_ : (n_words,) uint64
    anchor_weight_ : int
        The anchor's integer weight (0 for the level encoder or ``anchor=0``).
    memory_ : shared_control.hdc.AssociativeMemory
        Keyed by class index into ``classes_``.
    n_examples_ : (n_classes,) int64
        Training windows seen per class.
    """

    def __init__(self, dim: int = 10_000, n_levels: int | None = None, ngram: int = 3,
                 clip_quantile: float = 0.0, temperature: float = 0.01,
                 missing_value: float | None = None, encoder: str = "weighted",
                 anchor: float = 0.04, random_state=None) -> None:
        self.dim, self.encoder, self.anchor = dim, encoder, anchor
        self.missing_value, self.n_levels, self.ngram = missing_value, n_levels, ngram
        self.clip_quantile, self.temperature = clip_quantile, temperature
        self.random_state = random_state

    # ----------------------------------------------------------------- parameters and encoder
    def _check_params(self) -> None:
        check_int(self.dim, "dim", 1)
        if self.n_levels is not None:
            check_int(self.n_levels, "n_levels", 2)
        check_int(self.ngram, "ngram", 1)
        check_real(self.clip_quantile, "clip_quantile", 0.0, 0.49)
        if self.encoder in MAX_LEVELS and self.n_levels_ > MAX_LEVELS[self.encoder]:
            raise ValueError(f"n_levels must be <= {MAX_LEVELS[self.encoder]} for the "
                             f"{self.encoder} encoder, got {self.n_levels!r}")
        check_real(self.temperature, "temperature", 0.0, low_open=True)
        if self.missing_value is not None:
            check_real(self.missing_value, "missing_value")
        if self.encoder not in ENCODERS:
            raise ValueError(f"encoder must be one of {ENCODERS}, got {self.encoder!r}")
        check_real(self.anchor, "anchor", 0.0, 10.0)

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
        self._set_range(*value_range(frames, self.clip_quantile, self.missing_value))
        self.level_vectors_ = None
        self._set_channel_vectors(hdc.random(n_ch, dim, gen))
        if self.encoder == "level":
            self.level_vectors_ = hdc.LevelMemory(self.n_levels_, dim,
                                                  random_state=gen).vectors
        else:  # the weighted encoder uses the levels as integer weights, not as vectors
            self.level_vectors_ = np.zeros((0, self.n_words_), dtype=np.uint64)
        self._table = None
        self._ensure_table()
        ties = hdc.random(2, dim, gen)
        self._spatial_tie, self._window_tie = ties[0].copy(), ties[1].copy()
        self.anchor_vector_ = hdc.random(1, dim, gen)[0]
        self.n_channels_ = n_ch
        self.n_features_in_ = n_ch
        self._set_anchor(frames)
        return self

    def _set_anchor(self, frames: np.ndarray) -> None:
        # Weight of the anchor vector: ``anchor`` x the mean total weight of the frames.
        if self.encoder != "weighted":
            self.anchor_weight_ = 0
            return
        levels = np.empty(frames.shape, dtype=np.intp)
        use, miss = self._missing()
        _kernels.quantize_frames(np.ascontiguousarray(frames, dtype=np.float64),
                                 self.channel_low_, self._inv_span, self.n_levels_, use, miss,
                                 levels)
        total = np.where(levels > 0, levels, 0).sum(axis=1).mean()
        self.anchor_weight_ = round(float(self.anchor) * float(total))

    def _set_range(self, low: np.ndarray, high: np.ndarray) -> None:
        # Per-channel value range and its inverse span (0 for a channel flat in training).
        span = high - low
        self.channel_low_ = np.ascontiguousarray(low, dtype=np.float64)
        self.channel_high_ = np.ascontiguousarray(high, dtype=np.float64)
        self._inv_span = np.where(span > 0, 1.0 / np.where(span > 0, span, 1.0), 0.0)

    def _set_channel_vectors(self, vectors: np.ndarray) -> None:
        # The channel item memory and the level encoder's channel x level table built on it.
        self.channel_vectors_ = np.ascontiguousarray(vectors, dtype=np.uint64)
        self._table = None
        if getattr(self, "level_vectors_", None) is not None:
            self._ensure_table()

    def _ensure_table(self) -> None:
        # The level encoder's ``channel XOR level`` table (the weighted encoder needs none).
        if getattr(self, "_table", None) is None:
            if self.encoder == "weighted":
                self._table = np.zeros((0, 0, self.n_words_), dtype=np.uint64)
                return
            self._table = np.ascontiguousarray(
                self.channel_vectors_[:, None, :] ^ self.level_vectors_[None, :, :]
            )

    @property
    def n_levels_(self) -> int:
        """Quantisation levels in use: ``n_levels``, or the encoder's default for None."""
        if self.n_levels is None:
            return DEFAULT_LEVELS.get(self.encoder, 2)
        return int(self.n_levels)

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
        _kernels.quantize_frames(frames, self.channel_low_, self._inv_span, self.n_levels_,
                                 use, miss, levels)
        out = np.empty((frames.shape[0], self.n_words_), dtype=np.uint64)
        if self.encoder == "weighted":
            _kernels.weighted_encode(levels, self.channel_vectors_, self.anchor_vector_,
                                     self.anchor_weight_, self._spatial_tie, out)
        else:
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
        y = check_labels(y, X.shape[0])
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
            y = check_labels(y, X.shape[0])
            self.init_encoder(X.transpose(0, 2, 1).reshape(-1, X.shape[1]))
            self.classes_ = np.unique(y if classes is None else np.asarray(classes))
            self._start_memory()
        else:
            X = check_panel(X, "X", self.n_channels_, int(self.ngram))
            y = check_labels(y, X.shape[0])
            if classes is not None and not np.array_equal(np.unique(classes), self.classes_):
                raise ValueError(
                    f"classes={list(np.unique(classes))} differs from classes_ of the first "
                    f"partial_fit call {list(self.classes_)}"
                )
        self.add_encoded(self._transform(X), y)
        return self

    def add_encoded(self, vectors: np.ndarray, y) -> None:
        """Add already encoded window vectors ``(n, n_words)`` with labels ``y`` to the memory."""
        idx = self._label_index(check_labels(y, vectors.shape[0]))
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
        return softmax(self.similarity_encoded(vectors) / float(self.temperature))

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

    # ---------------------------------------------------------------------------- adaptation
    def adapt(self, X, y, *, weight: float | None = 0.5, renormalize: bool = True,
              grid=None, max_shift=(1, 1)) -> HDCClassifier:
        """Recalibrate the fitted model on a few labelled windows of a new session, in place.

        Without the old data: the channel value range is learned again on ``X``, the channel
        item memory is shifted over the electrode ``grid`` to the shift that best explains
        ``(X, y)``, and the prototypes of the classes in ``y`` are bundled with the new
        windows (see :mod:`shared_control.recognition._adapt` for the three rules).

        Parameters
        ----------
        X : (n_cases, n_channels, n_frames) float
            New windows, as many channels as in ``fit``.
        y : (n_cases,) labels
            Labels from ``classes_``.
        weight : float in (0, 1] or None, default=0.5
            Weight of the new session in the bundled prototypes (1 replaces the prototypes of
            the classes in ``y``); None adds the windows as plain examples (``partial_fit``).
        renormalize : bool, default=True
            Learn the channel value range again on ``X`` (its frames should span the
            session's range: include rest and the strongest contractions).
        grid : (n_rows, n_cols) int array or None
            Electrode positions: ``grid[r, c]`` is the channel at row ``r``, column ``c``
            (-1 where there is none). None: no shift compensation.
        max_shift : (int, int), default=(1, 1)
            Largest shift tried, in grid rows and columns.

        Returns
        -------
        self
            With ``shift_`` = the ``(rows, cols)`` shift chosen ((0, 0) without a grid).

        Raises
        ------
        ValueError
            For empty input, another channel count, non-finite values or bad options.
        UnknownLabelError
            For labels outside ``classes_``.
        """
        check_is_fitted(self, "memory_")
        X = check_panel(X, "X", self.n_channels_, int(self.ngram))
        idx = self._label_index(check_labels(y, X.shape[0]))
        if weight is not None:
            weight = check_real(weight, "weight", 0.0, 1.0, low_open=True)
        shifts = None
        if grid is not None:
            g = check_grid(grid, self.n_channels_)
            ms = tuple(check_int(m, "max_shift", 0) for m in np.atleast_1d(max_shift))
            if len(ms) != 2:
                raise ValueError(f"max_shift must be (rows, cols), got {max_shift!r}")
            shifts = (g, ms)
        if renormalize:
            frames = X.transpose(0, 2, 1).reshape(-1, X.shape[1])
            self._set_range(*value_range(frames, self.clip_quantile, self.missing_value))
            self._set_anchor(frames)
        self.shift_ = (0, 0)
        if shifts is not None:
            self.shift_ = choose_shift(self, lambda: self._transform(X), idx, *shifts)
        self.memory_ = blend_memory(self.memory_, idx, self._transform(X), weight)
        np.add.at(self.n_examples_, idx, 1)
        return self

    def _add_classes(self, new) -> None:
        # Insert empty classes into the sorted classes_; memory keys follow their class.
        old = self.classes_
        merged = np.unique(np.concatenate([old, np.asarray(list(new), dtype=old.dtype)]))
        remap = {i: int(np.searchsorted(merged, c)) for i, c in enumerate(old)}
        self.memory_.relabel({c: remap[int(c)] for c in self.memory_.classes})
        counts = np.zeros(len(merged), dtype=np.int64)
        counts[[remap[i] for i in range(len(old))]] = self.n_examples_
        self.classes_, self.n_examples_ = merged, counts

    def _label_index(self, y: np.ndarray) -> np.ndarray:
        # Index into classes_ of every label; UnknownLabelError naming the unknown ones.
        idx = np.clip(np.searchsorted(self.classes_, y), 0, len(self.classes_) - 1)
        bad = self.classes_[idx] != y
        if bad.any():
            raise UnknownLabelError(
                f"unknown label(s) {sorted({str(v) for v in y[bad]})}; "
                f"known: {[str(c) for c in self.classes_]}"
            )
        return idx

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
            ``spatial_tie``, ``window_tie``, ``anchor_vector`` uint64 ``(n_words,)`` and
            ``anchor_weight`` int64 ``()``.
        """
        return hdc_to_state(self, include_encoder)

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
        return hdc_from_state(cls, meta, arrays, encoder_from)


_ENCODER_ATTRS = ("channel_low_", "channel_high_", "_inv_span", "channel_vectors_",
                  "level_vectors_", "_table", "_spatial_tie", "_window_tie", "anchor_vector_",
                  "anchor_weight_", "n_channels_", "n_features_in_")
