"""The streaming shared controller: one 50 ms frame in, one :class:`Decision` out."""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError

from shared_control.control._adl_trackers import ADLFilter
from shared_control.control._buffer import RingBuffer
from shared_control.control._decision import LAYERS, Decision
from shared_control.control._params import DEFAULT_THRESHOLDS, check_scalars
from shared_control.control._policy import ActuationPolicy
from shared_control.control._schedule import Schedule
from shared_control.control._sensors import SensorCheck, as_frame, as_timestamp
from shared_control.control._streams import AdlStreams
from shared_control.control._trackers import AdlView, FrameTracker, Timing
from shared_control.control._windows import HELD_STATES, HOLD_CONFIRM_FRAMES
from shared_control.data import FORCE_STATES

__all__ = ["DEFAULT_THRESHOLDS", "SharedController"]

_N_ACC = 3


class SharedController(BaseEstimator):
    """Multi-layer shared controller over a stream of 20 Hz EMG + accelerometer frames.

    Layer 1 recognises the ADL (HDC on EMG, every ``adl_every_frames``; on the partial window
    after a short warm-up) and classifies the accelerometer window (MiniRocket, every
    ``subtask_every_frames``); ``adl_tracker`` smooths the ADL and ``subtask_tracker`` follows
    the current sub-task with layer 2 (the ADL's DBN: where the user goes next); layer 3
    recalls the actuation for (ADL, sub-task, force state). Any fault or low confidence gives
    the profile's safe actuation with the reason. See ``docs/control.md``.

    Parameters
    ----------
    profile : Profile
        The user's ADLs, sub-tasks and actuations.
    dim : int
        Hypervector dimension D of the HDC layers (ADL recognizer, indicator, recall), bits.
    recall_variant : str
        ``ReactiveRecall`` variant (``"two_pv"`` is the paper's adopted model).
    confidence_threshold : float, dict or None
        Minimum confidence per layer (``"adl"``, ``"subtask"``, ``"intent"``, ``"recall"``);
        a number applies to every layer; None uses :data:`DEFAULT_THRESHOLDS`.
    subtask_every_frames : int
        Period of the sub-task classifier, frames (3: chosen on the tuning subjects of the
        twin, docs/control.md).
    adl_every_frames : int
        Period of the ADL recognizer on full windows, frames (40 = the paper's 2 s shift).
    window_frames : int
        Length of the EMG and accelerometer windows, frames (100 = 5 s at 20 Hz).
    warmup_frames : int or None
        Frames buffered after a (re)start before the first decision (``warming_up`` until
        then; at least the EMG encoder's n-gram; 20 = 1 s, as 5 lost closed-loop grasps,
        docs/control.md). Until the window is full the ADL is recognised on the partial EMG
        window every ``subtask_every_frames`` frames; None: ``window_frames``.
    first_subtask : bool
        Before the tracker's first classification in an ADL, take the DBN's most probable
        first sub-task as the current one (a trial starts at its first sub-task) instead of
        answering ``no_subtask``.
    adl_tracker : ADLFilter, ADLHysteresis or None
        How the recognised ADL is smoothed (None: ``ADLFilter()``).
    subtask_tracker : FrameTracker, SegmentTracker or None
        How the current sub-task is followed (None: ``FrameTracker()``). The sub-task
        classifier is trained on the windows the tracker needs.
    sensor_check : SensorCheck or None
        Plausibility limits of the sensor frames (None: ``SensorCheck()``).
    actuation_policy : ActuationPolicy or None
        Dwell and grip protection between the recall and the hand (None:
        ``ActuationPolicy()``).
    max_held_frames : int
        Substituted (held) frames tolerated inside one window before decisions become safe.
    frame_rate_hz : float
        Nominal frame rate, Hz; timestamps further apart than 2 periods are a fault.
    n_kernels : int
        ROCKET kernels of the sub-task classifier.
    subtask_window_frames : int or None
        Accelerometer window of the sub-task classifier, frames (None: ``window_frames``).
    acc_adl_kernels : int
        MiniRocket kernels of the accelerometer ADL classifier that ``ADLFilter(acc_weight=)``
        fuses with the EMG recognizer (0: not trained).
    emg_subtask_frames : int or None
        Trailing EMG frames of the EMG sub-task model that ``FrameTracker(emg_weight=)`` fuses
        with the accelerometer classifier (None: not trained).
    subtask_onset_frames : int
        The sub-task classifier also learns from the windows ending in the first this many
        frames of every sub-task (``fit_layers``; 0: none; 3 cut the transition latency on
        the twin, with ``FrameTracker(recent_weight=0.5)``, docs/control.md).
    subtask_cv : {"trials", "windows"}
        How the sub-task classifiers choose their ridge penalty and temperature: on
        leave-one-trial-out predictions or leave-one-out over windows (``fit_layers``).
    random_state : None, int or Generator
        Seeds every layer.
    """

    def __init__(self, profile, dim: int = 10_000, recall_variant: str = "two_pv",
                 confidence_threshold=None, subtask_every_frames: int = 3,
                 adl_every_frames: int = 40, window_frames: int = 100,
                 warmup_frames: int | None = 20, first_subtask: bool = True,
                 adl_tracker=None, subtask_tracker=None, sensor_check=None,
                 actuation_policy=None, max_held_frames: int = 10, frame_rate_hz: float = 20.0,
                 n_kernels: int = 10_000, subtask_window_frames: int | None = None,
                 acc_adl_kernels: int = 2_000, emg_subtask_frames: int | None = 5,
                 subtask_onset_frames: int = 3, subtask_cv: str = "trials",
                 random_state=None) -> None:
        self.profile, self.dim, self.recall_variant = profile, dim, recall_variant
        self.confidence_threshold = confidence_threshold
        self.subtask_every_frames, self.adl_every_frames = subtask_every_frames, adl_every_frames
        self.window_frames, self.warmup_frames = window_frames, warmup_frames
        self.first_subtask = first_subtask
        self.adl_tracker, self.subtask_tracker = adl_tracker, subtask_tracker
        self.sensor_check, self.actuation_policy = sensor_check, actuation_policy
        self.max_held_frames, self.frame_rate_hz = max_held_frames, frame_rate_hz
        self.n_kernels, self.subtask_window_frames = n_kernels, subtask_window_frames
        self.acc_adl_kernels, self.emg_subtask_frames = acc_adl_kernels, emg_subtask_frames
        self.subtask_onset_frames, self.random_state = subtask_onset_frames, random_state
        self.subtask_cv = subtask_cv

    # ------------------------------------------------------------------ fitting
    def fit(self, dataset, *, progress=None) -> SharedController:
        """Train layer 1 (ADL recognizer, EMG indicator, sub-task classifiers), 2 and 3.

        Parameters
        ----------
        dataset : Dataset
            Labelled trials of the user (every ADL of the profile should appear).
        progress : callable, optional
            Called as ``progress(stage: str, done: int, total: int)`` while fitting.
        """
        from shared_control.control._fit import fit_layers

        self._check_params()
        self.layers_ = fit_layers(
            self.profile, dataset, dim=int(self.dim), window_frames=int(self.window_frames),
            adl_every_frames=int(self.adl_every_frames), n_kernels=int(self.n_kernels),
            recall_variant=self.recall_variant, subtask_windows=self.subtask_tracker_.windows,
            acc_adl_kernels=int(self.acc_adl_kernels),
            subtask_window_frames=self.subtask_window_frames,
            emg_subtask_frames=self.emg_subtask_frames,
            subtask_onset_frames=int(self.subtask_onset_frames), subtask_cv=self.subtask_cv,
            random_state=self.random_state, progress=progress)
        self._setup()
        return self

    def adapt(self, dataset, *, weight: float | None = 0.5) -> SharedController:
        """Recalibrate the EMG layer in place from a few trials of a new session (no old data).

        The EMG recognizer and its last-repetition indicator (channel normalisation, electrode
        shift over the array's grid, prototypes) are updated with the labelled trials of
        ``dataset`` (``ADLRecognizer.adapt``; ``weight`` is the new session's weight in the
        prototypes). The accelerometer classifiers, the DBN and the recall are kept: the
        electrodes move between sessions, the user's habits and the profile do not.

        Raises
        ------
        UnknownLabelError
            For an ADL or sub-task the model was not fitted on.
        DataFormatError
            For an empty dataset, too-short trials or another EMG channel count.
        """
        self._check_fitted()
        self.layers_.adapt(dataset, weight=weight)
        self._setup()
        return self

    def check_params(self) -> SharedController:
        """Validate every parameter without fitting and resolve the trackers (``*_tracker_``).

        ``fit`` and ``from_layers`` call it; experiments call it to fail before any work.

        Raises
        ------
        ValueError
            Naming the bad parameter.
        """
        self._check_params()
        return self

    def _check_params(self) -> None:
        self.thresholds_ = check_scalars(self)
        self.adl_tracker_ = self._part("adl_tracker", ADLFilter, ("ADLFilter", "ADLHysteresis"))
        self._watch = getattr(self.adl_tracker_, "change_frames", None)
        self._held_watch = getattr(self.adl_tracker_, "held_switch_prob", None) is not None
        if self._watch is not None and self._watch > self.window_frames:
            raise ValueError(f"adl_tracker.change_frames ({self._watch}) must not exceed "
                             f"window_frames ({self.window_frames})")
        self.subtask_tracker_ = self._part("subtask_tracker", FrameTracker,
                                           ("FrameTracker", "SegmentTracker"))
        self.sensor_check_ = self._part("sensor_check", SensorCheck, ("SensorCheck",))
        self.actuation_policy_ = self._part("actuation_policy", ActuationPolicy,
                                            ("ActuationPolicy",))

    def _part(self, name: str, default, kinds: tuple[str, ...]):
        value = getattr(self, name)
        if value is not None and (type(value).__name__ not in kinds
                                  or not hasattr(value, "check")):
            raise ValueError(f"{name} must be one of {kinds} or None, got {value!r}")
        part = default() if value is None else clone(value)
        part.check()
        return part

    @classmethod
    def from_layers(cls, profile, layers, **params) -> SharedController:
        """A fitted controller around ready-made layers.

        ``layers`` is a :class:`FittedLayers` (from :func:`fit_layers`, shared by several
        controllers that differ only in their streaming parameters) or any object with the
        :class:`Layers` surface (the tests' fakes).
        """
        self = cls(profile, **params)
        self._check_params()
        self.layers_ = layers
        self._setup()
        return self

    # ------------------------------------------------------------------ persistence
    def save(self, directory, *, force: bool = False, provenance: dict | None = None) -> None:
        """Write the fitted controller to ``directory`` without pickle (atomic replace).

        Parameters
        ----------
        directory : str or Path
            Created if needed; an existing saved model is replaced only with ``force``.
        force : bool
            Replace an existing model directory.
        provenance : dict, optional
            JSON-able facts about the fit (package version, data hash, trial ids, date), kept
            beside the model and shown by ``shared-control info``.
        """
        from shared_control.control._controller_state import save_controller

        self._check_fitted()
        save_controller(self, directory, force=force, provenance=provenance)

    @classmethod
    def load(cls, directory) -> SharedController:
        """Read a controller written by :meth:`save`.

        Raises
        ------
        ModelFormatError
            When the directory is missing files, was truncated or modified (sha256 manifest),
            or holds malformed content; the message names the file and field.
        """
        from shared_control.control._controller_state import load_controller

        return load_controller(cls, directory)

    def warm_up(self) -> None:
        """Run every kernel once (numba compilation, caches) so the first real step is fast."""
        self._check_fitted()
        self.precompute_recall()
        self.layers_.warm_up()
        self.reset()

    def _setup(self) -> None:
        prof = self.profile
        self.safe_actuation_ = prof.safe_actuation
        self.force_states_ = frozenset(FORCE_STATES)
        self.adls_ = tuple(self.layers_.adls)
        self.subtasks_ = {adl: tuple(prof.subtasks(adl)) for adl in self.adls_}
        self.n_emg_channels_ = int(self.layers_.n_emg_channels)
        self._period_s = 1.0 / float(self.frame_rate_hz)
        w0 = self.window_frames if self.warmup_frames is None else int(self.warmup_frames)
        # The EMG encoder needs at least one n-gram before it can answer.
        self._warmup = max(w0, int(self.layers_.min_emg_frames))
        self._schedule = Schedule(self._warmup, int(self.window_frames),
                                  int(self.subtask_every_frames), int(self.adl_every_frames))
        # Recall is a pure function of three small discrete inputs: tabulate it, so the stream
        # never pays for an HDC query (and latency does not depend on the input history).
        self._recall_cache: dict[tuple[str, str, str], tuple[str, float]] = {}
        self._views: dict[str, AdlView] = {}
        self._emg = self.layers_.emg_stream(self.window_frames)
        self._emg_min = int(getattr(self._emg, "min_frames", 1))
        sub_window = min(int(self.layers_.subtask_window_frames), self.window_frames)
        self._sub_window = sub_window
        self._timing = Timing(int(self.subtask_every_frames), int(self.window_frames),
                              sub_window, int(self.adl_every_frames))
        self._sensors = self.sensor_check_.start(self.layers_.sensor_ranges())
        self._policy = self.actuation_policy_.start(prof, self.adls_, {
            a: self.layers_.initial(a) for a in self.adls_})  # first sub-tasks: start actuation
        self._acc = RingBuffer(self.window_frames, _N_ACC)
        k, kb = (getattr(self.layers_, f, lambda: None)() for f in ("emg_subtask_frames",
                                                                     "boundary_frames"))
        # Newest frames (acc, EMG, force index): the EMG sub-task model, the boundary detector.
        n = max(int(k or 0), int(kb or 0))
        self._newest = RingBuffer(n, _N_ACC + self.n_emg_channels_ + 1) if n else None
        self._recent_frame = np.zeros(_N_ACC + self.n_emg_channels_ + 1)
        self._has_emg_sub, self._has_boundary = bool(k), bool(kb)
        # The sub-task and recent-motion classifiers fed frame by frame (exact; a query
        # then costs a fraction of a whole-window transform).
        self._streams = AdlStreams(self.layers_, self.adls_, int(self.subtask_every_frames),
                                   sub_window)
        # The accelerometer ADL classifier runs on every full window's ADL frame: fed every
        # frame too, so that frame pays only for the newest positions.
        self._acc_adl_stream = (self.layers_.acc_adl_stream(int(self.adl_every_frames))
                                if hasattr(self.layers_, "acc_adl_stream") else None)
        self.reset()

    def _check_fitted(self) -> None:
        if not hasattr(self, "layers_"):
            raise NotFittedError(
                "This SharedController is not fitted yet: call fit(dataset) or "
                "SharedController.load(directory) before step()."
            )

    # ------------------------------------------------------------------ stream state
    def reset(self) -> None:
        """Start a new stream: empty windows, no ADL, no sub-task, frame index 0."""
        self._check_fitted()
        self._frame = 0
        self._force: int | None = None
        self._last_ts: float | None = None
        # Holds since the stream started (kept through a restart of the windows).
        self._hold_frames = 0
        self._held_ever = False
        self._sensors.reset()
        self._policy.reset()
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
        self._adl_run = self.adl_tracker_.start(len(self.adls_))
        self._run = None  # the sub-task tracker's state in the current ADL
        self._streams.clear()
        if self._acc_adl_stream is not None:
            self._acc_adl_stream.reset()

    def _view(self, adl: str) -> AdlView:
        if adl not in self._views:  # with the profile's openings: the let-go sub-tasks
            self._views[adl] = AdlView.from_layers(self.layers_, adl, self.subtasks_[adl],
                                                   self.profile, self._policy.opening)
        return self._views[adl]

    def _start_adl(self, adl: str) -> None:
        self._adl = adl
        self._run = self.subtask_tracker_.start(self._view(adl), self._timing)
        # Since this ADL began: no hold yet if the stream has seen none; unknown if a hold of
        # an earlier ADL (or of this one, recognised late) came before.
        self._run.observe_hold(True if self._hold_frames >= HOLD_CONFIRM_FRAMES
                               else None if self._held_ever else False)
        # The first query of the refilled streams comes at the next classification.
        self._streams.switch(adl, self._acc,
                             self._schedule.frames_to_classification(self._n_pushed))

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
        sklearn.exceptions.NotFittedError
            Before :meth:`fit` or :meth:`load`.
        """
        self._check_fitted()
        frame = self._frame
        self._frame += 1
        faults: list[str] = []

        ts, drop = self._timestamp(timestamp_s, faults)
        emg, problem = as_frame(emg_frame, self.n_emg_channels_)
        if emg is None:
            faults.append(f"{problem}_emg")
        elif not drop and (why := self._sensors.emg(emg)):
            faults.append(why)
            emg = None
        acc, problem = as_frame(acc_frame, _N_ACC)
        if acc is None:
            faults.append(f"{problem}_acc")
        elif not drop and (why := self._sensors.acc(acc)):
            faults.append(why)
            acc = None
        fs = force_state if isinstance(force_state, str) else None
        if fs not in self.force_states_:
            faults.append("unknown_force_state")
            fs = None
        self._force = None if fs is None else FORCE_STATES.index(fs)

        if not drop:
            self._note_hold(fs)
            if ts is not None:
                self._last_ts = ts
            if emg is not None and acc is not None:
                self._good_emg, self._good_acc = emg, acc
                self._push(emg, acc, False)
            elif self._good_emg is not None:
                # Hold the last good frame so the windows keep their timing.
                self._push(self._good_emg if emg is None else emg,
                           self._good_acc if acc is None else acc, True)
        return self._decide(frame, faults, fs, ts)

    def _note_hold(self, fs: str | None) -> None:
        self._hold_frames = self._hold_frames + 1 if fs in HELD_STATES else 0
        if self._hold_frames >= HOLD_CONFIRM_FRAMES:
            self._held_ever = True
            if self._run is not None:
                self._run.observe_hold(True)

    def _timestamp(self, timestamp_s, faults: list[str]) -> tuple[float | None, bool]:
        """The checked timestamp and whether the frame is to be dropped (stale)."""
        if timestamp_s is None:
            return None, False
        ts = as_timestamp(timestamp_s)
        if ts is None:
            faults.append("bad_timestamp")
            return None, False
        if self._last_ts is not None:
            gap = ts - self._last_ts
            if gap <= 0.0:
                faults.append("stale_frame")
                return ts, True
            if gap > 2.0 * self._period_s * (1.0 + 1e-6):  # float slack, not jitter
                faults.append("missing_frames")
                missing = round(gap / self._period_s) - 1
                if missing >= self.window_frames:
                    # Nothing of the old window survives: start over, hold no stale data.
                    self._restart_windows()
                elif self._good_emg is not None:
                    for _ in range(missing):
                        self._push(self._good_emg, self._good_acc, True)
        return ts, False

    def _push(self, emg: np.ndarray, acc: np.ndarray, held: bool) -> None:
        self._emg.push(emg)
        self._emg_n += 1
        self._acc.push(acc, held)
        if self._newest is not None:
            f = self._recent_frame
            f[:_N_ACC], f[_N_ACC:-1] = acc, emg
            f[-1] = -1.0 if self._force is None else self._force
            self._newest.push(f, held)
        # An ADL frame does its recognition; the streams prepare their next query later.
        self._streams.push(acc, not self._schedule.adl_frame(self._n_pushed + 1))
        if self._acc_adl_stream is not None:
            self._acc_adl_stream.push(acc)
        self._n_pushed += 1
        self._scheduled()

    # ------------------------------------------------------------------ scheduling
    def _scheduled(self) -> None:
        w = self.window_frames
        n = self._n_pushed
        if n < self._warmup or self._acc.n_held > self.max_held_frames:
            return
        k = n - w
        adl_frame = self._schedule.adl_frame(n)
        m = self._emg_n
        if (adl_frame and m >= self._emg_min) or (
                w <= n and 2 * self._emg_min <= m < w and k % self.subtask_every_frames == 0):
            # The second case: the change watch restarted the EMG window; its partial windows
            # are recognised as after a reset.
            self._run_adl()
        elif (self._watch is not None and w <= m and k % self.subtask_every_frames == 0
              and not (self._held_watch and self._hold_frames >= HOLD_CONFIRM_FRAMES)):
            p = self._emg.recent_adl_proba(self._watch)
            j = int(np.argmax(p))
            if self.adls_[j] != self._adl and p[j] >= self.adl_tracker_.change_confidence:
                self._emg.reset()  # from here on only the frames of what may be a new ADL
                self._emg_n = 0
        if n < w:
            # Partial window (after the warm-up): only the ADL, more often than later, so the
            # ADL tracker has settled by the time the full window arrives. The sub-task
            # classifier waits for a full window (it was trained on full ones).
            return
        # Staggered: the sub-task classifier runs half a period after the EMG indicator and
        # skips ADL frames (one heavy thing per frame; a query a frame late would find two
        # windows unprepared, a skip keeps the streams' schedule and the tracker's clock).
        if self._run is not None:
            phase = k % self.subtask_every_frames
            if phase == 0 and self._run.needs_indicator and m >= self._emg_min:
                self._run.observe_indicator(
                    n, self._emg.indicator_states(self._adl, self.subtasks_[self._adl]))
            if self._schedule.classifies(n):
                self._classify_subtask(n)
            elif self._schedule.classifier_phase(n):
                self._run.skip(n)

    def _classify_subtask(self, n: int) -> None:
        if self._streams.sub is not None:
            post = self._streams.sub.predict_proba()
        else:
            post = np.asarray(self.layers_.subtask_proba(
                self._adl, self._acc.window()[-self._sub_window:]), dtype=np.float64)
        extra = {}
        recent = self._newest.window() if self._newest is not None else None
        if self._run.needs_emg and self._has_emg_sub:
            extra["emg"] = self.layers_.emg_subtask_likelihood(self._adl,
                                                               recent[:, _N_ACC:-1])
        if self._has_boundary and getattr(self._run, "needs_boundary", False):
            extra["boundary"] = self.layers_.boundary_proba(recent)
        if self._run.needs_recent:
            if self._streams.recent is not None:
                extra["recent"] = self._streams.recent.predict_proba()
            elif hasattr(self.layers_, "recent_subtask_proba"):
                extra["recent"] = self.layers_.recent_subtask_proba(self._adl,
                                                                    self._acc.window())
        self._run.tick(post, n, self._force, **extra)

    def _run_adl(self) -> None:
        proba = np.asarray(self._emg.adl_proba(), dtype=np.float64)
        acc = None
        if self._emg_n >= self.window_frames:
            # The accelerometer ADL classifier was trained on full windows (and after the
            # change watch restarted the EMG window, the accelerometer's still holds the past).
            acc = (self.layers_.acc_adl_proba(self._acc.window())
                   if self._acc_adl_stream is None else self._acc_adl_stream.predict_proba())
        i, conf = self._adl_run.update(proba, acc, self._hold_frames >= HOLD_CONFIRM_FRAMES)
        label = self.adls_[i]
        if label != self._adl:
            self._start_adl(label)
        self._adl_conf = conf
        if self.first_subtask and not self._run.started:
            # No classification yet in this ADL: it is in its first sub-task (the DBN's
            # initial distribution), which layer 1 will confirm or correct.
            self._run.assume_first()

    # ------------------------------------------------------------------ deciding
    def _recall(self, adl: str, subtask: str, fs: str) -> tuple[str, float]:
        key = (adl, subtask, fs)
        hit = self._recall_cache.get(key)
        if hit is None:
            act, conf = self.layers_.recall(adl, subtask, fs)
            hit = (str(act), float(conf))
            self._recall_cache[key] = hit
        return hit

    def precompute_recall(self) -> None:
        """Fill the recall cache for every (ADL, sub-task, force state) of the profile."""
        self._check_fitted()
        for adl, subs in self.subtasks_.items():
            for s in subs:
                for fs in self.force_states_:
                    self._recall(adl, s, fs)

    def _decide(self, frame: int, faults: list[str], fs: str | None,
                ts: float | None) -> Decision:
        if self._n_pushed < self._warmup:
            faults.append("warming_up")
        elif self._acc.n_held > self.max_held_frames:
            faults.append("degraded_window")
        adl = self._adl
        run = self._run
        subs = self.subtasks_.get(adl) if adl is not None else None
        current = subs[run.current] if run is not None and run.current is not None else None
        last = subs[run.last] if run is not None and run.last is not None else None
        if current is None and "warming_up" not in faults:
            faults.append("no_subtask")

        recalled, rec_conf = None, 0.0
        if current is not None and fs is not None:
            recalled, rec_conf = self._recall(adl, current, fs)
        confs = {"adl": self._adl_conf if adl is not None else 0.0,
                 "subtask": run.sub_conf if current is not None else 0.0,
                 "intent": run.int_conf if current is not None else 0.0,
                 "recall": rec_conf}
        unsure: tuple[str, ...] = ()
        if recalled is not None:
            unsure = tuple(k for k in LAYERS if confs[k] < self.thresholds_[k])
            if unsure and not faults:
                faults.append("low_confidence")
        safe = bool(faults) or recalled is None
        sent, why = self._policy.decide(recalled, safe, adl, current, fs, confs["subtask"],
                                        warming=faults == ["warming_up"])
        if why:
            faults.append(why)
            safe = True
        return Decision(
            frame=frame, actuation=sent, safe=safe, reason="+".join(faults), adl=adl,
            last_subtask=last, subtask=current, recalled_actuation=recalled, force_state=fs,
            adl_confidence=confs["adl"], subtask_confidence=confs["subtask"],
            intent_confidence=confs["intent"], recall_confidence=confs["recall"],
            confidence=confs["adl"] * confs["subtask"] * confs["intent"] * confs["recall"],
            unsure=unsure, timestamp_s=ts)
