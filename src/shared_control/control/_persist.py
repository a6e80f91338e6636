"""Saving a fitted controller as a directory of JSON + ``.npz`` files, without pickle.

Layout of a saved directory::

    manifest.json     {"format", "version", "files": {name: {"sha256", "bytes"}}}
    controller.json   controller parameters, the profile (Profile.to_dict) and each layer's
                      JSON state
    arrays.npz        every numeric array of the layers, keyed "<layer>/<name>"
                      (np.savez, read back with allow_pickle=False)

The manifest is checked first: a missing, extra, truncated or modified file gives a
:class:`~shared_control.errors.ModelFormatError` naming it, before anything is parsed.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from shared_control.errors import ModelFormatError

__all__ = ["FORMAT", "VERSION", "read_dir", "write_dir"]

FORMAT = "shared_control.control.SharedController"
VERSION = 1
_MANIFEST = "manifest.json"
_JSON = "controller.json"
_ARRAYS = "arrays.npz"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _check_array(key: str, a: Any) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype == object:
        raise ValueError(f"array {key!r} has dtype object, which cannot be saved without pickle")
    return a


def write_dir(directory: str | Path, state: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write ``state`` (JSON-able) and ``arrays`` into ``directory`` with a manifest.

    The files are written first and the manifest last, so an interrupted save never leaves a
    directory that loads.
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    manifest_path = d / _MANIFEST
    if manifest_path.exists():
        manifest_path.unlink()
    doc = {"format": FORMAT, "version": VERSION, **state}
    (d / _JSON).write_text(json.dumps(doc, indent=1, sort_keys=True, allow_nan=False),
                           encoding="utf-8")
    checked = {k: _check_array(k, v) for k, v in arrays.items()}
    with open(d / _ARRAYS, "wb") as fh:
        np.savez(fh, **checked)
    files = {name: {"sha256": _sha256(d / name), "bytes": os.path.getsize(d / name)}
             for name in (_JSON, _ARRAYS)}
    tmp = d / (_MANIFEST + ".tmp")
    tmp.write_text(json.dumps({"format": FORMAT, "version": VERSION, "files": files}, indent=1),
                   encoding="utf-8")
    tmp.replace(manifest_path)
    return d


def read_dir(directory: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Verify the manifest of ``directory`` and return ``(state, arrays)``.

    Raises
    ------
    ModelFormatError
        Naming the directory and the file when anything is missing, truncated, modified or
        malformed.
    """
    d = Path(directory)
    where = str(d)
    if not d.is_dir():
        raise ModelFormatError(f"{where}: not a directory (expected a saved SharedController)")
    mpath = d / _MANIFEST
    if not mpath.is_file():
        raise ModelFormatError(f"{where}: no {_MANIFEST}; not a saved SharedController, or the "
                               "save was interrupted")
    try:
        manifest = json.loads(mpath.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFormatError(f"{where}/{_MANIFEST}: unreadable JSON: {exc}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ModelFormatError(f"{where}/{_MANIFEST}: format is not {FORMAT!r}")
    if manifest.get("version") != VERSION:
        raise ModelFormatError(
            f"{where}/{_MANIFEST}: unsupported version {manifest.get('version')!r} "
            f"(this library reads version {VERSION})"
        )
    files = manifest.get("files")
    if not isinstance(files, dict) or set(files) != {_JSON, _ARRAYS}:
        raise ModelFormatError(f"{where}/{_MANIFEST}: 'files' must list {_JSON} and {_ARRAYS}")
    for name, meta in files.items():
        p = d / name
        if not p.is_file():
            raise ModelFormatError(f"{where}/{name}: missing (listed in the manifest)")
        if not isinstance(meta, dict) or not isinstance(meta.get("sha256"), str):
            raise ModelFormatError(f"{where}/{_MANIFEST}: bad entry for {name}")
        size = os.path.getsize(p)
        if size != meta.get("bytes"):
            raise ModelFormatError(
                f"{where}/{name}: {size} bytes, the manifest says {meta.get('bytes')} "
                "(truncated or modified)"
            )
        if _sha256(p) != meta["sha256"]:
            raise ModelFormatError(f"{where}/{name}: sha256 mismatch (modified or corrupted)")
    try:
        state = json.loads((d / _JSON).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFormatError(f"{where}/{_JSON}: unreadable JSON: {exc}") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ModelFormatError(f"{where}/{_JSON}: format is not {FORMAT!r}")
    try:
        with np.load(d / _ARRAYS, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError) as exc:
        raise ModelFormatError(f"{where}/{_ARRAYS}: cannot read arrays: {exc}") from None
    return state, arrays
