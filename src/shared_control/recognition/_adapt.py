"""Recalibration of a fitted HDC model from a few labelled windows of a new session.

Three updates, each without the old data (see :meth:`HDCClassifier.adapt`):

1. **Channel normalisation**: the per-channel value range is learned again on the new frames
   (same rule as in ``fit``), so a change of electrode impedance or skin contact that scales a
   channel maps its values back onto the levels the prototypes were built with.
2. **Electrode shift**: the array may sit a little elsewhere on the forearm. On the electrode
   grid, a shift ``(dr, dc)`` gives the channel at grid position ``(r, c)`` the item vector of
   position ``((r - dr) mod R, (c - dc) mod C)`` (a permutation of the channel item memory;
   grid holes carry spare vectors so the permutation stays one-to-one). Every shift up to
   ``max_shift`` positions is tried on the new windows against the old prototypes and the one
   with the largest mean margin (similarity to the true class minus the best other) is kept;
   no shift wins ties.
3. **Prototypes**: online bundling with a weight ``w`` on the new session: bit ``i`` of the
   prototype of a class becomes 1 when ``(1 - w) p_old + w p_new > 1/2``, with ``p`` the
   fraction of that class's examples with bit ``i`` set (kept as integer bit counts).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from shared_control import hdc
from shared_control.recognition._validation import check_int, check_real

__all__ = ["DEFAULT_GRID_ROWS", "adapt_recognizer", "blend_memory", "check_grid",
           "choose_shift", "default_grid", "grid_shifts", "value_range"]

#: Rows of the default electrode grid: channel ``k`` at row ``k % 4``, column ``k // 4``.
DEFAULT_GRID_ROWS = 4


def value_range(frames: np.ndarray, clip_quantile: float, missing_value: float | None,
                ) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel ``(low, high)``: the ``q`` / ``1 - q`` quantiles (min / max for ``q = 0``).

    Values equal to ``missing_value`` are left out; a channel with no other value gets 0, 0.
    """
    data = frames
    if missing_value is not None:
        data = np.where(frames == float(missing_value), np.nan, frames)
        empty = np.isnan(data).all(axis=0)
        data[:, empty] = 0.0
    q = float(clip_quantile)
    if q > 0:
        low, high = np.nanquantile(data, [q, 1.0 - q], axis=0)
    else:
        low, high = np.nanmin(data, axis=0), np.nanmax(data, axis=0)
    return (np.ascontiguousarray(low, dtype=np.float64),
            np.ascontiguousarray(high, dtype=np.float64))


