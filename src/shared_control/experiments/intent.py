"""The paper's Fig. 4a: next-sub-task prediction of the DBN layer with ideal input.

Usage::

    from shared_control.data import default_profile
    from shared_control.data.synthetic import generate
    from shared_control.experiments import intent
    dataset = generate(default_profile(), n_subjects=4, n_trials=5, seed=0)
    result = intent.run(dataset, alpha=0.1, n_jobs=1)
    intent.plot(result, "fig4a_intent.png")

``run(dataset, *, alpha=0.1, n_jobs=1, indicator_error=0.1, alphas=(0.01, 0.1, 1.0),
errors=(0.05, 0.1, 0.2, 0.3), random_state=0) -> dict`` evaluates every model of
:data:`MODELS` by leave-one-trial-out within each subject (the paper fits per subject): for
each subject and each of its trial numbers, the models are fitted on that subject's other trials
(all ADLs) and predict every segment ``t >= 1`` of the held-out trials from the true previous
sub-task (and, where used, the true EMG indicator of the previous segment), repetitions
included. Accuracy is pooled over the steps of a (subject, ADL)
cell. The returned plain data:

- ``models``: the model names, ``adls``, ``subjects``, ``recurrent_adls`` (ADLs with a loop in the
  profile, else with a repeated sub-task in some trial), ``n_steps[adl][subject]``;
- ``per_model[name]``: ``mean`` (over (subject, ADL) cells, the figure's average), ``std`` (over
  subjects of their per-subject means), ``per_adl[adl] = {"mean", "std", "per_subject"}``
  (mean/std over subjects, as the figure's bars and error bars), ``per_subject[subject]`` (over
  all of the subject's steps), ``recurrent_mean`` / ``non_recurrent_mean``;
- ``pooled[name]``: the same leave-one-trial-out with training on every subject's other trials
  (an extra: one network per ADL shared by all users): ``mean`` and ``per_adl[adl]``;
- ``indicator_gain[adl]``: ``dbn`` minus ``markov`` mean accuracy (where the indicator helps);
- ``duration_gain``: on the recurrent ADLs, ``{"with_indicator": dbn_duration - dbn,
  "without_indicator": markov_duration - markov, "noisy_indicator": dbn_noisy_duration -
  dbn_noisy_aware}``;
- ``alpha_sweep``: ``{"alphas": [...], "dbn": [mean accuracy per alpha]}``;
- ``error_sweep``: recurrent-ADL accuracy when the test indicator is flipped with each
  probability of ``errors``: ``{"errors": [...], "dbn", "dbn_noise_aware", "dbn_duration",
  "dbn_duration_noise_aware": [one per error]}`` (``*_noise_aware``: the model is told the error
  rate, ``indicator_noise``), plus the indicator-free ``markov`` / ``markov_duration`` levels;
- ``params``: the settings; ``seconds``: wall time;
- ``paper``: the reference numbers (92% average; above 80% on every ADL but screw_lightbulb).

Models (:data:`MODELS`): ``dbn`` (the paper's network with the true indicator), ``markov`` (the
same network without the indicator: a first-order Markov chain; its prediction is also the
"most frequent next sub-task given the previous one"), ``most_frequent`` (the ADL's most frequent
sub-task at ``t >= 1``, ignoring the past), ``dbn_duration`` / ``markov_duration`` (the
duration-aware hazard on top, beyond the paper), and ``dbn_noisy`` (the indicator flipped with
probability ``indicator_error`` at test time, a stand-in for the errors of the EMG indicator of
layer 1; training uses the true indicator), ``dbn_noisy_aware`` (the same model told the error
rate, ``indicator_noise``) and ``dbn_noisy_duration`` (that plus the duration hazard).

``plot(result, path)`` draws grouped bars per ADL (mean ± std over subjects) for the DBN and its
baselines like Fig. 4a, and a second panel per subject, as a PNG.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from joblib import Parallel, delayed

from shared_control._numbers import check_number
from shared_control._rng import as_generator
from shared_control.experiments._plotting import percent_axis
from shared_control.intent import IntentModel

__all__ = ["MODELS", "PAPER", "plot", "run"]

#: Model name -> (IntentModel kwargs or None for most-frequent, indicator at test: true/noisy/none).
#: ``indicator_noise: None`` is filled in with the run's ``indicator_error``.
_SPECS: dict[str, tuple[dict[str, Any] | None, str]] = {
    "dbn": ({"use_indicator": True}, "true"),
    "markov": ({"use_indicator": False}, "none"),
    "most_frequent": (None, "none"),
    "dbn_duration": ({"use_indicator": True, "duration_aware": True}, "true"),
    "markov_duration": ({"use_indicator": False, "duration_aware": True}, "none"),
    "dbn_noisy": ({"use_indicator": True}, "noisy"),
    "dbn_noisy_aware": ({"use_indicator": True, "indicator_noise": None}, "noisy"),
    "dbn_noisy_duration": (
        {"use_indicator": True, "duration_aware": True, "indicator_noise": None},
        "noisy",
    ),
}
MODELS: tuple[str, ...] = tuple(_SPECS)

#: The paper's reported figures (Section IV.B, Fig. 4a).
PAPER: dict[str, Any] = {
    "mean": 0.92,
    "min_adl_except": {"adl": "screw_lightbulb", "min": 0.80},
    "note": (
        "leave-one-out over 5 trials per subject, 4 subjects, ideal sub-task input; accuracy "
        "above 80% on every ADL but screw_lightbulb; recurrent ADLs lower"
    ),
}

_Record = tuple[str, int, str, list[str], list[int]]  # subject, trial, adl, labels, indicators


class _MostFrequent:
    """Predict the ADL's most frequent sub-task over segments ``t >= 1`` (ties: first seen)."""

    def fit(self, sequences: Sequence[tuple[str, list[str]]]) -> _MostFrequent:
        counts: dict[str, Counter] = {}
        for adl, seq in sequences:
            counts.setdefault(adl, Counter()).update(seq[1:] or seq)
        self.label_ = {adl: c.most_common(1)[0][0] for adl, c in counts.items()}
        self.adls_ = tuple(self.label_)
        return self

    def predict_sequence(self, adl: str, seq: list[str], indicators=None) -> list[str]:
        return [self.label_.get(adl, "")] * (len(seq) - 1)


