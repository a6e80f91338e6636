"""File formats: datasets in HDF5 (``docs/data-format.md``) and sequence corpora in JSON Lines.

Files from users are untrusted: nothing here unpickles, every string is read as UTF-8 text, the
sizes a file declares are checked before anything is read, and any problem raises
:class:`~shared_control.errors.DataFormatError` naming the file, the trial and the field.

This module knows the file layout only; :class:`~shared_control.data.Dataset` and
:class:`~shared_control.data.Trial` (which import it, never the other way round) turn the raw
records into validated objects. Files are written with
:func:`shared_control.state.atomic_writer` (a new temporary in the same folder, never through a
symbolic link, mode from the umask, renamed into place).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, NamedTuple

import h5py
import numpy as np

from shared_control.data._profile import Profile
from shared_control.errors import DataFormatError, ProfileError, SharedControlError
from shared_control.state import atomic_writer, hdf5_members, open_hdf5, open_regular

__all__ = [
    "DECLARED_RATIO",
    "DECLARED_SLACK_BYTES",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "MAX_LINE_BYTES",
    "RawDataset",
    "RawTrial",
    "load_sequences",
    "read_dataset_file",
    "save_sequences",
    "write_dataset_file",
]

FORMAT_NAME = "shared-control-dataset"
FORMAT_VERSION = 1

#: A dataset file may declare at most ``DECLARED_RATIO * file size + DECLARED_SLACK_BYTES``
#: bytes of arrays in total (checked before reading): compressed EMG shrinks 1-3x, so only a
#: damaged or hostile file (a "compression bomb") reaches this.
DECLARED_RATIO = 64
DECLARED_SLACK_BYTES = 16 * 2**20
#: Longest line of a sequence corpus (JSON Lines), in bytes.
MAX_LINE_BYTES = 2**20

_FRAME_FIELDS = ("emg", "acc", "subtask", "segment", "force_state", "last_rep")
_RAW_FIELDS = ("raw_emg", "raw_acc")
_STRING_FIELDS = ("subtask", "force_state")
_ROOT_ATTRS = frozenset({"format", "format_version", "sha256"})
_TRIAL_ATTRS = frozenset({"subject", "adl", "trial", "frame_rate_hz", "raw_rate_hz", "sha256"})


def _utf8(encoded: bytes | list[bytes]) -> np.ndarray:
    """Fixed-length UTF-8 strings (h5py writes them only from an array of its own dtype)."""
    items = [encoded] if isinstance(encoded, bytes) else encoded
    width = max((len(e) for e in items), default=1) or 1
    return np.array(encoded, dtype=h5py.string_dtype("utf-8", width))


def _put_text(obj: Any, key: str, text: str) -> None:
    """Store a text attribute as fixed-length UTF-8."""
    obj.attrs.create(key, _utf8(text.encode("utf-8")))


def _put_text_dataset(obj: Any, key: str, text: str) -> None:
    """Store a scalar fixed-length UTF-8 text dataset."""
    obj.create_dataset(key, data=_utf8(text.encode("utf-8")))


def _fixed_strings(values: np.ndarray) -> np.ndarray:
    """Labels as fixed-length UTF-8 strings.

    Variable-length strings live on a global heap; a damaged heap reference makes HDF5 read for
    seconds before failing, while fixed-length strings are plain bounded bytes.
    """
    return _utf8([v.encode("utf-8") for v in values.tolist()])


def _digest_trial(attrs: dict[str, Any], arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over a trial's attributes and arrays in a fixed canonical encoding.

    Stored as the group attribute ``sha256`` so that a flipped byte in the data region, which
    HDF5 itself would read back without complaint, is detected on load.
    """
    h = hashlib.sha256()
    for key in ("subject", "adl", "trial", "frame_rate_hz", "raw_rate_hz"):
        if key in attrs:
            h.update(f"{key}={attrs[key]!r};".encode())
    for key in (*_FRAME_FIELDS, *_RAW_FIELDS):
        if key not in arrays:
            continue
        a = arrays[key]
        h.update(f"{key}:{a.shape}:".encode())
        if key in _STRING_FIELDS:
            h.update("\x00".join(a.tolist()).encode("utf-8"))
        elif key == "last_rep":
            h.update(a.astype(np.uint8).tobytes())
        elif key == "segment":
            h.update(a.astype("<i8").tobytes())
        else:
            h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    return h.hexdigest()


def _digest_root(profile_json: str, meta_json: str, names: list[str]) -> str:
    h = hashlib.sha256()
    for part in (profile_json, meta_json, *names):
        h.update(part.encode("utf-8"))
        h.update(b"\x00")
    return h.hexdigest()


