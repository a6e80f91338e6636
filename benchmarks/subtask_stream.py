"""Sub-task posterior of a sliding accelerometer window: full transform vs SubtaskStream.

Fits a MiniRocket :class:`SubtaskClassifier` (10,000 kernels, features raw + mstd + jerk) on
the 100-frame segment windows of one synthetic subject's ``open_jar`` trials, compiles it, then
streams a held-out trial frame by frame as the controller does: a query every 5 frames, with
``stream(window, query_every=5)`` (the pushes between queries prepare the next query's
window). Per query it times the full ``CompiledSubtask.predict_proba(window[None])``, each
push, the query on schedule, and for comparison the query of a stream that prepares nothing
(``query_every=1``, fed the same frames), alternating them on the same frames so that all see
the same machine load, and checks that all give the same posterior. Run::

    NUMBA_CACHE_DIR=.numba-cache nice -n 10 .venv/bin/python benchmarks/subtask_stream.py

It prints thread CPU time (``time.thread_time``, which other jobs on the machine inflate
little) and wall time, p50 / p99 / max, of each, and the ratio of the full transform's p50 to
each p50. The last line is ``load=... full_cpu_p50_ms=... query_cpu_p50_ms=...
query_cpu_p99_ms=... push_cpu_p50_ms=... push_cpu_p99_ms=... push_cpu_max_ms=...
cycle_cpu_p50_ms=... cycle_cpu_p99_ms=...`` (the cycle: 5 pushes + the query).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.recognition import SubtaskClassifier, subtask_windows

_CLOCK = time.perf_counter
_CPU = time.thread_time


def _timed(f, *args):
    c, a = _CPU(), _CLOCK()
    out = f(*args)
    b, cb = _CLOCK(), _CPU()
    return out, cb - c, b - a


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kernels", type=int, default=10_000)
    ap.add_argument("--window", type=int, default=100, help="window, frames")
    ap.add_argument("--every", type=int, default=5, help="frames between queries")
    ap.add_argument("--repeat", type=int, default=3, help="passes over the held-out trials")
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
    stream, plain = c.stream(w, query_every=k), c.stream(w)
    t0 = _CLOCK()
    for s in (stream, plain):
        s.fill(acc[:w])
        s.predict_proba()
        for i in range(w, w + k):
            s.push(acc[i])
        s.predict_proba()
    print(f"first fill, pushes and queries (numba compile or cache load): "
          f"{_CLOCK() - t0:.2f} s")
    _, _, fill = _timed(stream.fill, acc[:w])
    plain.fill(acc[:w])
    print(f"fill from {w} frames (restart after an ADL change): {1e3 * fill:.2f} ms")
    c.predict_proba(acc[:w].T[None])
    rows = {n: ([], []) for n in ("full", "query", "plain", "push", "cycle")}
    worst = 0.0
    for t in range(w, acc.shape[0] - k, k):
        cyc = np.zeros(2)
        for i in range(t, t + k):
            _, cpu, wall = _timed(stream.push, acc[i])
            rows["push"][0].append(cpu)
            rows["push"][1].append(wall)
            cyc += cpu, wall
            plain.push(acc[i])
        p, cpu, wall = _timed(stream.predict_proba)
        rows["query"][0].append(cpu)
        rows["query"][1].append(wall)
        rows["cycle"][0].append(cyc[0] + cpu)
        rows["cycle"][1].append(cyc[1] + wall)
        q, cpu, wall = _timed(plain.predict_proba)
        rows["plain"][0].append(cpu)
        rows["plain"][1].append(wall)
        want, cpu, wall = _timed(c.predict_proba, acc[t + k - w : t + k].T[None])
        rows["full"][0].append(cpu)
        rows["full"][1].append(wall)
        worst = max(worst, float(np.abs(p - want[0]).max()), float(np.abs(q - want[0]).max()))
    load = os.getloadavg()
    print(f"{len(rows['query'][0])} queries of {w}-frame windows (one every {k} frames), "
          f"max |stream - full| posterior difference {worst:.1e}; load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    names = {"full": "full predict_proba", "query": "query on schedule",
             "plain": "query, nothing prepared", "push": "one push",
             "cycle": f"{k} push + query"}
    stat = {}
    print(f"{'ms':24s} {'cpu p50':>8s} {'p99':>7s} {'max':>7s}   {'wall p50':>8s} {'p99':>7s} "
          f"{'max':>7s}   full/x (cpu p50)")
    for n, (cpu, wall) in rows.items():
        cpu, wall = 1e3 * np.array(cpu), 1e3 * np.array(wall)
        stat[n] = np.percentile(cpu, 50), np.percentile(cpu, 99), cpu.max()
        wq = np.percentile(wall, 50), np.percentile(wall, 99), wall.max()
        print(f"{names[n]:24s} {stat[n][0]:8.3f} {stat[n][1]:7.3f} {stat[n][2]:7.3f}   "
              f"{wq[0]:8.3f} {wq[1]:7.3f} {wq[2]:7.3f}   {stat['full'][0] / stat[n][0]:.1f}")
    by = 1e3 * np.array(rows["push"][0]).reshape(-1, k)
    print("push by place in the cycle (cpu p50 / p99 / max, ms; the last is the query's frame): "
          + ", ".join(f"{np.percentile(c, 50):.3f} / {np.percentile(c, 99):.3f} / {c.max():.3f}"
                      for c in by.T))
    print(f"load={load[0]:.2f} full_cpu_p50_ms={stat['full'][0]:.3f} "
          f"query_cpu_p50_ms={stat['query'][0]:.3f} query_cpu_p99_ms={stat['query'][1]:.3f} "
          f"push_cpu_p50_ms={stat['push'][0]:.3f} push_cpu_p99_ms={stat['push'][1]:.3f} "
          f"push_cpu_max_ms={stat['push'][2]:.3f} cycle_cpu_p50_ms={stat['cycle'][0]:.3f} "
          f"cycle_cpu_p99_ms={stat['cycle'][1]:.3f}")


if __name__ == "__main__":
    main()
