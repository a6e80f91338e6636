"""``shared-control evaluate``: run every evaluation on a user's own recordings."""

from __future__ import annotations

import argparse

from shared_control.cli._common import (
    EXIT_OK,
    add_eval_options,
    check_output_dir,
    command_parser,
    dataset_and_profile,
    existing_file,
)

__all__ = ["add_parser", "cmd_evaluate"]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``evaluate`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "evaluate", "run every evaluation on your own recordings",
                       "shared-control evaluate --data my.h5 --profile my.toml --out my-report",
                       common)
    add_eval_options(p, None)
    p.add_argument("--data", type=existing_file, required=True,
                   help="dataset file in the project's HDF5 format (see docs/data-format.md)")
    p.add_argument("--profile", type=existing_file, default=None,
                   help="profile TOML (default: the profile embedded in the dataset file)")
    return p


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``shared-control evaluate``: the whole evaluation on a dataset file.
    Returns the exit code."""
    from shared_control.experiments import pipeline

    check_output_dir(args.out, force=args.force, what="report folder")
    dataset, profile = dataset_and_profile(args.data, args.profile)
    pipeline.check_protocol(dataset, str(args.data))
    pipeline.check_dataset(dataset, str(args.data))
    cfg = pipeline.Config(dim=args.dim, n_jobs=args.n_jobs, seed=args.seed,
                          capacity_seeds=args.capacity_seeds, closed_loop=not args.no_sim,
                          source=str(args.data), n_kernels=args.n_kernels,
                          capacity_dims=args.capacity_dims, full=args.full)
    pipeline.run_all(dataset, profile, args.out, cfg, console=pipeline.make_console())
    return EXIT_OK
