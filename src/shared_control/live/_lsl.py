"""Lab Streaming Layer: finding and checking the input streams, pulling them, publishing trials.

``pylsl`` is imported inside the functions that need it, so the rest of :mod:`shared_control`
imports without it. Which peers LSL resolves is set by its configuration file
(``LSLAPICFG``); the tests use ``ResolveScope = machine`` and IPv6 off, inside a network
namespace of their own.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from shared_control.data import FORCE_STATES
from shared_control.errors import SharedControlError
from shared_control.live._frames import StreamLayout

__all__ = ["ACC_UNITS", "PRESSURE_LEVELS_N", "InputStream", "MarkerStream", "StreamDescription",
           "StreamError", "TrialPublisher", "force_role", "open_markers", "open_stream",
           "pressure_of"]

#: Accelerometer units accepted in a stream's channel description, with their factor to g.
ACC_UNITS = {"": 1.0, "g": 1.0, "m/s^2": 1.0 / 9.80665, "m/s2": 1.0 / 9.80665,
             "m/s/s": 1.0 / 9.80665}

#: Fingertip pressure the ``stream`` command publishes for each force state, N (the levels a
#: default-calibrated estimator reads back; slipping falls from the gripping level).
PRESSURE_LEVELS_N = {"no_contact": 0.0, "touch": 1.0, "gripping": 6.0, "slipping": 2.0}


class StreamError(SharedControlError):
    """An input stream is missing, ambiguous or does not match the model (exit code 2)."""


@dataclass(frozen=True)
class StreamDescription:
    """What an LSL stream declares about itself."""

    name: str
    type: str
    n_channels: int
    rate_hz: float
    channel_format: str
    source_id: str
    hostname: str
    unit: str
    content: str


def _describe(info: Any) -> StreamDescription:
    import pylsl

    fmt = {pylsl.cf_float32: "float32", pylsl.cf_double64: "double64",
           pylsl.cf_int32: "int32", pylsl.cf_int16: "int16", pylsl.cf_int8: "int8",
           pylsl.cf_int64: "int64", pylsl.cf_string: "string"}.get(info.channel_format(), "?")
    unit = content = ""
    try:
        desc = info.desc()
        ch = desc.child("channels").child("channel")
        if not ch.empty():
            unit = ch.child_value("unit").strip()
        content = desc.child("shared_control").child_value("content").strip()
    except Exception:  # a malformed description: nothing declared
        unit = content = ""
    return StreamDescription(info.name(), info.type(), int(info.channel_count()),
                             float(info.nominal_srate()), fmt, info.source_id(),
                             info.hostname(), unit, content)


#: Seconds between two readings of a source's clock offset (``time_correction``): liblsl keeps
#: the estimate up to date in the background, so a long session follows the source's drift.
RESYNC_S = 5.0
#: A new offset estimate further than this from the last one is taken for a bad estimate and
#: ignored (s); a real drift moves by microseconds per second.
MAX_OFFSET_STEP_S = 0.5


def _resync(stream: Any) -> None:
    """Read the source's clock offset again once :data:`RESYNC_S` have passed (best effort: a
    failed or implausible reading keeps the last one)."""
    now = time.perf_counter()
    if now - stream._synced_s < RESYNC_S:
        return
    stream._synced_s = now
    try:
        offset = float(stream.inlet.time_correction(timeout=0.01))
    except Exception:  # no fresh estimate within the timeout: keep the last one
        return
    if np.isfinite(offset) and abs(offset - stream.offset_s) <= MAX_OFFSET_STEP_S:
        stream.offset_s = offset


class InputStream:
    """One opened input stream: its description, its inlet and its clock offset.

    Made by :func:`open_stream`.

    Attributes
    ----------
    role : str
        ``"emg"``, ``"acc"`` or ``"force"``.
    option : str
        The command-line option that named it (for messages).
    description : StreamDescription
        What the stream declares.
    offset_s : float
        The LSL clock offset of its source (``time_correction``), added to every timestamp:
        measured when it was opened and read again every :data:`RESYNC_S` seconds.
    scale : float
        Factor applied to every sample (the accelerometer's unit to g).
    """

    def __init__(self, role: str, option: str, inlet: Any, description: StreamDescription,
                 offset_s: float, scale: float = 1.0) -> None:
        self.role, self.option = role, option
        self.inlet, self.description = inlet, description
        self.offset_s, self.scale = float(offset_s), float(scale)
        self._synced_s = time.perf_counter()
        self.force_role: str | None = None
        dtype = {"float32": np.float32, "int32": np.int32, "int16": np.int16, "int8": np.int8,
                 "int64": np.int64}.get(description.channel_format, np.float64)
        self._buf = np.empty((4096, description.n_channels), dtype=dtype)
        self.last_arrival_s = time.perf_counter()

    def layout(self, role: str | None = None) -> StreamLayout:
        """The stream's place on the frame grid."""
        d = self.description
        return StreamLayout(role or self.role, d.n_channels, d.rate_hz)

    def pull(self) -> tuple[np.ndarray, np.ndarray]:
        """Every sample available now (no waiting): ``(samples (n, n_channels), times (n,))``."""
        _resync(self)
        _, ts = self.inlet.pull_chunk(timeout=0.0, max_samples=self._buf.shape[0],
                                      dest_obj=self._buf)
        n = len(ts)
        if n:
            self.last_arrival_s = time.perf_counter()
        x = self._buf[:n].astype(np.float64)
        if self.scale != 1.0:
            x *= self.scale
        return x, np.asarray(ts, dtype=np.float64) + self.offset_s

    def close(self) -> None:
        """Close the inlet (best effort)."""
        try:
            self.inlet.close_stream()
        except Exception:
            pass


def _resolve(query: str, option: str, wait_s: float) -> Any:
    import pylsl

    if not query or any(c in query for c in "'\"[]()=<>\\") or len(query) > 200:
        raise StreamError(f"{option} {query!r}: not a usable stream name or type")
    found = pylsl.resolve_bypred(f"name='{query}' or type='{query}'", minimum=1,
                                 timeout=wait_s)
    if not found:
        raise StreamError(f"{option} {query}: no LSL stream with that name or type found "
                          f"within {wait_s:g} s (is the amplifier or `shared-control stream` "
                          f"running, on this network?)")
    named = [i for i in found if i.name() == query] or found
    if len(named) > 1:
        ids = ", ".join(f"{i.name()}@{i.hostname()} ({i.source_id() or 'no id'})"
                        for i in named)
        raise StreamError(f"{option} {query}: {len(named)} LSL streams match ({ids}); stop "
                          f"the extra ones or name one uniquely")
    return named[0]


def open_stream(role: str, option: str, query: str, *, wait_s: float, n_channels: int | None,
                frame_rate_hz: float) -> InputStream:
    """Find stream ``query`` (by name, else by type), check it and open an inlet.

    Parameters
    ----------
    role : {"emg", "acc", "force"}
        What the stream must carry.
    option : str
        The option that named it (``--emg``), for messages.
    query : str
        An LSL stream name or type.
    wait_s : float
        Seconds to wait for the stream to appear.
    n_channels : int or None
        Channels the model expects (None: any, for the force stream).
    frame_rate_hz : float
        The model's frame rate, Hz.

    Returns
    -------
    InputStream

    Raises
    ------
    StreamError
        Missing or ambiguous stream, a channel count other than the model's (naming the stream
        and both counts), an irregular or unusable rate, text samples or an unknown unit.
    """
    import pylsl

    info = _resolve(query, option, wait_s)
    inlet = pylsl.StreamInlet(info, max_buflen=360, recover=True, processing_flags=0)
    try:
        full = inlet.info(timeout=max(1.0, wait_s))
    except Exception as exc:
        raise StreamError(f"{option} {query}: the stream did not answer ({exc})") from None
    d = _describe(full)
    where = f"{option} {query}: stream {d.name!r} (type {d.type!r})"
    if d.channel_format == "string":
        raise StreamError(f"{where} carries text; a numeric stream is needed")
    if n_channels is not None and d.n_channels != n_channels:
        raise StreamError(f"{where} has {d.n_channels} channels but the model expects "
                          f"{n_channels}")
    if not (math.isfinite(d.rate_hz) and d.rate_hz > 0):
        raise StreamError(f"{where} has an irregular rate (0 Hz); a fixed nominal rate is needed")
    period = 1.0 / frame_rate_hz
    scale = 1.0
    if role == "emg":
        n = d.rate_hz * period
        if n < 1 or abs(n - round(n)) > 1e-6:
            raise StreamError(f"{where} runs at {d.rate_hz:g} Hz: the model's "
                              f"{period * 1000:g} ms frames need a whole number of samples "
                              f"(the frame rate {frame_rate_hz:g} Hz for MAV frames, or a "
                              f"multiple of it for raw EMG)")
    elif role == "acc":
        if d.unit.lower() not in ACC_UNITS:
            raise StreamError(f"{where} declares unit {d.unit!r}; known: g, m/s^2")
        scale = ACC_UNITS[d.unit.lower()]
        if d.rate_hz < frame_rate_hz:
            raise StreamError(f"{where} runs at {d.rate_hz:g} Hz, slower than the model's "
                              f"{frame_rate_hz:g} Hz frames")
    elif role == "force" and d.rate_hz < frame_rate_hz:
        raise StreamError(f"{where} runs at {d.rate_hz:g} Hz, slower than the model's "
                          f"{frame_rate_hz:g} Hz frames")
    try:
        inlet.open_stream(timeout=max(1.0, wait_s))
        offset = inlet.time_correction(timeout=max(1.0, wait_s))
    except Exception as exc:
        raise StreamError(f"{where}: could not open it ({exc})") from None
    stream = InputStream(role, option, inlet, d, offset, scale)
    if role == "force":
        stream.force_role = force_role(stream)
    return stream


class MarkerStream:
    """A text stream (LSL markers), such as the truth that ``stream`` publishes.

    Made by :func:`open_markers`.
    """

    def __init__(self, option: str, inlet: Any, description: StreamDescription,
                 offset_s: float) -> None:
        self.option, self.inlet, self.description = option, inlet, description
        self.offset_s = float(offset_s)
        self._synced_s = time.perf_counter()

    def pull(self) -> list[tuple[str, float]]:
        """Every marker available now: ``(text, LSL time)`` pairs."""
        _resync(self)
        data, ts = self.inlet.pull_chunk(timeout=0.0, max_samples=1024)
        return [(str(d[0])[:200], float(t) + self.offset_s)
                for d, t in zip(data or [], ts or [], strict=False) if d]

    def close(self) -> None:
        """Close the inlet (best effort)."""
        try:
            self.inlet.close_stream()
        except Exception:
            pass


def open_markers(option: str, query: str, *, wait_s: float) -> MarkerStream:
    """Find text stream ``query`` (by name, else by type) and open an inlet.

    Raises
    ------
    StreamError
        Missing, ambiguous, or not a one-channel text stream.
    """
    import pylsl

    info = _resolve(query, option, wait_s)
    inlet = pylsl.StreamInlet(info, max_buflen=360, recover=True, processing_flags=0)
    try:
        d = _describe(inlet.info(timeout=max(1.0, wait_s)))
        inlet.open_stream(timeout=max(1.0, wait_s))
        offset = inlet.time_correction(timeout=max(1.0, wait_s))
    except Exception as exc:
        raise StreamError(f"{option} {query}: the stream did not answer ({exc})") from None
    if d.channel_format != "string" or d.n_channels != 1:
        raise StreamError(f"{option} {query}: stream {d.name!r} must be one text channel, has "
                          f"{d.n_channels} {d.channel_format} channels")
    return MarkerStream(option, inlet, d, offset)


def force_role(stream: InputStream) -> str:
    """``"force_state"`` for a stream of force-state indices, else ``"pressure"``."""
    d = stream.description
    if d.content == "force_state" or d.type.lower() in ("forcestate", "force_state"):
        if d.n_channels != 1:
            raise StreamError(f"{stream.option}: force-state stream {d.name!r} has "
                              f"{d.n_channels} channels; it must have 1")
        return "force_state"
    return "pressure"


def pressure_of(force_states: np.ndarray, n_digits: int = 5) -> np.ndarray:
    """Fingertip pressure for a sequence of force states (what ``stream`` publishes).

    Every digit reads :data:`PRESSURE_LEVELS_N` of the frame's state; while slipping the
    pressure falls by 1 N per frame from just under the gripping level (5, 4, 3, 2 N, then
    again from 5 N), so its rate of fall (20 N/s) marks the slip.

    Parameters
    ----------
    force_states : array_like of str, shape (n_frames,)
        Names from ``FORCE_STATES``.
    n_digits : int
        Digits (channels).

    Returns
    -------
    numpy.ndarray, shape (n_frames, n_digits)
        Pressure, N.
    """
    states = [str(s) for s in np.asarray(force_states)]
    p = np.array([PRESSURE_LEVELS_N.get(s, 0.0) for s in states])
    run = 0
    for i, s in enumerate(states):
        run = run + 1 if s == "slipping" else 0
        if run:
            p[i] = PRESSURE_LEVELS_N["gripping"] - 1.0 - ((run - 1) % 4)
    return np.repeat(p[:, None], n_digits, axis=1)


class TrialPublisher:
    """Publish a stored trial as LSL outlets (what ``shared-control stream`` runs).

    Outlets, named ``PREFIX`` + ``EMG``, ``ACC``, ``ForceState``, ``Pressure`` and ``Truth``:

    - EMG (type ``EMG``, double): the raw EMG at the trial's ``raw_rate_hz`` when it has one
      and ``raw`` is true, else the MAV frames at the frame rate (description
      ``shared_control/content`` = ``raw`` or ``mav``);
    - ACC (type ``Accelerometer``, g): the raw accelerometer at the raw rate, else the frames;
    - ForceState (type ``ForceState``, int32, frame rate): the index in ``FORCE_STATES`` of the
      trial's force state;
    - Pressure (type ``Pressure``, 5 digits, N, frame rate): :func:`pressure_of` the force states;
    - Truth (type ``Markers``, text, frame rate): ``"ADL SUBTASK"``, the trial's labels.

    Timestamps are ``start + k / rate`` on the LSL clock, whatever the pace of publishing.

    Parameters
    ----------
    trial : Trial
        The recording.
    prefix : str
        Prefix of the outlet names.
    raw : bool
        Publish the raw signals when the trial has them.
    """

    def __init__(self, trial: Any, prefix: str = "sc", raw: bool = True) -> None:
        import pylsl

        self.trial = trial
        rate = float(trial.frame_rate_hz)
        self.period_s = 1.0 / rate
        self.raw = bool(raw and trial.raw_emg is not None and trial.raw_rate_hz is not None)
        self.rate_hz = float(trial.raw_rate_hz) if self.raw else rate
        n_emg = trial.emg.shape[1]
        sid = f"shared-control:{trial.id}"

        def outlet(kind: str, typ: str, n: int, srate: float, fmt: Any, unit: str,
                   content: str) -> Any:
            info = pylsl.StreamInfo(prefix + kind, typ, n, srate, fmt, f"{sid}:{kind}")
            chans = info.desc().append_child("channels")
            for c in range(n):
                ch = chans.append_child("channel")
                ch.append_child_value("label", f"{kind.lower()}{c}")
                ch.append_child_value("unit", unit)
            info.desc().append_child("shared_control").append_child_value("content", content)
            return pylsl.StreamOutlet(info, chunk_size=0, max_buffered=360)

        content = "raw" if self.raw else "mav"
        self.emg = outlet("EMG", "EMG", n_emg, self.rate_hz, pylsl.cf_double64, "mV", content)
        self.acc = outlet("ACC", "Accelerometer", trial.acc.shape[1], self.rate_hz,
                          pylsl.cf_double64, "g", content)
        self.force = outlet("ForceState", "ForceState", 1, rate, pylsl.cf_int32, "",
                            "force_state")
        self.pressure = outlet("Pressure", "Pressure", 5, rate, pylsl.cf_double64, "N",
                               "pressure")
        info = pylsl.StreamInfo(prefix + "Truth", "Markers", 1, rate, pylsl.cf_string,
                                f"{sid}:Truth")
        info.desc().append_child("shared_control").append_child_value("content", "truth")
        self.truth = pylsl.StreamOutlet(info, chunk_size=0, max_buffered=360)
        self.outlets = (self.emg, self.acc, self.force, self.pressure, self.truth)
        self._truth = [f"{trial.adl} {s}" for s in trial.subtask]
        self._states = np.array([FORCE_STATES.index(str(s)) for s in trial.force_state],
                                dtype=np.int32)
        self._pressure = pressure_of(trial.force_state)

    def wait_for_consumers(self, timeout_s: float, outlets: tuple[Any, ...] | None = None) -> bool:
        """Wait until every outlet in ``outlets`` (default: EMG and ACC) has a consumer."""
        deadline = time.monotonic() + timeout_s
        for o in outlets or (self.emg, self.acc):
            if not o.wait_for_consumers(max(0.0, deadline - time.monotonic())):
                return False
        return True

    def publish(self, realtime: bool = False, max_frames: int | None = None,
                on_frame: Callable[[int], None] | None = None, start_s: float | None = None,
                stop: Callable[[], bool] | None = None) -> int:
        """Push the trial frame by frame.

        Parameters
        ----------
        realtime : bool
            Pace the frames on the LSL clock; otherwise push as fast as possible (the
            timestamps are the same).
        max_frames : int, optional
            Stop after this many frames.
        on_frame : callable, optional
            Called with each frame index after it was pushed.
        start_s : float, optional
            LSL time of the first sample (default: now + 0.1 s).
        stop : callable, optional
            Checked before each frame; publishing ends when it returns true.

        Returns
        -------
        int
            Frames published.
        """
        import pylsl

        t = self.trial
        n = t.n_frames if max_frames is None else min(t.n_frames, int(max_frames))
        start = pylsl.local_clock() + 0.1 if start_s is None else float(start_s)
        per = round(self.rate_hz * self.period_s)
        for k in range(n):
            if stop is not None and stop():
                return k
            t_frame = start + k * self.period_s
            if realtime:
                delay = t_frame + self.period_s - pylsl.local_clock()
                if delay > 0:
                    time.sleep(delay)
            self.truth.push_sample([self._truth[k]], t_frame)
            self.force.push_sample([int(self._states[k])], t_frame)
            self.pressure.push_sample(self._pressure[k].tolist(), t_frame)
            if self.raw:
                # one chunk per frame, as amplifiers send them; LSL stamps the earlier samples
                # of a chunk back from the last one at the nominal rate
                rows = slice(k * per, (k + 1) * per)
                last = start + ((k + 1) * per - 1) / self.rate_hz
                self.acc.push_chunk(t.raw_acc[rows].tolist(), last)
                self.emg.push_chunk(t.raw_emg[rows].tolist(), last)
            else:
                self.acc.push_sample(t.acc[k].tolist(), t_frame)
                self.emg.push_sample(t.emg[k].tolist(), t_frame)
            if on_frame is not None:
                on_frame(k)
        return n
