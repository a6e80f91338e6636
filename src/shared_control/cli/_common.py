"""What the ``shared-control`` sub-commands share (private to :mod:`shared_control.cli`).

The documented ranges of the numeric options (:data:`LIMITS`) and the option types that check
them, the help formatter and the option groups of several commands; the checks every command
makes before its work: output paths (:func:`check_output_dir`, :func:`check_output_file`), a
dataset against its profile (:func:`dataset_and_profile`), and a replay trial against a model
(:func:`model_and_trial`, :func:`check_against_model`); warnings and saving a controller.

Imports no command module: the command modules import from here, and
:mod:`shared_control.cli` imports the command modules.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from shared_control.errors import UnknownLabelError

if TYPE_CHECKING:
    from shared_control.control import SharedController
    from shared_control.data import Dataset, Profile, Trial

__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERNAL", "EXIT_OK", "LIMITS", "Help", "UsageError",
           "add_eval_options", "add_force", "add_model_options", "add_synthetic_options",
           "check_adls", "check_against_model", "check_output_dir", "check_output_file",
           "command_parser", "data_warnings", "dataset_and_profile", "existing_dir",
           "existing_file", "existing_path", "int_in", "load_profile", "model_and_trial",
           "model_electrodes", "parse_dims", "parse_n_jobs", "parse_names", "save_controller",
           "seen_in_training", "sha256_of", "warn"]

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

#: Kernel file systems: never a place for outputs.
_KERNEL_FS = ("/proc", "/sys", "/dev")


class UsageError(Exception):
    """A bad option value or output path found after parsing (exit code 2)."""


def warn(text: str) -> None:
    """Print a warning line to standard error.

    Parameters
    ----------
    text : str
        The warning, without the ``warning:`` prefix.
    """
    print(f"warning: {text}", file=sys.stderr)


# ----------------------------------------------------------------------------- option types
def int_in(name: str) -> Callable[[str], int]:
    """An argparse type for an integer within ``LIMITS[name]``.

    Parameters
    ----------
    name : str
        Key of :data:`LIMITS`; also the ``__name__`` of the returned function.

    Returns
    -------
    callable
        Parses a decimal integer and raises :class:`argparse.ArgumentTypeError` naming the
        range when it is not one or lies outside it.
    """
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


def parse_n_jobs(text: str) -> int:
    """An argparse type for ``--n-jobs``: -1 (all cores) or from 1 to ``LIMITS["n_jobs"]``.

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    int
        The number of parallel jobs.

    Raises
    ------
    argparse.ArgumentTypeError
        Naming the accepted values.
    """
    hi = LIMITS["n_jobs"][1]
    try:
        v = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v != -1 and not 1 <= v <= hi:
        raise argparse.ArgumentTypeError(f"must be -1 (all cores) or from 1 to {hi}, got {v}")
    return v


def parse_dims(text: str) -> tuple[int, ...]:
    """An argparse type for 1 to 20 comma-separated hypervector dimensions.

    Parameters
    ----------
    text : str
        The option's value, e.g. ``"256,512"``.

    Returns
    -------
    tuple of int
        The dimensions, each within ``LIMITS["dim"]``.

    Raises
    ------
    argparse.ArgumentTypeError
        Naming the accepted values.
    """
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


def parse_names(text: str) -> tuple[str, ...]:
    """An argparse type for comma-separated names.

    Parameters
    ----------
    text : str
        The option's value, e.g. ``"open_jar,drink_from_cup"``.

    Returns
    -------
    tuple of str
        The non-empty names, stripped.

    Raises
    ------
    argparse.ArgumentTypeError
        When there is no name.
    """
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def _existing(text: str, test: Callable[[Path], bool], what: str) -> Path:
    p = Path(text)
    if not test(p):
        raise argparse.ArgumentTypeError(f"no such {what}: {text}")
    return p


def existing_file(text: str) -> Path:
    """An argparse type: ``text`` as the Path of a regular file that exists and can be read
    (else ``argparse.ArgumentTypeError``: missing, unreadable, or a folder, FIFO, device or
    socket, which is named; reading a FIFO would block)."""
    from shared_control import state

    p = _existing(text, os.path.exists, "file")
    try:
        os.close(state.open_regular(p, error=argparse.ArgumentTypeError))
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"{text}: cannot read: {exc.strerror or exc}") from None
    return p


def existing_dir(text: str) -> Path:
    """An argparse type: ``text`` as the Path of a folder that exists (else
    ``argparse.ArgumentTypeError``)."""
    return _existing(text, Path.is_dir, "directory")


def existing_path(text: str) -> Path:
    """An argparse type: ``text`` as the Path of a file or folder that exists (else
    ``argparse.ArgumentTypeError``)."""
    return _existing(text, Path.exists, "file or directory")


# ---------------------------------------------------------------------------- option groups
class Help(argparse.RawDescriptionHelpFormatter):
    """Help with the default of every option that has one, and epilogs kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if ("%(default)" in text or action.required or action.default is None
                or action.default is False or action.default is argparse.SUPPRESS):
            return text
        return text + " (default: %(default)s)"


