"""One stream through a fitted controller: everything that changes from frame to frame.

A :class:`ControllerSession` is what :meth:`SharedController.session` hands out. The fitted
controller holds the parameters and the layers and is never written by a session, so several
sessions (two hands, a replay beside a live stream) run on one model without disturbing each
other. One frame goes through :meth:`ControllerSession.step` in order:

1. **ingest**: the timestamp (a repeated one drops the frame, a gap fills the windows with the
   last good frame), the sensor frames (shape, finiteness, plausibility) and the force state;
2. **push**: the frame goes into the EMG window, the accelerometer ring and the streams of the
   current ADL's classifiers;
3. **schedule**: which heavy work this frame runs (``Schedule``): an ADL recognition, the change
   watch, the EMG indicator, a sub-task classification, or nothing;
4. **recognise and track**: the ADL tracker folds in a recognition, the sub-task tracker a
   classification (with the force, EMG and recent-motion evidence it weighs);
5. **decide**: the tracked (ADL, sub-task) and the force state give layer 3's actuation, which
   the confidence thresholds, the fail-safe rule and the actuation policy turn into what is
   sent (:class:`Decision`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shared_control.control._buffer import RingBuffer
from shared_control.control._decision import WARNINGS, Decision
from shared_control.control._schedule import Schedule
from shared_control.control._sensors import as_frame, as_timestamp
from shared_control.control._streams import AdlStreams
from shared_control.control._trackers import AdlView, Timing
from shared_control.control._windows import HELD_STATES, HOLD_CONFIRM_FRAMES
from shared_control.data import FORCE_STATES

__all__ = ["ControllerSession", "StreamPlan"]

_N_ACC = 3


class StreamPlan:
    """What every session of one fit reads: the layers, the parameters and the caches.

    Built by the controller when it is fitted, loaded or adapted, and retired when it is
    replaced; written only through its caches (pure functions of the fit).
    """

    def __init__(self, controller) -> None:
        c = controller
        layers = self.layers = c.layers_
        prof = self.profile = c.profile
        self.retired = False
        self.adls = tuple(layers.adls)
        self.subtasks = {adl: tuple(prof.subtasks(adl)) for adl in self.adls}
        self.force_states = frozenset(FORCE_STATES)
        self.n_emg_channels = int(layers.n_emg_channels)
        self.thresholds = dict(c.thresholds_)
        self.adl_tracker, self.subtask_tracker = c.adl_tracker_, c.subtask_tracker_
        self.sensor_check, self.actuation_policy = c.sensor_check_, c.actuation_policy_
        self.window_frames = int(c.window_frames)
        self.max_held_frames = int(c.max_held_frames)
        self.subtask_every = int(c.subtask_every_frames)
        self.adl_every = int(c.adl_every_frames)
        self.refill_frames = int(c.refill_frames)
        self.period_s = 1.0 / float(layers.frame_rate_hz)
        w0 = self.window_frames if c.warmup_frames is None else int(c.warmup_frames)
        # The EMG encoder needs at least one n-gram before it can answer.
        warmup = max(w0, int(layers.min_emg_frames))
        self.schedule = Schedule(warmup, self.window_frames, self.subtask_every, self.adl_every)
        self.sub_window = min(int(layers.subtask_window_frames), self.window_frames)
        self.timing = Timing(self.subtask_every, self.window_frames, self.sub_window,
                             self.adl_every)
        # The first sub-tasks of each ADL give the policy its start actuation.
        self.initial = {a: layers.initial(a) for a in self.adls}
        # What is sent: a pure function of each frame's decision (no stream state).
        self.policy = self.actuation_policy.start(prof, self.adls, self.initial,
                                                  self.thresholds)
        self.opening = self.policy.opening
        ranges = layers.sensor_ranges()
        self.rest_level = None if ranges is None else ranges.emg_rest_level
        self.rest_watch = c.rest_watch_
        k = layers.emg_subtask_frames()
        self.newest_frames = int(k or 0)
        self.has_emg_subtask = bool(k)
        # Recall is a pure function of three small discrete inputs: tabulate it, so the stream
        # never pays for an HDC query (and latency does not depend on the input history).
        self._recall: dict[tuple[str, str, str], tuple[str, float]] = {}
        self._views: dict[str, AdlView] = {}

    def recall(self, adl: str, subtask: str, fs: str) -> tuple[str, float]:
        """Layer 3's actuation and confidence for ``(adl, subtask, fs)`` (tabulated)."""
        key = (adl, subtask, fs)
        hit = self._recall.get(key)
        if hit is None:
            act, conf = self.layers.recall(adl, subtask, fs)
            hit = self._recall[key] = (str(act), float(conf))
        return hit

    def view(self, adl: str) -> AdlView:
        """What the sub-task tracker needs of ``adl``'s layers, with its let-go sub-tasks."""
        if adl not in self._views:
            self._views[adl] = AdlView.from_layers(self.layers, adl, self.subtasks[adl],
                                                   self.profile, self.opening)
        return self._views[adl]

    def retire(self) -> None:
        """The controller was refitted or adapted: its sessions stop."""
        self.retired = True


