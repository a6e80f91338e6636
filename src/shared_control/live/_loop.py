"""The live loop: input streams -> frames -> ``ControllerSession.step`` -> hand, recorded.

Each turn pulls whatever every inlet has (never waiting on one), records the samples, cuts the
frames that are ready (:class:`~shared_control.live.FrameAssembler`) and steps each through the
session, in frame order, with ``timestamp_s = frame index / frame rate`` on the LSL grid; the
decision goes to the hand, the recording and the view. Faults:

- a stream that stops: when no frame has been stepped for ``stall_s`` (default: the
  controller's held-frame limit, ``max_held_frames`` frames) the hand gets the safe actuation,
  and again every frame period until frames come back; the session then sees the gap in the
  timestamps (``missing_frames``) and holds the safe actuation until its windows are good again;
- a clock that jumps back: the frame grid moves on by more than a window, so the session starts
  its windows afresh (``bad_timestamp``, then ``warming_up``);
- NaN samples: the frame goes to the session as it is (``nan_emg`` / ``nan_acc``, safe);
- a hand that stops answering: counted and reported; the loop goes on (the ROB0142 driver
  reconnects and commands the safe posture first);
- a stop request (SIGTERM, Ctrl-C): the loop ends, the hand gets the safe posture, the
  recording is closed.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shared_control.live._frames import Frame, FrameAssembler

__all__ = ["LiveOptions", "LiveRunner", "LiveSummary"]


@dataclass
class LiveOptions:
    """Settings of the live loop.

    Attributes
    ----------
    max_lag_s : float
        Wall-clock seconds the accelerometer or force stream may lag behind the EMG before a
        frame is stepped without it (0.25).
    stall_s : float or None
        Seconds without a stepped frame after which the hand gets the safe actuation (None:
        the controller's ``max_held_frames`` periods, 0.5 s by default).
    idle_exit_s : float or None
        End the session when no sample has arrived for this long (None: run until stopped).
    max_frames : int or None
        End the session after this many frames.
    default_force_state : str
        The force state when neither a force stream nor the hand gives one.
    poll_s : float
        Pause between turns that found no data, seconds.
    """

    max_lag_s: float = 0.25
    stall_s: float | None = None
    idle_exit_s: float | None = None
    max_frames: int | None = None
    default_force_state: str = "no_contact"
    poll_s: float = 0.0005


@dataclass
class LiveSummary:
    """What a session did.

    Attributes
    ----------
    n_frames : int
        Frames stepped.
    n_safe : int
        Decisions with the safe actuation.
    stalls : int
        Times the streams stalled.
    clock_jumps : int
        Times a clock went back.
    hand_errors : int
        Failed exchanges with the hand.
    decide_ms : numpy.ndarray
        Per frame: from the pull of the frame's last EMG sample to the decision, ms.
    step_ms : numpy.ndarray
        Per frame: the ``step`` call alone, ms.
    stopped_by : str
        ``"stop"`` (a signal), ``"idle"``, ``"max_frames"``.
    decisions : list of Decision
        Every decision (kept when ``keep_decisions``).
    """

    n_frames: int = 0
    n_safe: int = 0
    stalls: int = 0
    clock_jumps: int = 0
    hand_errors: int = 0
    decide_ms: np.ndarray = field(default_factory=lambda: np.empty(0))
    step_ms: np.ndarray = field(default_factory=lambda: np.empty(0))
    stopped_by: str = ""
    decisions: list[Any] = field(default_factory=list)


class LiveRunner:
    """Drives one live session.

    Parameters
    ----------
    controller : SharedController
        The fitted controller (a new session is started).
    streams : dict of str to InputStream
        ``"emg"``, ``"acc"`` and optionally ``"force"``, opened and checked.
    hand : object
        A hand of :mod:`shared_control.live._hands` (``send``, ``safe``, ``force_state``,
        ``close``).
    recorder : Recorder, optional
        Records the streams, frames and decisions.
    view : object, optional
        ``view.frame(frame, decision, force_state)`` after every step.
    options : LiveOptions, optional
    force_estimator : callable, optional
        For a pressure stream: pressure (n_digits,) -> force state.
    log : callable, optional
        ``log(message)`` for events (standard error by default).
    keep_decisions : bool
        Keep every decision in the summary.
    truth : MarkerStream, optional
        Labels of the frames (``"ADL SUBTASK"``, one per frame), shown by the view and
        printed beside the decisions.
    """

    def __init__(self, controller: Any, streams: dict[str, Any], hand: Any,
                 recorder: Any = None, view: Any = None, options: LiveOptions | None = None,
                 force_estimator: Callable[[np.ndarray], str] | None = None,
                 log: Callable[[str], None] | None = None, keep_decisions: bool = False,
                 truth: Any = None) -> None:
        self.controller, self.streams, self.hand = controller, streams, hand
        self.recorder, self.view = recorder, view
        self.options = options or LiveOptions()
        self.log = log or (lambda m: print(m, file=sys.stderr, flush=True))
        self.keep = keep_decisions
        rate = float(controller.frame_rate_hz_)
        self.period_s = 1.0 / rate
        self.safe_actuation = controller.profile.safe_actuation
        o = self.options
        self.stall_s = (o.stall_s if o.stall_s is not None
                        else max(1, int(controller.max_held_frames)) * self.period_s)
        force = streams.get("force")
        self.force_role = None if force is None else getattr(force, "force_role", "force_state")
        self.assembler = FrameAssembler(
            streams["emg"].layout("emg"), streams["acc"].layout("acc"),
            None if force is None else force.layout(self.force_role), rate,
            max_lag_s=o.max_lag_s, force_estimator=force_estimator,
            jump_gap_frames=int(controller.window_frames) + 1)
        self.session = controller.session()
        self.truth = truth
        self._truth_early: list[tuple[str, float]] = []
        self._truth_at: dict[int, str] = {}
        self.marker: str | None = None  # the latest label of the truth / marker stream
        self.summary = LiveSummary()
        self._decide: list[float] = []
        self._step: list[float] = []
        self._t_start = time.perf_counter()

    def _event(self, text: str) -> None:
        self.log(text)
        if self.recorder is not None:
            self.recorder.event(time.perf_counter() - self._t_start, text)

    def on_hand_error(self, text: str) -> None:
        """Report a hand failure or recovery (the hands call it from their thread)."""
        self.log(f"hand: {text}")

    def step_frame(self, fr: Frame) -> Any:
        """Step one frame through the session and send the decision to the hand."""
        fs = fr.force_state
        if fs is None:
            fs = self.hand.force_state() or self.options.default_force_state
        ts = fr.index * self.period_s
        t0 = time.perf_counter()
        d = self.session.step(fr.emg, fr.acc, fs, timestamp_s=ts)
        t1 = time.perf_counter()
        label = None
        if self.truth is not None:
            label = self._truth_at.pop(fr.index, None)
            if label is not None:
                self.marker = label  # a marker labels the frames until the next one
            for k in [k for k in self._truth_at if k < fr.index]:
                del self._truth_at[k]
            if hasattr(self.hand, "truth"):
                self.hand.truth = label
        self.hand.send(d.actuation, d)
        self._step.append((t1 - t0) * 1000.0)
        self._decide.append((t1 - fr.arrived_s) * 1000.0)
        s = self.summary
        s.n_frames += 1
        s.n_safe += bool(d.safe)
        if self.keep:
            s.decisions.append(d)
        if self.recorder is not None:
            self.recorder.add_frame(fr, fr.emg, fr.acc, fs, ts, d, marker=self.marker)
        if self.view is not None:
            self.view.frame(fr, d, fs, truth=label)
        return d

    def _pull_truth(self) -> None:
        a = self.assembler
        markers = self.truth.pull()
        if a.t0 is None:
            self._truth_early.extend(markers)
            return
        markers, self._truth_early = self._truth_early + markers, []
        for text, t in markers:
            k = round((t - a.t0) / self.period_s)
            if k >= a.next_frame and len(self._truth_at) < 10_000:
                self._truth_at[k] = text

    def run(self, stop: Callable[[], bool] = lambda: False) -> LiveSummary:
        """Run until ``stop()`` is true, the streams go idle or ``max_frames`` were stepped.

        The hand gets the safe actuation first, and at the end (whatever ends the loop); the
        recording is flushed and closed by the caller (:meth:`close`).
        """
        o = self.options
        s = self.summary
        self.hand.safe(self.safe_actuation)
        last_frame = time.perf_counter()
        last_safe = 0.0
        stalled = False
        stall_start = last_frame
        n_jumps = 0
        roles = list(self.streams)
        while True:
            if stop():
                s.stopped_by = "stop"
                break
            now = time.perf_counter()
            got = False
            for role in roles:
                x, t = self.streams[role].pull()
                if len(t):
                    got = True
                    if self.recorder is not None:
                        self.recorder.add_samples(role, x, t)
                    self.assembler.add(role, x, t, now)
            if self.truth is not None:
                self._pull_truth()
            if len(self.assembler.jumps) > n_jumps:
                for j in self.assembler.jumps[n_jumps:]:
                    s.clock_jumps += 1
                    self._event(f"clock of the {j.stream} stream went back {j.back_s:.3f} s: "
                                f"frames start again at frame {j.frame}")
                n_jumps = len(self.assembler.jumps)
            frames = self.assembler.ready(time.perf_counter())
            for fr in frames:
                self.step_frame(fr)
            now = time.perf_counter()
            if frames:
                last_frame = now
                if stalled:
                    stalled = False
                    self._event(f"streams back after {now - stall_start:.2f} s")
            elif s.n_frames and now - last_frame > self.stall_s:
                if not stalled:
                    stalled, stall_start = True, last_frame
                    s.stalls += 1
                    self._event(f"no frame for {self.stall_s * 1000:.0f} ms: the hand gets the "
                                f"safe actuation ({self.safe_actuation})")
                if now - last_safe >= self.period_s:
                    self.hand.safe(self.safe_actuation)
                    last_safe = now
            if o.max_frames is not None and s.n_frames >= o.max_frames:
                s.stopped_by = "max_frames"
                break
            if o.idle_exit_s is not None:
                newest = max(st.last_arrival_s for st in self.streams.values())
                if now - newest > o.idle_exit_s:
                    s.stopped_by = "idle"
                    break
            if self.recorder is not None:
                self.recorder.maybe_flush()
            if not got:
                time.sleep(o.poll_s)
        s.decide_ms = np.asarray(self._decide)
        s.step_ms = np.asarray(self._step)
        s.hand_errors = int(getattr(self.hand, "errors", 0))
        return s

    def close(self) -> None:
        """Send the safe posture, close the hand, the recording, the view and the streams."""
        try:
            self.hand.safe(self.safe_actuation)
        finally:
            try:
                self.hand.close()
            finally:
                try:
                    if self.recorder is not None:
                        self.recorder.close()
                finally:
                    if self.view is not None:
                        self.view.close()
                    for st in self.streams.values():
                        st.close()
                    if self.truth is not None:
                        self.truth.close()
