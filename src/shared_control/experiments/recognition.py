"""Paper Fig. 3: ADL recognition from EMG (HDC) and sub-task recognition from the accelerometer.

Signatures (every function returns plain JSON-serialisable dicts; ``"paper"`` holds the paper's
reference numbers, ``"timing_s"`` the measured run time)::

    run_adl(dataset, dim=10_000, n_jobs=1, random_state=0, **recognizer_params) -> dict
    run_subtask(dataset, n_kernels=10_000, kernel="minirocket", features=None, n_jobs=1,
                random_state=0, **classifier_params) -> dict
    run_channel_dropout(dataset, ks=(0, 5, 10, 20, 30), dim=10_000, n_jobs=1,
                        random_state=0) -> dict
    run_subtask_features(dataset=None, feature_sets=FEATURE_SETS, n_kernels=10_000,
                         seeds=(0, 1, 2), n_jobs=1, public=True) -> dict
    run(dataset, dim=10_000, n_jobs=1, random_state=0) -> {"adl": ..., "subtask": ...}
    plot_adl(result, path); plot_subtask(result, path); plot(result, path)

Protocol (both): leave-one-trial-out within each subject over its trial numbers (5 in the
paper). ADL: one :class:`~shared_control.recognition.ADLRecognizer` per fold trained on the
subject's other trials of every ADL; accuracy = fraction of the held-out trial's windows (100
frames every 40) whose ADL is right; the indicator's balanced accuracy is reported alongside.
Sub-task: given the true ADL (as the paper), one
:class:`~shared_control.recognition.SubtaskClassifier` per (subject, ADL, fold) trained on one
window per segment (:func:`~shared_control.recognition.subtask_windows`); accuracy = fraction
of the held-out trial's segments classified right. Folds run in parallel with joblib
(``n_jobs``).
"""

from __future__ import annotations

import time
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from aeon.datasets import load_basic_motions, load_pickup_gesture_wiimoteZ
from joblib import Parallel, delayed
from matplotlib.ticker import PercentFormatter

from shared_control.recognition import ADLRecognizer, SubtaskClassifier, subtask_windows

__all__ = [
    "PAPER",
    "plot",
    "plot_adl",
    "plot_subtask",
    "run",
    "run_adl",
    "run_channel_dropout",
    "run_subtask",
    "run_subtask_features",
]

#: The paper's reported figures (Section IV-A, Fig. 3).
PAPER = {
    "adl_mean_accuracy": 0.925,
    "adl_min_subject_accuracy": 0.91,
    "subtask_mean_accuracy": 0.917,
}


def _balanced(pred: np.ndarray, y: np.ndarray) -> float | None:
    rec = [float(np.mean(pred[y == c] == c)) for c in (False, True) if (y == c).any()]
    return float(np.mean(rec)) if rec else None


def _adl_fold(train, test, params, zero_channels=None):
    t0 = time.perf_counter()
    rec = ADLRecognizer(**params).fit(train)
    fit_s = time.perf_counter() - t0
    out = []
    for t in test:
        emg = t.emg
        if zero_channels is not None:
            emg = emg.copy()
            emg[:, zero_channels] = 0.0
        vecs, _ = rec.classifier_.encode_sequence(emg, rec.window_frames, rec.step_frames)
        pred = rec.predict_encoded(vecs)
        ind = None
        if zero_channels is None and rec.indicator:
            X, y, names = rec.indicator_windows(t)
            if y.size:
                p = rec.predict_last_rep_proba(X, adl=t.adl, subtask=names)
                ind = _balanced(p > 0.5, y)
        out.append({"subject": t.subject, "adl": t.adl, "trial": t.trial,
                    "correct": int(np.sum(pred == t.adl)), "windows": int(pred.size),
                    "indicator_balanced_accuracy": ind})
    return {"fit_s": fit_s, "predict_s": time.perf_counter() - t0 - fit_s, "trials": out}


def _folds(dataset):
    for subject in dataset.subjects:
        sub = dataset.select(subject=subject)
        for k in sorted({t.trial for t in sub}):
            train = [t for t in sub if t.trial != k]
            test = [t for t in sub if t.trial == k]
            yield subject, k, train, test


