"""Recording a live session while it runs, and reading the recording back.

``--record FILE.h5`` writes two HDF5 files, both appended to and flushed to the operating
system every ``flush_every_s`` (0.5 s), so a process killed with ``kill -9`` loses at most the
last flush period and both files still load:

- ``FILE.h5``, a dataset file of the project's format (``docs/data-format.md``) holding one
  trial: the frames given to the controller (EMG MAV, accelerometer, the force state). Its ADL
  is the one named when recording. Its sub-task labels are, with ``labels="markers"``
  (``live --markers NAME``), those of an LSL marker stream: each marker (``"SUBTASK"`` or
  ``"ADL SUBTASK"``) labels the frames from its timestamp until the next one, so ``fit`` and
  ``adapt`` take the file as it is; otherwise the controller's own decisions (the decided
  current sub-task when it belongs to that ADL, else the label before it): valid labels, so
  that ``run --replay`` reads the file, but not the truth. The meta says which
  (``"labels": "markers"`` or ``"controller"``). Frames with non-finite values are
  stored with the last finite frame in their place (the format holds finite numbers only). A
  clean stop rewrites the file once through :meth:`Dataset.save`, adding the checksums.
- ``FILE.live.h5`` (:data:`LIVE_FORMAT`), everything else: each input stream's samples with
  their LSL timestamps, every frame exactly as stepped (with NaN, its timestamp, its LSL time
  and arrival time), every decision, and the session's events (stalls, clock jumps, hand
  errors). :func:`load_recording` reads it; :func:`replay_recording` steps its frames through a
  controller again.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from shared_control.control import Decision
from shared_control.data import FORMAT_NAME, FORMAT_VERSION, Dataset
from shared_control.errors import DataFormatError, OutputExistsError
from shared_control.state import hdf5_members, open_hdf5

__all__ = ["LIVE_FORMAT", "LiveRecording", "Recorder", "load_recording", "replay_recording",
           "sidecar_path"]

LIVE_FORMAT = "shared-control-live"
LIVE_VERSION = 1
UNLABELLED = "unlabelled"
_TEXT = 64  # bytes of each stored label



def _kind(annotation: object) -> str:
    """How a Decision field is stored: ``text``, ``opt_text``, ``tuple``, ``bool``, ``int``,
    ``float`` or ``opt_float`` (from its annotation)."""
    a = str(annotation).replace(" ", "")
    return {"str": "text", "str|None": "opt_text", "tuple[str,...]": "tuple", "bool": "bool",
            "int": "int", "float": "float", "float|None": "opt_float"}.get(a, "text")


#: Every field of :class:`~shared_control.control.Decision` and how it is stored.
_DECISION_FIELDS = tuple((f.name, _kind(f.type)) for f in fields(Decision))


def sidecar_path(path: str | os.PathLike[str]) -> Path:
    """``FILE.live.h5`` for ``FILE.h5`` (the streams, frames and decisions)."""
    p = Path(path)
    return p.with_name(p.stem + ".live" + (p.suffix or ".h5"))


def _text(values: Sequence[str]) -> np.ndarray:
    return np.array([v.encode("utf-8")[:_TEXT] for v in values],
                    dtype=h5py.string_dtype("utf-8", _TEXT))


class _Column:
    """A resizable dataset and the rows waiting to be appended to it."""

    def __init__(self, group: Any, name: str, shape: tuple[int, ...], dtype: Any) -> None:
        chunk = max(1, min(4096, 2**16 // max(1, int(np.prod(shape or (1,))))))
        self.ds = group.create_dataset(name, shape=(0, *shape), maxshape=(None, *shape),
                                       chunks=(chunk, *shape), dtype=dtype)
        self.rows: list[Any] = []
        self.text = h5py.check_string_dtype(self.ds.dtype) is not None

    def write(self) -> None:
        if not self.rows:
            return
        data = _text(self.rows) if self.text else np.asarray(self.rows, dtype=self.ds.dtype)
        n = self.ds.shape[0]
        self.ds.resize(n + len(data), axis=0)
        self.ds[n:] = data
        self.rows.clear()


class Recorder:
    """Writes a live session to ``path`` and :func:`sidecar_path` while it runs.

    Parameters
    ----------
    path : str or Path
        The dataset file (``.h5``); its folder must exist.
    n_channels : int
        EMG channels of the model.
    frame_rate_hz : float
        The model's frame rate, Hz.
    streams : mapping of str to (n_channels, description dict)
        The input streams to record (``"emg"``, ``"acc"``, ``"force"``).
    meta : dict
        JSON-able facts of the session (model, options), stored in both files.
    adl : str
        ADL of the recorded trial.
    subtasks : sequence of str
        The ADL's sub-tasks (the labels the trial may carry).
    subject : str
        Subject of the recorded trial.
    overwrite : bool
        Replace existing files.
    labels : {"controller", "markers"}
        Where the sub-task labels come from (see the module docstring).
    flush_every_s : float
        Seconds between flushes (at most 1).

    Raises
    ------
    OutputExistsError
        When a file exists and ``overwrite`` is false, or is a symbolic link.
    """

    def __init__(self, path: str | os.PathLike[str], n_channels: int, frame_rate_hz: float,
                 streams: dict[str, tuple[int, dict[str, Any]]], meta: dict[str, Any],
                 adl: str = UNLABELLED, subtasks: Sequence[str] = (UNLABELLED,),
                 subject: str = "live", overwrite: bool = False,
                 flush_every_s: float = 0.5, labels: str = "controller") -> None:
        if labels not in ("controller", "markers"):
            raise ValueError(f"labels must be 'controller' or 'markers', got {labels!r}")
        self.labels = labels
        self.path, self.live_path = Path(path), sidecar_path(path)
        for p in (self.path, self.live_path):
            if p.is_symlink() or p.is_dir():
                raise OutputExistsError(f"{p}: is a symbolic link or a folder; refusing to "
                                        f"write through it")
            if p.exists() and not overwrite:
                raise OutputExistsError(f"{p}: exists; pass --overwrite to replace it")
        self.n_channels, self.frame_rate_hz = int(n_channels), float(frame_rate_hz)
        self.subject, self.flush_every_s = subject, min(1.0, float(flush_every_s))
        self.meta = dict(meta)
        self.adl, self.subtasks = str(adl), tuple(subtasks)
        if not self.subtasks:
            raise ValueError("subtasks must name at least one sub-task")
        self._label = self.subtasks[0]
        self._segment = 0
        self.closed = False
        meta_json = json.dumps({"live": self.meta, "labels": labels}, allow_nan=False)

        f = self.data_file = h5py.File(self.path, "w")
        f.attrs["format"] = FORMAT_NAME
        f.attrs["format_version"] = np.int64(FORMAT_VERSION)
        f.create_dataset("meta_json", data=np.array(
            meta_json.encode(), dtype=h5py.string_dtype("utf-8", len(meta_json.encode()) or 1)))
        self.trials = f.create_group("trials")
        self.trial_cols: dict[str, _Column] | None = None  # made at the first frame

        s = self.live_file = h5py.File(self.live_path, "w")
        s.attrs["format"] = LIVE_FORMAT
        s.attrs["format_version"] = np.int64(LIVE_VERSION)
        s.attrs["meta_json"] = meta_json
        s.attrs["frame_rate_hz"] = self.frame_rate_hz
        self.stream_cols: dict[str, dict[str, _Column]] = {}
        sg = s.create_group("streams")
        for role, (n, desc) in streams.items():
            g = sg.create_group(role)
            g.attrs["description_json"] = json.dumps(desc)
            self.stream_cols[role] = {"data": _Column(g, "data", (n,), "f8"),
                                      "time_s": _Column(g, "time_s", (), "f8")}
        fg = s.create_group("frames")
        self.frame_cols = {
            "index": _Column(fg, "index", (), "i8"),
            "timestamp_s": _Column(fg, "timestamp_s", (), "f8"),
            "lsl_time_s": _Column(fg, "lsl_time_s", (), "f8"),
            "arrived_s": _Column(fg, "arrived_s", (), "f8"),
            "emg": _Column(fg, "emg", (self.n_channels,), "f8"),
            "acc": _Column(fg, "acc", (3,), "f8"),
            "force_state": _Column(fg, "force_state", (), h5py.string_dtype("utf-8", _TEXT)),
        }
        dg = s.create_group("decisions")
        dtypes = {"bool": "u1", "int": "i8", "float": "f8", "opt_float": "f8"}
        self.decision_cols = {
            name: _Column(dg, name, (), dtypes.get(kind, h5py.string_dtype("utf-8", _TEXT)))
            for name, kind in _DECISION_FIELDS}
        eg = s.create_group("events")
        self.event_cols = {"time_s": _Column(eg, "time_s", (), "f8"),
                           "text": _Column(eg, "text", (), h5py.string_dtype("utf-8", _TEXT))}
        self.n_frames = 0
        self._held_emg = np.zeros(self.n_channels)
        self._held_acc = np.zeros(3)
        self._last_flush = time.monotonic()
        self.flush()

    # ------------------------------------------------------------------ writing
    def _make_trial(self) -> dict[str, _Column]:
        g = self.trials.create_group("00000")
        g.attrs["subject"] = self.subject
        g.attrs["adl"] = self.adl
        g.attrs["trial"] = np.int64(0)
        g.attrs["frame_rate_hz"] = self.frame_rate_hz
        text = h5py.string_dtype("utf-8", _TEXT)
        return {"emg": _Column(g, "emg", (self.n_channels,), "f8"),
                "acc": _Column(g, "acc", (3,), "f8"),
                "subtask": _Column(g, "subtask", (), text),
                "segment": _Column(g, "segment", (), "i8"),
                "force_state": _Column(g, "force_state", (), text),
                "last_rep": _Column(g, "last_rep", (), "u1")}

    def add_samples(self, role: str, samples: np.ndarray, times: np.ndarray) -> None:
        """Record a pulled chunk of input stream ``role`` (samples and LSL times, s)."""
        cols = self.stream_cols.get(role)
        if cols is None or len(times) == 0:
            return
        cols["data"].rows.extend(np.asarray(samples, dtype=np.float64))
        cols["time_s"].rows.extend(np.asarray(times, dtype=np.float64))

    def add_frame(self, frame: Any, emg: np.ndarray, acc: np.ndarray, force_state: str,
                  timestamp_s: float, decision: Decision, marker: str | None = None) -> None:
        """Record one stepped frame (exactly as given to ``step``) and its decision;
        ``marker`` is the latest label of the marker stream (used with
        ``labels="markers"``)."""
        emg = np.asarray(emg, dtype=np.float64).ravel()
        acc = np.asarray(acc, dtype=np.float64).ravel()
        fc = self.frame_cols
        fc["index"].rows.append(int(frame.index))
        fc["timestamp_s"].rows.append(float(timestamp_s))
        fc["lsl_time_s"].rows.append(float(frame.lsl_time_s))
        fc["arrived_s"].rows.append(float(frame.arrived_s))
        fc["emg"].rows.append(emg if emg.shape == (self.n_channels,)
                              else np.full(self.n_channels, np.nan))
        fc["acc"].rows.append(acc if acc.shape == (3,) else np.full(3, np.nan))
        fc["force_state"].rows.append(str(force_state))
        dc = self.decision_cols
        for name, kind in _DECISION_FIELDS:
            v = getattr(decision, name)
            if kind == "tuple":
                v = "+".join(v)
            elif kind in ("bool", "int"):
                v = int(v)
            elif kind in ("float", "opt_float"):
                v = np.nan if v is None else float(v)
            else:
                v = "" if v is None else str(v)
            dc[name].rows.append(v)
        # the dataset trial: finite frames only (a bad one is held), a known force state
        if emg.shape == (self.n_channels,) and np.isfinite(emg).all():
            self._held_emg = emg
        if acc.shape == (3,) and np.isfinite(acc).all():
            self._held_acc = acc
        if self.trial_cols is None:
            self.trial_cols = self._make_trial()
        tc = self.trial_cols
        tc["emg"].rows.append(self._held_emg)
        tc["acc"].rows.append(self._held_acc)
        if self.labels == "markers":
            named = marker.split()[-1] if marker and marker.split() else None
            label = named if named in self.subtasks else self._label
        else:
            label = decision.subtask if decision.subtask in self.subtasks else self._label
        if label != self._label:
            self._label = label
            self._segment += 1
        tc["subtask"].rows.append(label)
        tc["segment"].rows.append(self._segment)
        tc["force_state"].rows.append(decision.force_state or "no_contact")
        tc["last_rep"].rows.append(0)
        self.n_frames += 1

    def event(self, time_s: float, text: str) -> None:
        """Record an event of the session (a stall, a clock jump, a hand error)."""
        self.event_cols["time_s"].rows.append(float(time_s))
        self.event_cols["text"].rows.append(text)

    def maybe_flush(self) -> None:
        """Flush when ``flush_every_s`` has passed since the last flush."""
        if time.monotonic() - self._last_flush >= self.flush_every_s:
            self.flush()

    def flush(self) -> None:
        """Append the waiting rows to both files and flush them to the operating system."""
        groups = [self.frame_cols, self.decision_cols, self.event_cols,
                  *self.stream_cols.values()]
        if self.trial_cols is not None:
            groups.append(self.trial_cols)
        for cols in groups:
            for c in cols.values():
                c.write()
        self.data_file.flush()
        self.live_file.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Flush, close both files and rewrite the dataset file with its checksums."""
        if self.closed:
            return
        self.closed = True
        try:
            self.flush()
        finally:
            self.data_file.close()
            self.live_file.close()
        if self.n_frames:
            Dataset.load(self.path).save(self.path, overwrite=True)