class RawTrial(NamedTuple):
    """One trial as read from a file: its attributes and arrays, not yet validated."""

    name: str
    where: str
    attrs: dict[str, Any]
    arrays: dict[str, np.ndarray]


class RawDataset(NamedTuple):
    """A dataset file's content: the embedded profile, meta and the raw trials."""

    profile: Profile | None
    meta: dict[str, Any]
    trials: list[RawTrial]


def write_dataset_file(
    path: str | Path,
    trials: Iterable[Any],
    profile: Profile | None,
    meta: dict[str, Any],
    *,
    overwrite: bool = True,
) -> None:
    """Write trials to ``path`` in the HDF5 layout of ``docs/data-format.md``, atomically.

    ``trials`` are :class:`~shared_control.data.Trial` objects (read by attribute). The file is
    written through :func:`shared_control.state.atomic_writer`: ``path`` keeps its old content
    until the new file is complete, a symbolic link at ``path`` is refused, and temporaries of
    killed runs are removed.

    Raises
    ------
    OutputExistsError
        ``path`` is a symbolic link or a folder, or exists and ``overwrite`` is False.
    """
    path = Path(path)
    profile_json = "" if profile is None else json.dumps(profile.to_dict())
    meta_json = json.dumps(meta, allow_nan=False)
    with atomic_writer(path, overwrite=overwrite) as fh, h5py.File(fh, "w") as f:
        _write(f, trials, profile_json, meta_json)


def _write(f: Any, trials: Iterable[Any], profile_json: str, meta_json: str) -> None:
    _put_text(f, "format", FORMAT_NAME)
    f.attrs["format_version"] = np.int64(FORMAT_VERSION)
    # Datasets, not attributes: attributes are limited to 64 KiB in the default layout.
    if profile_json:
        _put_text_dataset(f, "profile_json", profile_json)
    _put_text_dataset(f, "meta_json", meta_json)
    group = f.create_group("trials")
    names = []
    for i, t in enumerate(trials):
        name = f"{i:05d}"
        names.append(name)
        g = group.create_group(name)
        attrs: dict[str, Any] = {
            "subject": t.subject,
            "adl": t.adl,
            "trial": t.trial,
            "frame_rate_hz": t.frame_rate_hz,
        }
        if t.raw_rate_hz is not None:
            attrs["raw_rate_hz"] = t.raw_rate_hz
        arrays = {key: getattr(t, key) for key in _FRAME_FIELDS}
        for key in _RAW_FIELDS:
            if getattr(t, key) is not None:
                arrays[key] = getattr(t, key)
        for key, value in attrs.items():
            if isinstance(value, str):
                _put_text(g, key, value)
            else:
                g.attrs[key] = value
        _put_text(g, "sha256", _digest_trial(attrs, arrays))
        for key, a in arrays.items():
            if key in _STRING_FIELDS:
                g.create_dataset(key, data=_fixed_strings(a))
            elif key == "last_rep":
                g.create_dataset(key, data=a.astype(np.uint8))
            elif key == "segment":
                g.create_dataset(key, data=a.astype(np.int64))
            else:
                g.create_dataset(key, data=a.astype(np.float64))
    _put_text(f, "sha256", _digest_root(profile_json, meta_json, names))