def _summarise_adl(folds, dataset) -> dict:
    rows = [r for f in folds for r in f["trials"] if r["windows"]]
    per_subject, per_subject_adl, per_adl = {}, {}, {}
    for s in dataset.subjects:
        rs = [r for r in rows if r["subject"] == s]
        accs = {}
        for a in dataset.adls:
            v = [r["correct"] / r["windows"] for r in rs if r["adl"] == a]
            if v:
                accs[a] = {"mean": float(np.mean(v)), "std": float(np.std(v)), "n_trials": len(v)}
        per_subject_adl[s] = accs
        fold_acc = []
        for k in sorted({r["trial"] for r in rs}):
            rk = [r for r in rs if r["trial"] == k]
            fold_acc.append(sum(r["correct"] for r in rk) / sum(r["windows"] for r in rk))
        ind = [r["indicator_balanced_accuracy"] for r in rs
               if r["indicator_balanced_accuracy"] is not None]
        per_subject[s] = {
            "mean": float(sum(r["correct"] for r in rs) / sum(r["windows"] for r in rs)),
            "std": float(np.std(fold_acc)),
            "indicator_balanced_accuracy": float(np.mean(ind)) if ind else None,
        }
    for a in dataset.adls:
        v = [per_subject_adl[s][a]["mean"] for s in dataset.subjects if a in per_subject_adl[s]]
        if v:
            per_adl[a] = {"mean": float(np.mean(v)), "std": float(np.std(v))}
    subj_means = [v["mean"] for v in per_subject.values()]
    inds = [v["indicator_balanced_accuracy"] for v in per_subject.values()
            if v["indicator_balanced_accuracy"] is not None]
    return {
        "mean_accuracy": float(np.mean(subj_means)),
        "min_subject_accuracy": float(np.min(subj_means)),
        "indicator_balanced_accuracy": float(np.mean(inds)) if inds else None,
        "per_subject": per_subject,
        "per_subject_adl": per_subject_adl,
        "per_adl": per_adl,
        "n_windows": int(sum(r["windows"] for r in rows)),
    }


def run_adl(dataset, dim: int = 10_000, n_jobs: int = 1, random_state=0,
            **recognizer_params) -> dict:
    """Fig. 3a: leave-one-trial-out ADL accuracy per subject and per ADL (see module doc).

    Parameters
    ----------
    dataset : shared_control.data.Dataset
    dim : int
        Hypervector dimension.
    n_jobs : int
        Parallel folds (joblib processes).
    random_state : int
        Seed of every fold's recogniser.
    **recognizer_params
        Further :class:`ADLRecognizer` parameters (``ngram``, ``window_frames``, ...).
    """
    params = {"dim": dim, "random_state": random_state, **recognizer_params}
    t0 = time.perf_counter()
    jobs = list(_folds(dataset))
    folds = Parallel(n_jobs=n_jobs)(delayed(_adl_fold)(tr, te, params) for _, _, tr, te in jobs)
    total = time.perf_counter() - t0
    out = _summarise_adl(folds, dataset)
    out.update({
        "params": {k: (v if isinstance(v, int | float | str | bool) or v is None else str(v))
                   for k, v in params.items()},
        "n_folds": len(jobs),
        "timing_s": {"total": total, "fit_per_fold": float(np.mean([f["fit_s"] for f in folds])),
                     "predict_per_fold": float(np.mean([f["predict_s"] for f in folds])),
                     "n_jobs": n_jobs},
        "paper": {"mean_accuracy": PAPER["adl_mean_accuracy"],
                  "min_subject_accuracy": PAPER["adl_min_subject_accuracy"]},
    })
    return out


def run_channel_dropout(dataset, ks=(0, 5, 10, 20, 30), dim: int = 10_000, n_jobs: int = 1,
                        random_state=0, **recognizer_params) -> dict:
    """ADL accuracy when ``k`` EMG channels of the test trials are flat (zero), per ``k``.

    The recogniser is trained on intact data; at test time ``k`` channels drawn at random per
    fold (seeded) read 0 (electrode lift-off). Same leave-one-trial-out protocol as
    :func:`run_adl`.
    """
    params = {"dim": dim, "random_state": random_state, "indicator": False, **recognizer_params}
    rng = np.random.default_rng(random_state)
    n_ch = dataset.trials[0].emg.shape[1]
    t0 = time.perf_counter()
    jobs = list(_folds(dataset))
    out = {"ks": [int(k) for k in ks], "mean_accuracy": [], "min_subject_accuracy": []}
    for k in ks:
        zs = [rng.choice(n_ch, size=int(k), replace=False) for _ in jobs]
        folds = Parallel(n_jobs=n_jobs)(
            delayed(_adl_fold)(tr, te, params, z) for (_, _, tr, te), z in zip(jobs, zs,
                                                                              strict=True))
        s = _summarise_adl(folds, dataset)
        out["mean_accuracy"].append(s["mean_accuracy"])
        out["min_subject_accuracy"].append(s["min_subject_accuracy"])
    out["timing_s"] = {"total": time.perf_counter() - t0, "n_jobs": n_jobs}
    out["paper"] = {}
    return out


