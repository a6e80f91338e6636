"""Training of every layer from a labelled dataset: :func:`fit_layers` (see ``_layers.py``)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from shared_control._numbers import check_number
from shared_control._rng import as_generator
from shared_control.control._checks import check_trials
from shared_control.control._implausible import hold_implausible
from shared_control.control._layers import AdlModels, FittedLayers
from shared_control.control._sensors import SensorRanges
from shared_control.control._windows import (
    CURRENT_STEP_FRAMES,
    current_windows,
    held_so_far,
    segment_windows,
)
from shared_control.data import FORCE_STATES
from shared_control.errors import DataFormatError
from shared_control.intent import IntentModel
from shared_control.recall import ReactiveRecall
from shared_control.recognition import ADLRecognizer, EMGSubtaskClassifier, SubtaskClassifier

__all__ = ["EMG_SUBTASK_FRAMES", "EMG_SUBTASK_STEP_FRAMES", "RECENT_STEP_FRAMES",
           "RECENT_WINDOW_FRAMES", "SIDE_KERNELS_SHARE", "fit_layers", "side_kernels"]

#: Trailing EMG frames of the EMG sub-task model (chosen against 3 and 10 frames on the twin
#: and flexemg; docs/tuning-log.md).
EMG_SUBTASK_FRAMES = 5

#: Accelerometer window of the recent-motion classifier, frames (1.5 s; 20 and 45 were no
#: better; docs/tuning-log.md).
RECENT_WINDOW_FRAMES = 30

#: The recent-motion and accelerometer ADL classifiers' share of the sub-task classifier's
#: kernels (2,000 of the default 10,000).
SIDE_KERNELS_SHARE = 0.2


def side_kernels(n_kernels: int) -> int:
    """Kernels of the recent-motion and accelerometer ADL classifiers for a controller of
    ``n_kernels``: :data:`SIDE_KERNELS_SHARE` of them, at least MiniRocket's 84."""
    return max(84, round(SIDE_KERNELS_SHARE * int(n_kernels)))

#: Spacing of the EMG sub-task training windows, frames (neighbours overlap by design).
EMG_SUBTASK_STEP_FRAMES = 2

#: Spacing of the recent-motion classifier's training windows, frames (short windows: more
#: of them, each cheap).
RECENT_STEP_FRAMES = 5


