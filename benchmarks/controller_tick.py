"""Latency of ``SharedController.step`` over a long stream, with a per-layer breakdown.

Fits the controller at D = 10,000 (10,000 MiniRocket kernels) on four trials per ADL of one
synthetic subject, then streams the six held-out trials back to back (12,234 frames, with ADL
changes) through ``step`` and times every call (a clean pass, no instrumentation). A second,
instrumented pass times each layer's calls so that the slowest frames can be attributed, and
``cProfile`` splits the sub-task classifier's own time by function. Run::

    NUMBA_CACHE_DIR=.numba-cache nice -n 10 .venv/bin/python benchmarks/controller_tick.py

Comparing settings or code in one run (the old figure printed beside the new one):

- ``--compare``: two controllers of this tree, ``--baseline`` and ``--candidate`` settings
  (JSON ``SharedController`` keyword arguments, ``{"ClassName": {...}}`` for the parameter
  objects of ``shared_control.control``; default ``{}`` = the defaults), streamed in
  alternation trial by trial so that both see the same machine load;
- ``--against-rev REV``: the same measurement of the code at git revision ``REV`` (extracted
  with ``git archive`` from the repository of the working directory into a temporary directory
  and run in a subprocess before this tree's), e.g. ``--against-rev 7277490`` for the
  controller of 13 Dec 2026.

The last line is ``p50_ms=... p99_ms=... max_ms=...`` (wall time; target: p99 under 1 ms),
followed on the same line by ``old_p50_ms=... old_p99_ms=... old_max_ms=...`` when something is
compared. The line before gives the same figures in CPU time of the thread, which a loaded
machine does not inflate (compare those when other jobs share the cores).
"""

from __future__ import annotations

import argparse
import cProfile
import itertools
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from shared_control.control import SharedController
from shared_control.data import default_profile
from shared_control.data.synthetic import generate

_CLOCK = time.perf_counter

#: Methods timed in the instrumented pass, by the controller attribute that holds them. Names
#: missing in a version of the controller are skipped (the breakdown says which were found).
_PARTS = {
    "_emg": ("push", "adl_proba", "indicator_states"),
    "layers_": ("subtask_proba", "recall", "indicator_states", "acc_adl_proba",
                "emg_subtask_likelihood", "subtask_stream", "recent_subtask_stream"),
}
#: Methods timed on the sub-task streams that ``layers_.subtask_stream`` hands out.
_STREAM_PARTS = ("push", "fill", "predict_proba")


class _Timed:
    """Proxy that times the named methods of an object into ``sink[name]``.

    The calls of the methods in ``record`` are also kept (arguments copied) in ``calls``.
    """

    def __init__(self, target, names, sink, prefix="", record=(), calls=None):
        self._target, self._names, self._sink, self._prefix = target, set(names), sink, prefix
        self._record, self._calls = set(record), calls

    def __getattr__(self, name):
        attr = getattr(self._target, name)
        if name not in self._names or not callable(attr):
            return attr
        sink, key = self._sink, self._prefix + name
        calls = self._calls if name in self._record else None

        def timed(*args, **kwargs):
            if calls is not None:
                calls.append(([np.array(a) if isinstance(a, np.ndarray) else a for a in args],
                              dict(kwargs)))
            t = _CLOCK()
            try:
                out = attr(*args, **kwargs)
            finally:
                sink[key] += _CLOCK() - t
            if name == "subtask_stream":  # time what the stream does from now on
                return _Timed(out, _STREAM_PARTS, sink, "stream.")
            if name == "recent_subtask_stream" and out is not None:
                return _Timed(out, _STREAM_PARTS, sink, "recent.")
            return out

        return timed


def settings(text: str) -> dict:
    """``SharedController`` keyword arguments from JSON; ``{"ClassName": {...}}`` values build
    the public parameter objects of ``shared_control.control`` (trackers, policies)::

        {"actuation_policy": {"ActuationPolicy": {"protect_grip": false}}, "dim": 2048}
    """
    import shared_control.control as control

    def build(v):
        if isinstance(v, dict) and len(v) == 1:
            (name, kw), = v.items()
            cls = getattr(control, name, None) if name in control.__all__ else None
            if isinstance(cls, type) and isinstance(kw, dict):
                return cls(**{k: build(x) for k, x in kw.items()})
        return v

    raw = json.loads(text)
    if not isinstance(raw, dict):
        raise SystemExit(f"settings must be a JSON object, got {text!r}")
    return {k: build(v) for k, v in raw.items()}


