"""Sensor frame checks: shape and finiteness, then plausibility against the fitted data.

A frame that fails a check is not fed to the layers: the controller holds the last good frame
in its windows (so their timing is kept) and answers the safe actuation with the reason. The
plausibility limits come from the training recordings (``SensorRanges``), scaled by
documented factors (``docs/reliability.md``). The fitted values are robust, not the raw
maxima: each is :data:`RANGE_MARGIN` (1.5) times the largest per-channel (per-axis)
:data:`RANGE_QUANTILE` (99.9th) percentile of the training frames, so a few spiked samples do
not widen a limit; training frames beyond a physical bound (:data:`EMG_MAX_MV`,
:data:`ACC_MAX_G`), negative EMG or non-finite values are dropped from the ranges with a
``UserWarning`` naming the trial and frames, and no training data widens a limit beyond its
physical bound:

- ``implausible_emg``: a channel below zero (MAV is never negative) or above
  ``min(EMG_MAX_MV, emg_ratio x the fitted EMG value)``;
- ``stuck_emg``: ``stuck_frames`` consecutive bit-identical EMG frames, or an all-zero frame
  (live electrodes never give exactly the same MAV twice, nor exactly zero);
- ``implausible_acc``: an axis beyond ``min(ACC_MAX_G, max(ACC_LIMIT_G, acc_ratio x the fitted
  value))``, or a change between consecutive frames beyond ``max(ACC_LIMIT_G / 4, acc_ratio x
  the fitted change)``; up to :data:`ACC_LIMIT_G` (8 g) is always plausible for a wrist, and
  beyond :data:`ACC_MAX_G` (16 g) never.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from sklearn.base import BaseEstimator

from shared_control._numbers import check_number
from shared_control.control._rest import rest_level

__all__ = ["ACC_LIMIT_G", "ACC_MAX_G", "EMG_MAX_MV", "RANGE_MARGIN", "RANGE_QUANTILE",
           "SensorCheck", "SensorRanges", "as_frame", "as_timestamp"]

#: Accelerometer values (and a quarter of it as a frame-to-frame change) up to this many g are
#: always plausible: a wrist in daily activities stays well inside it.
ACC_LIMIT_G = 8.0
#: Physical bound of the accelerometer, g: the full range of a wrist-worn sensor (+-16 g).
#: A training frame beyond it is implausible and dropped; a live frame beyond it always is.
ACC_MAX_G = 16.0
#: Physical bound of the EMG MAV, mV: beyond any surface-EMG amplifier's input range (surface
#: EMG is a few mV at most). A training frame beyond it is implausible and dropped; a live
#: frame beyond it always is.
EMG_MAX_MV = 10.0
#: Percentile of the training values (per channel, per axis) that the fitted ranges start from.
RANGE_QUANTILE = 99.9
#: Margin on that percentile: the fitted value (the ``x 1.0`` the ratios of
#: :class:`SensorCheck` multiply) is this many times it.
RANGE_MARGIN = 1.5
#: Frame indices a warning about dropped training frames lists.
_WARN_FRAMES = 5


def _plausible_frames(emg: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """Per frame: all values finite, EMG in [0, EMG_MAX_MV], every |acc| <= ACC_MAX_G."""
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(emg).all(axis=1) & np.isfinite(acc).all(axis=1)
        ok &= (emg >= 0.0).all(axis=1) & (emg <= EMG_MAX_MV).all(axis=1)
        ok &= (np.abs(acc) <= ACC_MAX_G).all(axis=1)
    return ok


def _segments(trials) -> list[SimpleNamespace]:
    """The runs of plausible frames of ``trials`` (``emg``, ``acc``, ``n_frames``); warns once
    per trial that has implausible frames, naming the trial and the first frames."""
    out = []
    for t in trials:
        emg = np.asarray(t.emg, dtype=np.float64)
        acc = np.asarray(t.acc, dtype=np.float64)
        ok = _plausible_frames(emg, acc)
        if not ok.all():
            bad = np.flatnonzero(~ok)
            shown = ", ".join(str(int(i)) for i in bad[:_WARN_FRAMES])
            more = f" and {len(bad) - _WARN_FRAMES} more" if len(bad) > _WARN_FRAMES else ""
            tid = getattr(t, "id", None) or getattr(t, "trial", "?")
            warnings.warn(
                f"trial {tid}: {len(bad)} implausible frame(s) dropped from the sensor ranges "
                f"(non-finite, negative EMG, EMG above {EMG_MAX_MV:g} mV or |acc| above "
                f"{ACC_MAX_G:g} g): frame {shown}{more}", UserWarning, stacklevel=3)
        edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            out.append(SimpleNamespace(emg=emg[start:stop], acc=acc[start:stop],
                                       n_frames=int(stop - start)))
    return out


def _robust(values: list[np.ndarray], bound: float) -> float:
    """RANGE_MARGIN x the largest per-column RANGE_QUANTILE percentile, at most ``bound``."""
    values = [v for v in values if len(v)]
    if not values:
        return 0.0
    q = np.percentile(np.concatenate(values), RANGE_QUANTILE, axis=0)
    return float(min(bound, RANGE_MARGIN * float(np.max(q))))


@dataclass(frozen=True)
class SensorRanges:
    """What the training recordings spanned.

    Attributes
    ----------
    emg_max : float
        The fitted EMG value (MAV, mV): :data:`RANGE_MARGIN` x the largest per-channel
        :data:`RANGE_QUANTILE` percentile, at most :data:`EMG_MAX_MV` (a model fitted before
        robust ranges holds the largest training value).
    acc_abs_max : float
        The same of the absolute accelerometer value (per axis), g, at most :data:`ACC_MAX_G`.
    acc_step_max : float
        The same of the change of an accelerometer axis between consecutive frames, g, at most
        ``2 x ACC_MAX_G``.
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
        """The robust ranges of a list of trials (``emg``, ``acc`` frame arrays).

        Implausible frames (non-finite, negative EMG, EMG above :data:`EMG_MAX_MV`, an axis
        beyond :data:`ACC_MAX_G`) are dropped, with a ``UserWarning`` naming the trial and
        frames; steps and the rest level are taken within the runs of frames left (ValueError
        when none is left). The trials themselves are not changed.
        """
        segs = _segments(trials)
        if not segs:
            raise ValueError("no plausible training frame: every frame is non-finite, has "
                             f"negative EMG, EMG above {EMG_MAX_MV:g} mV or |acc| above "
                             f"{ACC_MAX_G:g} g")
        emg = _robust([s.emg for s in segs], EMG_MAX_MV)
        acc = _robust([np.abs(s.acc) for s in segs], ACC_MAX_G)
        step = _robust([np.abs(np.diff(s.acc, axis=0)) for s in segs if s.n_frames > 1],
                       2.0 * ACC_MAX_G)
        return cls(emg, acc, step, rest_level(segs))

    def to_list(self) -> list[float]:
        out = [self.emg_max, self.acc_abs_max, self.acc_step_max]
        # no rest level (too few clean frames to take one): saved as a model without rest
        rest = self.emg_rest_level
        return out if rest is None or not math.isfinite(rest) else [*out, rest]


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
        EMG above this multiple of the fitted EMG value is implausible.
    stuck_frames : int
        Consecutive bit-identical EMG frames that count as a stuck sensor (4 = 200 ms).
    acc_ratio : float
        Multiple of the fitted value (value and frame-to-frame change) that is implausible.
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
            # Training data never widen a limit beyond its physical bound.
            self.emg_hi = min(EMG_MAX_MV, float(check.emg_ratio) * ranges.emg_max)
            self.acc_hi = min(ACC_MAX_G, max(ACC_LIMIT_G, float(check.acc_ratio) *
                                             ranges.acc_abs_max))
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
