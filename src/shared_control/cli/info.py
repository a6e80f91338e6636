"""``shared-control info``: list what a dataset file or a saved controller holds."""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from shared_control.cli._common import command_parser, existing_path

__all__ = ["add_parser", "cmd_info"]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``info`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "info", "list what a dataset file or a saved controller holds",
                       "shared-control info twin.h5", common)
    p.add_argument("path", type=existing_path, metavar="FILE_OR_MODEL_DIR",
                   help="a dataset file (.h5) or a saved controller folder")
    return p


def _info_dataset(path: Path) -> None:
    from shared_control.data import Dataset

    ds = Dataset.load(path)
    prof = ds.profile
    print(f"{path}: dataset, {len(ds)} trials"
          + (f", profile {prof.name!r} ({len(prof.adls)} ADLs, {prof.n_subtasks} sub-tasks)"
             if prof is not None else ", no profile embedded"))
    print(f"subjects: {', '.join(ds.subjects)}")
    per_adl = Counter(t.adl for t in ds.trials)
    print("ADLs: " + ", ".join(f"{a} ({per_adl[a]} trials)" for a in ds.adls))
    chans = sorted({t.emg.shape[1] for t in ds.trials})
    axes = sorted({t.acc.shape[1] for t in ds.trials})
    rates = sorted({t.frame_rate_hz for t in ds.trials})
    n_raw = sum(t.raw_emg is not None or t.raw_acc is not None for t in ds.trials)
    print(f"EMG channels: {', '.join(map(str, chans))}; accelerometer axes: "
          f"{', '.join(map(str, axes))}; frame rate: {', '.join(f'{r:g}' for r in rates)} Hz; "
          f"raw signals in {n_raw} trials")
    print(f"{'index':>5}  {'subject':<8} {'adl':<18} {'trial':>5} {'frames':>7} {'seconds':>8} "
          f"{'segments':>8}")
    for i, t in enumerate(ds.trials):
        print(f"{i:5d}  {t.subject:<8} {t.adl:<18} {t.trial:5d} {t.n_frames:7d} "
              f"{t.duration_s:8.1f} {int(t.segment[-1]) + 1:8d}")


def _info_model(path: Path) -> None:
    from shared_control import state

    kind = state.read_kind(path)
    prov = state.read_provenance(path)
    print(f"{path}: saved {kind}")
    if kind == "SharedController":
        from shared_control.control import SharedController

        ctl = SharedController.load(path)
        print(f"profile: {ctl.profile.name!r}; ADLs: {', '.join(ctl.subtasks_)}")
        if ctl.electrodes is not None:
            print(f"electrodes read: {', '.join(map(str, ctl.electrodes))} (EMG columns of "
                  "the recordings)")
        print(f"EMG channels: {ctl.n_emg_channels_}; frame rate: {ctl.frame_rate_hz_:g} Hz; "
              f"D = {ctl.dim}; ROCKET kernels: {ctl.n_kernels}; window: {ctl.window_frames} "
              "frames")
    if not prov:
        print("provenance: none recorded")
        return
    print("provenance:")
    for key in ("package_version", "created_utc", "command", "data_file", "data_sha256",
                "profile", "profile_sha256", "subjects", "parameters", "python"):
        if key in prov:
            value = prov[key]
            if isinstance(value, dict):
                value = ", ".join(f"{k}={v}" for k, v in value.items())
            elif isinstance(value, list):
                value = ", ".join(map(str, value))
            print(f"  {key}: {value}")
    trials = prov.get("trials") or []
    print(f"  trials ({len(trials)}): {', '.join(trials)}")
    for k, a in enumerate(prov.get("adaptations") or []):
        print(f"  adaptation {k + 1}: {a.get('created_utc')} on {len(a.get('trials', []))} "
              f"trials of {a.get('data_file')} (sha256 {a.get('data_sha256')}, weight "
              f"{a.get('weight')})")
    extra = sorted(set(prov) - {"package_version", "created_utc", "command", "data_file",
                                "data_sha256", "profile", "profile_sha256", "subjects",
                                "parameters", "python", "trials", "adaptations"})
    for key in extra:
        print(f"  {key}: {prov[key]}")


def cmd_info(args: argparse.Namespace) -> int:
    """``shared-control info``: list a dataset file or a saved model.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``path``: a dataset file or a model folder).

    Returns
    -------
    int
        The exit code (0).
    """
    if args.path.is_dir():
        _info_model(args.path)
    else:
        _info_dataset(args.path)
    return 0