def _subtask_fold(train, test, params):
    t0 = time.perf_counter()
    xs, ys = zip(*(subtask_windows(t) for t in train), strict=True)
    X, y = np.concatenate(xs), np.concatenate(ys)
    if np.unique(y).size < 2:
        return {"fit_s": 0.0, "rows": []}
    clf = SubtaskClassifier(**params).fit(X, y)
    fit_s = time.perf_counter() - t0
    rows = []
    for t in test:
        Xt, yt = subtask_windows(t)
        pred = clf.predict(Xt)
        rows.append({"subject": t.subject, "adl": t.adl, "trial": t.trial,
                     "correct": int(np.sum(pred == yt)), "segments": int(yt.size)})
    return {"fit_s": fit_s, "rows": rows}


def run_subtask(dataset, n_kernels: int = 10_000, kernel: str = "minirocket", features=None,
                n_jobs: int = 1, random_state=0, **classifier_params) -> dict:
    """Fig. 3b: leave-one-trial-out sub-task accuracy given the true ADL (see module doc).

    Parameters
    ----------
    dataset : shared_control.data.Dataset
    n_kernels, kernel, features :
        :class:`SubtaskClassifier` parameters (``features=None``: the class default).
    n_jobs : int
        Parallel folds (joblib processes).
    random_state : int
    """
    params = {"kernel": kernel, "n_kernels": n_kernels, "random_state": random_state,
              **classifier_params}
    if features is not None:
        params["features"] = tuple(features)
    t0 = time.perf_counter()
    jobs = []
    for subject in dataset.subjects:
        for adl in dataset.adls:
            sub = dataset.select(subject=subject, adl=adl)
            for k in sorted({t.trial for t in sub}):
                jobs.append(([t for t in sub if t.trial != k], [t for t in sub if t.trial == k]))
    folds = Parallel(n_jobs=n_jobs)(delayed(_subtask_fold)(tr, te, params) for tr, te in jobs)
    total = time.perf_counter() - t0
    rows = [r for f in folds for r in f["rows"] if r["segments"]]
    per_subject_adl, per_subject, per_adl = {}, {}, {}
    for s in dataset.subjects:
        accs = {}
        for a in dataset.adls:
            v = [r["correct"] / r["segments"] for r in rows if r["subject"] == s and r["adl"] == a]
            if v:
                accs[a] = {"mean": float(np.mean(v)), "std": float(np.std(v)), "n_trials": len(v)}
        per_subject_adl[s] = accs
        m = [v["mean"] for v in accs.values()]
        per_subject[s] = {"mean": float(np.mean(m)), "std": float(np.std(m))}
    for a in dataset.adls:
        v = [per_subject_adl[s][a]["mean"] for s in dataset.subjects if a in per_subject_adl[s]]
        if v:
            per_adl[a] = {"mean": float(np.mean(v)), "std": float(np.std(v))}
    return {
        "mean_accuracy": float(np.mean([v["mean"] for v in per_subject.values()])),
        "per_subject": per_subject,
        "per_subject_adl": per_subject_adl,
        "per_adl": per_adl,
        "n_segments": int(sum(r["segments"] for r in rows)),
        "params": {k: (v if isinstance(v, int | float | str | bool) or v is None else str(v))
                   for k, v in params.items()},
        "n_folds": len(jobs),
        "timing_s": {"total": total, "fit_per_fold": float(np.mean([f["fit_s"] for f in folds])),
                     "n_jobs": n_jobs},
        "paper": {"mean_accuracy": PAPER["subtask_mean_accuracy"]},
    }


def run(dataset, dim: int = 10_000, n_jobs: int = 1, random_state=0) -> dict:
    """Both panels of Fig. 3: ``{"adl": run_adl(...), "subtask": run_subtask(...)}``."""
    return {"adl": run_adl(dataset, dim=dim, n_jobs=n_jobs, random_state=random_state),
            "subtask": run_subtask(dataset, n_jobs=n_jobs, random_state=random_state)}


