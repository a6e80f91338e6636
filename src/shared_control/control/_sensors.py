"""Sensor frame checks: shape and finiteness, then plausibility against the fitted data.

A frame that fails a check is not fed to the layers: the controller holds the last good frame
in its windows (so their timing is kept) and answers the safe actuation with the reason. The
plausibility limits come from the training recordings (``SensorRanges``), scaled by
documented factors (``docs/reliability.md``):

- ``implausible_emg``: a channel below zero (MAV is never negative) or above ``emg_ratio``
  times the largest training value;
- ``stuck_emg``: ``stuck_frames`` consecutive bit-identical EMG frames, or an all-zero frame
  (live electrodes never give exactly the same MAV twice, nor exactly zero);
- ``implausible_acc``: an axis beyond ``max(ACC_LIMIT_G, acc_ratio x training maximum)``, or a
  change between consecutive frames beyond ``max(ACC_LIMIT_G / 4, acc_ratio x the largest
  training change)``; up to :data:`ACC_LIMIT_G` (8 g) is always plausible for a wrist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator

from shared_control._numbers import check_number
from shared_control.control._rest import rest_level

__all__ = ["ACC_LIMIT_G", "SensorCheck", "SensorRanges", "as_frame", "as_timestamp"]

#: Accelerometer values (and a quarter of it as a frame-to-frame change) up to this many g are
#: always plausible: a wrist in daily activities stays well inside it.
ACC_LIMIT_G = 8.0


@dataclass(frozen=True)
class SensorRanges:
    """What the training recordings spanned.

    Attributes
    ----------
    emg_max : float
        Largest EMG value (MAV, any channel).
    acc_abs_max : float
        Largest absolute accelerometer value (any axis), g.
    acc_step_max : float
        Largest change of an accelerometer axis between consecutive frames, g.
    emg_rest_level : float or None
        The user's low EMG level in activity (``control._rest.rest_level``), mV; None for a
        model fitted before it was kept.
    """

    emg_max: float
    acc_abs_max: float
    acc_step_max: float
    emg_rest_level: float | None = None

    @classmethod
    def of(cls, trials) -> SensorRanges:
        """The ranges of a list of trials (``emg``, ``acc`` frame arrays)."""
        emg = max(float(np.max(t.emg)) for t in trials)
        acc = max(float(np.max(np.abs(t.acc))) for t in trials)
        step = max((float(np.max(np.abs(np.diff(t.acc, axis=0)))) for t in trials
                    if t.n_frames > 1), default=0.0)
        return cls(emg, acc, step, rest_level(trials))

    def to_list(self) -> list[float]:
        out = [self.emg_max, self.acc_abs_max, self.acc_step_max]
        return out if self.emg_rest_level is None else [*out, self.emg_rest_level]


def as_timestamp(value) -> float | None:
    """A frame's timestamp in seconds as a finite float, or None when it is not one (not a
    number, not finite, or beyond 1e12 s: 30,000 years is not a clock)."""
    try:
        ts = float(value)
    except Exception:  # any failure to read a timestamp makes it a bad one
        return None
    return ts if math.isfinite(ts) and abs(ts) <= 1e12 else None


def as_frame(x, n: int) -> tuple[np.ndarray | None, str]:
    """``x`` as a finite float vector of length ``n``, or ``(None, problem)``.

    The problem is ``"bad"`` (not a real 1-D array of ``n`` numbers: complex, masked,
    ragged, overflowing, wrong length) or ``"nan"`` (NaN or infinity).
    """
    if isinstance(x, np.ma.MaskedArray):
        return None, "bad"
    try:
        if len(x) != n:  # before converting: a list of millions is refused at once
            return None, "bad"
    except Exception:  # no usable length (a scalar): the conversion decides
        pass
    try:
        raw = np.asarray(x)
        if raw.dtype.kind not in "biuf":  # complex, object (ragged, huge ints), strings
            raw = np.asarray(raw, dtype=np.float64) if raw.dtype.kind == "O" else None
        if raw is None:
            return None, "bad"
        v = np.asarray(raw, dtype=np.float64)
    except Exception:  # any failure to read a frame makes it a bad frame
        return None, "bad"
    if v.shape != (n,):
        return None, "bad"
    if not np.isfinite(v).all():
        return None, "nan"
    return v, ""


class SensorCheck(BaseEstimator):
    """Plausibility limits of sensor frames (see the module docstring).

    Parameters
    ----------
    emg_ratio : float
        EMG above this multiple of the training maximum is implausible.
    stuck_frames : int
        Consecutive bit-identical EMG frames that count as a stuck sensor (4 = 200 ms).
    acc_ratio : float
        Multiple of the training maximum (value and frame-to-frame change) that is implausible.
    """

    def __init__(self, emg_ratio: float = 5.0, stuck_frames: int = 4,
                 acc_ratio: float = 3.0) -> None:
        self.emg_ratio = emg_ratio
        self.stuck_frames = stuck_frames
        self.acc_ratio = acc_ratio

    def check(self) -> None:
        """Validate the parameters (ValueError naming the bad one)."""
        for name in ("emg_ratio", "acc_ratio"):
            check_number(getattr(self, name), name, low=0.0, high=1e6, low_open=True)
        check_number(self.stuck_frames, "stuck_frames", low=2, high=100_000, integer=True)

    def start(self, ranges: SensorRanges | None) -> _SensorRun:
        """Per-stream state; without ``ranges`` only the sign and stuck checks apply."""
        return _SensorRun(self, ranges)


class _SensorRun:
    def __init__(self, check: SensorCheck, ranges: SensorRanges | None) -> None:
        self.tol = 0.0  # MAV is never negative
        self.stuck_frames = int(check.stuck_frames)
        if ranges is None:
            self.emg_hi = self.acc_hi = self.acc_step = np.inf
        else:
            self.emg_hi = float(check.emg_ratio) * ranges.emg_max
            self.acc_hi = max(ACC_LIMIT_G, float(check.acc_ratio) *
                              ranges.acc_abs_max)
            self.acc_step = max(ACC_LIMIT_G / 4.0, float(check.acc_ratio) *
                                ranges.acc_step_max)
        self.reset()

    def reset(self) -> None:
        self.prev_emg: np.ndarray | None = None
        self.repeats = 0
        self.prev_acc: np.ndarray | None = None

    def emg(self, v: np.ndarray) -> str:
        """'' when plausible, else the reason."""
        if self.prev_emg is not None and np.array_equal(v, self.prev_emg):
            self.repeats += 1
        else:
            self.repeats = 1
            self.prev_emg = v
        if self.repeats >= self.stuck_frames or not v.any():
            return "stuck_emg"
        if v.min() < self.tol or v.max() > self.emg_hi:
            return "implausible_emg"
        return ""

    def acc(self, v: np.ndarray) -> str:
        """'' when plausible, else the reason (a rejected frame is not the next reference)."""
        if np.abs(v).max() > self.acc_hi:
            return "implausible_acc"
        if self.prev_acc is not None and np.abs(v - self.prev_acc).max() > self.acc_step:
            # Accept the new level once it persists: a real jump is followed by the same level.
            self.prev_acc = v
            return "implausible_acc"
        self.prev_acc = v
        return ""