# ------------------------------------------------------------------------------ reading
@dataclass
class LiveRecording:
    """The content of a ``.live.h5`` file.

    Attributes
    ----------
    meta : dict
        The session's facts.
    frame_rate_hz : float
        Frames per second.
    frames : dict of str to numpy.ndarray
        ``index``, ``timestamp_s``, ``lsl_time_s``, ``arrived_s``, ``emg``, ``acc``,
        ``force_state``: one row per stepped frame.
    decisions : list of Decision
        The live decisions.
    streams : dict of str to (numpy.ndarray, numpy.ndarray)
        Each input stream's samples and LSL times, seconds.
    events : list of (float, str)
        Events with their wall-clock time, seconds since the session started.
    """

    meta: dict[str, Any]
    frame_rate_hz: float
    frames: dict[str, np.ndarray]
    decisions: list[Decision]
    streams: dict[str, tuple[np.ndarray, np.ndarray]]
    events: list[tuple[float, str]]


def _refuse_links(path: Path, group: Any, depth: int = 0) -> None:
    """Refuse links out of place, virtual and external datasets anywhere in the file."""
    if depth > 4:  # the layout is two groups deep; hard links can make a cycle
        raise DataFormatError(f"{path}: {group.name}: groups nested too deep")
    for obj in hdf5_members(group, str(path), error=DataFormatError).values():
        if isinstance(obj, h5py.Group):
            _refuse_links(path, obj, depth + 1)


