"""What the user of the hand gets: the streaming controller's actuation, frame by frame.

Two report stages built on :mod:`shared_control.experiments.metrics`:

- :func:`run` fits the default :class:`~shared_control.control.SharedController` once per
  subject (folds ``"last"``: trials ``0 .. n-2`` train, the last trial of every ADL is replayed
  from a fresh stream) and measures every replayed frame: per-frame actuation accuracy,
  chatter, transition latency, harmful frames and the cause of every wrong frame. Settings were
  tuned on :data:`TUNING_SUBJECTS`; the held-out subjects (:data:`HELD_OUT_SUBJECTS`) are pooled
  apart when the data has them. :func:`plot_causes` draws the cause breakdown.
- :func:`run_sweep` regenerates the synthetic twin at several difficulties and measures the
  paper's uncorrected pipeline and ours on the held-out subjects
  (:func:`metrics.difficulty_sweep <shared_control.experiments.metrics.difficulty_sweep>`);
  :func:`plot_sweep` draws it.

Targets of the user-level figures are in :data:`TARGETS`; the report compares the measured
numbers with them (never a hard-coded verdict).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import PercentFormatter

from shared_control.experiments import metrics

__all__ = ["CAUSE_LABELS", "HELD_OUT_SUBJECTS", "SWEEP_LEVELS", "TARGETS", "TUNING_SUBJECTS",
           "plot_causes", "plot_sweep", "run", "run_sweep"]

#: Subjects the controller's settings were tuned on.
TUNING_SUBJECTS: tuple[str, ...] = ("S1", "S2")

#: Subjects never used for tuning: the held-out claims are measured on them.
HELD_OUT_SUBJECTS: tuple[str, ...] = ("S3", "S4")

#: Twin difficulties of the sweep (1 is calibrated to the paper).
SWEEP_LEVELS: tuple[float, ...] = (1.0, 1.25, 1.5, 2.0)

#: Targets of the user-level figures (fractions, ratios, ms, counts).
TARGETS: dict[str, float] = {
    "accuracy_at_1.0": 0.90,  # per-frame actuation accuracy, held out, difficulty 1.0
    "accuracy_at_1.5": 0.85,  # the same at difficulty 1.5
    "changes_ratio": 1.25,  # actuation changes / the truth's, at most
    "latency_ms_p50": 300.0,  # median transition latency, at most
    "controller_drops": 0,  # closed-loop drops of the controller
    "closed_loop_success": 0.90,  # closed-loop success rate, at least
    "closed_loop_vs_oracle": 0.95,  # controller's success / the oracle's, at least
}

#: Readable names of :data:`metrics.CAUSES <shared_control.experiments.metrics.CAUSES>`.
CAUSE_LABELS: dict[str, str] = {
    "warmup": "warm-up", "failsafe": "fail-safe", "policy": "actuation policy",
    "adl": "ADL wrong", "lag": "sub-task tracking lag", "intent": "sub-task (intent) wrong",
    "recall": "recall wrong",
}

_CAUSE_COLOURS = ("#bab0ac", "#9c755f", "#edc948", "#e15759", "#f28e2b", "#4e79a7", "#b07aa1")


def _roles(subjects: Sequence[str]) -> tuple[list[str], list[str]]:
    """(tuning, held-out) subjects present in ``subjects``."""
    return ([s for s in TUNING_SUBJECTS if s in subjects],
            [s for s in HELD_OUT_SUBJECTS if s in subjects])


def _majority(dataset, profile, parts: list[dict]) -> dict[str, Any]:
    """Share of the replayed frames whose true actuation is the most frequent one."""
    counts: dict[str, int] = {}
    for p in parts:
        for t in dataset.select(subject=p["subject"], trials=list(p["test_trials"])).trials:
            for a in metrics.true_actuations(profile, metrics.TrialTruth.from_trial(t)):
                counts[a] = counts.get(a, 0) + 1
    total = sum(counts.values())
    if not total:
        return {"actuation": None, "share": None}
    best = max(counts, key=lambda a: counts[a])
    return {"actuation": best, "share": counts[best] / total}


def run(dataset: Any, profile: Any, *, dim: int = 10_000, n_kernels: int = 10_000,
        random_state: int = 0, n_jobs: int = 1, folds: str = "last") -> dict[str, Any]:
    """Fit the default controller per subject, replay its held-out trials, measure them.

    Parameters
    ----------
    dataset : Dataset
        Recordings (every subject needs at least two trial numbers).
    profile : Profile
        The users' profile.
    dim, n_kernels, random_state : int
        ``SharedController`` parameters (everything else at the controller's defaults).
    n_jobs : int
        Subjects fitted in parallel.
    folds : {"last", "loto"}
        See :func:`metrics.stream_folds <shared_control.experiments.metrics.stream_folds>`.

    Returns
    -------
    dict
        JSON-ready: ``subjects``, ``tuning_subjects``, ``held_out_subjects``,
        ``report_subjects`` (the held-out ones when present, else every subject) and
        ``report_is_held_out``; ``all``, ``held_out``, ``tuning`` and ``report``
        (:func:`metrics.summarize` of those subjects' replays, None when there are none),
        ``per_subject``, ``per_adl`` (report subjects), ``test_trials`` per subject,
        ``chance`` (``uniform``: one over the profile's actuations; ``majority``: always the
        most frequent true actuation of the replayed frames), ``targets``, ``controller``,
        ``fit_s``, ``replay_s`` and ``seconds``.
    """
    t0 = time.perf_counter()
    params = {"dim": int(dim), "n_kernels": int(n_kernels), "random_state": int(random_state)}
    parts = metrics.stream_folds(dataset, profile, folds=folds, controller_params=params,
                                 n_jobs=n_jobs)
    trials = [m for p in parts for m in p["metrics"]]
    subjects = list(dict.fromkeys(p["subject"] for p in parts))
    tuning, held = _roles(subjects)
    report = held or subjects

    def pool(names: list[str]) -> dict[str, Any] | None:
        mine = [m for m in trials if m.subject in names]
        return metrics.summarize(mine) if mine else None

    test_trials: dict[str, list[int]] = {}
    for p in parts:
        test_trials.setdefault(p["subject"], []).extend(int(k) for k in p["test_trials"])
    return {
        "subjects": subjects, "tuning_subjects": tuning, "held_out_subjects": held,
        "report_subjects": report, "report_is_held_out": bool(held), "folds": folds,
        "test_trials": test_trials,
        "all": pool(subjects), "held_out": pool(held), "tuning": pool(tuning),
        "report": pool(report),
        "per_subject": metrics.by_subject(trials),
        "per_adl": metrics.by_adl([m for m in trials if m.subject in report]),
        "chance": {"uniform": 1.0 / len(profile.actuations),
                   "majority": _majority(dataset, profile, parts)},
        "targets": dict(TARGETS), "controller": "SharedController defaults, " + ", ".join(
            f"{k}={v}" for k, v in params.items()),
        "fit_s": round(sum(p["fit_s"] for p in parts), 2),
        "replay_s": round(sum(p["replay_s"] for p in parts), 2),
        "seconds": round(time.perf_counter() - t0, 2),
    }


def plot_causes(result: dict[str, Any], path: str | Path) -> None:
    """The wrong frames of every subject split by cause, % of all frames, as a PNG.

    One stacked horizontal bar per subject (its role in brackets), then the pooled held-out
    subjects and all subjects; the number after a bar is its share of wrong frames (100% minus
    the per-frame actuation accuracy).
    """
    matplotlib.use("Agg")

    rows: list[tuple[str, dict[str, Any]]] = []
    for s, summ in result["per_subject"].items():
        role = "held out" if s in result["held_out_subjects"] else \
            "tuning" if s in result["tuning_subjects"] else "other"
        rows.append((f"{s} ({role})", summ))
    if result.get("held_out") and len(result["held_out_subjects"]) > 1:
        rows.append(("held out, pooled", result["held_out"]))
    if result.get("all") and len(result["per_subject"]) > 1:
        rows.append(("all subjects, pooled", result["all"]))
    fig, ax = plt.subplots(figsize=(10, 1.6 + 0.5 * len(rows)), layout="constrained")
    y = np.arange(len(rows))[::-1]
    left = np.zeros(len(rows))
    for c, colour in zip(metrics.CAUSES, _CAUSE_COLOURS, strict=True):
        share = np.array([summ["cause_share"][c] for _, summ in rows], dtype=float)
        ax.barh(y, share, left=left, color=colour, label=CAUSE_LABELS[c], height=0.6)
        left += share
    top = max(0.05, float(left.max()) * 1.45)
    for k, (_, summ) in zip(y, rows, strict=True):
        wrong = 1.0 - summ["accuracy"]
        ax.text(wrong + 0.01 * top, k, f"{wrong:.1%} wrong ({summ['accuracy']:.1%} right)",
                va="center", fontsize=10)
    ax.set_yticks(y, [r[0] for r in rows], fontsize=10)
    ax.set_xlim(0, top)
    ax.xaxis.set_major_formatter(PercentFormatter(xmax=1, decimals=0 if top > 0.1 else 1))
    ax.tick_params(labelsize=10)
    ax.set_xlabel("wrong frames, % of all replayed frames (ceiling: 0%)", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    ax.set_title("Why a frame's actuation was wrong (streaming controller, last trial of "
                 "every ADL held out per subject)", fontsize=11)
    fig.legend(loc="outside lower center", ncol=4, fontsize=10, frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _twin_shape(dataset) -> dict[str, Any] | None:
    """``n_subjects``, ``n_trials`` and ``adls`` of a dataset shaped like the twin, else None."""
    subjects = list(dataset.subjects)
    if subjects != [f"S{k + 1}" for k in range(len(subjects))]:
        return None
    nos = sorted({int(t.trial) for t in dataset.trials})
    if nos != list(range(len(nos))):
        return None
    return {"n_subjects": len(subjects), "n_trials": len(nos), "adls": list(dataset.adls)}


def run_sweep(dataset: Any, profile: Any, *, data_seed: int | None,
              levels: Sequence[float] = SWEEP_LEVELS, dim: int = 10_000,
              n_kernels: int = 10_000, random_state: int = 0,
              n_jobs: int = 1) -> dict[str, Any]:
    """The difficulty sweep on the twin that ``dataset`` is (same subjects, trials, ADLs, seed).

    At every level the twin is generated again with the demo's shape and seed (level 1.0 is
    ``dataset`` itself: the generator gives identical trials for the same seed) and the paper's
    uncorrected pipeline (:func:`metrics.paper_params
    <shared_control.experiments.metrics.paper_params>`) and ours (the controller's defaults)
    are fitted per subject on trials ``0 .. n-2`` and replayed on the last one, on the held-out
    subjects only (every subject when the twin has none: then not a held-out claim). Cost:
    ``len(levels) x 2`` fits per reported subject.

    Parameters
    ----------
    dataset : Dataset
        The synthetic twin of the demo.
    profile : Profile
        Its profile.
    data_seed : int or None
        The twin's seed; None (not a twin) returns ``{"skipped": ...}``.
    levels : sequence of float
        Difficulties.
    dim, n_kernels, random_state, n_jobs : int
        Controller parameters common to both pipelines, and parallel fits.

    Returns
    -------
    dict
        What :func:`metrics.difficulty_sweep` returns, plus ``report_is_held_out``,
        ``chance`` (one over the profile's actuations), ``targets`` (difficulty -> accuracy
        target, as strings), ``twin`` and ``seconds``; or ``{"skipped": reason}``.
    """
    shape = None if data_seed is None else _twin_shape(dataset)
    if shape is None:
        return {"skipped": "the difficulty sweep regenerates the synthetic twin; the data is "
                           "not a twin of known seed"}
    t0 = time.perf_counter()
    tuning, held = _roles(list(dataset.subjects))
    report = held or list(dataset.subjects)
    out = metrics.difficulty_sweep(
        levels, profile=profile, n_subjects=shape["n_subjects"], n_trials=shape["n_trials"],
        seed=int(data_seed), tuning_subjects=tuning, report_subjects=report, folds="last",
        controller_params={"dim": int(dim), "n_kernels": int(n_kernels),
                           "random_state": int(random_state)},
        adls=shape["adls"], n_jobs=n_jobs)
    out.update(report_is_held_out=bool(held), chance=1.0 / len(profile.actuations),
               targets={"1.0": TARGETS["accuracy_at_1.0"], "1.5": TARGETS["accuracy_at_1.5"]},
               twin=shape | {"seed": int(data_seed)},
               seconds=round(time.perf_counter() - t0, 2))
    return out


def plot_sweep(result: dict[str, Any], path: str | Path) -> None:
    """:func:`metrics.plot <shared_control.experiments.metrics.plot>` with the result's chance
    line and targets."""
    targets = {float(k): float(v) for k, v in (result.get("targets") or {}).items()}
    metrics.plot(result, path, chance=result.get("chance"), targets=targets or None)
