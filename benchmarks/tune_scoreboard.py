"""Choosing streaming settings on the tuning seed against the scoreboard's closed loop.

On twin seed 0 only (the tuning seed), each user's layers are fitted once on trials 0-3 of
every ADL (``SharedController(dim=10_000, n_kernels=..., random_state=0)``), and every
candidate setting streams the same users' continuous sessions (trials 4..) through the same
layers (``SharedController.from_layers``: only the streaming differs): in closed loop with the
simulated hand (per-frame accuracy against the simulated force, strict success, drops, the
oracle's strict success and drops beside it, changes per true change, latency p50) and with
the recorded force (per-frame accuracy). Candidates are ``[name, params]`` pairs, ``params``
in the form of ``end_to_end.py --params``.

Run (writes ``benchmarks/results/tune_scoreboard_<name>.json``)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/tune_scoreboard.py \\
        --candidates benchmarks/candidates/force_weight.json --sessions 2
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from joblib import Parallel, delayed

from _provenance import commit, machine  # this directory
from controller_tick import settings  # this directory: JSON -> parameter objects
from shared_control.control import SharedController
from shared_control.data import default_profile
from shared_control.experiments import metrics
from shared_control.experiments.scoreboard import (
    closed_loop_session,
    replay_session,
    user_data,
)

_HERE = Path(__file__).resolve().parent
SEED = 0  # the tuning seed: never a reported figure


def _user(profile, subject, difficulty, n_subjects, n_sessions, kernels, candidates):
    import gymnasium

    from shared_control.sim import ENV_ID

    train, sessions = user_data(profile, subject, seed=SEED, difficulty=difficulty,
                                n_subjects=n_subjects, n_sessions=n_sessions)
    base = SharedController(profile, n_kernels=kernels, random_state=0).fit(train)
    params = base.get_params(deep=False)
    params.pop("profile")
    env = gymnasium.make(ENV_ID)
    out = {}
    try:
        for name, text in candidates:
            ctrl = SharedController.from_layers(profile, base.layers_,
                                                **params | settings(json.dumps(text)))
            closed, rec, eps = [], [], []
            first = name == candidates[0][0]  # the oracle plays once: it is the same for all
            for s in sessions:
                r = closed_loop_session(env, ctrl, s, profile, seed=SEED, oracle=first)
                closed.append(r["metrics"])
                eps.extend(r["episodes"])
                rec.append(metrics.evaluate(
                    metrics.DecisionStream.from_decisions(replay_session(ctrl, s)),
                    metrics.TrialTruth.from_session(s), profile))
            out[name] = {"closed": closed, "recorded": rec, "episodes": eps}
    finally:
        env.close()
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", type=Path, required=True,
                    help='JSON list of ["name", {params}] pairs')
    ap.add_argument("--difficulties", default="1.0,1.5")
    ap.add_argument("--n-subjects", type=int, default=4)
    ap.add_argument("--sessions", type=int, default=2)
    ap.add_argument("--n-kernels", type=int, default=10_000)
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--results", type=Path)
    args = ap.parse_args(argv)
    candidates = json.loads(args.candidates.read_text())
    results = args.results or _HERE / "results" / f"tune_scoreboard_{args.candidates.stem}.json"
    profile = default_profile()
    t0 = time.perf_counter()
    table: dict = {}
    print(f"twin seed {SEED} (tuning), {args.n_subjects} users x {args.sessions} sessions, "
          f"{args.n_kernels} kernels; closed loop and recorded force, continuous")
    print(f"{'difficulty':>10s} {'candidate':28s} {'closed':>7s} {'strict':>6s} {'oracle':>6s} "
          f"{'drops':>5s} {'o.drops':>7s} {'chg':>5s} {'p50':>4s} {'recorded':>8s}")
    for d in (float(x) for x in args.difficulties.split(",")):
        users = Parallel(n_jobs=args.n_jobs)(
            delayed(_user)(profile, f"S{i + 1}", d, args.n_subjects, args.sessions,
                           args.n_kernels, candidates) for i in range(args.n_subjects))
        for name, _ in candidates:
            closed = metrics.summarize([m for u in users for m in u[name]["closed"]])
            rec = metrics.summarize([m for u in users for m in u[name]["recorded"]])
            eps = [e for u in users for e in u[name]["episodes"]]
            oracle = [e for u in users for e in u[candidates[0][0]]["episodes"]]
            eps = [e | {k: o[k] for k in o if k.startswith("oracle_")}
                   for e, o in zip(eps, oracle, strict=True)]
            n = len(eps)
            row = {"closed_loop_acc": closed["accuracy"],
                   "strict_success": sum(e["strict_success"] for e in eps) / n,
                   "oracle_strict_success": sum(e["oracle_strict_success"] for e in eps) / n,
                   "success": sum(e["success"] for e in eps) / n,
                   "drops": sum(e["drops"] for e in eps),
                   "oracle_drops": sum(e["oracle_drops"] for e in eps),
                   "changes_ratio": closed["changes_ratio"],
                   "latency_ms_p50": closed["latency_ms_p50"],
                   "recorded_acc": rec["accuracy"], "episodes": n,
                   "causes": closed["causes"]}
            table.setdefault(str(d), {})[name] = row
            print(f"{d:10.2f} {name:28s} {row['closed_loop_acc']:7.2%} "
                  f"{row['strict_success']:6.3f} {row['oracle_strict_success']:6.3f} "
                  f"{row['drops']:5d} {row['oracle_drops']:7d} {row['changes_ratio']:5.2f} "
                  f"{row['latency_ms_p50']:4.0f} {row['recorded_acc']:8.2%}", flush=True)
    out = {"command": "python benchmarks/tune_scoreboard.py " + " ".join(sys.argv[1:]),
           "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1), "seed": SEED,
           "n_subjects": args.n_subjects, "sessions": args.sessions,
           "n_kernels": args.n_kernels, "candidates": candidates, "table": table}
    results.write_text(json.dumps(out, indent=1) + "\n")
    print(f"results: {results}; wall {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
