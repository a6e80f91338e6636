"""The ``shared-control`` sub-commands around a saved controller: fit, adapt, run, sim, info.

Also the checks every command makes before its work: output paths (:func:`check_output_dir`,
:func:`check_output_file`), a dataset against its profile, and a replay trial against a model.
Private to :mod:`shared_control.cli`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import secrets
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

__all__ = ["UsageError", "check_output_dir", "check_output_file", "cmd_adapt", "cmd_fit",
           "cmd_info", "cmd_run", "cmd_sim", "dataset_and_profile", "provenance_for"]

#: Kernel file systems: never a place for outputs.
_KERNEL_FS = ("/proc", "/sys", "/dev")


class UsageError(Exception):
    """A bad option value or output path found after parsing (exit code 2)."""


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


# ----------------------------------------------------------------------------- output paths
def _kernel_fs(path: Path) -> str | None:
    real = Path(os.path.realpath(path))
    for root in _KERNEL_FS:
        if real == Path(root) or Path(root) in real.parents:
            return root
    return None


def _probe(path: Path, what: str, start: Path) -> None:
    """Check that a new file can be created in the nearest existing folder of ``start`` (the
    output ``path`` itself or its parent); the message names ``path``."""
    anc = Path(os.path.abspath(start))
    while not os.path.lexists(anc):
        anc = anc.parent
    if not anc.is_dir():
        raise UsageError(f"{path}: cannot create the {what}: {anc} is a file, not a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=".shared-control-probe-", dir=anc)
    except OSError as exc:
        raise UsageError(f"{path}: cannot create the {what}: {anc} is not writable "
                         f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(name)


def check_output_dir(path: Path, *, force: bool, what: str, model: bool = False) -> None:
    """Refuse an output folder before any work is done.

    Refused: a path under ``/proc``, ``/sys`` or ``/dev``; a path that exists and is not a
    folder; a non-empty folder without ``force`` (for a model: a saved model without ``force``,
    and never a folder of other files, see :func:`shared_control.state.check_target`); a
    place where no file can be created (read-only, a file as parent, no permission).

    Raises
    ------
    UsageError or OutputExistsError
        Naming the path.
    """
    root = _kernel_fs(path)
    if root is not None:
        raise UsageError(f"{path}: is under {root}, a kernel file system; choose a folder on a "
                         "disk")
    if model:
        from shared_control import state

        try:
            state.check_target(path, force=force)
        except (PermissionError, NotADirectoryError) as exc:
            raise UsageError(f"{path}: cannot create the {what}: {exc}") from None
    else:
        if os.path.lexists(path) and not path.is_dir():
            raise UsageError(f"{path}: exists and is not a folder; choose a folder for the "
                             f"{what}")
        if path.is_dir() and next(os.scandir(path), None) is not None and not force:
            raise UsageError(f"{path}: is not empty; pass --force to write the {what} there "
                             "(files of an earlier report are replaced)")
        if path.is_dir():
            from shared_control.experiments.pipeline import REPORT_FILES

            for name in REPORT_FILES:
                if (path / name).is_symlink():
                    raise UsageError(f"{path / name}: is a symbolic link; refusing to write "
                                     "through it")
    _probe(path, what, path if path.is_dir() else path.parent)


def check_output_file(path: Path, *, force: bool, what: str) -> None:
    """Refuse an output file before any work is done (as :func:`check_output_dir`; an existing
    file is replaced only with ``force``, a symbolic link never)."""
    root = _kernel_fs(path)
    if root is not None:
        raise UsageError(f"{path}: is under {root}, a kernel file system; choose a file on a disk")
    if path.is_symlink():
        raise UsageError(f"{path}: is a symbolic link; refusing to write through it")
    if path.is_dir():
        raise UsageError(f"{path}: is a folder; give a file name for the {what}")
    if path.exists() and not force:
        raise UsageError(f"{path}: exists; pass --force to replace it")
    _probe(path, what, path.parent)


# -------------------------------------------------------------------------------- data
def dataset_and_profile(data: Path, profile_path: Path | None):
    """The dataset of ``data`` and the profile of ``profile_path`` (or the file's own),
    checked against each other."""
    from shared_control.data import Dataset, Profile

    dataset = Dataset.load(data)
    profile = Profile.load(profile_path) if profile_path else dataset.profile
    if profile is None:
        raise UsageError(f"{data}: no profile embedded; pass --profile")
    for t in dataset.trials:
        t.validate_against(profile)
    return dataset, profile


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _profile_sha256(profile) -> str:
    text = json.dumps(profile.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _data_warnings(dataset, kinds: tuple[str, ...]) -> None:
    from shared_control.experiments import pipeline

    for w in pipeline.data_warnings(dataset):
        if w.get("kind") in kinds:
            _warn(w["text"])


def provenance_for(command: str, data: Path, dataset, profile, params: dict) -> dict[str, Any]:
    """What a saved controller records about its making (shown by ``shared-control info``)."""
    from shared_control import __version__

    return {
        "package_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "command": command,
        "data_file": str(Path(data).resolve()),
        "data_sha256": _sha256(Path(data)),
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


def _save(ctl, out: Path, force: bool, provenance: dict) -> None:
    ctl.save(out, force=force, provenance=provenance)


# --------------------------------------------------------------------------- fit, adapt
def cmd_fit(args: argparse.Namespace) -> int:
    """``shared-control fit``: fit a controller on a dataset file and save it."""
    from shared_control.control import SharedController
    from shared_control.experiments import pipeline

    check_output_dir(args.out, force=args.force, what="model folder", model=True)
    dataset, profile = dataset_and_profile(args.data, args.profile)
    dataset = _select(dataset, args)
    pipeline.check_dataset(dataset, str(args.data))
    _data_warnings(dataset, ("one_adl", "constant_acc", "constant_emg"))
    rate = float(dataset.trials[0].frame_rate_hz)
    params = {"dim": args.dim, "n_kernels": args.n_kernels, "random_state": args.seed,
              "frame_rate_hz": rate}
    ctl = SharedController(profile, **params)
    console = pipeline.progress_console()
    with pipeline.step_progress(console, f"fitting on {len(dataset)} trials") as progress:
        ctl.fit(dataset, progress=progress)
    prov = provenance_for("fit", args.data, dataset, profile,
                          params | {"subject": args.subject,
                                    "trials": None if args.trials is None else list(args.trials)})
    _save(ctl, args.out, args.force, prov)
    print(f"fitted on {len(dataset)} trials of {', '.join(dataset.subjects)}; saved to {args.out}")
    return 0


def cmd_adapt(args: argparse.Namespace) -> int:
    """``shared-control adapt``: recalibrate a saved controller on a new session's trials."""
    from shared_control import state
    from shared_control.control import SharedController
    from shared_control.experiments import pipeline

    if not (0 < args.weight <= 1):
        raise UsageError(f"--weight must be > 0 and <= 1, got {args.weight:g}")
    check_output_dir(args.out, force=args.force, what="model folder", model=True)
    from shared_control.data import Dataset

    ctl = SharedController.load(args.model)
    dataset = Dataset.load(args.data)
    pipeline.check_dataset(dataset, str(args.data))
    for t in dataset.trials:
        _check_against_model(ctl, t, args.data, args.model)
    _data_warnings(dataset, ("constant_emg",))
    with pipeline.activity(pipeline.progress_console(), f"adapting on {len(dataset)} trials"):
        ctl.adapt(dataset, weight=args.weight)
    prov = dict(state.read_provenance(args.model))
    record = {"created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "data_file": str(Path(args.data).resolve()),
              "data_sha256": _sha256(Path(args.data)),
              "trials": [t.id for t in dataset.trials], "weight": args.weight}
    prov["adaptations"] = [*prov.get("adaptations", []), record]
    _save(ctl, args.out, args.force, prov)
    print(f"adapted {args.model} on {len(dataset)} trials of {args.data}; saved to {args.out}")
    return 0


# --------------------------------------------------------------------------------- run
def _model_and_trial(args):
    """The saved controller of ``--model`` and trial ``--trial`` of ``--replay``, checked
    against each other (exit 2 naming any mismatch)."""
    from shared_control.control import SharedController
    from shared_control.data import Dataset

    ctl = SharedController.load(args.model)
    dataset = Dataset.load(args.replay)
    if not 0 <= args.trial < len(dataset):
        raise UsageError(f"--trial {args.trial} out of range: {args.replay} has "
                         f"{len(dataset)} trials (indices 0 to {len(dataset) - 1})")
    trial = dataset.trials[args.trial]
    _check_against_model(ctl, trial, args.replay, args.model)
    return ctl, trial


def _check_against_model(ctl, trial, replay: Path, model: Path) -> None:
    """Refuse a trial the model cannot read: channel count, axes, frame rate, labels."""
    from shared_control.errors import UnknownLabelError

    n = int(ctl.n_emg_channels_)
    if trial.emg.shape[1] != n:
        raise UsageError(f"{replay}: trial {trial.id} has {trial.emg.shape[1]} EMG channels; "
                         f"the model {model} was fitted on {n}")
    if trial.acc.shape[1] != 3:
        raise UsageError(f"{replay}: trial {trial.id} has an accelerometer with "
                         f"{trial.acc.shape[1]} axes; the model needs 3")
    rate = float(ctl.frame_rate_hz)
    if abs(float(trial.frame_rate_hz) - rate) > 1e-6 * rate:
        raise UsageError(f"{replay}: trial {trial.id} has {trial.frame_rate_hz:g} Hz frames; "
                         f"the model {model} expects {rate:g} Hz")
    try:
        trial.validate_against(ctl.profile)
    except UnknownLabelError as exc:
        raise UsageError(f"{replay}: does not match the model's profile "
                         f"{ctl.profile.name!r} ({model}): {exc}") from None


def _seen_in_training(model: Path, trial, replay: Path) -> str | None:
    from shared_control import state

    prov = state.read_provenance(model)
    sources = [prov, *prov.get("adaptations", [])]
    digest = None
    for src in sources:
        if trial.id in (src.get("trials") or []):
            digest = digest or _sha256(replay)
            same = src.get("data_sha256") in (None, digest)
            what = "the same file" if src.get("data_sha256") == digest else "a file"
            if same:
                return (f"trial {trial.id} was in the training set of {model} ({what}, "
                        "provenance): these decisions are not a held-out test")
            return (f"a trial named {trial.id} was in the training set of {model} (from "
                    "another file); check that this is a different recording")
    return None


def _truth(profile, trial, i: int) -> tuple[str, str | None]:
    sub = str(trial.subtask[i])
    try:
        return sub, profile.actuation(trial.adl, sub, str(trial.force_state[i]))
    except Exception:  # a label the profile cannot map: no true actuation
        return sub, None


def _line(i: int, t: float, d, true_sub: str, true_act: str | None) -> str:
    line = (f"{i:6d} {t:7.2f}s adl={d.adl}({d.adl_confidence:.2f}) "
            f"last={d.last_subtask}({d.subtask_confidence:.2f}) "
            f"now={d.subtask}({d.intent_confidence:.2f}) "
            f"act={d.actuation}({d.recall_confidence:.2f})")
    mark = "" if true_act is None else (" ok" if d.actuation == true_act else " WRONG")
    line += f" | true now={true_sub} act={true_act or '-'}{mark}"
    if d.safe:
        line += f" SAFE({d.reason})"
    return line


def cmd_run(args: argparse.Namespace) -> int:
    """``shared-control run``: stream a stored trial through a saved controller."""
    from tqdm import tqdm

    from shared_control.control import replay

    ctl, trial = _model_and_trial(args)
    if trial.adl not in getattr(ctl, "subtasks_", {trial.adl: ()}):
        _warn(f"the model was not fitted on ADL {trial.adl!r}; it cannot recognise it")
    seen = _seen_in_training(args.model, trial, args.replay)
    if seen:
        _warn(seen)
    warm = int(getattr(ctl, "warmup_frames", 0) or 0)
    if trial.n_frames <= warm:
        _warn(f"trial {trial.id} has {trial.n_frames} frames, no more than the model's "
              f"{warm}-frame warm-up: every decision will be the safe actuation")
    print(f"replaying {trial.id}: {trial.n_frames} frames at {trial.frame_rate_hz:g} Hz "
          f"(per-layer confidences in parentheses; truth from the file)")
    reasons: Counter[str] = Counter()
    n_safe = hits = sub_hits = n_true = 0
    period = 1.0 / float(trial.frame_rate_hz)
    bar = tqdm(total=trial.n_frames, unit="frame", file=sys.stderr,
               disable=args.every == 1 or not sys.stderr.isatty())
    for i, d in enumerate(replay(ctl, trial, realtime=args.realtime)):
        bar.update(1)
        true_sub, true_act = _truth(ctl.profile, trial, i)
        if d.safe:
            n_safe += 1
            reasons.update(d.reasons)
        if i >= warm and true_act is not None:
            n_true += 1
            hits += d.actuation == true_act
            sub_hits += d.subtask == true_sub
        if i % args.every == 0:
            text = _line(i, i * period, d, true_sub, true_act)
            tqdm.write(text) if args.every > 1 else print(text)
    bar.close()
    print(f"{trial.n_frames} frames, {n_safe} fail-safe decisions"
          + (f" ({dict(reasons)})" if reasons else ""))
    if n_true:
        print(f"after the {warm}-frame warm-up: actuation equal to the true one on "
              f"{100 * hits / n_true:.1f}% of {n_true} frames, current sub-task on "
              f"{100 * sub_hits / n_true:.1f}%")
    return 0


# --------------------------------------------------------------------------------- sim
def cmd_sim(args: argparse.Namespace) -> int:
    """``shared-control sim``: play a trial in the simulated hand and write a video."""

    if args.video.suffix.lower() not in (".mp4", ".gif"):
        raise UsageError(f"--video {args.video}: expected a .mp4 or .gif file name")
    check_output_file(args.video, force=args.force, what="video file")
    args.video.parent.mkdir(parents=True, exist_ok=True)
    ctl, trial = _model_and_trial(args)
    seen = _seen_in_training(args.model, trial, args.replay)
    if seen:
        _warn(seen)
    try:
        from shared_control.sim import simulate_trial
    except ImportError as exc:
        raise UsageError(f"the simulator cannot be loaded ({exc}); install the project with "
                         "its pinned dependencies (make install)") from None
    from shared_control.experiments import pipeline

    n = trial.n_frames if args.max_frames is None else min(args.max_frames, trial.n_frames)
    console = pipeline.progress_console()
    with pipeline.step_progress(console, f"simulating {trial.id}", interval_s=10.0) as progress:
        def on_frame(i, env, decision, truth) -> None:
            progress("frames", min(i + 1, n), n)

        # filmed into a hidden sibling and renamed when complete: an interrupted run never
        # leaves a truncated video under the requested name
        tmp = args.video.parent / (f".{args.video.stem}.{os.getpid()}."
                                   f"{secrets.token_hex(4)}.tmp{args.video.suffix}")
        try:
            try:
                result = simulate_trial(ctl, trial, ctl.profile, video=tmp, on_frame=on_frame,
                                        max_frames=args.max_frames)
            except RuntimeError as exc:
                if "GL" not in str(exc) and "imageio" not in str(exc):
                    raise
                raise UsageError(f"{args.video}: {exc}") from None  # the machine, not a bug
            if args.video.is_symlink():
                raise UsageError(f"{args.video}: is a symbolic link; refusing to write through it")
            os.replace(tmp, args.video)
        finally:
            if tmp.exists():
                tmp.unlink()
    held = getattr(result, "success", None)
    print(f"wrote {args.video}: {trial.id} played in the simulated hand"
          + ("" if held is None else f"; object {'lifted and held' if held else 'not held'}"))
    return 0


# -------------------------------------------------------------------------------- info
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
        print(f"EMG channels: {ctl.n_emg_channels_}; frame rate: {ctl.frame_rate_hz:g} Hz; "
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
    """``shared-control info``: list a dataset file or a saved model."""
    if args.path.is_dir():
        _info_model(args.path)
    else:
        _info_dataset(args.path)
    return 0
