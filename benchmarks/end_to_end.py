"""End-to-end actuation quality of the streaming controller: what the user of the hand gets.

Generates the synthetic twin (4 subjects x 6 ADLs x 5 trials by default), fits
``SharedController(profile, dim=..., n_kernels=..., random_state=0)`` per subject and replays
held-out trials frame by frame (``control.replay``), then measures them with
``shared_control.experiments.metrics`` (per-frame actuation accuracy, chatter, transition
latency, harmful frames, the cause of every wrong frame; definitions in that module).

Protocol: a prosthesis is fitted to its user, so every controller is fitted on one subject's
own trials. ``--folds loto`` (default): leave-one-trial-out, 5 fits per subject, every trial of
every subject is replayed once as held-out; ``--folds last``: one fit per subject on trials
0..3, trial 4 replayed. Settings are chosen on the tuning subjects S1-S2; the figures of the
last line are pooled over the **held-out subjects** (``--held-out``, default S3,S4); every
subject's row is printed.

Closed loop (``shared_control.sim.run_episode``, when ``shared_control.sim.episode`` exists;
otherwise its figures are nan and a line says so): in the fold that holds out the last trial,
every held-out trial (one per ADL) is played whole in MuJoCo for ``--seeds`` placement seeds
(default 3), by the oracle and by the fold's controller, for every subject
(``--closed-loop-subjects``). Success and drops are the simulation's (``EpisodeResult``); the
metrics of the controller's closed-loop stream use the simulated force state as the truth.
The summary line's closed-loop figures are those of the held-out subjects.

Run (the defaults took 1,100 s of wall time with ``--n-jobs 2`` on the idle 2-core machine,
docs/benchmarks.md; ``--quick`` a few minutes)::

    NUMBA_CACHE_DIR=.numba-cache nice -n 10 .venv/bin/python benchmarks/end_to_end.py
    .venv/bin/python benchmarks/end_to_end.py --quick
    .venv/bin/python benchmarks/end_to_end.py --difficulty 1.5
    .venv/bin/python benchmarks/end_to_end.py --paper               # the paper's pipeline
    .venv/bin/python benchmarks/end_to_end.py --params '{"warmup_frames": 10}'
    .venv/bin/python benchmarks/end_to_end.py --sweep 1,1.25,1.5,2 --plot sweep.png

``--sweep LEVELS`` runs ``metrics.difficulty_sweep`` instead (the paper's pipeline and ours,
``--folds last`` by default there, held-out subjects only) and prints one row per level; it has
no summary line.

The last line is (one line)::

    actuation_acc=0.XXXX changes_ratio=X.XX latency_ms_p50=XXX drops=N
    closed_loop_success=0.XX oracle_success=0.XX

``drops`` counts the controller's closed-loop drops (the oracle's are printed above it); without
the closed loop, the open-loop harmful events (runs of frames that open the hand while an object
is held outside a release sub-task) of the held-out replays, as a line above says.
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import json
import math
import time
from pathlib import Path
from typing import Any

from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.experiments import metrics

_CAUSE_HEAD = {"warmup": "warm", "failsafe": "fsafe", "policy": "plcy", "adl": "adl",
               "lag": "lag", "intent": "intnt", "recall": "recl"}


def _jsonable(o: Any) -> Any:
    """``json.dumps`` fallback: a parameter object as ``{"ClassName": params}`` (the form
    ``--params`` reads), anything else (numpy numbers) as a float."""
    if hasattr(o, "get_params"):
        return {type(o).__name__: o.get_params(deep=False)}
    return float(o)


def _fmt_ms(x: float) -> str:
    return "nan" if math.isnan(x) else f"{x:.0f}"


def _row(name: str, s: dict[str, Any], role: str = "") -> str:
    causes = " ".join(f"{100 * s['cause_share'][c]:5.1f}" for c in metrics.CAUSES)
    return (f"{name:16s} {role:8s} {s['n_frames']:7d} {s['accuracy']:7.2%} "
            f"{s['changes_per_min']:6.1f} {s['true_changes_per_min']:6.1f} "
            f"{s['changes_ratio']:5.2f} {_fmt_ms(s['latency_ms_p50']):>5s} "
            f"{_fmt_ms(s['latency_ms_p90']):>5s} {s['n_missed']:4d}/{s['n_transitions']:<4d} "
            f"{s['harmful_frames']:5d} {s['harmful_events']:4d} {s['safe_share']:6.1%}  {causes}")


def _header(first: str) -> str:
    causes = " ".join(f"{_CAUSE_HEAD[c]:>5s}" for c in metrics.CAUSES)
    return (f"{first:16s} {'role':8s} {'frames':>7s} {'acc':>7s} {'chg/mn':>6s} "
            f"{'tru/mn':>6s} {'ratio':>5s} {'p50ms':>5s} {'p90ms':>5s} {'miss/trans':>9s} "
            f"{'harmf':>5s} {'evts':>4s} {'safe':>6s}  {causes}   (causes: % of all frames)")


def _closed_loop_available() -> bool:
    return importlib.util.find_spec("shared_control.sim.episode") is not None


def _closed_loop_fold(ctrl, test, subject, *, last_trial: int, seeds: tuple[int, ...],
                      subjects: tuple[str, ...] | None, max_frames: int | None = None):
    """In the fold that holds out the last trial: every held-out trial x placement seed in
    closed loop, driven by the oracle and by the fitted controller (full trials)."""
    if subjects is not None and subject not in subjects:
        return None
    if sorted({t.trial for t in test.trials}) != [last_trial]:
        return None
    import gymnasium

    from shared_control.sim import ENV_ID, OracleController, run_episode

    profile = ctrl.profile
    env = gymnasium.make(ENV_ID)
    episodes = []
    try:
        for trial in test.trials:
            for seed in seeds:
                oracle = run_episode(env, OracleController(profile, trial), trial,
                                     profile=profile, seed=seed, max_frames=max_frames)
                rows: list = []
                res = run_episode(env, ctrl, trial, profile=profile, seed=seed,
                                  max_frames=max_frames,
                                  on_frame=lambda i, loop, d, truth, rows=rows:
                                  rows.append((d, truth)))
                stream = metrics.DecisionStream(
                    actuation=tuple(d.actuation for d, _ in rows),
                    safe=tuple(bool(d.safe) for d, _ in rows),
                    reason=tuple("+".join(d.reasons) for d, _ in rows),
                    adl=tuple(d.adl for d, _ in rows),
                    subtask=tuple(d.subtask for d, _ in rows),
                    recalled=tuple(getattr(d.raw, "recalled_actuation", None) for d, _ in rows))
                truth = metrics.TrialTruth(
                    adl=trial.adl, subtask=tuple(t.subtask for _, t in rows),
                    force_state=tuple(t.force_state for _, t in rows),
                    segment=tuple(int(g) for g in trial.segment[:len(rows)]),
                    frame_rate_hz=float(trial.frame_rate_hz), subject=subject,
                    trial=int(trial.trial))
                episodes.append({
                    "subject": subject, "adl": trial.adl, "seed": seed,
                    "oracle_success": bool(oracle.success), "oracle_drops": int(oracle.drops),
                    "success": bool(res.success), "picked_up": bool(res.picked_up),
                    "drops": int(res.drops), "n_frames": int(res.n_frames),
                    "n_plan_frames": int(res.n_plan_frames),
                    "sim_wall_s": float(oracle.wall_time_s + res.wall_time_s),
                    "metrics": metrics.evaluate(stream, truth, profile)})
    finally:
        env.close()
    return episodes


def _closed_loop_report(episodes: list[dict], held: list[str]) -> dict[str, Any]:
    """Print the closed-loop rates and metrics; the figures of the summary line."""
    out: dict[str, Any] = {}
    print(f"closed loop: {len(episodes)} full-trial episodes (controller + oracle each), "
          f"{sum(e['sim_wall_s'] for e in episodes):.0f} s of simulation wall time")
    print(f"{'group':16s} {'episodes':>8s} {'success':>8s} {'oracle':>7s} {'ratio':>6s} "
          f"{'drops':>5s} {'o.drops':>7s} {'acc':>7s} {'chg ratio':>9s} {'p50ms':>5s} "
          f"{'harmf':>5s} {'letgo p50/p90ms':>15s} {'missed':>9s}")
    groups = [("all played", episodes)]
    if held:
        groups.append(("held-out", [e for e in episodes if e["subject"] in held]))
    for adl in dict.fromkeys(e["adl"] for e in episodes):
        groups.append((adl, [e for e in episodes if e["adl"] == adl]))
    for name, eps in groups:
        if not eps:
            continue
        s = metrics.summarize([e["metrics"] for e in eps])
        succ = sum(e["success"] for e in eps) / len(eps)
        orc = sum(e["oracle_success"] for e in eps) / len(eps)
        row = {"episodes": len(eps), "success": succ, "oracle_success": orc,
               "drops": sum(e["drops"] for e in eps),
               "oracle_drops": sum(e["oracle_drops"] for e in eps), "metrics": s}
        out[name] = row
        ratio = succ / orc if orc else float("nan")
        print(f"{name:16s} {len(eps):8d} {succ:8.2f} {orc:7.2f} {ratio:6.2f} {row['drops']:5d} "
              f"{row['oracle_drops']:7d} {s['accuracy']:7.2%} {s['changes_ratio']:9.2f} "
              f"{_fmt_ms(s['latency_ms_p50']):>5s} {s['harmful_frames']:5d} "
              f"{_fmt_ms(s['letgo_ms_p50']) + '/' + _fmt_ms(s['letgo_ms_p90']):>15s} "
              f"{s['n_letgo_missed']:4d}/{s['n_letgo']:<4d}")
    return out


def _sweep(args, profile, params) -> None:
    levels = [float(x) for x in args.sweep.split(",")]
    held = args.held_out.split(",")
    folds = args.folds or "last"
    common = {k: v for k, v in params.items() if k in ("dim", "n_kernels", "random_state")}
    ours = {k: v for k, v in params.items() if k not in common}
    print(f"difficulty sweep {levels}: held-out {held}, folds={folds}, common {common}, "
          f"paper {metrics.paper_params()}, ours {ours or 'defaults'}")
    res = metrics.difficulty_sweep(levels, profile=profile, n_subjects=args.n_subjects,
                                   n_trials=args.n_trials, seed=args.seed,
                                   report_subjects=held, folds=folds,
                                   pipelines={"paper": metrics.paper_params(), "ours": ours},
                                   controller_params=common, n_jobs=args.n_jobs)
    print(f"{'difficulty':>10s} " + " ".join(f"{n:>8s}" for n in res["pipelines"])
          + "   per subject")
    for i, d in enumerate(res["levels"]):
        rows = [res["results"][n][i] for n in res["pipelines"]]
        per = "; ".join(f"{n}: " + " ".join(f"{s} {v:.1%}" for s, v in r["per_subject"].items())
                        for n, r in zip(res["pipelines"], rows, strict=True))
        print(f"{d:10.2f} " + " ".join(f"{r['accuracy']:8.2%}" for r in rows) + f"   {per}")
    if args.plot:
        metrics.plot(res, args.plot)
        print(f"figure: {args.plot}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=_jsonable))
    print(f"wall: {time.perf_counter() - args.t_start:.0f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-subjects", type=int, default=4)
    ap.add_argument("--n-trials", type=int, default=5)
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--n-kernels", type=int, default=10_000)
    ap.add_argument("--difficulty", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0, help="twin seed")
    ap.add_argument("--folds", choices=("loto", "last"),
                    help="default loto (last with --sweep or --quick)")
    ap.add_argument("--held-out", default="S3,S4",
                    help="comma-separated subjects pooled in the last line")
    ap.add_argument("--params", default="{}",
                    help="extra SharedController parameters as JSON (candidate settings); "
                         '{"ClassName": {...}} builds a shared_control.control object, e.g. '
                         '{"actuation_policy": {"ActuationPolicy": {"release_confidence": 0.8}}}')
    ap.add_argument("--paper", action="store_true",
                    help="the paper's uncorrected segment pipeline (metrics.paper_params())")
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--no-closed-loop", action="store_true")
    ap.add_argument("--seeds", type=int, default=3, help="closed-loop placement seeds")
    ap.add_argument("--closed-loop-subjects", choices=("all", "held-out"), default="all")
    ap.add_argument("--closed-loop-max-frames", type=int,
                    help="play only the first frames of each trial (a smoke test, not the figure)")
    ap.add_argument("--json", type=Path, help="write every figure to this JSON file")
    ap.add_argument("--sweep", help="comma-separated difficulties: run the difficulty sweep")
    ap.add_argument("--plot", type=Path, help="with --sweep: write the sweep figure here")
    ap.add_argument("--quick", action="store_true",
                    help="2000 kernels, --folds last, 1 placement seed (a quick look, not the "
                         "figure; D stays: the recall layer needs D=10,000)")
    args = ap.parse_args()
    if args.quick:
        args.n_kernels, args.folds, args.seeds = 2000, args.folds or "last", 1

    params: dict[str, Any] = {"dim": args.dim, "n_kernels": args.n_kernels, "random_state": 0}
    if args.paper:
        params |= metrics.paper_params()
    from controller_tick import settings  # this directory: JSON -> parameter objects

    params |= settings(args.params)
    t_start = time.perf_counter()
    profile = default_profile()
    if args.sweep:
        args.t_start = t_start
        _sweep(args, profile, params)
        return
    args.folds = args.folds or "loto"
    data = generate(profile, n_subjects=args.n_subjects, n_trials=args.n_trials, seed=args.seed,
                    difficulty=args.difficulty)
    held = [s for s in args.held_out.split(",") if s in data.subjects]
    print(f"twin: {args.n_subjects} subjects x {len(data.adls)} ADLs x {args.n_trials} trials, "
          f"difficulty {args.difficulty}, seed {args.seed}; folds={args.folds}; "
          f"controller {params}")

    closed = _closed_loop_available() and not args.no_closed_loop
    on_fold = None
    if closed:
        seeds = tuple(range(args.seeds))
        only = None if args.closed_loop_subjects == "all" else tuple(held)
        on_fold = functools.partial(_closed_loop_fold, last_trial=args.n_trials - 1,
                                    seeds=seeds, subjects=only,
                                    max_frames=args.closed_loop_max_frames)
    last = args.n_trials - 1
    parts = metrics.stream_folds(data, profile, folds=args.folds, controller_params=params,
                                 n_jobs=args.n_jobs, on_fold=on_fold,
                                 # the closed-loop folds are the longest: start them first
                                 first=(lambda s, trials: trials == [last]) if closed else None)
    per_trial = [m for p in parts for m in p["metrics"]]
    fit_s = sum(p["fit_s"] for p in parts)
    replay_s = sum(p["replay_s"] for p in parts)
    print(f"{len(parts)} fits ({fit_s:.0f} s), {len(per_trial)} trials replayed "
          f"({replay_s:.0f} s), summed over workers")

    subjects = metrics.by_subject(per_trial)
    print(_header("subject"))
    for s, summ in subjects.items():
        print(_row(s, summ, "held-out" if s in held else "tuning"))
    pool = [m for m in per_trial if m.subject in held] if held else per_trial
    pooled = metrics.summarize(pool)
    print(_row("held-out" if held else "all (no held-out)", pooled))
    print(_row("all subjects", metrics.summarize(per_trial)))
    print(_header("ADL (held-out)"))
    for a, summ in metrics.by_adl(pool).items():
        print(_row(a, summ))
    wrong = pooled["wrong_frames"]
    print("wrong frames of the held-out subjects by cause (share of the wrong frames): "
          + ", ".join(f"{c} {pooled['causes'][c] / wrong:.1%}" if wrong else f"{c} -"
                      for c in metrics.CAUSES))
    harm = pooled["harmful_frames"]
    print(f"harmful frames of the held-out subjects ({harm}, {pooled['harmful_events']} events) "
          "by cause: " + ", ".join(f"{c} {pooled['harmful_causes'][c]}" for c in metrics.CAUSES))

    cl_success = oracle_success = float("nan")
    drops = pooled["harmful_events"]
    closed_out = None
    if closed:
        episodes = [e for p in parts for e in (p["extra"] or [])]
        closed_out = _closed_loop_report(episodes, held)
        key = "held-out" if "held-out" in closed_out else "all played"
        if key in closed_out:
            cl_success = closed_out[key]["success"]
            oracle_success = closed_out[key]["oracle_success"]
            drops = closed_out[key]["drops"]
        print(f"summary line: closed loop over {key}; drops = the controller's closed-loop drops "
              f"there (the oracle's: {closed_out.get(key, {}).get('oracle_drops', 'n/a')})")
    else:
        why = "--no-closed-loop" if args.no_closed_loop else \
            "the full-trial runner shared_control.sim.episode does not exist yet"
        print(f"closed loop: not run ({why}): closed_loop_success and oracle_success are nan; "
              f"drops = open-loop harmful events of the held-out replays")

    if args.json:
        out = {"args": vars(args) | {"json": str(args.json)}, "controller": params,
               "held_out": held, "pooled": pooled, "per_subject": subjects,
               "per_adl": metrics.by_adl(pool), "fit_s": fit_s, "replay_s": replay_s,
               "closed_loop": closed_out}
        args.json.write_text(json.dumps(out, indent=1, default=_jsonable))
    print(f"wall: {time.perf_counter() - t_start:.0f} s")
    print(f"actuation_acc={pooled['accuracy']:.4f} changes_ratio={pooled['changes_ratio']:.2f} "
          f"latency_ms_p50={_fmt_ms(pooled['latency_ms_p50'])} drops={drops} "
          f"closed_loop_success={cl_success:.2f} oracle_success={oracle_success:.2f}")


if __name__ == "__main__":
    main()
