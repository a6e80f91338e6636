"""Atomic, symlink-safe file writes, the writer lock and the clean-up of killed runs.

The public entry points are re-exported by :mod:`shared_control.state`. Rules every writer of
the package follows (issue 15):

- a new file is created only by this process, in the target's own folder, with
  ``O_CREAT | O_EXCL | O_NOFOLLOW`` (a name planted in advance, symlink or not, makes the
  create fail instead of being written through), then fsynced and renamed over the target;
- modes follow the umask (files ``0o666 & ~umask``, folders ``0o777 & ~umask``);
- temporaries are named ``.{target}.{pid}.{token}.tmp`` (``.old`` for a model being replaced)
  so that a later run can recognise and remove what a killed run left behind.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import os
import re
import secrets
import shutil
import stat
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from shared_control.errors import OutputExistsError

__all__ = [
    "DIR_FLAGS",
    "NEW_FILE_FLAGS",
    "STALE_AGE_S",
    "atomic_write_bytes",
    "atomic_writer",
    "clean_stale",
    "current_umask",
    "dir_lock",
    "list_temps",
    "naming_errors",
    "remove_path",
    "rename_exchange",
    "rename_noreplace",
    "temp_name",
]

#: A temporary whose process is gone, or older than this (s), is removed by the next writer.
STALE_AGE_S = 6 * 3600.0

NEW_FILE_FLAGS = os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC


def current_umask() -> int:
    """The process umask, read without changing it (``/proc/self/status`` on Linux)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # not thread-safe, only where /proc is missing
    os.umask(mask)
    return mask


def temp_name(name: str, suffix: str = "tmp") -> str:
    """A fresh hidden sibling name for ``name``: ``.{name}.{pid}.{8 hex}.{suffix}``."""
    return f".{name}.{os.getpid()}.{secrets.token_hex(4)}.{suffix}"


def _temp_pattern(name: str, suffixes: tuple[str, ...]) -> re.Pattern[str]:
    ends = "|".join(re.escape(s) for s in suffixes)
    return re.compile(rf"\.{re.escape(name)}\.(\d+)\.[0-9a-f]{{8}}\.({ends})")


def list_temps(parent: Path, name: str, suffix: str) -> list[Path]:
    """The temporaries of ``name`` with ``suffix`` in ``parent`` (any process)."""
    pattern = _temp_pattern(name, (suffix,))
    try:
        return [Path(parent) / e.name for e in os.scandir(parent) if pattern.fullmatch(e.name)]
    except OSError:
        return []


def _legacy_pattern(name: str) -> re.Pattern[str]:
    """Temporaries of shared-control 0.1 (``tempfile.mkstemp``): no pid, removed by age only."""
    return re.compile(rf"\.{re.escape(name)}\.[a-z0-9_]{{8}}\.tmp")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def remove_path(path: Path) -> None:
    """Remove a file, a symlink (not its target) or a folder tree (symlinks inside unfollowed)."""
    try:
        st = path.lstat()
    except FileNotFoundError:
        return
    if stat.S_ISDIR(st.st_mode):
        shutil.rmtree(path, ignore_errors=True)  # the fd-based variant: never follows links
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def clean_stale(
    parent: Path, name: str, suffixes: tuple[str, ...] = ("tmp",), *, locked: bool = False
) -> list[Path]:
    """Remove temporaries of ``name`` left in ``parent`` by killed runs.

    Parameters
    ----------
    parent : Path
        The folder holding ``name``.
    name : str
        The target's file name.
    suffixes : tuple of str
        Which kinds of temporaries (``"tmp"``, ``"old"``).
    locked : bool, default False
        The caller holds the writer lock of ``name`` (:func:`dir_lock`): every matching
        temporary is then stale. Otherwise only those whose process is gone (same host) or
        older than :data:`STALE_AGE_S` are removed. Temporaries of shared-control 0.1
        (``.{name}.XXXXXXXX.tmp``, no pid in the name) are removed once older than
        :data:`STALE_AGE_S`.

    Returns
    -------
    list of Path
        What was removed.
    """
    pattern = _temp_pattern(name, suffixes)
    legacy = _legacy_pattern(name) if "tmp" in suffixes else None
    removed = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        m = pattern.fullmatch(entry.name)
        if m is None:
            if legacy is not None and legacy.fullmatch(entry.name):
                with contextlib.suppress(OSError):
                    if now - entry.stat(follow_symlinks=False).st_mtime >= STALE_AGE_S:
                        remove_path(Path(parent) / entry.name)
                        removed.append(Path(parent) / entry.name)
            continue
        if not locked:
            try:
                age = now - entry.stat(follow_symlinks=False).st_mtime
            except OSError:
                continue
            if _pid_alive(int(m.group(1))) and age < STALE_AGE_S:
                continue
        elif int(m.group(1)) == os.getpid():
            continue  # our own, still in use
        path = Path(parent) / entry.name
        remove_path(path)
        removed.append(path)
    return removed


@contextlib.contextmanager
def naming_errors(path: str | Path) -> Iterator[None]:
    """Give ``path`` to an ``OSError`` that names no file (``write``/``fsync`` on a full disk).

    A write or fsync failing with ``ENOSPC``, ``EDQUOT`` or ``EIO`` carries no file name, so
    the user would read "no space left on device" without knowing where.
    """
    try:
        yield
    except OSError as exc:
        if exc.filename is not None or exc.errno is None:
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc


def _refuse_link(path: Path) -> os.stat_result | None:
    """``lstat(path)``, refusing a symbolic link; None when nothing is there."""
    try:
        st = path.lstat()
    except FileNotFoundError:
        return None
    if stat.S_ISLNK(st.st_mode):
        raise OutputExistsError(f"{path}: is a symbolic link; refusing to write through it")
    return st


