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
``window_frames`` ranks to know what leaves. The other positions of a window (the truncated
kernels at both ends for aeon's padded features, and the positions that see window-local
derived values) are computed from the window's own derived channels, computed as
:func:`derived_channels` does. ``C`` is summed in aeon's order in float32, so the counts, hence
the features, are bit-identical to aeon's.

Preparing the next window: such a position's output depends on the window's frames up to its
last tap inside the window (its *ready index*), and all but a few are ready before the
window's last frame: the left ones (``p < 4d + left``, ready at ``p + 4d``) long before, and a
right-edge one ``p = n - 1 - l - g d`` (``g = 0 .. 3``, ``0 <= l < d``) ``l`` frames before.
Only ``4`` positions per dilation (``l = 0``, plus ``p = n - 1 - 4d`` of the groups without a
cache) need the newest frame. With ``query_every = k`` the stream expects a query ``k`` frames
after the last one (or at the first full window, or ``k`` frames after a :meth:`fill`), and
the ``k - 1`` pushes before it prepare that window: its derived channels so far and the
comparisons of its ready positions, in slices of about equal cost (a cost model of the
positions per ready index); the push of the query's own frame does none. A query finishes
whatever its window lacks (everything, for a window that was not the expected one), so it is
exact at any frame. Accumulating on the pushes partial sums of those last positions does not
pay: in aeon's order a position's centre comes first and its gamma taps after all the alpha
taps, so only the channel-wise alpha sums before the newest frame's tap could move (about 6 us
of the query's 40 us of positions, measured); the per-kernel additions and comparisons all
come after it. The recount of dirty frames (below) stays at query time too.