def _records(dataset) -> list[_Record]:
    seqs = dataset.sequences()
    inds = dataset.indicators()
    return [
        (t.subject, int(t.trial), adl, list(labels), list(ind))
        for t, (adl, labels), ind in zip(dataset.trials, seqs, inds, strict=True)
    ]


def _recurrent_adls(dataset, records: list[_Record]) -> list[str]:
    profile = getattr(dataset, "profile", None)
    adls = list(dict.fromkeys(r[2] for r in records))
    if profile is not None:
        return [a for a in adls if a in profile.adls and profile.loops(a)]
    return [a for a in adls if any(len(set(r[3])) < len(r[3]) for r in records if r[2] == a)]


def _flip(ind: list[int], p: float, rng: np.random.Generator) -> list[int]:
    flips = rng.random(len(ind)) < p
    return [int(v) ^ int(f) for v, f in zip(ind, flips, strict=True)]


def _evaluate_fold(
    train: list[_Record],
    test: list[_Record],
    alpha: float,
    noisy: dict[tuple[str, int, str], list[int]],
    specs: dict[str, tuple[dict[str, Any] | None, str]],
) -> dict[str, dict[tuple[str, str], list[int]]]:
    """Hits and steps per (subject, ADL) for every model of ``specs`` on one fold."""
    seqs = [(r[2], r[3]) for r in train]
    inds = [r[4] for r in train]
    out: dict[str, dict[tuple[str, str], list[int]]] = {}
    for name, (kwargs, evidence) in specs.items():
        model: Any
        if kwargs is None:
            model = _MostFrequent().fit(seqs)
        else:
            model = IntentModel(alpha=alpha, **kwargs).fit(seqs, inds)
        cells = out.setdefault(name, {})
        for subject, trial, adl, labels, ind in test:
            if len(labels) < 2 or adl not in getattr(model, "adls_", (adl,)):
                continue
            given = {"true": ind, "none": None, "noisy": noisy.get((subject, trial, adl))}[evidence]
            pred = model.predict_sequence(adl, labels, given)
            hits = sum(p == s for p, s in zip(pred, labels[1:], strict=True))
            cell = cells.setdefault((subject, adl), [0, 0])
            cell[0] += hits
            cell[1] += len(pred)
    return out


