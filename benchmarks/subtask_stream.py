"""Sub-task posterior of a sliding accelerometer window: full transform vs SubtaskStream.

Fits a MiniRocket :class:`SubtaskClassifier` (10,000 kernels, features raw + mstd + jerk) on
the 100-frame segment windows of one synthetic subject's ``open_jar`` trials, compiles it, then
streams a held-out trial frame by frame as the controller does: a query every 5 frames. Per
query it times the full ``CompiledSubtask.predict_proba(window[None])`` and the stream's share
(5 ``push`` + 1 ``predict_proba``), alternating the two on the same frames so that both see
the same machine load, and checks that both give the same posterior. Run::

    NUMBA_CACHE_DIR=.numba-cache nice -n 10 .venv/bin/python benchmarks/subtask_stream.py

The last line is ``full_p50_ms=... full_p99_ms=... stream_p50_ms=... stream_p99_ms=...
ratio_p50=... ratio_p99=...`` (wall time; full / stream for the ratios); the line before gives
the mean thread CPU time of both, which a loaded machine inflates less.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.recognition import SubtaskClassifier, subtask_windows

_CLOCK = time.perf_counter


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kernels", type=int, default=10_000)
    ap.add_argument("--window", type=int, default=100, help="window, frames")
    ap.add_argument("--every", type=int, default=5, help="frames between queries")
    ap.add_argument("--repeat", type=int, default=2, help="passes over the held-out trials")
    args = ap.parse_args(argv)

    ds = generate(default_profile(), n_subjects=1, n_trials=5, seed=0, adls=["open_jar"])
    train, test = ds.exclude(trials=4), ds.select(trials=4)
    xs, ys = zip(*(subtask_windows(t, args.window) for t in train), strict=True)
    t0 = _CLOCK()
    clf = SubtaskClassifier(n_kernels=args.kernels, features=("raw", "mstd", "jerk"),
                            random_state=0).fit(np.concatenate(xs), np.concatenate(ys))
    c = clf.compile()
    print(f"fit {clf.n_kernels} kernels on {sum(len(y) for y in ys)} windows: "
          f"{_CLOCK() - t0:.1f} s; dilations {c.parameters[2].tolist()}, "
          f"{c.parameters[4].size} features")

    acc = np.concatenate([t.acc for t in test.trials] * args.repeat)
    w, k = args.window, args.every
    stream = c.stream(w)
    t0 = _CLOCK()
    stream.fill(acc[:w])
    stream.predict_proba()
    print(f"first fill + query (numba compile or cache load): {_CLOCK() - t0:.2f} s")
    t0 = _CLOCK()
    stream.fill(acc[:w])
    print(f"fill from {w} frames (restart after an ADL change): "
          f"{1e3 * (_CLOCK() - t0):.2f} ms")
    c.predict_proba(acc[:w].T[None])
    full, inc, push, query, cpu_full, cpu_inc = [], [], [], [], [], []
    worst = 0.0
    for t in range(w, acc.shape[0] - k, k):
        ca, a = time.thread_time(), _CLOCK()
        for i in range(t, t + k):
            stream.push(acc[i])
        b = _CLOCK()
        p = stream.predict_proba()
        e, ce = _CLOCK(), time.thread_time()
        want = c.predict_proba(acc[t + k - w : t + k].T[None])[0]
        f, cf = _CLOCK(), time.thread_time()
        full.append(f - e)
        inc.append(e - a)
        push.append((b - a) / k)
        query.append(e - b)
        cpu_full.append(cf - ce)
        cpu_inc.append(ce - ca)
        worst = max(worst, float(np.abs(p - want).max()))
    full, inc = 1e3 * np.array(full), 1e3 * np.array(inc)
    push, query = 1e3 * np.array(push), 1e3 * np.array(query)
    print(f"{len(full)} queries of {w}-frame windows (one every {k} frames), "
          f"max |stream - full| posterior difference {worst:.1e}")
    for name, ms in (("full predict_proba", full), (f"stream {k} push + query", inc),
                     ("  one push", push), ("  one query", query)):
        print(f"{name:24s} p50 {np.percentile(ms, 50):.3f} ms  p99 {np.percentile(ms, 99):.3f} "
              f"ms  max {ms.max():.3f} ms")
    cf, ci = 1e3 * np.mean(cpu_full), 1e3 * np.mean(cpu_inc)
    print(f"mean thread CPU time per query (not inflated by other jobs): full {cf:.3f} ms, "
          f"stream {k} push + query {ci:.3f} ms (ratio {cf / ci:.1f})")
    r50 = np.percentile(full, 50) / np.percentile(inc, 50)
    r99 = np.percentile(full, 99) / np.percentile(inc, 99)
    print(f"full_p50_ms={np.percentile(full, 50):.3f} full_p99_ms={np.percentile(full, 99):.3f} "
          f"stream_p50_ms={np.percentile(inc, 50):.3f} "
          f"stream_p99_ms={np.percentile(inc, 99):.3f} ratio_p50={r50:.1f} ratio_p99={r99:.1f}")


if __name__ == "__main__":
    main()