def command_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser], name: str,
                   summary: str, example: str,
                   common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the parser of one sub-command.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers of the ``shared-control`` parser.
    name : str
        The sub-command.
    summary : str
        One line in lower case without a final full stop: the help of the sub-command in
        ``shared-control --help`` and, capitalised, the description of its own help.
    example : str
        A command line shown as the epilog of its help.
    common : argparse.ArgumentParser
        The parent parser of the options accepted anywhere on the line (``--debug``).

    Returns
    -------
    argparse.ArgumentParser
        The sub-command's parser.
    """
    return sub.add_parser(name, help=summary,
                          description=summary[0].upper() + summary[1:] + ".",
                          epilog="example:\n  " + example, formatter_class=Help,
                          parents=[common])


def add_model_options(p: argparse.ArgumentParser) -> None:
    """Add ``--dim``, ``--n-kernels`` and ``--seed``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The sub-command's parser.
    """
    lo, hi = LIMITS["dim"]
    p.add_argument("--dim", type=int_in("dim"), default=10_000,
                   help=f"hypervector dimension D in bits, {lo} to {hi:,} (the paper's by "
                   "default)")
    lo, hi = LIMITS["n_kernels"]
    p.add_argument("--n-kernels", type=int_in("n_kernels"), default=10_000,
                   help=f"ROCKET kernels of every sub-task classifier, {lo} to {hi:,}")
    p.add_argument("--seed", type=int_in("seed"), default=0,
                   help="random seed of every model, 0 to 2**32-1")


def add_force(p: argparse.ArgumentParser, what: str) -> None:
    """Add ``--force``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The sub-command's parser.
    what : str
        The output it lets the sub-command replace, as named in the help.
    """
    p.add_argument("--force", action="store_true",
                   help=f"replace an existing {what} (refused otherwise)")


def add_eval_options(p: argparse.ArgumentParser, out_default: str | None) -> None:
    """Add the options of the evaluating sub-commands (``demo``, ``evaluate``).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The sub-command's parser.
    out_default : str or None
        The default report folder; None makes ``--out`` required.
    """
    p.add_argument("--out", type=Path, default=None if out_default is None else Path(out_default),
                   required=out_default is None,
                   help="report folder for report.md, report.html, metrics.json and the PNGs")
    add_force(p, "non-empty report folder")
    add_model_options(p)
    p.add_argument("--n-jobs", type=parse_n_jobs, default=1,
                   help="parallel cross-validation folds through joblib (-1: all cores)")
    p.add_argument("--capacity-seeds", type=int_in("capacity_seeds"), default=20,
                   help="seeds per dimension in the recall-capacity sweep (Fig. 5)")
    p.add_argument("--capacity-dims", type=parse_dims, default=None,
                   help="comma-separated dimensions of the capacity sweep "
                   "(default: 256,512,1024,2048,4096,8192,10000,16384)")
    p.add_argument("--no-sim", action="store_true",
                   help="skip the closed-loop MuJoCo episode")
    p.add_argument("--full", action="store_true",
                   help="also the runs the quick report leaves out (it names them): the "
                   "difficulty sweep of the synthetic twin and the streamed replay of the "
                   "integration experiment")


def add_synthetic_options(p: argparse.ArgumentParser, seed_flag: str) -> None:
    """Add the options of the sub-commands that generate the synthetic twin.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The sub-command's parser.
    seed_flag : str
        The option of the twin's seed (``--data-seed`` or ``--seed``).
    """
    p.add_argument("--profile", type=existing_file, default=None,
                   help="profile TOML (default: the bundled paper profile)")
    p.add_argument("--n-subjects", type=int_in("n_subjects"), default=4,
                   help="synthetic subjects, 1 to 1000")
    p.add_argument("--n-trials", type=int_in("n_trials"), default=5,
                   help="synthetic trials per subject and ADL, 1 to 1000 (leave-one-trial-out "
                   "needs >= 2)")
    p.add_argument("--adls", type=parse_names, default=None,
                   help="comma-separated ADLs of the profile to generate (default: all)")
    p.add_argument(seed_flag, type=int_in("seed"), default=0,
                   help="seed of the synthetic twin, 0 to 2**32-1")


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

    Parameters
    ----------
    path : Path
        The output folder.
    force : bool
        Whether ``--force`` was given.
    what : str
        The output, as named in the messages.
    model : bool
        Whether the folder is for a saved model.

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
    file is replaced only with ``force``, a symbolic link never).

    Parameters
    ----------
    path : Path
        The output file.
    force : bool
        Whether ``--force`` was given.
    what : str
        The output, as named in the messages.

    Raises
    ------
    UsageError
        Naming the path.
    """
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
def load_profile(path: Path | None) -> Profile:
    """The profile of ``--profile``, or the bundled paper profile.

    Parameters
    ----------
    path : Path or None
        The profile TOML, or None for the bundled one.

    Returns
    -------
    Profile
        The loaded profile.
    """
    from shared_control.data import Profile, default_profile

    return default_profile() if path is None else Profile.load(path)


