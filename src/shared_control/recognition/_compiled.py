"""The run-time form of a fitted :class:`SubtaskClassifier`: MiniRocket arrays + a linear map.

This module is the only place in the package that calls aeon internals: the numba transform
``aeon.transformations.collection.convolution_based._minirocket._static_transform_multi`` (and
``_static_transform_uni`` for one channel) with the kernel index table ``MiniRocket._indices``,
on the five parameter arrays aeon's ``MiniRocket`` stores after ``fit``. Calling them directly
gives the same features as ``MiniRocket.transform`` without its per-call input conversion and
thread set-up (about 0.2 ms of the controller's 2 ms tick). :func:`aeon_kernel` checks the
internals once and fails with a message naming what changed; ``tests/recognition`` holds a test
that does the same, so an aeon upgrade that moves them fails loudly rather than silently.
"""

from __future__ import annotations

from typing import Any

import aeon
import numba
import numpy as np
from aeon.transformations.collection.convolution_based import MiniRocket
from aeon.transformations.collection.convolution_based import _minirocket as mr

from shared_control.errors import ModelFormatError, UnknownLabelError
from shared_control.recognition._persist import labels_from_meta, labels_to_meta
from shared_control.recognition._sliding import SubtaskStream
from shared_control.state import check_array, check_field, check_keys, check_type

__all__ = ["FEATURES", "CompiledSubtask", "aeon_kernel", "derived_channels"]

#: Names of the channel groups :func:`derived_channels` can produce.
FEATURES = ("raw", "mstd", "jerk")

def _moving_std(x: np.ndarray, width: int) -> np.ndarray:
    # Causal standard deviation over the last ``width`` frames (fewer at the start), so the
    # derived channel has the window's length and never looks at future frames.
    n = x.shape[-1]
    c1 = np.cumsum(x, axis=-1)
    c2 = np.cumsum(x * x, axis=-1)
    c1 = np.concatenate([np.zeros_like(c1[..., :1]), c1], axis=-1)
    c2 = np.concatenate([np.zeros_like(c2[..., :1]), c2], axis=-1)
    hi = np.arange(1, n + 1)
    lo = np.maximum(hi - width, 0)
    cnt = (hi - lo).astype(np.float64)
    s1 = c1[..., hi] - c1[..., lo]
    s2 = c2[..., hi] - c2[..., lo]
    var = np.maximum(s2 / cnt - (s1 / cnt) ** 2, 0.0)
    return np.sqrt(var)


def derived_channels(X: np.ndarray, features=FEATURES, width: int = 10) -> np.ndarray:
    """Stack the requested channel groups of windows ``(n_cases, n_channels, n_frames)``.

    Parameters
    ----------
    X : (n_cases, n_channels, n_frames) float
    features : sequence of {"raw", "mstd", "jerk"}
        ``raw`` the input, ``mstd`` the causal moving standard deviation over ``width`` frames,
        ``jerk`` the first difference (frame to frame, 0 for the first frame).
    width : int
        Moving-window length in frames.

    Returns
    -------
    (n_cases, len(features) * n_channels, n_frames) float64, groups in ``features`` order.
    """
    parts = []
    for f in features:
        if f == "raw":
            parts.append(X)
        elif f == "mstd":
            parts.append(_moving_std(X, width))
        elif f == "jerk":
            parts.append(np.diff(X, axis=-1, prepend=X[..., :1]))
        else:
            raise ValueError(f"unknown feature {f!r}; choose from {FEATURES}")
    return np.ascontiguousarray(np.concatenate(parts, axis=1))



_STATE_VERSION = 1
#: The MiniRocket parameter arrays, in aeon's tuple order, with their dtypes.
PARAM_KEYS = ("n_channels_per_combination", "channel_indices", "dilations",
              "n_features_per_dilation", "biases")
_PARAM_DTYPES = (np.int32, np.int32, np.int32, np.int32, np.float32)
#: MiniRocket's fixed kernel count per dilation (the 3-of-9 index combinations).
_N_KERNELS = 84


