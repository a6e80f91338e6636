"""Recordings: MAV framing, trials (one performance of one ADL) and datasets of trials."""

from __future__ import annotations

import json
import operator
import unicodedata
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from numbers import Integral
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from shared_control._numbers import check_number
from shared_control.data._io import read_dataset_file, write_dataset_file
from shared_control.data._profile import FORCE_STATES, Profile
from shared_control.errors import DataFormatError, SharedControlError, UnknownLabelError

__all__ = ["Dataset", "Segment", "Trial", "mav"]

_FORCE_SET = frozenset(FORCE_STATES)

#: Frame rates a trial may declare, Hz (inclusive): anything outside is a damaged or wrong
#: field (MAV frames come from windows of a few ms to seconds), refused.
_FRAME_RATE_HZ = (0.01, 10_000.0)
#: Raw sampling rates a trial may declare, Hz (inclusive): no EMG or accelerometer front end
#: samples faster than 1 MHz.
_RAW_RATE_HZ = (1.0, 1_000_000.0)
#: Physical bounds of the frames, the same as the controller's sensor checks
#: (``control/_sensors.py``: EMG MAV 10 mV, acceleration 16 g). Repeated, not imported: the
#: control layer imports this one; ``tests/data/test_dataset.py`` keeps them equal.
_EMG_MAX_MV = 10.0
_ACC_MAX_G = 16.0
#: Share of frames holding a negative EMG value above which the EMG is refused: MAV is never
#: negative, and a few glitched frames (dropped by the fit) differ from EMG that is not MAV at
#: all (raw EMG, negative on about half of its samples).
_NEGATIVE_EMG_MAX_SHARE = 0.1
#: Unicode categories refused in names and labels: control and format characters and line
#: separators would break the one-line messages and the terminal output that print them.
_CONTROL_CATEGORIES = frozenset({"Cc", "Cf", "Zl", "Zp"})


def mav(raw: np.ndarray, fs: float, window_s: float = 0.05) -> np.ndarray:
    """Mean absolute value of a multichannel signal over non-overlapping windows.

    Parameters
    ----------
    raw : array_like, shape (n_samples, n_channels)
        Raw signal sampled at ``fs`` Hz.
    fs : float
        Sampling rate in Hz (> 0).
    window_s : float, default 0.05
        Window length in seconds (the paper: 50 ms, giving 20 Hz frames at 1 kHz). The window is
        ``round(fs * window_s)`` samples long, so the frame rate is ``fs / round(fs * window_s)``.

    Returns
    -------
    numpy.ndarray, shape (n_frames, n_channels), float64
        ``n_frames = n_samples // window``; a trailing partial window is dropped.

    Raises
    ------
    ValueError
        If ``fs`` or ``window_s`` is not a positive finite number, the window is shorter than one
        sample, or ``raw`` is not a finite 2-D numeric array.
    """
    fs = check_number(fs, "fs", low=0.0, low_open=True)
    window_s = check_number(window_s, "window_s", low=0.0, low_open=True)
    n = round(fs * window_s)
    if n < 1:
        raise ValueError(
            f"window of {window_s} s at {fs} Hz is shorter than one sample; use a longer window"
        )
    x = np.asarray(raw)
    if x.ndim != 2:
        raise ValueError(f"raw must be 2-D (n_samples, n_channels), got shape {x.shape}")
    if x.dtype.kind not in "biuf":
        raise ValueError(f"raw must be numeric, got dtype {x.dtype}")
    x = x.astype(np.float64, copy=False)
    if not np.isfinite(x).all():
        raise ValueError("raw contains NaN or infinite values")
    n_frames = x.shape[0] // n
    frames = np.abs(x[: n_frames * n]).reshape(n_frames, n, x.shape[1])
    return frames.mean(axis=1)


class Segment(NamedTuple):
    """One occurrence of a sub-task inside a trial.

    Attributes
    ----------
    label : str
        Sub-task name.
    start, stop : int
        Frame range, ``stop`` exclusive.
    last_rep : bool
        Whether the segment belongs to the last repetition of a recurrent loop.
    """

    label: str
    start: int
    stop: int
    last_rep: bool