def fit_layers(profile, dataset, *, dim: int = 10_000, window_frames: int = 100,
               adl_every_frames: int = 40, n_kernels: int = 10_000,
               recall_variant: str = "two_pv", subtask_windows: str = "current",
               acc_adl_kernels: int = 2_000,
               subtask_cv: str = "trials", acc_adl_cv: str = "windows",
               emg_subtask_frames: int | None = EMG_SUBTASK_FRAMES,
               recent_window_frames: int | None = RECENT_WINDOW_FRAMES,
               recent_kernels: int = 2_000, acc_features="auto",
               subtask_onset_frames: int = 3, random_state=None, adl_recognizer=None,
               subtask_models: dict | None = None,
               recall_model=None, progress: Callable[[str, int, int], None] | None = None,
               ) -> FittedLayers:
    """Train every layer on ``dataset`` (see the module docstring).

    Parameters
    ----------
    profile : Profile
    dataset : Dataset
        Labelled trials; every trial at least ``window_frames`` long.
    dim : int
        Hypervector dimension of the ADL recognizer, its indicator and recall, bits.
    window_frames, adl_every_frames : int
        EMG / accelerometer window and ADL window shift, frames.
    n_kernels : int
        ROCKET kernels of each sub-task classifier.
    recall_variant : str
        ``ReactiveRecall`` variant.
    subtask_windows : {"current", "segments"}
        Training windows of the sub-task classifiers (``tracker.windows``).
    acc_adl_kernels : int
        MiniRocket kernels of the accelerometer ADL classifier (trained on the windows ending
        every ``CURRENT_STEP_FRAMES`` frames of every trial, labelled with the trial's ADL);
        0: none. Fewer kernels than the sub-task classifiers: it runs on the ADL recognizer's
        frames and must stay cheap.
    subtask_cv, acc_adl_cv : {"trials", "windows"}
        How the sub-task and recent-motion classifiers (``subtask_cv``) and the
        accelerometer ADL classifier (``acc_adl_cv``) choose their ridge penalty, temperature
        and feature set: on leave-one-trial-out predictions (``"trials"``: windows of one
        trial overlap, so they are held out together) or exact leave-one-out over windows
        (``"windows"``, as ``SubtaskClassifier.fit`` without groups). On the tuning subjects
        of the twin (leave-one-trial-out streaming) trials gave the sub-task classifiers
        fewer errors across trials, and the stream fewer sub-task errors and actuation changes
        at difficulty 1.0 and 1.5; for the ADL classifier they cost 2 points of ADL accuracy
        at 1.5, so it keeps windows (docs/tuning-log.md).
    emg_subtask_frames : int or None
        Trailing EMG frames of the per-ADL :class:`~shared_control.recognition.
        EMGSubtaskClassifier` (trained on the windows ending at every
        :data:`EMG_SUBTASK_STEP_FRAMES`-th frame of each trial, labelled with that frame's
        sub-task); None: no EMG sub-task evidence.
    recent_window_frames : int or None
        Accelerometer window of the per-ADL recent-motion classifier, frames (a
        ``SubtaskClassifier`` with ``recent_kernels`` kernels on the windows ending every
        :data:`RECENT_STEP_FRAMES` frames, labelled with the sub-task of their last frame): it
        sees the newest movement undiluted by the long window's past. None: none.
    recent_kernels : int
        MiniRocket kernels of the recent-motion classifier.
    acc_features : "auto" or tuple of str
        ``SubtaskClassifier(features=)`` of the sub-task, recent-motion and accelerometer ADL
        classifiers.
    subtask_onset_frames : int
        Onset windows of the sub-task classifier: its training set also holds the windows
        ending at each of the first this many frames of every sub-task
        (``current_windows(onset_frames=)``), labelled with the new sub-task. 0: none (the
        windows every :data:`CURRENT_STEP_FRAMES` frames only). 3 cut the latency at a
        boundary on the twin (docs/tuning-log.md).
    random_state : None, int or Generator
        Seeds every layer.
    adl_recognizer, subtask_models, recall_model : optional
        Already fitted parts to reuse (experiments share them within a fold);
        ``subtask_models`` is a dict by ADL of ``CompiledSubtask``.
    progress : callable, optional
        ``progress(stage, done, total)`` after each stage.

    Raises
    ------
    UnknownLabelError
        A trial's ADL or sub-task is not in the profile.
    DataFormatError
        No trials, a trial shorter than the window, mixed channel counts, an ADL with
        fewer than two sub-tasks in training, or a trial without a plausible frame.

    Warns
    -----
    UserWarning
        For each trial with physically implausible frames: they are dropped from the sensor
        ranges and held (the last plausible frame) for the layers (:func:`hold_implausible`).
    """
    for name, cv in (("subtask_cv", subtask_cv), ("acc_adl_cv", acc_adl_cv)):
        if cv not in ("trials", "windows"):
            raise ValueError(f"{name} must be 'trials' or 'windows', got {cv!r}")
    if subtask_windows not in ("current", "segments"):
        raise ValueError(f"subtask_windows must be 'current' or 'segments', got "
                         f"{subtask_windows!r}")
    trials = list(dataset.trials)
    w = ws = int(window_frames)
    rw = None if not recent_window_frames else int(recent_window_frames)
    if rw is not None and not 9 <= rw <= w:
        raise ValueError(f"recent_window_frames must be None or in [9, window_frames={w}], "
                         f"got {rw}")
    check_number(subtask_onset_frames, "subtask_onset_frames", low=0, high=w, integer=True)
    check_trials(trials, profile, w)
    # The ranges drop implausible frames (and warn); the layers see them held.
    ranges = SensorRanges.of(trials)
    trials = hold_implausible(trials)
    by_adl: dict[str, list] = {}
    for t in trials:
        by_adl.setdefault(t.adl, []).append(t)
    total = len(by_adl) + 4
    done = 0

    def step(stage: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(stage, done, total)

    seeds = [int(s) for s in as_generator(random_state).integers(0, 2**31 - 1, size=3)]
    if adl_recognizer is None:
        adl_recognizer = ADLRecognizer(dim=int(dim), window_frames=w,
                                       step_frames=int(adl_every_frames),
                                       random_state=seeds[0]).fit(trials)
    step("ADL recognizer")
    subtask = dict(subtask_models or {})
    durations: dict[str, list[float]] = {}
    stds: dict[str, list[float]] = {}
    priors: dict[str, list[float]] = {}
    force_counts: dict[str, np.ndarray] = {}
    held_counts: dict[str, np.ndarray] = {}
    recent: dict[str, object] = {}
    recent_priors: dict[str, list[float]] = {}
    emg_subtask: dict[str, EMGSubtaskClassifier] = {}
    fs_index = {f: i for i, f in enumerate(FORCE_STATES)}
    for adl, ts in by_adl.items():
        labels = tuple(profile.subtasks(adl))
        sub_index = {s: i for i, s in enumerate(labels)}
        fc = np.zeros((len(labels), len(FORCE_STATES)))
        for t in ts:
            np.add.at(fc, ([sub_index[str(s)] for s in t.subtask],
                           [fs_index[str(f)] for f in t.force_state]), 1.0)
        force_counts[adl] = fc
        hc = np.zeros((len(labels), 2))
        for t in ts:
            np.add.at(hc, ([sub_index[str(s)] for s in t.subtask],
                           held_so_far(t.force_state).astype(np.intp)), 1.0)
        held_counts[adl] = hc
        acc, y, groups = [], [], []
        length = {s: [] for s in labels}
        for i, t in enumerate(ts):
            a, _, segs = segment_windows(t, ws)
            if subtask_windows == "current":
                a, lab = current_windows(t, ws, CURRENT_STEP_FRAMES,
                                         int(subtask_onset_frames))
                y += lab
            else:
                y += [s.label for s in segs]
            acc.append(a)
            groups += [i] * len(a)
            for s in segs:
                length[s.label].append(s.stop - s.start)
        if adl not in subtask:
            if len(set(y)) < 2:
                raise DataFormatError(f"ADL {adl!r}: the training trials show fewer than two "
                                      "sub-tasks; the sub-task classifier needs two or more")
            clf = SubtaskClassifier(n_kernels=int(n_kernels), features=acc_features,
                                    random_state=seeds[1])
            g = np.array(groups) if subtask_cv == "trials" else None
            subtask[adl] = clf.fit(np.concatenate(acc), np.array(y), g).compile(labels)
        if rw is not None:
            xs, ys, gs = [], [], []
            for i, t in enumerate(ts):
                a, lab = current_windows(t, rw, RECENT_STEP_FRAMES)
                xs.append(a)
                ys += lab
                gs += [i] * len(a)
            if len(set(ys)) >= 2:
                clf = SubtaskClassifier(n_kernels=int(recent_kernels),
                                        features=acc_features, random_state=seeds[1])
                g = np.array(gs) if subtask_cv == "trials" else None
                recent[adl] = clf.fit(np.concatenate(xs), np.array(ys), g).compile(labels)
                c = np.array([ys.count(s) for s in labels], dtype=np.float64)
                recent_priors[adl] = (c / c.sum()).tolist()
        if emg_subtask_frames:
            k = int(emg_subtask_frames)
            xs, ys = [], []
            for t in ts:
                ends = np.arange(k, t.n_frames + 1, EMG_SUBTASK_STEP_FRAMES)
                win = np.lib.stride_tricks.sliding_window_view(t.emg, k, axis=0)
                xs.append(win[ends - k])
                ys += [str(t.subtask[e - 1]) for e in ends]
            if len(set(ys)) >= 2:
                emg_subtask[adl] = EMGSubtaskClassifier(frames=k).fit(np.concatenate(xs), ys)
        every = [v for vs in length.values() for v in vs]
        overall, overall_std = float(np.mean(every)), float(np.std(every))
        durations[adl] = [float(np.mean(length[s])) if length[s] else overall for s in labels]
        stds[adl] = [float(np.std(length[s])) if len(length[s]) > 1 else overall_std
                     for s in labels]
        counts = np.array([y.count(s) for s in labels], dtype=np.float64)
        priors[adl] = (counts / counts.sum()).tolist()
        step(f"sub-task classifier {adl}")

    acc_adl = None
    if acc_adl_kernels and len(by_adl) > 1:
        adls = tuple(str(c) for c in adl_recognizer.classes_)
        xs, ys, gs = [], [], []
        for t in trials:
            a, _ = current_windows(t, w, CURRENT_STEP_FRAMES)
            xs.append(a)
            ys += [t.adl] * len(a)
            # One trial holds one ADL: hold out the trial number across ADLs instead.
            gs += [t.trial] * len(a)
        clf = SubtaskClassifier(n_kernels=int(acc_adl_kernels), features=acc_features,
                                random_state=seeds[1])
        acc_adl = clf.fit(np.concatenate(xs), np.array(ys),
                          np.array(gs) if acc_adl_cv == "trials" else None).compile(adls)
    step("accelerometer ADL classifier")
    loop_counts = {adl: {loop.last: [seq.count(loop.last) for a, seq in dataset.sequences()
                                     if a == adl] for loop in profile.loops(adl)}
                   for adl in by_adl}
    intent = IntentModel(alpha=0.1).fit(
        dataset.sequences(), dataset.indicators(),
        labels={a: profile.subtasks(a) for a in by_adl},
    )
    step("intent model")
    if recall_model is None:
        recall_model = ReactiveRecall(variant=recall_variant, dim=int(dim),
                                      random_state=seeds[2]).fit(profile)
    step("recall")
    seqs = dataset.sequences()
    per_adl = {adl: AdlModels(
        subtask=subtask[adl], duration=durations[adl], class_prior=priors[adl],
        loop_counts=loop_counts[adl], duration_std=stds[adl], force_counts=force_counts[adl],
        held_counts=held_counts[adl], sequences=[list(q) for a, q in seqs if a == adl],
        recent=recent.get(adl), recent_prior=recent_priors.get(adl),
        emg_subtask=emg_subtask.get(adl)) for adl in by_adl}
    return FittedLayers(profile, adl_recognizer, intent, recall_model, per_adl,
                        subtask_window_frames=ws, ranges=ranges,
                        acc_adl_model=acc_adl, recent_window_frames=rw,
                        frame_rate_hz=float(trials[0].frame_rate_hz))
