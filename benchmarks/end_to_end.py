"""The scoreboard: what the user of the hand gets, over continuous sessions in closed loop.

Protocol (``shared_control.experiments.scoreboard``; docs/benchmarks.md "The scoreboard"):
every user's controller is fitted on that user's twin trials 0-3 of every ADL; the user then
does ``--sessions`` continuous sessions (every ADL once, random order, rest and idle movement
between, trials 4.. of the twin) that one controller session streams with no reset. The
headline is the **closed loop**: each activity played in the simulated hand with the
controller's own actuations (the force state is the simulated hand's), strict success (every
carry stretch held, the object placed), drops per episode and per hour of use, the oracle
beside it. Then the same sessions with the **recorded force** state, and each activity alone
from a reset (the paper's protocol).

Seeds: defaults are chosen on twin seed 0 only (``benchmarks/tune_controller.py``,
``benchmarks/rest_watch.py``); figures are reported on seeds no choice has seen. ``--seed``
defaults to 1, and a run on seed 0 says it is the tuning seed.

Run (the full setting: 4 users x 5 sessions = 120 closed-loop episodes per difficulty)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/end_to_end.py --seed 1 --difficulty 1.0
    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/end_to_end.py --seed 1 --difficulty 1.5
    .venv/bin/python benchmarks/end_to_end.py --quick    # development: 2 sessions, 2,000 kernels
    .venv/bin/python benchmarks/end_to_end.py --params '{"warmup_frames": 10}'

The full form writes ``benchmarks/results/end_to_end_seed<S>_d<D>.json`` (``--results`` to
choose; ``--quick`` writes only with ``--results``). The last line is::

    seed= difficulty= continuous_acc= closed_loop_acc= strict_success= oracle_strict_success=
    drops= oracle_drops= changes_ratio= latency_ms_p50= episodes=

``continuous_acc`` is the recorded-force continuous replay; ``closed_loop_acc``,
``changes_ratio`` and ``latency_ms_p50`` are the closed loop's; success and drops are the
closed-loop episodes' (controller and oracle).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from _provenance import commit, machine  # this directory
from shared_control.data import default_profile
from shared_control.experiments import metrics, scoreboard

_HERE = Path(__file__).resolve().parent
#: The twin seed defaults are chosen on.
TUNING_SEED = 0


def _jsonable(o: Any) -> Any:
    """``json.dumps`` fallback: a parameter object as ``{"ClassName": params}`` (the form
    ``--params`` reads), numpy arrays as lists, anything else (numpy numbers) as a float."""
    if hasattr(o, "get_params"):
        return {type(o).__name__: o.get_params(deep=False)}
    if hasattr(o, "tolist"):
        return o.tolist()
    return float(o)


def _fmt(x: float, spec: str = ".4f") -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _ci(ci) -> str:
    return f"[{_fmt(ci[0], '.3f')}, {_fmt(ci[1], '.3f')}]"


def _print_report(r: dict) -> None:
    p = r["protocol"]
    rec = r["recorded_force"]
    print(f"twin seed {p['seed']}, difficulty {p['difficulty']}: {p['n_subjects']} users, "
          f"{p['n_train_trials']} training trials per ADL, {p['n_sessions']} sessions each; "
          f"rest truth = {p['rest_actuation']!r}")
    cl = r.get("closed_loop")
    if cl:
        c, o = cl["controller"], cl["oracle"]
        print(f"closed loop ({cl['episodes']} episodes, {cl['hours']:.2f} h of use):")
        print(f"  per-frame actuation {cl['accuracy']:.2%} {_ci(cl['accuracy_ci95'])}, "
              f"changes {cl['changes_ratio']:.2f}x the truth's, latency p50/p90 "
              f"{_fmt(cl['latency_ms_p50'], '.0f')}/{_fmt(cl['latency_ms_p90'], '.0f')} ms, "
              f"harmful events {cl['harmful_events']}")
        print(f"  {'':10s} {'strict':>7s} {'95% CI':>15s} {'lenient':>8s} {'drops':>6s} "
              f"{'per hour':>8s} {'episodes w/ drop':>16s}")
        for who, x in (("controller", c), ("oracle", o)):
            print(f"  {who:10s} {x['strict_success']:7.3f} {_ci(x['strict_success_ci95']):>15s} "
                  f"{x['success']:8.3f} {x['drops']:6d} {x['drops_per_hour']:8.2f} "
                  f"{x['episodes_with_drops']:16d}")
        print(f"  {'ADL':16s} {'episodes':>8s} {'strict':>7s} {'oracle':>7s} {'drops':>6s} "
              f"{'o.drops':>7s}")
        for adl, x in cl["per_adl"].items():
            print(f"  {adl:16s} {x['episodes']:8d} {x['strict_success']:7.2f} "
                  f"{x['oracle_strict_success']:7.2f} {x['drops']:6d} {x['oracle_drops']:7d}")
        wrong = cl["wrong_frames"]
        print("  wrong frames by cause: " + ", ".join(
            f"{k} {v / wrong:.1%}" if wrong else f"{k} -" for k, v in cl["causes"].items()))
    for name, key in (("recorded force, continuous", "continuous"),
                      ("recorded force, each activity from a reset (paper)", "reset")):
        s = rec[key]
        print(f"{name}: {s['accuracy']:.2%} {_ci(s['accuracy_ci95'])}, changes "
              f"{s['changes_ratio']:.2f}x, latency p50 {_fmt(s['latency_ms_p50'], '.0f')} ms")
    print("per user: " + "; ".join(
        f"{u} cont {x['continuous_acc']:.2%} reset {x['reset_acc']:.2%}"
        + (f" closed {x['closed_loop_acc']:.2%}" if x["closed_loop_acc"] is not None else "")
        for u, x in r["per_subject"].items()))
    t = r["timings_s"]
    print(f"timings (s, summed over workers): fit {t['fit']:.0f}, replay {t['replay']:.0f}, "
          f"closed loop {t['closed_loop']:.0f}; wall {t['wall']:.0f}")


def _summary_line(r: dict) -> str:
    p, cl = r["protocol"], r.get("closed_loop") or {}
    c, o = cl.get("controller", {}), cl.get("oracle", {})
    nan = float("nan")
    return (f"seed={p['seed']} difficulty={p['difficulty']} "
            f"continuous_acc={_fmt(r['recorded_force']['continuous']['accuracy'])} "
            f"closed_loop_acc={_fmt(cl.get('accuracy', nan))} "
            f"strict_success={_fmt(c.get('strict_success', nan), '.3f')} "
            f"oracle_strict_success={_fmt(o.get('strict_success', nan), '.3f')} "
            f"drops={c.get('drops', 'nan')} oracle_drops={o.get('drops', 'nan')} "
            f"changes_ratio={_fmt(cl.get('changes_ratio', nan), '.2f')} "
            f"latency_ms_p50={_fmt(cl.get('latency_ms_p50', nan), '.0f')} "
            f"episodes={cl.get('episodes', 0)}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1,
                    help=f"twin seed (default 1; {TUNING_SEED} is the tuning seed)")
    ap.add_argument("--difficulty", type=float, default=1.0)
    ap.add_argument("--n-subjects", type=int, default=4)
    ap.add_argument("--sessions", type=int, default=5, help="continuous sessions per user")
    ap.add_argument("--n-train", type=int, default=4, help="training trials per ADL")
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--n-kernels", type=int, default=10_000)
    ap.add_argument("--params", default="{}",
                    help="extra SharedController parameters as JSON; {\"ClassName\": {...}} "
                         "builds a shared_control.control object")
    ap.add_argument("--paper", action="store_true",
                    help="the paper's uncorrected pipeline (metrics.paper_params()), no rest "
                         "watch")
    ap.add_argument("--no-closed-loop", action="store_true")
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--quick", action="store_true",
                    help="2 sessions per user and 2,000 kernels (a look, not the figure)")
    ap.add_argument("--results", type=Path,
                    help="results JSON (default for the full form: "
                         "benchmarks/results/end_to_end_seed<S>_d<D>.json)")
    args = ap.parse_args(argv)
    if args.quick:
        args.sessions, args.n_kernels = min(args.sessions, 2), min(args.n_kernels, 2000)
    from controller_tick import settings  # this directory: JSON -> parameter objects

    params: dict[str, Any] = {"dim": args.dim, "n_kernels": args.n_kernels, "random_state": 0}
    if args.paper:
        from shared_control.control import RestWatch

        params |= metrics.paper_params() | {"rest_watch": RestWatch(level_ratio=0.0)}
    params |= settings(args.params)
    if args.seed == TUNING_SEED:
        print(f"note: seed {TUNING_SEED} is the tuning seed (defaults were chosen on it); "
              "report figures from other seeds")
    t0 = time.perf_counter()
    r = scoreboard.run(profile=default_profile(), seed=args.seed, difficulty=args.difficulty,
                       n_subjects=args.n_subjects, n_train=args.n_train,
                       n_sessions=args.sessions, controller_params=params,
                       closed_loop=not args.no_closed_loop, n_jobs=args.n_jobs)
    _print_report(r)
    path = args.results
    if path is None and not args.quick:
        path = _HERE / "results" / f"end_to_end_seed{args.seed}_d{args.difficulty:g}.json"
    if path is not None:
        out = {"command": "python benchmarks/end_to_end.py " + " ".join(sys.argv[1:]),
               "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
               "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1),
               "summary": _summary_line(r), **r}
        path.write_text(json.dumps(out, indent=1, default=_jsonable) + "\n")
        print(f"results: {path}")
    print(_summary_line(r))


if __name__ == "__main__":
    main()