def _stats(ms: np.ndarray) -> dict[str, float]:
    return {"p50_ms": float(np.percentile(ms, 50)), "p99_ms": float(np.percentile(ms, 99)),
            "max_ms": float(ms.max()), "mean_ms": float(ms.mean())}


def _fit(profile, train, params: dict, dim: int, kernels: int):
    t0 = _CLOCK()
    ctrl = SharedController(profile, **({"dim": dim, "n_kernels": kernels, "random_state": 0}
                                        | params))
    ctrl.fit(train)
    ctrl.precompute_recall()
    return ctrl, _CLOCK() - t0


def _frames(test, repeat: int):
    emg = np.concatenate([t.emg for t in test.trials] * repeat)
    acc = np.concatenate([t.acc for t in test.trials] * repeat)
    force = np.concatenate([t.force_state for t in test.trials] * repeat).astype(str)
    bounds = np.cumsum([0] + [t.n_frames for t in test.trials] * repeat)
    return emg, acc, force, bounds


def _session(ctrl):
    """A stream of ``ctrl`` (a revision before sessions streamed through the controller)."""
    return ctrl.session() if hasattr(ctrl, "session") else ctrl


def _warm(stream, emg, acc, force) -> None:
    """Numba dispatch and caches, then a fresh stream."""
    for i in range(300):
        stream.step(emg[i], acc[i], force[i], timestamp_s=i * 0.05)
    stream.reset()


def _clean_pass(streams, emg, acc, force, bounds) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per-frame wall and CPU (this thread) time of ``step`` (s) of each stream, streamed
    in alternation trial by trial."""
    times = [(np.empty(emg.shape[0]), np.empty(emg.shape[0])) for _ in streams]
    cpu = time.thread_time
    for a, b in itertools.pairwise(bounds):
        for stream, (wall, own) in zip(streams, times, strict=True):
            for i in range(a, b):
                c, t = cpu(), _CLOCK()
                stream.step(emg[i], acc[i], force[i], timestamp_s=i * 0.05)
                wall[i], own[i] = _CLOCK() - t, cpu() - c
    return times


def _instrumented_pass(ctrl, emg, acc, force, calls: list):
    """Per-frame total and per-part times (s) of a new session; the sub-task classifier's
    calls go to ``calls``. None for a revision without sessions."""
    plan = getattr(ctrl, "_plan", None)
    if plan is None:
        return None
    sink: dict[str, float] = defaultdict(float)
    layers = plan.layers
    found = [m for m in _PARTS["layers_"] if callable(getattr(layers, m, None))]
    names = list(found)
    if "subtask_stream" in found:
        names += [f"stream.{m}" for m in _STREAM_PARTS]
    if "recent_subtask_stream" in found:
        names += [f"recent.{m}" for m in _STREAM_PARTS]
    # The session's streams are made through the timed layers.
    plan.layers = _Timed(layers, found, sink, "", ("subtask_proba",), calls)
    try:
        session = ctrl.session()
        em = [m for m in _PARTS["_emg"] if callable(getattr(session._emg, m, None))]
        session._emg = _Timed(session._emg, em, sink, "emg.", ("subtask_proba",), calls)
        names += [f"emg.{m}" for m in em]
        n = emg.shape[0]
        total = np.empty(n)
        per = {k: np.zeros(n) for k in names}
        for i in range(n):
            for k in names:
                sink[k] = 0.0
            t = _CLOCK()
            session.step(emg[i], acc[i], force[i], timestamp_s=i * 0.05)
            total[i] = _CLOCK() - t
            for k in names:
                per[k][i] = sink[k]
    finally:
        plan.layers = layers
    return total, per


def _breakdown(total: np.ndarray, per: dict[str, np.ndarray]) -> None:
    ms = total * 1e3
    tail = ms >= np.percentile(ms, 99)
    print(f"{'part':22s} {'calls':>6s} {'mean_ms':>8s} {'max_ms':>8s} {'share':>6s} "
          f"{'p99-tail share':>14s}")
    for k, v in per.items():
        v = v * 1e3
        calls = int(np.count_nonzero(v))
        mean = v[v > 0].mean() if calls else 0.0
        print(f"{k:22s} {calls:6d} {mean:8.3f} {v.max():8.3f} {v.sum() / ms.sum():6.1%} "
              f"{v[tail].sum() / ms[tail].sum():14.1%}")
    rest = ms - sum(per.values()) * 1e3
    print(f"{'controller logic':22s} {ms.size:6d} {rest.mean():8.3f} {rest.max():8.3f} "
          f"{rest.sum() / ms.sum():6.1%} {rest[tail].sum() / ms[tail].sum():14.1%}")
    print(f"(p99 tail: the {int(tail.sum())} frames at or above the p99, mean "
          f"{ms[tail].mean():.3f} ms)")
    heavy = (per.get("subtask_proba", np.zeros_like(total))
             + per.get("stream.predict_proba", np.zeros_like(total))) > 0
    adl = per.get("emg.adl_proba", np.zeros_like(total)) > 0
    if heavy.any():
        print(f"frames with the sub-task classifier: {heavy.sum()} "
              f"(p50 {np.percentile(ms[heavy], 50):.3f}, p99 {np.percentile(ms[heavy], 99):.3f}"
              f" ms)")
    if adl.any():
        print(f"frames with the ADL recognizer: {adl.sum()} "
              f"(p99 {np.percentile(ms[adl], 99):.3f} ms); both: {int((heavy & adl).sum())}")
    light = ~(heavy | adl)
    if light.any():
        print(f"other frames: p50 {np.percentile(ms[light], 50):.3f} ms, "
              f"p99 {np.percentile(ms[light], 99):.3f} ms")


def _classifier_profile(ctrl, calls: list, top: int) -> None:
    """cProfile of the sub-task classifier alone, replaying the stream's own calls."""
    fn = getattr(getattr(ctrl, "layers_", None), "subtask_proba", None)
    if fn is None or not calls:
        print("sub-task classifier profile: no layers_.subtask_proba calls on this controller")
        return
    jobs = calls[::2]
    for args, kwargs in jobs[:5]:
        fn(*args, **kwargs)
    prof = cProfile.Profile()
    t0 = _CLOCK()
    prof.enable()
    for args, kwargs in jobs:
        fn(*args, **kwargs)
    prof.disable()
    wall = (_CLOCK() - t0) / len(jobs) * 1e3
    st = pstats.Stats(prof)
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][2])  # by own time
    own_total = sum(v[2] for _, v in rows)
    print(f"sub-task classifier alone: {len(jobs)} of the stream's calls, {wall:.3f} ms per "
          f"call under cProfile; functions by own time:")
    print(f"  {'own ms/call':>11s} {'share':>6s} {'calls/call':>10s}  function")
    for (path, line, func), (_, ncalls, tt, _, _) in rows[:top]:
        where = f"{Path(path).name}:{line}({func})" if line else func
        print(f"  {tt / len(jobs) * 1e3:11.4f} {tt / own_total:6.1%} {ncalls / len(jobs):10.1f}"
              f"  {where}")


