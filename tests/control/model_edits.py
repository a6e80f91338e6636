"""Consistent edits of a saved model's state, shared by the model tests and
``benchmarks/model_fuzz.py`` (which runs every edit these generate)."""

from __future__ import annotations

import copy

import numpy as np


def leaves(meta, path=()):
    """Every scalar of a nested ``meta`` with its path (keys and list indices)."""
    if isinstance(meta, dict):
        for k, v in meta.items():
            yield from leaves(v, (*path, k))
    elif isinstance(meta, list):
        for i, v in enumerate(meta):
            yield from leaves(v, (*path, i))
    else:
        yield path, meta


def variants(v) -> list:
    """The bad values tried in place of a scalar ``v``."""
    if isinstance(v, bool):
        return [not v, None, 0, "x"]
    if isinstance(v, int | float):
        return [v + 1, v - 1, v * 2, 0, -1, 1e300, "x", None]
    return ["x", None, 0, f"{v}x"]


def edits(meta, arrays) -> list[tuple[str, tuple, object]]:
    """Every scalar field with each of its variants, every array with four shape edits."""
    out = [("meta", path, bad) for path, v in leaves(meta) for bad in variants(v)]
    out += [("array", (key,), how) for key in sorted(arrays)
            for how in ("drop", "grow", "flat", "transpose")]
    return out


def reshaped(v: np.ndarray, how: str) -> np.ndarray:
    """``v`` with one row fewer or more, flattened or transposed."""
    if how == "drop":
        return v[:-1] if v.ndim and len(v) > 1 else np.zeros((2, *v.shape[1:]), v.dtype)
    if how == "grow":
        return np.concatenate([v, v[:1]]) if v.ndim and len(v) else np.zeros(2, v.dtype)
    if how == "flat":
        return v.reshape(-1)
    return v.T.copy() if v.ndim >= 2 else v.reshape(-1, 1)


def apply(meta, arrays, edit):
    """``(meta, arrays)`` with ``edit`` (one item of :func:`edits`) made, the inputs untouched."""
    kind, path, how = edit
    if kind == "array":
        a = dict(arrays)
        a[path[0]] = reshaped(np.asarray(a[path[0]]), how)
        return meta, a
    m = copy.deepcopy(meta)
    node = m
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = how
    return m, arrays
