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

Windowed checks (issue 32), on the last :data:`SIGNAL_WINDOW_FRAMES` (10) frames against the
per-channel and per-axis statistics of the training windows (:class:`SignalStats`, fitted with
the ranges; a model saved without them runs the frame checks only):

- ``dead_channel`` / ``dead_emg``: a channel whose window mean is below :data:`DEAD_RATIO` x
  its fitted floor (the 0.1th percentile of its window means), scaled down by the array's own
  level when the whole arm is quieter than in training (a resting arm is not dead), or the
  whole array below :data:`NEAR_ZERO_RATIO` x the fitted rest level. Up to
  :data:`DEAD_TOLERATED` such channels are a warning: the frame goes on without them
  (``dead_channel``, not safe); more are ``dead_emg`` (safe);
- ``stuck_emg``: a channel whose log-MAV spread over the window is below :data:`STUCK_RATIO`
  x its fitted typical spread (frozen, also with a tiny dither);
- ``saturated_emg``: a channel pinned at or above its fitted top (99.9th percentile of its
  window means) with a spread below :data:`SATURATED_RATIO` x its typical one;
- ``implausible_emg`` (also): more than a quarter of the channels (:data:`HIGH_SHARE`) with
  a window mean above :data:`HIGH_RATIO` x their fitted top;
- ``emg_pattern``: the window's per-channel log level far from the training windows'
  (a Mahalanobis distance per channel above :data:`PATTERN_MARGIN` x the training windows'
  99.9th percentile): noise in place of EMG, a permuted array. Not checked
  below half the fitted rest level (at rest the pattern is the noise floor's);
- ``emg_placement``: the array sits elsewhere on the arm (reversed, shifted, permuted, or
  put on another day in another place): the window's shape (log level minus its mean over
  the channels, blind to a common gain) is far from the nearest training window's (RMS
  distance over the limit: the geometric mean of the clean distance, the 99.9th percentile
  of the training windows' leave-one-trial-out nearest distances, and the moved one, the 1st
  percentile of the training windows' distances with the array shifted by one electrode;
  the clean distance when a shift is no farther), and stays far: flagged when the
  :data:`PLACEMENT_QUANTILE` (10th percentile) of the last :data:`PLACEMENT_FRAMES` (30)
  evaluated windows' distances is above the limit, until it falls below
  :data:`PLACEMENT_EXIT` (0.8) of it; sooner when the last :data:`PLACEMENT_FAST_FRAMES`
  (10) are all beyond :data:`PLACEMENT_FAST_FACTOR` (1.5) x the limit. Evaluated on windows of
  clear activity (mean level at least :data:`ACTIVITY_FROM_REST` x the fitted rest level)
  and kept through rests (the array does not move back by itself);
- ``emg_gain``: every channel louder than in training for good (an amplifier gain set too
  high): the median over the channels of the log of the channel's mean over the last
  :data:`GAIN_FRAMES` (40) frames minus its typical training log level above the training
  windows' 99.9th percentile plus :data:`GAIN_MARGIN`, for :data:`GAIN_PERSIST` (10)
  evaluated frames in a row, until it falls :data:`GAIN_EXIT` below the limit; evaluated on
  the same windows of clear activity and kept through rests. A *gain step* sets it at once:
  every channel multiplied in one frame between steady frames, from an active frame
  (:func:`gain_steps`); a step down by the same rule clears a flag a step set;
- ``acc_gravity``: the window's mean acceleration magnitude outside the training windows'
  span widened by :data:`GRAVITY_MARGIN` (no gravity: a dead sensor; twice it: a gain fault);
- ``stuck_acc``: an axis whose spread over the window is below :data:`STUCK_RATIO` x the
  smallest spread of that axis in training (frozen);
- ``acc_posture``: the direction of the window's mean acceleration more than
  :data:`POSTURE_LIMIT_DEG` from every training window's (a flipped axis);
