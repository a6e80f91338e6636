"""Cutting timestamped sample streams into the controller's frames.

Every stream's samples are placed on one frame grid by their LSL timestamps, never by the time
they arrive: frame ``k`` holds the samples whose timestamp ``t`` gives
``floor((t - t0) / period + slack) == k``, where ``t0`` is the timestamp of the first EMG
sample and ``slack`` is half of the stream's own sample period in frames (so jitter of less
than half a sample never moves a sample to another frame, and a late chunk moves nothing).

What a frame of each stream becomes:

- EMG: raw samples become the 50 ms MAV frame through :func:`shared_control.data.mav`, the
  front end of the offline recordings; a stream at the frame rate already carries MAV frames
  and is taken as it is;
- accelerometer: the mean of the frame's samples (g);
- force: the force state of the frame's last sample, held until the next one (a force-state
  stream), or the estimator's state after the frame's mean pressure (a pressure stream).

A frame is ready when its EMG is complete (the expected number of samples, or a sample of a
later frame arrived) and every other stream is complete too, or has delivered nothing for
``max_lag_s`` of wall-clock time since the EMG completed, or is more than
``max_behind_frames`` behind (then its part is missing: NaN accelerometer, the last force
state). A stream that is late but still delivering is waited for.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from shared_control.data import FORCE_STATES, mav

__all__ = ["ClockJump", "Frame", "FrameAssembler", "StreamLayout"]

#: How far back (frame periods) a timestamp may go before it counts as a clock jump.
JUMP_BACK_FRAMES = 1.0


@dataclass(frozen=True)
class StreamLayout:
    """How one input stream maps onto frames.

    Attributes
    ----------
    role : {"emg", "acc", "force_state", "pressure"}
        What the stream carries.
    n_channels : int
        Channels of each sample.
    rate_hz : float
        Nominal sampling rate, Hz (> 0).
    """

    role: str
    n_channels: int
    rate_hz: float

    def per_frame(self, period_s: float) -> float:
        """Samples per frame at the nominal rate."""
        return self.rate_hz * period_s

    def expected(self, period_s: float) -> int | None:
        """Samples that complete a frame, or None when the rate gives no whole number."""
        n = self.per_frame(period_s)
        return round(n) if n >= 1 and abs(n - round(n)) < 1e-6 else None


@dataclass(frozen=True)
class ClockJump:
    """A timestamp of ``stream`` went back by ``back_s`` seconds; the grid was moved."""

    stream: str
    back_s: float
    frame: int


@dataclass
class Frame:
    """One frame ready for :meth:`ControllerSession.step`.

    Attributes
    ----------
    index : int
        Position on the frame grid (0 at the first EMG sample; jumps after a gap).
    emg : numpy.ndarray, shape (n_channels,)
        MAV EMG of the frame (NaN where a sample was not finite).
    acc : numpy.ndarray, shape (3,)
        Mean accelerometer of the frame, g (NaN when missing).
    force_state : str or None
        From the force stream (None without one).
    pressure : numpy.ndarray or None
        Mean fingertip pressure of the frame per digit, N (pressure streams only).
    lsl_time_s : float
        LSL time stamped on the frame's first EMG sample, seconds.
    arrived_s : float
        Wall-clock time (``time.perf_counter``) when the frame's last EMG sample was pulled.
    n_emg_samples : int
        Raw samples that made the frame (1 for a MAV stream).
    missing : tuple of str
        Streams that had not delivered this frame when it was cut.
    """

    index: int
    emg: np.ndarray
    acc: np.ndarray
    force_state: str | None
    pressure: np.ndarray | None
    lsl_time_s: float
    arrived_s: float
    n_emg_samples: int
    missing: tuple[str, ...] = ()


@dataclass
class _Pending:
    samples: list[np.ndarray] = field(default_factory=list)
    count: int = 0
    t_first: float = math.nan  # LSL time of the first sample (as stamped, unshifted), s


class _Lane:
    """The samples of one stream waiting to be cut into frames."""

    def __init__(self, layout: StreamLayout, period_s: float) -> None:
        self.layout = layout
        self.expected = layout.expected(period_s)
        self.slack = 0.5 / layout.per_frame(period_s)
        self.pending: dict[int, _Pending] = {}
        self.newest_frame = -1  # the newest frame a sample was placed in
        self.last_t: float | None = None
        self.arrived: dict[int, float] = {}
        self.last_pull_s = -math.inf  # wall time of the newest chunk with samples
        self.shift = 0.0  # added to the timestamps after clock jumps back, seconds

    def complete(self, k: int) -> bool:
        if self.newest_frame > k:
            return True
        p = self.pending.get(k)
        return p is not None and self.expected is not None and p.count >= self.expected


class FrameAssembler:
    """Turns timestamped chunks of the input streams into frames, in order.

    Parameters
    ----------
    emg, acc : StreamLayout
        The EMG and accelerometer streams.
    force : StreamLayout, optional
        The force-state or pressure stream.
    frame_rate_hz : float
        The model's frame rate, Hz (20: 50 ms frames).
    max_lag_s : float
        Wall-clock seconds the accelerometer or force stream may lag behind a complete EMG
        frame before the frame is cut without it.
    force_estimator : callable, optional
        ``estimator(pressure (n_digits,)) -> force state`` for a pressure stream (called once
        per frame, in frame order).
    jump_gap_frames : int
        After a clock jump back, the stream's timestamps are shifted so that it continues
        this many frames after its last sample: the controller sees a gap longer than its
        window and starts its windows again.
    max_behind_frames : int
        A stream that still delivers is waited for while it is at most this many frames
        behind the EMG (a stream further behind, or silent for ``max_lag_s``, is missing).
    """

    def __init__(self, emg: StreamLayout, acc: StreamLayout, force: StreamLayout | None,
                 frame_rate_hz: float, max_lag_s: float = 0.25,
                 force_estimator: Callable[[np.ndarray], str] | None = None,
                 jump_gap_frames: int = 101, max_behind_frames: int = 200) -> None:
        self.period_s = 1.0 / float(frame_rate_hz)
        self.max_lag_s = float(max_lag_s)
        if emg.expected(self.period_s) is None:
            raise ValueError(f"EMG at {emg.rate_hz:g} Hz gives no whole number of samples per "
                             f"{self.period_s * 1000:g} ms frame")
        self.emg_is_mav = emg.expected(self.period_s) == 1
        self.emg_rate_hz = float(emg.rate_hz)
        self.lanes = {"emg": _Lane(emg, self.period_s), "acc": _Lane(acc, self.period_s)}
        if force is not None:
            self.lanes["force"] = _Lane(force, self.period_s)
        self.force_role = None if force is None else force.role
        if self.force_role == "pressure" and force_estimator is None:
            raise ValueError("a pressure stream needs a force_estimator")
        self.force_estimator = force_estimator
        self.jump_gap_frames = int(jump_gap_frames)
        self.max_behind_frames = int(max_behind_frames)
        self.t0: float | None = None
        self.next_frame = 0  # the next frame to cut
        self.emg_done_at: dict[int, float] = {}  # wall time the EMG of a frame completed
        self.force_state: str | None = None
        self.jumps: list[ClockJump] = []
        self._early: list[tuple[str, np.ndarray, float, float]] = []

    # ------------------------------------------------------------------ input
    def frame_of(self, t: float, lane: _Lane) -> int:
        """The frame of a sample at LSL time ``t`` on ``lane``."""
        assert self.t0 is not None
        return math.floor((t - self.t0) / self.period_s + lane.slack)

    def add(self, role: str, samples: np.ndarray, times: np.ndarray, now_s: float) -> None:
        """Add a chunk of stream ``role`` (``"emg"``, ``"acc"``, ``"force"``).

        Parameters
        ----------
        role : str
            The stream.
        samples : numpy.ndarray, shape (n, n_channels)
            The samples (any numeric values; NaN is kept and becomes a bad frame).
        times : numpy.ndarray, shape (n,)
            Their LSL timestamps, seconds.
        now_s : float
            Wall-clock time of the pull (``time.perf_counter``), seconds.
        """
        lane = self.lanes[role]
        x = np.asarray(samples, dtype=np.float64).reshape(len(times), -1)
        if len(times):
            lane.last_pull_s = now_s
        for row, t in zip(x, np.asarray(times, dtype=np.float64), strict=True):
            if not math.isfinite(t):
                continue
            if self.t0 is None:
                if role != "emg":
                    # the grid starts at the first EMG sample: keep earlier ones until then
                    if len(self._early) < 100_000:
                        self._early.append((role, row, t, now_s))
                    continue
                self.t0 = t
                self._place(role, row, t, now_s)
                early, self._early = self._early, []
                for r, rw, tt, nn in early:  # those before the first EMG sample are dropped
                    self._place(r, rw, tt, nn)
                continue
            self._place(role, row, t, now_s)

    def _place(self, role: str, row: np.ndarray, t: float, now_s: float) -> None:
        lane = self.lanes[role]
        stamped = t
        t += lane.shift
        if lane.last_t is not None and t < lane.last_t - JUMP_BACK_FRAMES * self.period_s:
            # the clock went back: this stream continues after a gap longer than the window,
            # so the controller starts its windows again; frames cut so far stay as they are
            back = lane.last_t - t
            step = back + 1.0 / lane.layout.rate_hz + self.jump_gap_frames * self.period_s
            lane.shift += step
            t += step
            self.jumps.append(ClockJump(role, back, self.frame_of(t, lane)))
        lane.last_t = t if lane.last_t is None else max(lane.last_t, t)
        k = self.frame_of(t, lane)
        if k < self.next_frame:
            return  # the frame was cut already (a sample later than max_lag_s)
        if (role != "emg" and k not in lane.pending
                and len(lane.pending) >= 4 * self.max_behind_frames):
            del lane.pending[min(lane.pending)]  # a stream far ahead of a silent EMG: bounded
        p = lane.pending.setdefault(k, _Pending())
        if not p.count:
            p.t_first = stamped
        p.samples.append(row)
        p.count += 1
        lane.newest_frame = max(lane.newest_frame, k)
        if role == "emg":
            lane.arrived[k] = now_s
            if lane.complete(k):
                self.emg_done_at.setdefault(k, now_s)
            # a sample of frame k completes every earlier frame with EMG
            for j in [j for j in lane.pending if j < k and j not in self.emg_done_at]:
                self.emg_done_at[j] = now_s

    # ------------------------------------------------------------------ output
    def ready(self, now_s: float) -> list[Frame]:
        """The frames that can be cut now, in order (missing EMG frames are skipped)."""
        out: list[Frame] = []
        emg = self.lanes["emg"]
        while True:
            if not emg.pending:
                return out
            k = min(emg.pending)
            if k > self.next_frame:
                self.next_frame = k  # frames without EMG are missing: the controller sees a gap
            done = self.emg_done_at.get(k)
            if done is None:
                return out
            missing = []
            for role in ("acc", "force"):
                lane = self.lanes.get(role)
                if lane is None or lane.complete(k):
                    continue
                flowing = (now_s - lane.last_pull_s < self.max_lag_s
                           and k - lane.newest_frame <= self.max_behind_frames)
                if now_s - done < self.max_lag_s or flowing:
                    return out  # the stream is late but still delivering: wait for it
                missing.append(role)
            out.append(self._cut(k, tuple(missing)))

    def _cut(self, k: int, missing: tuple[str, ...]) -> Frame:
        emg_lane = self.lanes["emg"]
        p = emg_lane.pending.pop(k)
        raw = np.vstack(p.samples)
        if self.emg_is_mav:
            emg = raw[-1]
        elif np.isfinite(raw).all():
            # the offline front end; a frame short of samples is the MAV of those it has
            emg = mav(raw, fs=raw.shape[0] * self.emg_rate_hz / emg_lane.expected,
                      window_s=self.period_s)[0]
        else:
            emg = np.full(raw.shape[1], np.nan)
        arrived = emg_lane.arrived.pop(k, math.nan)
        self.emg_done_at.pop(k, None)
        acc_lane = self.lanes["acc"]
        a = acc_lane.pending.pop(k, None)
        acc = (np.vstack(a.samples).mean(axis=0) if a is not None
               else np.full(acc_lane.layout.n_channels, np.nan))
        pressure = None
        lane = self.lanes.get("force")
        if lane is not None:
            f = lane.pending.pop(k, None)
            if self.force_role == "pressure":
                if f is not None:
                    pressure = np.vstack(f.samples).mean(axis=0)
                    assert self.force_estimator is not None
                    self.force_state = self.force_estimator(pressure)
            elif f is not None:
                v = f.samples[-1][0]
                i = int(v) if math.isfinite(v) and float(v).is_integer() else -1
                self.force_state = FORCE_STATES[i] if 0 <= i < len(FORCE_STATES) else "invalid"
        for ln in self.lanes.values():  # drop what is older than the frame (late samples)
            for j in [j for j in ln.pending if j <= k]:
                del ln.pending[j]
        self.next_frame = k + 1
        return Frame(k, emg, acc, self.force_state, pressure, p.t_first, arrived, raw.shape[0],
                     missing)
