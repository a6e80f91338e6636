"""Hand-made open_jar / comb_hair trials shared by the intent tests."""

from __future__ import annotations

import numpy as np


def jar_trial(n_repeats: int) -> tuple[list[str], list[int]]:
    """open_jar: grasp, (untwist, realign) * n, place_cap, release; indicator on the last round."""
    seq, ind = ["grasp"], [0]
    for r in range(n_repeats):
        last = int(r == n_repeats - 1)
        seq += ["untwist", "realign"]
        ind += [last, last]
    seq += ["place_cap", "release"]
    ind += [0, 0]
    return seq, ind


def comb_trial(n_strokes: int) -> tuple[list[str], list[int]]:
    """comb_hair: pick_up, comb * n (self-loop), put_down."""
    seq = ["pick_up"] + ["comb"] * n_strokes + ["put_down"]
    ind = [0] + [0] * (n_strokes - 1) + [1, 0]
    return seq, ind


def corpus(seed: int = 0, n: int = 12) -> tuple[list[tuple[str, list[str]]], list[list[int]]]:
    rng = np.random.default_rng(seed)
    seqs, inds = [], []
    for _ in range(n):
        s, i = jar_trial(int(rng.integers(2, 6)))
        seqs.append(("open_jar", s))
        inds.append(i)
        s, i = comb_trial(int(rng.integers(2, 8)))
        seqs.append(("comb_hair", s))
        inds.append(i)
    return seqs, inds