- ``acc_mounting``: the accelerometer mounted or wired with its axes swapped or turned (a
  signed permutation of the axes), told where the arm's posture is known: at the start of a
  stream (the mean direction of its first :data:`START_FRAMES` frames after a reset) and at
  rest (the mean direction of the last :data:`MOUNT_REST_FRAMES` rest frames, kept across
  rests). Such a direction more than :data:`MOUNT_LIMIT_DEG` from the training trials' start
  posture and within :data:`MOUNT_IMAGE_DEG` of that posture seen through a swapped or turned
  mounting sets the flag, one back within :data:`MOUNT_LIMIT_DEG` clears it, any other
  direction (an unusual rest) leaves it as it was: during activity the swapped directions
  lie among the training postures. A mounting whose image lies within
  :data:`MOUNT_LIMIT_DEG` of the start posture (a *near image*: a y/z swap of the twin's)
  is told only where the posture is the start posture itself: the first frame of a stream
  that begins with an activity (no rest in its first :data:`NEAR_START_FRAMES` frames);
  nearer the image than the start posture by more than :data:`MOUNT_NEAR_MARGIN_DEG` sets
  the flag. A rest never sets it so (an idle posture leans either way by as much).
  During activity only a *mounting step* tells it: the
  reading turned in one frame into a swapped or turned image of the frame before, with
  steady frames on either side (:func:`mounting_steps`), sets the flag; a second step that
  undoes the first clears it. Off when the training trials do not start in one posture
  (within :data:`START_SPREAD_DEG`).
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from sklearn.base import BaseEstimator

from shared_control import state
from shared_control._numbers import check_number
from shared_control.control._decision import WARNINGS
from shared_control.control._rest import rest_level
from shared_control.errors import ModelFormatError

__all__ = [
    "ACC_LIMIT_G",
    "ACC_MAX_G",
    "ACTIVITY_FROM_REST",
    "DEAD_RATIO",
    "DEAD_TOLERATED",
    "EMG_MAX_MV",
    "GAIN_EXIT",
    "GAIN_FRAMES",
    "GAIN_MARGIN",
    "GAIN_PERSIST",
    "GAIN_STEP_FROM_REST",
    "GAIN_STEP_LOG",
    "GAIN_STEP_LOW",
    "GAIN_STEP_SMOOTH",
    "GRAVITY_MARGIN",
    "HIGH_RATIO",
    "HIGH_SHARE",
    "MOUNT_IMAGE_DEG",
    "MOUNT_LIMIT_DEG",
    "MOUNT_NEAR_MARGIN_DEG",
    "MOUNT_REST_FRAMES",
    "MOUNT_STEP_JUMP_G",
    "MOUNT_STEP_MATCH_G",
    "MOUNT_STEP_SMOOTH_G",
    "NEAR_START_FRAMES",
    "NEAR_ZERO_RATIO",
    "PATTERN_MARGIN",
    "PLACEMENT_EXIT",
    "PLACEMENT_FAST_FACTOR",
    "PLACEMENT_FAST_FRAMES",
    "PLACEMENT_FRAMES",
    "PLACEMENT_QUANTILE",
    "POSTURE_LIMIT_DEG",
    "RANGE_MARGIN",
    "RANGE_QUANTILE",
    "SATURATED_RATIO",
    "SIGNAL_WINDOW_FRAMES",
    "START_FRAMES",
    "START_SPREAD_DEG",
    "STUCK_RATIO",
    "SensorCheck",
    "SensorRanges",
    "SignalStats",
    "as_frame",
    "as_timestamp",
]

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

#: Frames of the windowed checks (0.5 s at 20 Hz): a sustained fault is flagged from its
#: 10th frame at the latest, well inside the 1 s target.
SIGNAL_WINDOW_FRAMES = 10
#: A channel whose window mean is below this share of its fitted floor, times the array's
#: own level when the whole array is quieter than in training (at rest), is dead: the
#: threshold follows the array so that a resting arm, all of whose channels fall together,
#: is never dead, while one silent channel among live ones is. The array's level is the 75th
#: percentile of the channels' mean / floor (a few dead channels cannot lower it). Clean
#: held-out twin windows stay above 0.58 of the floor in activity, and in the twin's rests
#: above 0.096 of the array's level (0.1th percentile of every window of its sessions).
DEAD_RATIO = 0.03
#: The whole array is dead (``dead_emg``) when its window mean level is below this share of
#: the fitted rest level (``SensorRanges.emg_rest_level``): the twin's rests stay above 0.23
#: of it, EMG at 1% of its activity falls below.
NEAR_ZERO_RATIO = 0.08
#: Dead channels the controller decides without (left out of the encoding) before it fails
#: safe: the largest count whose every draw on twin seed 0 keeps the per-frame accuracy within
#: 1 point of the clean stream's and the harmful frames at most twice its; with 3 dead the
#: harmful frames reach 2.3x (``benchmarks/results/dead_channels.json``, docs/reliability.md).
DEAD_TOLERATED = 2
#: A channel (axis) whose spread over the window is below this share of its fitted one is
#: stuck (clean windows stay above 0.19 of the typical log-MAV spread on the twin).
STUCK_RATIO = 0.05
#: A channel at or above its fitted top with a spread below this share of its typical one
#: is saturated (clean windows stay above 0.19 of it).
SATURATED_RATIO = 0.15
#: A quarter of the channels (:data:`HIGH_SHARE`) with a window mean above this multiple of
#: their fitted top is out of the fitted distribution (``implausible_emg``): a gain fault
#: raises every channel, while single real channels reach 26x their top on flexemg sessions
#: of other days (a loose electrode).
HIGH_RATIO = 2.0
HIGH_SHARE = 0.25
#: Multiple of the training windows' 99.9th percentile pattern distance that is
#: ``emg_pattern`` (on the flexemg recordings, sessions of other days reach 2.9x).
PATTERN_MARGIN = 3.5
#: Shrinkage of the EMG pattern covariance towards its diagonal (keeps the distance of
#: held-out windows near the training ones').
_PATTERN_SHRINK = 0.2
#: The pattern check runs on windows whose mean level is at least this share of the fitted
#: rest level (below it, rest: the pattern is the noise floor's).
_PATTERN_FROM_REST = 0.5
#: Once ``emg_pattern``, the pattern stays wrong until its distance falls below this share of
#: the limit (clean held-out twin windows stay below 0.5 of it).
_PATTERN_EXIT = 0.6
#: Evaluated windows (1.5 s when every frame is active) whose low quantile decides
#: ``emg_placement``: flagged when the :data:`PLACEMENT_QUANTILE` quantile of their shape
#: distances is above the limit (28 of 30 beyond it). Chosen on twin seed 0 (every user's
#: five continuous sessions) and flexemg 001 (``benchmarks/placement_limits.py``): no clean
#: frame of either is flagged (the largest quantile of a clean stream is 0.64 of the limit on
#: the twin, 0.71 on flexemg Sessions 1-2), a moved twin array is flagged on at least 98.9%
#: of its activity frames; 20 windows or a median false-alarmed on flexemg Session 2.
PLACEMENT_FRAMES = 30
#: See :data:`PLACEMENT_FRAMES`.
PLACEMENT_QUANTILE = 0.1
#: The fast tier of ``emg_placement``: flagged at once, before the sustained rule has its
#: :data:`PLACEMENT_FRAMES` windows, when the :data:`PLACEMENT_QUANTILE` quantile of the last
#: this many evaluated windows is beyond :data:`PLACEMENT_FAST_FACTOR` x the limit (a moved
#: array is far beyond it from its first windows, a clean stream's short runs of far windows
#: are not). Chosen by ``benchmarks/placement_limits.py`` (``fast_chosen``) on twin seed 0 and
#: flexemg 001: no clean frame flagged, the earliest first flag of a moved array.
PLACEMENT_FAST_FRAMES = 10
#: See :data:`PLACEMENT_FAST_FRAMES`.
PLACEMENT_FAST_FACTOR = 1.5
#: Once ``emg_placement``, the array stays moved until that quantile falls below this share
#: of the limit.
PLACEMENT_EXIT = 0.8
#: ``emg_placement`` and ``emg_gain`` read only windows whose mean level is at least this
#: multiple of the fitted rest level (clear activity): the idle movements of a rest, weak
#: and of shapes no training window has, put the quantile above the limit in clean twin
#: sessions (1,132 false-alarm frames on seed 0 from 0.5 x the rest level, 260 from 1 x);
#: from 1.5 x, none. A gentle stretch of an activity below it is not read either.
ACTIVITY_FROM_REST = 1.5
# the quantile's index among the PLACEMENT_FRAMES distances (the 3rd smallest)
_PLACEMENT_K = max(0, round(PLACEMENT_QUANTILE * PLACEMENT_FRAMES) - 1)
# the same quantile's index among the PLACEMENT_FAST_FRAMES latest ones (the smallest)
_PLACEMENT_FAST_K = max(0, round(PLACEMENT_QUANTILE * PLACEMENT_FAST_FRAMES) - 1)
#: Training windows kept as the shape references (every k-th window up to this many): the
#: nearest-neighbour search is this many x n_channels per evaluated frame.
_MAX_SHAPES = 2000
#: Percentile of the distances of the training windows shifted by one electrode that stands
#: for a moved array's in the ``emg_placement`` limit (its low end: a moved array is flagged
#: when 28 of 30 windows are beyond the limit).
_MOVED_QUANTILE = 1.0
#: Contiguous blocks one training trial is cut into when the model has only one trial, so
#: that the limit is still taken against references of other stretches of the recording
#: (not a window's overlapping neighbours).
_SHAPE_BLOCKS = 5
#: The gravity span is the training windows' [0.1th, 99.9th] percentile of the mean
#: magnitude, divided / multiplied by this.
GRAVITY_MARGIN = 1.3
#: Largest angle, degrees, between a window's mean acceleration and the nearest training
#: window's before ``acc_posture`` (clean held-out twin windows stay within 12 degrees).
POSTURE_LIMIT_DEG = 30.0
#: Training directions kept for the posture check (every k-th window up to this many).
_MAX_POSTURES = 512
#: Frames after a reset (and of each training trial's start) whose mean direction is the
#: start posture: every training trial starts with the arm at rest before the first
#: activity. The settings of ``acc_mounting`` were chosen by ``benchmarks/mounting_check.py``
#: on twin seed 0 (no clean frame flagged, the most of an x/z swap's frames).
START_FRAMES = 1
#: The training trials' start postures must lie within this many degrees of their mean
#: (the largest angle) for ``acc_mounting``; else it is off.
START_SPREAD_DEG = 15.0
#: Fewest training trials a start posture is fitted on.
_MIN_STARTS = 3
#: ``acc_mounting``: a start or rest direction beyond this many degrees from the start
#: posture ...
MOUNT_LIMIT_DEG = 40.0
#: ... and within this many degrees of a swapped or turned mounting's image of it (narrow:
#: a resting arm's idle posture shifts move it by up to 20 degrees).
MOUNT_IMAGE_DEG = 10.0
#: ``acc_mounting`` for a mounting whose image of the start posture lies within
#: MOUNT_LIMIT_DEG of it (a y/z swap moves the twin's start posture by about 21 degrees): a
#: direction nearer that *near image* than the start posture by more than this many
#: degrees sets the flag, and one back in the start posture must be nearer it than every
#: near image by as much to clear it. Near images closer to the start posture than twice
#: this are left out (no direction can tell them). None: near images are not judged.
MOUNT_NEAR_MARGIN_DEG: float | None = 3.0
#: A stream's start is judged against the near images only once its first this many frames
#: (1 s) held no rest frame: a stream that begins with an activity starts in the start
#: posture, as every training trial does; one that begins at rest, in an idle posture that
#: leans either way by as much as a near image lies. A rest never sets the flag by a near
#: image; one nearer the start posture than every near image by the margin clears it.
NEAR_START_FRAMES = 20
#: Rest frames (2 s) whose mean direction is the rest posture (a rolling window of the
#: frames the rest watch called rest, kept across rests: an idle posture shift lasts 1-3 s).
MOUNT_REST_FRAMES = 40
#: ``acc_mounting`` during activity: a *mounting step*, the reading turned at once into a
#: swapped or turned image of itself (a sensor rotated or re-wired in use). The step from
#: frame t-1 to frame t is one when the reading jumps by more than this many g ...
MOUNT_STEP_JUMP_G = 0.15
#: ... while the frames on either side of it (t-2 to t-1 and t to t+1) move by less than this
#: many g (a movement of the arm turns the reading over several frames, a step in one) ...
MOUNT_STEP_SMOOTH_G = 0.05
#: ... and frame t read back through one of the 47 mountings lies within this many g of
#: frame t-1. Judged at frame t+1; the three settings were chosen by
#: ``benchmarks/mounting_check.py`` on twin seed 0 (no clean frame flagged).
MOUNT_STEP_MATCH_G = 0.05
#: Frames (2 s) of the ``emg_gain`` statistic: the median over the channels of the log of
#: each channel's mean over them minus its typical training log level. Longer than the 10
#: frames of the other checks because a user's effort moves every channel together for a
#: moment; a gain fault moves them for good.
GAIN_FRAMES = 40
#: Margin, log units, on the training windows' 99.9th percentile of that statistic that is
#: the ``emg_gain`` limit (x1.65 of the level). Chosen with :data:`GAIN_PERSIST` and
#: :data:`GAIN_EXIT` by ``benchmarks/placement_limits.py`` (``gain_chosen``) on twin seed 0
#: (every user's five continuous sessions at difficulties 1.0 and 1.5) and flexemg 001: no
#: clean frame flagged, then the most of a gain of 4's frames for the user with the fewest.
GAIN_MARGIN = 0.5
#: Consecutive evaluated frames above the limit before ``emg_gain``: a strong contraction of
#: a real user can lift the statistic beyond it for a few frames (flexemg 001-Session1Test).
GAIN_PERSIST = 10
#: Once ``emg_gain``, the gain stays wrong until the statistic falls this far (log units)
#: below the limit (a factor of 20): the quiet stretches of activity at a gain of 4 fall
#: below it by less, so in practice only ``reset()`` or a gain step back clears it.
GAIN_EXIT = 3.0
#: Fewest training windows the windowed statistics are fitted on (else: none).
_MIN_WINDOWS = 50
#: Floor of a MAV before its logarithm, mV (a dead channel reads 0).
_TINY_MV = 1e-9

#: ``emg_gain`` at once: a *gain step*, every channel's level multiplied in one frame (an
#: amplifier's gain switched in use). The step from frame t-1 to t is one when the median over
#: the channels of the log ratio of the two frames is above this (log units: x3) ...
GAIN_STEP_LOG = 1.1
#: ... its 10th percentile above this (nearly every channel rose: a contraction raises the
#: active ones) ...
GAIN_STEP_LOW = 0.5
#: ... and the median log ratio of the frames on either side (t-2 to t-1 and t to t+1) within
#: this of 0 (steady: a contraction rises over several frames). Judged at frame t+1; a step
#: down by the same rule clears a flag a step set. The three settings were chosen by
#: ``benchmarks/gain_steps.py`` on twin seed 0 and the real flexemg recordings (no clean step).
GAIN_STEP_SMOOTH = 0.4
#: ... and a step up the frame before it at least this many times the fitted rest level
#: (mean over the channels): an arm at rest may start an activity in one frame, an active
#: arm does not multiply every channel at once. Chosen with the three above.
GAIN_STEP_FROM_REST = 1.0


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
    for k, t in enumerate(trials):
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
                                       n_frames=int(stop - start), trial=k,
                                       start=int(start)))
    return out


