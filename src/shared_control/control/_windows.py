"""Trailing windows of a trial's frames: what the stream sees at a given frame."""

from __future__ import annotations

import numpy as np

__all__ = ["CURRENT_STEP_FRAMES", "HELD_STATES", "HOLD_CONFIRM_FRAMES", "acc_window",
           "current_windows", "emg_window", "held_so_far",
           "segment_windows"]

#: Spacing of the "current sub-task" training windows, frames (20: 1 s; 10 gave no better
#: accuracy on subjects 1-2 of the synthetic twin for twice the training time).
CURRENT_STEP_FRAMES = 20

#: Force states in which the hand holds an object.
HELD_STATES = ("slipping", "gripping")

#: Consecutive held frames that confirm a hold (one spurious reading is not a grasp).
HOLD_CONFIRM_FRAMES = 3


def _trailing(x: np.ndarray, stop: int, n_frames: int) -> np.ndarray:
    """Frames ``[stop - n_frames, stop)`` of ``x``, edge-padded before frame 0."""
    start = stop - n_frames
    if start >= 0:
        return x[start:stop]
    pad = np.repeat(x[:1], -start, axis=0)
    return np.concatenate([pad, x[:stop]], axis=0)


def acc_window(trial, stop: int, n_frames: int = 100) -> np.ndarray:
    """Accelerometer window ``(3, n_frames)`` ending at frame ``stop`` (exclusive)."""
    return np.ascontiguousarray(_trailing(trial.acc, stop, n_frames).T)


def emg_window(trial, stop: int, n_frames: int = 100) -> np.ndarray:
    """EMG window ``(n_channels, n_frames)`` ending at frame ``stop`` (exclusive)."""
    return np.ascontiguousarray(_trailing(trial.emg, stop, n_frames).T)


def segment_windows(trial, n_frames: int = 100) -> tuple[np.ndarray, np.ndarray, list]:
    """Accelerometer and EMG windows ending at each segment's end, and the segments.

    Returns ``acc (n_segments, 3, n_frames)``, ``emg (n_segments, n_channels, n_frames)``,
    ``segments``.
    """
    segs = trial.segments()
    acc = np.stack([acc_window(trial, s.stop, n_frames) for s in segs])
    emg = np.stack([emg_window(trial, s.stop, n_frames) for s in segs])
    return acc, emg, segs


def current_windows(trial, n_frames: int = 100, step: int = CURRENT_STEP_FRAMES,
                    onset_frames: int = 0) -> tuple[np.ndarray, list[str]]:
    """Accelerometer windows ending every ``step`` frames, labelled by their last frame's sub-task.

    The windows end at frames ``n_frames, n_frames + step, ...`` (exclusive; only full
    windows, as the stream classifies only full windows; a trial shorter than ``n_frames``
    gives its one edge-padded window). With ``onset_frames`` > 0 the windows ending at each of
    the first ``onset_frames`` frames of every sub-task but the trial's first are added (a
    window every ``step`` frames shows an onset to the classifier only by chance). Returns
    ``acc (n, 3, n_frames)`` and the labels, in the order of the windows' ends: what a
    :class:`~shared_control.control.FrameTracker`'s classifier sees at every tick.
    """
    if int(onset_frames) < 0:
        raise ValueError(f"onset_frames must be >= 0, got {onset_frames}")
    stops = set(range(n_frames, trial.n_frames + 1, int(step)))
    if onset_frames:
        sub = np.asarray(trial.subtask)
        starts = np.flatnonzero(sub[1:] != sub[:-1]) + 1
        for s in starts:
            stops.update(f for f in range(s + 1, s + 1 + int(onset_frames))
                         if n_frames <= f <= trial.n_frames)
    if not stops:
        stops = {trial.n_frames}
    ends = sorted(stops)
    acc = np.stack([acc_window(trial, f, n_frames) for f in ends])
    return acc, [str(trial.subtask[f - 1]) for f in ends]


def held_so_far(force_states, confirm: int = HOLD_CONFIRM_FRAMES) -> np.ndarray:
    """Per frame: has a hold been confirmed at or before it (``confirm`` consecutive frames
    in :data:`HELD_STATES`)? ``(n_frames,)`` bool, what the controller knows at that frame."""
    held = np.isin(np.asarray(force_states).astype(str), HELD_STATES)
    run = 0
    out = np.zeros(held.size, dtype=bool)
    for i, h in enumerate(held):
        run = run + 1 if h else 0
        if run >= confirm:
            out[i:] = True
            break
    return out
