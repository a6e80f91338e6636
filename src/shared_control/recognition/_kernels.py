"""Numba kernels of the HDC encoders (bit-packed uint64 hypervectors, bit i in word i // 64).

All majorities are computed word by word with bit-sliced counters: for one 64-bit word the
counters of the 64 bit positions live in ``n_planes`` words (plane p holds bit p of every count),
and adding a vector is a ripple-carry over the planes that stops as soon as the carry is zero.
This keeps the inner loop on a handful of words that stay in L1 cache.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shared_control.hdc import compare_planes

_ONES = np.uint64(0xFFFFFFFFFFFFFFFF)


@njit(cache=True, inline="always")
def _full_add(acc, buf, k, cin, cout):
    # Word-wise full adder at plane k: acc[k] + buf[k] + cin -> sum in acc[k], carry in cout
    # (cout may be cin: each word is read before it is written).
    for w in range(acc.shape[1]):
        a = acc[k, w]
        b = buf[k, w]
        c = cin[w]
        t = a ^ b
        acc[k, w] = t ^ c
        cout[w] = (a & b) | (c & t)


@njit(cache=True, inline="always")
def _counters(npl, nw):
    # Bit-sliced counters of ``npl`` planes over ``nw`` words, and their scratch words.
    return (np.zeros((npl, nw), dtype=np.uint64), np.zeros((npl, nw), dtype=np.uint64),
            np.zeros(npl, dtype=np.bool_), np.zeros(nw, dtype=np.uint64))


@njit(cache=True, inline="always")
def _level(v, low, inv_span, top):
    # The value's level in 0..top after min-max scaling, clipped.
    f = (v - low) * inv_span
    if f < 0.0:
        f = 0.0
    elif f > 1.0:
        f = 1.0
    return np.intp(np.floor(f * top + 0.5))


@njit(cache=True, inline="always")
def _planes_needed(n):
    p = 1
    while (1 << p) <= n:
        p += 1
    return p


@njit(cache=True)
def quantize_frames(frames, low, inv_span, n_levels, use_missing, missing, out):
    """Level of every value: ``floor(clip((v - low) * inv_span, 0, 1) * (n_levels - 1) + 0.5)``.

    Parameters
    ----------
    frames : (n_frames, n_channels) float64
    low, inv_span : (n_channels,) float64
    n_levels : int
    use_missing : bool
        Whether values exactly equal to ``missing`` mark a dead channel (level -1: left out
        of the spatial majority).
    missing : float
    out : (n_frames, n_channels) intp
    """
    n, c = frames.shape
    top = n_levels - 1
    for t in range(n):
        for j in range(c):
            v = frames[t, j]
            if use_missing and v == missing:
                out[t, j] = -1
                continue
            out[t, j] = _level(v, low[j], inv_span[j], top)


@njit(cache=True, inline="always")
def _push_at(x, k0, acc, buf, full, cy):
    # Add one row of weight 2^k0 to a carry-save counter. Plane k holds an accumulator
    # ``acc[k]`` and at most one buffered row ``buf[k]`` of weight 2^k; a second arrival at
    # plane k goes through a full adder whose carry moves on to plane k + 1. The branches
    # depend on the row index only, never on the data, so the word loops vectorise.
    nw = x.shape[0]
    if not full[k0]:
        for w in range(nw):
            buf[k0, w] = x[w]
        full[k0] = True
        return
    _full_add(acc, buf, k0, x, cy)
    full[k0] = False
    k = k0 + 1
    while True:
        if not full[k]:
            for w in range(nw):
                buf[k, w] = cy[w]
            full[k] = True
            return
        _full_add(acc, buf, k, cy, cy)
        full[k] = False
        k += 1


@njit(cache=True, inline="always")
def _push(x, acc, buf, full, cy):
    # Add one row of weight 1.
    _push_at(x, 0, acc, buf, full, cy)


@njit(cache=True, inline="always")
def _push_weighted(x, q, acc, buf, full, cy):
    # Add one row of integer weight ``q >= 0``: once at every plane where q has a one bit.
    k = 0
    while q > 0:
        if q & 1:
            _push_at(x, k, acc, buf, full, cy)
        q >>= 1
        k += 1


@njit(cache=True, inline="always")
def _reset(acc, full):
    acc[:, :] = 0
    full[:] = False


@njit(cache=True, inline="always")
def _finish(acc, buf, full, cy, n, tie, use_tie, out):
    # Resolve the buffered rows into a plain binary count in ``acc`` and threshold it:
    # bit = count > n // 2, or the tie bit where the count is exactly n / 2 (even n).
    npl, nw = acc.shape
    for w in range(nw):
        cy[w] = 0
    for k in range(npl):
        if full[k]:
            _full_add(acc, buf, k, cy, cy)
        else:
            for w in range(nw):
                a = acc[k, w]
                c = cy[w]
                acc[k, w] = a ^ c
                cy[w] = a & c
    compare_planes(acc, n // 2, nw, tie, use_tie, out)


@njit(cache=True)
def spatial_encode(levels, table, tie, out):
    """Spatial hypervector of every frame: majority over channels of ``table[c, levels[t, c]]``.

    Parameters
    ----------
    levels : (n_frames, n_channels) intp
        Level index of each channel value; -1 leaves the channel out of this frame.
    table : (n_channels, n_levels, n_words) uint64
        Precomputed ``channel_id[c] XOR level[l]``.
    tie : (n_words,) uint64
        Bits used where exactly half the (present) channels vote 1.
    out : (n_frames, n_words) uint64
    """
    n, c = levels.shape
    nw = table.shape[2]
    npl = _planes_needed(c) + 1
    acc, buf, full, cy = _counters(npl, nw)
    for t in range(n):
        _reset(acc, full)
        m = 0
        for j in range(c):
            lv = levels[t, j]
            if lv >= 0:
                _push(table[j, lv], acc, buf, full, cy)
                m += 1
        _finish(acc, buf, full, cy, m, tie, m % 2 == 0, out[t])


@njit(cache=True)
def encode_frame(frame, low, inv_span, n_levels, use_missing, missing, table, tie, out):
    """Quantise one frame ``(n_channels,)`` and write its spatial hypervector to ``out``.

    Same as :func:`quantize_frames` followed by :func:`spatial_encode`, without temporaries.
    """
    c = frame.shape[0]
    nw = table.shape[2]
    npl = _planes_needed(c) + 1
    top = n_levels - 1
    acc, buf, full, cy = _counters(npl, nw)
    m = 0
    for j in range(c):
        v = frame[j]
        if use_missing and v == missing:
            continue
        _push(table[j, _level(v, low[j], inv_span[j], top)], acc, buf, full, cy)
        m += 1
    _finish(acc, buf, full, cy, m, tie, m % 2 == 0, out)


@njit(cache=True)
def weighted_encode(levels, vectors, anchor, anchor_q, tie, out):
    """Value-weighted spatial vector of every frame.

    ``sign(anchor_q * bipolar(anchor) + sum_c q_c * bipolar(vectors[c]))``: in bits, bit i is
    set when the weights of the vectors with bit i set add up to more than half of all the
    weights (``tie`` where exactly half, and for a frame whose weights are all zero).

    Parameters
    ----------
    levels : (n_frames, n_channels) intp
        Integer weight ``q`` of each channel value (its quantised level); -1 or 0 leaves the
        channel out.
    vectors : (n_channels, n_words) uint64
        The channel item memory.
    anchor : (n_words,) uint64
        A constant vector added to every frame with integer weight ``anchor_q >= 0``.
    anchor_q : int
    tie : (n_words,) uint64
    out : (n_frames, n_words) uint64
    """
    n, c = levels.shape
    nw = vectors.shape[1]
    top = 0
    for t in range(n):
        tot = 0
        for j in range(c):
            if levels[t, j] > 0:
                tot += levels[t, j]
        top = max(top, tot)
    npl = _planes_needed(top + anchor_q) + 1
    acc, buf, full, cy = _counters(npl, nw)
    for t in range(n):
        _reset(acc, full)
        tot = 0
        for j in range(c):
            q = levels[t, j]
            if q > 0:
                _push_weighted(vectors[j], q, acc, buf, full, cy)
                tot += q
        if anchor_q > 0:
            _push_weighted(anchor, anchor_q, acc, buf, full, cy)
            tot += anchor_q
        _finish(acc, buf, full, cy, tot, tie, tot % 2 == 0, out[t])


@njit(cache=True)
def encode_frame_weighted(frame, low, inv_span, n_levels, use_missing, missing, vectors, anchor,
                          anchor_q, tie, out):
    """Quantise one frame ``(n_channels,)`` and write its value-weighted spatial vector.

    Same as :func:`quantize_frames` followed by :func:`weighted_encode`, without temporaries.
    """
    c = frame.shape[0]
    nw = vectors.shape[1]
    top = n_levels - 1
    npl = _planes_needed(c * top + anchor_q) + 1
    acc, buf, full, cy = _counters(npl, nw)
    tot = 0
    for j in range(c):
        v = frame[j]
        if use_missing and v == missing:
            continue
        q = _level(v, low[j], inv_span[j], top)
        if q > 0:
            _push_weighted(vectors[j], q, acc, buf, full, cy)
            tot += q
    if anchor_q > 0:
        _push_weighted(anchor, anchor_q, acc, buf, full, cy)
        tot += anchor_q
    _finish(acc, buf, full, cy, tot, tie, tot % 2 == 0, out)


@njit(cache=True, inline="always")
def _rho_into(src, dim, dst):
    # Cyclic rotation by one bit over exactly ``dim`` bits (as hdc.permute(v, 1, dim=dim)).
    nw = src.shape[0]
    r = dim % 64
    top_word = (dim - 1) >> 6
    top_bit = np.uint64((dim - 1) & 63)
    wrap = (src[top_word] >> top_bit) & np.uint64(1)
    for w in range(nw - 1, 0, -1):
        dst[w] = (src[w] << np.uint64(1)) | (src[w - 1] >> np.uint64(63))
    dst[0] = (src[0] << np.uint64(1)) | wrap
    if r != 0:
        dst[nw - 1] &= (np.uint64(1) << np.uint64(r)) - np.uint64(1)


@njit(cache=True)
def rho(x, dim, out):
    """Rotate every row of ``x`` (m, n_words) by one bit over ``dim`` bits."""
    for i in range(x.shape[0]):
        _rho_into(x[i], dim, out[i])


@njit(cache=True)
def ngrams(spatial, n, dim, out):
    """N-gram hypervectors ``rho^(n-1)(s_t) ^ rho^(n-2)(s_(t+1)) ^ ... ^ s_(t+n-1)``.

    Computed by Horner's rule, ``h = rho(h) ^ s``, so each n-gram costs ``n - 1`` rotations.

    Parameters
    ----------
    spatial : (n_frames, n_words) uint64
    n : int
        N-gram length (frames), ``1 <= n <= n_frames``.
    dim : int
    out : (n_frames - n + 1, n_words) uint64
    """
    m = spatial.shape[0] - n + 1
    nw = spatial.shape[1]
    tmp = np.empty(nw, dtype=np.uint64)
    for t in range(m):
        h = out[t]
        for w in range(nw):
            h[w] = spatial[t, w]
        for j in range(1, n):
            _rho_into(h, dim, tmp)
            for w in range(nw):
                h[w] = tmp[w] ^ spatial[t + j, w]


@njit(cache=True)
def window_majority(x, starts, length, tie, out):
    """Majority of the rows ``x[s : s + length]`` for every start ``s``.

    Parameters
    ----------
    x : (n_rows, n_words) uint64
    starts : (n_windows,) intp
    length : int
        Rows per window (ties use ``tie`` when ``length`` is even).
    tie : (n_words,) uint64
    out : (n_windows, n_words) uint64
    """
    nw = x.shape[1]
    npl = _planes_needed(length) + 1
    acc, buf, full, cy = _counters(npl, nw)
    even = length % 2 == 0
    for i in range(starts.shape[0]):
        _reset(acc, full)
        for r in range(starts[i], starts[i] + length):
            _push(x[r], acc, buf, full, cy)
        _finish(acc, buf, full, cy, length, tie, even, out[i])


@njit(cache=True)
def add_bits(counts, hv, sign):
    """``counts[i] += sign * bit_i(hv)`` for the ``counts.shape[0]`` valid bits."""
    dim = counts.shape[0]
    nw = hv.shape[0]
    for w in range(nw):
        x = hv[w]
        base = w * 64
        top = min(64, dim - base)
        for b in range(top):
            counts[base + b] += sign * np.int32((x >> np.uint64(b)) & np.uint64(1))


@njit(cache=True)
def swap_bits(counts, old, new):
    """``counts += bits(new) - bits(old)``: one n-gram enters the window, one leaves."""
    dim = counts.shape[0]
    nw = new.shape[0]
    for w in range(nw):
        xo = old[w]
        xn = new[w]
        if xo == xn:
            continue
        base = w * 64
        top = min(64, dim - base)
        for b in range(top):
            bb = np.uint64(b)
            counts[base + b] += np.int32((xn >> bb) & np.uint64(1)) - np.int32(
                (xo >> bb) & np.uint64(1))


@njit(cache=True)
def counts_majority(counts, n, tie, out):
    """Pack ``2 * counts > n`` (ties from ``tie``) into ``out`` (n_words,)."""
    dim = counts.shape[0]
    nw = out.shape[0]
    for w in range(nw):
        out[w] = 0
    for i in range(dim):
        c2 = 2 * counts[i]
        w = i >> 6
        b = np.uint64(i & 63)
        if c2 > n or (c2 == n and (tie[w] >> b) & np.uint64(1)):
            out[w] |= np.uint64(1) << b


@njit(cache=True)
def ngram_ring(ring, oldest, dim, out):
    """N-gram of the ``n = ring.shape[0]`` spatial vectors in a ring buffer, oldest first.

    ``ring[oldest]`` is the oldest vector and ``ring[(oldest + n - 1) % n]`` the newest.
    """
    n, nw = ring.shape
    tmp = np.empty(nw, dtype=np.uint64)
    for w in range(nw):
        out[w] = ring[oldest, w]
    for j in range(1, n):
        _rho_into(out, dim, tmp)
        s = ring[(oldest + j) % n]
        for w in range(nw):
            out[w] = tmp[w] ^ s[w]