@contextlib.contextmanager
def atomic_writer(path: str | Path, *, overwrite: bool = True) -> Iterator[BinaryIO]:
    """Write one file atomically: yield a new temporary file, then rename it over ``path``.

    The temporary is created in ``path``'s folder with ``O_EXCL | O_NOFOLLOW`` and mode
    ``0o666 & ~umask``; on normal exit it is flushed, fsynced and renamed over ``path`` (the
    folder is fsynced too), so ``path`` holds either the old content or the new one. On an
    exception the temporary is removed. Temporaries of killed runs (dead process, or older than
    :data:`STALE_AGE_S`) are removed first.

    Parameters
    ----------
    path : str or Path
        The file to write. Its folder must exist.
    overwrite : bool, default True
        When False, an existing ``path`` raises :class:`OutputExistsError`.

    Yields
    ------
    BinaryIO
        Opened ``"w+b"`` (seekable and readable, as h5py needs).

    Raises
    ------
    OutputExistsError
        When ``path`` is a symbolic link or a folder (never written through), or exists and
        ``overwrite`` is False.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_writer(d / "report.md") as fh:
    ...     _ = fh.write(b"# Report\\n")
    >>> (d / "report.md").read_bytes()
    b'# Report\\n'
    """
    path = Path(path)
    st = _refuse_link(path)
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise OutputExistsError(f"{path}: is a folder, expected a file name")
        if not overwrite:
            raise OutputExistsError(f"{path}: exists (pass force to replace it)")
    parent = path.parent
    clean_stale(parent, path.name)
    with naming_errors(path):  # a full disk's error names the file
        dfd = os.open(parent, DIR_FLAGS)
        try:
            while True:
                tmp = temp_name(path.name)
                try:
                    fd = os.open(tmp, NEW_FILE_FLAGS, 0o666, dir_fd=dfd)
                    break
                except FileExistsError:
                    continue
            try:
                with os.fdopen(fd, "w+b") as fh:
                    yield fh
                    fh.flush()
                    os.fsync(fh.fileno())
                _refuse_link(path)
                os.replace(tmp, path.name, src_dir_fd=dfd, dst_dir_fd=dfd)
            except BaseException:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp, dir_fd=dfd)
                raise
            os.fsync(dfd)
        finally:
            os.close(dfd)


def atomic_write_bytes(path: str | Path, data: bytes, *, overwrite: bool = True) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_writer`)."""
    with atomic_writer(path, overwrite=overwrite) as fh:
        fh.write(data)


#: The writer locks this process holds: (device, inode of the parent, lock name) -> thread.
_HELD: dict[tuple[int, int, str], int] = {}


@contextlib.contextmanager
def dir_lock(parent: Path, name: str, *, blocking: bool = True) -> Iterator[bool]:
    """Hold the writer lock of ``parent / name`` (``flock`` on ``.{name}.lock`` in ``parent``).

    The lock file is created with ``O_NOFOLLOW`` and removed on release; a waiter that wakes up
    on a removed lock file retries on the new one, so at most one writer holds it. A thread
    that holds it may take it again (a save inside the caller's lock); the outer hold releases.

    Yields
    ------
    bool
        True when held; False only with ``blocking=False`` when another process holds it.
    """
    lock = f".{name}.lock"
    dfd = os.open(parent, DIR_FLAGS)
    fd = -1
    try:
        here = os.fstat(dfd)
        key = (here.st_dev, here.st_ino, lock)
        if _HELD.get(key) == threading.get_ident():
            # This thread holds it already (a save inside the caller's lock): a second flock
            # on a new fd of the same file would wait for ourselves.
            yield True
            return
        while True:
            try:
                fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666,
                             dir_fd=dfd)  # fmt: skip
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise OutputExistsError(
                        f"{parent / lock}: is a symbolic link; refusing to use it as a lock"
                    ) from None
                raise
            mine = os.fstat(fd)
            if not stat.S_ISREG(mine.st_mode):
                os.close(fd)
                fd = -1  # not ours to unlink or close again
                raise OutputExistsError(f"{parent / lock}: is not a regular file")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
            except BlockingIOError:
                os.close(fd)
                fd = -1
                yield False
                return
            try:
                now = os.stat(lock, dir_fd=dfd, follow_symlinks=False)
            except FileNotFoundError:
                now = None
            if now is not None and (now.st_dev, now.st_ino) == (mine.st_dev, mine.st_ino):
                break
            os.close(fd)  # the holder before us removed this lock file: take the new one
            fd = -1
        _HELD[key] = threading.get_ident()
        yield True
    finally:
        if fd >= 0:
            _HELD.pop(key, None)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(lock, dir_fd=dfd)
            os.close(fd)
        os.close(dfd)


# -- renames -----------------------------------------------------------------------------------

_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _renameat2():
    try:
        f = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    f.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    f.restype = ctypes.c_int
    return f


_RENAMEAT2 = _renameat2()


def _rename2(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2``; False when the system or file system does not offer it."""
    if _RENAMEAT2 is None:
        return False
    r = _RENAMEAT2(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags)
    if r == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(dst))


def rename_exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one step (Linux ``RENAME_EXCHANGE``); False if unsupported."""
    return _rename2(a, b, _RENAME_EXCHANGE)


def rename_noreplace(src: Path, dst: Path) -> None:
    """Rename ``src`` to ``dst``, failing with ``FileExistsError`` when ``dst`` exists."""
    if _rename2(src, dst, _RENAME_NOREPLACE):
        return
    if os.path.lexists(dst):  # fallback without the flag: a small race, under the writer lock
        raise FileExistsError(errno.EEXIST, "exists", str(dst))
    os.rename(src, dst)
