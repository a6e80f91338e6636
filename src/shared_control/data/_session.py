"""A continuous session of one user: several activities back to back, with rest between them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shared_control.data._dataset import Trial
from shared_control.data._vocabulary import FORCE_STATES

__all__ = ["Session"]


@dataclass(frozen=True, eq=False)
class Session:
    """One user's continuous stream of frames: activities in some order, rest between them.

    A controller streams a session without a reset and must find where each activity starts.
    The truth of a rest frame is the profile's
    :attr:`~shared_control.data.Profile.rest_actuation` (the empty hand between activities;
    ``relax`` in the paper's profile).

    Attributes
    ----------
    subject : str
    session : int
        Session number of the subject.
    emg : ndarray, (n_frames, n_channels)
        MAV EMG frames, mV.
    acc : ndarray, (n_frames, 3)
        Accelerometer frames, g.
    force_state : ndarray of str, (n_frames,)
        Recorded force state (``no_contact`` at rest).
    adl, subtask : ndarray of str, (n_frames,)
        True ADL and sub-task of every frame; ``""`` at rest.
    segment : ndarray of int, (n_frames,)
        Segment index over the whole session (every rest and every activity segment is one).
    activity : ndarray of int, (n_frames,)
        Index into :attr:`activities` of every frame; -1 at rest.
    activities : tuple of Trial
        The activities in the order performed (their frames are the session's, unchanged).
    frame_rate_hz : float
        Frame rate, Hz.

    Raises
    ------
    ValueError
        If the arrays disagree in length, an activity's frames do not match its trial, or a
        force state is unknown.
    """

    subject: str
    session: int
    emg: np.ndarray
    acc: np.ndarray
    force_state: np.ndarray
    adl: np.ndarray
    subtask: np.ndarray
    segment: np.ndarray
    activity: np.ndarray
    activities: tuple[Trial, ...]
    frame_rate_hz: float

    def __post_init__(self) -> None:
        n = len(self.emg)
        for name in ("acc", "force_state", "adl", "subtask", "segment", "activity"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"session {self.subject}/{self.session}: {name} has "
                                 f"{len(getattr(self, name))} frames but emg has {n}")
        bad = set(np.unique(self.force_state)) - set(FORCE_STATES)
        if bad:
            raise ValueError(f"session {self.subject}/{self.session}: unknown force states "
                             f"{sorted(bad)}")
        for k, trial in enumerate(self.activities):
            idx = np.flatnonzero(self.activity == k)
            if len(idx) != len(trial.subtask) or (len(idx) and idx[-1] - idx[0] + 1 != len(idx)):
                raise ValueError(f"session {self.subject}/{self.session}: activity {k} "
                                 f"({trial.id}) does not cover its trial's frames in one run")

    @property
    def n_frames(self) -> int:
        """Frames of the session."""
        return len(self.emg)

    @property
    def duration_s(self) -> float:
        """Length of the session, s."""
        return self.n_frames / self.frame_rate_hz

    @property
    def rest(self) -> np.ndarray:
        """Per frame: at rest between activities (bool, (n_frames,))."""
        return self.activity < 0

    def spans(self) -> list[tuple[int, int]]:
        """``(start, stop)`` frames of every activity, in order."""
        out = []
        for k in range(len(self.activities)):
            idx = np.flatnonzero(self.activity == k)
            out.append((int(idx[0]), int(idx[-1]) + 1))
        return out

    @property
    def id(self) -> str:
        """``"subject/session:k"``."""
        return f"{self.subject}/session:{self.session}"