def _fail(trial_id: str, field: str, message: str) -> DataFormatError:
    return DataFormatError(f"trial {trial_id}: {field}: {message}")


def _escaped(text: str) -> str:
    """``text`` with control characters escaped (``\\n``), for a one-line message."""
    return "".join(c.encode("unicode_escape").decode("ascii")
                   if unicodedata.category(c) in _CONTROL_CATEGORIES else c for c in text)


def _check_text(trial_id: str, field: str, text: str, where: str = "") -> None:
    """Refuse a name or label holding a control character (a newline, an escape, ...)."""
    for i, c in enumerate(text):
        if unicodedata.category(c) in _CONTROL_CATEGORIES:
            raise _fail(_escaped(trial_id), field,
                        f"{where}{_escaped(text)!r} contains the control character "
                        f"U+{ord(c):04X} at position {i}; names and labels are one line of "
                        "printable text")


def _float_2d(trial_id: str, field: str, value: Any, n_cols: int | None = None) -> np.ndarray:
    try:
        x = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise _fail(trial_id, field, f"not an array ({exc})") from None
    if x.dtype.kind not in "iuf":
        raise _fail(trial_id, field, f"must be a real numeric array, got dtype {x.dtype}")
    if x.ndim != 2:
        raise _fail(trial_id, field, f"must be 2-D (n, n_channels), got shape {x.shape}")
    if x.shape[0] < 1 or x.shape[1] < 1:
        raise _fail(trial_id, field, f"must be non-empty, got shape {x.shape}")
    if n_cols is not None and x.shape[1] != n_cols:
        raise _fail(trial_id, field, f"must have {n_cols} channels, got {x.shape[1]}")
    x = x.astype(np.float64, copy=False)
    if not np.isfinite(x).all():
        bad = int(np.flatnonzero(~np.isfinite(x).all(axis=1))[0])
        raise _fail(trial_id, field, f"contains NaN or infinite values (first at row {bad})")
    return x


def _strings(trial_id: str, field: str, value: Any) -> np.ndarray:
    if isinstance(value, str | bytes):
        raise _fail(trial_id, field, "must be a 1-D array of strings, got a single string")
    if isinstance(value, list | tuple):
        # np.asarray would silently turn [..., 3] into [..., "3"].
        for i, v in enumerate(value):
            if not isinstance(v, str):
                got = type(v).__name__
                raise _fail(trial_id, field, f"frame {i}: expected a string, got {got}")
    try:
        x = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise _fail(trial_id, field, f"not an array ({exc})") from None
    if x.ndim != 1:
        raise _fail(trial_id, field, f"must be 1-D (n_frames,), got shape {x.shape}")
    if x.dtype.kind == "O":
        for i, v in enumerate(x):
            if not isinstance(v, str):
                got = type(v).__name__
                raise _fail(trial_id, field, f"frame {i}: expected a string, got {got}")
        x = x.astype(str) if x.size else np.empty(0, dtype="<U1")
    elif x.dtype.kind != "U":
        raise _fail(trial_id, field, f"must hold strings, got dtype {x.dtype}")
    if x.size and (x == "").any():
        raise _fail(trial_id, field, f"empty label at frame {int(np.flatnonzero(x == '')[0])}")
    for label in np.unique(x).tolist() if x.size else ():
        if any(unicodedata.category(c) in _CONTROL_CATEGORIES for c in label):
            frame = int(np.flatnonzero(x == label)[0])
            _check_text(trial_id, field, label, f"frame {frame}: ")
    return x


def _flat(trial_id: str, field: str, value: Any, kinds: str, what: str) -> np.ndarray:
    """A 1-D per-frame array whose dtype kind is one of ``kinds``."""
    try:
        x = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise _fail(trial_id, field, f"not an array ({exc})") from None
    if x.dtype.kind not in kinds:
        raise _fail(trial_id, field, f"must be {what}, got dtype {x.dtype}")
    if x.ndim != 1:
        raise _fail(trial_id, field, f"must be 1-D (n_frames,), got shape {x.shape}")
    return x


