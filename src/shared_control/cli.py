"""The ``shared-control`` command.

Sub-commands: ``demo`` (the main job on the synthetic twin), ``evaluate`` (the same evaluations on
a user's own recordings), ``generate`` (write the synthetic twin to disk), ``fit`` (fit and save a
controller), ``adapt`` (recalibrate a saved controller on a new session), ``run --replay``
(stream a stored trial through a saved controller), ``sim`` (play a trial in the simulated hand
and record a video), ``info`` (what a dataset file or a saved controller holds).

Exit codes: 0 success, 2 bad usage, bad input or an environment problem such as a full disk
(one line naming the file, field or option), 1 internal error (a bug: the traceback is printed
with ``--debug``, which is accepted anywhere on the line). Every output path is checked before
the work starts, and an existing output is replaced only with ``--force``.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from shared_control import _cli_run as run_cmd
from shared_control._cli_run import UsageError, check_output_dir, check_output_file

__all__ = ["LIMITS", "build_parser", "main"]

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2

#: Documented ranges of the numeric options (inclusive).
LIMITS: dict[str, tuple[int, int]] = {
    "dim": (64, 100_000),  # hypervector bits; the paper uses 10,000
    "n_kernels": (84, 20_000),  # MiniRocket's minimum is 84; the paper uses 10,000
    "seed": (0, 2**32 - 1),
    "n_subjects": (1, 1000),
    "n_trials": (1, 1000),
    "n_channels": (1, 64),
    "capacity_seeds": (1, 1000),
    "n_jobs": (1, 256),
    "every": (1, 1_000_000),
    "trial": (0, 10**9),
}


def _int_in(name: str):
    lo, hi = LIMITS[name]

    def parse(text: str) -> int:
        try:
            v = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected an integer from {lo:,} to {hi:,}, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be from {lo:,} to {hi:,}, got {v:,}")
        return v

    parse.__name__ = name
    return parse


def _n_jobs(text: str) -> int:
    hi = LIMITS["n_jobs"][1]
    try:
        v = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v != -1 and not 1 <= v <= hi:
        raise argparse.ArgumentTypeError(f"must be -1 (all cores) or from 1 to {hi}, got {v}")
    return v


def _dims(text: str) -> tuple[int, ...]:
    lo, hi = LIMITS["dim"]
    try:
        dims = tuple(int(t, 10) for t in text.split(",") if t.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}") from None
    if not dims or min(dims) < lo or max(dims) > hi or len(dims) > 20:
        raise argparse.ArgumentTypeError(
            f"expected 1 to 20 comma-separated dimensions from {lo} to {hi:,}, got {text!r}")
    return dims


def _names(text: str) -> tuple[str, ...]:
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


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


def _existing(text: str) -> Path:
    p = Path(text)
    if not p.exists():
        raise argparse.ArgumentTypeError(f"no such file or directory: {text}")
    return p


class _Help(argparse.RawDescriptionHelpFormatter):
    """Help with the default of every option that has one, and epilogs kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if ("%(default)" in text or action.required or action.default is None
                or action.default is False or action.default is argparse.SUPPRESS):
            return text
        return text + " (default: %(default)s)"


def _parser(sub, name: str, help: str, example: str, common) -> argparse.ArgumentParser:
    return sub.add_parser(name, help=help, description=help[0].upper() + help[1:] + ".",
                          epilog="example:\n  " + example, formatter_class=_Help,
                          parents=[common])


def _add_model_options(p: argparse.ArgumentParser) -> None:
    lo, hi = LIMITS["dim"]
    p.add_argument("--dim", type=_int_in("dim"), default=10_000,
                   help=f"hypervector dimension D in bits, {lo} to {hi:,} (the paper's by "
                   "default)")
    lo, hi = LIMITS["n_kernels"]
    p.add_argument("--n-kernels", type=_int_in("n_kernels"), default=10_000,
                   help=f"ROCKET kernels of every sub-task classifier, {lo} to {hi:,}")
    p.add_argument("--seed", type=_int_in("seed"), default=0,
                   help="random seed of every model, 0 to 2**32-1")


def _add_force(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--force", action="store_true",
                   help=f"replace an existing {what} (refused otherwise)")