def _measure(args, label: str) -> dict[str, float]:
    """Everything for one tree (the current one, or an old one in a subprocess)."""
    profile = default_profile()
    data = generate(profile, n_subjects=1, n_trials=5, seed=0)
    train, test = data.select(trials=[0, 1, 2, 3]), data.select(trials=[4])
    emg, acc, force, bounds = _frames(test, args.repeat)
    n = emg.shape[0]
    sets = [("candidate", settings(args.candidate))]
    if args.compare:
        sets.insert(0, ("baseline", settings(args.baseline)))
    ctrls, streams = [], []
    for name, params in sets:
        ctrl, fit_s = _fit(profile, train, params, args.dim, args.kernels)
        print(f"[{label}] fit {name} {params}: {fit_s:.1f} s (D={args.dim}, {args.kernels} "
              f"kernels, {len(train)} trials)")
        stream = _session(ctrl)
        _warm(stream, emg, acc, force)
        ctrls.append(ctrl)
        streams.append(stream)
    times = _clean_pass(streams, emg, acc, force, bounds)
    results = {}
    for (name, _), (wall, own) in zip(sets, times, strict=True):
        results[name] = s = _stats(wall * 1e3)
        c = _stats(own * 1e3)
        results[name] |= {f"cpu_{k}": v for k, v in c.items()}
        print(f"[{label}] {name}: {n} frames ({n / 20:.0f} s of data): wall p50 {s['p50_ms']:.3f} "
              f"p99 {s['p99_ms']:.3f} max {s['max_ms']:.3f} mean {s['mean_ms']:.3f} ms; "
              f"CPU time p50 {c['p50_ms']:.3f} p99 {c['p99_ms']:.3f} max {c['max_ms']:.3f} ms")
    calls: list = []
    for (name, _), ctrl in zip(sets, ctrls, strict=True):
        print(f"[{label}] breakdown of {name} (instrumented pass):")
        calls.clear()
        timed = _instrumented_pass(ctrl, emg, acc, force, calls)
        if timed is None:
            print(f"[{label}]   (this revision has no sessions to instrument)")
            continue
        _breakdown(*timed)
    if not args.no_profile:
        _classifier_profile(ctrls[-1], calls, args.top)
    return results