def _folds(records: list[_Record], per_subject: bool) -> list[tuple[list[_Record], list[_Record]]]:
    folds = []
    groups = sorted({r[0] for r in records}) if per_subject else [None]
    for subject in groups:
        mine = [r for r in records if subject is None or r[0] == subject]
        for trial in sorted({r[1] for r in mine}):
            test = [r for r in mine if r[1] == trial]
            train = [r for r in mine if r[1] != trial]
            if train and test:
                folds.append((train, test))
    return folds


def _run_folds(folds, alpha, noisy, specs, n_jobs) -> dict[str, dict[tuple[str, str], list[int]]]:
    if n_jobs == 1:
        parts = [_evaluate_fold(tr, te, alpha, noisy, specs) for tr, te in folds]
    else:
        parts = Parallel(n_jobs=n_jobs)(
            delayed(_evaluate_fold)(tr, te, alpha, noisy, specs) for tr, te in folds
        )
    total: dict[str, dict[tuple[str, str], list[int]]] = {m: {} for m in specs}
    for part in parts:
        for name, cells in part.items():
            for key, (hits, steps) in cells.items():
                cell = total[name].setdefault(key, [0, 0])
                cell[0] += hits
                cell[1] += steps
    return total


def _summarise(
    cells: dict[tuple[str, str], list[int]],
    adls: list[str],
    subjects: list[str],
    recurrent: list[str],
) -> dict[str, Any]:
    acc = {k: h / s for k, (h, s) in cells.items() if s}
    per_adl = {}
    for adl in adls:
        vals = {s: acc[(s, adl)] for s in subjects if (s, adl) in acc}
        if vals:
            v = np.array(list(vals.values()))
            per_adl[adl] = {"mean": float(v.mean()), "std": float(v.std()), "per_subject": vals}
    per_subject = {}
    for s in subjects:
        hs = [cells[(s, a)] for a in adls if (s, a) in cells and cells[(s, a)][1]]
        if hs:
            per_subject[s] = sum(h for h, _ in hs) / sum(n for _, n in hs)
    subj_means = [np.mean([acc[(s, a)] for a in adls if (s, a) in acc]) for s in per_subject]

    def mean_over(which: list[str]) -> float | None:
        vals = [acc[(s, a)] for s in subjects for a in which if (s, a) in acc]
        return float(np.mean(vals)) if vals else None

    return {
        "mean": mean_over(adls),
        "std": float(np.std(subj_means)) if subj_means else None,
        "per_adl": per_adl,
        "per_subject": per_subject,
        "recurrent_mean": mean_over(recurrent),
        "non_recurrent_mean": mean_over([a for a in adls if a not in recurrent]),
    }


