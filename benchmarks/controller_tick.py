"""Latency of ``SharedController.step`` over a long stream, with a per-layer breakdown.

Fits the controller at D = 10,000 (10,000 MiniRocket kernels) on four trials per ADL of one
synthetic subject, then streams the six held-out trials back to back (about 10,000 frames,
with ADL changes) through ``step`` and times every call. Each layer's calls are timed too, so
the slowest frames can be attributed. Run::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/controller_tick.py [--dim 10000]

The last line is ``p50_ms=... p99_ms=... max_ms=...`` (target: p99 under 2 ms).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from shared_control.control import SharedController
from shared_control.data import default_profile
from shared_control.data.synthetic import generate

_CLOCK = time.perf_counter


class _Timed:
    """Proxy that times the named methods of an object into ``sink[name]``."""

    def __init__(self, target, names, sink, prefix=""):
        self._target, self._names, self._sink, self._prefix = target, set(names), sink, prefix

    def __getattr__(self, name):
        attr = getattr(self._target, name)
        if name not in self._names or not callable(attr):
            return attr
        sink, key = self._sink, self._prefix + name

        def timed(*args, **kwargs):
            t = _CLOCK()
            try:
                return attr(*args, **kwargs)
            finally:
                sink[key] += _CLOCK() - t

        return timed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--kernels", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=1, help="stream the test trials N times")
    args = ap.parse_args()

    profile = default_profile()
    data = generate(profile, n_subjects=1, n_trials=5, seed=0)
    train, test = data.select(trials=[0, 1, 2, 3]), data.select(trials=[4])
    t0 = _CLOCK()
    ctrl = SharedController(profile, dim=args.dim, n_kernels=args.kernels, random_state=0)
    ctrl.fit(train)
    ctrl.precompute_recall()
    print(f"fit: {_CLOCK() - t0:.1f} s (D={args.dim}, {args.kernels} kernels, "
          f"{len(train)} trials)")

    emg = np.concatenate([t.emg for t in test.trials] * args.repeat)
    acc = np.concatenate([t.acc for t in test.trials] * args.repeat)
    force = np.concatenate([t.force_state for t in test.trials] * args.repeat).astype(str)
    n = emg.shape[0]

    # Warm-up stream (numba dispatch, caches), then the timed one from a fresh state.
    for i in range(300):
        ctrl.step(emg[i], acc[i], force[i], timestamp_s=i * 0.05)
    ctrl.reset()

    sink: dict[str, float] = defaultdict(float)
    layers = ctrl.layers_
    ctrl.layers_ = _Timed(layers, {"subtask_proba", "recall"}, sink, "")
    ctrl._emg = _Timed(ctrl._emg, {"push", "adl_proba", "indicator_states"}, sink, "emg.")
    names = ("emg.push", "emg.adl_proba", "subtask_proba", "emg.indicator_states", "recall")
    total = np.empty(n)
    per = {k: np.zeros(n) for k in names}
    for i in range(n):
        for k in names:
            sink[k] = 0.0
        t = _CLOCK()
        ctrl.step(emg[i], acc[i], force[i], timestamp_s=i * 0.05)
        total[i] = _CLOCK() - t
        for k in names:
            per[k][i] = sink[k]
    ctrl.layers_ = layers

    ms = total * 1e3
    print(f"stream: {n} frames ({n / 20:.0f} s of data) in {total.sum():.2f} s")
    print(f"{'part':22s} {'calls':>6s} {'mean_ms':>8s} {'max_ms':>8s} {'share':>6s}")
    for k in names:
        v = per[k] * 1e3
        calls = int(np.count_nonzero(v))
        mean = v[v > 0].mean() if calls else 0.0
        print(f"{k:22s} {calls:6d} {mean:8.3f} {v.max():8.3f} {v.sum() / ms.sum():6.1%}")
    rest = ms - sum(per[k] for k in names) * 1e3
    print(f"{'controller logic':22s} {n:6d} {rest.mean():8.3f} {rest.max():8.3f} "
          f"{rest.sum() / ms.sum():6.1%}")
    heavy = per["subtask_proba"] > 0
    adl = per["emg.adl_proba"] > 0
    print(f"frames with the sub-task classifier: {heavy.sum()} "
          f"(p99 {np.percentile(ms[heavy], 99):.3f} ms); with the ADL recognizer: {adl.sum()} "
          f"(p99 {np.percentile(ms[adl], 99):.3f} ms); both: {int((heavy & adl).sum())}")
    light = ~(heavy | adl)
    print(f"other frames: p50 {np.percentile(ms[light], 50):.3f} ms, "
          f"p99 {np.percentile(ms[light], 99):.3f} ms")
    print(f"p50_ms={np.percentile(ms, 50):.3f} p99_ms={np.percentile(ms, 99):.3f} "
          f"max_ms={ms.max():.3f}")


if __name__ == "__main__":
    main()
