"""The current sub-task from the last few EMG frames: a shrunk linear discriminant.

The sub-task classifier of the paper reads the accelerometer; the EMG of the same moment says
which muscles work, which differs between reaching, gripping and twisting. This model gives the
streaming controller that second, nearly free opinion: the mean of ``log(max(MAV, floor))``
over the last ``frames`` frames of every channel, classified by scikit-learn's
``LinearDiscriminantAnalysis`` (``solver="lsqr"``, Ledoit-Wolf shrinkage, as the channels
outnumber what a few trials can estimate). At run time it is a dot product per class.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.utils.validation import check_is_fitted

from shared_control._numbers import check_number
from shared_control.errors import ModelFormatError
from shared_control.recognition._persist import labels_from_meta, labels_to_meta
from shared_control.recognition._validation import check_panel
from shared_control.state import check_array, check_field, check_keys, check_type

__all__ = ["EMGSubtaskClassifier"]

_STATE_VERSION = 1


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


class EMGSubtaskClassifier(ClassifierMixin, BaseEstimator):
    """Sub-task of the last ``frames`` EMG frames, windows ``(n_cases, n_channels, n_frames)``.

    Parameters
    ----------
    frames : int, default=10
        Trailing frames averaged (0.5 s at 20 frames/s); windows must be at least this long and
        only their last ``frames`` frames are used.
    floor : float, default=1e-4
        Smallest MAV before the logarithm (same unit as the EMG, mV for the twin).

    Attributes
    ----------
    classes_ : ndarray of labels
    n_channels_ : int
    coef_ : (n_classes, n_channels) float
        Linear discriminant (two classes: both rows kept, so probabilities are a softmax).
    intercept_ : (n_classes,) float
    priors_ : (n_classes,) float
        Class frequencies of the training windows.
    """

    def __init__(self, frames: int = 10, floor: float = 1e-4) -> None:
        self.frames = frames
        self.floor = floor

    def _check_params(self) -> None:
        check_number(self.frames, "frames", low=1, high=10_000, integer=True)
        check_number(self.floor, "floor", low=0.0, high=1e6, low_open=True, high_open=True)

    def features(self, X) -> np.ndarray:
        """Mean log-MAV of the last ``frames`` frames, ``(n_cases, n_channels)``."""
        X = check_panel(X, "X", getattr(self, "n_channels_", None), int(self.frames))
        return np.log(np.maximum(X[:, :, -int(self.frames):], float(self.floor))).mean(axis=2)

    def fit(self, X, y) -> EMGSubtaskClassifier:
        """Fit on windows ``X`` (n_cases, n_channels, n_frames) labelled ``y`` (n_cases,).

        Raises
        ------
        ValueError
            Bad parameters, windows or labels (fewer than two classes, a length mismatch).
        """
        self._check_params()
        for name in ("n_channels_", "classes_"):
            self.__dict__.pop(name, None)
        F = self.features(X)
        y = np.asarray(y)
        if y.ndim != 1 or y.shape[0] != F.shape[0]:
            raise ValueError(f"y must be 1-D with {F.shape[0]} labels, got shape {y.shape}")
        if np.unique(y).size < 2:
            raise ValueError("need at least two sub-task labels to fit")
        lda = LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto").fit(F, y)
        coef, icpt = np.atleast_2d(lda.coef_), np.atleast_1d(lda.intercept_)
        if coef.shape[0] == 1:  # binary: sklearn keeps the class-1 column only
            coef = np.vstack([np.zeros_like(coef), coef])
            icpt = np.concatenate([[0.0], icpt])
        self.classes_ = lda.classes_
        self.n_channels_ = F.shape[1]
        self.coef_ = np.ascontiguousarray(coef, dtype=np.float64)
        self.intercept_ = np.ascontiguousarray(icpt, dtype=np.float64)
        self.priors_ = np.asarray(lda.priors_, dtype=np.float64)
        return self

    def proba_of_features(self, F: np.ndarray) -> np.ndarray:
        """Posteriors ``(n, n_classes)`` of :meth:`features` rows (the streaming path)."""
        return _softmax(np.atleast_2d(F) @ self.coef_.T + self.intercept_)

    def predict_proba(self, X) -> np.ndarray:
        """Posteriors ``(n_cases, n_classes)`` in ``classes_`` order."""
        check_is_fitted(self, "coef_")
        return self.proba_of_features(self.features(X))

    def predict(self, X) -> np.ndarray:
        """Most probable sub-task of each window."""
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    # --------------------------------------------------------------------------- persistence
    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """JSON-able metadata and arrays (``coef``, ``intercept``, ``priors``)."""
        check_is_fitted(self, "coef_")
        meta = {"type": "EMGSubtaskClassifier", "version": _STATE_VERSION,
                "classes": labels_to_meta(self.classes_), "frames": int(self.frames),
                "floor": float(self.floor)}
        return meta, {"coef": self.coef_.copy(), "intercept": self.intercept_.copy(),
                      "priors": self.priors_.copy()}

    @classmethod
    def from_state(cls, meta: dict, arrays: dict[str, np.ndarray]) -> EMGSubtaskClassifier:
        """Rebuild from :meth:`to_state` output, checking every field and array.

        Raises
        ------
        ModelFormatError
            Naming the field or array at fault.
        """
        check_type(meta, "EMGSubtaskClassifier", (_STATE_VERSION,))
        check_keys(meta, ("classes", "frames", "floor"))
        classes = labels_from_meta(meta, "classes", min_count=2)
        frames = check_field(meta, "frames", int, low=1, high=10_000)
        floor = check_field(meta, "floor", float, low=1e-300, high=1e6)
        k = classes.size
        coef = check_array(arrays, "coef", dtype=np.float64, ndim=2, finite=True)
        if coef.shape[0] != k or not 1 <= coef.shape[1] <= 100_000:
            raise ModelFormatError(f"array 'coef': expected ({k}, n_channels), got "
                                   f"{coef.shape}")
        icpt = check_array(arrays, "intercept", dtype=np.float64, shape=(k,), finite=True)
        priors = check_array(arrays, "priors", dtype=np.float64, shape=(k,), finite=True,
                             low=0.0, high=1.0)
        if not np.all(priors > 0) or abs(float(priors.sum()) - 1.0) > 1e-6:
            raise ModelFormatError("array 'priors': must be positive and sum to 1")
        out = cls(frames=frames, floor=floor)
        out.classes_ = classes
        out.n_channels_ = int(coef.shape[1])
        out.coef_, out.intercept_, out.priors_ = coef, icpt, priors
        return out