def _check_number(trial_id: str, field: str, value: Any, **bounds: Any) -> float | int:
    """:func:`check_number` of a trial's field, failing with a :class:`DataFormatError`."""
    try:
        return check_number(value, field, **bounds)
    except ValueError as exc:  # "{field} must be ..." -> "trial ...: {field}: must be ..."
        raise _fail(trial_id, field, str(exc).removeprefix(f"{field} ")) from None


def _check_rate(trial_id: str, field: str, value: Any, limits: tuple[float, float]) -> float:
    return _check_number(trial_id, field, value, low=limits[0], high=limits[1])


class Trial:
    """One recorded performance of one ADL by one subject, as 20 Hz frames.

    Every per-frame array has ``n_frames`` rows. The constructor validates everything and raises
    :class:`~shared_control.errors.DataFormatError` naming the trial (``subject/adl/trial``) and
    the field.

    Parameters
    ----------
    subject : str
        Subject identifier.
    adl : str
        ADL name.
    trial : int
        Trial number (>= 0) within (subject, ADL).
    emg : array_like, shape (n_frames, n_channels)
        EMG mean-absolute-value frames (see :func:`mav`).
    acc : array_like, shape (n_frames, n_axes)
        Accelerometer frames in g (3 axes in the paper's recordings).
    subtask : array_like of str, shape (n_frames,)
        Sub-task name of each frame.
    segment : array_like of int, shape (n_frames,)
        Segment index of each frame: starts at 0 and steps by 0 or 1; a segment is one occurrence
        of one sub-task (repeated sub-tasks are separate segments) and carries one label.
    force_state : array_like of str, shape (n_frames,)
        Force state of each frame, names from ``FORCE_STATES``.
    last_rep : array_like of bool, shape (n_frames,)
        True inside the last repetition of a recurrent loop (constant within a segment).
    frame_rate_hz : float, default 20.0
        Frame rate in Hz, from 0.01 to 10,000.
    raw_emg, raw_acc : array_like, shape (n_samples, n_channels), optional
        The raw signals the frames were computed from, at ``raw_rate_hz``.
    raw_rate_hz : float, optional
        Sampling rate of the raw signals in Hz, from 1 to 1,000,000; required when a raw
        signal is given.

    ``subject``, ``adl`` and the labels must be printable text: a control character (a
    newline, an escape sequence) is refused.
    """

    __slots__ = (
        "acc",
        "adl",
        "emg",
        "force_state",
        "frame_rate_hz",
        "last_rep",
        "raw_acc",
        "raw_emg",
        "raw_rate_hz",
        "segment",
        "subject",
        "subtask",
        "trial",
    )

    def __init__(
        self,
        subject: str,
        adl: str,
        trial: int,
        emg: Any,
        acc: Any,
        subtask: Any,
        segment: Any,
        force_state: Any,
        last_rep: Any,
        frame_rate_hz: float = 20.0,
        raw_emg: Any = None,
        raw_acc: Any = None,
        raw_rate_hz: float | None = None,
    ) -> None:
        tid = f"{subject}/{adl}/{trial}"
        for field, value in (("subject", subject), ("adl", adl)):
            if not isinstance(value, str) or not value:
                raise _fail(tid, field, f"must be a non-empty string, got {value!r}")
            _check_text(tid, field, value)
        self.trial = _check_number(tid, "trial", trial, low=0, integer=True)
        self.subject = subject
        self.adl = adl
        self.frame_rate_hz = _check_rate(tid, "frame_rate_hz", frame_rate_hz, _FRAME_RATE_HZ)

        self.emg = _float_2d(tid, "emg", emg)
        n = self.emg.shape[0]
        self.acc = _float_2d(tid, "acc", acc)
        self.subtask = _strings(tid, "subtask", subtask)
        self.force_state = _strings(tid, "force_state", force_state)

        self.segment = _flat(tid, "segment", segment, "iu", "integers").astype(np.int64, copy=False)
        rep = _flat(tid, "last_rep", last_rep, "biu", "booleans")
        if rep.dtype.kind != "b" and rep.size and not np.isin(rep, (0, 1)).all():
            raise _fail(tid, "last_rep", "must hold only 0/1 or booleans")
        self.last_rep = rep.astype(bool, copy=False)

        for field in ("acc", "subtask", "segment", "force_state", "last_rep"):
            got = getattr(self, field).shape[0]
            if got != n:
                raise _fail(tid, field, f"has {got} frames but emg has {n}")

        bad = ~np.isin(self.force_state, FORCE_STATES)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise _fail(
                tid,
                "force_state",
                f"unknown force state {str(self.force_state[i])!r} at frame {i} "
                f"(known: {', '.join(FORCE_STATES)})",
            )

        s = self.segment
        if s[0] != 0:
            raise _fail(tid, "segment", f"must start at 0, starts at {int(s[0])}")
        steps = np.diff(s)
        if ((steps != 0) & (steps != 1)).any():
            i = int(np.flatnonzero((steps != 0) & (steps != 1))[0])
            raise _fail(
                tid,
                "segment",
                f"must be non-decreasing in steps of 0 or 1; goes {int(s[i])} -> {int(s[i + 1])} "
                f"at frame {i + 1}",
            )
        same = steps == 0
        if (same & (self.subtask[1:] != self.subtask[:-1])).any():
            i = int(np.flatnonzero(same & (self.subtask[1:] != self.subtask[:-1]))[0]) + 1
            raise _fail(
                tid, "subtask", f"segment {int(s[i])} has more than one sub-task label (frame {i})"
            )
        if (same & (self.last_rep[1:] != self.last_rep[:-1])).any():
            i = int(np.flatnonzero(same & (self.last_rep[1:] != self.last_rep[:-1]))[0]) + 1
            raise _fail(tid, "last_rep", f"changes inside segment {int(s[i])} (frame {i})")

        self.raw_emg = None if raw_emg is None else _float_2d(tid, "raw_emg", raw_emg)
        self.raw_acc = None if raw_acc is None else _float_2d(tid, "raw_acc", raw_acc)
        if self.raw_emg is not None and self.raw_emg.shape[1] != self.emg.shape[1]:
            raise _fail(
                tid,
                "raw_emg",
                f"has {self.raw_emg.shape[1]} channels but emg has {self.emg.shape[1]}",
            )
        if self.raw_acc is not None and self.raw_acc.shape[1] != self.acc.shape[1]:
            raise _fail(
                tid, "raw_acc", f"has {self.raw_acc.shape[1]} axes but acc has {self.acc.shape[1]}"
            )
        if raw_rate_hz is None:
            if self.raw_emg is not None or self.raw_acc is not None:
                raise _fail(tid, "raw_rate_hz", "required when raw signals are given")
            self.raw_rate_hz = None
        else:
            self.raw_rate_hz = _check_rate(tid, "raw_rate_hz", raw_rate_hz, _RAW_RATE_HZ)

    # -- derived -----------------------------------------------------------------------------
    @property
    def id(self) -> str:
        """``"subject/adl/trial"``, the name used in error messages."""
        return f"{self.subject}/{self.adl}/{self.trial}"

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.emg.shape[0])

    @property
    def duration_s(self) -> float:
        """Duration in seconds (``n_frames / frame_rate_hz``)."""
        return self.n_frames / self.frame_rate_hz

    def segments(self) -> list[Segment]:
        """The trial's segments in order, frame ranges with ``stop`` exclusive."""
        starts = np.flatnonzero(np.r_[True, np.diff(self.segment) != 0])
        stops = np.r_[starts[1:], self.n_frames]
        return [
            Segment(str(self.subtask[a]), int(a), int(b), bool(self.last_rep[a]))
            for a, b in zip(starts, stops, strict=True)
        ]

    def labels(self) -> list[str]:
        """The sub-task label of each segment."""
        return [s.label for s in self.segments()]

    def validate_against(self, profile: Profile) -> None:
        """Check that the trial's ADL and sub-task labels are in ``profile``.

        Raises
        ------
        UnknownLabelError
            Naming the trial, the field and the unknown label.
        """
        if self.adl not in profile.adls:
            raise UnknownLabelError(
                f"trial {self.id}: adl: {self.adl!r} is not an ADL of profile {profile.name!r} "
                f"(known: {', '.join(profile.adls)})"
            )
        known = profile.subtasks(self.adl)
        unknown = sorted(set(np.unique(self.subtask).tolist()) - set(known))
        if unknown:
            raise UnknownLabelError(
                f"trial {self.id}: subtask: {', '.join(map(repr, unknown))} not sub-tasks of "
                f"{self.adl!r} in profile {profile.name!r} (known: {', '.join(known)})"
            )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Trial):
            return NotImplemented
        for name in self.__slots__:
            a, b = getattr(self, name), getattr(other, name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if a is None or b is None or a.shape != b.shape or not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"Trial({self.id!r}, n_frames={self.n_frames}, emg_channels={self.emg.shape[1]}, "
            f"segments={int(self.segment[-1]) + 1})"
        )


