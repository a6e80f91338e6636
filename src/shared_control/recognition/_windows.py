"""Windows of a trial shared by the ADL recogniser's fit, update and adaptation."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from shared_control.recognition import _kernels

__all__ = ["indicator_segments", "window_starts"]


def _ngrams(spatial: np.ndarray, n: int, dim: int) -> np.ndarray:
    out = np.empty((spatial.shape[0] - n + 1, spatial.shape[1]), dtype=np.uint64)
    _kernels.ngrams(spatial, n, dim, out)
    return out


def window_starts(n_frames: int, window_frames: int, step_frames: int) -> np.ndarray:
    """First frame of every ADL window of a trial of ``n_frames`` frames."""
    return np.arange(0, n_frames - window_frames + 1, step_frames, dtype=np.intp)


def _trials(data) -> list:
    trials = list(getattr(data, "trials", data))
    if not trials:
        raise ValueError("no trials given")
    for t in trials:
        for attr in ("emg", "adl", "segments"):
            if not hasattr(t, attr):
                raise ValueError(f"expected Trial objects, got {type(t).__name__}")
    return trials


def indicator_segments(trial, recurrent: Iterable[str]) -> list[tuple[int, int, bool]]:
    """``(start, stop, last_rep)`` of the trial's segments whose label is in ``recurrent``."""
    rec = set(recurrent)
    return [(s.start, s.stop, bool(s.last_rep)) for s in trial.segments() if s.label in rec]
