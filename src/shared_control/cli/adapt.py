"""``shared-control adapt``: recalibrate a saved controller on a few trials of a new session."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from shared_control.cli._common import (
    UsageError,
    add_force,
    check_against_model,
    check_output_dir,
    command_parser,
    data_warnings,
    existing_dir,
    existing_file,
    model_electrodes,
    save_controller,
    sha256_of,
)

__all__ = ["add_parser", "cmd_adapt"]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``adapt`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "adapt",
                       "recalibrate a saved controller on a few trials of a new session",
                       "shared-control adapt --model model --data today.h5 --out model-today",
                       common)
    p.add_argument("--model", type=existing_dir, required=True, help="saved controller folder")
    p.add_argument("--data", type=existing_file, required=True,
                   help="dataset file of the new session (.h5)")
    p.add_argument("--out", type=Path, required=True, help="output model folder")
    add_force(p, "saved model")
    p.add_argument("--weight", type=float, default=0.5,
                   help="weight of the new session in the EMG prototypes, > 0 and <= 1")
    return p


def cmd_adapt(args: argparse.Namespace) -> int:
    """``shared-control adapt``: recalibrate a saved controller on a new session's trials.
    Returns the exit code."""
    from shared_control import state
    from shared_control.control import SharedController
    from shared_control.experiments import pipeline

    if not (0 < args.weight <= 1):
        raise UsageError(f"--weight must be > 0 and <= 1, got {args.weight:g}")
    check_output_dir(args.out, force=args.force, what="model folder", model=True)
    from shared_control.data import Dataset

    ctl = SharedController.load(args.model)
    dataset = model_electrodes(ctl, Dataset.load(args.data), args.data, args.model)
    pipeline.check_dataset(dataset, str(args.data))
    for t in dataset.trials:
        check_against_model(ctl, t, args.data, args.model)
    data_warnings(dataset, ("constant_emg",))
    with pipeline.activity(pipeline.progress_console(), f"adapting on {len(dataset)} trials"):
        ctl.adapt(dataset, weight=args.weight)
    prov = dict(state.read_provenance(args.model))
    record = {"created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "data_file": str(Path(args.data).resolve()),
              "data_sha256": sha256_of(Path(args.data)),
              "trials": [t.id for t in dataset.trials], "weight": args.weight}
    prov["adaptations"] = [*prov.get("adaptations", []), record]
    save_controller(ctl, args.out, args.force, prov)
    print(f"adapted {args.model} on {len(dataset)} trials of {args.data}; saved to {args.out}")
    return 0
