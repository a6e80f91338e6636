"""The main job: every evaluation of the paper on one dataset, then the report.

``run_all(dataset, profile, out_dir, config)`` runs, in order, the paper's Figs. 3a (ADL from
EMG), 3b (sub-task from accelerometer), 4a (next sub-task, ideal input), 5 (recall capacity), 4b
(integration, with and without error correction) and a closed-loop simulation episode, writing one
PNG per figure, ``metrics.json`` and ``report.md`` / ``report.html`` into ``out_dir``.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shared_control.experiments import summary

__all__ = ["Config", "check_protocol", "make_console", "run_all"]


@dataclass
class Config:
    """Settings of one run of every evaluation.

    Parameters
    ----------
    dim : int
        Hypervector dimension D (bits) of every HDC model.
    n_jobs : int
        Parallel cross-validation folds (joblib).
    seed : int
        Seed of every model.
    capacity_seeds : int
        Seeds per dimension in the capacity sweep.
    closed_loop : bool
        Run the MuJoCo closed-loop episode when mujoco loads.
    source : str
        What the data is (shown in the report).
    data_seed : int or None
        Seed of the synthetic twin, when the data is synthetic.
    n_kernels : int
        ROCKET kernels of every sub-task classifier.
    capacity_dims : tuple of int or None
        Dimensions of the capacity sweep (None: the experiment's default, 256 to 16,384).
    """

    dim: int = 10_000
    n_jobs: int = 1
    seed: int = 0
    capacity_seeds: int = 20
    closed_loop: bool = True
    source: str = "synthetic twin"
    data_seed: int | None = None
    n_kernels: int = 10_000
    capacity_dims: tuple[int, ...] | None = None


def check_protocol(dataset, source: str = "the dataset") -> None:
    """Check that ``dataset`` supports leave-one-trial-out within each subject.

    Raises
    ------
    DataFormatError
        Naming the subject and ADL that has fewer than two trial numbers.
    """
    from shared_control.errors import DataFormatError

    if len(dataset) == 0:
        raise DataFormatError(f"{source}: no trials")
    trials: dict[tuple[str, str], set[int]] = {}
    for t in dataset.trials:
        trials.setdefault((t.subject, t.adl), set()).add(int(t.trial))
    few = [f"{s}/{a} ({len(n)})" for (s, a), n in sorted(trials.items()) if len(n) < 2]
    if few:
        raise DataFormatError(
            f"{source}: leave-one-trial-out needs at least 2 trials per subject and ADL; "
            f"too few in {', '.join(few[:5])}" + (" ..." if len(few) > 5 else ""))


def make_console():
    """A rich console for progress output (plain text when not a terminal)."""
    from rich.console import Console

    return Console(highlight=False)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _stages(dataset, profile, cfg: Config) -> list[tuple[str, str, Callable[[], dict],
                                                        Callable[[dict, Path], None]]]:
    from shared_control.experiments import capacity, integration, intent, recognition

    stages = [
        ("fig3a_adl", "Fig. 3a: ADL from EMG (HDC)",
         lambda: recognition.run_adl(dataset, dim=cfg.dim, n_jobs=cfg.n_jobs,
                                     random_state=cfg.seed),
         recognition.plot_adl),
        ("fig3b_subtask", "Fig. 3b: sub-task from accelerometer (ROCKET)",
         lambda: recognition.run_subtask(dataset, n_kernels=cfg.n_kernels, n_jobs=cfg.n_jobs,
                                         random_state=cfg.seed),
         recognition.plot_subtask),
        ("fig4a_intent", "Fig. 4a: next sub-task, ideal input (DBN)",
         lambda: intent.run(dataset, n_jobs=cfg.n_jobs),
         intent.plot),
        ("fig5_capacity", "Fig. 5: recall capacity (HDC program vectors)",
         lambda: capacity.run(profile, n_seeds=cfg.capacity_seeds, n_jobs=cfg.n_jobs,
                              **({"dims": cfg.capacity_dims} if cfg.capacity_dims else {})),
         capacity.plot),
        ("fig4b_integration", "Fig. 4b: integrated layers, with error correction",
         lambda: integration.run(dataset, profile, dim=cfg.dim, n_jobs=cfg.n_jobs,
                                 n_kernels=cfg.n_kernels, random_state=cfg.seed),
         integration.plot),
    ]
    if cfg.closed_loop:
        def closed():
            from shared_control.experiments import closed_loop

            return closed_loop.run(dataset, profile, dim=cfg.dim, random_state=cfg.seed)

        def closed_plot(result, path):
            from shared_control.experiments import closed_loop

            closed_loop.plot(result, path)

        stages.append(("closed_loop", "Closed loop: MuJoCo Shadow hand", closed, closed_plot))
    return stages


def run_all(dataset, profile, out_dir: Path, cfg: Config, console=None) -> dict:
    """Run every evaluation, write the figures, ``metrics.json`` and the report.

    Returns the metrics dict that was written.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = console or make_console()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics: dict[str, Any] = {
        "config": asdict(cfg),
        "dataset": {"n_trials": len(dataset), "subjects": list(dataset.subjects),
                    "adls": list(dataset.adls), "profile": profile.name},
        "environment": {"python": platform.python_version(), "machine": platform.machine()},
        "timings_s": {},
    }
    stages = _stages(dataset, profile, cfg)
    t_all = time.perf_counter()
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/"
                  "{task.total}"), TimeElapsedColumn(), console=console) as bar:
        task = bar.add_task("evaluations", total=len(stages))
        for key, label, run, plot in stages:
            bar.update(task, description=label)
            t0 = time.perf_counter()
            try:
                result = _jsonable(run())
            except ImportError as exc:
                # only optional extras (the simulator's renderer) may be missing
                if key != "closed_loop":
                    raise
                result = {"skipped": f"{type(exc).__name__}: {exc}"}
            metrics[key] = result
            png = out_dir / f"{key}.png"
            if "skipped" not in result:
                plot(result, png)
            metrics["timings_s"][key] = round(time.perf_counter() - t0, 2)
            bar.advance(task)
    metrics["timings_s"]["total"] = round(time.perf_counter() - t_all, 2)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2), encoding="utf-8")
    sections = summary.sections(metrics, [(k, label) for k, label, *_ in stages], out_dir)
    from shared_control.experiments.report import write_report

    md, page = write_report(out_dir, "shared-control evaluation report", sections)
    summary.print_table(metrics, console)
    console.print(f"wrote {md}, {page}, {out_dir / 'metrics.json'} "
                  f"(total {metrics['timings_s']['total']:.0f} s)")
    return metrics