#: What the error bars of each panel are (see :func:`run_adl` / :func:`run_subtask`).
_ERRBARS = {
    "adl": "error bars: ± std over held-out trials (overall: over folds)",
    "subtask": "error bars: ± std over held-out trials (overall: over ADLs)",
}


def _chance(result: dict, chance, label: str) -> tuple[dict[str, float], str] | None:
    """Chance level per bar group (fractions) and the legend label, or None.

    ``chance``: one fraction for every group, or one per ADL (the *overall* group gets their
    mean).
    """
    adls = list(result["per_adl"])
    if chance is None or not adls:
        return None
    if isinstance(chance, int | float):
        return ({g: float(chance) for g in [*adls, "overall"]},
                f"{label} {100 * chance:.1f}%")
    levels = {a: float(chance[a]) for a in adls if chance.get(a) is not None}
    if not levels:
        return None
    levels["overall"] = float(np.mean(list(levels.values())))
    return levels, f"{label}, mean {100 * levels['overall']:.1f}%"


def _adl_chance(result: dict):
    n = len(result["per_adl"])
    return _chance(result, 1.0 / n if n else None, f"chance (1/{n} ADLs)")


def _bars(ax, result: dict, title: str, paper: float | None, errbars: str, chance) -> None:
    subjects = list(result["per_subject"])
    adls = list(result["per_adl"])
    groups = [*adls, "overall"]
    width = 0.8 / max(len(subjects), 1)
    x = np.arange(len(groups))
    for i, s in enumerate(subjects):
        means = [result["per_subject_adl"][s].get(a, {}).get("mean", np.nan) for a in adls]
        stds = [result["per_subject_adl"][s].get(a, {}).get("std", 0.0) for a in adls]
        means.append(result["per_subject"][s]["mean"])
        stds.append(result["per_subject"][s]["std"])
        m, sd = 100 * np.array(means), 100 * np.array(stds)
        # error bars clipped to the 0-100 % range of an accuracy
        err = np.stack([np.minimum(sd, m), np.minimum(sd, 100 - m)])
        ax.bar(x - 0.4 + width * (i + 0.5), m, width, yerr=err, capsize=2, label=s)
    if paper is not None:
        ax.axhline(100 * paper, color="k", ls="--", lw=1, label=f"paper mean {100 * paper:.1f}%")
    if chance is not None:
        levels, label = chance
        if len(set(levels.values())) == 1:
            ax.axhline(100 * levels["overall"], color="0.25", ls=":", lw=1.8, label=label)
        else:  # a short segment over each bar group
            ax.hlines([100 * levels[g] for g in groups], x - 0.45, x + 0.45, color="0.25",
                      ls=":", lw=1.8, label=label)
    ax.set_xticks(x, [g.replace("_", " ") for g in groups], rotation=30, ha="right")
    ax.set_ylabel("accuracy (%)")
    ax.set_ylim(0, 103)
    ax.set_yticks(range(0, 101, 20))
    ax.yaxis.set_major_formatter(PercentFormatter(xmax=100, decimals=0))
    ax.tick_params(labelsize=10)
    ax.set_title(f"{title}: mean {100 * result['mean_accuracy']:.1f}%\n{errbars}", fontsize=11)
    ax.legend(fontsize=10, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)


def _figure(rows: int):
    matplotlib.use("Agg")

    fig, axes = plt.subplots(rows, 1, figsize=(10, 4.4 * rows), layout="constrained",
                             squeeze=False)
    return fig, list(axes[:, 0])


def _save(fig, path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)

    plt.close(fig)


def plot_adl(result: dict, path) -> None:
    """Bar chart of :func:`run_adl`'s result (Fig. 3a) written to ``path`` (PNG).

    The dotted chance line is a uniform guess over the result's ADLs (1 / their number).
    """
    fig, (ax,) = _figure(1)
    _bars(ax, result, "ADL from EMG (HDC)", result.get("paper", {}).get("mean_accuracy"),
          _ERRBARS["adl"], _adl_chance(result))
    _save(fig, path)


_SUBTASK_CHANCE = "chance: 1/(sub-tasks of the ADL)"


