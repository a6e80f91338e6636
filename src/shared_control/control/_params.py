"""Checks of the controller's scalar parameters (ValueError naming the bad one)."""

from __future__ import annotations

import operator
from itertools import pairwise
from numbers import Real

from shared_control._numbers import check_number
from shared_control.control._decision import LAYERS
from shared_control.recognition import FEATURES

__all__ = ["DEFAULT_THRESHOLDS", "acc_features", "check_scalars", "electrodes", "positive_int",
           "thresholds"]

#: Default per-layer confidence thresholds (see docs/control.md for how they were chosen).
DEFAULT_THRESHOLDS: dict[str, float] = {"adl": 0.7, "subtask": 0.0, "intent": 0.0, "recall": 0.0}


def thresholds(value) -> dict[str, float]:
    if value is None:
        return dict(DEFAULT_THRESHOLDS)
    if isinstance(value, Real) and not isinstance(value, bool):
        return dict.fromkeys(LAYERS, check_number(value, "confidence_threshold", low=0.0,
                                                  high=1.0))
    if isinstance(value, dict):
        unknown = sorted(set(value) - set(LAYERS))
        if unknown:
            raise ValueError(f"confidence_threshold has unknown layers {unknown}; use {LAYERS}")
        out = dict(DEFAULT_THRESHOLDS)
        for k, v in value.items():
            out[k] = check_number(v, f"confidence_threshold[{k!r}]", low=0.0, high=1.0)
        return out
    raise ValueError(
        f"confidence_threshold must be None, a number or a dict by layer, got {value!r}"
    )


def acc_features(value) -> str | tuple[str, ...]:
    """``"auto"`` or the tuple of channel groups a ``SharedController.acc_features`` names
    (a saved model holds the tuple as a list)."""
    if isinstance(value, str) and value == "auto":
        return "auto"
    if isinstance(value, str) and value in FEATURES:
        return (value,)
    if isinstance(value, list | tuple) and value and all(
            isinstance(f, str) and f in FEATURES for f in value):
        if len(set(value)) == len(value):
            return tuple(value)
    raise ValueError(f"acc_features must be 'auto' or a tuple of distinct names from "
                     f"{FEATURES}, got {value!r}")


def electrodes(value) -> tuple[int, ...] | None:
    """None or the increasing EMG column indices a ``SharedController.electrodes`` names (a
    saved model holds them as a list)."""
    if value is None:
        return None
    try:
        if isinstance(value, str | bytes) or any(isinstance(c, bool) for c in value):
            raise TypeError
        idx = tuple(operator.index(c) for c in value)
    except TypeError:
        idx = ()
    if idx and idx[0] >= 0 and all(a < b for a, b in pairwise(idx)):
        return idx
    raise ValueError(f"electrodes must be None or increasing EMG channel indices (>= 0), "
                     f"got {value!r}")


def positive_int(value, name: str, high: int | None = None) -> int:
    return check_number(value, name, low=1, high=high, integer=True)


def check_scalars(ctrl) -> dict[str, float]:
    """Check a ``SharedController``'s scalar parameters; return its confidence thresholds."""
    out = thresholds(ctrl.confidence_threshold)
    for name in ("subtask_every_frames", "adl_every_frames", "window_frames",
                 "max_held_frames"):
        positive_int(getattr(ctrl, name), name, high=100_000)
    positive_int(ctrl.dim, "dim", high=1 << 20)
    positive_int(ctrl.n_kernels, "n_kernels", high=100_000)
    acc_features(ctrl.acc_features)
    electrodes(ctrl.electrodes)
    check_number(ctrl.refill_frames, "refill_frames", low=0, high=ctrl.window_frames,
                 integer=True)
    if ctrl.warmup_frames is not None:
        positive_int(ctrl.warmup_frames, "warmup_frames")
        if ctrl.warmup_frames > ctrl.window_frames:
            raise ValueError(f"warmup_frames ({ctrl.warmup_frames}) must not exceed "
                             f"window_frames ({ctrl.window_frames})")
    return out
