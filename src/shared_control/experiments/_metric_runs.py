"""The streaming runs of :mod:`shared_control.experiments.metrics`: per-fold fits and replays,
the difficulty sweep and its figure (re-exported there; see its module docstring)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

#: ``metrics.DEFAULT_LATENCY_CAP_MS`` (metrics is imported at the end of this module).
_CAP_MS = 5000.0


# ----------------------------------------------------------------------------- streaming
def _fit_and_replay(data, profile, subject, test_trial_nos, params, latency_cap_ms, on_fold):
    """One fold: fit on the subject's other trials, replay the test trials."""
    import time

    from shared_control.control import SharedController, replay

    test = data.select(trials=list(test_trial_nos))
    train = data.exclude(trials=list(test_trial_nos))
    t0 = time.perf_counter()
    ctrl = SharedController(profile, **params).fit(train)
    if hasattr(ctrl, "precompute_recall"):
        ctrl.precompute_recall()
    t1 = time.perf_counter()
    ms = [evaluate(DecisionStream.from_decisions(replay(ctrl, t)), TrialTruth.from_trial(t),
                   profile, latency_cap_ms=latency_cap_ms)
          for t in test.trials]
    t2 = time.perf_counter()
    extra = None if on_fold is None else on_fold(ctrl, test, subject)
    return {"subject": subject, "test_trials": list(test_trial_nos), "metrics": ms,
            "fit_s": t1 - t0, "replay_s": t2 - t1, "extra": extra}


def _folds(data, folds: str) -> list[list[int]]:
    nos = sorted({t.trial for t in data.trials})
    if len(nos) < 2:
        raise ValueError(f"need at least two trial numbers per subject, got {nos}")
    if folds == "loto":
        return [[k] for k in nos]
    if folds == "last":
        return [[nos[-1]]]
    raise ValueError(f"folds must be 'loto' or 'last', got {folds!r}")


def stream_folds(dataset: Any, profile: Any, subjects: Sequence[str] | None = None, *,
                 folds: str = "last", controller_params: Mapping[str, Any] | None = None,
                 latency_cap_ms: float = _CAP_MS, n_jobs: int = 1,
                 on_fold: Any = None, first: Any = None) -> list[dict[str, Any]]:
    """Fit a controller per fold of every subject and replay the fold's held-out trials.

    A prosthesis is fitted to its user: every fold fits
    ``SharedController(profile, **controller_params)`` on one subject's own training trials
    (all ADLs) and replays each held-out trial from a fresh stream (``control.replay``).

    Parameters
    ----------
    dataset : Dataset
        Recordings.
    profile : Profile
        The user's profile.
    subjects : sequence of str, optional
        Subjects to stream (default: all of the dataset's).
    folds : {"last", "loto"}
        ``"last"``: train on every trial number but the last, test the last (one fit per
        subject); ``"loto"``: leave-one-trial-out over the trial numbers (one fit per trial
        number).
    controller_params : mapping, optional
        ``SharedController`` keyword arguments (``dim``, ``n_kernels``, ``random_state``, ...).
    latency_cap_ms : float
        Passed to :func:`evaluate`.
    n_jobs : int
        Folds fitted in parallel (joblib processes; 1 runs in this process).
    on_fold : callable, optional
        ``on_fold(controller, test_dataset, subject)`` called in the fold's process after the
        replays (e.g. a closed-loop run); its (picklable) result is the fold's ``extra``.
    first : callable, optional
        ``first(subject, test_trials) -> bool``: folds for which it is true are dispatched to
        the workers before the others (the long ones, e.g. those ``on_fold`` plays in closed
        loop: started last, one of them kept a worker busy while the other idled). The
        result keeps the (subject, fold) order.

    Returns
    -------
    list of dict
        One per fold, in (subject, fold) order: ``subject``, ``test_trials`` (trial numbers),
        ``metrics`` (a :class:`TrialMetrics` per held-out trial), ``fit_s``, ``replay_s``
        (wall seconds) and ``extra``.

    Raises
    ------
    ValueError
        If a subject is not in the dataset or has fewer than two trial numbers, or ``folds``
        is unknown.
    """
    names = list(dataset.subjects) if subjects is None else [str(s) for s in subjects]
    params = dict(controller_params or {})
    jobs = []
    for s in names:
        data = dataset.select(subject=s)
        if not len(data):
            raise ValueError(f"subject {s!r} is not in the dataset "
                             f"(subjects: {', '.join(dataset.subjects)})")
        jobs += [(data, profile, s, f, params, latency_cap_ms, on_fold)
                 for f in _folds(data, folds)]
    if n_jobs == 1 or len(jobs) == 1:
        return [_fit_and_replay(*j) for j in jobs]
    from joblib import Parallel, delayed

    order = list(range(len(jobs)))
    if first is not None:  # a stable sort: the marked folds first, each group in order
        order.sort(key=lambda i: not first(jobs[i][2], list(jobs[i][3])))
    out = Parallel(n_jobs=n_jobs)(delayed(_fit_and_replay)(*jobs[i]) for i in order)
    parts: list[dict[str, Any]] = [{}] * len(jobs)
    for i, part in zip(order, out, strict=True):
        parts[i] = part
    return parts