class _Reader:
    """Reads one file, turning every low-level failure into a located DataFormatError."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.file_size = 0

    def check_size(self, ds: Any, where: str) -> None:
        """Refuse datasets whose declared size cannot be backed by the file.

        A damaged header can declare a huge shape; reading it would allocate gigabytes before
        HDF5 notices. Contiguous data must fit in the file; filtered (compressed) chunked data
        is allowed a generous compression ratio.
        """
        n_bytes = int(np.prod(ds.shape, dtype=np.float64)) * ds.dtype.itemsize
        limit = self.file_size if ds.chunks is None else 1000 * self.file_size + 2**20
        if n_bytes > limit:
            raise self.fail(
                where,
                f"declares shape {ds.shape} ({n_bytes} bytes), more than the file can hold "
                f"({self.file_size} bytes): truncated or corrupt",
            )

    def fail(self, where: str, message: str) -> DataFormatError:
        return DataFormatError(f"{self.path}: {where}: {message}")

    def members(self, group: Any) -> dict[str, Any]:
        """A group's members; links out of place, virtual and external datasets refused."""
        return hdf5_members(group, str(self.path), error=DataFormatError)

    def text_attr(self, obj: Any, key: str, where: str, required: bool = True) -> str | None:
        if key not in obj.attrs:
            if required:
                raise self.fail(where, f"missing attribute {key!r}")
            return None
        value = obj.attrs[key]
        if isinstance(value, bytes):
            try:
                value = value.decode("utf-8")
            except UnicodeDecodeError:
                raise self.fail(where, f"attribute {key!r} is not UTF-8 text") from None
        if not isinstance(value, str):
            got = type(value).__name__
            raise self.fail(where, f"attribute {key!r} must be a string, got {got}")
        return value

    def no_unknown_attrs(self, obj: Any, where: str, allowed: frozenset[str]) -> None:
        # Strict, like unknown datasets: a misspelt (or damaged) attribute name must not be
        # silently ignored; extra information belongs in meta_json.
        for key in obj.attrs:
            if key not in allowed:
                raise self.fail(where, f"unknown attribute {key!r} (allowed: {sorted(allowed)})")

    def text_dataset(self, root: dict[str, Any], key: str) -> str | None:
        """An optional scalar UTF-8 text dataset at the root (``root``: its members)."""
        if key not in root:
            return None
        ds = root[key]
        if not isinstance(ds, h5py.Dataset) or ds.shape != ():
            raise self.fail(key, "must be a scalar string dataset")
        if h5py.check_string_dtype(ds.dtype) is None:
            raise self.fail(key, f"must hold UTF-8 text, got dtype {ds.dtype}")
        self.check_size(ds, key)
        value = ds[()]
        if isinstance(value, bytes):
            try:
                value = value.decode("utf-8")
            except UnicodeDecodeError:
                raise self.fail(key, "is not UTF-8 text") from None
        if not isinstance(value, str):
            raise self.fail(key, f"must be text, got {type(value).__name__}")
        return value

    def number_attr(self, obj: Any, key: str, where: str, kinds: str) -> Any:
        if key not in obj.attrs:
            raise self.fail(where, f"missing attribute {key!r}")
        value = obj.attrs[key]
        arr = np.asarray(value)
        if arr.shape != () or arr.dtype.kind not in kinds:
            raise self.fail(where, f"attribute {key!r} must be a scalar number, got {value!r}")
        return arr.item()

    def array(self, g: dict[str, Any], key: str, where: str) -> np.ndarray:
        if key not in g:
            raise self.fail(where, f"missing dataset {key!r}")
        ds = g[key]
        if not isinstance(ds, h5py.Dataset):
            raise self.fail(f"{where}.{key}", "must be a dataset, not a group")
        self.check_size(ds, f"{where}.{key}")
        if key in _STRING_FIELDS:
            if h5py.check_string_dtype(ds.dtype) is None:
                raise self.fail(f"{where}.{key}", f"must hold UTF-8 strings, got dtype {ds.dtype}")
            if ds.ndim != 1:
                raise self.fail(f"{where}.{key}", f"must be 1-D, got shape {ds.shape}")
            try:
                # asstr() decodes each element as text; nothing is unpickled.
                values = ds.asstr("utf-8", "strict")[()]
            except UnicodeDecodeError:
                raise self.fail(f"{where}.{key}", "labels are not valid UTF-8") from None
            return np.asarray(values.tolist(), dtype=str) if len(values) else np.empty(0, "<U1")
        kind = ds.dtype.kind
        allowed = {"segment": "iu", "last_rep": "biu"}.get(key, "iuf")
        if kind not in allowed or ds.dtype.names is not None or ds.dtype.subdtype is not None:
            raise self.fail(f"{where}.{key}", f"wrong dtype {ds.dtype}")
        return ds[()]

    def trial(self, g: Any, members: dict[str, Any], name: str) -> RawTrial:
        where = f"trial {name}"
        subject = self.text_attr(g, "subject", where)
        adl = self.text_attr(g, "adl", where)
        number = self.number_attr(g, "trial", where, "iu")
        where = f"trial {subject}/{adl}/{number} (group /trials/{name})"
        self.no_unknown_attrs(g, where, _TRIAL_ATTRS)
        attrs: dict[str, Any] = {
            "subject": subject,
            "adl": adl,
            "trial": number,
            "frame_rate_hz": self.number_attr(g, "frame_rate_hz", where, "iuf"),
        }
        if "raw_rate_hz" in g.attrs:
            attrs["raw_rate_hz"] = self.number_attr(g, "raw_rate_hz", where, "iuf")
        # Compare declared lengths before reading anything, so a damaged length fails fast.
        lengths = {}
        for key in _FRAME_FIELDS:
            if key not in members:
                raise self.fail(where, f"missing dataset {key!r}")
            if not isinstance(members[key], h5py.Dataset):
                raise self.fail(f"{where}.{key}", "must be a dataset, not a group")
            shape = members[key].shape
            lengths[key] = shape[0] if shape else None
        if len(set(lengths.values())) != 1:
            got = ", ".join(f"{k}={v}" for k, v in lengths.items())
            raise self.fail(where, f"per-frame datasets differ in length ({got})")
        for key in members:
            if key not in _FRAME_FIELDS and key not in _RAW_FIELDS:
                raise self.fail(where, f"unknown dataset {key!r}")
        arrays = {key: self.array(members, key, where) for key in _FRAME_FIELDS}
        for key in _RAW_FIELDS:
            if key in members:
                arrays[key] = self.array(members, key, where)
        digest = self.text_attr(g, "sha256", where, required=False)
        if digest is not None:
            try:
                ok = _digest_trial(attrs, arrays) == digest
            except (TypeError, ValueError, UnicodeError):
                ok = False
            if not ok:
                raise self.fail(where, "checksum mismatch: the file is corrupt or was edited")
        return RawTrial(name, where, attrs, arrays)

    def declared_bytes(self, groups: dict[str, dict[str, Any]]) -> None:
        """Refuse a file whose arrays declare, in total, far more than it can hold."""
        total = 0
        limit = DECLARED_RATIO * self.file_size + DECLARED_SLACK_BYTES
        for members in groups.values():
            for ds in members.values():
                if isinstance(ds, h5py.Dataset):
                    total += int(np.prod(ds.shape, dtype=np.float64)) * ds.dtype.itemsize
            if total > limit:
                raise self.fail(
                    "/trials",
                    f"the arrays declare more than {total} bytes in a file of "
                    f"{self.file_size} bytes (more than {DECLARED_RATIO}x its size + "
                    f"{DECLARED_SLACK_BYTES >> 20} MiB): corrupt, or a compression bomb",
                )

    def read(self) -> RawDataset:
        with contextlib.ExitStack() as stack:
            try:
                f, self.file_size = stack.enter_context(open_hdf5(self.path,
                                                                  error=DataFormatError))
            except FileNotFoundError:
                raise DataFormatError(f"{self.path}: no such file") from None
            except OSError as exc:
                raise DataFormatError(f"{self.path}: cannot read: {exc.strerror or exc}"
                                      ) from None
            return self._read(f)

    def _read(self, f: Any) -> RawDataset:
        fmt = self.text_attr(f, "format", "root")
        self.no_unknown_attrs(f, "root", _ROOT_ATTRS)
        if fmt != FORMAT_NAME:
            raise self.fail("root", f"attribute 'format' is {fmt!r}, expected {FORMAT_NAME!r}")
        version = self.number_attr(f, "format_version", "root", "iu")
        if version != FORMAT_VERSION:
            raise self.fail(
                "root",
                f"format_version {version} is not supported (this library reads "
                f"{FORMAT_VERSION})",
            )
        root = self.members(f)
        profile_json = self.text_dataset(root, "profile_json") or ""
        meta_json = self.text_dataset(root, "meta_json") or "{}"
        profile = None
        if profile_json:
            try:
                data = json.loads(profile_json)
            except (ValueError, RecursionError) as exc:
                raise self.fail("profile_json", f"not valid JSON: {exc}") from None
            try:
                profile = Profile.from_dict(data)
            except ProfileError as exc:
                raise self.fail(
                    "profile_json", "invalid embedded profile: " + "; ".join(exc.problems)
                ) from None
        try:
            meta = json.loads(meta_json)
        except (ValueError, RecursionError) as exc:
            raise self.fail("meta_json", f"not valid JSON: {exc}") from None
        if not isinstance(meta, dict):
            raise self.fail("meta_json", "must be a JSON object")
        if "trials" not in root or not isinstance(root["trials"], h5py.Group):
            raise self.fail("root", "missing group '/trials'")
        for key in root:
            if key not in ("trials", "profile_json", "meta_json"):
                raise self.fail("root", f"unknown member {key!r}")
        groups = self.members(root["trials"])
        names = sorted(groups)
        digest = self.text_attr(f, "sha256", "root", required=False)
        if digest is not None and digest != _digest_root(profile_json, meta_json, names):
            raise self.fail("root", "checksum mismatch: the file is corrupt or was edited")
        for name in names:
            if not isinstance(groups[name], h5py.Group):
                raise self.fail(f"/trials/{name}", "must be a group")
        members = {name: self.members(groups[name]) for name in names}
        self.declared_bytes(members)
        trials = [self.trial(groups[name], members[name], name) for name in names]
        return RawDataset(profile, meta, trials)