def _read(path: Path, g: Any, name: str, kind: str, limit: int) -> np.ndarray:
    if name not in g or not isinstance(g[name], h5py.Dataset):
        raise DataFormatError(f"{path}: missing dataset {g.name}/{name}")
    ds = g[name]
    n_bytes = int(np.prod(ds.shape, dtype=np.float64)) * ds.dtype.itemsize
    if n_bytes > limit:
        raise DataFormatError(f"{path}: {g.name}/{name} declares {n_bytes} bytes, more than "
                              f"the file can hold: truncated or corrupt")
    if kind == "text":
        if h5py.check_string_dtype(ds.dtype) is None or ds.ndim != 1:
            raise DataFormatError(f"{path}: {g.name}/{name} must be 1-D text")
        try:
            return np.asarray(ds.asstr("utf-8", "strict")[()].tolist(), dtype=object)
        except UnicodeDecodeError:
            raise DataFormatError(f"{path}: {g.name}/{name} is not UTF-8") from None
    if ds.dtype.kind not in kind:
        raise DataFormatError(f"{path}: {g.name}/{name} has dtype {ds.dtype}")
    return ds[()]


def load_recording(path: str | os.PathLike[str]) -> LiveRecording:
    """Read a ``.live.h5`` file written by :class:`Recorder` (also after a kill).

    Parameters
    ----------
    path : str or Path
        The ``.live.h5`` file, or the dataset file beside it.

    Raises
    ------
    DataFormatError
        Naming the file and the field: not a live recording, damaged, inconsistent.
    """
    path = Path(path)
    if not path.name.endswith(".live.h5") and not path.name.endswith(".live"):
        path = sidecar_path(path)
    if not os.path.lexists(path):
        raise DataFormatError(f"{path}: no such file")
    stack = contextlib.ExitStack()
    try:  # a regular file only (a FIFO would block), read from the descriptor checked
        f, size = stack.enter_context(open_hdf5(path, error=DataFormatError))
    except OSError as exc:
        raise DataFormatError(f"{path}: cannot read ({exc.strerror or exc})") from None
    limit = 1000 * size + 2**20
    try:
        with stack:
            _refuse_links(path, f)
            fmt = f.attrs.get("format")
            fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
            if fmt != LIVE_FORMAT:
                raise DataFormatError(f"{path}: not a live recording (format {fmt!r})")
            if int(f.attrs.get("format_version", -1)) != LIVE_VERSION:
                raise DataFormatError(f"{path}: format_version "
                                      f"{f.attrs.get('format_version')!r} is not supported")
            meta = json.loads(str(f.attrs.get("meta_json", "{}"))).get("live", {})
            rate = float(f.attrs["frame_rate_hz"])
            fg = f["frames"]
            frames = {k: _read(path, fg, k, "iuf", limit) for k in
                      ("index", "timestamp_s", "lsl_time_s", "arrived_s", "emg", "acc")}
            frames["force_state"] = _read(path, fg, "force_state", "text", limit)
            dg = f["decisions"]
            cols = {k: _read(path, dg, k, "iuf" if kind in ("bool", "int", "float", "opt_float")
                             else "text", limit) for k, kind in _DECISION_FIELDS}
            lengths = {k: len(v) for k, v in (frames | cols).items()}
            n = min(lengths.values())  # equal unless the writer died between two columns
            decisions = []
            convert = {"tuple": lambda v: tuple(u for u in v.split("+") if u),
                       "bool": bool, "int": int, "float": float, "text": str,
                       "opt_float": lambda v: None if np.isnan(v) else float(v),
                       "opt_text": lambda v: v or None}
            for i in range(n):
                decisions.append(Decision(**{k: convert[kind](cols[k][i])
                                             for k, kind in _DECISION_FIELDS}))
            frames = {k: v[:n] for k, v in frames.items()}
            streams = {}
            for role in f["streams"]:
                g = f["streams"][role]
                x, t = _read(path, g, "data", "f", limit), _read(path, g, "time_s", "f", limit)
                m = min(len(x), len(t))
                streams[role] = (x[:m], t[:m])
            eg = f["events"]
            et, ex = _read(path, eg, "time_s", "f", limit), _read(path, eg, "text", "text", limit)
            events = list(zip(et.tolist(), ex.tolist(), strict=False))
    except DataFormatError:
        raise
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
        raise DataFormatError(f"{path}: corrupt or unreadable ({type(exc).__name__}: {exc})"
                              ) from None
    return LiveRecording(meta, rate, frames, decisions, streams, events)


def replay_recording(controller: Any, recording: LiveRecording) -> list[Decision]:
    """Step the recorded frames through ``controller`` again (a new session).

    The frames go in exactly as they were stepped live (values, force states, timestamps), so
    the decisions equal the recorded ones for the same model.

    Parameters
    ----------
    controller : SharedController
        The fitted controller.
    recording : LiveRecording
        From :func:`load_recording`.

    Returns
    -------
    list of Decision
    """
    session = controller.session()
    fr = recording.frames
    return [session.step(fr["emg"][i], fr["acc"][i], str(fr["force_state"][i]),
                         timestamp_s=float(fr["timestamp_s"][i]))
            for i in range(len(fr["index"]))]
