"""The numba kernels of :class:`~shared_control.recognition._sliding.SubtaskStream`.

Coordinates: stream frame ``t`` lives in row ``t % window`` of the rings; a window of ``n``
frames ending at stream frame ``t_last`` starts at ``s0 = t_last - n + 1``, and its position
``p`` (window index) is the centre of a kernel whose taps are ``p + g * d``, ``g = -4 .. 4``.
A position's *ready index* is its last tap inside the window: its output is known once that
frame is pushed. See the module docstring of ``_sliding`` for the whole scheme.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Columns of the per-(dilation, kernel) group table: dilation, padded (aeon uses all
#: positions), first feature, feature count, first channel index, channel count, left frames
#: whose derived values are window-local, the three gamma taps of the kernel (3 columns), and
#: the window positions ``[lo, hi)`` below ``n - 4d`` that the cache does not count, and the
#: dilation's count of such positions over all its groups (``max hi``).
_D, _PAD, _F0, _NF, _C0, _NC, _LEFT, _I0, _LO, _HI, _NREG = 0, 1, 2, 3, 4, 5, 6, 7, 10, 11, 12
_N_COLS = 13
#: Slot header ``st``: window's last stream frame, last window index prepared, dirty count.
_T, _DONE, _DIRTY = range(3)


@njit(cache=True)
def _derive_frame(xr, zr, t, codes, width):
    # The stream's derived channels of frame t (already in the ring xr) into zr. The moving
    # std is computed in two passes (accurate), so it is the correctly rounded value a window
    # almost always gets too.
    n_ring, n_axes = xr.shape
    s = t % n_ring
    col = 0
    for code in codes:
        for a in range(n_axes):
            if code == 0:
                v = xr[s, a]
            elif code == 2:
                v = xr[s, a] - xr[(t - 1) % n_ring, a] if t > 0 else 0.0
            else:
                m = min(width, n_ring, t + 1)
                mean = 0.0
                for i in range(m):
                    mean += xr[(t - i) % n_ring, a]
                mean /= m
                ss = 0.0
                for i in range(m):
                    e = xr[(t - i) % n_ring, a] - mean
                    ss += e * e
                v = np.sqrt(ss / m)
            zr[s, col] = np.float32(v)
            col += 1


@njit(cache=True)
def _rank(cv, bs, f0, nf):
    # How many of the group's sorted biases bs[f0:f0 + nf] cv exceeds (binary search): the
    # feature of sorted index i counts cv iff i < rank.
    lo, hi = f0, f0 + nf
    while lo < hi:
        mid = (lo + hi) >> 1
        if cv > bs[mid]:
            lo = mid + 1
        else:
            hi = mid
    return lo - f0


@njit(cache=True)
def _push(frames, t0, xr, zr, rr, hist, codes, width, dil, gtab, chan, bs):
    """Append ``frames`` (n, n_axes) as stream frames t0, t0 + 1, ...; update the histograms.

    ``hist[f0 + group + r]`` counts the cached positions of a group of rank ``r``,
    ``rr[position % window, group]`` the rank of each.
    """
    n_ring = xr.shape[0]
    n_ch = zr.shape[1]
    ca = np.empty(n_ch, dtype=np.float32)
    gm = np.empty((9, n_ch), dtype=np.float32)
    three = np.float32(3.0)
    for i in range(frames.shape[0]):
        t_now = t0 + i
        xr[t_now % n_ring] = frames[i]
        _derive_frame(xr, zr, t_now, codes, width)
        for j in range(dil.shape[0]):
            d = dil[j]
            pos = t_now - 4 * d  # the position whose receptive field just completed
            add = pos >= 4 * d
            if add:
                for c in range(n_ch):
                    # aeon's order: centre, then -4d .. -d, then +d .. +4d
                    a = -zr[pos % n_ring, c]
                    for g in (0, 1, 2, 3, 5, 6, 7, 8):
                        a += -zr[(pos + (g - 4) * d) % n_ring, c]
                    ca[c] = a
                    for g in range(9):
                        gm[g, c] = three * zr[(pos + (g - 4) * d) % n_ring, c]
            for k in range(84):
                grp = j * 84 + k
                left = gtab[grp, _LEFT]
                if n_ring - 8 * d - left < 1:  # no position is cached for this window length
                    continue
                h0 = gtab[grp, _F0] + grp
                if add:
                    cv = np.float32(0.0)
                    i0, i1, i2 = gtab[grp, _I0], gtab[grp, _I0 + 1], gtab[grp, _I0 + 2]
                    c0 = gtab[grp, _C0]
                    for q in range(gtab[grp, _NC]):
                        c = chan[c0 + q]
                        cv += ((ca[c] + gm[i0, c]) + gm[i1, c]) + gm[i2, c]
                    r = _rank(cv, bs, gtab[grp, _F0], gtab[grp, _NF])
                    rr[pos % n_ring, grp] = r
                    hist[h0 + r] += 1
                old = t_now - n_ring + 4 * d + left  # the cached position leaving the window
                if old >= 4 * d:
                    hist[h0 + rr[old % n_ring, grp]] -= 1


@njit(cache=True)
def _advance(t_last, q_to, st, am, gm, c1, c2, dirty, cnt, work, pos, xr, zr, codes, width,
             ch_left, dil, gtab, chan, biases):
    """Prepare the window ending at stream frame ``t_last`` through window index ``q_to``.

    The slot (``st``, ``am``, ``gm``, ``c1``, ``c2``, ``dirty``, ``cnt``) is restarted when it
    holds another window. Frames ``st[_DONE] + 1 .. q_to`` (already pushed) get the window's
    own derived channels, as ``derived_channels`` computes them (``-z`` into ``am``, ``3z``
    into ``gm``, between ``pad`` zero columns: aeon's padding), and the frames where they
    differ from the stream's are flagged in ``dirty``; then every uncached position whose
    ready index is in that range adds its comparisons to ``cnt``.
    """
    n, n_axes = xr.shape
    n_ch = zr.shape[1]
    if st[_T] != t_last:
        st[_T] = t_last
        st[_DONE] = -1
        st[_DIRTY] = 0
        dirty[:] = False
        cnt[:] = 0
        c1[:, 0] = 0.0
        c2[:, 0] = 0.0
    qa = st[_DONE] + 1
    qb = min(q_to, n - 1)
    if qb < qa:
        return
    s0 = t_last - n + 1
    pad = (am.shape[1] - n) // 2
    three = np.float32(3.0)
    for q in range(qa, qb + 1):
        s = (s0 + q) % n
        for a in range(n_axes):
            x = xr[s, a]
            c1[a, q + 1] = c1[a, q] + x
            c2[a, q + 1] = c2[a, q] + x * x
        col = 0
        for code in codes:
            for a in range(n_axes):
                if code == 0:
                    v = np.float32(xr[s, a])
                elif code == 2:
                    if q == 0:
                        v = np.float32(0.0)
                    else:
                        v = np.float32(xr[s, a] - xr[(s0 + q - 1) % n, a])
                else:
                    hi = q + 1
                    lo = max(hi - width, 0)
                    m = np.float64(hi - lo)
                    u = (c1[a, hi] - c1[a, lo]) / m
                    var = (c2[a, hi] - c2[a, lo]) / m - u * u
                    v = np.float32(np.sqrt(max(var, 0.0)))
                am[col, pad + q] = -v
                gm[col, pad + q] = three * v
                if q >= ch_left[col] and v != zr[s, col]:
                    dirty[q] = True
                    st[_DIRTY] += 1
                col += 1
    st[_DONE] = qb
    ca = work[0]
    gt = work[1:10]
    buf = work[10, 0]
    for j in range(dil.shape[0]):
        d = dil[j]
        # compact index u: first the regular positions [pa, pb) (ready index p + 4d), then the
        # right-edge ones p = n - 1 - l - g d (g = 0 .. 3, ready index n - 1 - l), l decreasing
        nreg = gtab[j * 84, _NREG]
        pa = max(0, qa - 4 * d)
        pb = max(pa, min(nreg, qb - 4 * d + 1))
        m = 0
        for p in range(pa, pb):
            pos[m] = p
            m += 1
        mreg = m
        for lag in range(min(d - 1, n - 1 - qa), max(0, n - 1 - qb) - 1, -1):
            for g in range(4):
                pos[m] = n - 1 - lag - g * d
                m += 1
        if m == 0:
            continue
        for c in range(n_ch):
            # 3X at the kernel's taps and aeon's C_alpha (centre, then -4d .. -d, then
            # +d .. +4d)
            for g in range(9):
                o = pad + (g - 4) * d
                for u in range(m):
                    gt[g, c, u] = gm[c, o + pos[u]]
            for u in range(m):
                ca[c, u] = am[c, pad + pos[u]]
            for g in (0, 1, 2, 3, 5, 6, 7, 8):
                o = pad + (g - 4) * d
                for u in range(m):
                    ca[c, u] += am[c, o + pos[u]]
        for k in range(84):
            grp = j * 84 + k
            f0, nf = gtab[grp, _F0], gtab[grp, _NF]
            i0, i1, i2 = gtab[grp, _I0], gtab[grp, _I0 + 1], gtab[grp, _I0 + 2]
            c0, nc = gtab[grp, _C0], gtab[grp, _NC]
            # its regular positions [u0, u1) and, padded, the right-edge ones [e0, e1), one
            # range when they touch (the comparisons are written out here: a call per group
            # costs more than the work of a few positions)
            u0 = max(pa, gtab[grp, _LO]) - pa
            u1 = min(pb, gtab[grp, _HI]) - pa
            e0, e1 = mreg, mreg
            if gtab[grp, _PAD]:
                if u1 == mreg and u0 < u1:
                    u1 = m
                else:
                    e1 = m
            for r in range(2):
                if r == 1:
                    u0, u1 = e0, e1
                if u1 <= u0:
                    continue
                if u1 - u0 == 4:  # the query's own positions: a loop LLVM unrolls
                    for t in range(4):
                        buf[u0 + t] = 0.0
                    for q in range(nc):
                        c = chan[c0 + q]
                        for t in range(4):
                            u = u0 + t
                            buf[u] += ((ca[c, u] + gt[i0, c, u]) + gt[i1, c, u]) + gt[i2, c, u]
                    for f in range(f0, f0 + nf):
                        b = biases[f]
                        above = 0
                        for t in range(4):
                            above += buf[u0 + t] > b
                        cnt[f] += above
                    continue
                for u in range(u0, u1):
                    buf[u] = 0.0
                for q in range(nc):
                    c = chan[c0 + q]
                    for u in range(u0, u1):
                        buf[u] += ((ca[c, u] + gt[i0, c, u]) + gt[i1, c, u]) + gt[i2, c, u]
                for f in range(f0, f0 + nf):
                    b = biases[f]
                    above = 0
                    for u in range(u0, u1):
                        above += buf[u] > b
                    cnt[f] += above

@njit(cache=True)
def _output_at(am, gm, p, d, combo, i0, i1, i2):
    # A kernel's output at padded index p of a full receptive field, in aeon's order.
    cv = np.float32(0.0)
    for c in combo:
        a = am[c, p]
        for g in (0, 1, 2, 3, 5, 6, 7, 8):
            a += am[c, p + (g - 4) * d]
        cv += ((a + gm[c, p + (i0 - 4) * d]) + gm[c, p + (i1 - 4) * d]) + gm[c, p + (i2 - 4) * d]
    return cv


@njit(cache=True)
def _finish(st, am, gm, dirty, cnt, rr, hist, dil, gtab, chan, bs, perm, ppv, out, feat):
    """Features ``feat`` (n_features,) float32 of the slot's window, prepared through its last
    frame: PPV counts (the histograms' cached counts, the slot's, and the recount of the
    cached positions that see a dirty frame) looked up in ``ppv`` (row 0 for the padded
    features, row ``1 + j`` for the unpadded ones of dilation ``j``: ``count / positions``
    as float32). ``out`` is scratch (int64)."""
    n = dirty.shape[0]
    clean = st[_DIRTY] == 0
    for grp in range(gtab.shape[0]):
        f0, nf = gtab[grp, _F0], gtab[grp, _NF]
        row = 0 if gtab[grp, _PAD] else 1 + grp // 84
        h0 = f0 + grp
        m = 0
        for i in range(nf - 1, -1, -1):
            m += hist[h0 + i + 1]
            f = perm[f0 + i]
            if clean:
                feat[f] = ppv[row, m + cnt[f]]
            else:
                out[f] = m + cnt[f]
    if clean:
        return
    s0 = st[_T] - n + 1
    pad = (am.shape[1] - n) // 2
    seen = np.zeros(n, dtype=np.bool_)
    for j in range(dil.shape[0]):
        d = dil[j]
        seen[:] = False
        for p in range(n):
            if dirty[p]:
                for g in range(9):
                    q = p - (g - 4) * d
                    if 0 <= q < n:
                        seen[q] = True
        for k in range(84):
            grp = j * 84 + k
            f0, nf, left = gtab[grp, _F0], gtab[grp, _NF], gtab[grp, _LEFT]
            c0, nc = gtab[grp, _C0], gtab[grp, _NC]
            if n - 8 * d - left < 1:  # nothing cached
                continue
            for p in range(4 * d + left, n - 4 * d):
                if not seen[p]:
                    continue
                cv = _output_at(am, gm, pad + p, d, chan[c0:c0 + nc], gtab[grp, _I0],
                                gtab[grp, _I0 + 1], gtab[grp, _I0 + 2])
                r_new = _rank(cv, bs, f0, nf)
                r_old = rr[(s0 + p) % n, grp]
                for i in range(min(r_new, r_old), max(r_new, r_old)):
                    out[perm[f0 + i]] += 1 if r_new > r_old else -1
    for grp in range(gtab.shape[0]):
        row = 0 if gtab[grp, _PAD] else 1 + grp // 84
        for i in range(gtab[grp, _NF]):
            f = perm[gtab[grp, _F0] + i]
            feat[f] = ppv[row, out[f]]


@njit(cache=True)
def _query(t_last, st, am, gm, c1, c2, dirty, cnt, work, pos, out, feat, xr, zr, rr, hist,
           codes, width, ch_left, dil, gtab, chan, biases, bs, perm, ppv):
    """Features ``feat`` of the window ending at stream frame ``t_last``: :func:`_advance`
    through its last frame, then :func:`_finish` (one call from Python)."""
    _advance(t_last, xr.shape[0] - 1, st, am, gm, c1, c2, dirty, cnt, work, pos, xr, zr, codes,
             width, ch_left, dil, gtab, chan, biases)
    _finish(st, am, gm, dirty, cnt, rr, hist, dil, gtab, chan, bs, perm, ppv, out, feat)
