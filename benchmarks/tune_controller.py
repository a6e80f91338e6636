"""Compare streaming settings of the controller on the same fitted layers (how defaults are chosen).

Fits the layers once per subject (trials 0-3 of the synthetic twin, D = 10,000, 10,000 MiniRocket
kernels, ``control.fit_layers``), then replays trial 4 of every ADL through
``SharedController.from_layers(profile, layers, **settings)`` for each candidate and prints the
user-level figures of ``experiments.metrics`` pooled over the subjects: per-frame actuation
accuracy, changes ratio, transition latency (p50 / p90 ms), harmful frames and events, and the
share of all frames lost to each cause. Settings that change the fitted layers go in the first
element of a candidate (``fit_layers`` keyword arguments), streaming ones in the second.

Defaults are chosen on the tuning subjects (S1, S2) and then reported once on the held-out
ones (S3, S4)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/tune_controller.py --subjects S1,S2
    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/tune_controller.py --subjects S3,S4
    .venv/bin/python benchmarks/tune_controller.py --subjects S3,S4 --difficulty 1.5

``--folds loto`` fits every subject five times (leave-one-trial-out, every trial replayed
once: the protocol of ``end_to_end.py``; ``--n-jobs 2`` runs two folds at a time);
``--continuous`` replays each fold's test trials (one per ADL) as one session without a
reset between them, the clock running on, so switching from one ADL to the next counts::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/tune_controller.py \
        --subjects S1,S2 --folds loto --n-jobs 2 --continuous --cache /tmp/tc

``--candidates FILE`` reads a JSON list of ``[fit_kwargs, stream_kwargs]`` pairs, a
``{"ClassName": {...}}`` value building that control class, e.g.
``[[{}, {"subtask_tracker": {"FrameTracker": {"recent_weight": 0.5}}}]]``; the default list
is the ablation of the defaults (each lever switched off in turn, the controller before these
levers, and the paper's uncorrected pipeline).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from pathlib import Path

from joblib import Parallel, delayed

from shared_control.control import (
    ActuationPolicy,
    ADLFilter,
    ADLHysteresis,
    FrameTracker,
    SegmentTracker,
    SharedController,
    fit_layers,
    replay,
)
from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.experiments import metrics

_NAMES = {"ActuationPolicy": ActuationPolicy, "ADLFilter": ADLFilter,
          "ADLHysteresis": ADLHysteresis, "FrameTracker": FrameTracker,
          "SegmentTracker": SegmentTracker}

#: The ablation of the defaults (the controller's defaults first): ``[fit, stream]`` pairs of
#: keyword arguments, a ``{"ClassName": {params}}`` value building that control class.
ABLATION = [
    [{}, {}],
    [{}, {"subtask_tracker": {"FrameTracker": {"emg_weight": 0.0}}}],
    [{}, {"adl_tracker": {"ADLFilter": {"acc_weight": 0.0}}}],
    [{}, {"adl_tracker": {"ADLFilter": {"change_frames": None}}}],
    [{}, {"subtask_tracker": {"FrameTracker": {"force_weight": 0.0}}}],
    [{}, {"actuation_policy": {"ActuationPolicy": {"protect_grip": False}}}],
    [{}, {"subtask_tracker": {"FrameTracker": {"recent_weight": 0.0}}}],
    [{}, {"subtask_tracker": {"FrameTracker": {"held_weight": 0.0}}}],
    [{}, {"subtask_tracker": {"FrameTracker": {"own_grip": 0.0}}}],
    [{}, {"warmup_frames": 5}],
    [{}, {"subtask_every_frames": 5}],
    [{}, {"subtask_every_frames": 5,
          "subtask_tracker": {"FrameTracker": {"force_weight": 0.0, "emg_weight": 0.0,
                                               "held_weight": 0.0, "recent_weight": 0.0}},
          "adl_tracker": {"ADLFilter": {"switch_prob": 0.05, "acc_weight": 0.0,
                                        "change_frames": None}},
          "actuation_policy": {"ActuationPolicy": {"protect_grip": False}}}],
    [{"subtask_windows": "segments"}, {"adl_tracker": {"ADLHysteresis": {}},
          "subtask_every_frames": 5,
          "subtask_tracker": {"SegmentTracker": {"correction": False}},
          "actuation_policy": {"ActuationPolicy": {"protect_grip": False}}}],
]


def _build(spec: dict) -> dict:
    """Keyword arguments from JSON: ``{"ClassName": {...}}`` values become control objects."""
    out = {}
    for k, v in spec.items():
        if isinstance(v, dict) and len(v) == 1 and next(iter(v)) in _NAMES:
            name, params = next(iter(v.items()))
            v = _NAMES[name](**params)
        out[k] = v
    return out


def _layers(args, profile, data, subject: str, fit_expr: dict, train=(0, 1, 2, 3)):
    """Fitted layers of one subject, from ``--cache`` when they were fitted before."""
    # Keyed by the training code too, so an edit of it refits.
    import shared_control

    src = Path(shared_control.__file__).parent
    code = hashlib.sha256(b"".join(
        (src / f).read_bytes() for f in ("control/_fit.py", "recognition/_subtask.py",
                                         "recognition/_compiled.py",
                                         "recognition/_emg_subtask.py"))).hexdigest()
    key = [subject, args.seed, args.difficulty, args.dim, args.n_kernels, fit_expr, code]
    if list(train) != [0, 1, 2, 3]:
        key.append(list(train))
    tag = json.dumps(key, sort_keys=True)
    where = None
    if args.cache:
        where = Path(args.cache) / hashlib.sha256(tag.encode()).hexdigest()[:16]
        if where.exists():
            return SharedController.load(where).layers_
    t0 = time.perf_counter()
    kw = dict(dim=args.dim, n_kernels=args.n_kernels, random_state=0)
    kw.update(_build(fit_expr))
    layers = fit_layers(profile, data.select(subject=subject, trials=list(train)), **kw)
    print(f"(fitted {subject} on trials {list(train)} {fit_expr} in "
          f"{time.perf_counter() - t0:.0f} s)", flush=True)
    if where is not None:
        where.parent.mkdir(parents=True, exist_ok=True)
        SharedController.from_layers(profile, layers, dim=args.dim, random_state=0).save(where)
    return layers


def _fold(args, profile, data, subject: str, train, test, fit_expr: dict, streams: list):
    """Replays of the ``test`` trials of one subject for every streaming setting in
    ``streams``, on the layers fitted on its ``train`` trials: one list of metrics each."""
    layers = _layers(args, profile, data, subject, fit_expr, train)
    trials = data.select(subject=subject, trials=list(test)).trials
    out = []
    for stream_expr in streams:
        ctrl = SharedController.from_layers(profile, layers, dim=args.dim, random_state=0,
                                            **_build(stream_expr))
        ctrl.precompute_recall()
        if args.continuous:
            decided, t0 = [], 0.0
            session = ctrl.session()
            for t in trials:
                # One session: no reset between the ADLs, the clock runs on.
                period = 1.0 / float(t.frame_rate_hz)
                decided.append([session.step(t.emg[i], t.acc[i], str(t.force_state[i]),
                                             timestamp_s=t0 + i * period)
                                for i in range(t.n_frames)])
                t0 += t.n_frames * period
        else:
            decided = [list(replay(ctrl, t)) for t in trials]
        out.append([metrics.evaluate(d, metrics.TrialTruth.from_trial(t), profile)
                    for d, t in zip(decided, trials, strict=True)])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--subjects", default="S1,S2")
    ap.add_argument("--difficulty", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0, help="twin seed")
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--n-kernels", type=int, default=10_000)
    ap.add_argument("--candidates", help="JSON file of [fit, stream] expression pairs")
    ap.add_argument("--cache", help="folder keeping fitted layers between runs (saved controllers)")
    ap.add_argument("--folds", choices=("last", "loto"), default="last",
                    help="last: fit on trials 0-3, replay trial 4; loto: leave-one-trial-out "
                         "(5 fits per subject, every trial replayed once)")
    ap.add_argument("--n-jobs", type=int, default=1, help="folds run in parallel (processes)")
    ap.add_argument("--continuous", action="store_true",
                    help="replay each fold's test trials (one per ADL) as one session, without "
                         "a reset between them: the ADL switches count")
    args = ap.parse_args(argv)
    cands = ABLATION if args.candidates is None else json.loads(open(args.candidates).read())
    profile = default_profile()
    data = generate(profile, n_subjects=4, n_trials=5, seed=args.seed,
                    difficulty=args.difficulty)
    subjects = args.subjects.split(",")
    folds = ([((0, 1, 2, 3), (4,))] if args.folds == "last" else
             [(tuple(k for k in range(5) if k != j), (j,)) for j in range(5)])
    print(f"twin seed {args.seed}, difficulty {args.difficulty}, subjects {subjects}, "
          + ("train trials 0-3, test trial 4" if args.folds == "last"
             else "leave-one-trial-out over trials 0-4"))
    # Candidates sharing their fitted layers replay in the same job.
    groups: dict[str, list[int]] = {}
    for i, (fit_expr, _) in enumerate(cands):
        groups.setdefault(json.dumps(fit_expr, sort_keys=True), []).append(i)
    jobs = [(s, tr, te, json.loads(g), idx) for g, idx in groups.items()
            for s in subjects for tr, te in folds]
    run = [delayed(_fold)(args, profile, data.select(subject=s), s, tr, te, fe,
                          [cands[i][1] for i in idx]) for s, tr, te, fe, idx in jobs]
    done = Parallel(n_jobs=args.n_jobs)(run) if args.n_jobs != 1 else [
        f(*a, **k) for f, a, k in run]
    rows: dict[int, list] = {i: [] for i in range(len(cands))}
    for (_, _, _, _, idx), res in zip(jobs, done, strict=True):
        for i, r in zip(idx, res, strict=True):
            rows[i] += r
    print(f"{'acc':>7} {'chg':>5} {'p50ms':>6} {'p90ms':>6} {'harm':>5} {'ev':>4} | "
          + " ".join(f"{c:>7}" for c in metrics.CAUSES) + " | settings")
    for i, (fit_expr, stream_expr) in enumerate(cands):
        m = metrics.summarize(rows[i])
        causes = " ".join(f"{100 * m['cause_share'][c]:6.1f}%" for c in metrics.CAUSES)
        print(f"{m['accuracy']:7.2%} {m['changes_ratio']:5.2f} {m['latency_ms_p50']:6.0f} "
              f"{m['latency_ms_p90']:6.0f} {m['harmful_frames']:5d} {m['harmful_events']:4d} | "
              f"{causes} | {fit_expr} {stream_expr}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
