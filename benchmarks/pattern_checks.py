"""Can a statistic of the EMG window tell a reversed, shifted or permuted array from another day?

Three statistics of the 10-frame window (``SIGNAL_WINDOW_FRAMES``), each divided by its limit
fitted on the training frames, measured on the windows at or above half the fitted rest level
(where ``emg_pattern`` is checked):

- ``pattern``: the shipped ``emg_pattern`` distance (``SignalStats.pattern_distance`` over its
  ``pattern_limit``, which is 3.5x the training windows' 99.9th percentile);
- ``shape_knn``: the RMS distance of the window's log level minus its mean over the channels
  (blind to a common gain) to the nearest training window's, over the 99.9th percentile of the
  training windows' leave-one-trial-out distance;
- ``fluctuation``: the mean over the window's frames of ``d' P d / n_channels``, ``d`` the
  frame's log MAV minus the window's mean (blind to any per-channel gain) and ``P`` the inverse
  of the pooled training deviations' covariance (shrunk 0.2 to its diagonal), over the
  training windows' 99.9th percentile.

On twin seed 0 (the tuning seed), user S1, fitted on trials 0-3 of every ADL and run on the
held-out trial 4 of every ADL; and on the real flexemg recordings (``../shared/data/flexemg``,
subject 001, fitted on the gesture frames of ``001-Session1Train``, run on the used frames of
the three test sessions, other days among them). Faults: none, channels reversed, shifted by
one electrode, permuted (one seeded draw).

Run (writes ``benchmarks/results/pattern_checks.json``; about 3 minutes)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/pattern_checks.py
"""

from __future__ import annotations

import json
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from _provenance import commit, machine  # this directory
from shared_control.control._rest import rest_level
from shared_control.control._sensors import SIGNAL_WINDOW_FRAMES, SignalStats, _windows
from shared_control.data import default_profile, load_flexemg
from shared_control.data.synthetic import generate

_HERE = Path(__file__).resolve().parent
_FLEX = _HERE.parents[1] / "shared" / "data" / "flexemg"
_FLEX_TEST = ("001-Session1Test", "001-Session2Test", "001-Session3Test")
SEED = 0
W = SIGNAL_WINDOW_FRAMES
_SHRINK = 0.2
_REF_EVERY = 5  # training windows kept as nearest-neighbour references
_PCTS = (0.1, 5.0, 50.0, 99.9, 100.0)


def _log(x):
    return np.log(np.maximum(x, 1e-9))


def _shapes(emg):
    lv = _log(_windows(emg, W))
    return lv - lv.mean(axis=1, keepdims=True)


def _nearest(x, ref):
    """Each row's RMS distance to its nearest row of ``ref``."""
    if not len(x):
        return np.zeros(0)
    r2 = (ref * ref).sum(axis=1)
    d2 = [((x[i:i + 512] ** 2).sum(axis=1)[:, None] + r2 - 2.0 * x[i:i + 512] @ ref.T).min(axis=1)
          for i in range(0, len(x), 512)]
    return np.sqrt(np.maximum(np.concatenate(d2), 0.0) / x.shape[1])


def _deviations(emg):
    lg = _log(emg)
    idx = np.arange(W)[None, :] + np.arange(len(lg) - W + 1)[:, None]
    seg = lg[idx]  # (windows, W, channels)
    return seg - seg.mean(axis=1, keepdims=True)


class _Fitted:
    def __init__(self, train):
        rng = np.random.default_rng(SEED)
        self.gate = 0.5 * rest_level([SimpleNamespace(emg=e) for e in train])
        self.stats = SignalStats.of([SimpleNamespace(
            emg=e, acc=[0.0, 0.0, 1.0] + 0.01 * rng.standard_normal((len(e), 3)),
            n_frames=len(e)) for e in train])
        shapes = [_shapes(e)[::_REF_EVERY] for e in train]
        self.ref = np.concatenate(shapes)
        loo = [_nearest(s, np.concatenate([t for j, t in enumerate(shapes) if j != i]))
               for i, s in enumerate(shapes)]
        self.knn_limit = float(np.percentile(np.concatenate(loo), 99.9))
        dev = np.concatenate([_deviations(e).reshape(-1, e.shape[1]) for e in train])
        cov = np.cov(dev.T)
        cov = (1 - _SHRINK) * cov + _SHRINK * np.diag(np.diag(cov))
        self.precision = np.linalg.inv(cov + np.eye(len(cov)) * 1e-9 * np.trace(cov) / len(cov))
        self.fluct_limit = float(np.percentile(np.concatenate(
            [self._fluct(e) for e in train]), 99.9))

    def _fluct(self, emg):
        d = _deviations(emg)
        return np.einsum("wtj,jk,wtk->wt", d, self.precision, d).mean(axis=1) / d.shape[2]

    def measure(self, emg):
        """Per active window: each statistic over its limit."""
        active = _windows(emg, W).mean(axis=1) >= self.gate
        means = _windows(emg, W)[active]
        return {"pattern": np.array([self.stats.pattern_distance(_log(m)) for m in means])
                / self.stats.pattern_limit,
                "shape_knn": _nearest(_shapes(emg)[active], self.ref) / self.knn_limit,
                "fluctuation": self._fluct(emg)[active] / self.fluct_limit}


def _faults(n):
    perm = np.random.default_rng(SEED).permutation(n)
    return {"clean": lambda e: e, "reversed": lambda e: e[:, ::-1],
            "shifted": lambda e: np.roll(e, 1, axis=1), "permuted": lambda e: e[:, perm]}


def _table(fitted, tests):
    out = {}
    for name, emgs in tests.items():
        for fault, f in _faults(emgs[0].shape[1]).items():
            got = [fitted.measure(f(e)) for e in emgs]
            out.setdefault(name, {})[fault] = {
                k: {"n_windows": int(sum(len(g[k]) for g in got)),
                    "percentiles": dict(zip(map(str, _PCTS), np.percentile(
                        np.concatenate([g[k] for g in got]), _PCTS).round(3).tolist(),
                        strict=True)),
                    "share_above_1": float(np.mean(np.concatenate([g[k] for g in got]) > 1.0))}
                for k in got[0]}
    return out


def main() -> None:
    t0 = time.perf_counter()
    data = generate(default_profile(), n_subjects=2, seed=SEED, trials=range(5)).select(
        subject="S1")
    twin = _Fitted([t.emg for t in data.trials if t.trial < 4])
    table = {"twin": _table(twin, {"S1 trial 4": [t.emg for t in data.trials
                                                  if t.trial == 4]})}
    if _FLEX.is_dir():
        train = load_flexemg(_FLEX / "001-Session1Train", normalization="none")
        flex = _Fitted([t.emg[t.labels != "rest"] for t in train.trials])
        table["flexemg"] = _table(flex, {n: [t.emg[t.used] for t in load_flexemg(
            _FLEX / n, normalization="none").trials] for n in _FLEX_TEST})
    for ds, rows in table.items():
        for name, faults in rows.items():
            for fault, stats in faults.items():
                cells = "  ".join(f"{k} p5 {v['percentiles']['5.0']:5.2f} p50 "
                                  f"{v['percentiles']['50.0']:5.2f} max "
                                  f"{v['percentiles']['100.0']:5.2f}" for k, v in stats.items())
                print(f"{ds:8s} {name:17s} {fault:9s} {cells}")
    path = _HERE / "results" / "pattern_checks.json"
    out = {"command": "python benchmarks/pattern_checks.py " + " ".join(sys.argv[1:]),
           "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1), "seed": SEED,
           "window_frames": W, "percentiles": list(_PCTS), "table": table}
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"results: {path}; wall {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
