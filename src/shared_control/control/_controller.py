"""The streaming shared controller: one 50 ms frame in, one :class:`Decision` out."""

from __future__ import annotations

import math
from collections import deque
from numbers import Real

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError

from shared_control.control._buffer import RingBuffer
from shared_control.control._decision import LAYERS, Decision
from shared_control.control._filter import (
    indicator_posterior,
    mixed_transition,
    scaled_likelihood,
)

__all__ = ["DEFAULT_THRESHOLDS", "SharedController"]

#: Default per-layer confidence thresholds (see docs/control.md for how they were chosen).
DEFAULT_THRESHOLDS: dict[str, float] = {"adl": 0.7, "subtask": 0.0, "intent": 0.0, "recall": 0.0}

_N_ACC = 3
_ADL_SWITCH = 0.05  # prior probability that the ADL changes between two recognitions (2 s)
_HMM_FLOOR = 0.01  # uniform floor of the "frames" tracker's transition per classifier period


def _thresholds(value) -> dict[str, float]:
    if value is None:
        return dict(DEFAULT_THRESHOLDS)
    if isinstance(value, Real) and not isinstance(value, bool):
        v = float(value)
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"confidence_threshold must be in [0, 1], got {value!r}")
        return dict.fromkeys(LAYERS, v)
    if isinstance(value, dict):
        unknown = sorted(set(value) - set(LAYERS))
        if unknown:
            raise ValueError(f"confidence_threshold has unknown layers {unknown}; use {LAYERS}")
        out = dict(DEFAULT_THRESHOLDS)
        for k, v in value.items():
            if isinstance(v, bool) or not isinstance(v, Real) or not 0.0 <= float(v) <= 1.0:
                raise ValueError(f"confidence_threshold[{k!r}] must be in [0, 1], got {v!r}")
            out[k] = float(v)
        return out
    raise ValueError(
        f"confidence_threshold must be None, a number or a dict by layer, got {value!r}"
    )


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class SharedController(BaseEstimator):
    """Multi-layer shared controller over a stream of 20 Hz EMG + accelerometer frames.

    Layer 1 recognises the ADL (HDC on EMG, every ``adl_every_frames``; on the partial window
    after a short warm-up) and classifies the accelerometer window (MiniRocket, every
    ``subtask_every_frames``). With ``tracking="frames"`` (default) a forward filter over the
    current sub-task combines that posterior with layer 2 (the ADL's DBN: where the user goes
    next) and the learned sub-task durations; with ``tracking="segments"`` a label change that
    persists for ``hysteresis`` classifications marks a segment end, at which the DBN predicts
    the current sub-task. Layer 3 recalls the actuation for (ADL, sub-task, force state). Any
    fault or low confidence gives the profile's safe actuation with the reason. See
    ``docs/control.md``.

    Parameters
    ----------
    profile : Profile
        The user's ADLs, sub-tasks and actuations.
    dim : int
        Hypervector dimension D of the HDC layers (ADL recognizer, indicator, recall).
    recall_variant : str
        ``ReactiveRecall`` variant (``"two_pv"`` is the paper's adopted model).
    confidence_threshold : float, dict or None
        Minimum confidence per layer (``"adl"``, ``"subtask"``, ``"intent"``, ``"recall"``);
        a number applies to every layer; None uses :data:`DEFAULT_THRESHOLDS`.
    subtask_every_frames : int
        Period of the sub-task classifier, frames.
    adl_every_frames : int
        Period of the ADL recognizer, frames (40 = the paper's 2 s window shift).
    window_frames : int
        Length of the EMG and accelerometer windows, frames (100 = 5 s at 20 Hz).
    warmup_frames : int or None
        Frames buffered after a (re)start before the first decision (``warming_up`` until
        then). From there until the window is full the ADL is recognised on the partial EMG
        window every ``subtask_every_frames`` frames; None means ``window_frames`` (no
        partial windows).
    first_subtask : bool
        Before the first segment end of an ADL has been detected, take the DBN's most probable
        first sub-task as the current one (a trial starts at its first sub-task) instead of
        answering ``no_subtask``.
    tracking : {"frames", "segments"}
        How the current sub-task is followed. ``"frames"`` (default): the sub-task classifier is
        trained on windows labelled with the sub-task at their last frame, and a forward filter
        (an HMM whose per-tick transition is the learned duration for staying and the DBN for
        moving on) folds its posterior in at every classification. ``"segments"``: the
        classifier recognises the segment that has just ended, a label change marks a segment
        end and the DBN predicts the next sub-task (the paper's pipeline; see docs/control.md).
    frame_evidence_weight : float
        Exponent of the classifier likelihood in the ``"frames"`` filter.
    hysteresis : int
        Consecutive sub-task classifications a new label needs before it counts as a segment
        end (1 = switch at once).
    adl_hysteresis : int
        Without correction: consecutive ADL recognitions a new ADL needs before the controller
        switches to it (with correction a sticky forward filter over ADLs decides).
    correction : bool
        Error correction: forward-filter the sub-task with the DBN prior (and the ADL with a
        sticky prior) instead of trusting the classifiers' labels.
    evidence_weight : float
        Exponent of the classifier likelihood in the filter (1 = plain Bayes; the default 0.5
        tempers a classifier over-confident on held-out data, docs/control.md).
    max_held_frames : int
        Substituted (held) frames tolerated inside one window before decisions become safe.
    frame_rate_hz : float
        Nominal frame rate, Hz; timestamps further apart than 2 periods are a fault.
    n_kernels : int
        ROCKET kernels of the sub-task classifier.
    random_state : None, int or Generator
        Seeds every layer.
    """

    def __init__(self, profile, dim: int = 10_000, recall_variant: str = "two_pv",
                 confidence_threshold=None, subtask_every_frames: int = 5,
                 adl_every_frames: int = 40, window_frames: int = 100,
                 warmup_frames: int | None = 20, first_subtask: bool = True,
                 tracking: str = "frames", frame_evidence_weight: float = 1.0, hysteresis: int = 2,
                 adl_hysteresis: int = 2, correction: bool = True, evidence_weight: float = 0.5,
                 max_held_frames: int = 10, frame_rate_hz: float = 20.0,
                 n_kernels: int = 10_000, random_state=None) -> None:
        self.profile = profile
        self.dim = dim
        self.recall_variant = recall_variant
        self.confidence_threshold = confidence_threshold
        self.subtask_every_frames = subtask_every_frames
        self.adl_every_frames = adl_every_frames
        self.window_frames = window_frames
        self.warmup_frames = warmup_frames
        self.first_subtask = first_subtask
        self.tracking = tracking
        self.frame_evidence_weight = frame_evidence_weight
        self.hysteresis = hysteresis
        self.adl_hysteresis = adl_hysteresis
        self.correction = correction
        self.evidence_weight = evidence_weight
        self.max_held_frames = max_held_frames
        self.frame_rate_hz = frame_rate_hz
        self.n_kernels = n_kernels
        self.random_state = random_state

    # ------------------------------------------------------------------ fitting
    def fit(self, dataset) -> SharedController:
        """Train layer 1 (ADL recognizer, EMG indicator, sub-task classifier), 2 and 3.

        Parameters
        ----------
        dataset : Dataset
            Labelled trials of the user (every ADL of the profile should appear).
        """
        from shared_control.control._adapters import fit_layers

        self._check_params()
        self.layers_ = fit_layers(self, dataset)
        self._setup()
        return self

    def _check_params(self) -> None:
        self.thresholds_ = _thresholds(self.confidence_threshold)
        for name in ("subtask_every_frames", "adl_every_frames", "window_frames", "hysteresis",
                     "adl_hysteresis", "max_held_frames"):
            _positive_int(getattr(self, name), name)
        if self.warmup_frames is not None:
            _positive_int(self.warmup_frames, "warmup_frames")
            if self.warmup_frames > self.window_frames:
                raise ValueError(f"warmup_frames ({self.warmup_frames}) must not exceed "
                                 f"window_frames ({self.window_frames})")
        if not (isinstance(self.frame_rate_hz, Real) and self.frame_rate_hz > 0):
            raise ValueError(f"frame_rate_hz must be positive, got {self.frame_rate_hz!r}")
        if self.tracking not in ("frames", "segments"):
            raise ValueError(f"tracking must be 'frames' or 'segments', got {self.tracking!r}")
        if not (isinstance(self.frame_evidence_weight, Real) and self.frame_evidence_weight > 0):
            raise ValueError("frame_evidence_weight must be positive, got "
                             f"{self.frame_evidence_weight!r}")
        if not (isinstance(self.evidence_weight, Real) and self.evidence_weight > 0):
            raise ValueError(f"evidence_weight must be positive, got {self.evidence_weight!r}")

    @classmethod
    def _from_layers(cls, profile, layers, **params) -> SharedController:
        """A fitted controller around ready-made layers (tests and :meth:`load`)."""
        self = cls(profile, **params)
        self._check_params()
        self.layers_ = layers
        self._setup()
        return self

    # ------------------------------------------------------------------ persistence
    def save(self, directory) -> None:
        """Write the fitted controller to ``directory`` (created if needed), without pickle.

        The directory holds ``controller.json`` (parameters, profile, layer metadata),
        ``arrays.npz`` (every array) and ``manifest.json`` (sha256 and size of each file).
        """
        from shared_control.control._persist import write_dir

        self._check_fitted()
        if not hasattr(self.layers_, "to_state"):
            raise TypeError("these layers cannot be saved (not fitted by SharedController.fit)")
        params = self.get_params(deep=False)
        params.pop("profile")
        if not (params["random_state"] is None or isinstance(params["random_state"], int)):
            params["random_state"] = None  # a Generator cannot be stored; the fit is done
        layer_state, arrays = self.layers_.to_state()
        write_dir(directory, {"params": params, "profile": self.profile.to_dict(),
                              "layers": layer_state}, arrays)

    @classmethod
    def load(cls, directory) -> SharedController:
        """Read a controller written by :meth:`save`.

        Raises
        ------
        ModelFormatError
            When the directory is missing files, was truncated or modified (sha256 manifest),
            or holds malformed content; the message names the file.
        """
        from shared_control.control._adapters import RealLayers
        from shared_control.control._persist import read_dir
        from shared_control.data import Profile
        from shared_control.errors import ModelFormatError, ProfileError

        state, arrays = read_dir(directory)
        try:
            profile = Profile.from_dict(state["profile"])
            params = dict(state["params"])
            # Files written before the "frames" tracker hold segment-end classifiers.
            params.setdefault("tracking", "segments")
        except ProfileError as exc:
            raise ModelFormatError(f"{directory}/controller.json: bad profile: {exc}") from None
        except (KeyError, TypeError) as exc:
            raise ModelFormatError(f"{directory}/controller.json: missing {exc}") from None
        layers = RealLayers.from_state(profile, state.get("layers", {}), arrays)
        try:
            return cls._from_layers(profile, layers, **params)
        except (TypeError, ValueError) as exc:
            raise ModelFormatError(f"{directory}/controller.json: bad parameters: {exc}") from None

    def _setup(self) -> None:
        prof = self.profile
        self.safe_actuation_ = prof.safe_actuation
        self.force_states_ = frozenset(self._force_states())
        self.subtasks_ = {adl: tuple(prof.subtasks(adl)) for adl in self.layers_.adls}
        self.n_emg_channels_ = int(self.layers_.n_emg_channels)
        self._period_s = 1.0 / float(self.frame_rate_hz)
        w0 = self.window_frames if self.warmup_frames is None else int(self.warmup_frames)
        # The EMG encoder needs at least one n-gram before it can answer.
        self._warmup = max(w0, int(getattr(self.layers_, "min_emg_frames", 1)))
        # Tabulate recall: it is a pure function of three small discrete inputs, so the stream
        # never pays for an HDC query (and latency does not depend on the input history).
        self._recall_cache: dict[tuple[str, str, str], tuple[str, float]] = {}
        self._trans_cache: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._init_cache: dict[str, np.ndarray] = {}
        self._hmm_cache: dict[str, np.ndarray] = {}
        self._emg = self.layers_.emg_stream(self.window_frames)
        self._sub_window = min(int(self.layers_.subtask_window_frames), self.window_frames)
        # Frames between a segment's start and its detection: the label flips once the newest
        # half of the classifier window is the new segment, on average half a period after
        # that, plus the hysteresis ticks.
        k = self.subtask_every_frames
        self._lag = self._sub_window // 2 + k // 2 + (self.hysteresis - 1) * k
        self._acc = RingBuffer(self.window_frames, _N_ACC)
        self._ind_keep = 2 + (self._lag + self.window_frames) // self.subtask_every_frames
        self.reset()

    def _force_states(self):
        try:
            from shared_control.data import FORCE_STATES
        except ImportError:  # pragma: no cover - only while the data layer is being written
            FORCE_STATES = ("no_contact", "touch", "slipping", "gripping")
        return FORCE_STATES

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
        self._n_pushed = 0
        self._last_ts: float | None = None
        self._emg.reset()
        self._acc.clear()
        self._good_emg: np.ndarray | None = None
        self._good_acc: np.ndarray | None = None
        # ADL state
        self._adl: str | None = None
        self._adl_conf = 0.0
        self._adl_cand: str | None = None
        self._adl_count = 0
        self._adl_belief: np.ndarray | None = None
        self._reset_subtask()

    def _reset_subtask(self) -> None:
        # The segment being observed (a "slice" of the filter): its raw classifier label, the
        # evidence gathered on it, its prior, and when it is expected to end.
        self._stable: int | None = None
        self._seg_post_sum: np.ndarray | None = None
        self._seg_n = 0
        self._prior: np.ndarray | None = None
        self._seg_end = 0  # expected end of the observed segment, in pushed frames
        # A new label waiting for its hysteresis.
        self._cand: int | None = None
        self._cand_count = 0
        self._cand_post: list[np.ndarray] = []
        # Per-state EMG indicator evidence of recent ticks: (pushed frame, (K,) vector).
        self._ind_hist: deque[tuple[int, np.ndarray]] = deque(maxlen=self._ind_keep)
        # Outputs.
        self._last: int | None = None  # recognised previous sub-task
        self._last_conf = 0.0
        self._history: list[int] = []  # corrected estimates of the closed segments
        self._current: int | None = None  # predicted current sub-task
        self._sub_conf = 0.0
        self._int_conf = 0.0
        # "frames" tracking: belief over the current sub-task (None until the first tick).
        self._fbelief: np.ndarray | None = None

    # ------------------------------------------------------------------ input checks
    def _vector(self, x, n: int, bad: str, nan: str, faults: list[str]) -> np.ndarray | None:
        try:
            v = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            faults.append(bad)
            return None
        if v.shape != (n,):
            faults.append(bad)
            return None
        if not np.isfinite(v).all():
            faults.append(nan)
            return None
        return v

    def _push(self, emg: np.ndarray, acc: np.ndarray, held: bool) -> None:
        self._emg.push(emg)
        self._acc.push(acc, held)
        self._n_pushed += 1
        self._scheduled()

    def _fill_gap(self, n_missing: int) -> None:
        if n_missing >= self.window_frames:
            # Nothing of the old window survives: start over rather than hold stale data.
            self._emg.reset()
            self._acc.clear()
            self._n_pushed = 0
            self._adl, self._adl_cand, self._adl_count, self._adl_conf = None, None, 0, 0.0
            self._adl_belief = None
            self._reset_subtask()
            return
        if self._good_emg is None:
            return
        for _ in range(n_missing):
            self._push(self._good_emg, self._good_acc, True)

    # ------------------------------------------------------------------ the step
    def step(self, emg_frame, acc_frame, force_state, timestamp_s=None) -> Decision:
        """Consume one frame and decide the actuation.

        Parameters
        ----------
        emg_frame : (n_channels,) array_like
            MAV EMG of one 50 ms frame.
        acc_frame : (3,) array_like
            Accelerometer frame (g).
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

        ts = None
        drop = False
        if timestamp_s is not None:
            try:
                ts = float(timestamp_s)
            except (TypeError, ValueError):
                ts = math.nan
            if not math.isfinite(ts):
                faults.append("bad_timestamp")
                ts = None
            elif self._last_ts is not None:
                gap = ts - self._last_ts
                if gap <= 0.0:
                    faults.append("stale_frame")
                    drop = True
                elif gap > 2.0 * self._period_s * (1.0 + 1e-6):  # float slack, not jitter
                    faults.append("missing_frames")
                    self._fill_gap(round(gap / self._period_s) - 1)

        emg = self._vector(emg_frame, self.n_emg_channels_, "bad_emg", "nan_emg", faults)
        acc = self._vector(acc_frame, _N_ACC, "bad_acc", "nan_acc", faults)
        fs = force_state if isinstance(force_state, str) else None
        if fs not in self.force_states_:
            faults.append("unknown_force_state")
            fs = None

        if not drop:
            if ts is not None:
                self._last_ts = ts
            if emg is not None and acc is not None:
                self._good_emg, self._good_acc = emg, acc
                self._push(emg, acc, False)
            elif self._good_emg is not None:
                # Hold the last good frame so the windows keep their timing.
                self._push(self._good_emg if emg is None else emg,
                           self._good_acc if acc is None else acc, True)

        return self._decide(frame, faults, fs, ts if ts is not None else None)

    # ------------------------------------------------------------------ scheduling
    def _scheduled(self) -> None:
        w = self.window_frames
        n = self._n_pushed
        if n < self._warmup or self._acc.n_held > self.max_held_frames:
            return
        k = n - w
        if n < w:
            # Partial window (after the warm-up): only the ADL, more often than later, so the
            # sticky filter has settled by the time the full window arrives. The sub-task
            # classifier waits for a full window (it was trained on full ones).
            if (n - self._warmup) % self.subtask_every_frames == 0:
                self._run_adl()
            return
        if k % self.adl_every_frames == 0:
            self._run_adl()
        # Staggered: the sub-task classifier runs half a period after the EMG indicator and the
        # ADL recognizer (offsets 5 and 0 with the default periods 10 and 40), so the heaviest
        # frame does one heavy thing.
        if self._adl is not None:
            phase = k % self.subtask_every_frames
            if phase == 0 and self.tracking == "segments":
                # (the "frames" tracker does not use the EMG indicator)
                self._ind_hist.append(
                    (self._n_pushed, np.asarray(self._emg.indicator_states(self._adl))))
            if phase == self.subtask_every_frames // 2:
                self._run_subtask()

    def _run_adl(self) -> None:
        proba = np.asarray(self._emg.adl_proba(), dtype=np.float64)
        if self.correction:
            # A sticky forward filter over ADLs: the ADL changes rarely (switch probability
            # per 2 s recognition), and the HDC softmax is tempered (exponent 0.3), so one odd
            # window does not flip the ADL and reset the sub-task tracking.
            n = proba.size
            b = self._adl_belief if self._adl_belief is not None else np.full(n, 1.0 / n)
            b = ((1.0 - _ADL_SWITCH) * b + _ADL_SWITCH / n) * np.clip(proba, 1e-6, None) ** 0.3
            self._adl_belief = proba = b / b.sum()
        i = int(np.argmax(proba))
        label = self.layers_.adls[i]
        if self.correction:
            if label != self._adl:
                if self._adl is not None:
                    self._reset_subtask()
                self._adl = label
        elif self._adl is None:
            self._adl, self._adl_cand, self._adl_count = label, None, 0
        elif label == self._adl:
            self._adl_cand, self._adl_count = None, 0
        else:
            if label == self._adl_cand:
                self._adl_count += 1
            else:
                self._adl_cand, self._adl_count = label, 1
            if self._adl_count >= self.adl_hysteresis:
                self._adl, self._adl_cand, self._adl_count = label, None, 0
                self._reset_subtask()
        self._adl_conf = float(proba[self.layers_.adls.index(self._adl)])
        if self.first_subtask and self._stable is None:
            # No segment end seen yet for this ADL: it is in its first sub-task (the DBN's
            # initial distribution), which layer 1 will confirm or correct.
            init = self._initial(self._adl)
            self._current = int(np.argmax(init))
            self._sub_conf = self._int_conf = float(init[self._current])

    def _initial(self, adl: str) -> np.ndarray:
        t = self._init_cache.get(adl)
        if t is None:
            t = np.asarray(self.layers_.initial(adl), dtype=np.float64)
            self._init_cache[adl] = t
        return t

    def _transitions(self, adl: str) -> tuple[np.ndarray, np.ndarray]:
        """The DBN's transition matrices for indicator 0 and 1 (cached)."""
        t = self._trans_cache.get(adl)
        if t is None:
            t = (np.asarray(self.layers_.transition(adl, 0.0), dtype=np.float64),
                 np.asarray(self.layers_.transition(adl, 1.0), dtype=np.float64),
                 np.asarray(self.layers_.indicator_prior(adl), dtype=np.float64))
            self._trans_cache[adl] = t
        return t

    def _lik(self, adl: str, post: np.ndarray) -> np.ndarray:
        return scaled_likelihood(post, self.layers_.class_prior(adl), self.evidence_weight)

    def _indicator_at(self, frame: int) -> np.ndarray | None:
        """Indicator evidence of the tick nearest to ``frame`` (the estimated segment end)."""
        if not self._ind_hist:
            return None
        return min(self._ind_hist, key=lambda e: abs(e[0] - frame))[1]

    def _hmm(self, adl: str) -> np.ndarray:
        """Transition of the current sub-task over one classifier period (cached).

        Stay with probability ``exp(-k / duration)`` (a geometric duration with the learned
        mean), otherwise move on as the DBN says (the average of its two indicator matrices,
        self-transitions removed: a repetition of the same sub-task has the same actuation), plus
        a small floor so a wrong belief can always recover.
        """
        a = self._hmm_cache.get(adl)
        if a is None:
            t0, t1, _ = self._transitions(adl)
            move = 0.5 * (t0 + t1)
            np.fill_diagonal(move, 0.0)
            rows = move.sum(axis=1, keepdims=True)
            n = move.shape[0]
            move = np.where(rows > 0, move / np.where(rows > 0, rows, 1.0), 1.0 / n)
            dur = np.maximum(np.asarray(self.layers_.duration(adl), dtype=np.float64), 1.0)
            stay = np.exp(-float(self.subtask_every_frames) / dur)
            a = np.diag(stay) + (1.0 - stay)[:, None] * move
            a = (1.0 - _HMM_FLOOR) * a + _HMM_FLOOR / n
            self._hmm_cache[adl] = a
        return a

    def _run_frames(self, adl: str, post: np.ndarray) -> None:
        """One tick of the ``"frames"`` tracker: predict with the HMM, update with the window."""
        if self._fbelief is None:
            init = self._initial(adl)
            if self._history or self._n_pushed - self.window_frames >= self.adl_every_frames:
                # The ADL changed mid-stream: where it is in its sequence is unknown.
                init = 0.5 * init + 0.5 / init.size
            prior = init
        else:
            prior = self._fbelief @ self._hmm(adl)
        lik = scaled_likelihood(post, self.layers_.class_prior(adl), self.frame_evidence_weight)
        b = prior * lik
        b /= b.sum()
        self._fbelief = b
        cur = int(np.argmax(b))
        if self._current is not None and cur != self._current and self._stable is not None:
            # The tracked sub-task changed: the one before is the recognised previous one.
            self._last = self._current
            self._last_conf = self._sub_conf
            self._history.append(self._last)
        self._stable = cur
        self._current = cur
        self._sub_conf = float(b[cur])
        self._int_conf = float(prior[cur])

    def _run_subtask(self) -> None:
        adl = self._adl
        post = np.asarray(
            self.layers_.subtask_proba(adl, self._acc.window()[-self._sub_window:]),
            dtype=np.float64,
        )
        if self.tracking == "frames":
            self._run_frames(adl, post)
            return
        label = int(np.argmax(post))

        if label == self._stable:
            self._seg_post_sum += post
            self._seg_n += 1
            self._cand, self._cand_count, self._cand_post = None, 0, []
        else:
            if label == self._cand:
                self._cand_count += 1
            else:
                self._cand, self._cand_count, self._cand_post = label, 1, []
            self._cand_post.append(post)
            if self._cand_count >= self.hysteresis:
                # A segment end: the new label has been seen long enough.
                if self._stable is None:
                    self._prior = np.asarray(self.layers_.initial(adl), dtype=np.float64)
                else:
                    self._close_segment(adl, self._n_pushed - self._lag)
                self._open_segment(adl, self._cand, self._n_pushed - self._lag,
                                   np.sum(self._cand_post, axis=0), len(self._cand_post))
                self._cand, self._cand_count, self._cand_post = None, 0, []
        if self._stable is not None:
            self._update_outputs(adl)

    def _open_segment(self, adl: str, label: int, start: int, post_sum: np.ndarray,
                      n: int) -> None:
        self._stable = label
        self._seg_post_sum = np.array(post_sum, dtype=np.float64)
        self._seg_n = n
        dur = max(1, round(float(self.layers_.duration(adl)[label])))
        self._seg_end = start + dur

    def _estimate(self, adl: str) -> np.ndarray:
        """Belief over the observed segment's sub-task (one-hot raw label without correction)."""
        if not self.correction:
            b = np.zeros(len(self.subtasks_[adl]))
            b[self._stable] = 1.0
            return b
        b = self._prior * self._lik(adl, self._seg_post_sum / self._seg_n)
        return b / b.sum()

    def _next_prior(self, adl: str, belief: np.ndarray, end: int) -> np.ndarray:
        """Distribution of the segment after the observed one, which ends at frame ``end``."""
        t0, t1, ind_prior = self._transitions(adl)
        ev = self._indicator_at(end)
        if ev is None:
            ev = np.zeros(t0.shape[0])
        if self.correction:
            # Soft, per-state indicator (Bayes on the DBN's indicator node), with the loops'
            # count-dependent prior given the corrected history.
            hz = self.layers_.loop_hazard(adl)
            pi = ind_prior if hz is None else hz.prior(ind_prior, self._history)
            p = belief @ mixed_transition(t0, t1, indicator_posterior(ev, pi))
        else:
            # The paper's DBN query: the hard indicator of the recognised sub-task.
            p = belief @ (t1 if ev[self._stable] >= 0.5 else t0)
        return p / p.sum()

    def _close_segment(self, adl: str, end: int) -> None:
        """The observed segment ended at ``end``: fix its estimate, move the prior on."""
        belief = self._estimate(adl)
        self._last = int(np.argmax(belief))
        self._last_conf = self._conf_of(adl, belief, self._last)
        self._prior = self._next_prior(adl, belief, end)
        self._history.append(self._last)

    def _conf_of(self, adl: str, belief: np.ndarray, i: int) -> float:
        if self.correction:
            return float(belief[i])
        return float(self._seg_post_sum[i] / self._seg_n)

    def _update_outputs(self, adl: str) -> None:
        belief = self._estimate(adl)
        if self._n_pushed < self._seg_end:
            # Layer 1 still sees the segment: the current sub-task is the observed one.
            cur = int(np.argmax(belief))
            self._current = cur
            if self._last is None:  # first segment of the ADL
                self._sub_conf = self._conf_of(adl, belief, cur)
            else:
                self._sub_conf = self._last_conf
            self._int_conf = float(self._prior[cur])
            return
        # Past the segment's expected duration: layer 2 anticipates the next sub-task.
        nxt = self._next_prior(adl, belief, self._seg_end)
        obs = int(np.argmax(belief))
        ahead = int(np.argmax(nxt))
        if ahead == self._stable:
            # The DBN expects the same sub-task again (a loop on itself): the classifier cannot
            # see that boundary, so the duration splits the segment.
            self._close_segment(adl, self._seg_end)
            self._open_segment(adl, self._stable, self._seg_end, self._seg_post_sum / self._seg_n,
                               1)
            self._update_outputs(adl)
            return
        self._last = obs
        self._last_conf = self._conf_of(adl, belief, obs)
        self._sub_conf = self._last_conf
        self._current = ahead
        self._int_conf = float(nxt[ahead])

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
        subs = self.subtasks_.get(adl) if adl is not None else None
        current = subs[self._current] if subs is not None and self._current is not None else None
        last = subs[self._last] if subs is not None and self._last is not None else None
        if current is None and "warming_up" not in faults:
            faults.append("no_subtask")

        recalled, rec_conf = None, 0.0
        if current is not None and fs is not None:
            recalled, rec_conf = self._recall(adl, current, fs)
        confs = {"adl": self._adl_conf if adl is not None else 0.0,
                 "subtask": self._sub_conf if current is not None else 0.0,
                 "intent": self._int_conf if current is not None else 0.0,
                 "recall": rec_conf}
        unsure: tuple[str, ...] = ()
        if recalled is not None:
            unsure = tuple(k for k in LAYERS if confs[k] < self.thresholds_[k])
            if unsure and not faults:
                faults.append("low_confidence")
        safe = bool(faults) or recalled is None
        return Decision(
            frame=frame,
            actuation=self.safe_actuation_ if safe else recalled,
            safe=safe,
            reason="+".join(faults),
            adl=adl,
            last_subtask=last,
            subtask=current,
            recalled_actuation=recalled,
            force_state=fs,
            adl_confidence=confs["adl"],
            subtask_confidence=confs["subtask"],
            intent_confidence=confs["intent"],
            recall_confidence=confs["recall"],
            confidence=confs["adl"] * confs["subtask"] * confs["intent"] * confs["recall"],
            unsure=unsure,
            timestamp_s=ts,
        )
