"""Shared synthetic data of the recognition tests (small, fast, deterministic)."""

from __future__ import annotations

import zlib

import numpy as np

from shared_control.data import Dataset, Trial

#: EMG channels and hypervector dimension of the small ADL data.
C = 12
DIM = 1024
#: 4 x 84 MiniRocket kernels keeps the tests fast.
NK = 336


def adl_trial(adl: str, k: int, seed: int) -> Trial:
    """ADL 'a' or 'b': reach (30 frames), then a loop x / y repeated 3 times, then done (20).

    Each sub-task has its own EMG pattern per ADL; the last repetition of the loop carries a
    strong extra cue on channel 0 near its end, which the indicator must pick up.
    """
    rng = np.random.default_rng(seed)
    pat = {lab: np.random.default_rng(zlib.crc32(f"{adl}/{lab}".encode())).random(C)
           for lab in ("reach", "x", "y", "done")}
    plan = [("reach", 30, False)]
    for r in range(3):
        plan += [("x", 25, r == 2), ("y", 25, r == 2)]
    plan += [("done", 20, False)]
    emg, sub, seg, last = [], [], [], []
    for i, (lab, n, lr) in enumerate(plan):
        e = pat[lab][None, :] + 0.15 * rng.standard_normal((n, C))
        if lr:
            e[-10:, 0] += 2.0
        emg.append(np.abs(e))
        sub += [lab] * n
        seg += [i] * n
        last += [lr] * n
    n = len(sub)
    return Trial("S1", adl, k, np.concatenate(emg), np.zeros((n, 3)), np.array(sub),
                 np.array(seg), np.array(["no_contact"] * n), np.array(last))



def adl_dataset() -> Dataset:
    """Two ADLs x four trials of :func:`adl_trial`."""
    return Dataset([adl_trial(a, k, 10 * k + (a == "b")) for a in ("a", "b") for k in range(4)])


def motions(n=48, t=40, seed=0):
    # Three sub-task classes with different movement: still, slow sway, fast shake.
    rng = np.random.default_rng(seed)
    y = np.arange(n) % 3
    tt = np.arange(t) / 20.0
    X = np.empty((n, 3, t))
    for i, c in enumerate(y):
        f = (0.0, 0.5, 3.0)[c]
        ph = rng.uniform(0, 2 * np.pi, 3)
        X[i] = (np.array([[0.0], [0.0], [1.0]]) + 0.3 * np.sin(2 * np.pi * f * tt + ph[:, None])
                + 0.05 * rng.standard_normal((3, t)))
    return X, np.array(["still", "sway", "shake"])[y]

