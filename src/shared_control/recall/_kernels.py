"""Numba kernels of the recall hot path: unbind (XOR) and clean up against the actuation memory."""

from __future__ import annotations

import numpy as np
from numba import njit

_M1 = np.uint64(0x5555555555555555)
_M2 = np.uint64(0x3333333333333333)
_M4 = np.uint64(0x0F0F0F0F0F0F0F0F)
_H01 = np.uint64(0x0101010101010101)


@njit(cache=True, inline="always")
def _popcount(v):
    # SWAR popcount; LLVM lowers it to the popcnt instruction where the CPU has one.
    v = v - ((v >> np.uint64(1)) & _M1)
    v = (v & _M2) + ((v >> np.uint64(2)) & _M2)
    v = (v + (v >> np.uint64(4))) & _M4
    return (v * _H01) >> np.uint64(56)


@njit(cache=True)
def recall_one(pvs, p, keys, i, forces, f, act):
    """Cleanup of ``pvs[p] ^ keys[i] ^ forces[f]`` against every row of ``act``.

    Returns
    -------
    (best, d_best, d_second) : the index of the nearest actuation and the two smallest Hamming
    distances (bits); the first index wins a tie.
    """
    nw = pvs.shape[1]
    n = act.shape[0]
    best = -1
    d1 = np.int64(1) << np.int64(62)
    d2 = d1
    for j in range(n):
        acc = np.int64(0)
        for w in range(nw):
            acc += np.int64(_popcount(pvs[p, w] ^ keys[i, w] ^ forces[f, w] ^ act[j, w]))
        if acc < d1:
            d2 = d1
            d1 = acc
            best = j
        elif acc < d2:
            d2 = acc
    return best, d1, d2


@njit(cache=True)
def recall_many(pvs, pv_idx, keys, key_idx, forces, force_idx, act, best, d_best, d_second):
    """:func:`recall_one` for every query ``q`` (``pv_idx[q]``, ``key_idx[q]``, ``force_idx[q]``).

    Writes the nearest actuation index and the two smallest distances into ``best``, ``d_best``
    and ``d_second``.
    """
    for q in range(pv_idx.shape[0]):
        b, a1, a2 = recall_one(pvs, pv_idx[q], keys, key_idx[q], forces, force_idx[q], act)
        best[q] = b
        d_best[q] = a1
        d_second[q] = a2


@njit(cache=True)
def distances_many(pvs, pv_idx, keys, key_idx, forces, force_idx, act, out):
    """Hamming distance of every unbound query to every actuation, ``out`` of shape (m, n_act)."""
    nw = pvs.shape[1]
    for q in range(pv_idx.shape[0]):
        p = pv_idx[q]
        i = key_idx[q]
        f = force_idx[q]
        for j in range(act.shape[0]):
            acc = np.int64(0)
            for w in range(nw):
                acc += np.int64(_popcount(pvs[p, w] ^ keys[i, w] ^ forces[f, w] ^ act[j, w]))
            out[q, j] = acc
