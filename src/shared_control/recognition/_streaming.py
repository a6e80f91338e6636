"""Frame-by-frame use of the fitted recognisers: :class:`StreamingEncoder`, :class:`ADLStream`."""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.utils.validation import check_is_fitted

from shared_control.recognition import _kernels
from shared_control.recognition._validation import check_int

__all__ = ["ADLStream", "StreamingEncoder"]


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

    def __init__(self, classifier: Any, window_frames: int) -> None:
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
        self._start0 = np.zeros(1, dtype=np.intp)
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
        if clf.encoder == "weighted":
            _kernels.encode_frame_weighted(f, clf.channel_low_, clf._inv_span,
                                           clf.n_levels_, use, miss, clf.channel_vectors_,
                                           clf.anchor_vector_, clf.anchor_weight_,
                                           clf._spatial_tie, self._spatial[slot])
        else:
            _kernels.encode_frame(f, clf.channel_low_, clf._inv_span, clf.n_levels_, use,
                                  miss, clf._table, clf._spatial_tie, self._spatial[slot])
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

    def recent_vector(self, frames: int) -> np.ndarray:
        """The hypervector ``(n_words,)`` of the last ``frames`` frames alone.

        The majority of the newest ``frames - ngram + 1`` n-grams of the window, bundled on
        demand (no work per frame): a short window inside the current one.

        Raises
        ------
        ValueError
            If ``frames`` is not in ``[ngram, window_frames]`` or fewer frames were pushed.
        """
        k = check_int(frames, "frames", self.n)
        if k > self.window_frames:
            raise ValueError(f"frames must be <= window_frames={self.window_frames}, got {k}")
        if self.n_frames < k:
            raise ValueError(f"only {self.n_frames} frames pushed, need {k}")
        m = k - self.n + 1
        newest = self.n_frames - self.n  # index of the newest n-gram since the reset
        rows = self._grams[np.arange(newest - m + 1, newest + 1) % self.n_ngrams]
        out = np.empty((1, self.classifier.n_words_), dtype=np.uint64)
        _kernels.window_majority(rows, self._start0, m, self.classifier._window_tie, out)
        return out[0]

    def predict_proba(self) -> np.ndarray:
        """Class probabilities of the current window, ordered by ``classes_``."""
        return self.classifier.proba_encoded(self.window_vector()[None, :])[0]

    def predict(self):
        """Label of the current window."""
        return self.classifier.predict_encoded(self.window_vector()[None, :])[0]


class ADLStream:
    """A fitted :class:`ADLRecognizer` fed one EMG frame at a time.

    Each :meth:`push` encodes the frame once (one spatial vector and one n-gram update, see
    :class:`StreamingEncoder`) and keeps the last ``window_frames`` frames for the indicator.

    Parameters
    ----------
    recognizer : ADLRecognizer
        A fitted recogniser.
    window_frames : int
        ADL window length (frames), at least the recogniser's ``ngram``.

    Attributes
    ----------
    window_frames : int
    n_channels : int
    """

    def __init__(self, recognizer: Any, window_frames: int) -> None:
        check_is_fitted(recognizer, "classifier_")
        self.recognizer = recognizer
        self._encoder = recognizer.classifier_.streaming_encoder(window_frames)
        self.window_frames = self._encoder.window_frames
        self.n_channels = int(recognizer.n_channels_)
        self._frames = np.zeros((self.window_frames, self.n_channels), dtype=np.float64)
        self.reset()

    def reset(self) -> None:
        """Forget every frame pushed so far."""
        self._encoder.reset()
        self._pos = 0
        self._n = 0

    @property
    def n_frames(self) -> int:
        """Frames pushed since the last :meth:`reset` (not capped at ``window_frames``)."""
        return self._n

    @property
    def min_frames(self) -> int:
        """Frames needed before :meth:`adl_proba` and :meth:`indicator_states` answer.

        The larger of the ADL ``ngram`` and, when the recogniser has indicators, the
        ``indicator_ngram``.
        """
        rec = self.recognizer
        n = int(rec.ngram)
        return max(n, int(rec.indicator_ngram)) if rec.indicators_ else n

    def push(self, frame) -> None:
        """Add one EMG frame ``(n_channels,)``.

        Raises
        ------
        ValueError
            For a frame of the wrong shape or with NaN / infinite values (nothing is added).
        """
        self._encoder.push(frame)  # checks shape and finiteness before changing anything
        self._frames[self._pos] = frame
        self._pos = (self._pos + 1) % self.window_frames
        self._n += 1

    def window(self) -> np.ndarray:
        """The buffered frames ``(n_channels, min(n_frames, window_frames))``, oldest first."""
        k = min(self._n, self.window_frames)
        if self._n <= self.window_frames:
            return np.ascontiguousarray(self._frames[:k].T)
        p = self._pos
        return np.ascontiguousarray(np.concatenate((self._frames[p:], self._frames[:p])).T)

    def _check_ready(self) -> None:
        if self._n < self.min_frames:
            raise ValueError(f"only {self._n} EMG frames pushed, need {self.min_frames}")

    def adl_proba(self) -> np.ndarray:
        """ADL probabilities ``(n_adls,)`` ordered like ``recognizer.classes_``.

        Before a full window, the bundle of the n-grams seen so far
        (:meth:`StreamingEncoder.partial_vector`).

        Raises
        ------
        ValueError
            Before :attr:`min_frames` frames.
        """
        self._check_ready()
        return self.recognizer.proba_encoded(self._encoder.partial_vector()[None, :])[0]

    def recent_adl_proba(self, frames: int) -> np.ndarray:
        """ADL probabilities ``(n_adls,)`` of the last ``frames`` frames alone
        (:meth:`StreamingEncoder.recent_vector`): the newest movement, undiluted by the rest
        of the window.

        Raises
        ------
        ValueError
            If ``frames`` is not in ``[ngram, window_frames]`` or fewer frames were pushed.
        """
        return self.recognizer.proba_encoded(self._encoder.recent_vector(frames)[None, :])[0]

    def indicator_states(self, adl: str, labels) -> np.ndarray:
        """:meth:`ADLRecognizer.indicator_states` of the buffered window.

        Raises
        ------
        ValueError
            Before :attr:`min_frames` frames.
        UnknownLabelError
            For an ADL the recogniser does not know.
        """
        self._check_ready()
        return self.recognizer.indicator_states(self.window(), adl, labels)
