"""The ``shared-control`` command.

Sub-commands: ``demo`` (the main job on the synthetic twin), ``evaluate`` (the same evaluations on
a user's own recordings), ``generate`` (write the synthetic twin to disk), ``fit`` (fit and save a
controller), ``run --replay`` (stream a stored trial through a saved controller).

Exit codes: 0 success, 2 bad usage or bad input (one line naming the file and field), 1 internal
error (a bug: the traceback is printed with ``--debug``).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main"]

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2


class _UsageError(Exception):
    """A bad option value found after parsing (exit code 2)."""


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def _n_jobs(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v == 0 or v < -1:
        raise argparse.ArgumentTypeError("--n-jobs must be a positive integer or -1 (all cores)")
    return v


def _dims(text: str) -> tuple[int, ...]:
    try:
        dims = tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}") from None
    if not dims or min(dims) < 64:
        raise argparse.ArgumentTypeError("--capacity-dims needs integers >= 64")
    return dims


def _existing_file(text: str) -> Path:
    p = Path(text)
    if not p.is_file():
        raise argparse.ArgumentTypeError(f"no such file: {text}")
    return p


def _existing_dir(text: str) -> Path:
    p = Path(text)
    if not p.is_dir():
        raise argparse.ArgumentTypeError(f"no such directory: {text}")
    return p


def _add_model_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--dim", type=_positive_int, default=10_000,
                   help="hypervector dimension D in bits (default 10000, as in the paper)")
    p.add_argument("--n-kernels", type=_positive_int, default=10_000,
                   help="ROCKET kernels of the sub-task classifier (default 10000)")
    p.add_argument("--seed", type=int, default=0, help="random seed of every model")


def _add_eval_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("demo-out"),
                   help="output directory for report.md, report.html, metrics.json and PNGs")
    _add_model_options(p)
    p.add_argument("--n-jobs", type=_n_jobs, default=1,
                   help="parallel cross-validation folds through joblib (-1: all cores)")
    p.add_argument("--capacity-seeds", type=_positive_int, default=20,
                   help="seeds per dimension in the recall-capacity sweep (Fig. 5)")
    p.add_argument("--capacity-dims", type=_dims, default=None,
                   help="comma-separated dimensions of the capacity sweep "
                   "(default 256,512,1024,2048,4096,8192,10000,16384)")
    p.add_argument("--no-sim", action="store_true",
                   help="skip the closed-loop MuJoCo episode")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``shared-control`` command."""
    ap = argparse.ArgumentParser(
        prog="shared-control",
        description="Shared control of an assistive prosthetic hand (EMG + accelerometer -> "
        "intent -> HDC recall of reactive actuation).",
    )
    ap.add_argument("--debug", action="store_true", help="print tracebacks of internal errors")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("demo", help="generate the synthetic twin, fit every layer, evaluate, "
                       "and write a report beside the paper's figures")
    _add_eval_options(p)
    p.add_argument("--profile", type=_existing_file, default=None,
                   help="profile TOML (default: the bundled paper profile)")
    p.add_argument("--n-subjects", type=_positive_int, default=4, help="synthetic subjects")
    p.add_argument("--n-trials", type=_positive_int, default=5,
                   help="synthetic trials per subject and ADL (leave-one-trial-out needs >= 2)")
    p.add_argument("--data-seed", type=int, default=0, help="seed of the synthetic twin")

    p = sub.add_parser("evaluate", help="run every evaluation on your own recordings")
    _add_eval_options(p)
    p.add_argument("--data", type=_existing_file, required=True,
                   help="dataset file in the project's HDF5 format (see docs/data-format.md)")
    p.add_argument("--profile", type=_existing_file, default=None,
                   help="profile TOML (default: the profile embedded in the dataset file)")

    p = sub.add_parser("generate", help="write the synthetic twin to a dataset file")
    p.add_argument("--out", type=Path, required=True, help="output dataset file (.h5)")
    p.add_argument("--profile", type=_existing_file, default=None,
                   help="profile TOML (default: the bundled paper profile)")
    p.add_argument("--n-subjects", type=_positive_int, default=4, help="synthetic subjects")
    p.add_argument("--n-trials", type=_positive_int, default=5,
                   help="trials per subject and ADL")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic twin")
    p.add_argument("--raw", action="store_true",
                   help="also store 1 kHz raw signals for the first trial of each ADL")

    p = sub.add_parser("fit", help="fit a shared controller and save it to a directory")
    p.add_argument("--data", type=_existing_file, required=True, help="dataset file (.h5)")
    p.add_argument("--profile", type=_existing_file, default=None,
                   help="profile TOML (default: the profile embedded in the dataset file)")
    p.add_argument("--out", type=Path, required=True, help="output model directory")
    p.add_argument("--subject", default=None,
                   help="fit on this subject only (controllers are fitted per user)")
    _add_model_options(p)

    p = sub.add_parser("run", help="stream a stored trial through a saved controller")
    p.add_argument("--model", type=_existing_dir, required=True, help="saved controller directory")
    p.add_argument("--replay", type=_existing_file, required=True, help="dataset file (.h5)")
    p.add_argument("--trial", type=int, default=0,
                   help="index of the trial in the file to replay (default 0)")
    p.add_argument("--realtime", action="store_true",
                   help="pace frames at the recording's frame rate instead of as fast as possible")
    p.add_argument("--every", type=_positive_int, default=1,
                   help="print every N-th decision (a progress bar is shown when N > 1)")
    return ap


def _load_profile(path: Path | None):
    from shared_control.data import Profile, default_profile

    return default_profile() if path is None else Profile.load(path)


