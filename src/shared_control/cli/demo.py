"""``shared-control demo``: generate the synthetic twin, fit every layer, evaluate, and write a
report beside the paper's figures."""

from __future__ import annotations

import argparse

from shared_control.cli._common import (
    EXIT_OK,
    UsageError,
    add_eval_options,
    add_synthetic_options,
    check_adls,
    check_output_dir,
    command_parser,
    load_profile,
)

__all__ = ["add_parser", "cmd_demo"]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``demo`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "demo", "generate the synthetic twin, fit every layer, evaluate, "
                       "and write a report beside the paper's figures",
                       "shared-control demo --out demo-out --n-jobs 2", common)
    add_eval_options(p, "demo-out")
    add_synthetic_options(p, "--data-seed")
    p.add_argument("--no-sweep", action="store_true",
                   help="with --full, skip the difficulty sweep (the twin regenerated at "
                   "difficulties 1, 1.25, 1.5 and 2; 8 controller fits per held-out subject)")
    return p


def cmd_demo(args: argparse.Namespace) -> int:
    """``shared-control demo``: the whole evaluation on a freshly generated synthetic twin.
    Returns the exit code."""
    from shared_control.data import synthetic
    from shared_control.experiments import pipeline

    profile = load_profile(args.profile)
    check_adls(args, profile)
    if args.n_trials < 2:
        raise UsageError("--n-trials must be at least 2 for leave-one-trial-out")
    check_output_dir(args.out, force=args.force, what="report folder")
    cfg = pipeline.Config(dim=args.dim, n_jobs=args.n_jobs, seed=args.seed,
                          capacity_seeds=args.capacity_seeds, closed_loop=not args.no_sim,
                          source="synthetic twin", data_seed=args.data_seed,
                          n_kernels=args.n_kernels, capacity_dims=args.capacity_dims,
                          difficulty_sweep=not args.no_sweep, full=args.full)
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
