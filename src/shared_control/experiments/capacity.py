"""The paper's Fig. 5: recall accuracy of the program-vector variants against dimension D.

Usage::

    from shared_control.experiments import capacity
    result = capacity.run(profile, dims=(256, 512, 1024, 2048, 4096, 8192, 10000, 16384),
                          n_seeds=20, n_jobs=1)
    capacity.plot(result, "fig5_capacity.png")

``run(profile, dims=..., n_seeds=20, n_jobs=1, variants=VARIANTS) -> dict`` fits one
:class:`~shared_control.recall.ReactiveRecall` per variant, dimension and seed (seeds
``0..n_seeds-1``), recalls every query the profile defines (all (ADL, sub-task, force state)
combinations, 300 for ``paper.toml``) and returns plain JSON-serialisable data:

- ``dims``, ``n_seeds``, ``n_candidates`` (actuations), ``seconds`` (wall time);
- ``variants[name]``: ``n_items`` and ``pv_names`` (items per PV), ``n_bits`` (PV bits stored per
  dimension, a list parallel to ``dims``), ``mean`` / ``std`` / ``min`` of the overall accuracy
  over seeds (lists parallel to ``dims``), ``per_pv[pv] = {"mean", "std"}``, ``analytical``
  (the independent-vector model of :mod:`shared_control.recall.capacity`, weighted by the queries
  each PV answers; ``None`` for ``corrected``, which is not a plain majority bundle),
  ``analytical_per_pv[pv]``, ``structured`` / ``structured_per_pv`` (the same binomial race fed
  with each query's own measured agreement, pooled over seeds and dims: what the model predicts
  once the uneven, slightly weaker signal of a real profile's dependent items is known; ``None``
  for ``corrected``),
  ``signal[pv]`` (measured mean similarity of the correct actuation minus 1/2, per dim) and
  ``signal_analytical[pv]`` (``p - 1/2`` of the majority model);
- ``summary``: accuracy at the paper's D = 10,000 (when swept) and the smallest swept D at which
  each variant's mean reaches the paper's 98.4%;
- ``paper``: the reference numbers (98.4% overall at D = 10,000; PV1 97.9%; PV2 100%).

``plot(result, path)`` draws mean ± std bands per variant with the analytical curves dashed on
top, and the two_pv per-PV curves (with the ``structured`` race dotted) in a second panel, as a
PNG.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from joblib import Parallel, delayed
from matplotlib.ticker import PercentFormatter

from shared_control._numbers import check_number
from shared_control.recall import VARIANTS, ReactiveRecall
from shared_control.recall import capacity as cap

__all__ = ["DEFAULT_DIMS", "PAPER", "plot", "run"]

DEFAULT_DIMS: tuple[int, ...] = (256, 512, 1024, 2048, 4096, 8192, 10000, 16384)

#: The paper's reported figures (Section IV.C, Fig. 5).
PAPER: dict[str, Any] = {
    "dim": 10000,
    "two_pv": 0.984,
    "two_pv_pv1": 0.979,
    "two_pv_pv2": 1.0,
    "n_items": {"naive": [300], "pruned": [234], "two_pv": [212, 22]},
    "note": "accuracy of the adopted two-PV model at D = 10,000; Fig. 5 plots all three models",
}
_TARGET = 0.984


def _one_seed(profile, variant: str, dims: Sequence[int], seed: int) -> dict[str, Any]:
    acc, per_pv, signal = [], [], []
    n_items = pv_names = None
    agree = None  # per query: agreeing bits of the correct actuation, summed over dims
    for d in dims:
        rr = ReactiveRecall(variant=variant, dim=int(d), random_state=seed).fit(profile)
        dist, truth, pv = rr.query_distances()
        best = dist.argmin(axis=1)  # the first nearest wins a tie, as in recall()
        ok = best == truth
        acc.append(float(ok.mean()))
        per_pv.append([float(ok[pv == p].mean()) if np.any(pv == p) else 1.0
                       for p in range(len(rr.pv_names_))])
        d_true = dist[np.arange(len(truth)), truth]
        agree = (rr.dim_ - d_true) if agree is None else agree + (rr.dim_ - d_true)
        sim_true = 1.0 - d_true / rr.dim_
        signal.append([float(sim_true[pv == p].mean() - 0.5) if np.any(pv == p) else None
                       for p in range(len(rr.pv_names_))])
        n_items, pv_names = list(rr.n_items_), list(rr.pv_names_)
        weights = [int(np.sum(pv == p)) for p in range(len(pv_names))]
    return {"acc": acc, "per_pv": per_pv, "signal": signal, "n_items": n_items,
            "pv_names": pv_names, "weights": weights, "agree": agree.tolist(),
            "query_pv": pv.tolist()}


def _structured(runs, dims: Sequence[int], n_candidates: int, n_pvs: int):
    """The race fed with each query's measured agreement (pooled over seeds and dims)."""
    agree = np.sum([r["agree"] for r in runs], axis=0, dtype=np.float64)
    p_q = agree / (len(runs) * float(sum(dims)))
    qpv = np.asarray(runs[0]["query_pv"])
    overall, per_pv = [], [[] for _ in range(n_pvs)]
    for d in dims:
        a = cap.race_accuracy(p_q, int(d), n_candidates)
        overall.append(float(a.mean()))
        for p in range(n_pvs):
            per_pv[p].append(float(a[qpv == p].mean()) if np.any(qpv == p) else 1.0)
    return overall, per_pv