def run(
    dataset,
    *,
    alpha: float = 0.1,
    n_jobs: int = 1,
    indicator_error: float = 0.1,
    alphas: Sequence[float] = (0.01, 0.1, 1.0),
    errors: Sequence[float] = (0.05, 0.1, 0.2, 0.3),
    random_state: int | None = 0,
) -> dict[str, Any]:
    """Leave-one-trial-out next-sub-task accuracy per ADL and subject (the paper's Fig. 4a).

    Parameters
    ----------
    dataset : shared_control.data.Dataset
        Labelled trials; ``dataset.sequences()`` and ``dataset.indicators()`` are the input.
    alpha : float, default=0.1
        Additive smoothing of every :class:`~shared_control.intent.IntentModel`.
    n_jobs : int, default=1
        Folds run in parallel with joblib when not 1.
    indicator_error : float, default=0.1
        Flip probability of the indicator given to the ``*_noisy`` models at test time.
    alphas : sequence of float
        Smoothing values swept for the ``dbn`` model (``alpha_sweep``).
    errors : sequence of float
        Indicator flip probabilities of ``error_sweep`` (each in [0, 1]).
    random_state : int or None, default=0
        Seeds the indicator flips.

    Returns
    -------
    dict
        Plain JSON-serialisable results; keys in the module docstring.
    """
    indicator_error = check_number(indicator_error, "indicator_error", low=0.0, high=1.0)
    errors = [check_number(e, f"errors[{i}]", low=0.0, high=1.0) for i, e in enumerate(errors)]
    t0 = time.perf_counter()
    records = _records(dataset)
    if not records:
        raise ValueError("the dataset has no trials")
    adls = list(dataset.adls) if getattr(dataset, "adls", None) else []
    adls = adls or list(dict.fromkeys(r[2] for r in records))
    subjects = list(dict.fromkeys(r[0] for r in records))
    recurrent = _recurrent_adls(dataset, records)
    rng = as_generator(random_state)
    noisy = {(r[0], r[1], r[2]): _flip(r[4], indicator_error, rng) for r in records}

    flip = min(float(indicator_error), 0.49)  # the model's indicator_noise must stay below 1/2
    main_specs = {
        name: (
            None if kw is None else {k: flip if v is None else v for k, v in kw.items()},
            evidence,
        )
        for name, (kw, evidence) in _SPECS.items()
    }
    per_subject_folds = _folds(records, per_subject=True)
    cells = _run_folds(per_subject_folds, alpha, noisy, main_specs, n_jobs)
    per_model = {m: _summarise(cells[m], adls, subjects, recurrent) for m in MODELS}
    pooled_cells = _run_folds(_folds(records, per_subject=False), alpha, noisy, main_specs, n_jobs)
    pooled = {}
    for m in MODELS:
        s = _summarise(pooled_cells[m], adls, subjects, recurrent)
        pooled[m] = {
            "mean": s["mean"],
            "per_adl": {a: v["mean"] for a, v in s["per_adl"].items()},
            "recurrent_mean": s["recurrent_mean"],
        }
    sweep = []
    for a in alphas:
        c = _run_folds(per_subject_folds, float(a), noisy, {"dbn": _SPECS["dbn"]}, n_jobs)
        sweep.append(_summarise(c["dbn"], adls, subjects, recurrent)["mean"])

    # Indicator error sweep on the recurrent ADLs: the paper's DBN, the same told the error rate
    # (indicator_noise), and both with the duration hazard.
    error_sweep: dict[str, Any] = {"errors": [float(e) for e in errors]}
    for e in errors:
        rng_e = as_generator(random_state)
        noisy_e = {(r[0], r[1], r[2]): _flip(r[4], float(e), rng_e) for r in records}
        specs = {
            "dbn": ({}, "noisy"),
            "dbn_noise_aware": ({"indicator_noise": min(float(e), 0.49)}, "noisy"),
            "dbn_duration": ({"duration_aware": True}, "noisy"),
            "dbn_duration_noise_aware": (
                {"duration_aware": True, "indicator_noise": min(float(e), 0.49)},
                "noisy",
            ),
        }
        c = _run_folds(per_subject_folds, alpha, noisy_e, specs, n_jobs)
        for name in specs:
            summary = _summarise(c[name], adls, subjects, recurrent)
            error_sweep.setdefault(name, []).append(summary["recurrent_mean"])
    error_sweep["markov"] = per_model["markov"]["recurrent_mean"]
    error_sweep["markov_duration"] = per_model["markov_duration"]["recurrent_mean"]

    def gain(new: str, old: str) -> float | None:
        x, y = per_model[new]["recurrent_mean"], per_model[old]["recurrent_mean"]
        return None if x is None or y is None else x - y

    indicator_gain = {
        a: per_model["dbn"]["per_adl"][a]["mean"] - per_model["markov"]["per_adl"][a]["mean"]
        for a in adls
        if a in per_model["dbn"]["per_adl"] and a in per_model["markov"]["per_adl"]
    }
    n_steps = {a: {} for a in adls}
    for (s, a), (_, n) in cells["dbn"].items():
        n_steps.setdefault(a, {})[s] = n
    return {
        "models": list(MODELS),
        "adls": adls,
        "subjects": subjects,
        "recurrent_adls": recurrent,
        "n_steps": n_steps,
        "per_model": per_model,
        "pooled": pooled,
        "indicator_gain": indicator_gain,
        "duration_gain": {
            "with_indicator": gain("dbn_duration", "dbn"),
            "without_indicator": gain("markov_duration", "markov"),
            "noisy_indicator": gain("dbn_noisy_duration", "dbn_noisy_aware"),
        },
        "alpha_sweep": {"alphas": [float(a) for a in alphas], "dbn": sweep},
        "error_sweep": error_sweep,
        "params": {
            "alpha": float(alpha),
            "indicator_error": float(indicator_error),
            "random_state": random_state,
            "evaluation": "leave-one-trial-out per subject, steps t >= 1, repetitions included",
        },
        "seconds": round(time.perf_counter() - t0, 3),
        "paper": dict(PAPER),
    }