def _frames_text(rows: np.ndarray) -> str:
    """``"3 frames (first at frame 17)"`` for the flagged rows of a trial."""
    n, first = int(rows.sum()), int(np.flatnonzero(rows)[0])
    return f"{n} frame{'s' if n != 1 else ''} (first at frame {first})"


def _check_plausible(path: Any, t: Trial) -> None:
    """Refuse EMG that cannot be MAV frames; warn about implausible frames of a loaded trial.

    The warnings match the fit's: it holds the last plausible frame in place of each for the
    layers and leaves them out of the sensor ranges (one glitch should not cost a recording),
    and the controller answers them with the safe actuation.
    """
    where = f"{path}: trial {_escaped(t.id)}"
    negative = (t.emg < 0.0).any(axis=1)
    if negative.mean() > _NEGATIVE_EMG_MAX_SHARE:
        raise DataFormatError(
            f"{where}: emg: negative values in {_frames_text(negative)} of {t.n_frames}: not "
            "mean-absolute-value frames (raw EMG? frame it with shared_control.data.mav)")
    dropped = ("the fit holds the last plausible frame in their place, and the controller "
               "answers them with the safe actuation")
    problems = []
    if negative.any():
        problems.append(f"emg: negative values (MAV is never negative) in "
                        f"{_frames_text(negative)}; {dropped}")
    high = (t.emg > _EMG_MAX_MV).any(axis=1)
    if high.any():
        problems.append(f"emg: values above {_EMG_MAX_MV:g} mV (beyond any surface-EMG "
                        f"amplifier) in {_frames_text(high)}, up to {float(t.emg.max()):.3g}; "
                        f"{dropped}")
    wild = (np.abs(t.acc) > _ACC_MAX_G).any(axis=1)
    if wild.any():
        problems.append(f"acc: an axis beyond {_ACC_MAX_G:g} g in {_frames_text(wild)}, up to "
                        f"{float(np.abs(t.acc).max()):.3g}; {dropped}")
    if not t.acc.any():
        problems.append(f"acc: all zero over its {t.n_frames} frames (a wrist accelerometer "
                        "measures 1 g of gravity at rest: not recorded?); the sub-task "
                        "classifier learns nothing from this trial's accelerometer")
    for problem in problems:
        warnings.warn(f"{where}: {problem}", UserWarning, stacklevel=3)


