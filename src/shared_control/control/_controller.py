"""The streaming shared controller: one 50 ms frame in, one :class:`Decision` out."""

from __future__ import annotations

from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError

from shared_control.control._adl_trackers import ADLFilter
from shared_control.control._controller_state import load_controller, save_controller
from shared_control.control._fit import (
    EMG_SUBTASK_FRAMES,
    RECENT_WINDOW_FRAMES,
    fit_layers,
    side_kernels,
)
from shared_control.control._params import (
    DEFAULT_THRESHOLDS,
    acc_features,
    check_scalars,
    electrodes,
)
from shared_control.control._policy import ActuationPolicy
from shared_control.control._rest import RestWatch
from shared_control.control._sensors import SensorCheck
from shared_control.control._session import ControllerSession, StreamPlan
from shared_control.control._trackers import FrameTracker

__all__ = ["DEFAULT_THRESHOLDS", "SharedController"]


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
    confidence_threshold : float, dict or None
        Minimum confidence per layer (``"adl"``, ``"subtask"``, ``"intent"``, ``"recall"``);
        a number applies to every layer; None uses :data:`DEFAULT_THRESHOLDS`.
    subtask_every_frames : int
        Period of the sub-task classifier, frames (3: chosen on the tuning subjects of the
        twin; docs/tuning-log.md).
    adl_every_frames : int
        Period of the ADL recognizer on full windows, frames (40 = the paper's 2 s shift).
    window_frames : int
        Length of the EMG and accelerometer windows, frames (100 = 5 s at 20 Hz).
    warmup_frames : int or None
        Frames buffered after a (re)start before the first decision (``warming_up`` until
        then; at least the EMG encoder's n-gram; 20 = 1 s, a fail-safe the prosthetist may
        shorten). Until the window is full the ADL is recognised on the partial EMG window
        every ``subtask_every_frames`` frames; None: ``window_frames``.
    adl_tracker : ADLFilter, ADLHysteresis or None
        How the recognised ADL is followed (None: ``ADLFilter()``).
    subtask_tracker : FrameTracker, SegmentTracker or None
        How the current sub-task is followed (None: ``FrameTracker()``). The sub-task
        classifier is trained on the windows the tracker needs, and only the evidence models
        the trackers weigh (``terms()``) are fitted and saved: the accelerometer ADL
        classifier for ``ADLFilter(acc_weight > 0)``, the EMG sub-task model and the
        recent-motion classifier for ``FrameTracker(emg_weight > 0)`` and
        ``(recent_weight > 0)``.
    sensor_check : SensorCheck or None
        Plausibility limits of the sensor frames (None: ``SensorCheck()``).
    actuation_policy : ActuationPolicy or None
        Grip protection and the start actuation between the recall and the hand (None:
        ``ActuationPolicy()``).
    rest_watch : RestWatch or None
        When the user rests between activities: the hand gets the profile's
        ``rest_actuation`` and the next activity starts from empty windows (None:
        ``RestWatch()``; ``RestWatch(level_ratio=0)`` never rests).
    max_held_frames : int
        Substituted frames (a bad or missing frame replaced by the last good one) tolerated
        inside one window before decisions become safe.
    n_kernels : int
        MiniRocket kernels of each sub-task classifier; the recent-motion and accelerometer
        ADL classifiers get a fifth of it (:data:`SIDE_KERNELS_SHARE`, at least 84), as they
        run beside it and must stay cheap.
    refill_frames : int
        Frames after a change of ADL before the new ADL's sub-task classifier first answers
        (0: at the next classification; the tracker predicts in between). A device spends
        them filling the new classifier's streams from the window, so that no frame pays for
        a whole window at once (the ``device`` preset; docs/device.md).
    electrodes : sequence of int or None
        The EMG channels of the recordings that the controller reads, as column indices
        (None: every channel). ``fit`` and ``adapt`` keep these columns of their datasets;
        :meth:`select_electrodes` does the same for a recording to replay; ``step`` takes
        frames of these channels alone (what a device wired to them reads). The ``device``
        preset reads every ``shared_control.device.DEVICE_CHANNEL_STEP``-th electrode.
    acc_features : "auto" or tuple of {"raw", "mstd", "jerk"}
        The accelerometer channel groups of every MiniRocket classifier (sub-task, recent
        motion, accelerometer ADL; ``SubtaskClassifier(features=)``). ``"auto"`` lets each
        classifier choose raw or raw + moving std + jerk on its training windows;
        ``("raw",)`` keeps the three axes alone, which the ``device`` preset uses: the
        derived channels triple the channels of a classification
        (``shared_control.device.DEVICE_PARAMS``, docs/device.md).
    random_state : None, int or Generator
        Seeds every layer.

    Notes
    -----
    The frame rate is the training recordings' (``frame_rate_hz_`` once fitted): timestamps
    further apart than 2 periods are a fault. Layer 3 is the paper's adopted recall
    (``ReactiveRecall(variant="two_pv")``); the penalties of the sub-task classifiers are
    chosen on leave-one-trial-out predictions (``fit_layers(subtask_cv="trials")``).
    """

    def __init__(self, profile, dim: int = 10_000, confidence_threshold=None,
                 subtask_every_frames: int = 3, adl_every_frames: int = 40,
                 window_frames: int = 100, warmup_frames: int | None = 20,
                 adl_tracker=None, subtask_tracker=None, sensor_check=None,
                 actuation_policy=None, rest_watch=None, max_held_frames: int = 10,
                 n_kernels: int = 10_000, refill_frames: int = 0, electrodes=None,
                 acc_features="auto", random_state=None) -> None:
        self.profile, self.dim = profile, dim
        self.confidence_threshold = confidence_threshold
        self.subtask_every_frames, self.adl_every_frames = subtask_every_frames, adl_every_frames
        self.window_frames, self.warmup_frames = window_frames, warmup_frames
        self.adl_tracker, self.subtask_tracker = adl_tracker, subtask_tracker
        self.sensor_check, self.actuation_policy = sensor_check, actuation_policy
        self.rest_watch = rest_watch
        self.max_held_frames, self.n_kernels = max_held_frames, n_kernels
        self.refill_frames, self.electrodes = refill_frames, electrodes
        self.acc_features = acc_features
        self.random_state = random_state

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
        self._check_params()
        self.layers_ = fit_layers(self.profile, self.select_electrodes(dataset),
                                  **self.layer_params(), progress=progress)
        self._setup()
        return self

    def layer_params(self) -> dict:
        """The keyword arguments of :func:`fit_layers` that :meth:`fit` uses: the sizes, the
        windows the sub-task tracker needs, and only the evidence models the trackers weigh
        (their ``terms()``). Experiments that fit layers once for several controllers start
        from these.

        Raises
        ------
        ValueError
            Naming a bad parameter.
        """
        self._check_params()
        terms = self.adl_tracker_.terms() | self.subtask_tracker_.terms()
        side = side_kernels(int(self.n_kernels))
        return {"dim": int(self.dim), "window_frames": int(self.window_frames),
                "adl_every_frames": int(self.adl_every_frames),
                "n_kernels": int(self.n_kernels), "recall_variant": "two_pv",
                "acc_adl_kernels": side if "acc" in terms else 0,
                "emg_subtask_frames": EMG_SUBTASK_FRAMES if "emg" in terms else None,
                "recent_window_frames": RECENT_WINDOW_FRAMES if "recent" in terms else None,
                "recent_kernels": side, "subtask_cv": "trials",
                "acc_features": acc_features(self.acc_features),
                "random_state": self.random_state} | self.subtask_tracker_.training()

    def select_electrodes(self, dataset):
        """``dataset`` with the EMG channels the controller reads (``electrodes``): itself
        when ``electrodes`` is None, or when every trial has exactly that many channels
        already (a recording of those electrodes alone).

        Raises
        ------
        ValueError
            Naming the parameter, or the trial that lacks one of the channels.
        """
        idx = electrodes(self.electrodes)
        if idx is None or all(t.emg.shape[1] == len(idx) for t in dataset.trials):
            return dataset
        return dataset.select_channels(idx)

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
        self.layers_.adapt(self.select_electrodes(dataset), weight=weight)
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
        self.adl_tracker_ = self._part("adl_tracker", ADLFilter, ("ADLFilter", "ADLHysteresis"),
                                       window_frames=self.window_frames)
        self.subtask_tracker_ = self._part("subtask_tracker", FrameTracker,
                                           ("FrameTracker", "SegmentTracker"))
        self.sensor_check_ = self._part("sensor_check", SensorCheck, ("SensorCheck",))
        self.actuation_policy_ = self._part("actuation_policy", ActuationPolicy,
                                            ("ActuationPolicy",))
        self.rest_watch_ = self._part("rest_watch", RestWatch, ("RestWatch",))

    def _part(self, name: str, default, kinds: tuple[str, ...], **context):
        value = getattr(self, name)
        if value is not None and (type(value).__name__ not in kinds
                                  or not hasattr(value, "check")):
            raise ValueError(f"{name} must be one of {kinds} or None, got {value!r}")
        part = default() if value is None else clone(value)
        part.check(**context)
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
        if self.electrodes is not None and len(self.electrodes) != int(layers.n_emg_channels):
            raise ValueError(f"electrodes names {len(self.electrodes)} EMG channels; the "
                             f"layers read {int(layers.n_emg_channels)}")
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
        return load_controller(cls, directory)

    def warm_up(self) -> None:
        """Run every kernel once (numba compilation, caches) so the first real step is fast."""
        self._check_fitted()
        self.precompute_recall()
        self.layers_.warm_up()

    def session(self) -> ControllerSession:
        """A new stream through this fitted controller (see :class:`ControllerSession`).

        Each session owns its windows, trackers and policy state; the controller is only
        read, so sessions on one controller do not disturb each other.

        Raises
        ------
        sklearn.exceptions.NotFittedError
            Before :meth:`fit` or :meth:`load`.
        """
        self._check_fitted()
        return ControllerSession(self, self._plan)

    def _setup(self) -> None:
        if getattr(self, "_plan", None) is not None:
            self._plan.retire()  # sessions of the earlier fit stop
        self._plan = StreamPlan(self)
        self.safe_actuation_ = self.profile.safe_actuation
        self.force_states_ = self._plan.force_states
        self.adls_ = self._plan.adls
        self.subtasks_ = self._plan.subtasks
        self.n_emg_channels_ = self._plan.n_emg_channels
        self.frame_rate_hz_ = float(self.layers_.frame_rate_hz)

    def _check_fitted(self) -> None:
        if not hasattr(self, "layers_"):
            raise NotFittedError(
                "This SharedController is not fitted yet: call fit(dataset) or "
                "SharedController.load(directory) first."
            )

    def precompute_recall(self) -> None:
        """Fill the recall cache for every (ADL, sub-task, force state) of the profile."""
        self._check_fitted()
        for adl, subs in self.subtasks_.items():
            for s in subs:
                for fs in self.force_states_:
                    self._plan.recall(adl, s, fs)
