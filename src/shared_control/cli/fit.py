"""``shared-control fit``: fit a shared controller and save it to a folder."""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from shared_control import __version__
from shared_control.cli._common import (
    UsageError,
    add_force,
    add_model_options,
    check_output_dir,
    command_parser,
    data_warnings,
    dataset_and_profile,
    existing_file,
    parse_names,
    save_controller,
    sha256_of,
)

if TYPE_CHECKING:
    from shared_control.data import Dataset, Profile

__all__ = ["add_parser", "cmd_fit", "provenance_for"]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``fit`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "fit", "fit a shared controller and save it to a folder",
                       "shared-control fit --data twin.h5 --subject S1 --trials 0,1 --out model",
                       common)
    p.add_argument("--data", type=existing_file, required=True, help="dataset file (.h5)")
    p.add_argument("--profile", type=existing_file, default=None,
                   help="profile TOML (default: the profile embedded in the dataset file)")
    p.add_argument("--out", type=Path, required=True, help="output model folder")
    add_force(p, "saved model")
    p.add_argument("--subject", default=None,
                   help="fit on this subject only (controllers are fitted per user; default: "
                   "every subject in the file)")
    p.add_argument("--trials", type=parse_names, default=None,
                   help="comma-separated trial numbers to fit on (default: all), so that "
                   "others stay unseen for run and sim")
    add_model_options(p)
    return p


def _profile_sha256(profile: Profile) -> str:
    text = json.dumps(profile.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def provenance_for(command: str, data: Path, dataset: Dataset, profile: Profile,
                   params: dict[str, Any]) -> dict[str, Any]:
    """What a saved controller records about its making (shown by ``shared-control info``).

    Parameters
    ----------
    command : str
        The sub-command that made it.
    data : Path
        The dataset file it was fitted on.
    dataset : Dataset
        The trials it was fitted on.
    profile : Profile
        Its profile.
    params : dict
        The parameters of the fit.

    Returns
    -------
    dict
        The provenance record: package and Python versions, time, file and profile digests,
        subjects, trials and parameters.
    """
    return {
        "package_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "command": command,
        "data_file": str(Path(data).resolve()),
        "data_sha256": sha256_of(Path(data)),
        "profile": profile.name,
        "profile_sha256": _profile_sha256(profile),
        "subjects": list(dataset.subjects),
        "trials": [t.id for t in dataset.trials],
        "parameters": params,
        "python": platform.python_version(),
    }


def _select(dataset, args: argparse.Namespace):
    if args.subject is not None:
        if args.subject not in dataset.subjects:
            raise UsageError(f"--subject {args.subject!r} not in {args.data} "
                             f"(subjects: {', '.join(dataset.subjects)})")
        dataset = dataset.select(subject=args.subject)
    if args.trials is not None:
        try:
            numbers = {int(t, 10) for t in args.trials}
        except ValueError:
            raise UsageError(f"--trials expects trial numbers, got {','.join(args.trials)}"
                             ) from None
        present = {t.trial for t in dataset.trials}
        missing = sorted(numbers - present)
        if missing:
            raise UsageError(f"--trials: no trial number {missing[0]} in {args.data} (trial "
                             f"numbers: {', '.join(map(str, sorted(present)))})")
        dataset = dataset.select(trials=numbers)
        args.trials = sorted(numbers)
    return dataset


def cmd_fit(args: argparse.Namespace) -> int:
    """``shared-control fit``: fit a controller on a dataset file and save it.
    Returns the exit code."""
    from shared_control.control import SharedController
    from shared_control.experiments import pipeline

    check_output_dir(args.out, force=args.force, what="model folder", model=True)
    dataset, profile = dataset_and_profile(args.data, args.profile)
    dataset = _select(dataset, args)
    pipeline.check_dataset(dataset, str(args.data))
    data_warnings(dataset, ("one_adl", "constant_acc", "constant_emg"))
    params = {"dim": args.dim, "n_kernels": args.n_kernels, "random_state": args.seed}
    ctl = SharedController(profile, **params)
    console = pipeline.progress_console()
    with pipeline.step_progress(console, f"fitting on {len(dataset)} trials") as progress:
        ctl.fit(dataset, progress=progress)
    prov = provenance_for("fit", args.data, dataset, profile,
                          params | {"subject": args.subject,
                                    "trials": None if args.trials is None else list(args.trials)})
    save_controller(ctl, args.out, args.force, prov)
    print(f"fitted on {len(dataset)} trials of {', '.join(dataset.subjects)}; saved to {args.out}")
    return 0