def plot_subtask(result: dict, path, *, chance=None) -> None:
    """Bar chart of :func:`run_subtask`'s result (Fig. 3b) written to ``path`` (PNG).

    Parameters
    ----------
    result : dict
        :func:`run_subtask`'s output.
    path : str or Path
        PNG file to write.
    chance : float or mapping of str to float, optional
        The chance level as a fraction, one for all or one per ADL (1 / the number of the ADL's
        sub-tasks), drawn dotted over each ADL's bars (the *overall* group: their mean). The
        result holds no sub-task counts, so without ``chance`` no chance line is drawn.
    """
    fig, (ax,) = _figure(1)
    _bars(ax, result, "sub-task from accelerometer",
          result.get("paper", {}).get("mean_accuracy"), _ERRBARS["subtask"],
          _chance(result, chance, _SUBTASK_CHANCE))
    _save(fig, path)


def plot(result: dict, path, *, subtask_chance=None) -> None:
    """Both panels of :func:`run`'s result in one PNG (``subtask_chance``: see
    :func:`plot_subtask`'s ``chance``)."""
    fig, (ax0, ax1) = _figure(2)
    adl, sub = result["adl"], result["subtask"]
    _bars(ax0, adl, "(a) ADL from EMG (HDC)", adl.get("paper", {}).get("mean_accuracy"),
          _ERRBARS["adl"], _adl_chance(adl))
    _bars(ax1, sub, "(b) sub-task from accelerometer", sub.get("paper", {}).get("mean_accuracy"),
          _ERRBARS["subtask"], _chance(sub, subtask_chance, _SUBTASK_CHANCE))
    _save(fig, path)


def _resample(x: np.ndarray, n: int) -> np.ndarray:
    src = np.linspace(0.0, x.shape[-1] - 1, n)
    grid = np.arange(x.shape[-1])
    return np.stack([np.interp(src, grid, ch) for ch in x])


def _public_sets() -> dict:
    """Accelerometer sets bundled with aeon (no download): name -> (Xtr, ytr, Xte, yte)."""
    out = {}
    Xtr, ytr = load_basic_motions(split="train")
    Xte, yte = load_basic_motions(split="test")
    out["BasicMotions (acc, 3 ch)"] = (Xtr[:, :3], ytr, Xte[:, :3], yte)
    out["BasicMotions (acc+gyro, 6 ch)"] = (Xtr, ytr, Xte, yte)
    # Wiimote Z acceleration, unequal lengths: resampled to 300 frames (median ~ 300).
    Xtr, ytr = load_pickup_gesture_wiimoteZ(split="train")
    Xte, yte = load_pickup_gesture_wiimoteZ(split="test")
    out["PickupGestureWiimoteZ (acc, 1 ch)"] = (
        np.stack([_resample(np.asarray(x), 300) for x in Xtr]), np.asarray(ytr),
        np.stack([_resample(np.asarray(x), 300) for x in Xte]), np.asarray(yte))
    return out


FEATURE_SETS = (("raw",), ("raw", "mstd"), ("raw", "jerk"), ("raw", "mstd", "jerk"))


def run_subtask_features(dataset=None, feature_sets=FEATURE_SETS, n_kernels: int = 10_000,
                         seeds=(0, 1, 2), n_jobs: int = 1, public: bool = True) -> dict:
    """Accuracy of each ``features`` choice of :class:`SubtaskClassifier` on several datasets.

    The twin (``dataset``, if given) uses :func:`run_subtask`'s protocol with seed 0; the
    aeon-bundled public sets use their train/test split, averaged over ``seeds``.
    """
    t0 = time.perf_counter()
    out: dict = {"feature_sets": ["+".join(f) for f in feature_sets], "datasets": {}}
    if public:
        for name, (Xtr, ytr, Xte, yte) in _public_sets().items():
            accs = []
            for feats in feature_sets:
                a = [float(np.mean(SubtaskClassifier(features=feats, n_kernels=n_kernels,
                                                     random_state=s).fit(Xtr, ytr).predict(Xte)
                                   == yte)) for s in seeds]
                accs.append(float(np.mean(a)))
            out["datasets"][name] = accs
    if dataset is not None:
        out["datasets"]["synthetic twin (LOTO per subject and ADL)"] = [
            run_subtask(dataset, n_kernels=n_kernels, features=f, n_jobs=n_jobs)["mean_accuracy"]
            for f in feature_sets]
    out["timing_s"] = {"total": time.perf_counter() - t0}
    out["paper"] = {}
    return out