def _robust(values: list[np.ndarray], bound: float) -> float:
    """RANGE_MARGIN x the largest per-column RANGE_QUANTILE percentile, at most ``bound``."""
    values = [v for v in values if len(v)]
    if not values:
        return 0.0
    q = np.percentile(np.concatenate(values), RANGE_QUANTILE, axis=0)
    return float(min(bound, RANGE_MARGIN * float(np.max(q))))


def _windows(x: np.ndarray, w: int) -> np.ndarray:
    """Means of every run of ``w`` consecutive rows of ``x``, ``(n - w + 1, cols)``."""
    c = np.cumsum(np.r_[np.zeros((1, x.shape[1])), x], axis=0)
    return (c[w:] - c[:-w]) / w


def _window_std(x: np.ndarray, w: int) -> np.ndarray:
    m = _windows(x, w)
    return np.sqrt(np.maximum(_windows(x * x, w) - m * m, 0.0))


def _shape(log_level: np.ndarray) -> np.ndarray:
    """Log levels minus their mean over the channels (the last axis): blind to a common gain."""
    return log_level - log_level.mean(axis=-1, keepdims=True)


def _nearest(x: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Each row's RMS (over the channels) distance to its nearest row of ``ref``."""
    r2 = (ref * ref).sum(axis=1)
    out = [((x[i:i + 512] ** 2).sum(axis=1)[:, None] + r2 - 2.0 * x[i:i + 512] @ ref.T)
           .min(axis=1) for i in range(0, len(x), 512)]
    return np.sqrt(np.maximum(np.concatenate(out), 0.0) / x.shape[1])


def _unit(v: np.ndarray) -> np.ndarray | None:
    """``v`` over its norm; None when it is too short to have a direction (no gravity)."""
    n = float(np.sqrt(v @ v))
    return v / n if n > 0.1 else None


def _start_posture(segs) -> np.ndarray | None:
    """The mean direction of the training trials' first START_FRAMES frames; None with
    fewer than _MIN_STARTS trials or when they spread beyond START_SPREAD_DEG."""
    dirs = [u for s in segs if getattr(s, "start", None) == 0 and s.n_frames >= START_FRAMES
            and (u := _unit(np.asarray(s.acc[:START_FRAMES], dtype=np.float64)
                            .mean(axis=0))) is not None]
    if len(dirs) < _MIN_STARTS:
        return None
    ref = _unit(np.mean(dirs, axis=0))
    if ref is None or float(np.min(np.asarray(dirs) @ ref)) < math.cos(
            math.radians(START_SPREAD_DEG)):
        return None
    return ref


def _signed_permutations() -> np.ndarray:
    """The 47 swapped or turned mountings: every signed permutation matrix of the axes but
    the identity, ``(47, 3, 3)``; the reading through mounting k is ``MOUNTINGS[k] @ a``."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            m[np.arange(3), perm] = signs
            if not (m == np.eye(3)).all():
                out.append(m)
    return np.asarray(out)


_MOUNTINGS = _signed_permutations()


def _composition_table() -> np.ndarray:
    """``[k, j]``: the mounting of mounting j followed by mounting k (-1: none, the two undo
    each other)."""
    flat = _MOUNTINGS.reshape(len(_MOUNTINGS), -1)
    out = np.full((len(_MOUNTINGS), len(_MOUNTINGS)), -1)
    for k, mk in enumerate(_MOUNTINGS):
        for j, mj in enumerate(_MOUNTINGS):
            hit = np.flatnonzero((flat == (mk @ mj).ravel()).all(axis=1))
            out[k, j] = hit[0] if len(hit) else -1
    return out


_MOUNT_AFTER = _composition_table()


def mounting_images(ref: np.ndarray) -> np.ndarray:
    """The start posture ``ref`` as read through every swapped or turned mounting (the 47
    signed permutations of the axes other than the identity) that moves it more than
    MOUNT_LIMIT_DEG, ``(k, 3)`` unit vectors."""
    img = _MOUNTINGS @ np.asarray(ref, dtype=np.float64)
    return img[img @ ref < math.cos(math.radians(MOUNT_LIMIT_DEG))].reshape(-1, 3)


def mounting_steps(acc: np.ndarray) -> np.ndarray:
    """The mounting steps of a run of accepted accelerometer frames ``acc`` (``(n, 3)``, g):
    ``[j]`` is the index of the mounting (into the 47 signed permutations) whose step ends at
    frame ``j - 1``, judged at frame ``j`` (the frame after it), -1 for none. A step: the
    reading jumps by more than MOUNT_STEP_JUMP_G between frames t-1 and t, moves by less than
    MOUNT_STEP_SMOOTH_G on either side of that, and frame t read back through the mounting
    lies within MOUNT_STEP_MATCH_G of frame t-1."""
    a = np.asarray(acc, dtype=np.float64)
    out = np.full(len(a), -1)
    if len(a) < 4:
        return out
    t = np.arange(2, len(a) - 1)
    jump = np.sqrt(((a[t] - a[t - 1]) ** 2).sum(axis=1))
    before = np.sqrt(((a[t - 1] - a[t - 2]) ** 2).sum(axis=1))
    after = np.sqrt(((a[t + 1] - a[t]) ** 2).sum(axis=1))
    c = t[(jump > MOUNT_STEP_JUMP_G) & (before < MOUNT_STEP_SMOOTH_G)
          & (after < MOUNT_STEP_SMOOTH_G)]
    if len(c):
        back = np.einsum("kji,tj->tki", _MOUNTINGS, a[c])  # each mounting's inverse: M.T
        miss = np.sqrt(((back - a[c - 1][:, None, :]) ** 2).sum(axis=2))
        k = miss.argmin(axis=1)
        ok = miss[np.arange(len(c)), k] < MOUNT_STEP_MATCH_G
        out[c[ok] + 1] = k[ok]
    return out


def mounting_near_images(ref: np.ndarray) -> np.ndarray:
    """The start posture ``ref`` as read through the mountings that move it by at least
    twice MOUNT_NEAR_MARGIN_DEG but no more than MOUNT_LIMIT_DEG (``(k, 3)`` unit vectors;
    none when MOUNT_NEAR_MARGIN_DEG is None)."""
    if MOUNT_NEAR_MARGIN_DEG is None:
        return np.zeros((0, 3))
    img = _MOUNTINGS @ np.asarray(ref, dtype=np.float64)
    cos = img @ ref
    keep = (cos >= math.cos(math.radians(MOUNT_LIMIT_DEG))) & (
        cos <= math.cos(math.radians(2.0 * MOUNT_NEAR_MARGIN_DEG)))
    return img[keep].reshape(-1, 3)


def mounting_judgements(directions: np.ndarray, ref: np.ndarray, images: np.ndarray,
                        near: np.ndarray | None = None, near_flags: bool = True) -> np.ndarray:
    """What start or rest postures say of ``acc_mounting``, for ``(m, 3)`` ``directions``
    (any length; shorter than 0.1 has no direction): 0 within MOUNT_LIMIT_DEG of ``ref``
    (mounted right), 1 beyond it and within MOUNT_IMAGE_DEG of an image (mounted wrongly),
    -1 otherwise (a posture that says nothing either way). With ``near`` images
    (:func:`mounting_near_images`), a direction within MOUNT_LIMIT_DEG of one of them and
    nearer it than ``ref`` by more than MOUNT_NEAR_MARGIN_DEG is 2 (unless ``near_flags``
    is False: a rest, whose idle posture may lean that way), and a 0 needs ``ref`` nearer
    than every one of them by as much (-1 between the two)."""
    d = np.atleast_2d(np.asarray(directions, dtype=np.float64))
    norm = np.sqrt((d * d).sum(axis=1))
    u = d / np.where(norm > 0.1, norm, 1.0)[:, None]
    near_ref = u @ ref >= math.cos(math.radians(MOUNT_LIMIT_DEG))
    wrong = ((u @ images.T).max(axis=1) if len(images) else np.full(len(u), -1.0)) >= (
        math.cos(math.radians(MOUNT_IMAGE_DEG)))
    right, by_near = near_ref, np.zeros(len(u), dtype=bool)
    if near is not None and len(near) and MOUNT_NEAR_MARGIN_DEG is not None:
        to_ref = np.degrees(np.arccos(np.clip(u @ ref, -1.0, 1.0)))
        to_near = np.degrees(np.arccos(np.clip(u @ near.T, -1.0, 1.0))).min(axis=1)
        if near_flags:
            by_near = (to_near + MOUNT_NEAR_MARGIN_DEG < to_ref) & (to_near <= MOUNT_LIMIT_DEG)
        right = near_ref & (to_ref + MOUNT_NEAR_MARGIN_DEG < to_near)
    out = np.where(right, 0, np.where(by_near, 2, np.where(wrong, 1, -1)))
    return np.where(norm > 0.1, out, -1)


def _ratio_stats(ratios: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The median, 10th and 90th percentiles over the channels (nearest rank) of
    ``(n, c)`` log ratios of consecutive frames."""
    r = np.atleast_2d(ratios)
    c = r.shape[1]
    k = [(c - 1) // 10, (c - 1) // 2, c - 1 - (c - 1) // 10]
    part = np.partition(r, k, axis=1)
    return part[:, k[1]], part[:, k[0]], part[:, k[2]]


def _gain_step_rule(med: np.ndarray, low: np.ndarray, high: np.ndarray,
                    active: np.ndarray) -> np.ndarray:
    """The gain step of the middle of each 3 consecutive ratios' statistics: ``[j]`` for the
    ratio ``j + 1``; +1 up, -1 down, 0 none. ``active``: whether the frame before each ratio
    was active (a step up needs it: GAIN_STEP_FROM_REST)."""
    steady = np.maximum(np.abs(med[:-2]), np.abs(med[2:])) < GAIN_STEP_SMOOTH
    m, lo, hi = med[1:-1], low[1:-1], high[1:-1]
    up = steady & (m > GAIN_STEP_LOG) & (lo > GAIN_STEP_LOW) & active[1:-1]
    down = steady & (m < -GAIN_STEP_LOG) & (hi < -GAIN_STEP_LOW)
    return up.astype(int) - down.astype(int)


def gain_steps(emg: np.ndarray, active_from: float = 0.0) -> np.ndarray:
    """The gain steps of a run of accepted EMG frames ``emg`` (``(n, c)``, mV): ``[j]`` is +1
    (a step up) or -1 (down) for a step from frame ``j - 2`` to ``j - 1``, judged at frame
    ``j`` (the frame after it), 0 for none. A step: the median over the channels of the log
    ratio of the two frames beyond GAIN_STEP_LOG (up) or below its negative (down), nearly
    every channel with it (the 10th percentile beyond GAIN_STEP_LOW, the 90th below its
    negative), and the median log ratio of the frames on either side within
    GAIN_STEP_SMOOTH of 0; a step up also needs the frame before it active (its mean over
    the channels at least ``active_from``, mV: GAIN_STEP_FROM_REST x the fitted rest
    level)."""
    e = np.asarray(emg, dtype=np.float64)
    x = np.log(np.maximum(e, _TINY_MV))
    out = np.zeros(len(x), dtype=int)
    if len(x) < 4:
        return out
    med, low, high = _ratio_stats(x[1:] - x[:-1])  # [k]: frame k + 1 against frame k
    out[3:] = _gain_step_rule(med, low, high, e[:-1].mean(axis=1) >= active_from)
    return out


def _training_logs(segs, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The window means (mV), their logs and each window's training trial, over the runs of
    frames ``segs`` (each at least ``w`` frames; segments of one trial share its index,
    without a trial index a segment is its own)."""
    means = np.concatenate([_windows(s.emg, w) for s in segs])
    groups = np.concatenate([np.full(s.n_frames - w + 1, getattr(s, "trial", i))
                             for i, s in enumerate(segs)])
    return means, np.log(np.maximum(means, _TINY_MV)), groups


def _placement_fit(logs: np.ndarray,
                   groups: np.ndarray) -> tuple[np.ndarray, float, float] | None:
    """The ``emg_placement`` references and the two distances its limit is placed between.

    ``groups`` is each window's training trial. The references are every k-th window's shape
    (at most :data:`_MAX_SHAPES`). ``clean`` is the 99.9th percentile of each reference's
    distance to the nearest reference of the other trials (a held-out trial is as far from
    the training ones as another day's, not as a window from its overlapping neighbours);
    with one trial, its :data:`_SHAPE_BLOCKS` contiguous blocks stand in for trials.
    ``moved`` is the :data:`_MOVED_QUANTILE` percentile of the references' distances to the
    nearest reference with the array shifted by one electrode either way (the smallest move
    the check is for). Both RMS over the channels, log mV; None when ``clean`` is not a
    positive distance.
    """
    keep = np.arange(0, len(logs), max(1, -(-len(logs) // _MAX_SHAPES)))
    ref, grp = _shape(logs[keep]), groups[keep]
    if len(np.unique(grp)) < 2:
        grp = np.arange(len(ref)) * _SHAPE_BLOCKS // len(ref)
    loo = [_nearest(ref[grp == g], ref[grp != g]) for g in np.unique(grp)]
    clean = float(np.percentile(np.concatenate(loo), 99.9))
    if not (math.isfinite(clean) and clean > 0):
        return None
    moved = float(np.percentile(np.concatenate(
        [_nearest(np.roll(ref, k, axis=1), ref) for k in (-1, 1)]), _MOVED_QUANTILE))
    return ref, clean, moved


def _placement_limit(clean: float, moved: float) -> float:
    """The ``emg_placement`` limit: the geometric mean of the clean and the moved distance, so
    that a clean window at the one and a moved window at the other are the same factor from
    it; the clean distance when a move is no farther (the limit never falls below what the
    user's own held-out trials reach).

    The clean distance alone is too tight for a user whose shifted array is far: a new trial
    whose co-contraction lies outside the few training trials of its activity stays beyond
    it in the weak windows of that activity (docs/reliability.md). On twin seed 0 the limit
    is 1.0 to 1.42 x the clean distance, and a moved array is flagged as often as at the
    clean distance; a fixed 1.1 x loses the shifted array of users whose shift is near
    (``benchmarks/placement_limits.py``, ``limit_table``)."""
    return math.sqrt(clean * max(clean, moved))


def _shape_references(logs: np.ndarray, groups: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The ``emg_placement`` references and limit (:func:`_placement_fit`,
    :func:`_placement_limit`) from the training windows' log levels and trials."""
    fit = _placement_fit(logs, groups)
    if fit is None:
        return None
    ref, clean, moved = fit
    limit = _placement_limit(clean, moved)
    return (ref, limit) if math.isfinite(limit) and limit > 0 else None


class SignalStats:
    """Per-channel and per-axis statistics of the training windows for the windowed checks.

    Every statistic is taken over the windows of :data:`SIGNAL_WINDOW_FRAMES` frames of the
    plausible training frames (``SensorRanges.of``); see the module docstring for the checks.

    Attributes
    ----------
    emg_floor, emg_top : (n_channels,) float
        The 0.1th and 99.9th percentile of each channel's window means, mV.
    emg_spread : (n_channels,) float
        Each channel's median standard deviation of log MAV within a window.
    emg_log_mean : (n_channels,) float
        Each channel's mean log window mean (log mV).
    emg_precision : (n_channels, n_channels) float
        Inverse of the (shrunk) covariance of the log window means.
    pattern_limit : float
        The ``emg_pattern`` limit of the distance (:meth:`pattern_distance`).
    gravity : (2,) float
        The span of a window's mean acceleration magnitude, g.
    acc_spread : (3,) float
        Each axis's smallest standard deviation within a training window (0.1th pct), g.
    postures : (m, 3) float
        Unit directions of training windows' mean acceleration.
    shapes : (k, n_channels) float32 or None
        The ``emg_placement`` references: training windows' log window means minus their mean
        over the channels (log mV); None for a model saved before them (the check is off).
    shape_limit : float or None
        The ``emg_placement`` limit of the RMS distance to the nearest reference
        (:meth:`shape_distance`), log mV; None with ``shapes``.
    gain_limit : float or None
        The ``emg_gain`` limit of :meth:`gain_level` over :data:`GAIN_FRAMES` frames, log
        units: the training windows' 99.9th percentile plus :data:`GAIN_MARGIN`; None for a
        model saved before it, or trained on no run of :data:`GAIN_FRAMES` frames (the check
        is off).
    start_posture : (3,) float or None
        The ``acc_mounting`` reference: the unit mean direction of the training trials' first
        :data:`START_FRAMES` frames; None for a model saved before it, or when the trials do
        not start in one posture (the check is off).
    """

    _ARRAYS = ("emg_floor", "emg_top", "emg_spread", "emg_log_mean", "emg_precision",
               "gravity", "acc_spread", "postures")

    def __init__(self, emg_floor, emg_top, emg_spread, emg_log_mean, emg_precision,
                 pattern_limit: float, gravity, acc_spread, postures, shapes=None,
                 shape_limit: float | None = None, gain_limit: float | None = None,
                 start_posture=None) -> None:
        f = np.float64
        self.emg_floor = np.asarray(emg_floor, dtype=f)
        self.emg_top = np.asarray(emg_top, dtype=f)
        self.emg_spread = np.asarray(emg_spread, dtype=f)
        self.emg_log_mean = np.asarray(emg_log_mean, dtype=f)
        self.emg_precision = np.asarray(emg_precision, dtype=f)
        self.pattern_limit = float(pattern_limit)
        self.gravity = np.asarray(gravity, dtype=f)
        self.acc_spread = np.asarray(acc_spread, dtype=f)
        self.postures = np.asarray(postures, dtype=f)
        n = self.emg_floor.shape
        if not (len(n) == 1 and n[0] >= 1 and self.emg_top.shape == n
                and self.emg_spread.shape == n and self.emg_log_mean.shape == n
                and self.emg_precision.shape == (n[0], n[0]) and self.gravity.shape == (2,)
                and self.acc_spread.shape == (3,) and self.postures.ndim == 2
                and self.postures.shape[1] == 3 and len(self.postures) >= 1):
            raise ValueError("signal statistics: inconsistent shapes")
        if not all(np.isfinite(getattr(self, k)).all() for k in self._ARRAYS) or not (
                np.isfinite(self.pattern_limit) and self.pattern_limit > 0):
            raise ValueError("signal statistics: non-finite values")
        if ((self.emg_floor < 0).any() or (self.emg_top < self.emg_floor).any()
                or (self.emg_spread < 0).any() or (self.acc_spread < 0).any()
                or not 0 <= self.gravity[0] <= self.gravity[1]):
            raise ValueError("signal statistics: negative spreads or crossed spans")
        if (shapes is None) != (shape_limit is None):
            raise ValueError("signal statistics: shape references without their limit, or "
                             "a limit without references")
        self.shapes = None if shapes is None else np.asarray(shapes, dtype=np.float32)
        self.shape_limit = None if shape_limit is None else float(shape_limit)
        if self.shapes is not None:
            if not (self.shapes.ndim == 2 and self.shapes.shape[1] == n[0]
                    and 1 <= len(self.shapes) <= _MAX_SHAPES):
                raise ValueError("signal statistics: shape references of shape "
                                 f"{self.shapes.shape}, expected (1 to {_MAX_SHAPES}, {n[0]})")
            if not (np.isfinite(self.shapes).all() and math.isfinite(self.shape_limit)
                    and self.shape_limit > 0):
                raise ValueError("signal statistics: non-finite shape references or limit")
        self.gain_limit = None if gain_limit is None else float(gain_limit)
        if self.gain_limit is not None and not math.isfinite(self.gain_limit):
            raise ValueError("signal statistics: non-finite gain limit")
        self.start_posture = None if start_posture is None else np.asarray(start_posture,
                                                                          dtype=f)
        if self.start_posture is not None and not (
                self.start_posture.shape == (3,) and np.isfinite(self.start_posture).all()
                and abs(float(self.start_posture @ self.start_posture) - 1.0) < 1e-6):
            raise ValueError("signal statistics: the start posture is not a unit 3-vector")

    @property
    def n_channels(self) -> int:
        return int(self.emg_floor.size)

    def __eq__(self, other) -> bool:
        if not isinstance(other, SignalStats):
            return NotImplemented
        same_shapes = (self.shape_limit == other.shape_limit and (
            self.shapes is None if other.shapes is None
            else self.shapes is not None and np.array_equal(self.shapes, other.shapes)))
        same_start = (self.start_posture is None if other.start_posture is None
                      else self.start_posture is not None
                      and np.array_equal(self.start_posture, other.start_posture))
        return same_shapes and same_start and self.pattern_limit == other.pattern_limit and (
            self.gain_limit == other.gain_limit) and all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in self._ARRAYS)

    __hash__ = None  # mutable arrays inside

    def pattern_distance(self, log_level: np.ndarray) -> float:
        """The distance of a window's log window means from the training windows': the
        Mahalanobis distance divided by the square root of the channel count (about 1 for a
        training window)."""
        x = log_level - self.emg_log_mean
        return float(math.sqrt(max(float(x @ self.emg_precision @ x), 0.0) / x.size))

    def gain_level(self, mean: np.ndarray) -> float:
        """The ``emg_gain`` statistic of a window's per-channel mean MAV (mV): the median over
        the channels of its log minus the channel's typical training log level, log units
        (about 0 for a typical window; ``log 4`` higher for the same window at gain 4)."""
        return float(np.median(np.log(np.maximum(mean, _TINY_MV)) - self.emg_log_mean))

    def shape_distance(self, log_level: np.ndarray) -> float:
        """The RMS distance, log mV, of a window's shape (its log window means minus their
        mean over the channels) to the nearest training window's (``shapes``); 0 when the
        model has no references."""
        if self.shapes is None:
            return 0.0
        return float(_nearest(_shape(log_level)[None, :], self.shapes.astype(np.float64))[0])

    @classmethod
    def of(cls, segments, w: int = SIGNAL_WINDOW_FRAMES) -> SignalStats | None:
        """The statistics of the plausible runs of training frames (``emg``, ``acc``); None
        with fewer than 50 windows (too few to fit them)."""
        segs = [s for s in segments if s.n_frames >= w]
        if sum(s.n_frames - w + 1 for s in segs) < _MIN_WINDOWS:
            return None
        means, logs, groups = _training_logs(segs, w)
        spread = np.concatenate([_window_std(np.log(np.maximum(s.emg, _TINY_MV)), w)
                                 for s in segs])
        mu = logs.mean(axis=0)
        cov = np.atleast_2d(np.cov(logs.T))
        cov = (1.0 - _PATTERN_SHRINK) * cov + _PATTERN_SHRINK * np.diag(np.diag(cov))
        # a channel constant in training (never in real EMG) must not make the matrix singular
        cov += np.eye(len(cov)) * max(1e-12, 1e-9 * float(np.trace(cov)) / len(cov))
        precision = np.linalg.inv(cov)
        x = logs - mu
        dist = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", x, precision, x), 0.0) / x.shape[1])
        acc = np.concatenate([_windows(s.acc, w) for s in segs])
        mag = np.concatenate([_windows(np.linalg.norm(s.acc, axis=1)[:, None], w)[:, 0]
                              for s in segs])
        acc_spread = np.percentile(np.concatenate([_window_std(s.acc, w) for s in segs]),
                                   0.1, axis=0)
        norm = np.linalg.norm(acc, axis=1)
        dirs = acc[norm > 0.1] / norm[norm > 0.1, None]
        if not len(dirs):
            return None
        dirs = dirs[::max(1, -(-len(dirs) // _MAX_POSTURES))]
        lo, hi = np.percentile(mag, [0.1, 99.9])
        shapes, shape_limit = _shape_references(logs, groups) or (None, None)
        long = [s.emg for s in segs if s.n_frames >= GAIN_FRAMES]
        gain_limit = None
        if long:
            g = np.concatenate([np.median(np.log(np.maximum(_windows(e, GAIN_FRAMES), _TINY_MV))
                                          - mu, axis=1) for e in long])
            gain_limit = float(np.percentile(g, 99.9)) + GAIN_MARGIN
        try:
            return cls(np.percentile(means, 0.1, axis=0), np.percentile(means, 99.9, axis=0),
                       np.median(spread, axis=0), mu, precision,
                       PATTERN_MARGIN * float(np.percentile(dist, 99.9)),
                       [lo / GRAVITY_MARGIN, hi * GRAVITY_MARGIN], acc_spread, dirs,
                       shapes, shape_limit, gain_limit, _start_posture(segs))
        except ValueError:  # degenerate training data (e.g. a constant pattern): no checks
            return None

    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """A small JSON part and the named arrays."""
        meta = {"type": "SignalStats", "version": 1, "window_frames": SIGNAL_WINDOW_FRAMES,
                "pattern_limit": self.pattern_limit}
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        if self.shapes is not None:  # version 2: with the emg_placement references
            meta |= {"version": 2, "shape_limit": self.shape_limit}
            arrays["shapes"] = self.shapes.astype(np.float32)
        if self.gain_limit is not None:  # version 3: with the emg_gain limit
            meta |= {"version": 3, "gain_limit": self.gain_limit}
        if self.start_posture is not None:  # version 4: with the acc_mounting reference
            meta["version"] = 4
            arrays["start_posture"] = self.start_posture
        return meta, arrays

    @classmethod
    def from_state(cls, meta, arrays) -> SignalStats:
        """Rebuild :meth:`to_state`'s statistics; ModelFormatError naming any bad field.

        A version-1 state (saved before the ``emg_placement`` references) loads with that
        check off, a version-1 or 2 state (saved before the ``emg_gain`` limit) with
        ``emg_gain`` off, a state before version 4 with ``acc_mounting`` off. From version 3,
        the references are there when ``shape_limit`` is, the gain limit when
        ``gain_limit`` is; from version 4 the start posture when ``start_posture`` is."""
        version = state.check_type(meta, "SignalStats", supported_versions=(1, 2, 3, 4))
        state.check_field(meta, "window_frames", int, choices=[SIGNAL_WINDOW_FRAMES])
        limit = state.check_field(meta, "pattern_limit", float, low=1e-12, high=1e12)
        got = {k: state.check_array(arrays, k, dtype="f", finite=True, low=-1e12, high=1e12)
               for k in cls._ARRAYS}
        if version == 2 or (version >= 3 and ("shape_limit" in meta or "shapes" in arrays)):
            n = got["emg_floor"].shape[-1] if got["emg_floor"].ndim == 1 else None
            got["shape_limit"] = state.check_field(meta, "shape_limit", float, low=1e-12,
                                                   high=1e12)
            got["shapes"] = state.check_array(arrays, "shapes", dtype=np.float32,
                                              shape=(None, n), finite=True, low=-1e6,
                                              high=1e6)
        if version == 3 or (version >= 4 and "gain_limit" in meta):
            got["gain_limit"] = state.check_field(meta, "gain_limit", float, low=-1e3,
                                                  high=1e3)
        if version >= 4:
            got["start_posture"] = state.check_array(arrays, "start_posture", dtype="f",
                                                     shape=(3,), finite=True, low=-1.0,
                                                     high=1.0)
        try:
            return cls(pattern_limit=limit, **got)
        except ValueError as exc:
            raise ModelFormatError(f"state field 'signals': {exc}") from None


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
    signals : SignalStats or None
        The statistics of the windowed checks; None for a model fitted before them (or on too
        few frames): those checks are off.
    """

    emg_max: float
    acc_abs_max: float
    acc_step_max: float
    emg_rest_level: float | None = None
    signals: SignalStats | None = None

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
        return cls(emg, acc, step, rest_level(segs), SignalStats.of(segs))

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
        self.stats = None if ranges is None else ranges.signals
        rest = None if ranges is None else ranges.emg_rest_level
        self.near_zero = (NEAR_ZERO_RATIO * rest if rest is not None and math.isfinite(rest)
                          else 0.0)
        # at rest the EMG pattern is the noise floor's: the pattern check waits for activity
        self.pattern_from = (_PATTERN_FROM_REST * rest if rest is not None
                             and math.isfinite(rest) else 0.0)
        self.activity_from = (ACTIVITY_FROM_REST * rest if rest is not None
                              and math.isfinite(rest) else 0.0)
        self.step_from = (GAIN_STEP_FROM_REST * rest if rest is not None
                          and math.isfinite(rest) else 0.0)
        w = SIGNAL_WINDOW_FRAMES
        if self.stats is not None:
            st = self.stats
            self._emg_ring = np.zeros((w, st.n_channels))
            self._log_ring = np.zeros((w, st.n_channels))
            self._acc_ring = np.zeros((w, 3))
            self._floor = np.maximum(st.emg_floor, _TINY_MV)
            self._dead_level = DEAD_RATIO * st.emg_floor
            self._stuck_spread = STUCK_RATIO * st.emg_spread
            self._sat_spread = SATURATED_RATIO * st.emg_spread
            self._high = HIGH_RATIO * st.emg_top
            self._acc_stuck = STUCK_RATIO * st.acc_spread
            self._posture_cos = math.cos(math.radians(POSTURE_LIMIT_DEG))
            # the typical level of each channel, in place of a dead one for the layers that
            # read levels (the EMG sub-task model, the rest watch)
            self.typical = np.exp(st.emg_log_mean)
            if st.shapes is not None:
                # the product in float32 (half the time of float64); its rounding, 1e-7 of
                # the squared norms, is far below any distance near the limit
                ref = st.shapes
                self._shape_ref = ref
                self._shape_r2 = (ref.astype(np.float64) ** 2).sum(axis=1)
                self._shape_scale = 1.0 / (st.shape_limit * math.sqrt(st.n_channels))
            if st.gain_limit is not None:
                self._gain_ring = np.zeros((GAIN_FRAMES, st.n_channels))
            if st.start_posture is not None:
                self._mount_ref = st.start_posture
                self._mount_images = mounting_images(st.start_posture)
                self._mount_near = mounting_near_images(st.start_posture)
                self._mount_ring = np.zeros((MOUNT_REST_FRAMES, 3))
        self.reset()

    def reset(self) -> None:
        self.prev_emg: np.ndarray | None = None
        self.repeats = 0
        self.prev_acc: np.ndarray | None = None
        self._n_emg = self._n_acc = 0
        self._pattern_bad = False
        # the last PLACEMENT_FRAMES evaluated shape distances over their limit
        self._placement = np.zeros(PLACEMENT_FRAMES)
        self._n_placement = 0
        self._placement_bad = False
        self._live_key: bytes | None = None
        # emg_gain: consecutive evaluated frames above the limit, and the verdict
        self._gain_above = 0
        self._gain_bad = False
        self._gain_by_step = False  # the flag was set by a gain step (a step down clears it)
        # the last accepted frame's log level and the last 3 log ratios' statistics
        self._gstep_log = None
        self._gstep = np.zeros((3, 4))  # median, 10th, 90th percentile, frame before active
        self._gstep_active = False
        self._n_gstep = 0
        # acc_mounting: the start frames' direction sum, the rest frames seen, the verdict
        self._start_sum = np.zeros(3)
        self._n_rest_acc = 0
        self._mount_bad = False
        # the mounting a step set the flag for (-1: a start or a rest set it, mounting unknown)
        self._mount_how = -1
        # the last accepted frames in a row, for the mounting steps (a rejected one breaks it)
        self._step_hist = np.zeros((4, 3))
        self._n_step = 0
        #: The channels the windowed checks found dead at the last EMG frame (or None).
        self.dead: np.ndarray | None = None

    def emg(self, v: np.ndarray) -> str:
        """'' when plausible, else the reasons (joined by ``+``); ``dead`` is updated."""
        why = self._emg_frame(v)
        if self.stats is None:
            return why
        if self.stats.gain_limit is not None:
            self._observe_gain_step(None if why else v)
        win = self._emg_window(v)
        return "+".join(r for r in (why, win) if r)

    def _emg_frame(self, v: np.ndarray) -> str:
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

    def _emg_window(self, v: np.ndarray) -> str:
        """The windowed EMG checks over the last SIGNAL_WINDOW_FRAMES frames."""
        st, w = self.stats, SIGNAL_WINDOW_FRAMES
        i = self._n_emg % w
        self._emg_ring[i] = v
        # the floor keeps a dead (zero) channel's logarithm finite
        self._log_ring[i] = np.log(np.maximum(v, _TINY_MV))
        if st.gain_limit is not None:
            self._gain_ring[self._n_emg % GAIN_FRAMES] = v
        self._n_emg += 1
        self.dead = None
        if self._n_emg < w:
            return ""
        mean = self._emg_ring.mean(axis=0)
        spread = self._log_ring.std(axis=0)
        # the array's level against its floor: below 1 the whole arm is quiet (at rest)
        ref = min(1.0, float(np.percentile(mean / self._floor, 75.0)))
        dead = mean < self._dead_level * ref
        if mean.mean() < self.near_zero:  # the whole array near zero: nothing left to read
            dead[:] = True
        out = []
        n_dead = int(dead.sum())
        if n_dead:
            out.append("dead_channel" if n_dead <= DEAD_TOLERATED else "dead_emg")
            self.dead = dead
        saturated = (mean >= st.emg_top) & (spread < self._sat_spread)
        if saturated.any():
            out.append("saturated_emg")
        elif ((spread < self._stuck_spread) & ~dead).any():
            out.append("stuck_emg")
        if (mean > self._high).mean() > HIGH_SHARE:
            out.append("implausible_emg")
        faulty = [r for r in out if r not in WARNINGS]
        if not faulty and mean.mean() >= self.pattern_from:
            level = np.log(np.maximum(mean, _TINY_MV))
            if n_dead:  # a dropped channel is read at its mean: no evidence either way
                level = np.where(dead, st.emg_log_mean, level)
            # hysteresis: a pattern found wrong stays wrong until well inside the limit
            limit = st.pattern_limit * (_PATTERN_EXIT if self._pattern_bad else 1.0)
            self._pattern_bad = st.pattern_distance(level) > limit
            if self._pattern_bad:
                out.append("emg_pattern")
            if st.shapes is not None and mean.mean() >= self.activity_from:
                self._observe_placement(level, dead if n_dead else None)
        # a moved array stays moved through rests and other faults: flagged until the
        # evaluated windows say otherwise
        if self._placement_bad:
            out.append("emg_placement")
        if st.gain_limit is not None:
            if self._n_emg >= GAIN_FRAMES and mean.mean() >= self.activity_from:
                self._observe_gain(st.gain_level(self._gain_ring.mean(axis=0)))
            # read in activity only: a rest does not reset the amplifier's gain
            if self._gain_bad:
                out.append("emg_gain")
        return "+".join(out)

    def _observe_gain(self, level: float) -> None:
        """Update ``emg_gain`` from the statistic of the last GAIN_FRAMES frames."""
        limit = self.stats.gain_limit
        self._gain_above = self._gain_above + 1 if level > limit else 0
        if self._gain_bad:
            self._gain_bad = level > limit - GAIN_EXIT
        else:
            self._gain_bad = self._gain_above >= GAIN_PERSIST
            self._gain_by_step = False

    def _observe_gain_step(self, v: np.ndarray | None) -> None:
        """An EMG frame for the gain steps (None: rejected, the run breaks)."""
        if v is None:
            self._gstep_log, self._n_gstep = None, 0
            return
        x = np.log(np.maximum(v, _TINY_MV))
        prev, self._gstep_log = self._gstep_log, x
        was_active, self._gstep_active = self._gstep_active, float(v.mean()) >= (
            self.step_from)
        if prev is None:
            return
        self._gstep[:-1] = self._gstep[1:]
        self._gstep[-1] = [*(a[0] for a in _ratio_stats(x - prev)), was_active]
        self._n_gstep += 1
        if self._n_gstep < 3 or abs(self._gstep[1, 0]) <= GAIN_STEP_LOG:
            return  # no jump in the middle ratio (nearly every frame): no step either way
        m, lo, hi, act = self._gstep.T
        step = int(_gain_step_rule(m, lo, hi, act > 0.5)[0])
        if step > 0 and not self._gain_bad:
            self._gain_bad = self._gain_by_step = True
        elif step < 0 and self._gain_by_step:
            self._gain_bad = self._gain_by_step = False

    def _observe_placement(self, level: np.ndarray, dead: np.ndarray | None = None) -> None:
        """Add the window's shape distance over its limit; update ``emg_placement``.

        With ``dead`` channels (dropped from the encoding), the shapes are compared over the
        live channels only, each centred on them: a dead channel is no evidence of where the
        array sits."""
        if dead is None:
            x = _shape(level)
            d2 = float(x @ x) + self._shape_r2 - 2.0 * (self._shape_ref @ x.astype(np.float32))
            scale = self._shape_scale
        else:
            live = ~dead
            key = live.tobytes()
            if self._live_key != key:  # the live references' norms, kept while dead stays
                ref = self._shape_ref[:, live]
                r64 = ref.astype(np.float64)
                m = r64.mean(axis=1)
                self._live_key = key
                self._live_ref = ref
                self._live_r2 = (r64 * r64).sum(axis=1) - live.sum() * m * m
            x = level[live] - level[live].mean()
            d2 = float(x @ x) + self._live_r2 - 2.0 * (self._live_ref @ x.astype(np.float32))
            scale = 1.0 / (self.stats.shape_limit * math.sqrt(int(live.sum())))
        self._placement[self._n_placement % PLACEMENT_FRAMES] = (
            math.sqrt(max(float(d2.min()), 0.0)) * scale)
        self._n_placement += 1
        if self._n_placement >= PLACEMENT_FRAMES:
            # a low quantile: the runs of far windows of a clean session of another day never
            # fill three quarters of 2 s, a moved array's do
            low = float(np.partition(self._placement, _PLACEMENT_K)[_PLACEMENT_K])
            self._placement_bad = low > (PLACEMENT_EXIT if self._placement_bad else 1.0)
        if not self._placement_bad and self._n_placement >= PLACEMENT_FAST_FRAMES:
            # the fast tier: the latest windows all far beyond the limit
            last = self._placement[(self._n_placement - 1 - np.arange(PLACEMENT_FAST_FRAMES))
                                   % PLACEMENT_FRAMES]
            self._placement_bad = float(np.partition(last, _PLACEMENT_FAST_K)[
                _PLACEMENT_FAST_K]) > PLACEMENT_FAST_FACTOR

    def acc(self, v: np.ndarray) -> str:
        """'' when plausible, else the reasons (a rejected frame is not the next reference)."""
        why = self._acc_frame(v)
        if self.stats is None:
            return why
        if self.stats.start_posture is not None:
            self._observe_step(None if why else v)
        win = self._acc_window(v)
        return "+".join(r for r in (why, win) if r)

    def _acc_frame(self, v: np.ndarray) -> str:
        if np.abs(v).max() > self.acc_hi:
            return "implausible_acc"
        if self.prev_acc is not None and np.abs(v - self.prev_acc).max() > self.acc_step:
            # Accept the new level once it persists: a real jump is followed by the same level.
            self.prev_acc = v
            return "implausible_acc"
        self.prev_acc = v
        return ""

    def _judge_mounting(self, total: np.ndarray, kind: str) -> None:
        """A posture's verdict: ``kind`` ``"start"`` (the stream's first frames, far images
        only), ``"near start"`` (the same with the near images, once the stream's first
        second held no rest) or ``"rest"`` (a near image only withholds the clearance)."""
        near = None if kind == "start" else self._mount_near
        said = int(mounting_judgements(total, self._mount_ref, self._mount_images, near,
                                       near_flags=kind != "rest")[0])
        if said >= 0:
            self._mount_bad, self._mount_how = said > 0, -1

    def _observe_step(self, v: np.ndarray | None) -> None:
        """An accelerometer frame for the mounting steps (None: rejected, the run breaks)."""
        if v is None:
            self._n_step = 0
            return
        self._step_hist[:-1] = self._step_hist[1:]
        self._step_hist[-1] = v
        self._n_step += 1
        if self._n_step < 4:
            return
        d = self._step_hist[2] - self._step_hist[1]
        if float(d @ d) <= MOUNT_STEP_JUMP_G * MOUNT_STEP_JUMP_G:
            return  # no jump (nearly every frame): the rule itself is not needed
        k = int(mounting_steps(self._step_hist)[-1])
        if k < 0:
            return
        if not self._mount_bad:
            self._mount_bad, self._mount_how = True, k
        elif self._mount_how >= 0:
            # a second step: the two mountings together (none when it undoes the first)
            self._mount_how = int(_MOUNT_AFTER[k, self._mount_how])
            self._mount_bad = self._mount_how >= 0
        # a step from a mounting a start or rest told stays unknown: the flag stands

    def observe_rest(self, v: np.ndarray | None) -> None:
        """The acceleration ``v`` (g; None: none read) of a frame the rest watch called rest:
        the arm's rest posture, which ``acc_mounting`` compares with the start posture."""
        if v is None or self.stats is None or self.stats.start_posture is None:
            return
        u = _unit(np.asarray(v, dtype=np.float64))
        if u is None:
            return
        self._mount_ring[self._n_rest_acc % MOUNT_REST_FRAMES] = u
        self._n_rest_acc += 1
        if self._n_rest_acc >= MOUNT_REST_FRAMES:
            self._judge_mounting(self._mount_ring.sum(axis=0), "rest")

    def _acc_window(self, v: np.ndarray) -> str:
        st, w = self.stats, SIGNAL_WINDOW_FRAMES
        self._acc_ring[self._n_acc % w] = v
        self._n_acc += 1
        if self._n_acc <= START_FRAMES and st.start_posture is not None:
            # the stream's start: the arm rests as every training trial begins
            if (u := _unit(v)) is not None:
                self._start_sum += u
            if self._n_acc == START_FRAMES:
                self._judge_mounting(self._start_sum, "start")
        if (self._n_acc == NEAR_START_FRAMES and self._n_rest_acc == 0
                and st.start_posture is not None and len(self._mount_near)):
            # the stream began with an activity: its first frame was the start posture
            self._judge_mounting(self._start_sum, "near start")
        # a wrong mounting stays wrong through activity: a start, a rest or a step tells it
        mounting = ["acc_mounting"] if self._mount_bad else []
        if self._n_acc < w:
            return "+".join(mounting)
        ring = self._acc_ring
        out = []
        g = float(np.sqrt((ring * ring).sum(axis=1)).mean())
        lo, hi = st.gravity
        if not lo <= g <= hi:
            out.append("acc_gravity")
        if (ring.std(axis=0) < self._acc_stuck).any():
            out.append("stuck_acc")
        mean = ring.mean(axis=0)
        norm = float(np.sqrt(mean @ mean))
        if not out and norm > 0.0 and float((st.postures @ mean).max()) < (
                self._posture_cos * norm):
            out.append("acc_posture")
        return "+".join(out + mounting)