def stream_subject(dataset: Any, profile: Any, subject: str, *, folds: str = "last",
                   controller_params: Mapping[str, Any] | None = None,
                   latency_cap_ms: float = _CAP_MS,
                   n_jobs: int = 1) -> list[TrialMetrics]:
    """The :class:`TrialMetrics` of one subject's held-out trials (:func:`stream_folds`)."""
    parts = stream_folds(dataset, profile, [subject], folds=folds,
                         controller_params=controller_params, latency_cap_ms=latency_cap_ms,
                         n_jobs=n_jobs)
    return [m for p in parts for m in p["metrics"]]


def difficulty_sweep(levels: Sequence[float] = (1.0, 1.25, 1.5, 2.0), *, profile: Any = None,
                     n_subjects: int = 4, n_trials: int = 5, seed: int = 0,
                     tuning_subjects: Sequence[str] = ("S1", "S2"),
                     report_subjects: Sequence[str] = ("S3", "S4"), folds: str = "last",
                     pipelines: Mapping[str, Mapping[str, Any]] | None = None,
                     controller_params: Mapping[str, Any] | None = None,
                     include_tuning: bool = False, adls: Sequence[str] | None = None,
                     n_jobs: int = 1) -> dict[str, Any]:
    """Per-frame actuation accuracy of the paper's pipeline and ours over twin difficulties.

    At each difficulty the synthetic twin is generated
    (``synthetic.generate(profile, n_subjects, n_trials, seed=seed, difficulty=d)``) and every
    pipeline is fitted per subject and replayed (:func:`stream_subject`) on the
    ``report_subjects`` (held out: the controller's settings were chosen on
    ``tuning_subjects``, which are measured only with ``include_tuning``).

    Parameters
    ----------
    levels : sequence of float
        Twin difficulties (1 is calibrated to the paper).
    profile : Profile, optional
        Default: ``default_profile()``.
    n_subjects, n_trials, seed : int
        Twin size and seed.
    tuning_subjects, report_subjects : sequence of str
        Subjects the settings were tuned on, and the ones reported.
    folds : {"last", "loto"}
        See :func:`stream_subject`.
    pipelines : mapping, optional
        Name -> ``SharedController`` parameters; default ``{"paper": paper_params(),
        "ours": {}}`` (ours = the controller's defaults).
    controller_params : mapping, optional
        Parameters common to every pipeline (``dim``, ``n_kernels``, ``random_state``).
    include_tuning : bool
        Also measure the tuning subjects (reported apart).
    adls : sequence of str, optional
        Only these ADLs of the twin (default: all; fewer for a quick look).
    n_jobs : int
        Folds in parallel.

    Returns
    -------
    dict
        ``levels``, ``pipelines`` (names), ``report_subjects``, ``tuning_subjects``, and
        ``results[name]``: one entry per level with ``difficulty``, ``accuracy`` (pooled over
        the report subjects), ``per_subject`` (accuracy), and ``summary`` (:func:`summarize`);
        with ``include_tuning`` also ``tuning_accuracy``.

    Raises
    ------
    ValueError
        For no level, a level outside the generator's range, or unknown subjects.
    """
    from shared_control.data import default_profile
    from shared_control.data.synthetic import generate

    prof = default_profile() if profile is None else profile
    levels = [float(x) for x in levels]
    if not levels:
        raise ValueError("levels must hold at least one difficulty")
    pipes = {"paper": paper_params(), "ours": {}} if pipelines is None else \
        {str(k): dict(v) for k, v in pipelines.items()}
    common = dict(controller_params or {})
    subjects = list(report_subjects) + (list(tuning_subjects) if include_tuning else [])
    out: dict[str, Any] = {"levels": levels, "pipelines": list(pipes),
                           "report_subjects": list(report_subjects),
                           "tuning_subjects": list(tuning_subjects), "folds": folds,
                           "results": {name: [] for name in pipes}}
    for d in levels:
        data = generate(prof, n_subjects=n_subjects, n_trials=n_trials, seed=seed, difficulty=d,
                        adls=adls)
        missing = [s for s in subjects if s not in data.subjects]
        if missing:
            raise ValueError(f"subjects {missing} are not in the twin ({data.subjects})")
        for name, params in pipes.items():
            per: dict[str, list[TrialMetrics]] = {s: [] for s in subjects}
            for part in stream_folds(data, prof, subjects, folds=folds,
                                     controller_params=common | params, n_jobs=n_jobs):
                per[part["subject"]] += part["metrics"]
            rep = [m for s in report_subjects for m in per[s]]
            entry = {"difficulty": d, "accuracy": summarize(rep)["accuracy"],
                     "per_subject": {s: summarize(per[s])["accuracy"] for s in subjects},
                     "summary": summarize(rep)}
            if include_tuning:
                entry["tuning_accuracy"] = summarize(
                    [m for s in tuning_subjects for m in per[s]])["accuracy"]
            out["results"][name].append(entry)
    return out


