"""Checking a state read back: where it sits (:class:`StateDict`) and the ``check_*`` helpers.

Every ``from_state(meta, arrays)`` checks each field and array with :func:`check_field`,
:func:`check_keys`, :func:`check_type` and :func:`check_array`; each raises
:class:`~shared_control.errors.ModelFormatError` naming the key with the location a
:class:`StateDict` carries (the folder it was loaded from, the path of nested states:
``recognizer/hdc/dim``). Public names are re-exported by :mod:`shared_control.state`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from numbers import Integral, Real
from typing import Any

import numpy as np

from shared_control.errors import ModelFormatError

__all__ = ["StateDict", "check_array", "check_field", "check_keys", "check_type"]


class StateDict(dict):
    """A plain ``dict`` that remembers where it sits in a nested state (for error messages).

    :func:`~shared_control.state.unnest` and :func:`~shared_control.state.load_state` return
    these; they behave exactly like ``dict`` (JSON-able, equal to dicts). ``path`` is the nesting
    prefix (``"recognizer/hdc/"``) and ``origin`` the folder the state came from (``""`` in
    memory).
    """

    path: str = ""
    origin: str = ""

    def __init__(self, *args: Any, path: str = "", origin: str = "", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.path = path
        self.origin = origin


def _where(container: Any, key: str) -> tuple[str, str]:
    path = getattr(container, "path", "")
    origin = getattr(container, "origin", "")
    return f"{origin}: " if origin else "", f"{path}{key}"


def _fail(container: Any, what: str, key: str, problem: str) -> ModelFormatError:
    origin, name = _where(container, key)
    return ModelFormatError(f"{origin}{what} {name!r}: {problem}")


def _type_names(kind: type | tuple[type, ...]) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = ["null" if k is type(None) else k.__name__ for k in kinds]
    return " or ".join(names)


def check_field(
    meta: Mapping[str, Any],
    key: str,
    kind: type | tuple[type, ...],
    *,
    low: float | None = None,
    high: float | None = None,
    choices: Sequence[Any] | None = None,
    optional: bool = False,
    default: Any = None,
    finite: bool = True,
) -> Any:
    """Return ``meta[key]`` after checking its type, range and allowed values.

    Parameters
    ----------
    meta : mapping
        A state's JSON part.
    key : str
        The field.
    kind : type or tuple of types
        Accepted Python types, e.g. ``int``, ``float``, ``(int, type(None))``, ``str``, ``list``,
        ``dict``. ``bool`` is never accepted as an ``int`` or ``float`` (JSON ``true`` is not 1)
        unless ``bool`` is listed; an ``int`` is accepted for ``float`` and returned as ``float``.
    low, high : float, optional
        Inclusive bounds for numbers.
    choices : sequence, optional
        The allowed values.
    optional : bool, default False
        When true, a missing key or a JSON ``null`` returns ``default`` (unchecked).
    default : object, optional
        Returned for an absent optional field.
    finite : bool, default True
        Reject ``nan`` and ``inf`` floats (use ``None`` for "no limit").

    Returns
    -------
    object
        The value (``float`` for a float field given as an integer).

    Raises
    ------
    ModelFormatError
        ``state field '<path><key>': <problem>``.

    Examples
    --------
    >>> check_field({"dim": 1024}, "dim", int, low=64)
    1024
    >>> check_field({"t": 1}, "t", float)
    1.0
    >>> check_field({}, "cap", int, optional=True, default=5)
    5
    >>> check_field({"dim": True}, "dim", int)
    Traceback (most recent call last):
    ...
    shared_control.errors.ModelFormatError: state field 'dim': must be int, got bool (True)
    """
    if not isinstance(meta, Mapping):
        raise _fail(meta, "state field", key, f"the state is a {type(meta).__name__}, not a dict")
    if key not in meta or (optional and meta[key] is None):
        if optional:
            return default
        raise _fail(meta, "state field", key, "missing")
    value = meta[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    ok = False
    for k in kinds:
        if k is bool:
            ok = ok or isinstance(value, bool)
        elif k is int:
            ok = ok or (isinstance(value, Integral) and not isinstance(value, bool))
        elif k is float:
            if isinstance(value, Real) and not isinstance(value, bool):
                ok = True
                if not isinstance(value, Integral) or int not in kinds:
                    value = float(value)
        elif k is type(None):
            ok = ok or value is None
        else:
            ok = ok or isinstance(value, k)
        if ok:
            break
    if not ok:
        shown = repr(value)
        if len(shown) > 60:
            shown = shown[:57] + "..."
        raise _fail(
            meta,
            "state field",
            key,
            f"must be {_type_names(kind)}, got {type(value).__name__} ({shown})",
        )
    if isinstance(value, float) and finite and not math.isfinite(value):
        raise _fail(meta, "state field", key, f"must be finite, got {value!r}")
    if (low is not None or high is not None) and isinstance(value, Real):
        if isinstance(value, float) and math.isnan(value):
            raise _fail(meta, "state field", key, "is nan")
        if low is not None and value < low:
            raise _fail(meta, "state field", key, f"must be >= {low}, got {value!r}")
        if high is not None and value > high:
            raise _fail(meta, "state field", key, f"must be <= {high}, got {value!r}")
    if choices is not None and value not in choices:
        raise _fail(
            meta, "state field", key, f"must be one of {list(choices)!r}, got {value!r}"
        )
    return value


def check_keys(
    meta: Mapping[str, Any],
    required: Sequence[str],
    optional: Sequence[str] = (),
) -> None:
    """Refuse missing or unknown fields (a misspelt or foreign field is never ignored).

    ``"type"`` and ``"version"`` are always allowed.

    Examples
    --------
    >>> check_keys({"type": "A", "version": 1, "dim": 3}, ["dim"])
    >>> check_keys({"type": "A", "version": 1, "dim": 3, "dimm": 3}, ["dim"])
    Traceback (most recent call last):
    ...
    shared_control.errors.ModelFormatError: state field 'dimm': unknown field (allowed: dim)
    """
    if not isinstance(meta, Mapping):
        raise _fail(meta, "state", "", f"is a {type(meta).__name__}, not a dict")
    for key in required:
        if key not in meta:
            raise _fail(meta, "state field", key, "missing")
    allowed = {"type", "version", *required, *optional}
    for key in meta:
        if key not in allowed:
            names = ", ".join(sorted(set(required) | set(optional)))
            raise _fail(meta, "state field", str(key), f"unknown field (allowed: {names})")


def check_type(
    meta: Mapping[str, Any],
    expected_type: str,
    supported_versions: Sequence[int] = (1,),
) -> int:
    """Check ``meta["type"] == expected_type`` and ``meta["version"]`` in ``supported_versions``.

    Returns
    -------
    int
        The version, for estimators that read more than one.

    Raises
    ------
    ModelFormatError
        For a missing or other type, or an unsupported version (older files are never
        migrated silently: the message says which versions this library reads).

    Examples
    --------
    >>> check_type({"type": "IntentModel", "version": 1}, "IntentModel")
    1
    >>> check_type({"type": "IntentModel", "version": 7}, "IntentModel")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    shared_control.errors.ModelFormatError: state field 'version': IntentModel state version 7 ...
    """
    if not isinstance(meta, Mapping):
        raise _fail(meta, "state", "type", f"is a {type(meta).__name__}, not a dict")
    got = check_field(meta, "type", str)
    if got != expected_type:
        raise _fail(meta, "state field", "type", f"expected {expected_type!r}, got {got!r}")
    version = check_field(meta, "version", int)
    if version not in supported_versions:
        readable = ", ".join(str(v) for v in supported_versions)
        raise _fail(
            meta,
            "state field",
            "version",
            f"{expected_type} state version {version} is not supported "
            f"(this library reads version {readable})",
        )
    return int(version)


def _match_dtype(arrays: Any, key: str, a: np.ndarray, dtype: Any) -> np.ndarray:
    if isinstance(dtype, str):
        if a.dtype.kind not in dtype:
            raise _fail(arrays, "array", key, f"wrong dtype {a.dtype} (expected kind {dtype!r})")
        return a
    want = np.dtype(dtype)
    if a.dtype == want:
        return a
    if a.dtype.kind == want.kind and a.dtype.itemsize == want.itemsize:
        return a.astype(want)  # same type, other byte order
    raise _fail(arrays, "array", key, f"wrong dtype {a.dtype} (expected {want})")


def check_array(
    arrays: Mapping[str, Any],
    key: str,
    *,
    dtype: Any = None,
    ndim: int | None = None,
    shape: Sequence[int | None] | None = None,
    finite: bool = False,
    low: float | None = None,
    high: float | None = None,
) -> np.ndarray:
    """Return ``arrays[key]`` after checking dtype, shape, finiteness and range.

    Object, structured and sub-array dtypes are always refused.

    Parameters
    ----------
    arrays : mapping of str to ndarray
        A state's array part.
    key : str
        The array.
    dtype : str or dtype-like, optional
        A string is a set of accepted dtype kinds (``"f"`` float, ``"iu"`` integers, ``"b"``
        bool, ``"biu"``); anything else is an exact dtype (``np.uint64``), where the same type
        in the other byte order is converted to native order.
    ndim : int, optional
        Required number of dimensions.
    shape : sequence of int or None, optional
        Required shape; ``None`` entries match any length.
    finite : bool, default False
        Require every element to be finite (no ``nan``/``inf``).
    low, high : float, optional
        Inclusive bounds on every element (``nan`` violates any bound).

    Returns
    -------
    numpy.ndarray

    Raises
    ------
    ModelFormatError
        ``array '<path><key>': <problem>``.

    Examples
    --------
    >>> import numpy as np
    >>> check_array({"w": np.ones((3, 4))}, "w", dtype="f", shape=(None, 4)).shape
    (3, 4)
    >>> check_array({"w": np.ones((3, 4))}, "w", shape=(3, 5))
    Traceback (most recent call last):
    ...
    shared_control.errors.ModelFormatError: array 'w': shape (3, 4), expected (3, 5)
    """
    if not isinstance(arrays, Mapping):
        raise _fail(arrays, "array", key, f"the arrays are a {type(arrays).__name__}, not a dict")
    if key not in arrays:
        raise _fail(arrays, "array", key, "missing")
    a = arrays[key]
    if not isinstance(a, np.ndarray):
        raise _fail(arrays, "array", key, f"must be a numpy array, got {type(a).__name__}")
    if a.dtype.kind not in "biufc" or a.dtype.names is not None or a.dtype.subdtype is not None:
        raise _fail(arrays, "array", key, f"unsupported dtype {a.dtype} (plain numbers only)")
    if dtype is not None:
        a = _match_dtype(arrays, key, a, dtype)
    if ndim is not None and a.ndim != ndim:
        raise _fail(arrays, "array", key, f"must be {ndim}-D, got shape {a.shape}")
    if shape is not None:
        want = tuple(shape)
        if a.ndim != len(want) or any(
            w is not None and w != g for w, g in zip(want, a.shape, strict=True)
        ):
            shown = "(" + ", ".join("*" if w is None else str(w) for w in want)
            shown += ",)" if len(want) == 1 else ")"
            raise _fail(arrays, "array", key, f"shape {a.shape}, expected {shown}")
    if finite and a.dtype.kind in "fc" and a.size and not np.isfinite(a).all():
        i = int(np.flatnonzero(~np.isfinite(a).ravel())[0])
        raise _fail(arrays, "array", key, f"non-finite value at flat index {i}")
    if (low is not None or high is not None) and a.size:
        if a.dtype.kind == "c":
            raise _fail(arrays, "array", key, "complex values cannot be range-checked")
        if low is not None and not (a >= low).all():
            i = int(np.flatnonzero(~(a >= low).ravel())[0])
            raise _fail(
                arrays, "array", key, f"value {a.ravel()[i]!r} at flat index {i} is below {low}"
            )
        if high is not None and not (a <= high).all():
            i = int(np.flatnonzero(~(a <= high).ravel())[0])
            raise _fail(
                arrays, "array", key, f"value {a.ravel()[i]!r} at flat index {i} is above {high}"
            )
    return a
