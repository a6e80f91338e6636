"""The paper's Fig. 4b and its future work: integrated layers, error accumulation and correction.

Usage::

    from shared_control.data import default_profile
    from shared_control.data.synthetic import generate
    from shared_control.experiments import integration
    profile = default_profile()
    dataset = generate(profile, n_subjects=4, n_trials=5, seed=0)
    result = integration.run(dataset, profile, dim=10_000, n_jobs=2)
    integration.plot(result, "fig4b_integration.png")

``run(dataset, profile, *, dim=10_000, n_jobs=1, n_kernels=10_000, random_state=0,
evidence_weight=0.5, indicator_weight=0.25, habit_kappa=1.0, stream_subject="first",
max_stream_trials=None, controller_params=None) -> dict`` does a
leave-one-trial-out within each subject (the paper's protocol; 5 folds per subject). In a fold
the layers are fitted once on the subject's other trials (ADL recognizer + EMG indicator,
one sub-task classifier per ADL, the DBN; the recall layer depends only on the profile and is
fitted once per run) and reused by every evaluation of the held-out trials:

- **sub-task prediction** from ``t = 1`` over every segment (repetitions included), the
  accuracy of ``argmax P(s_t | s_{t-1}, indicator_{t-1})`` with

  - ``ideal``: the true previous sub-task and true indicator (the intent layer's Fig. 4a input);
  - ``ideal_emg_indicator``: the true previous sub-task and the EMG indicator's hard decision
    (what the paper's Fig. 4a used: only the sub-task input changes in its Fig. 4b);
  - ``integrated``: the previous sub-task recognised by the sub-task classifier on the window of
    segment ``t-1`` (the segment's frames resampled to 100, recognition's default
    ``subtask_windows(mode="segment")``) given the true ADL, and the EMG indicator's hard
    decision for that recognised sub-task (the paper's Fig. 4b);
  - ``integrated_true_indicator``: recognised sub-task, true indicator (isolates the
    accelerometer classifier's share of the loss);
  - ``corrected``: error correction by Bayesian forward filtering
    (:func:`shared_control.control.offline.filter_sequence`): the classifier posterior divided
    by its class prior (tempered by ``evidence_weight``) is the likelihood of segment ``t-1``,
    combined with the DBN prior carried from ``t-2``, which re-estimates segment ``t-1`` before
    predicting ``t``; the indicator is a latent node with the EMG indicator as per-state
    evidence (likelihood ratio tempered by ``indicator_weight``) and the loop hazard as prior,
    the turn count being marginalised exactly; the user's second-order habits
    (:class:`~shared_control.control.offline.HabitContext`, the training trials' counts of
    ``(s_{t-2}, s_{t-1}, s_t)`` shrunk to the DBN with ``habit_kappa`` pseudo-counts) replace
    the DBN's first-order transition outside the loops' last sub-tasks;
  - ``corrected_first_order``: the same filter with the DBN's first-order transitions only
    (the share of the correction that needs no habit model);
  - ``ideal_second_order``: the true previous two sub-tasks and the true indicator through the
    same second-order model (the ideal of ``corrected``; ``ideal`` is first order, so
    ``corrected`` can beat it).

  Each has ``mean`` (over (subject, ADL) cells, as the intent experiment), ``pooled``,
  ``per_adl[adl] = {"mean", "std", "per_subject"}`` and ``per_subject``; ``loss`` holds
  ``ideal - integrated`` and ``ideal - corrected`` (overall, ``per_adl``, ``per_subject``) and
  ``vs_emg_indicator`` (the same against ``ideal_emg_indicator``).
- **layer 1** figures on the same folds: sub-task classifier accuracy per segment, EMG indicator
  accuracy on recurrent segments, ADL accuracy per EMG window.
- **end-to-end actuation accuracy**, frame by frame on the held-out trials: the fraction of
  frames whose actuation equals the profile's actuation for the true (ADL, sub-task, force
  state). ``oracle_segmentation``: the segment boundaries are known (the prediction for segment
  ``t`` is made when ``t-1`` ends), the ADL is the recognizer's output on the latest complete
  EMG window (safe actuation before the first one), for the ``integrated`` and ``corrected``
  sub-task predictions. ``streaming``: the streaming :class:`~shared_control.control.
  SharedController` (its defaults, updated by ``controller_params``) replayed frame by frame
  over the held-out trials of ``stream_subject`` (``"first"``, ``"all"``, a name or a list; no
  boundaries given; fail-safe decisions count as wrong unless the safe actuation happens to be
  right), with and without correction (``uncorrected``: the ADL switches after two agreeing
  recognitions, a segment tracker uses hard labels): ``accuracy``, ``subtask_accuracy``
  (ADL and sub-task right), ``safe_fraction``, ``reasons`` and ``per_subject``.

``plot(result, path)`` draws the per-ADL accuracies (ideal, integrated, corrected) side by side
with the losses, and the end-to-end actuation accuracies, as a PNG.
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from joblib import Parallel, delayed
from matplotlib.ticker import PercentFormatter
from sklearn.base import clone

from shared_control.control import ADLHysteresis, SegmentTracker, SharedController, fit_layers
from shared_control.control.offline import HabitContext, filter_sequence, segment_windows
from shared_control.experiments._plotting import percent_axis
from shared_control.recall import ReactiveRecall
from shared_control.recognition import SubtaskClassifier, subtask_windows

__all__ = ["PAPER", "plot", "run"]

#: The paper's reported figures (Sec. IV-D, Fig. 4b) and the target of this project's issue 6.
PAPER: dict[str, Any] = {
    "ideal_mean": 0.92,
    "integration_loss": 0.10,
    "worst": {"subject": 4, "adl": "tie_shoelaces"},
    "target_corrected_loss": 0.03,
    "note": ("integration of the accelerometer sub-task classifier into the DBN costs about 10 "
             "points of next-sub-task accuracy on average; error correction is future work"),
}

_PRED = ("ideal", "ideal_emg_indicator", "integrated", "integrated_true_indicator", "corrected",
         "corrected_first_order", "ideal_second_order")


def _cell_add(cells: dict, key, hits: int, total: int) -> None:
    c = cells.setdefault(key, [0, 0])
    c[0] += int(hits)
    c[1] += int(total)


def _evaluate_fold(dataset, profile, subject, trial_no, dim, n_kernels, seed, weight, recall,
                   stream: bool, max_stream_trials, controller_params=None,
                   indicator_weight=0.25, habit_kappa=1.0):
    mine = dataset.select(subject=subject)
    train = mine.select(trials=[t for t in {tr.trial for tr in mine.trials} if t != trial_no])
    test = [t for t in mine.trials if t.trial == trial_no]
    cparams = dict(controller_params or {})
    # Validates the streamed controller's parameters before any fitting.
    probe = SharedController(profile, dim=dim, n_kernels=n_kernels, random_state=seed,
                             **cparams).check_params()
    tracker = probe.subtask_tracker_
    # The offline evaluation classifies "the window of segment t-1" as the paper (the segment's
    # own frames resampled to 100, recognition's default); the streaming controller can only
    # see the 100 frames ending now, so it gets classifiers trained on those ("end" windows).
    seg_models, seg_prior = {}, {}
    for adl in sorted({t.adl for t in train.trials}):
        ts = [t for t in train.trials if t.adl == adl]
        X = np.concatenate([subtask_windows(t, 100, mode="segment")[0] for t in ts])
        y = np.concatenate([subtask_windows(t, 100, mode="segment")[1] for t in ts])
        clf = SubtaskClassifier(n_kernels=int(n_kernels), random_state=seed).fit(X, y)
        seg_models[adl] = clf.compile(profile.subtasks(adl))
        # The filter divides by the class prior of *these* classifiers (one window per
        # segment), whatever windows the streamed controller's classifiers were trained on.
        counts = np.array([np.sum(y == s) for s in profile.subtasks(adl)], dtype=np.float64)
        seg_prior[adl] = counts / counts.sum()
    kw = probe.layer_params()
    if not stream:  # the evidence models only serve the streamed controller
        kw.update(acc_adl_kernels=0, emg_subtask_frames=None, recent_window_frames=None)
    layers = fit_layers(profile, train, **kw, recall_model=recall,
                        subtask_models=None if stream else seg_models)
    # The user's second-order habits, from the same training trials as the DBN.
    habits = {}
    if habit_kappa is not None:
        for adl in seg_models:
            seqs = [seq for a, seq in train.sequences() if a == adl]
            habits[adl] = HabitContext(profile.subtasks(adl), seqs, float(habit_kappa),
                                       [lp.last for lp in profile.loops(adl)])
    rec, intent = layers.adl_recognizer, layers.intent
    W = int(probe.window_frames)
    act_table: dict[tuple[str, str, str], str] = {}

    def act(adl, sub, fs):
        key = (adl, sub, fs)
        if key not in act_table:
            act_table[key] = recall.recall(adl, sub, fs)[0]
        return act_table[key]

    cells = {k: {} for k in (*_PRED, "subtask_clf", "indicator", "adl_window",
                             "act_integrated", "act_corrected", "act_ideal")}
    for t in test:
        adl = t.adl
        if adl not in seg_models:
            continue
        labels = tuple(profile.subtasks(adl))
        index = {s: i for i, s in enumerate(labels)}
        _, emg_w, segs = segment_windows(t, W)
        truth = np.array([index[s.label] for s in segs])
        true_ind = [int(s.last_rep) for s in segs]
        post = seg_models[adl].predict_proba(subtask_windows(t, W, mode="segment")[0])
        raw = post.argmax(axis=1)
        # Per-state EMG indicator: ind_s[i, j] = P(last rep | segment i is sub-task j, EMG).
        ind_s = np.stack([rec.indicator_states(emg_w[i], adl, labels) for i in range(len(segs))])
        ind_p = ind_s[np.arange(len(segs)), raw]  # the indicator of the recognised sub-task
        key = (subject, adl)
        _cell_add(cells["subtask_clf"], key, np.sum(raw == truth), len(segs))
        rec_mask = np.array([s.label in rec.recurrent_.get(adl, ()) for s in segs])
        if rec_mask.any():
            _cell_add(cells["indicator"], key,
                      np.sum((ind_p[rec_mask] >= 0.5) == np.array(true_ind)[rec_mask]),
                      int(rec_mask.sum()))
        n = len(segs)
        if n < 2:
            continue

        def row(prev, ind, adl=adl):
            _, m = intent.transition_matrix(adl, float(ind))
            return m[prev]

        emg_true = ind_s[np.arange(n), truth] >= 0.5
        preds = {
            "ideal": [int(np.argmax(row(truth[i - 1], true_ind[i - 1]))) for i in range(1, n)],
            "ideal_emg_indicator": [int(np.argmax(row(truth[i - 1], float(emg_true[i - 1]))))
                                    for i in range(1, n)],
            "integrated": [int(np.argmax(row(raw[i - 1], float(ind_p[i - 1] >= 0.5))))
                           for i in range(1, n)],
            "integrated_true_indicator": [int(np.argmax(row(raw[i - 1], true_ind[i - 1])))
                                          for i in range(1, n)],
        }
        t0, t1 = layers.transition(adl, 0.0), layers.transition(adl, 1.0)
        ctx = habits.get(adl)
        for name, c in (("corrected", ctx), ("corrected_first_order", None)):
            pc = filter_sequence(post[:-1], t0, t1, ind_s[:-1], layers.indicator_prior(adl),
                                 layers.initial(adl), seg_prior[adl], weight,
                                 layers.loop_hazard(adl), indicator_weight=indicator_weight,
                                 context=c)
            preds[name] = [int(v) for v in pc]
        ideal2 = []
        for i in range(1, n):
            trans = t1 if true_ind[i - 1] else t0
            if ctx is None:
                ideal2.append(int(np.argmax(trans[truth[i - 1]])))
                continue
            joint = np.zeros((len(labels) + 1, len(labels)))
            joint[truth[i - 2] if i >= 2 else len(labels), truth[i - 1]] = 1.0
            ideal2.append(int(np.argmax(ctx.predict(joint, trans).sum(axis=0))))
        preds["ideal_second_order"] = ideal2

        for name, p in preds.items():
            _cell_add(cells[name], key, np.sum(np.array(p) == truth[1:]), n - 1)

        # ADL per EMG window (100 frames every 40), and frame-by-frame actuation with the
        # boundaries known (oracle segmentation).
        adl_pred, starts = rec.predict_trial(t)
        _cell_add(cells["adl_window"], key, np.sum(adl_pred == adl), len(adl_pred))
        frame_adl = np.full(t.n_frames, None, dtype=object)
        for a, s0 in zip(adl_pred, starts, strict=True):
            frame_adl[s0 + W - 1:] = a
        first = int(np.argmax(layers.initial(adl)))
        for name in ("integrated", "corrected", "ideal"):
            seg_pred = [first, *preds[name]]
            hits = 0
            for s, p in zip(segs, seg_pred, strict=True):
                sub = labels[p]
                for f in range(s.start, s.stop):
                    fs = str(t.force_state[f])
                    want = profile.actuation(adl, s.label, fs)
                    a_hat = frame_adl[f]
                    if a_hat is None or sub not in profile.subtasks(a_hat):
                        got = profile.safe_actuation
                    else:
                        got = act(a_hat, sub, fs)
                    hits += got == want
            _cell_add(cells[f"act_{name}"], key, hits, t.n_frames)

    streaming = None
    if stream:
        streaming = {}
        for corr in (True, False):
            # "uncorrected": the ADL follows the recognizer after two agreeing windows and a
            # segment tracker queries the DBN with hard labels, as in the paper.
            params = dict(cparams)
            sub = clone(tracker)
            if isinstance(sub, SegmentTracker):
                sub.set_params(correction=corr, evidence_weight=weight)
            params["subtask_tracker"] = sub
            params["adl_tracker"] = probe.adl_tracker_ if corr else ADLHysteresis()
            c = SharedController.from_layers(profile, layers, dim=dim, n_kernels=n_kernels,
                                             random_state=seed, **params)
            c.precompute_recall()
            hits = total = safe = sub_hits = 0
            reasons: Counter = Counter()
            session = c.session()
            for t in test[:max_stream_trials]:
                session.reset()
                period = 1.0 / float(t.frame_rate_hz)
                for f in range(t.n_frames):
                    d = session.step(t.emg[f], t.acc[f], str(t.force_state[f]),
                                     timestamp_s=f * period)
                    want = profile.actuation(t.adl, str(t.subtask[f]), str(t.force_state[f]))
                    hits += d.actuation == want
                    sub_hits += d.subtask == t.subtask[f] and d.adl == t.adl
                    safe += d.safe
                    total += 1
                    for r in d.reasons:
                        reasons[r] += 1
            streaming["corrected" if corr else "uncorrected"] = {
                "hits": hits, "frames": total, "safe": safe, "subtask_hits": sub_hits,
                "reasons": dict(reasons), "subject": subject}
    return cells, streaming


def _summary(cells: dict, adls: list[str], subjects: list[str]) -> dict[str, Any]:
    acc = {k: h / n for k, (h, n) in cells.items() if n}
    per_adl = {}
    for adl in adls:
        vals = {s: acc[(s, adl)] for s in subjects if (s, adl) in acc}
        if vals:
            v = np.array(list(vals.values()))
            per_adl[adl] = {"mean": float(v.mean()), "std": float(v.std()),
                            "per_subject": vals}
    per_subject = {}
    for s in subjects:
        h = sum(c[0] for k, c in cells.items() if k[0] == s)
        n = sum(c[1] for k, c in cells.items() if k[0] == s)
        if n:
            per_subject[s] = h / n
    mean = float(np.mean(list(acc.values()))) if acc else float("nan")
    pooled_n = sum(c[1] for c in cells.values())
    pooled = sum(c[0] for c in cells.values()) / pooled_n if pooled_n else float("nan")
    return {"mean": mean, "pooled": pooled, "per_adl": per_adl, "per_subject": per_subject,
            "n": pooled_n}


def run(dataset, profile, *, dim: int = 10_000, n_jobs: int = 1, n_kernels: int = 10_000,
        random_state: int = 0, evidence_weight: float = 0.5, indicator_weight: float = 0.25,
        habit_kappa: float | None = 1.0, stream_subject="first",
        max_stream_trials: int | None = None,
        controller_params: dict | None = None) -> dict[str, Any]:
    """Integrated leave-one-trial-out evaluation (see the module docstring).

    Parameters
    ----------
    dataset : Dataset
        Labelled trials (several subjects, several trial numbers per ADL).
    profile : Profile
        The profile the trials follow.
    dim : int
        Hypervector dimension D of the ADL recognizer, indicator and recall.
    n_jobs : int
        Folds run in parallel (joblib processes).
    n_kernels : int
        MiniRocket kernels of the sub-task classifiers.
    random_state : int
        Seed of every model.
    evidence_weight : float
        Exponent of the classifier likelihood in the filter (0.5: chosen on subjects 1-2 of
        the synthetic twin, between 0.25 and 1).
    indicator_weight : float
        Exponent of the EMG indicator's likelihood ratio in the filter (0.25: chosen on subjects
        1-2 of the synthetic twin among 0.125, 0.25, 0.5, 1).
    habit_kappa : float or None
        Pseudo-count of the DBN prior of the second-order habit model (1: subjects 1-2 gave the
        same accuracy for 0.5, 1 and 2); None: first-order DBN only (``corrected`` then equals
        ``corrected_first_order``).
    stream_subject : str, "first", "all", list of str or None
        Subject(s) whose held-out trials are also replayed through the streaming controller
        (None: skip the streaming evaluation).
    max_stream_trials : int, optional
        Cap on streamed trials per fold (None: all the fold's held-out trials).
    controller_params : dict, optional
        Extra :class:`~shared_control.control.SharedController` parameters of the streamed
        controller (for example ``{"subtask_tracker": SegmentTracker(), "warmup_frames":
        None, "subtask_every_frames": 10}``, the paper-style
        segment tracking). The ``uncorrected`` stream swaps in ``ADLHysteresis()`` and, for a
        ``SegmentTracker``, ``correction=False``.

    Returns
    -------
    dict
        Plain JSON-serialisable results (keys described in the module docstring).
    """
    t0 = time.perf_counter()
    subjects = list(dataset.subjects)
    adls = [a for a in profile.adls if a in set(dataset.adls)]
    if stream_subject == "first":
        stream_subject = subjects[0] if subjects else None
    elif stream_subject == "all":
        stream_subject = list(subjects)
    streamed = ([] if stream_subject is None else
                [stream_subject] if isinstance(stream_subject, str) else list(stream_subject))
    bad = [s for s in streamed if s not in subjects]
    if bad:
        raise ValueError(f"stream_subject {bad!r} is not in the dataset {subjects}")
    recall = ReactiveRecall(variant="two_pv", dim=int(dim), random_state=random_state).fit(profile)
    folds = []
    for s in subjects:
        for k in sorted({t.trial for t in dataset.select(subject=s).trials}):
            folds.append((s, k))
    if len(folds) < 2:
        raise ValueError("need at least two trial numbers per subject for leave-one-trial-out")
    # Each fold gets only its subject's trials (less to send to the worker processes).
    per_subject = {s: dataset.select(subject=s) for s in subjects}
    args = [(per_subject[s], profile, s, k, int(dim), int(n_kernels), int(random_state),
             float(evidence_weight), recall, s in streamed, max_stream_trials, controller_params,
             float(indicator_weight), None if habit_kappa is None else float(habit_kappa))
            for s, k in folds]
    if n_jobs == 1:
        parts = [_evaluate_fold(*a) for a in args]
    else:
        parts = Parallel(n_jobs=n_jobs)(delayed(_evaluate_fold)(*a) for a in args)

    total: dict[str, dict] = {}
    stream_tot: dict[str, dict] = {}
    stream_subj: dict[str, dict] = {}
    for cells, streaming in parts:
        for name, cs in cells.items():
            for key, (h, n) in cs.items():
                _cell_add(total.setdefault(name, {}), key, h, n)
        for mode, st in (streaming or {}).items():
            agg = stream_tot.setdefault(mode, {"hits": 0, "frames": 0, "safe": 0,
                                               "subtask_hits": 0, "reasons": Counter()})
            for k in ("hits", "frames", "safe", "subtask_hits"):
                agg[k] += st[k]
            agg["reasons"].update(st["reasons"])
            per = stream_subj.setdefault(mode, {}).setdefault(st["subject"], [0, 0, 0])
            per[0] += st["hits"]
            per[1] += st["subtask_hits"]
            per[2] += st["frames"]

    out: dict[str, Any] = {"adls": adls, "subjects": subjects}
    for name in _PRED:
        out[name] = _summary(total.get(name, {}), adls, subjects)
    loss: dict[str, Any] = {"per_adl": {}}
    for name in ("integrated", "corrected", "integrated_true_indicator", "corrected_first_order"):
        loss[name] = out["ideal"]["mean"] - out[name]["mean"]
    # The correction's loss against its own (second-order) ideal.
    loss["corrected_vs_second_order_ideal"] = (out["ideal_second_order"]["mean"]
                                               - out["corrected"]["mean"])
    # The paper's Fig. 4a already used the EMG indicator; only the sub-task input changed in
    # Fig. 4b. This loss is measured the same way.
    loss["vs_emg_indicator"] = {n: out["ideal_emg_indicator"]["mean"] - out[n]["mean"]
                                for n in ("integrated", "corrected")}
    for adl in adls:
        if adl in out["ideal"]["per_adl"]:
            base = out["ideal"]["per_adl"][adl]["mean"]
            loss["per_adl"][adl] = {n: base - out[n]["per_adl"][adl]["mean"]
                                    for n in ("integrated", "corrected", "corrected_first_order")}
    loss["per_subject"] = {
        s: {n: out["ideal"]["per_subject"][s] - out[n]["per_subject"][s]
            for n in ("integrated", "corrected", "corrected_first_order")}
        for s in subjects if s in out["ideal"]["per_subject"]
    }
    out["loss"] = loss
    out["layer1"] = {
        "subtask_accuracy": _summary(total.get("subtask_clf", {}), adls, subjects),
        "indicator_accuracy": _summary(total.get("indicator", {}), adls, subjects),
        "adl_window_accuracy": _summary(total.get("adl_window", {}), adls, subjects),
    }
    actuation: dict[str, Any] = {"oracle_segmentation": {
        n: _summary(total.get(f"act_{n}", {}), adls, subjects)
        for n in ("ideal", "integrated", "corrected")}}
    if stream_tot:
        actuation["streaming"] = {"subject": stream_subject}
        for mode, agg in stream_tot.items():
            fr = max(agg["frames"], 1)
            actuation["streaming"][mode] = {
                "accuracy": agg["hits"] / fr, "safe_fraction": agg["safe"] / fr,
                "subtask_accuracy": agg["subtask_hits"] / fr, "frames": agg["frames"],
                "reasons": {k: v / fr for k, v in sorted(agg["reasons"].items())},
                "per_subject": {s: {"accuracy": h / max(n, 1), "subtask_accuracy": sh / max(n, 1),
                                    "frames": n}
                                for s, (h, sh, n) in sorted(stream_subj[mode].items())}}
    out["actuation"] = actuation
    out["params"] = {"dim": int(dim), "n_kernels": int(n_kernels), "random_state": random_state,
                     "controller_params": dict(controller_params or {}),
                     "evidence_weight": float(evidence_weight),
                     "indicator_weight": float(indicator_weight),
                     "habit_kappa": None if habit_kappa is None else float(habit_kappa),
                     "n_folds": len(folds),
                     "window_frames": 100, "recall_variant": "two_pv"}
    out["seconds"] = time.perf_counter() - t0
    out["paper"] = PAPER
    return out


def _pts(loss: float) -> str:
    """A loss (ideal minus measured, a fraction) in points, as the report's table."""
    return f"loss {100 * loss:.1f} pts" + (" (above ideal)" if loss < -0.0005 else "")


def plot(result: dict[str, Any], path: str | Path, *, chance=None,
         chance_label: str = "chance") -> None:
    """Per-ADL accuracy (ideal / integrated / corrected) and actuation accuracy, as a PNG.

    Parameters
    ----------
    result : dict
        :func:`run`'s output.
    path : str or Path
        PNG file to write.
    chance : float or mapping of str to float, optional
        Chance level of the next sub-task as a fraction: one for all, or one per ADL (key
        ``"mean"`` for the *mean* group, else their mean), for instance the ``most_frequent``
        model of :func:`shared_control.experiments.intent.run` on the same data (same folds).
        The result holds no baseline of its own, so without it no chance line is drawn.
    chance_label : str
        Legend label of the chance line (say which baseline it is).
    """
    matplotlib.use("Agg")

    adls = [a for a in result["adls"] if a in result["ideal"]["per_adl"]]
    names = ("ideal", "integrated", "corrected")
    colours = ("#4c72b0", "#dd8452", "#55a868")
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11.5, 5.0), width_ratios=(3, 1.1),
                                  layout="constrained")
    x = np.arange(len(adls) + 1)
    w = 0.27
    for i, (n, c) in enumerate(zip(names, colours, strict=True)):
        means = np.array([result[n]["per_adl"][a]["mean"] for a in adls] + [result[n]["mean"]])
        ax.bar(x + (i - 1) * w, means, w, color=c, label=f"{n} (mean {result[n]['mean']:.1%})")
        # error bars on the ADLs only (the mean is over (subject, ADL) cells), within 0-100%
        m = means[:-1]
        sd = np.array([result[n]["per_adl"][a]["std"] for a in adls])
        ax.errorbar(x[:-1] + (i - 1) * w, m, yerr=np.stack([np.minimum(sd, m),
                                                             np.minimum(sd, 1 - m)]),
                    fmt="none", ecolor="k", capsize=2, lw=1)
    if chance is not None:
        if isinstance(chance, int | float):
            levels = [float(chance)] * len(x)
        else:
            per = [chance.get(a) for a in adls]
            known = [v for v in per if v is not None]
            levels = [*per, chance.get("mean", float(np.mean(known)) if known else None)]
        k = np.array([i for i, v in enumerate(levels) if v is not None])
        if k.size:  # a dotted segment over each bar group
            ax.hlines([levels[i] for i in k], k - 0.45, k + 0.45, color="0.2", ls=":", lw=2,
                      zorder=3, label=chance_label)
    ax.set_xticks(x, [a.replace("_", " ") for a in adls] + ["mean"], rotation=25, ha="right")
    percent_axis(ax, "next sub-task accuracy, t >= 1 (%)")
    loss = result["loss"]
    ax.set_title(f"Integrated: {_pts(loss['integrated'])}; with correction: "
                 f"{_pts(loss['corrected'])}\n(loss = ideal minus measured; paper: about "
                 f"{100 * result['paper']['integration_loss']:.0f} pts uncorrected); "
                 "error bars: ± std over subjects", fontsize=11)
    handles, labels = ax.get_legend_handles_labels()
    order = sorted(range(len(labels)), key=lambda k: labels[k] == chance_label)  # bars first
    fig.legend([handles[k] for k in order], [labels[k] for k in order],
               loc="outside lower center", ncol=4, fontsize=10, frameon=False)
    act = result["actuation"]
    labels, vals = [], []
    for n in names:
        labels.append(f"segment ends known, {n}")
        vals.append(act["oracle_segmentation"][n]["mean"])
    for mode in ("uncorrected", "corrected"):
        if mode in act.get("streaming", {}):
            labels.append(f"streaming, {mode}")
            vals.append(act["streaming"][mode]["accuracy"])
    y = np.arange(len(vals))[::-1]  # top to bottom in the order above
    ax2.barh(y, vals, color="#8172b3")
    for k, v in zip(y, vals, strict=True):  # inside the bar, or after a short one
        inside = v >= 0.15
        ax2.text(v - 0.02 if inside else v + 0.02, k, f"{v:.0%}", va="center", fontsize=10,
                 ha="right" if inside else "left", color="w" if inside else "k")
    ax2.set_yticks(y, labels)

    ax2.set_xlim(0, 1.0)
    ax2.set_xticks(np.linspace(0, 1, 3))
    ax2.xaxis.set_major_formatter(PercentFormatter(xmax=1, decimals=0))
    ax2.tick_params(labelsize=10)
    ax2.set_xlabel("frames with the right actuation (%)", fontsize=10)
    ax2.set_title("End-to-end actuation accuracy\n(per frame, no error bars)", fontsize=11)
    fig.savefig(path, dpi=120)
    plt.close(fig)