class ControllerSession:
    """The stream state of one user's session on a fitted :class:`SharedController`.

    Made by :meth:`SharedController.session`; do not build it directly. A session made before
    the controller was refitted or adapted refuses to step (start a new one).

    Attributes
    ----------
    controller : SharedController
        The fitted controller it streams through (read, never written).
    n_frames : int
        Frames stepped since the session started or was reset.
    """

    def __init__(self, controller, plan: StreamPlan) -> None:
        self.controller = controller
        p = self._plan = plan
        layers = p.layers
        self._emg = layers.emg_stream(p.window_frames)
        self._emg_min = int(self._emg.min_frames)
        self._sensors = p.sensor_check.start(layers.sensor_ranges())
        self._acc = RingBuffer(p.window_frames, _N_ACC)
        n = p.newest_frames
        # The newest frames (acc, EMG, force index) for the EMG sub-task model, when the
        # layers have one.
        self._newest = RingBuffer(n, _N_ACC + p.n_emg_channels + 1) if n else None
        self._newest_frame = np.zeros(_N_ACC + p.n_emg_channels + 1)
        # The sub-task and recent-motion classifiers fed frame by frame (exact; a query then
        # costs a fraction of a whole-window transform).
        self._streams = AdlStreams(layers, p.adls, p.subtask_every, p.sub_window)
        # The accelerometer ADL classifier runs on every full window's ADL frame: fed every
        # frame too, so that frame pays only for the newest positions.
        self._acc_adl_stream = layers.acc_adl_stream(p.adl_every)
        self._rest = p.rest_watch.start(p.rest_level)
        self.reset()

    @property
    def n_frames(self) -> int:
        return self._frame

    @property
    def last_timestamp_s(self) -> float | None:
        """The newest timestamp the session accepted (None before any, and after
        :meth:`reset`)."""
        return self._last_ts

    # ------------------------------------------------------------------ stream state
    def reset(self) -> None:
        """Start a new stream: empty windows, no ADL, no sub-task, frame index 0."""
        self._frame = 0
        self._force: int | None = None
        self._last_ts: float | None = None
        self._jump: float | None = None  # a forward jump of the clock not yet confirmed
        # The hand's grip since the stream started (kept through a restart of the windows).
        self._hold_frames = 0
        self._held_ever = False
        self._warnings: list[str] = []
        self._dead: np.ndarray | None = None
        self._levels: np.ndarray | None = None
        self._sensors.reset()
        if self._rest is not None:
            self._rest.reset()
        self._restart_windows()

    def _restart_windows(self) -> None:
        self._n_pushed = self._emg_n = 0
        self._emg.reset()
        self._acc.clear()
        if self._newest is not None:
            self._newest.clear()
        self._good_emg: np.ndarray | None = None
        self._good_acc: np.ndarray | None = None
        self._adl: str | None = None
        self._adl_conf = 0.0
        self._first_query = 0  # the frame count before which the ADL's classifier waits
        self._adl_run = self._plan.adl_tracker.start(len(self._plan.adls))
        self._run = None  # the sub-task tracker's state in the current ADL
        self._streams.clear()
        if self._acc_adl_stream is not None:
            self._acc_adl_stream.reset()

    @property
    def _holding(self) -> bool:
        """Whether the hand holds an object (a grip confirmed for HOLD_CONFIRM_FRAMES)."""
        return self._hold_frames >= HOLD_CONFIRM_FRAMES

    # ------------------------------------------------------------------ the step
    def step(self, emg_frame, acc_frame, force_state, timestamp_s=None) -> Decision:
        """Consume one frame and decide the actuation.

        Parameters
        ----------
        emg_frame : (n_channels,) array_like
            MAV EMG of one 50 ms frame.
        acc_frame : (3,) array_like
            Accelerometer frame, g.
        force_state : str
            The hand's force state, one of ``FORCE_STATES``.
        timestamp_s : float, optional
            Time of the frame, seconds; enables the stale / missing frame checks.

        Returns
        -------
        Decision
            Never raises on bad sensor data: faults give the safe actuation and a reason.

        Raises
        ------
        RuntimeError
            When the controller was refitted or adapted after this session started.
        """
        if self._plan.retired:
            raise RuntimeError("the controller was refitted or adapted after this session "
                               "started: start a new one with controller.session()")
        frame = self._frame
        self._frame += 1
        faults: list[str] = []
        self._warnings: list[str] = []
        # 1. ingest (a gap is filled before this frame's force state is taken)
        ts, stale = self._clock(timestamp_s, faults)
        emg, acc, fs = self._read(emg_frame, acc_frame, force_state, stale, faults)
        # the levels the rest watch and the EMG sub-task model read: a dropped (dead) channel
        # at its typical level, not at the zero that leaves it out of the HDC encoding
        self._levels = emg if emg is None or self._dead is None else np.where(
            self._dead, self._sensors.typical, emg)
        self._force = None if fs is None else FORCE_STATES.index(fs)
        if not stale:
            self._observe_grip(fs)
            if ts is not None:
                self._last_ts = ts
            if self._rest is not None:
                if self._rest.update(self._levels, fs not in (None, "no_contact")):
                    # what the windows hold was the last activity, and the empty hand at rest
                    # holds nothing: the next activity starts as a stream does
                    self._restart_windows()
                    self._hold_frames, self._held_ever = 0, False
                if self._rest.resting:  # nothing is pushed; a fault still gets the fail-safe
                    self._sensors.observe_rest(self._read_acc)  # the arm's rest posture
                    return (self._decide(frame, faults, fs, ts) if faults
                            else self._warn(self._plan.policy.rest(frame, fs, ts)))
            # 2-4. push, schedule, recognise and track
            if emg is not None and acc is not None:
                self._good_emg, self._good_acc = emg, acc
                self._advance(emg, acc, substituted=False)
            elif self._good_emg is not None:
                # Substitute the last good frame so the windows keep their timing.
                self._advance(self._good_emg if emg is None else emg,
                              self._good_acc if acc is None else acc, substituted=True)
        # 5. decide
        return self._decide(frame, faults, fs, ts)

    # ------------------------------------------------------------------ 1. ingest
    def _clock(self, timestamp_s, faults: list[str]) -> tuple[float | None, bool]:
        """The checked timestamp and whether the frame is stale (to be dropped)."""
        if timestamp_s is None:
            return None, False
        ts = as_timestamp(timestamp_s)
        if ts is None:
            faults.append("bad_timestamp")
            return None, False
        if self._last_ts is not None:
            gap = ts - self._last_ts
            period = self._plan.period_s
            jump, self._jump = self._jump, None
            if gap <= 0.0:
                faults.append("stale_frame")
                return ts, True
            if gap >= (self._plan.window_frames + 1) * period and (
                    jump is None or abs(ts - jump - period) > period):
                # A jump of a whole window or more counts only once the next frame follows
                # it: one bad timestamp costs one frame, not every frame until a reset.
                self._jump = ts
                faults.append("bad_timestamp")
                return None, False
            if gap > 2.0 * period * (1.0 + 1e-6):  # float slack, not jitter
                faults.append("missing_frames")
                missing = round(gap / period) - 1
                if missing >= self._plan.window_frames:
                    # Nothing of the old window survives: start over, hold no stale data.
                    self._restart_windows()
                elif self._good_emg is not None:
                    for _ in range(missing):
                        self._advance(self._good_emg, self._good_acc, substituted=True)
        return ts, False

    def _read(self, emg_frame, acc_frame, force_state, stale: bool,
              faults: list[str]) -> tuple[np.ndarray | None, np.ndarray | None, str | None]:
        """The sensor frames that passed their checks (None where not) and the force state."""
        c = self._plan
        emg, problem = as_frame(emg_frame, c.n_emg_channels)
        self._dead = None
        if emg is None:
            faults.append(f"{problem}_emg")
        elif not stale and (why := self._sensors.emg(emg)):
            found = why.split("+")
            bad = [r for r in found if r not in WARNINGS]
            if bad:
                faults.extend(bad)
                emg = None
            else:
                # a few dead channels: the frame goes on without them (0.0 is the
                # recognizer's missing value, left out of its encoding)
                self._warnings.extend(found)
                self._dead = self._sensors.dead
                emg = np.where(self._dead, 0.0, emg)
        acc, problem = as_frame(acc_frame, _N_ACC)
        self._read_acc = acc  # as read, before its checks (the rest posture reads it)
        if acc is None:
            faults.append(f"{problem}_acc")
        elif not stale and (why := self._sensors.acc(acc)):
            faults.append(why)
            acc = None
        # str.__str__ gives a plain str of any str subclass without calling its own methods
        fs = str.__str__(force_state) if isinstance(force_state, str) else None
        if fs not in c.force_states:
            faults.append("unknown_force_state")
            fs = None
        return emg, acc, fs

    def _observe_grip(self, fs: str | None) -> None:
        self._hold_frames = self._hold_frames + 1 if fs in HELD_STATES else 0
        if self._holding:
            self._held_ever = True
            if self._run is not None:
                self._run.observe_hold(True)

    # ------------------------------------------------------------------ 2-4. one pushed frame
    def _advance(self, emg: np.ndarray, acc: np.ndarray, substituted: bool) -> None:
        """Push one frame into the windows and run the work the schedule gives it."""
        c = self._plan
        schedule = c.schedule
        self._emg.push(emg)
        self._emg_n += 1
        self._acc.push(acc, substituted)
        if self._newest is not None:
            f = self._newest_frame
            f[:_N_ACC] = acc
            f[_N_ACC:-1] = emg if substituted or self._levels is None else self._levels
            f[-1] = -1.0 if self._force is None else self._force
            self._newest.push(f, substituted)
        # An ADL frame does its recognition; the streams prepare their next query later.
        self._streams.push(acc, not schedule.adl_frame(self._n_pushed + 1))
        if self._acc_adl_stream is not None:
            self._acc_adl_stream.push(acc)
        self._n_pushed += 1
        n, m = self._n_pushed, self._emg_n
        if n < schedule.warmup or self._acc.n_held > c.max_held_frames:
            return
        w, every = schedule.window, schedule.every
        on_period = (n - w) % every == 0
        # The ADL: recognised on its frames, and on the partial windows after the change
        # watch restarted the EMG window (recognised as after a reset, but not on the frame
        # after an ADL frame: one frame newer, it would say the same at the cost of the
        # work made ahead for the next classification); between them the tracker watches
        # the last frames for another ADL.
        if (schedule.adl_frame(n) and m >= self._emg_min) or (
                w <= n and 2 * self._emg_min <= m < w and on_period
                and not schedule.adl_frame(n - 1)):
            self._recognise_adl()
        elif w <= m and on_period and self._adl_run.change_seen(self._emg, self._holding):
            self._emg.reset()  # from here on only the frames of what may be a new ADL
            self._emg_n = 0
        if n < w or self._run is None:
            # A partial window (after the warm-up) gives only the ADL, more often than later,
            # so the ADL tracker has settled when the full window arrives. The sub-task
            # classifier waits for a full window (it was trained on full ones).
            return
        # The sub-task, staggered: the EMG indicator on the period, the classifier half a
        # period later and never on an ADL frame (one heavy thing per frame; a skip keeps the
        # streams' schedule and the tracker's clock).
        if on_period and self._run.needs_indicator and m >= self._emg_min:
            self._run.observe_indicator(
                n, self._emg.indicator_states(self._adl, c.subtasks[self._adl]))
        if schedule.classifies(n) and n >= self._first_query:
            self._track_subtask(n)
        elif schedule.classifier_phase(n):
            self._run.skip(n)

    def _recognise_adl(self) -> None:
        c = self._plan
        proba = np.asarray(self._emg.adl_proba(), dtype=np.float64)
        acc = None
        if self._emg_n >= c.window_frames and self._acc_adl_stream is not None:
            # The accelerometer ADL classifier was trained on full windows (and after the
            # change watch restarted the EMG window, the accelerometer's still holds the past).
            acc = self._acc_adl_stream.predict_proba()
        i, conf = self._adl_run.update(proba, acc, self._holding)
        label = c.adls[i]
        if label != self._adl:
            self._start_adl(label)
        self._adl_conf = conf
        if not self._run.started:
            # No classification yet in this ADL: it is in its first sub-task (the DBN's
            # initial distribution), which layer 1 will confirm or correct.
            self._run.assume_first()

    def _start_adl(self, adl: str) -> None:
        c = self._plan
        self._adl = adl
        self._first_query = self._n_pushed + c.refill_frames
        self._run = c.subtask_tracker.start(c.view(adl), c.timing)
        # Since this ADL began: no hold yet if the stream has seen none; unknown if a hold of
        # an earlier ADL (or of this one, recognised late) came before.
        self._run.observe_hold(True if self._holding else None if self._held_ever else False)
        # The first query of the refilled streams comes at the next classification.
        self._streams.switch(adl, self._acc,
                             c.schedule.frames_to_classification(self._n_pushed))

    def _track_subtask(self, n: int) -> None:
        c = self._plan
        run, streams = self._run, self._streams
        extra = {}
        if run.needs_emg and c.has_emg_subtask:
            extra["emg"] = c.layers.emg_subtask_likelihood(
                self._adl, self._newest.window()[:, _N_ACC:-1])
        if run.needs_recent and streams.recent is not None:
            extra["recent"] = streams.recent.predict_proba()
        run.tick(streams.sub.predict_proba(), n, self._force, **extra)

    # ------------------------------------------------------------------ 5. decide
    def _warn(self, d: Decision) -> Decision:
        """``d`` with this frame's warnings (a degraded sensor the controller acts through)
        added to its reason; ``safe`` is unchanged."""
        if not self._warnings:
            return d
        return replace(d, reason="+".join(r for r in (d.reason, *self._warnings) if r))

    def _decide(self, frame: int, faults: list[str], fs: str | None,
                ts: float | None) -> Decision:
        c = self._plan
        if self._n_pushed < c.schedule.warmup:
            faults.append("warming_up")
        elif self._acc.n_held > c.max_held_frames:
            faults.append("degraded_window")
        adl, run = self._adl, self._run
        subs = c.subtasks.get(adl) if adl is not None else None
        current = subs[run.current] if run is not None and run.current is not None else None
        last = subs[run.last] if run is not None and run.last is not None else None
        confs = {"adl": self._adl_conf if adl is not None else 0.0,
                 "subtask": run.sub_conf if current is not None else 0.0,
                 "intent": run.int_conf if current is not None else 0.0}
        return self._warn(c.policy.decide(frame, faults, fs, ts, adl, current, last, confs,
                                          c.recall))