def _cmd_demo(args: argparse.Namespace) -> int:
    from shared_control.data import synthetic
    from shared_control.experiments import pipeline

    profile = _load_profile(args.profile)
    if args.n_trials < 2:
        raise _UsageError("--n-trials must be at least 2 for leave-one-trial-out")
    console = pipeline.make_console()
    with console.status("generating the synthetic twin"):
        dataset = synthetic.generate(profile, n_subjects=args.n_subjects,
                                     n_trials=args.n_trials, seed=args.data_seed)
    console.print(f"synthetic twin: {len(dataset)} trials, {len(dataset.subjects)} subjects, "
                  f"{len(profile.adls)} ADLs, {profile.n_subtasks} sub-tasks")
    cfg = pipeline.Config(dim=args.dim, n_jobs=args.n_jobs, seed=args.seed,
                          capacity_seeds=args.capacity_seeds, closed_loop=not args.no_sim,
                          source="synthetic twin", data_seed=args.data_seed,
                          n_kernels=args.n_kernels, capacity_dims=args.capacity_dims)
    pipeline.run_all(dataset, profile, args.out, cfg, console=console)
    return EXIT_OK


def _dataset_and_profile(args: argparse.Namespace):
    """The dataset of ``--data`` and the profile of ``--profile`` (or the file's own), checked
    against each other."""
    from shared_control.data import Dataset

    dataset = Dataset.load(args.data)
    profile = _load_profile(args.profile) if args.profile else dataset.profile
    if profile is None:
        raise _UsageError(f"{args.data}: no profile embedded; pass --profile")
    for t in dataset.trials:
        t.validate_against(profile)
    return dataset, profile


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from shared_control.experiments import pipeline

    dataset, profile = _dataset_and_profile(args)
    pipeline.check_protocol(dataset, str(args.data))
    cfg = pipeline.Config(dim=args.dim, n_jobs=args.n_jobs, seed=args.seed,
                          capacity_seeds=args.capacity_seeds, closed_loop=not args.no_sim,
                          source=str(args.data), n_kernels=args.n_kernels,
                          capacity_dims=args.capacity_dims)
    pipeline.run_all(dataset, profile, args.out, cfg, console=pipeline.make_console())
    return EXIT_OK


def _cmd_generate(args: argparse.Namespace) -> int:
    from shared_control.data import synthetic

    profile = _load_profile(args.profile)
    kw = {}
    if args.raw:
        kw = {"raw": True, "raw_subset": [(f"S{s + 1}", adl, 0)
                                          for s in range(args.n_subjects) for adl in profile.adls]}
    ds = synthetic.generate(profile, n_subjects=args.n_subjects, n_trials=args.n_trials,
                            seed=args.seed, **kw)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    ds.save(args.out)
    print(f"wrote {args.out}: {len(ds)} trials")
    return EXIT_OK


def _cmd_fit(args: argparse.Namespace) -> int:
    from shared_control.control import SharedController

    dataset, profile = _dataset_and_profile(args)
    if args.subject is not None:
        if args.subject not in dataset.subjects:
            raise _UsageError(f"--subject {args.subject!r} not in {args.data} "
                              f"(subjects: {', '.join(dataset.subjects)})")
        dataset = dataset.select(subject=args.subject)
    ctl = SharedController(profile, dim=args.dim, n_kernels=args.n_kernels,
                           random_state=args.seed).fit(dataset)
    ctl.save(args.out)
    print(f"fitted on {len(dataset)} trials; saved to {args.out}")
    return EXIT_OK


def _cmd_run(args: argparse.Namespace) -> int:
    from collections import Counter

    from tqdm import tqdm

    from shared_control.control import SharedController, replay
    from shared_control.data import Dataset

    ctl = SharedController.load(args.model)
    dataset = Dataset.load(args.replay)
    if not 0 <= args.trial < len(dataset):
        raise _UsageError(f"--trial {args.trial} out of range: {args.replay} has "
                          f"{len(dataset)} trials")
    trial = dataset.trials[args.trial]
    print(f"replaying {trial.subject}/{trial.adl}/{trial.trial}: {trial.n_frames} frames "
          f"at {trial.frame_rate_hz:g} Hz")
    reasons: Counter[str] = Counter()
    n_safe = 0
    stream = replay(ctl, trial, realtime=args.realtime)
    bar = tqdm(total=trial.n_frames, unit="frame", disable=args.every == 1, file=sys.stderr)
    for i, d in enumerate(stream):
        bar.update(1)
        if d.safe:
            n_safe += 1
            reasons[d.reason] += 1
        if i % args.every == 0:
            line = (f"{i:6d} adl={d.adl} last={d.last_subtask} next={d.subtask} "
                    f"act={d.actuation} conf={d.confidence:.2f}")
            if d.safe:
                line += f" SAFE({d.reason})"
            tqdm.write(line) if args.every > 1 else print(line)
    bar.close()
    print(f"{trial.n_frames} frames, {n_safe} fail-safe decisions"
          + (f" ({dict(reasons)})" if reasons else ""))
    return EXIT_OK


_COMMANDS = {"demo": _cmd_demo, "evaluate": _cmd_evaluate, "generate": _cmd_generate,
             "fit": _cmd_fit, "run": _cmd_run}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    from shared_control.errors import SharedControlError

    os.environ.setdefault("MPLBACKEND", "Agg")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except (SharedControlError, _UsageError) as exc:
        # one line: a profile with several problems lists them separated by "; "
        first, *rest = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()] or [""]
        msg = first + (" " + "; ".join(rest) if rest else "")
        print(f"shared-control {args.command}: error: {msg}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: say so, keep the traceback behind --debug
        if args.debug:
            traceback.print_exc()
        print(f"shared-control {args.command}: internal error: {type(exc).__name__}: {exc}"
              " (rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
