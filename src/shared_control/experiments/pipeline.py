"""The main job: every evaluation of the paper on one dataset, then the report.

``run_all(dataset, profile, out_dir, config)`` runs, in the paper's order, Figs. 3a (ADL from
EMG), 3b (sub-task from accelerometer), 4a (next sub-task, ideal input), 4b (integration, with
and without error correction), 5 (recall capacity), then what the user of the hand gets (the
streaming controller per subject and the cause of every wrong frame, and the difficulty sweep
of the paper's pipeline and ours, :mod:`shared_control.experiments.streaming`), closed-loop
simulation episodes and a filmstrip of one of them, writing one PNG per figure,
``metrics.json`` and ``report.md`` / ``report.html`` into ``out_dir``.

Before the work, :func:`check_dataset` refuses data the models cannot use (naming the trial and
the problem) and :func:`data_warnings` lists what the data cannot support (one ADL, a constant
accelerometer, too few trials); the warnings go to the console and into the report.

Progress goes to standard error: in a terminal a bar per stage with its folds and an estimate of
the time left, otherwise plain timestamped lines (:mod:`shared_control.experiments.progress`).
"""

from __future__ import annotations

import json
import platform
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shared_control import __version__
from shared_control.control import SharedController
from shared_control.errors import DataFormatError
from shared_control.experiments import (
    capacity,
    integration,
    intent,
    recognition,
    streaming,
    summary,
)
from shared_control.experiments.progress import (
    StageProgress,
    activity,
    make_console,
    progress_console,
    step_progress,
)
from shared_control.experiments.report import write_report
from shared_control.experiments.streaming import HELD_OUT_SUBJECTS
from shared_control.state import atomic_write_bytes

__all__ = ["FIGURES", "MIN_TRIAL_FRAMES", "QUICK_LEAVES_OUT", "REPORT_FILES", "Config",
           "StageProgress", "activity", "chance_levels", "check_dataset", "check_protocol",
           "data_warnings", "make_console", "progress_console", "run_all", "step_progress"]

#: Shortest trial the models accept, frames: the 5 s EMG window at 20 Hz (ADL recognition and
#: the controller's windows). Shorter trials give no training window.
MIN_TRIAL_FRAMES = 100

#: Every figure file the pipeline can write (stale ones from an earlier run are removed).
FIGURES = ("fig3a_adl.png", "fig3b_subtask.png", "fig4a_intent.png", "fig4b_integration.png",
           "fig5_capacity.png", "streaming.png", "difficulty_sweep.png", "closed_loop.png",
           "filmstrip.png")

#: What the quick run (without ``--full``) leaves out, as the report says it.
QUICK_LEAVES_OUT = {
    "difficulty_sweep": ("left out of the quick run: `shared-control demo --full` regenerates "
                         "the twin at each difficulty and fits two controllers per held-out "
                         "subject and level"),
    "fig4b_streaming": ("the streamed replay of this experiment is left out of the quick run "
                        "(`--full` runs it); the streaming stage below measures the streamed "
                        "controller"),
}

