"""The bounded codecs of a saved state's files: JSON (``meta``, ``provenance``, the manifest)
and the ``.npz`` of arrays, with the size caps both sides enforce.

Writing refuses what loading would refuse; loading checks every size before allocating it.
The public caps are re-exported by :mod:`shared_control.state`.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from collections.abc import Mapping
from typing import Any

import numpy as np

from shared_control.errors import ModelFormatError

__all__ = [
    "MAX_ARRAYS",
    "MAX_ARRAYS_FILE_BYTES",
    "MAX_ARRAY_BYTES",
    "MAX_JSON_BYTES",
    "MAX_JSON_DEPTH",
    "MAX_MANIFEST_BYTES",
    "MAX_PROVENANCE_BYTES",
    "dump_json",
    "parse_json",
    "plain_array",
    "read_npz",
    "write_npz",
]

#: Caps checked on save and before reading on load.
MAX_MANIFEST_BYTES = 64 * 1024
MAX_JSON_BYTES = 64 * 2**20
MAX_PROVENANCE_BYTES = 2**20
MAX_JSON_DEPTH = 64
MAX_ARRAYS = 4096
MAX_ARRAY_BYTES = 2 * 2**30
MAX_ARRAYS_FILE_BYTES = 4 * 2**30

_KEY = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*(/[A-Za-z0-9_-][A-Za-z0-9_.-]*)*")
_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"', re.S)


# -- JSON ----------------------------------------------------------------------------------------


def _json_default(value: Any) -> Any:
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    raise TypeError(f"{type(value).__name__} is not JSON-able")


def dump_json(obj: Any, what: str, cap: int) -> bytes:
    if not isinstance(obj, Mapping):
        raise ValueError(f"{what} must be a dict, got {type(obj).__name__}")
    try:
        text = json.dumps(obj, indent=1, sort_keys=True, allow_nan=False, default=_json_default)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} is not JSON-able (str, int, float, bool, None, list, dict; "
                         f"finite floats): {exc}") from None  # fmt: skip
    except RecursionError:
        raise ValueError(f"{what} is nested too deeply") from None
    data = text.encode("utf-8")
    if len(data) > cap:
        raise ValueError(f"{what} is {len(data)} bytes as JSON, more than the cap of {cap}")
    depth = _json_depth(data)
    if depth > MAX_JSON_DEPTH:
        raise ValueError(f"{what} is nested {depth} deep, more than {MAX_JSON_DEPTH}")
    return data


def _json_depth(data: bytes) -> int:
    """Bracket nesting depth of a JSON text, without parsing it (strings ignored)."""
    text = _STRINGS.sub("", data.decode("utf-8", "replace"))
    b = np.frombuffer(text.encode("utf-8"), np.uint8)
    if not b.size:
        return 0
    step = ((b == 0x5B) | (b == 0x7B)).astype(np.int64) - ((b == 0x5D) | (b == 0x7D))
    return int(np.cumsum(step).max(initial=0))


def _no_constants(name: str) -> Any:
    raise ValueError(f"{name} is not allowed (finite numbers only)")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def parse_json(data: bytes, where: str) -> dict[str, Any]:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ModelFormatError(f"{where}: not UTF-8 text ({exc})") from None
    depth = _json_depth(data)
    if depth > MAX_JSON_DEPTH:
        raise ModelFormatError(f"{where}: JSON nested {depth} deep (the cap is {MAX_JSON_DEPTH})")
    try:
        obj = json.loads(text, parse_constant=_no_constants, object_pairs_hook=_unique_keys)
    except (ValueError, RecursionError) as exc:
        raise ModelFormatError(f"{where}: not valid JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise ModelFormatError(f"{where}: must be a JSON object, got {type(obj).__name__}")
    return obj


# -- arrays --------------------------------------------------------------------------------------


def plain_array(key: str, value: Any) -> np.ndarray:
    if not isinstance(key, str) or len(key) > 200 or not _KEY.fullmatch(key):
        raise ValueError(f"array key {key!r}: use letters, digits, '_', '.', '-' and '/' between "
                         "parts (at most 200 characters)")  # fmt: skip
    if not isinstance(value, np.ndarray):
        raise ValueError(f"array {key!r}: must be a numpy array, got {type(value).__name__}")
    dt = value.dtype
    if dt.kind not in "biufc" or dt.names is not None or dt.subdtype is not None:
        raise ValueError(f"array {key!r}: dtype {dt} cannot be saved (plain numbers only)")
    if value.nbytes > MAX_ARRAY_BYTES:
        raise ValueError(f"array {key!r}: {value.nbytes} bytes, more than {MAX_ARRAY_BYTES}")
    return value


def write_npz(fh: io.BufferedIOBase, arrays: dict[str, np.ndarray]) -> None:
    with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for key, a in arrays.items():
            with zf.open(key + ".npy", "w", force_zip64=True) as m:
                np.lib.format.write_array(m, a, allow_pickle=False)


def _read_exact(m: Any, n: int, where: str) -> bytearray:
    buf = bytearray(n)
    view = memoryview(buf)
    pos = 0
    while pos < n:
        chunk = m.read(min(1 << 24, n - pos))
        if not chunk:
            raise ModelFormatError(f"{where}: truncated data")
        view[pos : pos + len(chunk)] = chunk
        pos += len(chunk)
    return buf


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, where: str) -> np.ndarray:
    fmt = np.lib.format
    with zf.open(info) as m:
        try:
            version = fmt.read_magic(m)
            if version == (1, 0):
                shape, fortran, dtype = fmt.read_array_header_1_0(m)
            elif version == (2, 0):
                shape, fortran, dtype = fmt.read_array_header_2_0(m)
            else:
                raise ValueError(f"unsupported .npy version {version}")
        except ValueError as exc:
            raise ModelFormatError(f"{where}: bad .npy header ({exc})") from None
        if dtype.kind not in "biufc" or dtype.names is not None or dtype.subdtype is not None:
            raise ModelFormatError(f"{where}: dtype {dtype} is not a plain numeric dtype")
        if not all(isinstance(s, int) and s >= 0 for s in shape):
            raise ModelFormatError(f"{where}: bad shape {shape!r}")
        n_bytes = int(np.prod(shape, dtype=np.float64)) * dtype.itemsize
        header = m.tell()
        if n_bytes > MAX_ARRAY_BYTES:
            raise ModelFormatError(f"{where}: declares shape {shape} ({n_bytes} bytes), more "
                                   f"than the cap of {MAX_ARRAY_BYTES} bytes")  # fmt: skip
        if header + n_bytes != info.file_size:
            raise ModelFormatError(f"{where}: declares shape {shape} ({n_bytes} bytes) but the "
                                   f"member holds {info.file_size - header}")  # fmt: skip
        buf = _read_exact(m, n_bytes, where)
        if m.read(1):
            raise ModelFormatError(f"{where}: data after the array")
    a = np.frombuffer(buf, dtype=dtype).reshape(shape, order="F" if fortran else "C")
    if not dtype.isnative:
        a = a.astype(dtype.newbyteorder("="))
    return a


def read_npz(fh: Any, where: str) -> dict[str, np.ndarray]:
    try:
        zf = zipfile.ZipFile(fh, "r")
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ModelFormatError(f"{where}: not a zip of .npy arrays ({exc})") from None
    arrays: dict[str, np.ndarray] = {}
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_ARRAYS:
            raise ModelFormatError(f"{where}: {len(infos)} members, more than {MAX_ARRAYS}")
        total = 0
        for info in infos:
            name = info.filename
            key = name[:-4] if name.endswith(".npy") else ""
            w = f"{where}: member {name!r}"
            if not key or not _KEY.fullmatch(key) or key in arrays:
                raise ModelFormatError(f"{w}: unexpected or duplicate member name")
            if info.compress_type != zipfile.ZIP_STORED or info.compress_size != info.file_size:
                raise ModelFormatError(f"{w}: compressed members are not accepted (a saved "
                                       "state is an uncompressed zip)")  # fmt: skip
            total += info.file_size
            if total > MAX_ARRAYS_FILE_BYTES:
                raise ModelFormatError(f"{where}: more than {MAX_ARRAYS_FILE_BYTES} bytes")
            try:
                arrays[key] = _read_member(zf, info, w)
            except (zipfile.BadZipFile, OSError, EOFError) as exc:
                raise ModelFormatError(f"{w}: unreadable ({exc})") from None
    return arrays