def _analytical(n_items: Sequence[int], weights: Sequence[int], dims: Sequence[int],
                n_candidates: int) -> tuple[list[float], list[list[float]]]:
    per_pv = [[cap.recall_accuracy(n, int(d), n_candidates) if n > 0 else 1.0 for d in dims]
              for n in n_items]
    total = float(sum(weights))
    overall = [sum(w * per_pv[p][k] for p, w in enumerate(weights)) / total
               for k in range(len(dims))]
    return overall, per_pv


def run(profile, dims: Sequence[int] = DEFAULT_DIMS, n_seeds: int = 20, n_jobs: int = 1,
        variants: Sequence[str] = VARIANTS) -> dict[str, Any]:
    """Sweep the dimension for every variant over ``n_seeds`` seeds (see the module docstring).

    Parameters
    ----------
    profile : shared_control.data.Profile
    dims : sequence of int
        Dimensions D in bits.
    n_seeds : int
        Seeds ``0..n_seeds-1`` of the item memories per variant and dimension.
    n_jobs : int
        Parallel workers (joblib) over (variant, seed) pairs; 1 runs in process.
    variants : sequence of str
        Any of :data:`shared_control.recall.VARIANTS`.

    Returns
    -------
    dict
        Plain JSON-serialisable results.
    """
    dims = [check_number(d, f"dims[{i}]", low=64, integer=True) for i, d in enumerate(dims)]
    if not dims:
        raise ValueError("dims must be a non-empty list of integers >= 64, got []")
    n_seeds = check_number(n_seeds, "n_seeds", low=1, integer=True)
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        raise ValueError(f"unknown variants {bad}; choose from {', '.join(VARIANTS)}")
    t0 = time.perf_counter()
    jobs = [(v, s) for v in variants for s in range(n_seeds)]
    if n_jobs == 1:
        outs = [_one_seed(profile, v, dims, s) for v, s in jobs]
    else:
        outs = Parallel(n_jobs=n_jobs)(delayed(_one_seed)(profile, v, dims, s) for v, s in jobs)
    n_cand = len(profile.actuations)
    result_variants: dict[str, Any] = {}
    for v in variants:
        runs = [o for (vv, _), o in zip(jobs, outs, strict=True) if vv == v]
        acc = np.array([r["acc"] for r in runs])  # (seeds, dims)
        per_pv = np.array([r["per_pv"] for r in runs])  # (seeds, dims, pvs)
        names, n_items, weights = runs[0]["pv_names"], runs[0]["n_items"], runs[0]["weights"]
        sig = np.array([[[np.nan if x is None else x for x in row] for row in r["signal"]]
                        for r in runs], dtype=float)
        if v == "corrected":
            ana, ana_pv = None, None
        else:
            ana, ana_pv = _analytical(n_items, weights, dims, n_cand)
        if v == "corrected":  # its signal depends on D (the correction acts at small D only)
            st, st_pv = None, None
        else:
            st, st_pv = _structured(runs, dims, n_cand, len(names))
        result_variants[v] = {
            "pv_names": names,
            "n_items": n_items,
            "n_queries": weights,
            "n_bits": [len(names) * d for d in dims],
            "mean": acc.mean(axis=0).tolist(),
            "std": acc.std(axis=0).tolist(),
            "min": acc.min(axis=0).tolist(),
            "per_pv": {name: {"mean": per_pv[:, :, p].mean(axis=0).tolist(),
                              "std": per_pv[:, :, p].std(axis=0).tolist()}
                       for p, name in enumerate(names)},
            "analytical": ana,
            "analytical_per_pv": None if ana_pv is None else dict(zip(names, ana_pv, strict=True)),
            "structured": st,
            "structured_per_pv": None if st_pv is None else dict(zip(names, st_pv, strict=True)),
            "signal": {name: np.nanmean(sig[:, :, p], axis=0).tolist()
                       for p, name in enumerate(names)},
            "signal_analytical": {name: (cap.similarity_margin(n) if n > 0 else None)
                                  for name, n in zip(names, n_items, strict=True)},
        }
    summary: dict[str, Any] = {"target": _TARGET, "min_dim_reaching_target": {}}
    for v, r in result_variants.items():
        reach = [d for d, m in zip(dims, r["mean"], strict=True) if m >= _TARGET]
        summary["min_dim_reaching_target"][v] = min(reach) if reach else None
    if PAPER["dim"] in dims:
        k = dims.index(PAPER["dim"])
        summary["at_paper_dim"] = {
            v: {"mean": r["mean"][k], "std": r["std"][k],
                "per_pv": {p: r["per_pv"][p]["mean"][k] for p in r["pv_names"]},
                "analytical": None if r["analytical"] is None else r["analytical"][k]}
            for v, r in result_variants.items()}
    return {
        "experiment": "capacity",
        "profile": getattr(profile, "name", None),
        "dims": dims,
        "n_seeds": int(n_seeds),
        "n_candidates": n_cand,
        "variants": result_variants,
        "summary": summary,
        "paper": PAPER,
        "seconds": time.perf_counter() - t0,
    }