def read_dataset_file(path: str | Path) -> RawDataset:
    """Read a dataset file's raw content (checked layout, dtypes, sizes and checksums).

    :meth:`shared_control.data.Dataset.load` builds the validated trials from it.

    Raises
    ------
    DataFormatError
        Naming the file, the trial and the field.
    """
    path = Path(path)
    reader = _Reader(path)
    try:
        return reader.read()
    except SharedControlError:
        raise
    except (OSError, KeyError, ValueError, TypeError, RuntimeError, IndexError) as exc:
        # h5py surfaces damaged metadata, checksum and decoding failures as these.
        raise DataFormatError(
            f"{path}: corrupt or unreadable ({type(exc).__name__}: {exc})"
        ) from None


# -- sequence corpora (JSON Lines) ------------------------------------------------------------


def _sequence_line(line: str, bad: Any) -> tuple[str, list[str]]:
    try:
        obj = json.loads(line)
    except (ValueError, RecursionError) as exc:
        raise bad(f"not valid JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise bad(f"expected a JSON object, got {type(obj).__name__}")
    for key in ("trial", "subject", "activity"):
        if not isinstance(obj.get(key), str) or not obj[key]:
            raise bad(f"{key!r} must be a non-empty string")
    segs = obj.get("segments")
    if not isinstance(segs, list) or not segs:
        raise bad("'segments' must be a non-empty array of [label, n_frames]")
    labels = []
    for k, seg in enumerate(segs):
        if (
            not isinstance(seg, list)
            or len(seg) != 2
            or not isinstance(seg[0], str)
            or not seg[0]
            or isinstance(seg[1], bool)
            or not isinstance(seg[1], int)
            or seg[1] < 1
        ):
            raise bad(f"segments[{k}] must be [label, n_frames >= 1], got {seg!r}"[:200])
        labels.append(seg[0])
    return obj["activity"], labels


def load_sequences(path: str | Path) -> list[tuple[str, list[str]]]:
    """Read a sequence corpus: one JSON object per line, one line per trial.

    Each line is ``{"trial": str, "subject": str, "activity": str,
    "segments": [[label, n_frames], ...]}``; blank lines are skipped. The file is read line by
    line (lines end in ``\\n``, an optional ``\\r`` before it is dropped); a line longer than
    :data:`MAX_LINE_BYTES` is refused without being read whole.

    Returns
    -------
    list of (str, list of str)
        ``(activity, [label per segment])`` per line, the same structure as
        :meth:`Dataset.sequences`.

    Raises
    ------
    DataFormatError
        Naming the file and the line number of the first bad line.
    """
    path = Path(path)
    try:
        fh = os.fdopen(open_regular(path, error=DataFormatError), "rb")
    except OSError as exc:
        raise DataFormatError(f"{path}: cannot read: {exc.strerror or exc}") from None
    out: list[tuple[str, list[str]]] = []
    with fh:
        lineno = 0
        while True:
            try:
                raw = fh.readline(MAX_LINE_BYTES + 1)
            except OSError as exc:
                raise DataFormatError(f"{path}: cannot read: {exc.strerror or exc}") from None
            if not raw:
                break
            lineno += 1

            def bad(message: str, lineno: int = lineno) -> DataFormatError:
                return DataFormatError(f"{path}: line {lineno}: {message}")

            if len(raw) > MAX_LINE_BYTES:
                raise bad(f"longer than {MAX_LINE_BYTES} bytes")
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise bad(f"not UTF-8 text ({exc})") from None
            if not line.strip():
                continue
            out.append(_sequence_line(line, bad))
    return out


def save_sequences(dataset: Iterable[Any], path: str | Path) -> None:
    """Write the trials' segment sequences as a JSON Lines corpus (see :func:`load_sequences`).

    ``dataset`` is a :class:`~shared_control.data.Dataset` or an iterable of trials. Written
    atomically (:func:`shared_control.state.atomic_writer`).
    """
    with atomic_writer(path) as fh:
        for t in dataset:
            obj = {
                "trial": t.id,
                "subject": t.subject,
                "activity": t.adl,
                "segments": [[s.label, s.stop - s.start] for s in t.segments()],
            }
            fh.write(json.dumps(obj).encode("utf-8") + b"\n")