def plot(result: Mapping[str, Any], path: str | Path, *, chance: float | None = None,
         targets: Mapping[float, float] | None = None) -> None:
    """The difficulty sweep as a PNG: accuracy per level, one line per pipeline.

    Parameters
    ----------
    result : dict
        What :func:`difficulty_sweep` returned.
    path : str or Path
        Output file.
    chance : float, optional
        A chance level of the per-frame actuation (a fraction), drawn as a dotted line (e.g.
        one over the profile's actuations).
    targets : mapping of float to float, optional
        Difficulty -> target accuracy, drawn as markers.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import PercentFormatter

    fig, ax = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
    styles = {"paper": ("#dd8452", "o", "paper's uncorrected pipeline", -14),
              "ours": ("#55a868", "s", "ours (controller defaults)", 7)}
    for name, rows in result["results"].items():
        colour, marker, label, dy = styles.get(name, (None, "^", name, 7))
        xs = [r["difficulty"] for r in rows]
        ys = [r["accuracy"] for r in rows]
        ax.plot(xs, ys, marker=marker, color=colour, label=label)
        for x, y in zip(xs, ys, strict=True):
            # Beside the point where a target marker sits above it, so the two do not overlap.
            side = bool(targets) and x in targets and dy > 0
            ax.annotate(f"{y:.1%}", (x, y), textcoords="offset points",
                        xytext=(14, -3) if side else (0, dy), ha="left" if side else "center",
                        fontsize=9, color=colour)
    if targets:
        tx = sorted(targets)
        ax.plot(tx, [targets[x] for x in tx], ls="none", marker="_", ms=22, mew=2.5,
                color="0.15", label="target (held-out subjects)")
    if chance is not None:
        ax.axhline(chance, color="0.3", ls=":", lw=1.5,
                   label=f"chance: uniform over the actuations ({chance:.1%})")
    ax.set_xlabel("twin difficulty (1 = calibrated to the paper)", fontsize=10)
    ax.set_ylabel("per-frame actuation accuracy (%)", fontsize=10)
    ax.set_ylim(0, 1.04)
    ax.yaxis.set_major_formatter(PercentFormatter(xmax=1, decimals=0))
    ax.tick_params(labelsize=10)
    ax.set_xticks(list(result.get("levels") or sorted({r["difficulty"] for rows in
                                                       result["results"].values()
                                                       for r in rows})))
    ax.grid(alpha=0.3)
    subjects = ", ".join(result.get("report_subjects", []))
    held = result.get("report_is_held_out", True)
    ax.set_title("Streaming actuation accuracy vs twin difficulty "
                 f"({'held out' if held else 'not held out'}: {subjects}; "
                 f"{'last trial replayed' if result.get('folds', 'last') == 'last' else 'loto'})",
                 fontsize=10)
    fig.legend(loc="outside lower center", ncol=2, fontsize=10, frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# Imported last: metrics imports this module at its end, and a joblib worker that unpickles
# ``_fit_and_replay`` imports this module first; either order then finds every name defined.
from shared_control.experiments.metrics import (  # noqa: E402
    DEFAULT_LATENCY_CAP_MS,
    DecisionStream,
    TrialMetrics,
    TrialTruth,
    evaluate,
    paper_params,
    summarize,
)

if _CAP_MS != DEFAULT_LATENCY_CAP_MS:  # pragma: no cover - the two must agree
    raise ImportError("_metric_runs._CAP_MS differs from metrics.DEFAULT_LATENCY_CAP_MS")
