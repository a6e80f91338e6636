"""The saved-state directory: layout, atomic replace, verification and bounded reading.

Public names are re-exported (and documented) by :mod:`shared_control.state`; the layout is
described in ``docs/data-format.md``::

    DIR/manifest.json     {"format": "shared-control-state", "version": 2, "kind": ...,
                           "files": {name: {"sha256": hex, "bytes": int}}}
    DIR/meta.json         the estimator's JSON state
    DIR/arrays.npz        its arrays (uncompressed zip of .npy members, no pickle)
    DIR/provenance.json   optional: who made the state from what (filled by the caller)
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from shared_control.errors import ModelFormatError, OutputExistsError
from shared_control.state._atomic import (
    DIR_FLAGS,
    NEW_FILE_FLAGS,
    clean_stale,
    current_umask,
    dir_lock,
    list_temps,
    naming_errors,
    remove_path,
    rename_exchange,
    rename_noreplace,
    temp_name,
)
from shared_control.state._checks import StateDict
from shared_control.state._codecs import (
    MAX_ARRAYS,
    MAX_ARRAYS_FILE_BYTES,
    MAX_JSON_BYTES,
    MAX_MANIFEST_BYTES,
    MAX_PROVENANCE_BYTES,
    dump_json,
    parse_json,
    plain_array,
    read_npz,
    write_npz,
)
from shared_control.state._files import open_regular, read_regular

__all__ = [
    "FORMAT",
    "VERSION",
    "check_target",
    "load_state",
    "read_kind",
    "read_provenance",
    "save_state",
]

FORMAT = "shared-control-state"
#: Version 1 was the controller-only layout of shared-control 0.1 (not read any more).
VERSION = 2
_LEGACY = {"shared_control.control.SharedController": 1}

MANIFEST, META, ARRAYS, PROVENANCE = "manifest.json", "meta.json", "arrays.npz", "provenance.json"

_KIND = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,99}")
_HEX = re.compile(r"[0-9a-f]{64}")


# -- writing -------------------------------------------------------------------------------------


def _write_new(dfd: int, name: str, data: bytes | None = None,
               arrays: dict[str, np.ndarray] | None = None) -> dict[str, Any]:  # fmt: skip
    """Create ``name`` in the folder ``dfd`` (O_EXCL|O_NOFOLLOW), fsync; its manifest entry."""
    fd = os.open(name, NEW_FILE_FLAGS, 0o666, dir_fd=dfd)
    with os.fdopen(fd, "w+b") as fh:
        if arrays is not None:
            write_npz(fh, arrays)
        else:
            fh.write(data or b"")
        fh.flush()
        os.fsync(fh.fileno())
        fh.seek(0)
        h = hashlib.sha256()
        size = 0
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
            size += len(chunk)
    return {"sha256": h.hexdigest(), "bytes": size}


def _make_temp_dir(parent: Path, name: str) -> Path:
    while True:
        tmp = parent / temp_name(name)
        try:
            os.mkdir(tmp, 0o700)
            return tmp
        except FileExistsError:
            continue


def _is_our_state(path: Path) -> bool:
    """Whether ``path`` (a real folder) holds a manifest of a saved state, any version."""
    try:
        data = read_regular(path / MANIFEST, MAX_MANIFEST_BYTES, error=ModelFormatError,
                            nofollow=True)  # fmt: skip
    except (OSError, ModelFormatError):
        return False
    try:
        doc = parse_json(data, "manifest")
    except ModelFormatError:
        return False
    return doc.get("format") == FORMAT or doc.get("format") in _LEGACY


def _check_target(target: Path, force: bool) -> bool:
    """Refuse what save_state must not replace; True when ``target`` exists (to be replaced)."""
    try:
        st = target.lstat()
    except FileNotFoundError:
        return False
    if stat.S_ISLNK(st.st_mode):
        raise OutputExistsError(f"{target}: is a symbolic link; refusing to replace it or to "
                                "write through it")  # fmt: skip
    if not stat.S_ISDIR(st.st_mode):
        raise OutputExistsError(f"{target}: exists and is not a folder")
    if not any(os.scandir(target)):
        return True
    if not _is_our_state(target):
        raise OutputExistsError(
            f"{target}: is a folder of other files, not a saved shared-control state; choose "
            "another folder (it is not replaced even with force, to protect those files)"
        )
    if not force:
        raise OutputExistsError(f"{target}: holds a saved model; pass force=True (--force) to "
                                "replace it")  # fmt: skip
    return True


def check_target(directory: str | Path, *, force: bool = False) -> Path:
    """Check, before any work, that :func:`save_state` may write ``directory``.

    Raises :class:`OutputExistsError` for what save_state would refuse, and
    :class:`PermissionError`/:class:`NotADirectoryError` when the nearest existing parent
    cannot take a new folder. Nothing is created.
    """
    target = _target_path(directory)
    _check_target(target, force)
    parent = target.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise NotADirectoryError(f"{parent}: is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"{parent}: not writable")
    return target


def _target_path(directory: str | Path) -> Path:
    target = Path(directory)
    if target.name in ("", ".", ".."):
        target = Path(os.path.abspath(target))
    if not target.name:
        raise ValueError(f"cannot save a state as {directory!r}")
    return target


def _recover(parent: Path, name: str) -> None:
    """Under the writer lock: put back a model a killed swap left aside, drop temporaries."""
    target = parent / name
    if not os.path.lexists(target):
        backups = sorted(
            (p for p in list_temps(parent, name, "old") if p.is_dir() and not p.is_symlink()),
            key=lambda p: p.lstat().st_mtime,
        )
        for p in reversed(backups):
            if _is_our_state(p):
                os.rename(p, target)
                break
    clean_stale(parent, name, ("tmp", "old"), locked=True)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, DIR_FLAGS)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def save_state(
    directory: str | Path,
    meta: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    *,
    kind: str,
    force: bool = False,
    provenance: Mapping[str, Any] | None = None,
) -> Path:
    """Save an estimator's state as a folder, replacing any previous one atomically.

    The folder holds ``manifest.json`` (format, version, ``kind`` and the sha256 and size of
    every other file), ``meta.json``, ``arrays.npz`` (uncompressed ``.npy`` members, no pickle)
    and, when given, ``provenance.json``. Everything is written into a fresh hidden sibling
    folder (``.{name}.{pid}.{token}.tmp``, created by this call), fsynced, and swapped in with
    one ``renameat2(RENAME_EXCHANGE)``; where the file system lacks it, the old folder is
    renamed aside (``.old``) and the new one into place, and a kill between those two renames
    is repaired by the next save or load. So ``directory`` always holds the old state or the
    new one, never neither and never a mix. Concurrent writers are serialised by an ``flock``
    on ``.{name}.lock`` in the parent; temporaries of killed runs are removed under it.

    Nothing is written through a symbolic link: a link at ``directory`` is refused, and every
    file is created new (``O_EXCL | O_NOFOLLOW``) inside the folder this call made. Files get
    mode ``0o666 & ~umask`` and the folder ``0o777 & ~umask``.

    Parameters
    ----------
    directory : str or Path
        The state folder; missing parents are created.
    meta : dict
        JSON-able state (numpy scalars are converted; floats must be finite).
    arrays : dict of str to numpy.ndarray
        Plain numeric arrays; keys of letters, digits, ``_ . -`` and ``/`` between parts (a part
        does not start with a dot).
    kind : str
        What the state is (``"SharedController"``, ``"ReactiveRecall"``); checked on load.
    force : bool, default False
        Replace a state already saved there. Without it that raises OutputExistsError.
    provenance : dict, optional
        JSON-able record of how the state was made (package version, profile hash, data
        sha256, trial ids, parameters, date: filled by the caller), read by
        :func:`read_provenance`.

    Returns
    -------
    Path
        ``directory``.

    Raises
    ------
    OutputExistsError
        ``directory`` is a symbolic link, a file, a non-empty folder that is not a saved state
        (refused even with ``force``: those files are not ours to delete), or a saved state
        and ``force`` is False. An empty folder is replaced.
    ValueError
        ``meta``, ``arrays``, ``provenance`` or ``kind`` cannot be saved (named), or exceed
        the caps that :func:`load_state` enforces.
    OSError
        The file system refused (read-only, full, ...); the old state is then untouched.
    """
    if not isinstance(kind, str) or not _KIND.fullmatch(kind):
        raise ValueError(f"kind must be a name like 'SharedController', got {kind!r}")
    meta_bytes = dump_json(meta, "meta", MAX_JSON_BYTES)
    prov_bytes = None
    if provenance is not None:
        prov_bytes = dump_json(provenance, "provenance", MAX_PROVENANCE_BYTES)
    if not isinstance(arrays, Mapping):
        raise ValueError(f"arrays must be a dict, got {type(arrays).__name__}")
    plain = {k: plain_array(k, v) for k, v in arrays.items()}
    if len(plain) > MAX_ARRAYS:
        raise ValueError(f"{len(plain)} arrays, more than {MAX_ARRAYS}")
    target = _target_path(directory)
    parent = target.parent
    _check_target(target, force)  # early, clear refusal; checked again under the lock
    parent.mkdir(parents=True, exist_ok=True)
    with naming_errors(target), dir_lock(parent, target.name):
        _recover(parent, target.name)
        exists = _check_target(target, force)
        tmp = _make_temp_dir(parent, target.name)
        try:
            dfd = os.open(tmp, DIR_FLAGS | os.O_NOFOLLOW)
            try:
                files = {META: _write_new(dfd, META, meta_bytes),
                         ARRAYS: _write_new(dfd, ARRAYS, arrays=plain)}  # fmt: skip
                if prov_bytes is not None:
                    files[PROVENANCE] = _write_new(dfd, PROVENANCE, prov_bytes)
                manifest = {"format": FORMAT, "version": VERSION, "kind": kind, "files": files}
                _write_new(dfd, MANIFEST, dump_json(manifest, "manifest", MAX_MANIFEST_BYTES))
                os.fchmod(dfd, 0o777 & ~current_umask())
                os.fsync(dfd)
            finally:
                os.close(dfd)
            if not exists:
                rename_noreplace(tmp, target)
            elif rename_exchange(tmp, target):
                pass  # tmp now holds the old state
            else:
                # Without an atomic exchange: the old state is renamed aside first. A kill
                # between the two renames leaves only the backup; the next save or load puts it
                # back (_recover), so the folder never ends up with neither.
                backup = parent / temp_name(target.name, "old")
                os.rename(target, backup)
                os.rename(tmp, target)
                tmp = backup
            _fsync_dir(parent)
        finally:
            remove_path(tmp)
    return target


# -- reading -------------------------------------------------------------------------------------


def _open_member(dfd: int, name: str, where: str, cap: int, listed: int) -> Any:
    try:
        fd = open_regular(name, dir_fd=dfd, nofollow=True, label=f"{where}/{name}",
                          error=ModelFormatError)  # fmt: skip
    except FileNotFoundError:
        raise ModelFormatError(f"{where}/{name}: missing (listed in the manifest)") from None
    except OSError as exc:
        raise ModelFormatError(f"{where}/{name}: cannot open ({exc.strerror})") from None
    fh = os.fdopen(fd, "rb")
    st = os.fstat(fd)
    if st.st_size != listed:
        fh.close()
        raise ModelFormatError(f"{where}/{name}: {st.st_size} bytes, the manifest says {listed} "
                               "(truncated or modified)")  # fmt: skip
    if st.st_size > cap:
        fh.close()
        raise ModelFormatError(f"{where}/{name}: {st.st_size} bytes, more than the cap of {cap}")
    return fh


def _verified(fh: Any, name: str, where: str, digest: str) -> None:
    h = hashlib.sha256()
    for chunk in iter(lambda: fh.read(1 << 20), b""):
        h.update(chunk)
    if h.hexdigest() != digest:
        raise ModelFormatError(f"{where}/{name}: sha256 mismatch (modified or corrupted)")
    fh.seek(0)


def _read_manifest(dfd: int, where: str, kind: str | None) -> dict[str, Any]:
    try:
        fd = open_regular(MANIFEST, dir_fd=dfd, nofollow=True, label=f"{where}/{MANIFEST}",
                          error=ModelFormatError)  # fmt: skip
    except FileNotFoundError:
        raise ModelFormatError(f"{where}: no {MANIFEST}; not a saved shared-control state, or "
                               "the save was interrupted") from None  # fmt: skip
    except OSError as exc:
        raise ModelFormatError(f"{where}/{MANIFEST}: cannot open ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        data = fh.read(MAX_MANIFEST_BYTES + 1)
    if len(data) > MAX_MANIFEST_BYTES:
        raise ModelFormatError(f"{where}/{MANIFEST}: larger than {MAX_MANIFEST_BYTES} bytes")
    doc = parse_json(data, f"{where}/{MANIFEST}")
    fmt, version = doc.get("format"), doc.get("version")
    if fmt in _LEGACY:
        raise ModelFormatError(
            f"{where}: saved by shared-control 0.1 (format {fmt!r} version {version!r}); this "
            f"version reads state format version {VERSION} only: fit the model again"
        )
    if fmt != FORMAT:
        raise ModelFormatError(f"{where}/{MANIFEST}: format is {fmt!r}, expected {FORMAT!r}")
    if version != VERSION or isinstance(version, bool):
        raise ModelFormatError(f"{where}/{MANIFEST}: state format version {version!r} is not "
                               f"supported (this library reads version {VERSION})")  # fmt: skip
    extra = set(doc) - {"format", "version", "kind", "files"}
    if extra:
        raise ModelFormatError(f"{where}/{MANIFEST}: unknown field(s) {sorted(extra)}")
    got = doc.get("kind")
    if not isinstance(got, str):
        raise ModelFormatError(f"{where}/{MANIFEST}: 'kind' must be a string")
    if kind is not None and got != kind:
        raise ModelFormatError(f"{where}: holds a saved {got}, expected a {kind}")
    files = doc.get("files")
    if not isinstance(files, dict) or not {META, ARRAYS} <= set(files) or not set(files) <= {
        META, ARRAYS, PROVENANCE,
    }:  # fmt: skip
        raise ModelFormatError(f"{where}/{MANIFEST}: 'files' must list {META} and {ARRAYS} "
                               f"(and optionally {PROVENANCE})")  # fmt: skip
    for name, entry in files.items():
        if (
            not isinstance(entry, dict)
            or set(entry) != {"sha256", "bytes"}
            or not isinstance(entry["sha256"], str)
            or not _HEX.fullmatch(entry["sha256"])
            or not isinstance(entry["bytes"], int)
            or isinstance(entry["bytes"], bool)
            or entry["bytes"] < 0
        ):
            raise ModelFormatError(f"{where}/{MANIFEST}: bad entry for {name}")
    present = set(os.listdir(dfd))
    for name in sorted(present - set(files) - {MANIFEST}):
        raise ModelFormatError(f"{where}/{name}: unexpected file (not in the manifest)")
    return doc


def _read_json_member(dfd: int, name: str, where: str, entry: dict, cap: int) -> dict:
    with _open_member(dfd, name, where, cap, entry["bytes"]) as fh:
        data = fh.read(cap + 1)
    if hashlib.sha256(data).hexdigest() != entry["sha256"]:
        raise ModelFormatError(f"{where}/{name}: sha256 mismatch (modified or corrupted)")
    return parse_json(data, f"{where}/{name}")


def _read_dir(dfd: int, where: str, kind: str | None, *, arrays: bool = True) -> tuple:
    doc = _read_manifest(dfd, where, kind)
    files = doc["files"]
    meta = _read_json_member(dfd, META, where, files[META], MAX_JSON_BYTES)
    prov = None
    if PROVENANCE in files:
        prov = _read_json_member(dfd, PROVENANCE, where, files[PROVENANCE],
                                 MAX_PROVENANCE_BYTES)  # fmt: skip
    out: dict[str, np.ndarray] = {}
    if arrays:
        entry = files[ARRAYS]
        with _open_member(dfd, ARRAYS, where, MAX_ARRAYS_FILE_BYTES, entry["bytes"]) as fh:
            _verified(fh, ARRAYS, where, entry["sha256"])
            out = read_npz(fh, f"{where}/{ARRAYS}")
    return doc, meta, out, prov


def _read_with_retry(directory: str | Path, kind: str | None, *, arrays: bool = True) -> tuple:
    target = Path(directory)
    where = str(target)
    if not os.path.lexists(target):
        target = _recover_for_load(target)
    for attempt in range(3):
        try:
            dfd = os.open(target, DIR_FLAGS)
        except FileNotFoundError:
            raise ModelFormatError(f"{where}: no such folder") from None
        except NotADirectoryError:
            raise ModelFormatError(f"{where}: not a folder (expected a saved state)") from None
        except OSError as exc:
            raise ModelFormatError(f"{where}: cannot open ({exc.strerror})") from None
        try:
            return _read_dir(dfd, where, kind, arrays=arrays)
        except ModelFormatError:
            # A writer may have swapped a new state in while we read the old one.
            mine = os.fstat(dfd)
            try:
                now = os.stat(target)
            except OSError:
                now = None
            if attempt == 2 or now is None or (now.st_dev, now.st_ino) == (
                mine.st_dev, mine.st_ino,
            ):  # fmt: skip
                raise
        finally:
            os.close(dfd)
    raise AssertionError("unreachable")


def _recover_for_load(target: Path) -> Path:
    """A missing folder with a backup beside it: a killed swap; put the backup back.

    Returns the path to read: ``target``, or the backup itself when the parent is read-only.
    """
    parent, name = target.parent, target.name
    if not list_temps(parent, name, "old"):
        return target
    with contextlib.suppress(OSError), dir_lock(parent, name):
        _recover(parent, name)
    if os.path.lexists(target):
        return target
    backups = [p for p in list_temps(parent, name, "old") if _is_our_state(p)]
    return max(backups, key=lambda p: p.lstat().st_mtime) if backups else target


def load_state(
    directory: str | Path, *, kind: str
) -> tuple[StateDict, StateDict]:
    """Verify a saved state folder and return its ``(meta, arrays)``.

    The manifest is checked before anything is parsed: a missing, extra, truncated or modified
    file raises :class:`ModelFormatError` naming it. Then sizes are bounded before reading:
    JSON files by :data:`MAX_JSON_BYTES` and :data:`MAX_JSON_DEPTH`, arrays by the ``.npy``
    header of each zip member (:data:`MAX_ARRAY_BYTES`; compressed members are refused, so a
    load never allocates more than the file holds). Nothing is unpickled.

    When the folder is missing but a backup of a killed replace sits beside it
    (``.{name}.{pid}.{token}.old``), it is put back first (or read in place when the parent is
    read-only). A state replaced by another process while being read is read again.

    Parameters
    ----------
    directory : str or Path
        A folder written by :func:`save_state` (it may be a symbolic link: reading is safe).
    kind : str
        The kind passed to :func:`save_state`; another kind raises ModelFormatError.

    Returns
    -------
    meta : StateDict
        The JSON state (a dict whose ``origin`` is ``directory``, for error messages).
    arrays : StateDict
        The arrays, keyed as saved.

    Raises
    ------
    ModelFormatError
        Naming the folder and the file: not a state, an earlier format version (no silent
        migration: fit again), another kind, or anything damaged.
    """
    _, meta, arrays, _ = _read_with_retry(directory, kind)
    origin = str(directory)
    return StateDict(meta, origin=origin), StateDict(arrays, origin=origin)


def read_provenance(directory: str | Path) -> dict[str, Any]:
    """The provenance dict stored by :func:`save_state` (``{}`` when none was given).

    The manifest and the provenance file's checksum are verified (not the arrays).

    Raises
    ------
    ModelFormatError
        As :func:`load_state`.
    """
    _, _, _, prov = _read_with_retry(directory, None, arrays=False)
    return {} if prov is None else prov


def read_kind(directory: str | Path) -> str:
    """The ``kind`` of a saved state, from its verified manifest."""
    doc, _, _, _ = _read_with_retry(directory, None, arrays=False)
    return str(doc["kind"])
