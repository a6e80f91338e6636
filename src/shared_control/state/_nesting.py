"""Composite states: a child's ``(meta, arrays)`` stored under a prefix of its parent's.

Public names are re-exported by :mod:`shared_control.state`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from shared_control.state._checks import StateDict, check_field

__all__ = ["nest", "unnest"]


def _check_prefix(prefix: str) -> None:
    if not isinstance(prefix, str) or not prefix or "/" in prefix:
        raise ValueError(f"prefix must be a non-empty string without '/', got {prefix!r}")


def nest(
    prefix: str, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Put a child's state under ``prefix`` inside a parent's state.

    Returns ``({prefix: meta}, {f"{prefix}/{k}": v})``: merge the first into the parent's meta
    and the second into the parent's arrays. :func:`unnest` undoes it.

    Parameters
    ----------
    prefix : str
        Non-empty, without ``"/"`` (nesting deeper composes: ``"recognizer/hdc/w"``).
    meta, arrays
        The child's ``to_state()``.

    Examples
    --------
    >>> import numpy as np
    >>> child = ({"type": "Memory", "version": 1}, {"w": np.zeros(2)})
    >>> m, a = nest("hdc", *child)
    >>> m
    {'hdc': {'type': 'Memory', 'version': 1}}
    >>> sorted(a)
    ['hdc/w']
    >>> parent_meta = {"type": "Recognizer", "version": 1, **m}
    >>> cm, ca = unnest("hdc", parent_meta, a)
    >>> cm == child[0], sorted(ca)
    (True, ['w'])
    """
    _check_prefix(prefix)
    if not isinstance(meta, Mapping):
        raise TypeError(f"meta must be a dict, got {type(meta).__name__}")
    return {prefix: dict(meta)}, {f"{prefix}/{k}": v for k, v in arrays.items()}


def unnest(
    prefix: str, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> tuple[StateDict, StateDict]:
    """Take the child state stored under ``prefix`` out of a parent's state (see :func:`nest`).

    Returns ``(meta[prefix], {k: v for "prefix/k" in arrays})`` as :class:`StateDict` objects
    that remember the prefix, so the child's ``from_state`` errors name the full path
    (``array 'hdc/w': ...``).

    Raises
    ------
    ModelFormatError
        When ``meta[prefix]`` is missing or not a dict.
    """
    _check_prefix(prefix)
    child_meta = check_field(meta, prefix, dict)
    path = getattr(meta, "path", "") + prefix + "/"
    origin = getattr(meta, "origin", "") or getattr(arrays, "origin", "")
    head = prefix + "/"
    child_arrays = {k[len(head):]: v for k, v in arrays.items() if k.startswith(head)}
    return (
        StateDict(child_meta, path=path, origin=origin),
        StateDict(child_arrays, path=path, origin=origin),
    )