_STYLE = {"naive": "tab:red", "pruned": "tab:orange", "two_pv": "tab:blue",
          "per_adl": "tab:green", "corrected": "tab:purple"}


def _percent_axis(ax, n_candidates: int | None) -> None:
    """0-100% accuracy axis, the chance line, legend and grid of one Fig. 5 panel."""
    if n_candidates:  # a uniform guess over the actuations
        ax.axhline(100 / n_candidates, color="0.2", ls="-.", lw=1.2,
                   label=f"chance (1/{n_candidates} actuations) {100 / n_candidates:.1f}%")
    ax.set_ylim(0, 102)
    ax.set_yticks(range(0, 101, 20))
    ax.yaxis.set_major_formatter(PercentFormatter(xmax=100, decimals=0))
    ax.set(xlabel="dimension D (bits)", ylabel="recall accuracy (%)")
    ax.tick_params(labelsize=10)
    # beside the panel, where it covers no curve
    ax.legend(fontsize=10, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    ax.grid(alpha=0.3)


def plot(result: dict[str, Any], path: str | Path) -> None:
    """Write the Fig. 5 plot of ``run``'s result to ``path`` (PNG).

    Lines: mean over the seeds; bands: ± std over the seeds; dashed: the analytical model;
    dash-dotted: chance, a uniform guess over the ``n_candidates`` actuations.
    """
    matplotlib.use("Agg")

    dims = np.asarray(result["dims"], dtype=float)
    n_cand = result.get("n_candidates")
    fig, axes = plt.subplots(2, 1, figsize=(10, 8.8), layout="constrained")
    ax = axes[0]
    for v, r in result["variants"].items():
        c = _STYLE.get(v)
        mean, std = np.asarray(r["mean"]), np.asarray(r["std"])
        items = r["n_items"]
        label = (f"{v} ({'+'.join(str(n) for n in items)} items)" if len(items) <= 2 else
                 f"{v} ({len(items)} PVs, {sum(items)} items)")
        ax.plot(dims, 100 * mean, "o-", color=c, label=label, ms=3)
        ax.fill_between(dims, 100 * np.clip(mean - std, 0, 1), 100 * np.clip(mean + std, 0, 1),
                        color=c, alpha=0.2)
        if r["analytical"] is not None:
            ax.plot(dims, 100 * np.asarray(r["analytical"]), "--", color=c, lw=1)
    p = result["paper"]
    ax.plot([p["dim"]], [100 * p["two_pv"]], "k*", ms=10, label="paper two_pv (98.4%)")
    ax.axhline(100 * result["summary"]["target"], color="grey", lw=0.6, ls=":")
    ax.set_title(f"(a) All queries: mean, band ± std over {result['n_seeds']} seeds "
                 "(dashed: analytical; dotted: 98.4% target)", fontsize=11)
    ax.set_xscale("log")
    ax.set_xticks(dims, [str(int(d)) for d in dims], rotation=45)
    ax.minorticks_off()
    _percent_axis(ax, n_cand)

    ax = axes[1]
    r = result["variants"].get("two_pv")
    if r is not None:
        for name, c in zip(r["pv_names"], ("tab:blue", "tab:cyan"), strict=False):
            mean = np.asarray(r["per_pv"][name]["mean"])
            std = np.asarray(r["per_pv"][name]["std"])
            n = r["n_items"][r["pv_names"].index(name)]
            ax.plot(dims, 100 * mean, "o-", color=c, ms=3, label=f"two_pv {name} ({n} items)")
            ax.fill_between(dims, 100 * np.clip(mean - std, 0, 1),
                            100 * np.clip(mean + std, 0, 1), color=c, alpha=0.2)
            ax.plot(dims, 100 * np.asarray(r["analytical_per_pv"][name]), "--", color=c, lw=1)
            if r.get("structured_per_pv"):
                ax.plot(dims, 100 * np.asarray(r["structured_per_pv"][name]), ":", color="k",
                        lw=1, label="race with measured signal" if name == r["pv_names"][0]
                        else None)
        ax.plot([p["dim"]], [100 * p["two_pv_pv1"]], "k*", ms=10, label="paper PV1 (97.9%)")
        ax.plot([p["dim"]], [100 * p["two_pv_pv2"]], "kx", ms=8, label="paper PV2 (100%)")
    ax.set_title(f"(b) two_pv per program vector (PV): band ± std over {result['n_seeds']} "
                 "seeds (dashed: analytical)", fontsize=11)
    ax.set_xscale("log")
    ax.set_xticks(dims, [str(int(d)) for d in dims], rotation=45)
    ax.minorticks_off()
    _percent_axis(ax, n_cand)
    fig.savefig(path, dpi=120)
    plt.close(fig)