#: Every file a report folder gets.
REPORT_FILES = (*FIGURES, "metrics.json", "report.md", "report.html")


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
        ROCKET kernels of every sub-task classifier (every stage, the closed loop included).
    capacity_dims : tuple of int or None
        Dimensions of the capacity sweep (None: the experiment's default, 256 to 16,384).
    difficulty_sweep : bool
        With ``full``, run the difficulty sweep (synthetic twin only: it regenerates the twin
        at ``sweep_levels``; ``len(sweep_levels) x 2`` controller fits per held-out subject).
    sweep_levels : tuple of float
        Twin difficulties of the sweep.
    full : bool
        Also run what the quick report leaves out and names: the difficulty sweep and the
        streamed replay inside the integration experiment (Fig. 4b's streaming rows; the
        streaming stage measures the streamed controller in any case).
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
    difficulty_sweep: bool = True
    sweep_levels: tuple[float, ...] = (1.0, 1.25, 1.5, 2.0)
    full: bool = False


# ----------------------------------------------------------------------------- data checks
def check_protocol(dataset, source: str = "the dataset") -> None:
    """Check that ``dataset`` supports leave-one-trial-out within each subject.

    Raises
    ------
    DataFormatError
        Naming the subject and ADL that has fewer than two trial numbers.
    """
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


def _listing(groups: dict[Any, list[str]], what: str) -> str:
    parts = []
    for value, ids in groups.items():
        shown = ", ".join(ids[:2]) + (f" and {len(ids) - 2} more" if len(ids) > 2 else "")
        parts.append(f"{value}{' ' + what if what else ''} ({shown})")
    return "; ".join(parts)


def check_dataset(dataset, source: str = "the dataset", *,
                  min_frames: int = MIN_TRIAL_FRAMES) -> None:
    """Refuse data the models cannot be fitted on, naming the trial and the problem.

    Parameters
    ----------
    dataset : Dataset
        The recordings.
    source : str
        The file name, for the message.
    min_frames : int
        Shortest accepted trial, frames (default :data:`MIN_TRIAL_FRAMES`).

    Raises
    ------
    DataFormatError
        No trials; an accelerometer without exactly 3 axes; EMG channel counts or frame rates
        that differ between trials; a trial shorter than ``min_frames``.
    """
    trials = list(dataset.trials)
    if not trials:
        raise DataFormatError(f"{source}: no trials")
    for t in trials:
        if t.acc.shape[1] != 3:
            raise DataFormatError(
                f"{source}: trial {t.id}: acc has {t.acc.shape[1]} axes; the sub-task classifier "
                "needs a 3-axis accelerometer (x, y, z)")
    by_channels: dict[int, list[str]] = {}
    by_rate: dict[float, list[str]] = {}
    for t in trials:
        by_channels.setdefault(int(t.emg.shape[1]), []).append(t.id)
        by_rate.setdefault(float(t.frame_rate_hz), []).append(t.id)
    if len(by_channels) > 1:
        raise DataFormatError(f"{source}: trials have different EMG channel counts: "
                              + _listing(by_channels, "channels")
                              + "; one model needs one electrode layout")
    if len(by_rate) > 1:
        raise DataFormatError(f"{source}: trials have different frame rates: "
                              + _listing({f"{r:g} Hz": v for r, v in by_rate.items()}, "")
                              + "; resample them to one rate")
    short = [t for t in trials if t.n_frames < min_frames]
    if short:
        t = min(short, key=lambda t: t.n_frames)
        more = f" ({len(short)} trials are too short)" if len(short) > 1 else ""
        raise DataFormatError(
            f"{source}: trial {t.id} has {t.n_frames} frames ({t.duration_s:.1f} s); every trial "
            f"needs at least {min_frames} frames ({min_frames / t.frame_rate_hz:.1f} s at "
            f"{t.frame_rate_hz:g} Hz, one EMG window){more}")


def _constant(x: np.ndarray) -> bool:
    return bool(x.size) and bool(np.all(x == x[:1]))


def data_warnings(dataset, profile=None) -> list[dict[str, Any]]:
    """What the data cannot support, as ``[{"kind", "figures": [keys], "text"}, ...]``.

    ``kind`` is one of ``one_adl``, ``constant_acc``, ``constant_emg``, ``few_trials``,
    ``one_subject``; ``figures`` lists the report sections the warning applies to.

    Checks: a single ADL (ADL recognition has nothing to choose from), a constant accelerometer
    or EMG (no signal for the layer that reads it), fewer than 3 trials per subject and ADL
    (each leave-one-trial-out fold trains on one trial), a single subject (no spread over
    subjects for the error bars of Figs. 4a and 4b).
    """
    out: list[dict[str, Any]] = []
    trials = list(dataset.trials)
    if not trials:
        return out
    adls = list(dataset.adls)
    if len(adls) == 1:
        out.append({"kind": "one_adl", "figures": ["fig3a_adl", "fig4b_integration",
                                                   "closed_loop"],
                    "text": f"The data holds one ADL ({adls[0]}): ADL recognition has nothing "
                    "to choose from, so its accuracy (Fig. 3a) is 100% by construction and says "
                    "nothing about the EMG."})
    for name, attr, figs, layer in (
            ("accelerometer", "acc", ["fig3b_subtask", "fig4b_integration", "closed_loop"],
             "sub-task recognition (Fig. 3b) and the integrated layers"),
            ("EMG", "emg", ["fig3a_adl", "fig4b_integration", "closed_loop"],
             "ADL recognition (Fig. 3a), the last-repetition indicator and the integrated "
             "layers")):
        flat = [t.id for t in trials if _constant(getattr(t, attr))]
        if len(flat) == len(trials):
            out.append({"kind": f"constant_{attr}", "figures": figs,
                        "text": f"The {name} is constant in every trial (an "
                        f"{'EMG' if attr == 'acc' else 'accelerometer'}-only recording?): "
                        f"{layer} have no signal to work on; their accuracies measure the "
                        "class frequencies, not the method."})
        elif flat:
            out.append({"kind": f"constant_{attr}", "figures": figs,
                        "text": f"The {name} is constant in {len(flat)} of "
                        f"{len(trials)} trials ({', '.join(flat[:3])}"
                        f"{' ...' if len(flat) > 3 else ''}): {layer} get no signal there."})
    counts: dict[tuple[str, str], set[int]] = {}
    for t in trials:
        counts.setdefault((t.subject, t.adl), set()).add(t.trial)
    few = sorted(k for k, v in counts.items() if len(v) < 3)
    if few:
        n = min(len(counts[k]) for k in few)
        shown = ", ".join(f"{s}/{a}" for s, a in few[:3]) + (" ..." if len(few) > 3 else "")
        out.append({"kind": "few_trials", "figures": ["fig3a_adl", "fig3b_subtask",
                                                      "fig4a_intent", "fig4b_integration"],
                    "text": f"Too few trials: {len(few)} subject/ADL pairs have fewer than 3 "
                    f"({shown}; as few as {n}), so each leave-one-trial-out fold trains on "
                    f"{n - 1} trial{'s' if n - 1 != 1 else ''} and the accuracies and their "
                    "spread are rough (the paper used 5)."})
    if len(dataset.subjects) == 1:
        out.append({"kind": "one_subject", "figures": ["fig4a_intent", "fig4b_integration"],
                    "text": "One subject: the error bars of Figs. 4a and 4b (standard deviation "
                    "over subjects) are zero by construction."})
    return out


def chance_levels(dataset, profile) -> dict[str, float]:
    """Chance levels of the figures that have one, as fractions.

    ``fig3a_adl``: uniform guess over the dataset's ADLs; ``fig3b_subtask``: uniform guess over
    each ADL's sub-tasks present in the data, averaged over ADLs; ``fig5_capacity``: uniform
    guess over the profile's actuations.
    """
    out: dict[str, float] = {}
    adls = list(dataset.adls)
    if adls:
        out["fig3a_adl"] = 1.0 / len(adls)
        labels: dict[str, set[str]] = {}
        for t in dataset.trials:
            labels.setdefault(t.adl, set()).update(np.unique(t.subtask).tolist())
        out["fig3b_subtask"] = float(np.mean([1.0 / len(v) for v in labels.values()]))
    if profile is not None and profile.actuations:
        out["fig5_capacity"] = 1.0 / len(profile.actuations)
    return out


# ----------------------------------------------------------------------------------- stages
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
    # Chance of guessing the sub-task uniformly among the ADL's sub-tasks (Figs. 3b and 4b).
    uniform = ({} if profile is None else
               {adl: 1.0 / len(profile.subtasks(adl)) for adl in profile.adls})

    stages = [
        ("fig3a_adl", "Fig. 3a: ADL from EMG (HDC)",
         lambda: recognition.run_adl(dataset, dim=cfg.dim, n_jobs=cfg.n_jobs,
                                     random_state=cfg.seed),
         recognition.plot_adl),
        ("fig3b_subtask", "Fig. 3b: sub-task from accelerometer (ROCKET)",
         lambda: recognition.run_subtask(dataset, n_kernels=cfg.n_kernels, n_jobs=cfg.n_jobs,
                                         random_state=cfg.seed),
         lambda r, p: recognition.plot_subtask(r, p, chance=uniform or None)),
        ("fig4a_intent", "Fig. 4a: next sub-task, ideal input (DBN)",
         lambda: intent.run(dataset, n_jobs=cfg.n_jobs),
         intent.plot),
        ("fig4b_integration", "Fig. 4b: integrated layers, with error correction",
         lambda: _integration(dataset, profile, cfg),
         lambda r, p: integration.plot(
             r, p, chance=None if not uniform else {
                 **uniform, "mean": float(np.mean([uniform[a] for a in r["adls"]]))},
             chance_label="chance: uniform over the ADL's sub-tasks")),
        ("fig5_capacity", "Fig. 5: recall capacity (HDC program vectors)",
         lambda: capacity.run(profile, n_seeds=cfg.capacity_seeds, n_jobs=cfg.n_jobs,
                              **({"dims": cfg.capacity_dims} if cfg.capacity_dims else {})),
         capacity.plot),
        ("streaming", "What the user gets: streaming actuation",
         lambda: streaming.run(dataset, profile, dim=cfg.dim, n_kernels=cfg.n_kernels,
                               random_state=cfg.seed, n_jobs=cfg.n_jobs),
         streaming.plot_causes),
    ]
    if cfg.difficulty_sweep and cfg.data_seed is not None:
        sweep = ("difficulty_sweep", "What the user gets: accuracy vs twin difficulty")
        if cfg.full:
            stages.append((*sweep, lambda: streaming.run_sweep(
                dataset, profile, data_seed=cfg.data_seed, levels=cfg.sweep_levels,
                dim=cfg.dim, n_kernels=cfg.n_kernels, random_state=cfg.seed,
                n_jobs=cfg.n_jobs), streaming.plot_sweep))
        else:
            stages.append((*sweep, lambda: {"skipped": QUICK_LEAVES_OUT["difficulty_sweep"],
                                            "left_out": "left out of the quick run (--full)"},
                           streaming.plot_sweep))
    if cfg.closed_loop:
        def closed():
            # A held-out user when the twin has one (the settings were tuned on S1-S2).
            # The simulator is imported here, not at the top: without a working MuJoCo/GL the
            # report still runs and records the closed-loop stages as skipped.
            from shared_control.experiments import closed_loop

            held = [s for s in HELD_OUT_SUBJECTS if s in getattr(dataset, "subjects", ())][:1]
            return closed_loop.run(dataset, profile, dim=cfg.dim, random_state=cfg.seed,
                                   n_kernels=cfg.n_kernels, subjects=held or 1)

        def closed_plot(result, path):
            from shared_control.experiments import closed_loop

            closed_loop.plot(result, path)

        stages.append(("closed_loop", "Closed loop: MuJoCo Shadow hand", closed, closed_plot))
        film: dict[str, Any] = {}
        stages.append(("filmstrip", "Closed loop: one episode of the fitted controller",
                       lambda: _film(dataset, profile, cfg, film),
                       lambda result, path: _film_plot(film, path)))
    return stages


def _integration(dataset, profile, cfg: Config) -> dict:
    """Fig. 4b; its streamed replay only with ``cfg.full`` (the report says so otherwise)."""
    out = integration.run(dataset, profile, dim=cfg.dim, n_jobs=cfg.n_jobs,
                          n_kernels=cfg.n_kernels, random_state=cfg.seed,
                          stream_subject="first" if cfg.full else None)
    if not cfg.full:
        notes = out.get("notes")
        notes = [] if notes is None else [notes] if isinstance(notes, str) else list(notes)
        out["notes"] = [*notes, QUICK_LEAVES_OUT["fig4b_streaming"]]
    return out


#: The filmstrip: frames played, one tile every this many frames, tiles shown.
FILM_FRAMES, FILM_EVERY, FILM_TILES = 720, 40, 6


def _film(dataset, profile, cfg: Config, out: dict) -> dict:
    """Play the first :data:`FILM_FRAMES` frames of one held-out trial (the first subject's last
    trial of its first ADL) with a controller fitted on the subject's other trials, keeping a
    rendered frame every :data:`FILM_EVERY` frames for :func:`_film_plot`."""
    subject = sorted(dataset.subjects)[0]
    mine = dataset.select(subject=subject)
    adl = mine.adls[0]
    last = max(t.trial for t in mine.trials if t.adl == adl)
    trial = next(t for t in mine.trials if t.adl == adl and t.trial == last)
    train = mine.exclude(adl=adl, trials=last)
    ctl = SharedController(profile, dim=cfg.dim, n_kernels=cfg.n_kernels,
                           random_state=cfg.seed).fit(train)
    from shared_control.sim import FrameRecorder, simulate_trial  # see closed()

    rec = out["recording"] = FrameRecorder(every=FILM_EVERY,
                                           max_frames=FILM_FRAMES // FILM_EVERY)
    # wrapped: an empty FrameRecorder is falsy (len 0), which simulate_trial reads as "none"
    res = simulate_trial(ctl, trial, profile, on_frame=lambda *a: rec(*a),
                         max_frames=FILM_FRAMES)
    return {"trial": trial.id, "n_training_trials": len(train), "frames_played": res.n_frames,
            "every_frames": FILM_EVERY, "tiles": FILM_TILES,
            "actuation_agreement": res.actuation_agreement}


def _film_plot(film: dict, path: Path) -> None:
    # two columns at 0.85 of the rendered size: the side strips stay readable at page width
    from shared_control.sim import render_filmstrip  # see closed()

    render_filmstrip(path, film["recording"], n=FILM_TILES, columns=2, scale=0.85)


def _write(path: Path, data: bytes) -> None:
    """Write a file of the report atomically, never through a planted symbolic link."""
    atomic_write_bytes(path, data)


def _remove_stale(out_dir: Path, written: set[str]) -> None:
    for name in FIGURES:
        p = out_dir / name
        if name not in written and p.is_file() and not p.is_symlink():
            p.unlink()


def run_all(dataset, profile, out_dir: Path, cfg: Config, console=None, *,
            progress=None) -> dict:
    """Run every evaluation, write the figures, ``metrics.json`` and the report.

    Parameters
    ----------
    dataset : Dataset
        The recordings (checked with :func:`check_dataset` first).
    profile : Profile
        Their profile.
    out_dir : Path
        Report folder (created if needed; the caller decides whether it may be overwritten).
    cfg : Config
        Settings.
    console : rich.console.Console, optional
        Where the summary table goes (default standard output).
    progress : rich.console.Console, optional
        Where progress goes (default standard error).

    Returns
    -------
    dict
        The metrics that were written to ``metrics.json``.
    """
    console = console or make_console()
    progress = progress or progress_console()
    out_dir = Path(out_dir)
    check_dataset(dataset, cfg.source)
    out_dir.mkdir(parents=True, exist_ok=True)
    warnings = data_warnings(dataset, profile)
    metrics: dict[str, Any] = {
        "config": asdict(cfg),
        "dataset": {"n_trials": len(dataset), "subjects": list(dataset.subjects),
                    "adls": list(dataset.adls), "profile": profile.name},
        "environment": {"python": platform.python_version(), "machine": platform.machine()},
        "warnings": warnings,
        "chance": chance_levels(dataset, profile),
        "figures": [],
        "timings_s": {},
    }
    metrics["environment"]["shared_control"] = __version__
    for w in warnings:
        progress.print(f"warning: {w['text']}", markup=False, soft_wrap=True)
    stages = _stages(dataset, profile, cfg)
    t_all = time.perf_counter()
    failure: BaseException | None = None
    with StageProgress(progress, len(stages)) as bar, \
            tempfile.TemporaryDirectory(prefix="shared-control-figures-") as tmp:
        for key, label, run, plot in stages:
            t0 = time.perf_counter()
            try:
                with bar.stage(label):
                    _run_stage(key, run, plot, metrics, out_dir, Path(tmp))
            except Exception as exc:
                # keep what the earlier stages measured: the report says where it stopped
                metrics[key] = {"skipped": f"failed: {type(exc).__name__}: {exc}"}
                failure = exc
            metrics["timings_s"][key] = round(time.perf_counter() - t0, 2)
            if failure is not None:
                break
    metrics["timings_s"]["total"] = round(time.perf_counter() - t_all, 2)
    _remove_stale(out_dir, set(metrics["figures"]))
    _write(out_dir / "metrics.json", json.dumps(metrics, indent=2).encode("utf-8"))
    ran = [(k, label) for k, label, *_ in stages if k in metrics]
    sections = summary.sections(metrics, ran, out_dir)

    md, page = write_report(out_dir, "shared-control evaluation report", sections)
    if failure is not None:
        progress.print(f"wrote the partial report {page}", markup=False, soft_wrap=True)
        raise failure
    summary.print_table(metrics, console)
    console.print(f"wrote {md}, {page}, {out_dir / 'metrics.json'} "
                  f"(total {metrics['timings_s']['total']:.0f} s)")
    return metrics


def _run_stage(key: str, run, plot, metrics: dict, out_dir: Path, tmp: Path) -> None:
    try:
        result = _jsonable(run())
    except (ImportError, RuntimeError) as exc:
        # only the simulator's optional pieces (an OpenGL context for pictures) may be missing
        if key not in ("closed_loop", "filmstrip") or (
                isinstance(exc, RuntimeError) and "GL" not in str(exc)):
            raise
        result = {"skipped": f"{type(exc).__name__}: {exc}"}
    metrics[key] = result
    if "skipped" not in result:
        # drawn in a private folder, then moved in without following links
        png = tmp / f"{key}.png"
        plot(result, png)
        _write(out_dir / png.name, png.read_bytes())
        metrics["figures"].append(png.name)
