"""Exact incremental MiniRocket features of a sliding accelerometer window.

:class:`SubtaskStream` (from :meth:`CompiledSubtask.stream`) is fed one accelerometer frame
at a time and answers the posterior of the last ``window_frames`` frames, equal to
``CompiledSubtask.predict_proba(window[None])[0]``, without transforming the whole window.

Why it is exact: a MiniRocket feature is a count, over the window positions, of
``C(position) > bias`` (PPV), ``C`` the dilated kernel's output summed over its channel
combination (aeon ``_static_transform_multi``). A position whose receptive field
(``+-4 * dilation`` frames) lies inside the window and clear of the window-local parts of the
derived channels (the first frame of ``jerk``, the first ``std_frames - 1`` frames of
``mstd``) has the same ``C`` in every window that holds it. Its comparisons are counted once,
when its last frame arrives, and uncounted when it leaves the window: each (kernel, dilation)
keeps a histogram of the ranks of its cached positions among its sorted biases, and a ring of
``window_frames`` ranks to know what leaves. A query computes only the other
positions (the truncated kernels at both ends for aeon's padded features, and the positions
that see window-local derived values) from the window's own derived channels, computed as
:func:`derived_channels` does. ``C`` is summed in aeon's order in float32, so the counts, hence
the features, are bit-identical to aeon's.

The moving std of a window comes from cumulative sums started at the window's first frame, so
its float32 value at a frame can differ by one unit in the last place between windows (and
from the stream's own value). A query compares the window's values with those the cached
positions were computed with and recounts the cached positions that see a differing frame;
this keeps the result exact and is rare (none on the synthetic twin's data).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:
    from shared_control.recognition._compiled import CompiledSubtask

__all__ = ["SubtaskStream"]

#: Codes of the channel groups of ``derived_channels`` in the numba kernels.
_CODES = {"raw": 0, "mstd": 1, "jerk": 2}
#: Columns of the per-(dilation, kernel) table: dilation, padded (aeon uses all positions),
#: first feature, feature count, first channel index, channel count, left frames whose
#: derived values are window-local, and the three gamma taps of the kernel.
_D, _PAD, _F0, _NF, _C0, _NC, _LEFT, _I0 = range(8)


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
def _window_channels(xw, codes, width):
    """``derived_channels(xw[None], ...)[0]`` as float32, in numpy's order of operations."""
    n_axes, n = xw.shape
    z = np.empty((len(codes) * n_axes, n), dtype=np.float32)
    c1 = np.empty(n + 1)
    c2 = np.empty(n + 1)
    col = 0
    for code in codes:
        for a in range(n_axes):
            x = xw[a]
            if code == 0:
                for p in range(n):
                    z[col, p] = np.float32(x[p])
            elif code == 2:
                z[col, 0] = np.float32(0.0)
                for p in range(1, n):
                    z[col, p] = np.float32(x[p] - x[p - 1])
            else:
                c1[0] = 0.0
                c2[0] = 0.0
                s1 = 0.0
                s2 = 0.0
                for p in range(n):
                    s1 += x[p]
                    s2 += x[p] * x[p]
                    c1[p + 1] = s1
                    c2[p + 1] = s2
                for p in range(n):
                    hi = p + 1
                    lo = max(hi - width, 0)
                    m = np.float64(hi - lo)
                    u = (c1[hi] - c1[lo]) / m
                    var = (c2[hi] - c2[lo]) / m - u * u
                    z[col, p] = np.float32(np.sqrt(max(var, 0.0)))
            col += 1
    return z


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
def _query(t_last, xr, zr, rr, hist, codes, width, dil, gtab, chan, biases, bs, perm,
           ch_left):
    """PPV counts (n_features,) of the window ending at stream frame ``t_last``."""
    n_ring, n_axes = xr.shape
    n = n_ring
    s0 = t_last - n + 1
    xw = np.empty((n_axes, n))
    for p in range(n):
        for a in range(n_axes):
            xw[a, p] = xr[(s0 + p) % n_ring, a]
    z = _window_channels(xw, codes, width)
    n_ch = z.shape[0]
    pad = 4 * dil.max()
    # -X and 3X with zeros outside the window (aeon's padding)
    am = np.zeros((n_ch, n + 2 * pad), dtype=np.float32)
    gm = np.zeros((n_ch, n + 2 * pad), dtype=np.float32)
    three = np.float32(3.0)
    for c in range(n_ch):
        for p in range(n):
            am[c, pad + p] = -z[c, p]
            gm[c, pad + p] = three * z[c, p]
    # frames where the window's derived values differ from those the cached positions used
    dirty = np.zeros(n, dtype=np.bool_)
    n_dirty = 0
    for c in range(n_ch):
        for p in range(ch_left[c], n):
            if z[c, p] != zr[(s0 + p) % n_ring, c]:
                dirty[p] = True
                n_dirty += 1
    # the cached positions' counts, from the rank histograms
    out = np.empty(biases.size, dtype=np.int64)
    for grp in range(gtab.shape[0]):
        f0, nf = gtab[grp, _F0], gtab[grp, _NF]
        h0 = f0 + grp
        m = 0
        for i in range(nf - 1, -1, -1):
            m += hist[h0 + i + 1]
            out[perm[f0 + i]] = m
    lmax = ch_left.max()
    # kernel outputs at the positions not cached, u = 0 .. nu - 1: the left ones (u = p < nl,
    # truncated or seeing window-local values) and the right ones (p = u + n - nu, truncated)
    ca = np.empty((n_ch, n), dtype=np.float32)
    gt = np.empty((9, n_ch, n), dtype=np.float32)
    buf = np.empty(n, dtype=np.float32)
    seen = np.zeros(n, dtype=np.bool_)
    for j in range(dil.shape[0]):
        d = dil[j]
        nl = min(n, 4 * d + lmax)
        nr = min(4 * d, n - nl)
        nu = nl + nr
        shift = n - nu  # padded index of u >= nl: pad + shift + u
        for c in range(n_ch):
            # 3X at the kernel's taps and aeon's C_alpha (centre, then -4d .. -d, then
            # +d .. +4d), both in u coordinates
            for g in range(9):
                o = pad + (g - 4) * d
                for u in range(nl):
                    gt[g, c, u] = gm[c, o + u]
                for u in range(nl, nu):
                    gt[g, c, u] = gm[c, o + shift + u]
            for u in range(nl):
                ca[c, u] = am[c, pad + u]
            for u in range(nl, nu):
                ca[c, u] = am[c, pad + shift + u]
            for g in (0, 1, 2, 3, 5, 6, 7, 8):
                o = pad + (g - 4) * d
                for u in range(nl):
                    ca[c, u] += am[c, o + u]
                for u in range(nl, nu):
                    ca[c, u] += am[c, o + shift + u]
        if n_dirty:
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
            i0, i1, i2 = gtab[grp, _I0], gtab[grp, _I0 + 1], gtab[grp, _I0 + 2]
            c0, nc = gtab[grp, _C0], gtab[grp, _NC]
            cached = n - 8 * d - left >= 1  # positions [4d + left, n - 4d) are cached
            if gtab[grp, _PAD]:
                u0, u1 = 0, nu
            elif cached:
                u0, u1 = 4 * d, 4 * d + left
            else:
                u0, u1 = 4 * d, n - 4 * d
            for u in range(u0, u1):
                buf[u] = 0.0
            for q in range(nc):
                c = chan[c0 + q]
                for u in range(u0, u1):
                    buf[u] += ((ca[c, u] + gt[i0, c, u]) + gt[i1, c, u]) + gt[i2, c, u]
            if gtab[grp, _PAD] and cached:
                for u in range(4 * d + left, min(nl, n - 4 * d)):
                    buf[u] = -np.inf  # cached: counted by the histogram
            for f in range(f0, f0 + nf):
                b = biases[f]
                m = 0
                for u in range(u0, u1):
                    m += buf[u] > b
                out[f] += m
            if n_dirty and cached:
                # cached positions that see a frame whose window value differs
                for p in range(4 * d + left, n - 4 * d):
                    if not seen[p]:
                        continue
                    cv = _output_at(am, gm, pad + p, d, chan[c0:c0 + nc], gtab[grp, _I0],
                                    gtab[grp, _I0 + 1], gtab[grp, _I0 + 2])
                    r_new = _rank(cv, bs, f0, nf)
                    r_old = rr[(s0 + p) % n_ring, grp]
                    for i in range(min(r_new, r_old), max(r_new, r_old)):
                        out[perm[f0 + i]] += 1 if r_new > r_old else -1
    return out