#: Models drawn as bars by :func:`plot`, with their legend labels (``most_frequent`` is drawn as
#: the chance level).
_PLOTTED = (
    ("dbn", "DBN (indicator)"),
    ("dbn_duration", "DBN + duration"),
    ("markov", "Markov chain (no indicator)"),
    ("markov_duration", "Markov + duration"),
    ("dbn_noisy", "DBN, noisy indicator"),
    ("dbn_noisy_duration", "DBN noise-aware + duration, noisy ind."),
)
_CHANCE = "chance: most frequent sub-task (per group)"


def _chance_segments(ax, levels: Sequence[float | None], half: float) -> None:
    """A dotted segment at each group's chance level (one legend entry)."""
    k = np.array([i for i, v in enumerate(levels) if v is not None])
    if k.size:
        ax.hlines([levels[i] for i in k], k - half, k + half, color="0.2", ls=":", lw=2,
                  label=_CHANCE, zorder=3)


def plot(result: dict[str, Any], path: str | Path) -> None:
    """Grouped bars per ADL and per subject (mean ± std over subjects), like the paper's Fig. 4a.

    The chance level is the ``most_frequent`` model of the result (the ADL's most frequent
    sub-task, same folds), a dotted segment over each bar group.

    Parameters
    ----------
    result : dict
        The output of :func:`run` (or the same data read back from JSON).
    path : str or Path
        PNG file to write.
    """
    matplotlib.use("Agg")

    per_model = result["per_model"]
    models = [(m, lab) for m, lab in _PLOTTED if m in per_model]
    adls = [a for a in result["adls"] if a in per_model["dbn"]["per_adl"]]
    subjects = list(result["subjects"])
    base = per_model.get("most_frequent")
    width = 0.8 / max(len(models), 1)
    fig, (ax1, ax2) = plt.subplots(
        1,
        2,
        figsize=(11.5, 5.2),
        layout="constrained",
        gridspec_kw={"width_ratios": [max(len(adls), 1) + 1.5, max(len(subjects), 1) + 1]},
    )
    x = np.arange(len(adls) + 1)
    for n, (m, label) in enumerate(models):
        pa = per_model[m]["per_adl"]
        means = np.array([pa[a]["mean"] for a in adls] + [per_model[m]["mean"]])
        stds = np.array([pa[a]["std"] for a in adls] + [per_model[m]["std"] or 0.0])
        err = np.stack([np.minimum(stds, means), np.minimum(stds, 1 - means)])  # within 0-100%
        ax1.bar(
            x + (n - (len(models) - 1) / 2) * width, means, width, yerr=err, capsize=2,
            label=label,
        )
    ax1.axhline(result["paper"]["mean"], color="k", ls="--", lw=0.8,
                label=f"paper mean ({result['paper']['mean']:.0%})")
    if base is not None:
        _chance_segments(ax1, [base["per_adl"].get(a, {}).get("mean") for a in adls]
                         + [base["mean"]], 0.45)
    names = [a.replace("_", " ") + ("*" if a in result["recurrent_adls"] else "") for a in adls]
    ax1.set_xticks(x, [*names, "mean"], rotation=25, ha="right")
    percent_axis(ax1, "next sub-task accuracy (%)")
    ax1.set_title("per ADL (* recurrent), leave-one-trial-out per subject\n"
                  "error bars: ± std over subjects (mean: over subject means)", fontsize=11)
    handles, labels = ax1.get_legend_handles_labels()
    xs = np.arange(len(subjects))
    for n, (m, label) in enumerate(models):
        ps = per_model[m]["per_subject"]
        ax2.bar(
            xs + (n - (len(models) - 1) / 2) * width,
            [ps.get(s, 0.0) for s in subjects],
            width,
            label=label,
        )
    if base is not None:
        _chance_segments(ax2, [base["per_subject"].get(s) for s in subjects], 0.45)
    ax2.set_xticks(xs, subjects)
    percent_axis(ax2, None)
    ax2.set_title("per subject, pooled over ADLs\n(no error bars)", fontsize=11)
    # below both panels, where it covers no bar
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=10, frameon=False)
    fig.savefig(path, dpi=120)
    plt.close(fig)
