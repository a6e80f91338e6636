"""ADL recognition from EMG windows and the EMG last-repetition indicator (both HDC).

Windowing (frames at 20 Hz):

- ADL windows: ``window_frames`` (100 = 5 s) consecutive EMG frames starting at frames
  ``0, step_frames, 2 step_frames, ...`` (step 40 = 2 s) of a trial, as long as the window fits
  inside the trial; each window is labelled with the trial's ADL.
- Indicator windows: for every segment of a recurrent sub-task (a sub-task label that is marked
  ``last_rep`` in at least one training trial of that ADL, i.e. one inside a loop), the
  ``indicator_frames`` (15 = 0.75 s) frames ending at the segment's end (``stop -
  indicator_frames .. stop``), labelled with the segment's ``last_rep``. Per ADL, one prototype
  per (recurrent sub-task, last_rep) pair.

Both classifiers share one encoder (channel and level item memories, per-channel value range
learned on the training frames), so a trial's frames are encoded once and every window is a
majority of already computed n-grams.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from shared_control.data import LABEL_SEP
from shared_control.errors import UnknownLabelError
from shared_control.recognition._adapt import adapt_recognizer, check_grid, default_grid
from shared_control.recognition._hdc_classifier import (
    ENCODERS,
    HDCClassifier,
)
from shared_control.recognition._persist import adl_from_state, adl_to_state
from shared_control.recognition._streaming import ADLStream, StreamingEncoder
from shared_control.recognition._validation import check_int, check_panel
from shared_control.recognition._windows import _ngrams, _trials, indicator_segments, window_starts

__all__ = ["ADLRecognizer", "indicator_segments", "window_starts"]

#: Separator of the prototype names (``"adl::subtask"``, ``"subtask::0"``).
_SEP = LABEL_SEP

class ADLRecognizer(BaseEstimator):
    """Recognise the ADL from 59-channel EMG windows; estimate "this is the last repetition".

    Parameters
    ----------
    dim : int, default=10_000
        Hypervector dimension D.
    window_frames : int, default=100
        Window length in frames (100 frames = 5 s at 20 Hz, the paper's).
    step_frames : int, default=40
        Shift between ADL windows in frames (2 s, the paper's).
    n_levels, ngram, clip_quantile, temperature :
        Encoder and probability parameters, as in :class:`HDCClassifier`.
    prototypes : {"subtask", "adl"}, default="subtask"
        ``"adl"``: one prototype per ADL. ``"subtask"``: one prototype per (ADL, sub-task at
        the window's centre frame), the ADL being that of the most similar prototype: an ADL's
        windows are multimodal (each sub-task has its own muscle pattern), and a single
        majority vector blurs them (measured in docs/recognition.md).
    indicator : bool, default=True
        Also fit the per-ADL last-repetition indicator (prototypes per recurrent sub-task and
        ``last_rep`` value).
    indicator_frames : int, default=15
        Frames at the end of a segment the indicator looks at (0.75 s; the cue of an ending
        loop is strongest just before the next sub-task, measured in docs/recognition.md).
    indicator_ngram : int, default=3
        N-gram length of the indicator's encoder (same spatial encoder as the ADL one).
    missing_value : float or None, default=0.0
        EMG readings exactly equal to this mark a dead electrode (a live electrode's MAV is
        never exactly 0): that channel is left out of the frame's spatial majority (see
        :class:`HDCClassifier`). None treats every value as data.
    encoder : {"weighted", "level"}, default="weighted"
        Spatial encoder of the ADL classifier and the indicators (see :class:`HDCClassifier`;
        the default was chosen on the flexemg recordings and the twin).
    anchor : float, default=0.04
        The weighted encoder's anchor (see :class:`HDCClassifier`).
    electrode_grid : 2-D int array-like or None, default=None
        Where each EMG channel sits on the electrode array, for the shift search of
        :meth:`adapt`: ``electrode_grid[r][c]`` is the channel at row ``r``, column ``c``
        (-1: no electrode). None: the paper's and the twin's array, channel ``k`` at row
        ``k % 4``, column ``k // 4`` (16 columns around the forearm, 4 rows along it).
    random_state : None, int, Generator or RandomState

    Attributes
    ----------
    classes_ : ndarray of str
        ADL names (sorted).
    classifier_ : HDCClassifier
        The ADL classifier; its classes are ``"adl::subtask"`` prototypes (or ADL names), and
        its encoder is shared with the indicators.
    prototype_adl_ : ndarray of str
        The ADL of each of ``classifier_.classes_``.
    indicators_ : dict[str, HDCClassifier]
        Per ADL with recurrent sub-tasks, a classifier over ``"subtask::0"`` / ``"subtask::1"``
        prototypes (1 = last repetition).
    recurrent_ : dict[str, tuple[str, ...]]
        The recurrent sub-task labels of each ADL.
    """

    def __init__(self, dim: int = 10_000, window_frames: int = 100, step_frames: int = 40,
                 n_levels: int | None = None, ngram: int = 5, clip_quantile: float = 0.0,
                 temperature: float = 0.01, prototypes: str = "subtask", indicator: bool = True,
                 indicator_frames: int = 15, indicator_ngram: int = 3,
                 missing_value: float | None = 0.0, encoder: str = "weighted",
                 anchor: float = 0.04, electrode_grid=None, random_state=None) -> None:
        self.dim = dim
        self.electrode_grid = electrode_grid
        self.encoder, self.anchor = encoder, anchor
        self.window_frames, self.step_frames = window_frames, step_frames
        self.n_levels, self.ngram, self.clip_quantile = n_levels, ngram, clip_quantile
        self.temperature, self.prototypes = temperature, prototypes
        self.indicator, self.indicator_frames = indicator, indicator_frames
        self.indicator_ngram, self.missing_value = indicator_ngram, missing_value
        self.random_state = random_state

    def _hdc(self) -> HDCClassifier:
        return HDCClassifier(dim=self.dim, n_levels=self.n_levels, ngram=self.ngram,
                             clip_quantile=self.clip_quantile, temperature=self.temperature,
                             missing_value=self.missing_value, encoder=self.encoder,
                             anchor=self.anchor, random_state=self.random_state)

    def _check_params(self) -> None:
        w = check_int(self.window_frames, "window_frames", 1)
        check_int(self.step_frames, "step_frames", 1)
        n = check_int(self.ngram, "ngram", 1)
        if w < n:
            raise ValueError(f"window_frames={w} is shorter than ngram={n}")
        wi = check_int(self.indicator_frames, "indicator_frames", 1)
        ni = check_int(self.indicator_ngram, "indicator_ngram", 1)
        if wi < ni:
            raise ValueError(f"indicator_frames={wi} is shorter than indicator_ngram={ni}")
        if self.prototypes not in ("subtask", "adl"):
            raise ValueError(f"prototypes must be 'subtask' or 'adl', got {self.prototypes!r}")
        if self.encoder not in ENCODERS:
            raise ValueError(f"encoder must be one of {ENCODERS}, got {self.encoder!r}")
        if self.electrode_grid is not None:
            check_grid(self.electrode_grid, 1 << 20, "electrode_grid")

    # ------------------------------------------------------------------------------ fitting
    def fit(self, data, y=None) -> ADLRecognizer:
        """Fit from a :class:`~shared_control.data.Dataset` or a sequence of ``Trial``.

        Every trial contributes its ADL windows; trials shorter than ``window_frames`` frames
        contribute none (a ValueError if no trial gives a window).
        """
        self._check_params()
        trials = _trials(data)
        n_ch = trials[0].emg.shape[1]
        for t in trials:
            if t.emg.shape[1] != n_ch:
                raise ValueError(f"trial {t.id}: {t.emg.shape[1]} EMG channels, the first trial "
                                 f"has {n_ch}")
        clf = self._hdc()
        clf.init_encoder(np.concatenate([t.emg for t in trials]))
        W = int(self.window_frames)
        recurrent: dict[str, set[str]] = {}
        for t in trials:
            recurrent.setdefault(t.adl, set()).update(s.label for s in t.segments() if s.last_rep)
        # Encode every trial once; derive ADL windows and indicator windows from its n-grams.
        adl_vecs, adl_lab = [], []
        ind_vecs: dict[str, list[np.ndarray]] = {}
        ind_lab: dict[str, list[str]] = {}
        for t in trials:
            v, lab, iv, il = self._encode_trial(clf, t, recurrent.get(t.adl, ()))
            if lab:
                adl_vecs.append(v)
                adl_lab.extend(lab)
            if il:
                ind_vecs.setdefault(t.adl, []).extend(iv)
                ind_lab.setdefault(t.adl, []).extend(il)
        if not adl_vecs:
            raise ValueError(f"no trial has window_frames={W} frames: nothing to fit")
        labels = np.array(adl_lab)
        clf.classes_ = np.unique(labels)
        clf._start_memory()
        clf.add_encoded(np.concatenate(adl_vecs), labels)
        self.classifier_ = clf
        self._set_prototypes(clf.classes_)
        self.recurrent_ = {a: tuple(sorted(r)) for a, r in recurrent.items()}
        self.indicators_ = {}
        for adl, vecs in ind_vecs.items():
            lab = np.array(ind_lab[adl])
            ind = self._share_encoder(np.unique(lab))
            ind.add_encoded(np.stack(vecs), lab)
            self.indicators_[adl] = ind
        self.n_channels_ = n_ch
        return self

    def _encode_trial(self, clf: HDCClassifier, t, recurrent) -> tuple:
        """ADL window vectors and labels of a trial, and its indicator vectors and labels.

        Returns ``(adl_vectors (n, n_words), adl_labels, indicator_vectors, indicator_labels)``
        (lists empty when the trial is too short or has no recurrent segment).
        """
        W, n, step = int(self.window_frames), int(self.ngram), int(self.step_frames)
        wi, ni = int(self.indicator_frames), int(self.indicator_ngram)
        if t.n_frames < min(n, ni):
            return None, [], [], []
        spatial = clf.encode_frames(clf._check_frames(t.emg))
        vecs, labels = None, []
        starts = window_starts(t.n_frames, W, step)
        if starts.size and t.n_frames >= n:
            vecs = clf.bundle_windows(clf.ngrams(spatial), starts, W - n + 1)
            if self.prototypes == "subtask":
                centre = np.asarray(t.subtask)[starts + W // 2]
                labels = [f"{t.adl}{_SEP}{c}" for c in centre]
            else:
                labels = [t.adl] * starts.size
        ind_vecs, ind_labels = [], []
        if self.indicator and t.n_frames >= ni:
            gi = _ngrams(spatial, ni, int(self.dim))
            for seg in t.segments():
                if seg.label not in recurrent:
                    continue
                v = self._end_window(clf, gi, seg.stop, wi, ni)
                if v is not None:
                    ind_vecs.append(v)
                    ind_labels.append(f"{seg.label}{_SEP}{int(seg.last_rep)}")
        return vecs, labels, ind_vecs, ind_labels

    @property
    def electrode_grid_(self) -> np.ndarray:
        """The electrode grid in use: ``electrode_grid`` or the default 4-row layout."""
        check_is_fitted(self, "classifier_")
        if self.electrode_grid is None:
            return default_grid(self.n_channels_)
        return np.asarray(self.electrode_grid)

    def _set_prototypes(self, names) -> None:
        # The ADL of each prototype, the ADL names and each prototype's column among them.
        self.prototype_adl_ = np.array([str(c).split(_SEP)[0] for c in names])
        self.classes_ = np.unique(self.prototype_adl_)
        self._proto_index = np.searchsorted(self.classes_, self.prototype_adl_)
        # Prototypes grouped by ADL, for one vectorised max per ADL (every ADL has one or more).
        self._proto_order = np.argsort(self._proto_index, kind="stable")
        self._proto_starts = np.searchsorted(self._proto_index[self._proto_order],
                                             np.arange(len(self.classes_)))

    @staticmethod
    def _end_window(clf: HDCClassifier, grams: np.ndarray, stop: int, window: int, n: int):
        # Window of ``window`` frames ending at frame ``stop`` (exclusive), fewer at the start.
        last = stop - n  # index of the last n-gram inside the window
        length = min(window, stop) - n + 1
        if length < 1 or last < 0:
            return None
        return clf.bundle_windows(grams, np.array([last - length + 1]), length)[0]

    def _share_encoder(self, classes: np.ndarray) -> HDCClassifier:
        ind = self._hdc()
        ind.ngram = self.indicator_ngram
        ind._adopt_encoder(self.classifier_)
        ind.classes_ = classes
        ind._start_memory()
        return ind

    # ---------------------------------------------------------------------------- inference
    def windows_from_trial(self, trial) -> np.ndarray:
        """The trial's ADL windows ``(n_windows, n_channels, window_frames)`` (see module doc)."""
        self._check_params()
        W = int(self.window_frames)
        starts = window_starts(trial.n_frames, W, int(self.step_frames))
        emg = np.asarray(trial.emg, dtype=np.float64)
        if starts.size == 0:
            return np.empty((0, emg.shape[1], W))
        return np.stack([emg[s : s + W].T for s in starts])

    def _adl_scores(self, vectors: np.ndarray) -> np.ndarray:
        # Best prototype similarity of each ADL, columns in ``classes_`` order.
        sims = self.classifier_.similarity_encoded(vectors)
        return np.maximum.reduceat(sims[:, self._proto_order], self._proto_starts, axis=1)

    def _encode_windows(self, windows) -> np.ndarray:
        check_is_fitted(self, "classifier_")
        X = check_panel(windows, "windows", self.n_channels_, int(self.ngram))
        return self.classifier_._transform(X)

    def predict(self, windows) -> np.ndarray:
        """ADL name of each EMG window ``(n_cases, n_channels, n_frames)``."""
        return self.predict_encoded(self._encode_windows(windows))

    def predict_encoded(self, vectors: np.ndarray) -> np.ndarray:
        """ADL names of already encoded window vectors."""
        return self.classes_[np.argmax(self._adl_scores(vectors), axis=1)]

    def predict_proba(self, windows) -> np.ndarray:
        """ADL probabilities ``(n_cases, n_adls)`` ordered by ``classes_``.

        ``softmax(best prototype similarity of each ADL / temperature)``.
        """
        return self.proba_encoded(self._encode_windows(windows))

    def proba_encoded(self, vectors: np.ndarray) -> np.ndarray:
        """:meth:`predict_proba` of encoded window vectors."""
        z = self._adl_scores(vectors) / float(self.temperature)
        z -= z.max(axis=1, keepdims=True)
        e = np.exp(z)
        return e / e.sum(axis=1, keepdims=True)

    def predict_trial(self, trial) -> tuple[np.ndarray, np.ndarray]:
        """ADL of every window of a whole trial, encoding each frame once.

        Returns
        -------
        labels : (n_windows,) str
        starts : (n_windows,) int, first frame of each window
        """
        check_is_fitted(self, "classifier_")
        vecs, starts = self.classifier_.encode_sequence(trial.emg, int(self.window_frames),
                                                        int(self.step_frames))
        if starts.size == 0:
            return np.empty(0, dtype=self.classes_.dtype), starts
        return self.predict_encoded(vecs), starts

    def indicator_windows(self, trial) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Indicator windows of a trial, their ``last_rep`` labels and sub-task names.

        Segments ending less than ``indicator_frames`` frames into the trial are left out.
        Returns ``(windows (n, n_channels, indicator_frames), labels (n,) bool, subtasks)``.
        """
        check_is_fitted(self, "classifier_")
        W = int(self.indicator_frames)
        rec = self.recurrent_.get(trial.adl, ())
        xs, ys, names = [], [], []
        for seg in trial.segments():
            if seg.label in rec and seg.stop >= W:
                xs.append(np.asarray(trial.emg[seg.stop - W : seg.stop], dtype=np.float64).T)
                ys.append(bool(seg.last_rep))
                names.append(seg.label)
        if not xs:
            return np.empty((0, self.n_channels_, W)), np.empty(0, dtype=bool), []
        return np.stack(xs), np.array(ys, dtype=bool), names

    def predict_last_rep_proba(self, emg_window, adl=None, subtask=None):
        """Probability that the segment ending with this EMG window is the last repetition.

        Parameters
        ----------
        emg_window : (n_channels, n_frames) or (n_cases, n_channels, n_frames) float
            The EMG frames up to the end of the sub-task; the indicator uses the last
            ``indicator_frames`` of them (the ADL, when not given, the whole window).
        adl : str, sequence of str or None
            The current ADL(s); None uses this recogniser's own prediction per window.
        subtask : str, sequence of str or None
            The sub-task that just ended (e.g. from :class:`SubtaskClassifier`); when given,
            only its two prototypes (last / not last) are compared, else all recurrent
            sub-tasks of the ADL and the probability mass of the "last" prototypes is returned.

        Returns
        -------
        float for one window, else ``(n_cases,)`` float64: ``sum of softmax(similarity /
        temperature)`` over the "last repetition" prototypes. ADLs or sub-tasks that never
        recur give 0.0.

        Raises
        ------
        UnknownLabelError
            For an ADL not seen in ``fit``.
        """
        check_is_fitted(self, "classifier_")
        x = np.asarray(emg_window)
        single = x.ndim == 2
        X = check_panel(x[None] if single else x, "emg_window", self.n_channels_,
                        int(self.indicator_ngram))
        m = X.shape[0]
        tail = X[:, :, -int(self.indicator_frames):]

        def per_case(v, name):
            if v is None:
                return np.full(m, None, dtype=object)
            if isinstance(v, str):
                return np.full(m, v, dtype=object)
            arr = np.asarray(v, dtype=object)
            if arr.shape != (m,):
                raise ValueError(f"{name} must be one name or {m} names, got shape {arr.shape}")
            return arr

        if adl is None:
            adls = self.predict(X).astype(object)
        else:
            adls = per_case(adl, "adl")
        subs = per_case(subtask, "subtask")
        known = set(self.classes_.tolist())
        bad = sorted({str(a) for a in adls if a not in known})
        if bad:
            raise UnknownLabelError(f"unknown ADL(s) {bad}; known: {sorted(known)}")
        out = np.zeros(m)
        vecs = None
        for i in range(m):
            ind = self.indicators_.get(adls[i])
            if ind is None:
                continue
            if vecs is None:  # every indicator shares the encoder: encode the tails once
                vecs = ind._transform(tail)
            out[i] = self._last_rep(ind, ind.similarity_encoded(vecs[i : i + 1])[0], subs[i])
        return float(out[0]) if single else out

    def _last_rep(self, ind: HDCClassifier, sims: np.ndarray, subtask) -> float:
        # Softmax mass of the "last repetition" prototypes among those of ``subtask`` (all
        # recurrent sub-tasks when None); 0.0 when the sub-task has no prototype.
        names = [str(c).rsplit(_SEP, 1) for c in ind.classes_]
        keep = np.ones(len(names), dtype=bool)
        if subtask is not None:
            keep = np.array([nm[0] == subtask for nm in names])
            if not keep.any():
                return 0.0
        last = np.array([nm[1] == "1" for nm in names])[keep]
        z = sims[keep] / float(self.temperature)
        e = np.exp(z - z.max())
        return float(e[last].sum() / e.sum())

    def indicator_states(self, emg_window, adl: str, labels) -> np.ndarray:
        """P(last repetition) of the segment ending with ``emg_window``, for every sub-task.

        Element ``i`` equals ``predict_last_rep_proba(emg_window, adl, subtask=labels[i])``
        (0.0 for sub-tasks that never recur), computed with one encoding of the window's last
        ``indicator_frames`` frames: the per-state evidence a Bayesian filter over the ADL's
        sub-tasks needs.

        Parameters
        ----------
        emg_window : (n_channels, n_frames) float
            EMG frames up to the end of the segment, ``n_frames >= indicator_ngram``.
        adl : str
            The current ADL.
        labels : sequence of str
            The ADL's sub-tasks (e.g. the profile's order).

        Returns
        -------
        (len(labels),) float64

        Raises
        ------
        UnknownLabelError
            For an ADL not seen in ``fit``.
        ValueError
            For a window of the wrong shape or with NaN / infinite values.
        """
        check_is_fitted(self, "classifier_")
        if adl not in set(self.classes_.tolist()):
            raise UnknownLabelError(f"unknown ADL {adl!r}; known: {self.classes_.tolist()}")
        labels = list(labels)
        out = np.zeros(len(labels))
        ind = self.indicators_.get(adl)
        if ind is None or not labels:
            return out
        x = np.asarray(emg_window)
        if x.ndim != 2:
            raise ValueError(f"emg_window must be (n_channels, n_frames), got shape {x.shape}")
        tail = check_panel(x[None, :, -int(self.indicator_frames):], "emg_window",
                           self.n_channels_, int(self.indicator_ngram))
        sims = ind.similarity_encoded(ind._transform(tail))[0]
        for i, lab in enumerate(labels):
            out[i] = self._last_rep(ind, sims, lab)
        return out

    def stream(self, window_frames: int | None = None) -> ADLStream:
        """A frame-by-frame view of this recogniser (see :class:`ADLStream`).

        Parameters
        ----------
        window_frames : int, optional
            ADL window length (frames); default ``window_frames``.
        """

        check_is_fitted(self, "classifier_")
        return ADLStream(self, int(self.window_frames) if window_frames is None
                         else window_frames)

    def streaming_encoder(self) -> StreamingEncoder:
        """Frame-by-frame encoder of the ADL classifier over the last ``window_frames`` frames."""
        check_is_fitted(self, "classifier_")
        return self.classifier_.streaming_encoder(int(self.window_frames))

    def partial_fit(self, data) -> ADLRecognizer:
        """Add the ADL windows of more trials to the prototypes (online update, same encoder).

        Windows whose (ADL, sub-task) prototype does not exist yet start a new prototype of
        that ADL; ADLs not seen in the first ``fit`` raise :class:`UnknownLabelError`.
        """
        check_is_fitted(self, "classifier_")
        clf = self.classifier_
        for t in self._check_trials(data):
            vecs, lab, _, _ = self._encode_trial(clf, t, ())
            if not lab:
                continue
            self._add_prototypes(lab)
            clf.add_encoded(vecs, np.array(lab))
        return self

    def _check_trials(self, data) -> list:
        # Trials of known ADLs with the fitted channel count (else UnknownLabelError / ValueError).
        trials = _trials(data)
        known = set(self.classes_.tolist())
        for t in trials:
            if t.adl not in known:
                raise UnknownLabelError(f"trial {t.id}: unknown ADL {t.adl!r}; known: "
                                        f"{sorted(known)}")
            if np.ndim(t.emg) != 2 or t.emg.shape[1] != self.n_channels_:
                raise ValueError(f"trial {t.id}: {np.shape(t.emg)[-1]} EMG channels, the model "
                                 f"was fitted with {self.n_channels_}")
        return trials

    def _add_prototypes(self, labels) -> None:
        # New (ADL, sub-task) prototypes of known ADLs start empty.
        new = sorted(set(labels) - set(self.classifier_.classes_.tolist()))
        if new:
            self.classifier_._add_classes(new)
            self._set_prototypes(self.classifier_.classes_)

    def adapt(self, data, *, weight: float | None = 0.5, renormalize: bool = True,
              shift: bool = True, max_shift=(1, 1)) -> ADLRecognizer:
        """Recalibrate on a few trials of a new session, in place, without the old data.

        The rules of :meth:`HDCClassifier.adapt`, on the shared encoder: the channel value
        range is learned again on the new trials' frames, the channel item memory is shifted
        over :attr:`electrode_grid` to the shift that best explains the new ADL windows, and
        the ADL prototypes and the last-repetition indicators are bundled with the new
        windows (weight ``weight`` on the new session).

        Parameters
        ----------
        data : Dataset or sequence of Trial
            Labelled trials of the new session (ADLs from ``classes_``).
        weight : float in (0, 1] or None, default=0.5
        renormalize : bool, default=True
        shift : bool, default=True
            Search the electrode shift.
        max_shift : (int, int), default=(1, 1)
            Largest shift tried (grid rows, columns).

        Returns
        -------
        self
            ``shift_`` holds the chosen shift.

        Raises
        ------
        ValueError
            For no trials, another EMG channel count, non-finite EMG or bad options.
        UnknownLabelError
            For an ADL the recogniser does not know.
        """
        check_is_fitted(self, "classifier_")
        return adapt_recognizer(self, self._check_trials(data), weight=weight,
                                renormalize=renormalize, shift=shift, max_shift=max_shift)

    # --------------------------------------------------------------------------- persistence
    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """The fitted recogniser as JSON-able metadata and plain arrays (see :meth:`from_state`).

        The ADL classifier is nested under ``classifier`` (with the encoder), the indicator of
        the ``i``-th ADL of ``indicator_adls`` under ``indicator<i>`` (prototypes only: the
        indicators share the ADL classifier's encoder).
        """
        return adl_to_state(self)

    @classmethod
    def from_state(cls, meta: dict, arrays: dict[str, np.ndarray]) -> ADLRecognizer:
        """Rebuild a fitted recogniser from :meth:`to_state` output, checking every field.

        Raises
        ------
        ModelFormatError
            Naming the field or array that is missing, mistyped, out of range or inconsistent
            (for example a classifier whose parameters differ from the recogniser's).
        """
        return adl_from_state(cls, meta, arrays, HDCClassifier)