def _as_set(value: Any) -> set | None:
    if value is None:
        return None
    if isinstance(value, str | Integral):
        return {value}
    return set(value)


class Dataset:
    """An ordered collection of trials, optionally with the profile they were labelled with.

    Parameters
    ----------
    trials : iterable of Trial
        The trials, kept in the given order. (subject, ADL, trial number) must be unique.
    profile : Profile, optional
        When given, every trial is checked against it (:meth:`Trial.validate_against`).
    meta : mapping, optional
        JSON-serialisable metadata (source, generator settings, ...), saved with the dataset.
    """

    def __init__(
        self,
        trials: Iterable[Trial],
        profile: Profile | None = None,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        self.trials: list[Trial] = list(trials)
        if profile is not None and not isinstance(profile, Profile):
            raise TypeError(f"profile must be a Profile or None, got {type(profile).__name__}")
        self.profile = profile
        self.meta: dict[str, Any] = dict(meta or {})
        try:
            json.dumps(self.meta, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"meta must be JSON-serialisable: {exc}") from None
        seen: set[tuple[str, str, int]] = set()
        for t in self.trials:
            if not isinstance(t, Trial):
                raise TypeError(f"trials must be Trial objects, got {type(t).__name__}")
            key = (t.subject, t.adl, t.trial)
            if key in seen:
                raise DataFormatError(f"trial {t.id}: duplicate trial in dataset")
            seen.add(key)
            if profile is not None:
                t.validate_against(profile)

    # -- views -------------------------------------------------------------------------------
    @property
    def subjects(self) -> tuple[str, ...]:
        """Subjects in order of first appearance."""
        return tuple(dict.fromkeys(t.subject for t in self.trials))

    @property
    def adls(self) -> tuple[str, ...]:
        """ADLs present, in profile order when there is a profile, else first appearance."""
        present = dict.fromkeys(t.adl for t in self.trials)
        if self.profile is not None:
            return tuple(a for a in self.profile.adls if a in present)
        return tuple(present)

    def _filter(self, keep: Callable[[Trial], bool]) -> Dataset:
        out = Dataset.__new__(Dataset)  # trials are already validated
        out.trials = [t for t in self.trials if keep(t)]
        out.profile = self.profile
        out.meta = dict(self.meta)
        return out

    def _match(self, subject: Any, adl: Any, trials: Any) -> Callable[[Trial], bool]:
        subjects, adls, numbers = _as_set(subject), _as_set(adl), _as_set(trials)
        if subjects is not None:
            unknown = subjects - set(self.subjects)
            if unknown:
                raise UnknownLabelError(
                    f"unknown subject(s) {sorted(map(str, unknown))}; known: {list(self.subjects)}"
                )
        if adls is not None:
            known = set(self.adls) | set(self.profile.adls if self.profile else ())
            unknown = adls - known
            if unknown:
                raise UnknownLabelError(
                    f"unknown ADL(s) {sorted(map(str, unknown))}; known: {sorted(known)}"
                )

        def match(t: Trial) -> bool:
            return (
                (subjects is None or t.subject in subjects)
                and (adls is None or t.adl in adls)
                and (numbers is None or t.trial in numbers)
            )

        return match

    def select(self, subject: Any = None, adl: Any = None, trials: Any = None) -> Dataset:
        """The trials matching every given criterion (each a value or a collection of values).

        Parameters
        ----------
        subject : str or collection of str, optional
        adl : str or collection of str, optional
        trials : int or collection of int, optional
            Trial numbers.

        Raises
        ------
        UnknownLabelError
            For a subject not in the dataset or an ADL in neither the dataset nor its profile.
        """
        return self._filter(self._match(subject, adl, trials))

    def select_channels(self, channels: Any) -> Dataset:
        """The same trials with only the given EMG channels (a device that reads fewer
        electrodes, e.g. ``range(0, 59, 3)``: the ``device`` preset's, docs/device.md).

        Parameters
        ----------
        channels : sequence of int
            Column indices into every trial's EMG (and raw EMG), in the order to keep them;
            each once.

        Raises
        ------
        ValueError
            For no channels, a repeated one, a non-integer one, or one that a trial lacks
            (naming the trial).
        """
        try:
            if isinstance(channels, (str, bytes)) or any(isinstance(c, bool) for c in channels):
                raise TypeError
            idx = [operator.index(c) for c in channels]
        except TypeError as exc:
            raise ValueError(f"channels must be integers, got {channels!r}") from exc
        if not idx:
            raise ValueError("channels must name at least one EMG channel")
        if len(set(idx)) != len(idx):
            raise ValueError(f"channels must not repeat a channel, got {idx}")
        out = []
        for t in self.trials:
            n = t.emg.shape[1]
            bad = [c for c in idx if not 0 <= c < n]
            if bad:
                raise ValueError(f"{t.id}: has {n} EMG channels, channel {bad[0]} does not exist")
            out.append(Trial(
                t.subject, t.adl, t.trial, t.emg[:, idx], t.acc, t.subtask, t.segment,
                t.force_state, t.last_rep, frame_rate_hz=t.frame_rate_hz,
                raw_emg=None if t.raw_emg is None else t.raw_emg[:, idx], raw_acc=t.raw_acc,
                raw_rate_hz=t.raw_rate_hz))
        return Dataset(out, profile=self.profile, meta=self.meta)

    def exclude(self, subject: Any = None, adl: Any = None, trials: Any = None) -> Dataset:
        """The complement of :meth:`select` (e.g. training folds in leave-one-trial-out)."""
        match = self._match(subject, adl, trials)
        return self._filter(lambda t: not match(t))

    def sequences(self) -> list[tuple[str, list[str]]]:
        """``[(adl, [label per segment]), ...]``, one entry per trial."""
        return [(t.adl, t.labels()) for t in self.trials]

    def indicators(self) -> list[list[int]]:
        """Per trial, the ``last_rep`` flag (0/1) of each segment, parallel to :meth:`sequences`."""
        return [[int(s.last_rep) for s in t.segments()] for t in self.trials]

    def __len__(self) -> int:
        return len(self.trials)

    def __iter__(self) -> Iterator[Trial]:
        return iter(self.trials)

    def __getitem__(self, index: int) -> Trial:
        return self.trials[index]

    def __repr__(self) -> str:
        prof = self.profile.name if self.profile is not None else None
        return (
            f"Dataset({len(self.trials)} trials, subjects={list(self.subjects)}, "
            f"adls={list(self.adls)}, profile={prof!r})"
        )

    # -- files -------------------------------------------------------------------------------
    def save(self, path: str | Path, *, overwrite: bool = True) -> None:
        """Write the dataset to an HDF5 file (layout in ``docs/data-format.md``).

        The file is written to a new temporary file next to ``path`` (never through a symbolic
        link; mode from the umask), fsynced and renamed, so an interrupted save never leaves a
        truncated file under ``path``; temporaries of killed saves are removed by the next one.

        Parameters
        ----------
        path : str or Path
            The file; its folder must exist.
        overwrite : bool, default True
            When False, an existing ``path`` raises
            :class:`~shared_control.errors.OutputExistsError` (``generate`` without
            ``--force``).

        Raises
        ------
        OutputExistsError
            ``path`` is a symbolic link or a folder, or exists and ``overwrite`` is False.
        """
        write_dataset_file(path, self.trials, self.profile, self.meta, overwrite=overwrite)

    @classmethod
    def load(cls, path: str | Path) -> Dataset:
        """Read a dataset written by :meth:`save` (or by hand, following the documented layout).

        The sizes the file declares are checked before any array is read (a small file that
        would decompress to gigabytes fails at once). Only a regular file is read (a FIFO or a
        device is refused, never opened for reading), and a file whose members link outside
        it (external or soft links, virtual datasets, external storage) is refused.

        Values that are physically implausible but could be a glitch of a few frames give a
        ``UserWarning`` naming the file, the trial, the field and the frames: negative EMG
        in at most 10 % of the frames, EMG above 10 mV, an accelerometer axis beyond 16 g, an
        all-zero accelerometer. The fit holds the last plausible frame in place of a frame beyond
        those bounds (``docs/reliability.md``).

        Warns
        -----
        UserWarning
            For implausible values, as above.

        Raises
        ------
        DataFormatError
            Naming the file, trial and field, for unreadable, truncated or inconsistent files,
            special files and links out of the file, EMG with negative values in more than
            10 % of its frames (not MAV), names or labels with control characters and frame
            rates outside 0.01-10,000 Hz (raw rates 1 Hz-1 MHz).
        """
        raw = read_dataset_file(path)
        trials = []
        for r in raw.trials:
            try:
                trials.append(
                    Trial(
                        subject=r.attrs["subject"],
                        adl=r.attrs["adl"],
                        trial=r.attrs["trial"],
                        frame_rate_hz=r.attrs["frame_rate_hz"],
                        raw_rate_hz=r.attrs.get("raw_rate_hz"),
                        **r.arrays,
                    )
                )
            except DataFormatError as exc:
                raise DataFormatError(f"{path}: {exc}") from None
            _check_plausible(path, trials[-1])
        try:
            return cls(trials, profile=raw.profile, meta=raw.meta)
        except SharedControlError as exc:
            raise DataFormatError(f"{path}: {exc}") from None