def default_grid(n_channels: int) -> np.ndarray:
    """The twin's and the paper's array: channel ``k`` at row ``k % 4``, column ``k // 4``.

    Returns ``(4, ceil(n_channels / 4))`` int, -1 where the grid has no electrode.
    """
    cols = -(-int(n_channels) // DEFAULT_GRID_ROWS)
    grid = np.full((DEFAULT_GRID_ROWS, cols), -1, dtype=np.intp)
    k = np.arange(int(n_channels))
    grid[k % DEFAULT_GRID_ROWS, k // DEFAULT_GRID_ROWS] = k
    return grid


def check_grid(grid, n_channels: int, name: str = "grid") -> np.ndarray:
    """A 2-D integer grid of channel indices (-1 for no electrode), each channel at most once.

    Raises
    ------
    ValueError
        Naming the problem.
    """
    try:
        g = np.asarray(grid)
    except ValueError as exc:
        raise ValueError(f"{name} must be a rectangular 2-D array: {exc}") from None
    if g.ndim != 2 or g.size == 0 or not np.issubdtype(g.dtype, np.integer):
        raise ValueError(f"{name} must be a non-empty 2-D integer array, got {g.dtype} "
                         f"shape {g.shape}")
    used = g[g >= 0]
    if np.any(g < -1) or np.any(used >= n_channels):
        raise ValueError(f"{name} entries must be channel indices 0..{n_channels - 1} or -1")
    if np.unique(used).size != used.size:
        raise ValueError(f"{name} names a channel more than once")
    return g.astype(np.intp)


def grid_shifts(grid: np.ndarray, n_channels: int, max_shift: Sequence[int],
                ) -> list[tuple[tuple[int, int], np.ndarray]]:
    """Every shift ``(dr, dc)`` with ``|dr| <= max_shift[0]``, ``|dc| <= max_shift[1]``.

    Returns ``[((dr, dc), source)]``, no shift first, then by distance: ``source[ch]`` is the
    row of the extended item memory (the ``n_channels`` channel vectors, then one spare per
    grid hole in row-major order) that channel ``ch`` gets. Channels outside the grid keep
    their own vector.
    """
    R, C = grid.shape
    pos = np.full(grid.shape, -1, dtype=np.intp)  # extended-memory row at each position
    holes = np.flatnonzero(grid.ravel() < 0)
    flat = pos.ravel()
    flat[grid.ravel() >= 0] = grid.ravel()[grid.ravel() >= 0]
    flat[holes] = n_channels + np.arange(holes.size)
    cand = [(dr, dc) for dr in range(-int(max_shift[0]), int(max_shift[0]) + 1)
            for dc in range(-int(max_shift[1]), int(max_shift[1]) + 1)]
    cand.sort(key=lambda s: (abs(s[0]) + abs(s[1]), s))
    out = []
    rr, cc = np.nonzero(grid >= 0)
    for dr, dc in cand:
        src = np.arange(n_channels, dtype=np.intp)
        src[grid[rr, cc]] = pos[(rr - dr) % R, (cc - dc) % C]
        out.append(((dr, dc), src))
    return out


def n_holes(grid: np.ndarray) -> int:
    """Positions of the grid without an electrode."""
    return int(np.sum(grid < 0))


def blend_memory(memory: hdc.AssociativeMemory, keys: np.ndarray, vectors: np.ndarray,
                 weight: float | None) -> hdc.AssociativeMemory:
    """A new memory: ``memory`` with ``vectors`` (labelled by ``keys``) bundled in.

    Parameters
    ----------
    memory : AssociativeMemory
    keys : (n,) int
        Memory class of each vector.
    vectors : (n, n_words) uint64
    weight : float in (0, 1] or None
        Weight of the new vectors' bit fractions against the old ones, per class; None adds
        them as plain examples (like ``partial_fit``).
    """
    meta, arrays = memory.to_state()
    classes = list(meta["classes"])
    counts = arrays["counts"].copy()
    n_ex = arrays["n_examples"].copy()
    dim = memory.dim
    for k in np.unique(keys):
        k = int(k)
        sel = vectors[keys == k]
        bits = hdc.unpack(sel, dim).sum(axis=0, dtype=np.int64)
        m = sel.shape[0]
        if k not in classes:
            classes.append(k)
            counts = np.vstack([counts, bits[None, :]])
            n_ex = np.append(n_ex, m)
            continue
        i = classes.index(k)
        total = int(n_ex[i]) + m
        if weight is None or n_ex[i] == 0:
            counts[i] += bits
        else:
            p = (1.0 - weight) * counts[i] / n_ex[i] + weight * bits / m
            counts[i] = np.clip(np.rint(p * total), 0, total).astype(np.int64)
        n_ex[i] = total
    meta["classes"] = classes
    arrays.update(counts=counts, n_examples=n_ex.astype(np.int64))
    return hdc.AssociativeMemory.from_state(meta, arrays)


def choose_shift(clf, encode, idx: np.ndarray, grid: np.ndarray,
                 max_shift: tuple[int, int]) -> tuple[int, int]:
    """Set the channel item memory to the grid shift with the best mean margin on
    ``encode()`` (window vectors whose classes are ``idx``); returns the shift."""
    gen = np.random.default_rng(int(clf._spatial_tie[0] >> np.uint64(1)))
    extended = np.concatenate([clf.channel_vectors_,
                               hdc.random(n_holes(grid), int(clf.dim), gen)])
    rows = np.arange(idx.size)
    best, best_score = (0, 0), -np.inf
    for shift, src in grid_shifts(grid, clf.n_channels_, max_shift):
        clf._set_channel_vectors(extended[src])
        sims = clf.similarity_encoded(encode())
        true = sims[rows, idx]
        sims[rows, idx] = -np.inf
        score = float(np.mean(true - sims.max(axis=1))) if sims.shape[1] > 1 else float(
            np.mean(true))
        if score > best_score + 1e-12:
            best, best_score, best_src = shift, score, src
    clf._set_channel_vectors(extended[best_src])
    return best


def adapt_recognizer(rec, trials: list, *, weight: float | None, renormalize: bool, shift: bool,
                     max_shift):
    """:meth:`ADLRecognizer.adapt` on checked trials (same ADLs, same channel count)."""
    if weight is not None:
        weight = check_real(weight, "weight", 0.0, 1.0, low_open=True)
    ms = tuple(check_int(m, "max_shift", 0) for m in np.atleast_1d(max_shift))
    if len(ms) != 2:
        raise ValueError(f"max_shift must be (rows, cols), got {max_shift!r}")
    clf = rec.classifier_
    for t in trials:
        clf._check_frames(t.emg)  # finite, right shape: nothing changes on bad input
    if renormalize:
        frames = np.concatenate([np.asarray(t.emg, dtype=np.float64) for t in trials])
        clf._set_range(*value_range(frames, clf.clip_quantile, clf.missing_value))
        clf._set_anchor(frames)

    def encode():
        vecs, labels, ind = [], [], []
        for t in trials:
            v, lab, iv, il = rec._encode_trial(clf, t, rec.recurrent_.get(t.adl, ()))
            if lab:
                vecs.append(v)
                labels.extend(lab)
            ind.append((t.adl, iv, il))
        if not vecs:
            raise ValueError(f"no trial has window_frames={rec.window_frames} frames: nothing "
                             "to adapt on")
        return np.concatenate(vecs), labels, ind

    vecs, labels, _ = encode()
    rec.shift_ = (0, 0)
    if shift:
        known = np.isin(np.array(labels), clf.classes_)
        if known.any():
            idx = clf._label_index(np.array(labels)[known])
            grid = check_grid(rec.electrode_grid_, clf.n_channels_, "electrode_grid")
            rec.shift_ = choose_shift(clf, lambda: encode()[0][known], idx, grid, ms)
    vecs, labels, ind = encode()
    rec._add_prototypes(labels)
    idx = clf._label_index(np.array(labels))
    clf.memory_ = blend_memory(clf.memory_, idx, vecs, weight)
    np.add.at(clf.n_examples_, idx, 1)
    for ind_clf in rec.indicators_.values():
        ind_clf._adopt_encoder(clf)
    for adl, iv, il in ind:
        ind_clf = rec.indicators_.get(adl)
        if ind_clf is None or not il:
            continue
        new = sorted(set(il) - set(ind_clf.classes_.tolist()))
        if new:
            ind_clf._add_classes(new)
        k = ind_clf._label_index(np.array(il))
        ind_clf.memory_ = blend_memory(ind_clf.memory_, k, np.stack(iv), weight)
        np.add.at(ind_clf.n_examples_, k, 1)
    return rec
