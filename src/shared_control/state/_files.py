"""Opening a user's file safely: regular files only, and HDF5 files without links out.

Every file the project reads on a user's behalf (model folder files, dataset and recording
``.h5`` files, profile and posture TOML files, calibrations) is opened through
:func:`open_regular`. A FIFO, a device or a socket planted under a file's name would otherwise
block the reader forever (opening a FIFO for reading waits for a writer) or read from hardware;
a folder would fail with a message naming a file descriptor instead of the file. So the path is
checked with ``stat`` first (a device is never opened), then opened with ``O_NONBLOCK`` (a FIFO
swapped in after the check cannot block the open) and checked again with ``fstat`` on the very
descriptor that is then read.

An HDF5 file can point outside itself: an external link names another file (which HDF5 opens by
name, a FIFO included, when the link is followed), a soft link any path of the file, a virtual
dataset or a dataset with external storage reads its values from other files. None is written by
the project; :func:`hdf5_members` lists a group's members without following a link and refuses
all four, naming the file and the link's path in it. Public names are re-exported by
:mod:`shared_control.state`.
"""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

__all__ = ["hdf5_members", "open_hdf5", "open_regular", "read_regular"]

#: ``stat`` file types that are not regular files, as named in the messages.
_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISLNK, "a symbolic link"),
)


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def _refusal(label: str, mode: int) -> str:
    what = f"is {_kind(mode)}, not a regular file; refusing to read it"
    return f"{label}: {what}" if label else what


def open_regular(
    path: str | os.PathLike[str],
    *,
    error: Callable[[str], Exception],
    nofollow: bool = False,
    dir_fd: int | None = None,
    label: str | None = None,
) -> int:
    """Open ``path`` read-only and return its descriptor, refusing anything but a regular file.

    The path is checked with ``stat`` before it is opened (so a device is never opened), opened
    with ``O_NONBLOCK | O_NOCTTY`` (so a FIFO swapped in meanwhile cannot block) and checked
    again with ``fstat``; the descriptor is then put back in blocking mode.

    Parameters
    ----------
    path : str or PathLike
        The file (relative to ``dir_fd`` when given).
    error : callable
        Builds the exception raised for a file that is not regular, from the message
        (``ModelFormatError``, ``DataFormatError``, ...).
    nofollow : bool, default False
        Refuse a symbolic link (``O_NOFOLLOW``) where the caller refuses links.
    dir_fd : int, optional
        A folder descriptor ``path`` is relative to.
    label : str, optional
        How messages name the file (default: ``path``; ``""``: not at all, for an ``error``
        that names it itself).

    Returns
    -------
    int
        An open descriptor of a regular file; the caller closes it.

    Raises
    ------
    Exception
        ``error(message)`` for a folder, FIFO, device, socket (or, with ``nofollow``, a
        symbolic link); the message names the file and what it is.
    OSError
        When the file cannot be opened (missing, permissions).
    """
    label = str(path) if label is None else label
    st = os.stat(path, dir_fd=dir_fd, follow_symlinks=not nofollow)
    if not stat.S_ISREG(st.st_mode):
        raise error(_refusal(label, st.st_mode))
    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC
    if nofollow:
        flags |= os.O_NOFOLLOW
    fd = os.open(path, flags, dir_fd=dir_fd)
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise error(_refusal(label, mode))
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def read_regular(
    path: str | os.PathLike[str],
    cap: int,
    *,
    error: Callable[[str], Exception],
    nofollow: bool = False,
    label: str | None = None,
) -> bytes:
    """Read at most ``cap + 1`` bytes of a regular file (see :func:`open_regular`).

    The caller compares the length with ``cap`` to refuse a file that is too large without
    reading it whole.

    Raises
    ------
    Exception
        As :func:`open_regular`.
    OSError
        When the file cannot be opened or read.
    """
    fd = open_regular(path, error=error, nofollow=nofollow, label=label)
    with os.fdopen(fd, "rb") as fh:
        return fh.read(cap + 1)


@contextlib.contextmanager
def open_hdf5(path: Path, *, error: Callable[[str], Exception]) -> Iterator[tuple[Any, int]]:
    """Open an HDF5 file for reading from a descriptor of :func:`open_regular`.

    HDF5 reads through the Python file object of that descriptor, so the file read is the one
    checked, never a name resolved again.

    Yields
    ------
    (h5py.File, int)
        The open file and its size in bytes (from ``fstat``).

    Raises
    ------
    Exception
        ``error(message)`` for a special file, or for a file HDF5 cannot open (the message
        names the file).
    OSError
        When the file cannot be opened.
    """
    import h5py

    fd = open_regular(path, error=error)
    fh: BinaryIO = os.fdopen(fd, "rb")
    with fh:
        size = os.fstat(fd).st_size
        try:
            f = h5py.File(fh, "r")
        except (OSError, ValueError, RuntimeError) as exc:
            raise error(f"{path}: not a readable HDF5 file (truncated or corrupt?): "
                        f"{exc}") from None  # fmt: skip
        with f:
            yield f, size


def hdf5_members(group: Any, where: str, *, error: Callable[[str], Exception]) -> dict[str, Any]:
    """The members of an HDF5 group, without following a link that leaves it.

    Parameters
    ----------
    group : h5py.Group
        The group.
    where : str
        How messages name the file (``"twin.h5"``); the member's path in the file follows it.
    error : callable
        Builds the exception raised, from the message.

    Returns
    -------
    dict of str to h5py.Group or h5py.Dataset
        Name -> member, in the group's order.

    Raises
    ------
    Exception
        ``error(message)`` for an external link, a soft link, a user-defined link, a virtual
        dataset or a dataset stored in external files, naming ``where`` and the member's path.
    """
    import h5py

    out: dict[str, Any] = {}
    base = group.name.rstrip("/")
    for name in list(group):  # iterating lists link names; nothing is resolved
        inner = f"{base}/{name}"
        link = group.get(name, getlink=True)
        if isinstance(link, h5py.ExternalLink):
            raise error(f"{where}: {inner}: is an HDF5 external link to {link.path!r} in file "
                        f"{link.filename!r}; refused (a dataset file holds its own data)")
        if isinstance(link, h5py.SoftLink):
            raise error(f"{where}: {inner}: is an HDF5 soft link to {link.path!r}; refused "
                        "(members are stored in place)")  # fmt: skip
        if not isinstance(link, h5py.HardLink):
            raise error(f"{where}: {inner}: is a user-defined HDF5 link; refused")
        obj = group[name]
        if isinstance(obj, h5py.Dataset):
            if obj.is_virtual:
                raise error(f"{where}: {inner}: is a virtual dataset (its values come from "
                            "other files); refused")  # fmt: skip
            if obj.external:
                files = ", ".join(repr(os.fsdecode(e[0])) for e in obj.external)
                raise error(f"{where}: {inner}: stores its values in external file(s) {files}; "
                            "refused")  # fmt: skip
        out[name] = obj
    return out