def check_adls(args: argparse.Namespace, profile: Profile) -> None:
    """Refuse an ``--adls`` name that is not an ADL of ``profile``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``args.adls``: the names or None).
    profile : Profile
        The profile the twin is generated from.

    Raises
    ------
    UsageError
        Naming the first unknown ADL and the profile's ADLs.
    """
    unknown = [a for a in args.adls or () if a not in profile.adls]
    if unknown:
        raise UsageError(f"--adls: {unknown[0]!r} is not an ADL of profile {profile.name!r} "
                         f"(ADLs: {', '.join(profile.adls)})")


def dataset_and_profile(data: Path, profile_path: Path | None) -> tuple[Dataset, Profile]:
    """The dataset of ``data`` and the profile of ``profile_path`` (or the file's own),
    checked against each other.

    Parameters
    ----------
    data : Path
        The dataset file.
    profile_path : Path or None
        The profile TOML, or None for the profile embedded in the file.

    Returns
    -------
    dataset : Dataset
        The loaded dataset.
    profile : Profile
        Its profile; every trial's labels belong to it.

    Raises
    ------
    UsageError
        When no profile is given or embedded.
    """
    from shared_control.data import Dataset, Profile

    dataset = Dataset.load(data)
    profile = Profile.load(profile_path) if profile_path else dataset.profile
    if profile is None:
        raise UsageError(f"{data}: no profile embedded; pass --profile")
    for t in dataset.trials:
        t.validate_against(profile)
    return dataset, profile


