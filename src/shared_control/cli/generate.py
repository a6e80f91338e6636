"""``shared-control generate``: write the synthetic twin to a dataset file."""

from __future__ import annotations

import argparse
from pathlib import Path

from shared_control.cli._common import (
    EXIT_OK,
    add_force,
    add_synthetic_options,
    check_adls,
    check_output_file,
    command_parser,
    int_in,
    load_profile,
)

__all__ = ["add_parser", "cmd_generate"]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``generate`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "generate", "write the synthetic twin to a dataset file",
                       "shared-control generate --out twin.h5 --n-subjects 1 --n-trials 3",
                       common)
    p.add_argument("--out", type=Path, required=True, help="output dataset file (.h5)")
    add_force(p, "dataset file")
    add_synthetic_options(p, "--seed")
    p.add_argument("--n-channels", type=int_in("n_channels"), default=59,
                   help="EMG channels, 1 to 64")
    p.add_argument("--raw", action="store_true",
                   help="also store 1 kHz raw signals for the first trial of each ADL")
    return p


def cmd_generate(args: argparse.Namespace) -> int:
    """``shared-control generate``: generate the synthetic twin and save it.
    Returns the exit code."""
    from shared_control.data import synthetic
    from shared_control.experiments import pipeline

    check_output_file(args.out, force=args.force, what="dataset file")
    profile = load_profile(args.profile)
    check_adls(args, profile)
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
