"""``shared-control fit``: fit a shared controller and save it to a folder."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import time
import warnings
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
    warn,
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
    p.add_argument("--device", action="store_true",
                   help="fit the device preset (shared_control.device.DEVICE_PARAMS on every "
                   "DEVICE_CHANNEL_STEP-th electrode, docs/device.md) for `export --preset "
                   "device`; replaces --dim and --n-kernels")
    return p


def _profile_sha256(profile: Profile) -> str:
    text = json.dumps(profile.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _device_params(args: argparse.Namespace, dataset: Dataset) -> dict[str, Any]:
    """The controller parameters of ``fit --device`` for ``dataset``'s electrodes."""
    from shared_control.device import DEVICE_CHANNEL_STEP, DEVICE_PARAMS

    if args.dim != 10_000 or args.n_kernels != 10_000:
        raise UsageError("--device sets the dimension and the kernels "
                         f"(dim={DEVICE_PARAMS['dim']}, n_kernels={DEVICE_PARAMS['n_kernels']});"
                         " drop --dim and --n-kernels")
    n = int(dataset.trials[0].emg.shape[1])
    electrodes = list(range(0, n, DEVICE_CHANNEL_STEP))
    return dict(DEVICE_PARAMS) | {"electrodes": electrodes, "random_state": args.seed}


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


def _short(text: str, n: int = 60) -> str:
    """``text`` for a one-line message: at most ``n`` characters of it."""
    return repr(text) if len(text) <= n else f"{text[:n]!r}... ({len(text)} characters)"


def _select(dataset, args: argparse.Namespace):
    if args.subject is not None:
        if args.subject not in dataset.subjects:
            raise UsageError(f"--subject {_short(args.subject)} not in {args.data} "
                             f"(subjects: {', '.join(map(_short, dataset.subjects))})")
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


def _check_provenance(prov: dict[str, Any]) -> None:
    """Refuse, before fitting, a provenance record the model folder could not hold (a 10 MB
    subject name), naming its largest field."""
    from shared_control import state

    cap = state.MAX_PROVENANCE_BYTES
    size = len(json.dumps(prov, indent=1, sort_keys=True).encode("utf-8"))
    if size > cap:
        big = max(prov, key=lambda k: len(json.dumps(prov[k]).encode("utf-8")))
        raise UsageError(f"the model's provenance record would be {size} bytes, more than the "
                         f"cap of {cap}; most of it is {big!r} (subject names and trial ids "
                         "are recorded there): shorten them in the dataset")


def _out_folder(out: Path) -> tuple[Path, str]:
    """The parent folder and name of ``--out``; the root folder is refused."""
    target = Path(os.path.abspath(out))
    if not target.name:
        raise UsageError(f"{out}: is the root folder; give a new folder for the model "
                         "(e.g. models/p01)")
    return target.parent, target.name


def cmd_fit(args: argparse.Namespace) -> int:
    """``shared-control fit``: fit a controller on a dataset file and save it.

    Everything a user can get wrong is checked before fitting: the output folder (not the
    root, not a file, a saved model only with ``--force``, writable), the writer lock of the
    folder (taken now, without waiting, and held until the save: a second ``fit`` on the same
    folder is refused at once, as is a planted lock link), the data and the size of the
    provenance record. Returns the exit code."""
    from shared_control.control import SharedController
    from shared_control.experiments import pipeline
    from shared_control.state import dir_lock

    parent, name = _out_folder(args.out)
    check_output_dir(args.out, force=args.force, what="model folder", model=True)
    parent.mkdir(parents=True, exist_ok=True)
    with dir_lock(parent, name, blocking=False) as held:
        if not held:
            raise UsageError(f"{args.out}: another run is writing this model folder now (lock "
                             f"{parent / f'.{name}.lock'}); wait for it, then pass --force "
                             "to replace its model")
        # under the lock: a run that finished just before us has saved its model there
        check_output_dir(args.out, force=args.force, what="model folder", model=True)
        dataset, profile = dataset_and_profile(args.data, args.profile)
        dataset = _select(dataset, args)
        pipeline.check_dataset(dataset, str(args.data))
        data_warnings(dataset, ("one_adl", "constant_acc", "constant_emg"))
        params = {"dim": args.dim, "n_kernels": args.n_kernels, "random_state": args.seed}
        if args.device:
            params = _device_params(args, dataset)
        prov = provenance_for("fit", args.data, dataset, profile,
                              params | {"subject": args.subject,
                                        "trials": None if args.trials is None
                                        else list(args.trials)})
        _check_provenance(prov)
        ctl = SharedController(profile, **params)
        console = pipeline.progress_console()
        with warnings.catch_warnings(record=True) as caught:  # the filters stay as they are
            with pipeline.step_progress(console, f"fitting on {len(dataset)} trials") as progress:
                ctl.fit(dataset, progress=progress)
        for w in caught:  # one line each (a held glitch of a training trial, ...)
            warn(str(w.message))
        prov["created_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        # the save takes the same lock again: this thread holds it, so it goes straight on
        save_controller(ctl, args.out, args.force, prov)
    print(f"fitted on {len(dataset)} trials of {', '.join(dataset.subjects)}; saved to {args.out}")
    return 0