def sha256_of(path: Path) -> str:
    """The SHA-256 digest of a file, in hexadecimal.

    Parameters
    ----------
    path : Path
        The file.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    from shared_control import state
    from shared_control.errors import DataFormatError

    h = hashlib.sha256()
    with os.fdopen(state.open_regular(path, error=DataFormatError), "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def data_warnings(dataset: Dataset, kinds: tuple[str, ...]) -> None:
    """Print the warnings of these kinds about a dataset (see ``pipeline.data_warnings``).

    Parameters
    ----------
    dataset : Dataset
        The dataset about to be used.
    kinds : tuple of str
        The kinds of warnings that matter to the sub-command.
    """
    from shared_control.experiments import pipeline

    for w in pipeline.data_warnings(dataset):
        if w.get("kind") in kinds:
            warn(w["text"])


def save_controller(ctl: SharedController, out: Path, force: bool,
                    provenance: dict[str, Any]) -> None:
    """Save a controller with its provenance.

    Parameters
    ----------
    ctl : SharedController
        The fitted controller.
    out : Path
        The model folder.
    force : bool
        Whether an existing saved model may be replaced.
    provenance : dict
        What ``shared-control info`` shows about its making.
    """
    ctl.save(out, force=force, provenance=provenance)


# ----------------------------------------------------------------------- model and trial
def model_and_trial(args: argparse.Namespace) -> tuple[SharedController, Trial]:
    """The saved controller of ``--model`` and trial ``--trial`` of ``--replay``, checked
    against each other (exit 2 naming any mismatch).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``model``, ``replay``, ``trial``).

    Returns
    -------
    ctl : SharedController
        The loaded controller.
    trial : Trial
        The trial to replay.

    Raises
    ------
    UsageError
        Naming the option or file at fault.
    """
    from shared_control.control import SharedController
    from shared_control.data import Dataset

    ctl = SharedController.load(args.model)
    dataset = model_electrodes(ctl, Dataset.load(args.replay), args.replay, args.model)
    if not 0 <= args.trial < len(dataset):
        raise UsageError(f"--trial {args.trial} out of range: {args.replay} has "
                         f"{len(dataset)} trials (indices 0 to {len(dataset) - 1})")
    trial = dataset.trials[args.trial]
    check_against_model(ctl, trial, args.replay, args.model)
    return ctl, trial


def model_electrodes(ctl: SharedController, dataset: Dataset, path: Path, model: Path) -> Dataset:
    """``dataset`` with the EMG channels a model fitted on some electrodes reads
    (``SharedController.select_electrodes``); a missing channel is a usage error naming the
    file and the model."""
    try:
        return ctl.select_electrodes(dataset)
    except ValueError as exc:
        raise UsageError(f"{path}: {exc}; the model {model} reads the EMG channels "
                         f"{list(ctl.electrodes)}") from None


def check_against_model(ctl: SharedController, trial: Trial, replay: Path, model: Path) -> None:
    """Refuse a trial the model cannot read: channel count, axes, frame rate, labels.

    Parameters
    ----------
    ctl : SharedController
        The loaded controller.
    trial : Trial
        The trial.
    replay : Path
        The trial's dataset file, as named in the messages.
    model : Path
        The controller's folder, as named in the messages.

    Raises
    ------
    UsageError
        Naming the file, the trial and the mismatch.
    """
    n = int(ctl.n_emg_channels_)
    if trial.emg.shape[1] != n:
        raise UsageError(f"{replay}: trial {trial.id} has {trial.emg.shape[1]} EMG channels; "
                         f"the model {model} was fitted on {n}")
    if trial.acc.shape[1] != 3:
        raise UsageError(f"{replay}: trial {trial.id} has an accelerometer with "
                         f"{trial.acc.shape[1]} axes; the model needs 3")
    rate = float(ctl.frame_rate_hz_)
    if abs(float(trial.frame_rate_hz) - rate) > 1e-6 * rate:
        raise UsageError(f"{replay}: trial {trial.id} has {trial.frame_rate_hz:g} Hz frames; "
                         f"the model {model} expects {rate:g} Hz")
    try:
        trial.validate_against(ctl.profile)
    except UnknownLabelError as exc:
        raise UsageError(f"{replay}: does not match the model's profile "
                         f"{ctl.profile.name!r} ({model}): {exc}") from None


def seen_in_training(model: Path, trial: Trial, replay: Path) -> str | None:
    """Whether the provenance of a saved model lists the trial among its training trials.

    Parameters
    ----------
    model : Path
        The controller's folder.
    trial : Trial
        The trial about to be replayed.
    replay : Path
        The trial's dataset file (its digest tells the same file from another one).

    Returns
    -------
    str or None
        The warning to print, or None when the trial is held out.
    """
    from shared_control import state

    prov = state.read_provenance(model)
    sources = [prov, *prov.get("adaptations", [])]
    digest = None
    for src in sources:
        if trial.id in (src.get("trials") or []):
            digest = digest or sha256_of(replay)
            same = src.get("data_sha256") in (None, digest)
            what = "the same file" if src.get("data_sha256") == digest else "a file"
            if same:
                return (f"trial {trial.id} was in the training set of {model} ({what}, "
                        "provenance): these decisions are not a held-out test")
            return (f"a trial named {trial.id} was in the training set of {model} (from "
                    "another file); check that this is a different recording")
    return None
