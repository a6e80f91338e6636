"""Helpers the recognisers share to write and check their ``(meta, arrays)`` states.

Class labels go into the JSON part as a list plus the kind of their dtype, so a model fitted on
integer labels predicts integers again after a round trip and one fitted on strings predicts
strings.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from shared_control import hdc
from shared_control.errors import ModelFormatError
from shared_control.state import check_array, check_field

__all__ = ["check_hv_array", "check_params", "labels_from_meta", "labels_to_meta"]

_KINDS = {"str": str, "int": int, "float": float, "bool": bool}


def labels_to_meta(classes) -> dict[str, Any]:
    """``{"values": [...], "kind": "str" | "int" | "float" | "bool"}`` of a label array.

    Raises
    ------
    ValueError
        For labels that are not all strings, all integers, all finite floats or all booleans.
    """
    arr = np.asarray(classes)
    values = [v.item() if isinstance(v, np.generic) else v for v in arr.tolist()]
    for kind, typ in (("bool", bool), ("int", int), ("float", float), ("str", str)):
        if kind == "int":
            ok = all(isinstance(v, int) and not isinstance(v, bool) for v in values)
        elif kind == "float":
            ok = all(isinstance(v, float) and np.isfinite(v) for v in values)
        else:
            ok = all(isinstance(v, typ) for v in values)
        if ok:
            return {"values": values, "kind": kind}
    raise ValueError(f"class labels {values[:5]!r} cannot be saved: use str, int, float or bool "
                     "labels of one kind")


def labels_from_meta(meta: Mapping[str, Any], key: str, *, min_count: int = 1) -> np.ndarray:
    """The label array stored by :func:`labels_to_meta` under ``meta[key]``, checked.

    Raises
    ------
    ModelFormatError
        For a missing field, a bad kind, values of another type, repeats or fewer than
        ``min_count`` labels.
    """
    entry = check_field(meta, key, dict)
    kind = check_field(entry, "kind", str, choices=tuple(_KINDS))
    values = check_field(entry, "values", list)
    typ = _KINDS[kind]
    for v in values:
        bad = not isinstance(v, typ) or (typ is int and isinstance(v, bool))
        if typ is float:
            bad = isinstance(v, bool) or not isinstance(v, float | int) or not np.isfinite(v)
        if bad:
            raise ModelFormatError(f"state field {key!r}: label {v!r} is not of kind {kind!r}")
    if len(values) < min_count:
        raise ModelFormatError(f"state field {key!r}: needs at least {min_count} label(s), "
                               f"got {len(values)}")
    if len(set(values)) != len(values):
        raise ModelFormatError(f"state field {key!r}: repeated labels")
    if kind == "str":
        return np.array(values, dtype=str) if values else np.empty(0, dtype=str)
    return np.array(values, dtype={"int": np.int64, "float": np.float64, "bool": bool}[kind])


def check_hv_array(arrays: Mapping[str, np.ndarray], key: str, dim: int,
                   rows: int | None = None) -> np.ndarray:
    """A bit-packed hypervector array ``(n_words,)`` or ``(rows, n_words)``, padding bits zero."""
    nw = hdc.n_words(dim)
    shape = (nw,) if rows is None else (rows, nw)
    a = check_array(arrays, key, dtype=np.uint64, shape=shape)
    if a.size and np.any(a[..., -1] & ~hdc.tail_mask(dim)):
        raise ModelFormatError(f"array {key!r}: non-zero padding bits beyond dim={dim}")
    return np.ascontiguousarray(a)


def check_params(meta: Mapping[str, Any], make: Callable[..., Any], fields: dict[str, Any]):
    """Build an estimator from ``meta["params"]`` and run its own parameter checks.

    Parameters
    ----------
    meta : mapping
        The state; ``meta["params"]`` is a dict holding exactly the keys of ``fields``.
    make : callable
        The estimator class.
    fields : dict
        Parameter name -> accepted type(s) for :func:`shared_control.state.check_field`.

    Raises
    ------
    ModelFormatError
        Naming the parameter, for a missing, unknown, mistyped or out-of-range value.
    """
    params = check_field(meta, "params", dict)
    unknown = sorted(set(params) - set(fields))
    if unknown:
        raise ModelFormatError(f"state field 'params': unknown parameter(s) {unknown}")
    values = {k: check_field(params, k, kind) for k, kind in fields.items()}
    est = make(**values)
    try:
        est._check_params()
    except ValueError as exc:
        raise ModelFormatError(f"state field 'params': {exc}") from None
    return est