def _old_tree(rev: str, args) -> dict[str, float]:
    """Run this benchmark on the code of git revision ``rev``; its candidate figures."""
    try:  # the repository of the working directory, else the one holding this script
        root = subprocess.run(["git", "rev-parse", "--show-toplevel"], check=True,
                              capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        root = str(Path(__file__).resolve().parents[1])
    with tempfile.TemporaryDirectory(prefix="tick-rev-") as tmp:
        archive = subprocess.run(["git", "-C", str(root), "archive", rev, "src"],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        env = os.environ | {"PYTHONPATH": str(Path(tmp) / "src")}
        cmd = [sys.executable, str(Path(__file__).resolve()), "--dim", str(args.dim),
               "--kernels", str(args.kernels), "--repeat", str(args.repeat),
               "--label", f"rev {rev}", "--json-last"]
        if args.no_profile:
            cmd.append("--no-profile")
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tmp)
    lines = proc.stdout.splitlines()
    for s in lines[:-1]:
        print(s)
    if proc.returncode != 0 or not lines:
        print(proc.stderr[-2000:])
        raise SystemExit(f"the benchmark failed on revision {rev}")
    return json.loads(lines[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--kernels", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=1, help="stream the test trials N times")
    ap.add_argument("--compare", action="store_true",
                    help="also time --baseline settings, alternating with --candidate")
    ap.add_argument("--baseline", default="{}", help="JSON settings of the old figure")
    ap.add_argument("--candidate", default="{}", help="JSON settings of the new figure")
    ap.add_argument("--against-rev", help="also time the code of this git revision")
    ap.add_argument("--no-profile", action="store_true", help="skip the cProfile breakdown")
    ap.add_argument("--top", type=int, default=8, help="functions in the cProfile breakdown")
    ap.add_argument("--results", type=Path, default=None,
                    help="also write the figures (and the command, commit, machine) here")
    ap.add_argument("--label", default="this tree", help=argparse.SUPPRESS)
    ap.add_argument("--json-last", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()

    old = _old_tree(args.against_rev, args) if args.against_rev else None
    res = _measure(args, args.label)
    if args.json_last:  # the subprocess of --against-rev: the figures as the last line
        print(json.dumps(res["candidate"]))
        return
    new = res["candidate"]
    if old is None and args.compare:
        old = res["baseline"]
    line = f"p50_ms={new['p50_ms']:.3f} p99_ms={new['p99_ms']:.3f} max_ms={new['max_ms']:.3f}"
    if old is not None:
        line += (f" old_p50_ms={old['p50_ms']:.3f} old_p99_ms={old['p99_ms']:.3f} "
                 f"old_max_ms={old['max_ms']:.3f}")
    print(f"CPU time of the thread (what the machine's load does not inflate): "
          f"p50_ms={new['cpu_p50_ms']:.3f} p99_ms={new['cpu_p99_ms']:.3f} "
          f"max_ms={new['cpu_max_ms']:.3f}" + ("" if old is None else
          f" old_p50_ms={old['cpu_p50_ms']:.3f} old_p99_ms={old['cpu_p99_ms']:.3f} "
          f"old_max_ms={old['cpu_max_ms']:.3f}"))
    if args.results is not None:
        from _provenance import commit, machine

        args.results.parent.mkdir(parents=True, exist_ok=True)
        args.results.write_text(json.dumps({
            "script": "benchmarks/controller_tick.py", "argv": sys.argv[1:],
            "commit": commit(), "machine": machine(), "this_tree": new,
            "against_rev": args.against_rev, "old_tree": old,
            "p99_ratio_old_over_new": None if old is None else old["p99_ms"] / new["p99_ms"]},
            indent=1) + "\n")
        print(f"wrote {args.results}")
    print(line)


if __name__ == "__main__":
    main()
