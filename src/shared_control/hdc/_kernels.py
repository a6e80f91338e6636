"""Numba kernels on bit-packed hypervectors (uint64 words, bit i in word i // 64)."""

from __future__ import annotations

import numpy as np
from numba import njit

_ONES = np.uint64(0xFFFFFFFFFFFFFFFF)


@njit(cache=True)
def n_planes(n: int) -> int:
    """Bits needed to count to ``n``."""
    p = 1
    while (1 << p) <= n:
        p += 1
    return p


@njit(cache=True)
def compare_planes(planes, k, nw, tie, use_tie, out):
    """Threshold bit-sliced counts: ``out = (count > k) | (count == k & tie)``.

    ``planes[p]`` holds bit ``p`` of the count of every bit position; the tie bits apply only
    when ``use_tie`` (an even number of bundled vectors).
    """
    npl = planes.shape[0]
    for w in range(nw):
        gt = np.uint64(0)
        eq = _ONES
        for p in range(npl - 1, -1, -1):
            pw = planes[p, w]
            if (k >> p) & 1:
                eq = eq & pw
            else:
                gt = gt | (eq & pw)
                eq = eq & ~pw
        out[w] = (gt | (eq & tie[w])) if use_tie else gt


@njit(cache=True)
def majority_3d(x, tie, use_tie, out):
    """Bitwise majority of ``x[:, j, :]`` over axis 0 for every ``j``.

    Parameters
    ----------
    x : (n, m, n_words) uint64
    tie : (n_words,) uint64
        Bits taken where the count is exactly n / 2 (even ``n`` only).
    use_tie : bool
        Whether ``n`` is even (ties possible).
    out : (m, n_words) uint64
    """
    n, m, nw = x.shape
    npl = n_planes(n)
    planes = np.zeros((npl, nw), dtype=np.uint64)
    carry = np.empty(nw, dtype=np.uint64)
    k = n // 2
    for j in range(m):
        planes[:, :] = 0
        for i in range(n):
            for w in range(nw):
                carry[w] = x[i, j, w]
            top = n_planes(i + 1)
            for p in range(top):
                for w in range(nw):
                    t = planes[p, w]
                    c = carry[w]
                    planes[p, w] = t ^ c
                    carry[w] = t & c
        compare_planes(planes, k, nw, tie, use_tie, out[j])


@njit(cache=True)
def _read_bits(src, pos, count):
    # ``count`` (1..64) bits of ``src`` starting at bit ``pos``, as the low bits of a word.
    w = pos >> 6
    off = pos & 63
    v = src[w] >> np.uint64(off)
    if off != 0 and off + count > 64:
        v = v | (src[w + 1] << np.uint64(64 - off))
    if count < 64:
        v = v & ((np.uint64(1) << np.uint64(count)) - np.uint64(1))
    return v


@njit(cache=True)
def rotate_2d(x, shift, dim, out):
    """Cyclic rotation of every row of ``x`` by ``shift`` bits over exactly ``dim`` bits.

    Output bit ``j`` is input bit ``(j - shift) mod dim``.
    """
    m, nw = x.shape
    s = shift % dim
    for r in range(m):
        src = x[r]
        for w in range(nw):
            start = w * 64
            if start >= dim:
                out[r, w] = 0
                continue
            count = min(64, dim - start)
            pos = (start - s) % dim
            if pos + count <= dim:
                v = _read_bits(src, pos, count)
            else:
                c1 = dim - pos
                v = _read_bits(src, pos, c1)
                v = v | (_read_bits(src, 0, count - c1) << np.uint64(c1))
            out[r, w] = v


@njit(cache=True)
def hamming_2d(q, mem, out):
    """Hamming distances of every row of ``q`` (m, n_words) to every row of ``mem`` (n, n_words)."""
    m, nw = q.shape
    n = mem.shape[0]
    for i in range(m):
        for j in range(n):
            acc = 0
            for w in range(nw):
                v = q[i, w] ^ mem[j, w]
                # SWAR popcount
                v = v - ((v >> np.uint64(1)) & np.uint64(0x5555555555555555))
                v = (v & np.uint64(0x3333333333333333)) + (
                    (v >> np.uint64(2)) & np.uint64(0x3333333333333333)
                )
                v = (v + (v >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
                acc += (v * np.uint64(0x0101010101010101)) >> np.uint64(56)
            out[i, j] = acc
