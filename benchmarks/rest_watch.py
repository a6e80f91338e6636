"""Choosing the rest watch on the tuning seed: continuous sessions with the recorded force.

On twin seed 0 only (the tuning seed; figures are reported on other seeds by
``end_to_end.py``), each user's controller is fitted once on trials 0-3 of every ADL, and the
same layers stream that user's continuous sessions (trials 4.., rest between activities)
under every candidate ``RestWatch`` (``SharedController.from_layers``: only the streaming
differs). Per candidate and difficulty: per-frame actuation accuracy over the sessions, the
share of rest frames given the rest actuation, the share of activity frames taken for rest,
actuation changes against the truth's and the latency p50.

``--flexemg`` measures the same candidates on real recordings instead
(``../shared/data/flexemg``, subject 001: 64-channel EMG envelopes at 10 Hz, each trial rest,
four gestures of 5 s, rest): the rest level is fitted on the gesture frames of
``001-Session1Train`` (as ``fit`` sees only activities), and every trial of the test sessions
is streamed through the watch: the share of rest frames taken for rest and of gesture frames
taken for rest (the protocol's used frames; the contact is ``no_contact`` throughout, and at
10 Hz ``enter_frames=10`` is 1 s).

Run (writes ``benchmarks/results/rest_watch.json``, ``rest_watch_flexemg.json``)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/rest_watch.py
    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/rest_watch.py --flexemg
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

from _provenance import commit, machine  # this directory
from shared_control.control import RestWatch, SharedController
from shared_control.data import default_profile
from shared_control.experiments import metrics
from shared_control.experiments.scoreboard import replay_session, user_data

_HERE = Path(__file__).resolve().parent
SEED = 0  # the tuning seed: never a reported figure

#: Candidates: (name, RestWatch parameters); level_ratio 0 never rests (the paper).
CANDIDATES = [
    ("off", {"level_ratio": 0.0}),
    ("ratio 0.4", {"level_ratio": 0.4}),
    ("ratio 0.6", {"level_ratio": 0.6}),
    ("ratio 0.8", {"level_ratio": 0.8}),
    ("ratio 1.0", {"level_ratio": 1.0}),
    ("ratio 0.6, enter 20", {"level_ratio": 0.6, "enter_frames": 20}),
    ("ratio 0.6, exit 4", {"level_ratio": 0.6, "exit_frames": 4}),
]


def _user(profile, subject, difficulty, n_subjects, n_sessions, kernels):
    train, sessions = user_data(profile, subject, seed=SEED, difficulty=difficulty,
                                n_subjects=n_subjects, n_sessions=n_sessions)
    base = SharedController(profile, n_kernels=kernels, random_state=0).fit(train)
    params = base.get_params(deep=False)
    params.pop("profile")
    out = {}
    for name, kw in CANDIDATES:
        ctrl = SharedController.from_layers(profile, base.layers_,
                                            **params | {"rest_watch": RestWatch(**kw)})
        rows = []
        for s in sessions:
            ds = replay_session(ctrl, s)
            m = metrics.evaluate(metrics.DecisionStream.from_decisions(ds),
                                 metrics.TrialTruth.from_session(s), profile)
            resting = np.array([d.resting for d in ds])
            rest = s.rest
            right = np.array([c == "" for c in m.frame_cause])
            rows.append({"m": m, "rest_right": int(right[rest].sum()),
                         "rest": int(rest.sum()),
                         "false_rest": int(resting[~rest].sum()),
                         "activity": int((~rest).sum())})
        out[name] = rows
    return out


_FLEX = _HERE.parents[1] / "shared" / "data" / "flexemg"
_FLEX_TEST = ("001-Session1Test", "001-Session2Test", "001-Session3Test")


def _flexemg(args) -> None:
    from shared_control.control._rest import rest_level
    from shared_control.data import load_flexemg

    if not _FLEX.is_dir():
        print(f"no flexemg data at {_FLEX}: nothing run")
        return
    t0 = time.perf_counter()
    train = load_flexemg(_FLEX / "001-Session1Train", normalization="none")

    class _Part:  # the gesture frames of one trial, as fit sees an activity
        def __init__(self, emg):
            self.emg = emg

    level = rest_level([_Part(t.emg[t.labels != "rest"]) for t in train.trials])
    sessions = {name: load_flexemg(_FLEX / name, normalization="none") for name in _FLEX_TEST}
    table = {}
    print(f"flexemg 001: rest level {level:.5f} (1st percentile of the 10-frame mean over the "
          "gesture frames of Session1Train)")
    print(f"{'session':18s} {'candidate':24s} {'rest ok':>7s} {'false rest':>10s}")
    for name, sess in sessions.items():
        for cand, kw in CANDIDATES:
            run = RestWatch(**kw).start(level)
            rest_ok = rest_n = false_n = gest_n = 0
            for t in sess.trials:
                if run is not None:
                    run.reset()
                for e, lab, used in zip(t.emg, t.labels, t.used, strict=True):
                    resting = False if run is None else (run.update(e, False) or run.resting)
                    if not used:
                        continue
                    if lab == "rest":
                        rest_n += 1
                        rest_ok += resting
                    else:
                        gest_n += 1
                        false_n += resting
            row = {"rest_right": rest_ok / rest_n, "false_rest": false_n / gest_n,
                   "rest_frames": rest_n, "gesture_frames": gest_n}
            table.setdefault(name, {})[cand] = row
            print(f"{name:18s} {cand:24s} {row['rest_right']:7.1%} {row['false_rest']:10.2%}")
    out = {"command": "python benchmarks/rest_watch.py " + " ".join(sys.argv[1:]),
           "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1),
           "rest_level": level, "candidates": dict(CANDIDATES), "table": table}
    path = args.results.with_name(args.results.stem + "_flexemg.json")
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"results: {path}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--difficulties", default="1.0,1.5")
    ap.add_argument("--n-subjects", type=int, default=4)
    ap.add_argument("--sessions", type=int, default=3)
    ap.add_argument("--n-kernels", type=int, default=10_000)
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--results", type=Path, default=_HERE / "results" / "rest_watch.json")
    ap.add_argument("--flexemg", action="store_true",
                    help="the real recordings of ../shared/data/flexemg instead of the twin")
    args = ap.parse_args(argv)
    if args.flexemg:
        _flexemg(args)
        return
    profile = default_profile()
    t0 = time.perf_counter()
    table = {}
    print(f"twin seed {SEED} (tuning), {args.n_subjects} users x {args.sessions} sessions, "
          f"{args.n_kernels} kernels; recorded force, continuous")
    print(f"{'difficulty':>10s} {'candidate':24s} {'acc':>7s} {'rest ok':>7s} "
          f"{'false rest':>10s} {'chg ratio':>9s} {'p50 ms':>6s}")
    for d in (float(x) for x in args.difficulties.split(",")):
        users = Parallel(n_jobs=args.n_jobs)(
            delayed(_user)(profile, f"S{i + 1}", d, args.n_subjects, args.sessions,
                           args.n_kernels) for i in range(args.n_subjects))
        for name, _ in CANDIDATES:
            rows = [r for u in users for r in u[name]]
            s = metrics.summarize([r["m"] for r in rows])
            row = {"accuracy": s["accuracy"], "changes_ratio": s["changes_ratio"],
                   "latency_ms_p50": s["latency_ms_p50"],
                   "rest_right": sum(r["rest_right"] for r in rows) / sum(r["rest"] for r in rows),
                   "false_rest": sum(r["false_rest"] for r in rows)
                   / sum(r["activity"] for r in rows)}
            table.setdefault(str(d), {})[name] = row
            print(f"{d:10.2f} {name:24s} {row['accuracy']:7.2%} {row['rest_right']:7.1%} "
                  f"{row['false_rest']:10.2%} {row['changes_ratio']:9.2f} "
                  f"{row['latency_ms_p50']:6.0f}")
    out = {"command": "python benchmarks/rest_watch.py " + " ".join(sys.argv[1:]),
           "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1), "seed": SEED,
           "n_subjects": args.n_subjects, "sessions": args.sessions,
           "n_kernels": args.n_kernels, "candidates": dict(CANDIDATES), "table": table}
    args.results.write_text(json.dumps(out, indent=1) + "\n")
    print(f"results: {args.results}; wall {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