class SubtaskStream:
    """A :class:`CompiledSubtask` fed one accelerometer frame at a time (exact, incremental).

    Build it with :meth:`CompiledSubtask.stream`. :meth:`predict_proba` equals
    ``compiled.predict_proba(window[None])[0]`` for ``window`` the last ``window_frames``
    pushed frames as ``(n_axes, window_frames)``; a push updates the counts of the kernel
    positions that become complete, a query computes the rest (see the module docstring).

    Parameters
    ----------
    compiled : CompiledSubtask
    window_frames : int
        Window length in frames (at least ``compiled.min_frames``).

    Attributes
    ----------
    compiled : CompiledSubtask
    window_frames : int
    n_axes : int
    """

    def __init__(self, compiled: CompiledSubtask, window_frames: int) -> None:
        w = int(window_frames)
        if isinstance(window_frames, bool) or w != window_frames or w < compiled.min_frames:
            raise ValueError(f"window_frames must be an integer >= {compiled.min_frames} (the "
                             f"kernels' span), got {window_frames!r}")
        self.compiled = compiled
        self.window_frames = w
        self.n_axes = compiled.n_axes
        ncpc, idx, dil, nfpd, biases = compiled.parameters
        n_ch = self.n_axes * len(compiled.features)
        width = compiled.std_frames
        self._codes = np.array([_CODES[f] for f in compiled.features], dtype=np.int64)
        self._width = int(width)
        left = {"raw": 0, "jerk": 1, "mstd": width - 1}
        self._ch_left = np.repeat([left[f] for f in compiled.features],
                                  self.n_axes).astype(np.int64)
        n_dil = dil.size
        n_grp = 84 * n_dil
        if n_ch == 1:  # aeon's univariate transform: every kernel on the one channel
            ncpc = np.ones(n_grp, dtype=np.int64)
            idx = np.zeros(n_grp, dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(ncpc)[:-1]]).astype(np.int64)
        gtab = np.zeros((n_grp, 10), dtype=np.int64)
        j = np.repeat(np.arange(n_dil), 84)
        k = np.tile(np.arange(84), n_dil)
        gtab[:, _D] = dil[j]
        gtab[:, _PAD] = (j + k) % 2 == 0
        nf = nfpd[j]
        gtab[:, _F0] = np.concatenate([[0], np.cumsum(nf)[:-1]])
        gtab[:, _NF] = nf
        gtab[:, _C0] = starts
        gtab[:, _NC] = ncpc
        gtab[:, _LEFT] = [self._ch_left[idx[s:s + c]].max() for s, c in zip(starts, ncpc,
                                                                              strict=True)]
        gtab[:, _I0:_I0 + 3] = compiled._indices[k]
        self._gtab = gtab.astype(np.int32)
        self._dil = dil.astype(np.int64)
        self._chan = np.ascontiguousarray(idx, dtype=np.int64)
        self._biases = np.ascontiguousarray(biases, dtype=np.float32)
        # each group's biases sorted: a position's comparisons are then one rank
        order = np.lexsort((self._biases, np.repeat(np.arange(n_grp), nf)))
        self._perm = order.astype(np.int64)
        self._bs = self._biases[order]
        # PPV denominators: all positions (padded features) or the unpadded ones
        pad = gtab[:, _PAD].astype(bool)
        n_pos = np.where(pad, w, w - 8 * gtab[:, _D])
        self._n_pos = np.repeat(n_pos, nf).astype(np.float64)
        self._xr = np.zeros((w, self.n_axes))
        self._zr = np.zeros((w, n_ch), dtype=np.float32)
        rank_type = np.int16 if nf.max() < 2**15 else np.int32
        # ranks by (position, group): a push touches one row per dilation
        self._rr = np.zeros((w, n_grp), dtype=rank_type)
        self._hist = np.zeros(self._biases.size + n_grp, dtype=np.int32)
        self._n = 0

    @property
    def n_frames(self) -> int:
        """Frames pushed since the last :meth:`reset`."""
        return self._n

    def reset(self) -> None:
        """Forget every frame (a new stream)."""
        self._hist[:] = 0
        self._n = 0

    def _frames(self, frames: np.ndarray) -> None:
        _push(frames, self._n, self._xr, self._zr, self._rr, self._hist, self._codes,
              self._width, self._dil, self._gtab, self._chan, self._bs)
        self._n += frames.shape[0]

    def push(self, frame) -> None:
        """Append one accelerometer frame ``(n_axes,)``.

        Raises
        ------
        ValueError
            For a frame of another shape or with NaN / infinite values (nothing is pushed).
        """
        x = np.asarray(frame, dtype=np.float64)
        if x.shape != (self.n_axes,):
            raise ValueError(f"frame must have shape ({self.n_axes},), got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("frame contains NaN or infinite values")
        self._frames(x[None])

    def fill(self, frames) -> None:
        """Restart the stream from ``frames`` ``(n_frames, n_axes)``, oldest first.

        Equivalent to :meth:`reset` and one :meth:`push` per frame (e.g. the controller's
        own ring of recent frames after an ADL change).

        Raises
        ------
        ValueError
            For frames of another shape or with NaN / infinite values (the stream is then
            left unchanged).
        """
        x = np.asarray(frames, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_axes or x.shape[0] == 0:
            raise ValueError(f"frames must have shape (n > 0, {self.n_axes}), got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("frames contain NaN or infinite values")
        self.reset()
        self._frames(np.ascontiguousarray(x))

    def _check_full(self) -> None:
        if self._n < self.window_frames:
            raise ValueError(f"the window needs {self.window_frames} frames, "
                             f"{self._n} pushed")

    def window(self) -> np.ndarray:
        """The last ``window_frames`` frames as ``(n_axes, window_frames)``, oldest first."""
        self._check_full()
        return np.roll(self._xr, -(self._n % self.window_frames), axis=0).T.copy()

    def transform(self) -> np.ndarray:
        """MiniRocket features ``(n_features,)`` float32 of the window: equal to
        ``compiled.transform(window[None])[0]``.

        Raises
        ------
        ValueError
            Before ``window_frames`` frames were pushed.
        """
        self._check_full()
        cnt = _query(self._n - 1, self._xr, self._zr, self._rr, self._hist, self._codes,
                     self._width, self._dil, self._gtab, self._chan, self._biases, self._bs,
                     self._perm, self._ch_left)
        return (cnt / self._n_pos).astype(np.float32)

    def predict_proba(self) -> np.ndarray:
        """Posterior ``(len(labels),)`` of the window, as :meth:`CompiledSubtask.predict_proba`.

        Raises
        ------
        ValueError
            Before ``window_frames`` frames were pushed.
        """
        return self.compiled._proba_of_features(self.transform()[None])[0]
