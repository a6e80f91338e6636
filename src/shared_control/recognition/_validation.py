"""Input checks shared by the recognisers: every bad input gets a ValueError naming the problem."""

from __future__ import annotations

import numpy as np
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import column_or_1d

from shared_control._numbers import check_number

__all__ = ["check_int", "check_labels", "check_panel", "check_real", "softmax"]


def check_int(value, name: str, low: int | None = None) -> int:
    """An integer parameter (not bool) at least ``low``."""
    return check_number(value, name, low=low, integer=True)


def check_real(value, name: str, low: float | None = None, high: float | None = None,
               low_open: bool = False) -> float:
    """A finite real parameter within ``[low, high]`` (``(low, high]`` when ``low_open``)."""
    return check_number(value, name, low=low, high=high, low_open=low_open)


def check_panel(X, name: str = "X", n_channels: int | None = None, min_frames: int = 1,
                what: str = "frames") -> np.ndarray:
    """Check a time-series panel ``(n_cases, n_channels, n_frames)`` and return it as float64.

    Raises
    ------
    ValueError
        When ``X`` is not numeric, not 3-D, empty, has the wrong channel count, windows shorter
        than ``min_frames`` or non-finite values (the first offending case is named).
    """
    if isinstance(X, list | tuple) and len(X) and not isinstance(X[0], np.ndarray | list | tuple):
        raise ValueError(f"{name} must be a 3-D array (n_cases, n_channels, n_{what})")
    try:
        arr = np.asarray(X)
    except ValueError as exc:  # ragged nested lists
        raise ValueError(f"{name} must be a rectangular 3-D array: {exc}") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise ValueError(f"{name} must hold numbers, got dtype {arr.dtype}")
    if np.iscomplexobj(arr):
        raise ValueError(f"{name} must hold real numbers, got complex dtype {arr.dtype}")
    if arr.ndim != 3:
        raise ValueError(
            f"{name} must be 3-D (n_cases, n_channels, n_{what}), got shape {arr.shape}"
        )
    n, c, t = arr.shape
    if n == 0:
        raise ValueError(f"{name} has no cases (shape {arr.shape})")
    if c == 0:
        raise ValueError(f"{name} has no channels (shape {arr.shape})")
    if n_channels is not None and c != n_channels:
        raise ValueError(
            f"{name} has {c} channels, but the model was fitted with {n_channels}"
        )
    if t < min_frames:
        raise ValueError(
            f"{name} windows have {t} {what}, need at least {min_frames}"
        )
    arr = np.asarray(arr, dtype=np.float64)
    finite = np.isfinite(arr)
    if not finite.all():
        bad = np.argwhere(~finite)[0]
        raise ValueError(
            f"{name} contains NaN or infinite values (first at case {bad[0]}, channel {bad[1]}, "
            f"{what[:-1] if what.endswith('s') else what} {bad[2]})"
        )
    return arr


def softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def check_labels(y, n: int) -> np.ndarray:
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