def aeon_kernel() -> tuple[Any, Any, np.ndarray]:
    """aeon's MiniRocket transforms (multivariate, univariate) and its kernel index table.

    Raises
    ------
    RuntimeError
        When the installed aeon no longer has these internals or their form changed (the
        message names the aeon version and the missing piece).
    """
    multi = getattr(mr, "_static_transform_multi", None)
    uni = getattr(mr, "_static_transform_uni", None)
    indices = getattr(MiniRocket, "_indices", None)
    problem = None
    if multi is None or uni is None:
        problem = "_minirocket._static_transform_multi / _static_transform_uni are gone"
    elif not (isinstance(indices, np.ndarray) and indices.shape == (_N_KERNELS, 3)
              and indices.dtype == np.int32):
        problem = "MiniRocket._indices is no longer an int32 (84, 3) array"
    if problem:
        raise RuntimeError(f"aeon {aeon.__version__}: {problem}; CompiledSubtask "
                           "(shared_control/recognition/_compiled.py) must be updated")
    return multi, uni, indices


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


class CompiledSubtask:
    """A fitted MiniRocket :class:`SubtaskClassifier` reduced to arrays, for streaming use.

    Build it with :meth:`SubtaskClassifier.compile`; :meth:`predict_proba` gives the same
    probabilities as the classifier's, with columns in ``labels`` order (labels the classifier
    never saw get probability 0).

    Attributes
    ----------
    labels : tuple
        Output columns.
    classes : tuple
        The classifier's classes (a subset of ``labels``).
    features : tuple of str
        Channel groups of :func:`derived_channels`.
    std_frames : int
    n_axes : int
        Input channels (accelerometer axes) of a window.
    min_frames : int
        Shortest window the kernels can transform (``8 * max(dilations) + 1``, at least 9).
    """

    def __init__(self, labels, classes, parameters, mean, scale, coef, intercept, *,
                 features=("raw",), std_frames: int = 10, kind: str = "ridge",
                 temperature: float = 1.0, n_axes: int = 3) -> None:
        self.labels = tuple(labels)
        self.classes = tuple(classes)
        self.features = tuple(str(f) for f in features)
        self.std_frames = int(std_frames)
        self.kind = str(kind)
        self.temperature = float(temperature)
        self.n_axes = int(n_axes)
        self.parameters = tuple(np.ascontiguousarray(p, dtype=d)
                                for p, d in zip(parameters, _PARAM_DTYPES, strict=True))
        self.mean = np.ascontiguousarray(mean, dtype=np.float64)
        self.scale = np.ascontiguousarray(scale, dtype=np.float64)
        self.coef = np.ascontiguousarray(coef, dtype=np.float64)
        self.intercept = np.ascontiguousarray(intercept, dtype=np.float64)
        index = {c: i for i, c in enumerate(self.labels)}
        missing = [c for c in self.classes if c not in index]
        if missing:
            raise UnknownLabelError(f"classifier classes {missing} are not in labels "
                                    f"{list(self.labels)}")
        self._cols = np.array([index[c] for c in self.classes], dtype=np.intp)
        # Standardisation folded into the linear map: (f - mean) / scale @ coef.T + b.
        self._coef_t = np.ascontiguousarray(self.coef.T / self.scale[:, None])
        self._offset = self.intercept - (self.mean / self.scale) @ self.coef.T
        self.min_frames = max(9, 8 * int(self.parameters[2].max()) + 1)
        self._multi, self._uni, self._indices = aeon_kernel()

    # ----------------------------------------------------------------------------- inference
    def _check(self, windows) -> np.ndarray:
        x = np.asarray(windows, dtype=np.float64)
        if x.ndim != 3 or x.shape[1] != self.n_axes or x.shape[0] == 0:
            raise ValueError(f"windows must be (n > 0, {self.n_axes}, n_frames), got shape "
                             f"{x.shape}")
        if x.shape[2] < self.min_frames:
            raise ValueError(f"windows have {x.shape[2]} frames, the kernels need at least "
                             f"{self.min_frames}")
        if not np.isfinite(x).all():
            raise ValueError("windows contain NaN or infinite values")
        return x

    def transform(self, windows, n_jobs: int = 1) -> np.ndarray:
        """MiniRocket features ``(n, n_features)`` float32 of windows ``(n, n_axes, n_frames)``.

        ``n_jobs`` numba threads (one window is too little work to share: 1 by default).
        """
        z = derived_channels(self._check(windows), self.features, self.std_frames)
        x = np.ascontiguousarray(z, dtype=np.float32)

        prev = numba.get_num_threads()
        want = max(1, min(int(n_jobs), numba.config.NUMBA_NUM_THREADS))
        if prev != want:
            numba.set_num_threads(want)
        try:
            if x.shape[1] == 1:
                return self._uni(np.ascontiguousarray(x[:, 0]), self.parameters, self._indices)
            return self._multi(x, self.parameters, self._indices)
        finally:
            if prev != want:
                numba.set_num_threads(prev)

    def _decision_of(self, features: np.ndarray) -> np.ndarray:
        return features.astype(np.float64) @ self._coef_t + self._offset

    def _class_proba_of(self, features: np.ndarray) -> np.ndarray:
        z = self._decision_of(features)
        if z.shape[1] == 1:  # binary: one column for classes[1]
            z = np.concatenate([-z if self.kind == "ridge" else np.zeros_like(z), z], axis=1)
        return _softmax(z / self.temperature)

    def _proba_of_features(self, features: np.ndarray) -> np.ndarray:
        # Posteriors in ``labels`` order of float32 features (n, n_features); shared with
        # SubtaskStream so that both give the same numbers from the same features.
        p = self._class_proba_of(features)
        out = np.zeros((p.shape[0], len(self.labels)))
        out[:, self._cols] = p
        return out

    def decision(self, windows, n_jobs: int = 1) -> np.ndarray:
        """Linear scores ``(n, n_outputs)`` (one column for two classes)."""
        return self._decision_of(self.transform(windows, n_jobs))

    def class_proba(self, windows, n_jobs: int = 1) -> np.ndarray:
        """Probabilities ``(n, len(classes))`` in ``classes`` order."""
        return self._class_proba_of(self.transform(windows, n_jobs))

    def predict_proba(self, windows, n_jobs: int = 1) -> np.ndarray:
        """Posteriors ``(n, len(labels))`` of windows ``(n, n_axes, n_frames)``.

        Raises
        ------
        ValueError
            For windows of the wrong shape, too short, or with NaN / infinite values.
        """
        return self._proba_of_features(self.transform(windows, n_jobs))

    def stream(self, window_frames: int, query_every: int = 1) -> SubtaskStream:
        """A :class:`SubtaskStream`: this classifier fed one accelerometer frame at a time.

        Its ``predict_proba()`` equals ``predict_proba(window[None])[0]`` of the window of
        the last ``window_frames`` pushed frames, at a fraction of the cost (exact and
        incremental; see :mod:`shared_control.recognition._sliding`). With queries every
        ``query_every`` frames, the pushes in between prepare the next query's window.

        Raises
        ------
        ValueError
            When ``window_frames`` is shorter than :attr:`min_frames`, or ``query_every``
            is not a positive integer.
        """

        return SubtaskStream(self, window_frames, query_every)

    # --------------------------------------------------------------------------- persistence
    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """JSON-able metadata and arrays (the five MiniRocket arrays, ``mean``, ``scale``,
        ``coef``, ``intercept``); see :meth:`from_state`."""
        meta = {"type": "CompiledSubtask", "version": _STATE_VERSION,
                "labels": labels_to_meta(self.labels), "classes": labels_to_meta(self.classes),
                "features": list(self.features), "std_frames": self.std_frames,
                "kind": self.kind, "temperature": self.temperature, "n_axes": self.n_axes}
        arrays = {k: p.copy() for k, p in zip(PARAM_KEYS, self.parameters, strict=True)}
        arrays.update(mean=self.mean.copy(), scale=self.scale.copy(), coef=self.coef.copy(),
                      intercept=self.intercept.copy())
        return meta, arrays

    @classmethod
    def from_state(cls, meta: dict, arrays: dict[str, np.ndarray]) -> CompiledSubtask:
        """Rebuild from :meth:`to_state` output, checking every field and array.

        The MiniRocket arrays must describe a consistent kernel set (84 kernels per
        dilation, channel indices inside the derived channels, feature counts matching the
        biases and the linear model), so that whatever is accepted transforms without error.

        Raises
        ------
        ModelFormatError
            Naming the field or array at fault.
        """
        check_type(meta, "CompiledSubtask", (_STATE_VERSION,))
        check_keys(meta, ("labels", "classes", "features", "std_frames", "kind", "temperature",
                          "n_axes"))
        labels = labels_from_meta(meta, "labels", min_count=2).tolist()
        classes = labels_from_meta(meta, "classes", min_count=2).tolist()
        if not set(classes) <= set(labels):
            raise ModelFormatError("state field 'classes': not all in 'labels'")
        feats = check_field(meta, "features", list)
        if not feats or len(set(feats)) != len(feats) or any(f not in FEATURES for f in feats):
            raise ModelFormatError(f"state field 'features': expected distinct names from "
                                   f"{FEATURES}, got {feats!r}")
        std = check_field(meta, "std_frames", int, low=2, high=10_000)
        kind = check_field(meta, "kind", str, choices=("logistic", "ridge"))
        temp = check_field(meta, "temperature", float, low=1e-6, high=1e6)
        n_axes = check_field(meta, "n_axes", int, low=1, high=10_000)
        n_in = n_axes * len(feats)
        ncpc = check_array(arrays, PARAM_KEYS[0], dtype=np.int32, ndim=1, low=1, high=n_in)
        idx = check_array(arrays, PARAM_KEYS[1], dtype=np.int32, shape=(int(ncpc.sum()),),
                          low=0, high=n_in - 1)
        dil = check_array(arrays, PARAM_KEYS[2], dtype=np.int32, ndim=1, low=1, high=1 << 20)
        nfpd = check_array(arrays, PARAM_KEYS[3], dtype=np.int32, shape=dil.shape, low=1,
                           high=1 << 20)
        if dil.size == 0 or ncpc.shape != (_N_KERNELS * dil.size,):
            raise ModelFormatError(f"array {PARAM_KEYS[0]!r}: expected {_N_KERNELS} entries "
                                   f"per dilation ({_N_KERNELS * dil.size}), got {ncpc.size}")
        n_feat = _N_KERNELS * int(nfpd.sum())
        biases = check_array(arrays, PARAM_KEYS[4], dtype=np.float32, shape=(n_feat,),
                             finite=True)
        n_out = 1 if len(classes) == 2 else len(classes)
        coef = check_array(arrays, "coef", dtype=np.float64, shape=(n_out, n_feat), finite=True)
        intercept = check_array(arrays, "intercept", dtype=np.float64, shape=(n_out,),
                                finite=True)
        mean = check_array(arrays, "mean", dtype=np.float64, shape=(n_feat,), finite=True)
        scale = check_array(arrays, "scale", dtype=np.float64, shape=(n_feat,), finite=True)
        if not np.all(scale > 1e-12):
            raise ModelFormatError("array 'scale': must be positive (> 1e-12)")
        out = cls(labels, classes, (ncpc, idx, dil, nfpd, biases), mean, scale, coef,
                  intercept, features=feats, std_frames=std, kind=kind, temperature=temp,
                  n_axes=n_axes)
        if not (np.isfinite(out._coef_t).all() and np.isfinite(out._offset).all()):
            raise ModelFormatError("arrays 'coef' / 'mean' / 'scale': the linear map overflows")
        return out
