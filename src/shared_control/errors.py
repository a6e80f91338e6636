"""Exception types of shared-control.

Library code raises these (or plain ``ValueError`` subclasses) with the file, trial and field
named, so that the command line can turn them into one-line messages with exit code 2.
"""

from __future__ import annotations

__all__ = [
    "DataFormatError",
    "HardwareError",
    "ModelFormatError",
    "OutputExistsError",
    "ProfileError",
    "SharedControlError",
    "UnknownLabelError",
]


class SharedControlError(Exception):
    """Base class of every error raised on purpose by shared-control."""


class ProfileError(SharedControlError, ValueError):
    """A user profile (TOML) is malformed or inconsistent.

    Parameters
    ----------
    problems : list of str
        Every problem found, each with its location (``adl.open_jar.subtask.untwist: ...``).
    source : str, optional
        The file the profile came from.
    """

    def __init__(self, problems: list[str] | str, source: str | None = None) -> None:
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        self.source = source
        where = f"{source}: " if source else ""
        if len(self.problems) == 1:
            msg = f"{where}{self.problems[0]}"
        else:
            msg = f"{where}{len(self.problems)} problems:\n  " + "\n  ".join(self.problems)
        super().__init__(msg)


class DataFormatError(SharedControlError, ValueError):
    """A recording or dataset file is malformed, truncated or inconsistent."""


class ModelFormatError(SharedControlError, ValueError):
    """A saved model directory or file is malformed, truncated or tampered with."""


class OutputExistsError(SharedControlError, FileExistsError):
    """An output path is taken: a saved model (replace it with ``force=True``), a folder of
    other files, a file where a folder is wanted, or a symbolic link (never written through)."""


class UnknownLabelError(SharedControlError, ValueError):
    """A label (ADL, sub-task, force state, actuation) that the model or profile does not know."""


class HardwareError(SharedControlError, RuntimeError):
    """The robot hand or its serial link failed."""
