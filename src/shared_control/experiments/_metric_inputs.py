"""The inputs of :mod:`shared_control.experiments.metrics`: a controller's decision stream and a
trial's truth, frame by frame (re-exported there)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from shared_control._numbers import check_number


def _opt_str(value: Any, what: str, i: int) -> str | None:
    if value is None:
        return None
    if isinstance(value, np.str_):
        return str(value)
    if not isinstance(value, str):
        raise ValueError(f"{what}[{i}] must be a string or None, got {type(value).__name__}")
    return value


@dataclass(frozen=True)
class DecisionStream:
    """The fields of a controller's decisions that the metrics read, one entry per frame.

    Parameters
    ----------
    actuation : sequence of str, shape (n_frames,)
        The actuation sent to the hand (the safe one on safe frames).
    safe : sequence of bool, shape (n_frames,), optional
        Whether the safe actuation replaced the recalled one (default: all False).
    reason : sequence of str, shape (n_frames,), optional
        Fail-safe reasons joined by ``+`` (empty when not safe; default: all empty).
    adl, subtask, recalled : sequence of str or None, shape (n_frames,), optional
        The decided ADL, current sub-task and recalled actuation (default: all None).

    Raises
    ------
    ValueError
        If a field has the wrong length or type (naming the field and frame).
    """

    actuation: tuple[str, ...]
    safe: tuple[bool, ...] = ()
    reason: tuple[str, ...] = ()
    adl: tuple[str | None, ...] = ()
    subtask: tuple[str | None, ...] = ()
    recalled: tuple[str | None, ...] = ()

    def __post_init__(self) -> None:
        act = tuple(self.actuation)
        n = len(act)
        for i, a in enumerate(act):
            if _opt_str(a, "actuation", i) is None:
                raise ValueError(f"actuation[{i}] must be a string, got None")
        object.__setattr__(self, "actuation", tuple(str(a) for a in act))
        fields = {"safe": (False, bool), "reason": ("", str), "adl": (None, None),
                  "subtask": (None, None), "recalled": (None, None)}
        for name, (default, kind) in fields.items():
            raw = tuple(getattr(self, name))
            if not raw:
                raw = (default,) * n
            if len(raw) != n:
                raise ValueError(f"{name} has {len(raw)} frames but actuation has {n}")
            if kind is bool:
                for i, v in enumerate(raw):
                    if not isinstance(v, bool | np.bool_):
                        raise ValueError(f"safe[{i}] must be a bool, got {type(v).__name__}")
                raw = tuple(bool(v) for v in raw)
            elif kind is str:
                raw = tuple(_opt_str(v, name, i) or "" for i, v in enumerate(raw))
            else:
                raw = tuple(_opt_str(v, name, i) for i, v in enumerate(raw))
            object.__setattr__(self, name, raw)

    def __len__(self) -> int:
        return len(self.actuation)

    @classmethod
    def from_decisions(cls, decisions: Iterable[Any]) -> DecisionStream:
        """Collect the fields of :class:`~shared_control.control.Decision` objects.

        Reads ``actuation``, ``safe``, ``reason``, ``adl``, ``subtask`` and
        ``recalled_actuation`` of each decision.
        """
        ds = list(decisions)
        return cls(
            actuation=tuple(d.actuation for d in ds),
            safe=tuple(bool(d.safe) for d in ds),
            reason=tuple(d.reason or "" for d in ds),
            adl=tuple(d.adl for d in ds),
            subtask=tuple(d.subtask for d in ds),
            recalled=tuple(d.recalled_actuation for d in ds),
        )


@dataclass(frozen=True)
class TrialTruth:
    """What really happened in one trial, frame by frame.

    Parameters
    ----------
    adl : str
        The trial's ADL.
    subtask : sequence of str, shape (n_frames,)
        True sub-task of every frame.
    force_state : sequence of str, shape (n_frames,)
        True force state of every frame (names of ``FORCE_STATES``).
    segment : sequence of int, shape (n_frames,), optional
        Segment index of every frame (a repeated sub-task is a new segment); default: a new
        segment wherever the sub-task label changes.
    frame_rate_hz : float
        Frame rate, Hz (20 in the paper's recordings).
    subject : str
        Subject name (for :func:`by_subject`).
    trial : int
        Trial number.
    frame_adl : sequence of str or None, shape (n_frames,), optional
        The true ADL of every frame when it changes within the stream (a continuous
        session); None marks a frame at rest between activities, whose true actuation is the
        profile's ``rest_actuation`` (its ``subtask`` entry is ignored). Default: ``adl`` on
        every frame.

    Raises
    ------
    ValueError
        If the arrays disagree in length or ``frame_rate_hz`` is not positive.
    """

    adl: str
    subtask: tuple[str, ...]
    force_state: tuple[str, ...]
    segment: tuple[int, ...] = ()
    frame_rate_hz: float = 20.0
    subject: str = ""
    trial: int = 0
    frame_adl: tuple[str | None, ...] = ()

    def __post_init__(self) -> None:
        sub = tuple(str(s) for s in self.subtask)
        fs = tuple(str(s) for s in self.force_state)
        n = len(sub)
        if len(fs) != n:
            raise ValueError(f"force_state has {len(fs)} frames but subtask has {n}")
        seg = tuple(int(s) for s in self.segment)
        if not seg:
            seg_arr = np.zeros(n, dtype=np.int64)
            if n > 1:
                seg_arr[1:] = np.cumsum(np.array(sub[1:], dtype=object)
                                        != np.array(sub[:-1], dtype=object))
            seg = tuple(int(s) for s in seg_arr)
        if len(seg) != n:
            raise ValueError(f"segment has {len(seg)} frames but subtask has {n}")
        rate = check_number(self.frame_rate_hz, "frame_rate_hz", low=0.0, low_open=True)
        frame_adl = tuple(_opt_str(a, "frame_adl", i) for i, a in enumerate(self.frame_adl))
        if not frame_adl:
            frame_adl = (str(self.adl),) * n
        if len(frame_adl) != n:
            raise ValueError(f"frame_adl has {len(frame_adl)} frames but subtask has {n}")
        object.__setattr__(self, "frame_adl", frame_adl)
        object.__setattr__(self, "subtask", sub)
        object.__setattr__(self, "force_state", fs)
        object.__setattr__(self, "segment", seg)
        object.__setattr__(self, "frame_rate_hz", float(rate))

    def __len__(self) -> int:
        return len(self.subtask)

    @classmethod
    def from_trial(cls, trial: Any) -> TrialTruth:
        """The truth of a :class:`~shared_control.data.Trial`."""
        return cls(adl=str(trial.adl), subtask=tuple(str(s) for s in trial.subtask),
                   force_state=tuple(str(s) for s in trial.force_state),
                   segment=tuple(int(s) for s in trial.segment),
                   frame_rate_hz=float(trial.frame_rate_hz), subject=str(trial.subject),
                   trial=int(trial.trial))

    @classmethod
    def from_session(cls, session: Any, force_state: Any = None) -> TrialTruth:
        """The truth of a :class:`~shared_control.data.Session` (``adl`` = ``"session"``,
        ``trial`` = the session number), with its recorded force state or ``force_state``
        (per frame, e.g. the simulated hand's)."""
        fs = session.force_state if force_state is None else force_state
        return cls(adl="session", subtask=tuple(str(s) for s in session.subtask),
                   force_state=tuple(str(s) for s in fs),
                   segment=tuple(int(s) for s in session.segment),
                   frame_rate_hz=float(session.frame_rate_hz), subject=str(session.subject),
                   trial=int(session.session),
                   frame_adl=tuple(str(a) or None for a in session.adl))