The moving std of a window comes from cumulative sums started at the window's first frame, so
its float32 value at a frame can differ by one unit in the last place between windows (and
from the stream's own value). A query compares the window's values with those the cached
positions were computed with and recounts the cached positions that see a differing frame;
this keeps the result exact and is rare (none on the synthetic twin's data).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shared_control._numbers import check_number
from shared_control.recognition._sliding_kernels import (
    _C0,
    _D,
    _DONE,
    _F0,
    _HI,
    _I0,
    _LEFT,
    _LO,
    _N_COLS,
    _NC,
    _NF,
    _NREG,
    _PAD,
    _T,
    _advance,
    _push,
    _query,
)

__all__ = ["SubtaskStream"]

#: Codes of the channel groups of ``derived_channels`` in the numba kernels.
_CODES = {"raw": 0, "mstd": 1, "jerk": 2}


def _step_costs(gtab: np.ndarray, n: int) -> np.ndarray:
    """Cost ``(n,)`` of preparing the positions of each ready index of a window.

    Its count of (position, group) pairs, the regular ones (below ``n - 4d``) weighted 1.25:
    a least-squares fit of the time of random slices gave about 9.6 ns per regular pair,
    7.7 ns per right-edge pair (longer runs of positions) and 20 us per call, whatever the
    groups' channel and feature counts.
    """
    cost = np.zeros(n)
    for j in range(gtab.shape[0] // 84):
        rows = gtab[84 * j:84 * j + 84]
        d, nreg = int(rows[0, _D]), int(rows[0, _NREG])
        p = np.arange(nreg)
        inc = (p >= rows[:, _LO, None]) & (p < rows[:, _HI, None])
        cost[p + 4 * d] += 1.25 * inc.sum(axis=0)
        cost[n - d:] += 4 * rows[:, _PAD].sum()
    return cost


class SubtaskStream:
    """A :class:`CompiledSubtask` fed one accelerometer frame at a time (exact, incremental).

    Build it with :meth:`CompiledSubtask.stream`. :meth:`predict_proba` equals
    ``compiled.predict_proba(window[None])[0]`` for ``window`` the last ``window_frames``
    pushed frames as ``(n_axes, window_frames)``; a push updates the counts of the kernel
    positions that become complete and prepares the window of the next expected query, a
    query computes the rest (see the module docstring).

    Parameters
    ----------
    compiled : CompiledSubtask
    window_frames : int
        Window length in frames (at least ``compiled.min_frames``).
    query_every : int, default 1
        Frames between the queries the caller makes: the stream expects the next query
        ``query_every`` frames after the last one (or at the first full window, or
        ``query_every`` frames after a :meth:`fill`) and spreads the part of that query's
        work that does not need the newest frame over the pushes before it. Any other query
        is exact too, it only computes more itself. ``1`` prepares nothing.

    Attributes
    ----------
    compiled : CompiledSubtask
    window_frames : int
    query_every : int
    n_axes : int
    """

    def __init__(self, compiled: Any, window_frames: int,
                 query_every: int = 1) -> None:
        # the shortest window is the kernels' span
        w = check_number(window_frames, "window_frames", low=compiled.min_frames, integer=True)
        every = check_number(query_every, "query_every", low=1, integer=True)
        self.compiled = compiled
        self.window_frames = w
        self.query_every = every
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
        gtab = np.zeros((n_grp, _N_COLS), dtype=np.int64)
        j = np.repeat(np.arange(n_dil), 84)
        k = np.tile(np.arange(84), n_dil)
        d = dil[j].astype(np.int64)
        gtab[:, _D] = d
        gtab[:, _PAD] = (j + k) % 2 == 0
        nf = nfpd[j]
        gtab[:, _F0] = np.concatenate([[0], np.cumsum(nf)[:-1]])
        gtab[:, _NF] = nf
        gtab[:, _C0] = starts
        gtab[:, _NC] = ncpc
        gtab[:, _LEFT] = [self._ch_left[idx[s:s + c]].max() for s, c in zip(starts, ncpc,
                                                                              strict=True)]
        gtab[:, _I0:_I0 + 3] = compiled._indices[k]
        # uncached positions below n - 4d: padded groups from 0, the others from 4d, up to the
        # cache's first position (or n - 4d when nothing is cached)
        cached = w - 8 * d - gtab[:, _LEFT] >= 1
        gtab[:, _LO] = np.where(gtab[:, _PAD] == 1, 0, 4 * d)
        gtab[:, _HI] = np.where(cached, 4 * d + gtab[:, _LEFT], w - 4 * d)
        gtab[:, _NREG] = np.repeat(gtab[:, _HI].reshape(n_dil, 84).max(axis=1), 84)
        self._gtab = gtab.astype(np.int32)
        self._dil = dil.astype(np.int64)
        self._chan = np.ascontiguousarray(idx, dtype=np.int64)
        self._biases = np.ascontiguousarray(biases, dtype=np.float32)
        # each group's biases sorted: a position's comparisons are then one rank
        order = np.lexsort((self._biases, np.repeat(np.arange(n_grp), nf)))
        self._perm = order.astype(np.int32)
        self._bs = self._biases[order]
        # PPV of each count: over all positions (padded features) or the unpadded ones
        n_pos = np.concatenate([[w], w - 8 * dil.astype(np.float64)])
        self._ppv = (np.arange(w + 1) / n_pos[:, None]).astype(np.float32)
        self._xr = np.zeros((w, self.n_axes))
        self._zr = np.zeros((w, n_ch), dtype=np.float32)
        rank_type = np.int16 if nf.max() < 2**15 else np.int32
        # ranks by (position, group): a push touches one row per dilation
        self._rr = np.zeros((w, n_grp), dtype=rank_type)
        self._hist = np.zeros(self._biases.size + n_grp, dtype=np.int32)
        # the prepared window (slot): header, -z and 3z between zero pads, cumulative sums of
        # the moving std, dirty frames, counts of the uncached positions; and scratch arrays
        pad = 4 * int(dil.max())
        self._st = np.full(3, -1, dtype=np.int64)
        self._am = np.zeros((n_ch, w + 2 * pad), dtype=np.float32)
        self._gm = np.zeros((n_ch, w + 2 * pad), dtype=np.float32)
        self._c1 = np.zeros((self.n_axes, w + 1))
        self._c2 = np.zeros((self.n_axes, w + 1))
        self._dirty = np.zeros(w, dtype=np.bool_)
        self._cnt = np.zeros(self._biases.size, dtype=np.int32)
        self._work = np.zeros((11, n_ch, w), dtype=np.float32)
        self._pos = np.zeros(w, dtype=np.int64)
        self._out = np.zeros(self._biases.size, dtype=np.int64)
        self._feat = np.zeros(self._biases.size, dtype=np.float32)
        # the window index the i-th of the k - 1 pushes before a query prepares up to
        # (cumulative cost i / (k - 1) of the whole, all but the last frame's)
        cum = np.cumsum(_step_costs(gtab, w))
        frac = np.arange(1, every) / max(every - 1, 1)
        self._goal = np.concatenate([[-1], np.searchsorted(cum, frac * cum[w - 2], "right")
                                     - 1]).astype(np.int64)
        self._goal[-1] = w - 2
        self._n = 0
        self._anchor = w - every  # the frame count of the last query (as expected)

    @property
    def n_frames(self) -> int:
        """Frames pushed since the last :meth:`reset`."""
        return self._n

    def reset(self) -> None:
        """Forget every frame (a new stream)."""
        self._hist[:] = 0
        self._n = 0
        self._st[_T] = -1
        self._anchor = self.window_frames - self.query_every

    def _frames(self, frames: np.ndarray) -> None:
        _push(frames, self._n, self._xr, self._zr, self._rr, self._hist, self._codes,
              self._width, self._dil, self._gtab, self._chan, self._bs)
        self._n += frames.shape[0]

    def _advance(self, t_last: int, q_to: int) -> None:
        _advance(t_last, q_to, self._st, self._am, self._gm, self._c1, self._c2, self._dirty,
                 self._cnt, self._work, self._pos, self._xr, self._zr, self._codes,
                 self._width, self._ch_left, self._dil, self._gtab, self._chan, self._biases)

    def _prepare(self) -> None:
        # After a push: a slice of the expected query's window (none on its own frame).
        k, m, w = self.query_every, self._n, self.window_frames
        i = m - self._anchor
        if k < 2 or i < 1:
            return
        i = (i - 1) % k + 1  # a skipped query: the schedule goes on
        if i == k:
            return
        t_last = m + k - i - 1
        q = min(self._goal[i], m - 1 - (t_last - w + 1))
        if q >= 0 and (self._st[_T] != t_last or q > self._st[_DONE]):
            self._advance(t_last, q)

    def push(self, frame, prepare: bool = True) -> None:
        """Append one accelerometer frame ``(n_axes,)``.

        With ``prepare=False`` the push does not prepare its share of the next query (a
        frame with other heavy work, e.g. an ADL recognition): the next push, or the query,
        does it. The features are the same either way.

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
        if prepare:
            self._prepare()

    def fill(self, frames, next_query_in: int | None = None) -> None:
        """Restart the stream from ``frames`` ``(n_frames, n_axes)``, oldest first.

        Equivalent to :meth:`reset` and one :meth:`push` per frame (e.g. the controller's
        own ring of recent frames after an ADL change), except for the preparation of the
        next query: it is expected ``next_query_in`` frames after the last of ``frames``
        (default ``query_every``; at the first full window if that comes later), and the
        fill prepares the share of the pushes that the shorter wait leaves out (nothing with
        the default).

        Parameters
        ----------
        frames : (n_frames, n_axes) array_like
        next_query_in : int, optional
            Pushes until the next query, 1 to ``query_every``.

        Raises
        ------
        ValueError
            For frames of another shape or with NaN / infinite values, or ``next_query_in``
            out of range (the stream is then left unchanged).
        """
        x = np.asarray(frames, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_axes or x.shape[0] == 0:
            raise ValueError(f"frames must have shape (n > 0, {self.n_axes}), got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("frames contain NaN or infinite values")
        k = self.query_every
        q = k if next_query_in is None else check_number(next_query_in, "next_query_in", low=1,
                                                         high=k, integer=True)
        self.reset()
        self._frames(np.ascontiguousarray(x))
        self._anchor = max(self._n + q - k, self.window_frames - k)
        if q < k:
            self._prepare()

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
        return self._features().copy()

    def _features(self) -> np.ndarray:
        # The window's features, in a buffer that the next query overwrites.
        self._check_full()
        _query(self._n - 1, self._st, self._am, self._gm, self._c1, self._c2, self._dirty,
               self._cnt, self._work, self._pos, self._out, self._feat, self._xr, self._zr,
               self._rr, self._hist, self._codes, self._width, self._ch_left, self._dil,
               self._gtab, self._chan, self._biases, self._bs, self._perm, self._ppv)
        self._anchor = self._n
        return self._feat

    def predict_proba(self) -> np.ndarray:
        """Posterior ``(len(labels),)`` of the window, as :meth:`CompiledSubtask.predict_proba`.

        Raises
        ------
        ValueError
            Before ``window_frames`` frames were pushed.
        """
        return self.compiled._proba_of_features(self._features()[None])[0]