def _add_eval_options(p: argparse.ArgumentParser, out_default: str | None) -> None:
    p.add_argument("--out", type=Path, default=None if out_default is None else Path(out_default),
                   required=out_default is None,
                   help="report folder for report.md, report.html, metrics.json and the PNGs")
    _add_force(p, "non-empty report folder")
    _add_model_options(p)
    p.add_argument("--n-jobs", type=_n_jobs, default=1,
                   help="parallel cross-validation folds through joblib (-1: all cores)")
    p.add_argument("--capacity-seeds", type=_int_in("capacity_seeds"), default=20,
                   help="seeds per dimension in the recall-capacity sweep (Fig. 5)")
    p.add_argument("--capacity-dims", type=_dims, default=None,
                   help="comma-separated dimensions of the capacity sweep "
                   "(default: 256,512,1024,2048,4096,8192,10000,16384)")
    p.add_argument("--no-sim", action="store_true",
                   help="skip the closed-loop MuJoCo episode")


def _add_synthetic_options(p: argparse.ArgumentParser, seed_flag: str) -> None:
    p.add_argument("--profile", type=_existing_file, default=None,
                   help="profile TOML (default: the bundled paper profile)")
    p.add_argument("--n-subjects", type=_int_in("n_subjects"), default=4,
                   help="synthetic subjects, 1 to 1000")
    p.add_argument("--n-trials", type=_int_in("n_trials"), default=5,
                   help="synthetic trials per subject and ADL, 1 to 1000 (leave-one-trial-out "
                   "needs >= 2)")
    p.add_argument("--adls", type=_names, default=None,
                   help="comma-separated ADLs of the profile to generate (default: all)")
    p.add_argument(seed_flag, type=_int_in("seed"), default=0,
                   help="seed of the synthetic twin, 0 to 2**32-1")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``shared-control`` command."""
    from shared_control import __version__

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="print the traceback of an internal error")
    ap = argparse.ArgumentParser(
        prog="shared-control", formatter_class=_Help, parents=[common],
        description="Shared control of an assistive prosthetic hand (EMG + accelerometer -> "
        "intent -> HDC recall of reactive actuation).",
        epilog="example:\n  shared-control demo --out demo-out\n\nexit codes: 0 success, 2 bad "
        "usage, input or environment (one line naming it), 1 internal error")
    ap.add_argument("--version", action="version", version=f"shared-control {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = _parser(sub, "demo", "generate the synthetic twin, fit every layer, evaluate, and "
                "write a report beside the paper's figures",
                "shared-control demo --out demo-out --n-jobs 2", common)
    _add_eval_options(p, "demo-out")
    _add_synthetic_options(p, "--data-seed")
    p.add_argument("--no-sweep", action="store_true",
                   help="skip the difficulty sweep (the twin regenerated at difficulties 1, "
                   "1.25, 1.5 and 2; 8 controller fits per held-out subject)")

    p = _parser(sub, "evaluate", "run every evaluation on your own recordings",
                "shared-control evaluate --data my.h5 --profile my.toml --out my-report", common)
    _add_eval_options(p, None)
    p.add_argument("--data", type=_existing_file, required=True,
                   help="dataset file in the project's HDF5 format (see docs/data-format.md)")
    p.add_argument("--profile", type=_existing_file, default=None,
                   help="profile TOML (default: the profile embedded in the dataset file)")

    p = _parser(sub, "generate", "write the synthetic twin to a dataset file",
                "shared-control generate --out twin.h5 --n-subjects 1 --n-trials 3", common)
    p.add_argument("--out", type=Path, required=True, help="output dataset file (.h5)")
    _add_force(p, "dataset file")
    _add_synthetic_options(p, "--seed")
    p.add_argument("--n-channels", type=_int_in("n_channels"), default=59,
                   help="EMG channels, 1 to 64")
    p.add_argument("--raw", action="store_true",
                   help="also store 1 kHz raw signals for the first trial of each ADL")

    p = _parser(sub, "fit", "fit a shared controller and save it to a folder",
                "shared-control fit --data twin.h5 --subject S1 --trials 0,1 --out model", common)
    p.add_argument("--data", type=_existing_file, required=True, help="dataset file (.h5)")
    p.add_argument("--profile", type=_existing_file, default=None,
                   help="profile TOML (default: the profile embedded in the dataset file)")
    p.add_argument("--out", type=Path, required=True, help="output model folder")
    _add_force(p, "saved model")
    p.add_argument("--subject", default=None,
                   help="fit on this subject only (controllers are fitted per user; default: "
                   "every subject in the file)")
    p.add_argument("--trials", type=_names, default=None,
                   help="comma-separated trial numbers to fit on (default: all), so that "
                   "others stay unseen for run and sim")
    _add_model_options(p)

    p = _parser(sub, "adapt", "recalibrate a saved controller on a few trials of a new session",
                "shared-control adapt --model model --data today.h5 --out model-today", common)
    p.add_argument("--model", type=_existing_dir, required=True, help="saved controller folder")
    p.add_argument("--data", type=_existing_file, required=True,
                   help="dataset file of the new session (.h5)")
    p.add_argument("--out", type=Path, required=True, help="output model folder")
    _add_force(p, "saved model")
    p.add_argument("--weight", type=float, default=0.5,
                   help="weight of the new session in the EMG prototypes, > 0 and <= 1")

    p = _parser(sub, "run", "stream a stored trial through a saved controller",
                "shared-control run --model model --replay twin.h5 --trial 2 --every 20", common)
    p.add_argument("--model", type=_existing_dir, required=True, help="saved controller folder")
    p.add_argument("--replay", type=_existing_file, required=True, help="dataset file (.h5)")
    p.add_argument("--trial", type=_int_in("trial"), default=0,
                   help="index of the trial in the file (see shared-control info FILE)")
    p.add_argument("--realtime", action="store_true",
                   help="pace frames at the recording's frame rate instead of as fast as possible")
    p.add_argument("--every", type=_int_in("every"), default=1,
                   help="print every N-th decision (a progress bar is shown when N > 1)")

    p = _parser(sub, "sim", "play a stored trial through a saved controller in the simulated "
                "Shadow hand and record a video",
                "shared-control sim --model model --replay twin.h5 --trial 2 --video hand.mp4",
                common)
    p.add_argument("--model", type=_existing_dir, required=True, help="saved controller folder")
    p.add_argument("--replay", type=_existing_file, required=True, help="dataset file (.h5)")
    p.add_argument("--trial", type=_int_in("trial"), default=0,
                   help="index of the trial in the file (see shared-control info FILE)")
    p.add_argument("--video", type=Path, required=True, help="output video (.mp4 or .gif)")
    _add_force(p, "video file")
    p.add_argument("--max-frames", type=_int_in("every"), default=None,
                   help="play only the first N frames of the trial (default: all)")

    p = _parser(sub, "info", "list what a dataset file or a saved controller holds",
                "shared-control info twin.h5", common)
    p.add_argument("path", type=_existing, metavar="FILE_OR_MODEL_DIR",
                   help="a dataset file (.h5) or a saved controller folder")
    return ap


def _load_profile(path: Path | None):
    from shared_control.data import Profile, default_profile

    return default_profile() if path is None else Profile.load(path)


def _check_adls(args: argparse.Namespace, profile) -> None:
    unknown = [a for a in args.adls or () if a not in profile.adls]
    if unknown:
        raise UsageError(f"--adls: {unknown[0]!r} is not an ADL of profile {profile.name!r} "
                         f"(ADLs: {', '.join(profile.adls)})")


def _cmd_demo(args: argparse.Namespace) -> int:
    from shared_control.data import synthetic
    from shared_control.experiments import pipeline

    profile = _load_profile(args.profile)
    _check_adls(args, profile)
    if args.n_trials < 2:
        raise UsageError("--n-trials must be at least 2 for leave-one-trial-out")
    check_output_dir(args.out, force=args.force, what="report folder")
    cfg = pipeline.Config(dim=args.dim, n_jobs=args.n_jobs, seed=args.seed,
                          capacity_seeds=args.capacity_seeds, closed_loop=not args.no_sim,
                          source="synthetic twin", data_seed=args.data_seed,
                          n_kernels=args.n_kernels, capacity_dims=args.capacity_dims,
                          difficulty_sweep=not args.no_sweep)
    progress = pipeline.progress_console()
    with pipeline.activity(progress, "generating the synthetic twin"):
        dataset = synthetic.generate(profile, n_subjects=args.n_subjects,
                                     n_trials=args.n_trials, seed=args.data_seed,
                                     adls=args.adls)
    progress.print(f"synthetic twin: {len(dataset)} trials, {len(dataset.subjects)} subjects, "
                   f"{len(dataset.adls)} ADLs, {profile.n_subtasks} sub-tasks", markup=False)
    pipeline.run_all(dataset, profile, args.out, cfg, console=pipeline.make_console(),
                     progress=progress)
    return EXIT_OK


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from shared_control.experiments import pipeline

    check_output_dir(args.out, force=args.force, what="report folder")
    dataset, profile = run_cmd.dataset_and_profile(args.data, args.profile)
    pipeline.check_protocol(dataset, str(args.data))
    pipeline.check_dataset(dataset, str(args.data))
    cfg = pipeline.Config(dim=args.dim, n_jobs=args.n_jobs, seed=args.seed,
                          capacity_seeds=args.capacity_seeds, closed_loop=not args.no_sim,
                          source=str(args.data), n_kernels=args.n_kernels,
                          capacity_dims=args.capacity_dims)
    pipeline.run_all(dataset, profile, args.out, cfg, console=pipeline.make_console())
    return EXIT_OK


def _cmd_generate(args: argparse.Namespace) -> int:
    from shared_control.data import synthetic
    from shared_control.experiments import pipeline

    check_output_file(args.out, force=args.force, what="dataset file")
    profile = _load_profile(args.profile)
    _check_adls(args, profile)
    kw = {}
    if args.raw:
        kw = {"raw": True, "raw_subset": [(f"S{s + 1}", adl, 0)
                                          for s in range(args.n_subjects)
                                          for adl in (args.adls or profile.adls)]}
    with pipeline.activity(pipeline.progress_console(), "generating the synthetic twin"):
        ds = synthetic.generate(profile, n_subjects=args.n_subjects, n_trials=args.n_trials,
                                seed=args.seed, n_channels=args.n_channels, adls=args.adls,
                                **kw)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    ds.save(args.out)
    print(f"wrote {args.out}: {len(ds)} trials")
    return EXIT_OK


_COMMANDS = {"demo": _cmd_demo, "evaluate": _cmd_evaluate, "generate": _cmd_generate,
             "fit": run_cmd.cmd_fit, "adapt": run_cmd.cmd_adapt, "run": run_cmd.cmd_run,
             "sim": run_cmd.cmd_sim, "info": run_cmd.cmd_info}

#: OSError numbers that come from the environment (disk, permissions, limits), not from a bug.
_ENVIRONMENT_ERRNOS = frozenset(getattr(errno, n) for n in (
    "ENOSPC", "EDQUOT", "EROFS", "EACCES", "EPERM", "EIO", "EMFILE", "ENFILE", "ENAMETOOLONG",
    "ENOTDIR", "EISDIR", "EEXIST", "ENOENT", "EXDEV", "EFBIG", "ELOOP", "EBUSY", "ETXTBSY",
) if hasattr(errno, n))


def _one_line(exc: BaseException) -> str:
    # one line: a profile with several problems lists them separated by "; "
    first, *rest = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()] or [""]
    return first + (" " + "; ".join(rest) if rest else "")


def _os_message(exc: OSError) -> str:
    where = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f)
    what = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        what = "no space left on device (free some space or choose another output)"
    return f"{where}: {what}" if where else what


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    from shared_control.errors import SharedControlError

    os.environ.setdefault("MPLBACKEND", "Agg")
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    name = f"shared-control {args.command}"
    try:
        return _COMMANDS[args.command](args)
    except (SharedControlError, UsageError) as exc:
        print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:
        print(f"{name}: error: out of memory; try a smaller --dim, --n-kernels or --n-jobs",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if isinstance(exc, OSError) and exc.errno in _ENVIRONMENT_ERRNOS:
            # the disk, the permissions or a limit of the machine, not a bug
            if debug:
                traceback.print_exc()
            print(f"{name}: error: {_os_message(exc)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        # a bug: say so, keep the traceback behind --debug
        if debug:
            traceback.print_exc()
        print(f"{name}: internal error: {type(exc).__name__}: {exc}"
              " (rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
