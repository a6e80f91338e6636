"""The shipped emg_placement and emg_gain rules on a seed no choice has seen: false alarms.

``benchmarks/placement_limits.py`` chose the rules on twin seed 0; this script reports them
(and only them: no grid, nothing to choose from) on another seed, by default seed 1, at
difficulty 1.0 and 1.5: for every user, the frames each rule flags in the user's five clean
continuous sessions, the largest sustained placement quantile over its limit (1.0 flags), and
the share of activity frames flagged with the array reversed, shifted by one electrode (and the
frames from the first activity to the first flag) and
at a gain of 4; for comparison, the same placement rule with its limit at the clean distance
(``placement_at_clean_distance``: without the moved distance of the shipped limit).

And where a clean stream comes near the placement limit (``placement_where``): per user, the
clean frames flagged (ADL, sub-tasks and level of each run; also with the limit at the clean
distance), the session activity with the largest sustained quantile when streamed alone, the
median of the others, and the same statistic of each training trial streamed against the
references of the other training trials (leave-one-trial-out: what the fit could have seen
of a new trial). All over the shipped limit.

Run (writes ``benchmarks/results/placement_report_seed<S>.json``, or ``--results``; about
5 minutes on 2 cores)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/placement_report.py --seed 1
    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/placement_report.py --seed 2
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

import shared_control.control._sensors as sensors
from _provenance import commit, machine  # this directory
from placement_limits import (  # this directory
    N_SUBJECTS,
    _distances,
    _evaluate,
    _placement_fit,
    _replay,
    _shipped_fast,
    _shipped_limit,
)
from shared_control.control._sensors import SIGNAL_WINDOW_FRAMES, SensorRanges
from shared_control.data import default_profile
from shared_control.experiments.scoreboard import user_data

_HERE = Path(__file__).resolve().parent


def _shipped() -> tuple[str, str]:
    s = sensors
    return (f"{s.PLACEMENT_FRAMES}/{s.PLACEMENT_QUANTILE}/{s.PLACEMENT_EXIT}/"
            f"{s.ACTIVITY_FROM_REST}",
            f"{s.GAIN_MARGIN}/{s.GAIN_PERSIST}/{s.GAIN_EXIT}/{s.ACTIVITY_FROM_REST}")


def _peak(level, dist, rest) -> tuple[np.ndarray, float]:
    """The shipped rule's flags (with its fast tier) and largest sustained quantile over
    ``dist`` (over the limit)."""
    s = sensors
    flags, peak, _ = _replay(level, dist, None, rest, s.PLACEMENT_FRAMES, s.PLACEMENT_QUANTILE,
                             s.PLACEMENT_EXIT, s.ACTIVITY_FROM_REST, _shipped_fast())
    return flags, peak


def _runs(s, flags, level, rest) -> list[dict]:
    """The runs of flagged frames of session ``s``: ADL, sub-tasks and the median window level
    over the rest level."""
    idx = np.flatnonzero(flags)
    out = []
    for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if len(idx) else []:
        part = slice(int(run[0]), int(run[-1]) + 1)
        out.append({"session": int(s.session), "first_frame": int(run[0]), "frames": len(run),
                    "adl": sorted(set(map(str, s.adl[part]))),
                    "subtasks": dict(Counter(map(str, s.subtask[part])).most_common()),
                    "median_level_over_rest": round(float(np.nanmedian(level[part])) / rest,
                                                    2)})
    return out


def _where(train, sessions) -> dict:
    """Where the clean streams come near the shipped placement limit (module docstring)."""
    ranges = SensorRanges.of(train)
    stats, rest = ranges.signals, ranges.emg_rest_level
    w = SIGNAL_WINDOW_FRAMES
    clean_d, _ = _placement_fit(train)
    runs, clean_runs, acts = [], [], []
    for s in sessions:
        level, dist = _distances(stats, np.asarray(s.emg, float))
        runs += _runs(s, _peak(level, dist, rest)[0], level, rest)
        # the same rule with the limit at the clean distance
        clean_runs += _runs(s, _peak(level, dist * stats.shape_limit / clean_d, rest)[0],
                            level, rest)
        act = np.asarray(s.activity)
        for k, t in enumerate(s.activities):
            m = act == k
            acts.append((_peak(level[m], dist[m], rest)[1], int(s.session), k, t.adl,
                         float(np.nanmedian(dist[m]))))
    # each training trial against the references of the others (as the fit keeps them)
    segs = [s for s in sensors._segments(train) if s.n_frames >= w]
    _, logs, groups = sensors._training_logs(segs, w)
    keep = np.arange(0, len(logs), max(1, -(-len(logs) // sensors._MAX_SHAPES)))
    ref, ref_trial = stats.shapes.astype(np.float64), groups[keep]
    loo = []
    for k, t in enumerate(train):
        means = sensors._windows(np.asarray(t.emg, float), w)
        level = np.r_[np.full(w - 1, np.nan), means.mean(axis=1)]
        d = sensors._nearest(sensors._shape(np.log(np.maximum(means, sensors._TINY_MV))),
                             ref[ref_trial != k]) / stats.shape_limit
        loo.append(_peak(level, np.r_[np.full(w - 1, np.nan), d], rest)[1])
    acts.sort(reverse=True)
    top = acts[0]
    return {"flagged_runs": runs, "flagged_runs_at_clean_distance": clean_runs,
            "worst_activity": {"session": top[1], "activity": top[2], "adl": top[3],
                               "sustained_peak": round(top[0], 3),
                               "median_distance": round(top[4], 3)},
            "activity_peak_median": round(float(np.median([a[0] for a in acts])), 3),
            "activity_peak_second": round(acts[1][0], 3),
            "training_trials_loo_peak": {
                "max": round(max(loo), 3), "median": round(float(np.median(loo)), 3),
                "sd": round(float(np.std(loo)), 3), "n_trials": len(loo)}}


def _user(seed: int, difficulty: float, subject: str) -> dict:
    train, sessions = user_data(default_profile(), subject, seed=seed, difficulty=difficulty,
                                n_subjects=N_SUBJECTS)
    streams = [(np.asarray(s.emg, float), np.asarray(s.activity) >= 0) for s in sessions]
    got = _evaluate(list(train.trials), streams)
    _, gain = _shipped()
    p, g = got["limit_rows"][_shipped_limit()], got["gain"]["rows"][gain]
    c = got["limit_rows"]["headroom 0"]
    return {"subject": subject, "difficulty": difficulty,
            "frames": int(sum(len(e) for e, _ in streams)),
            "placement_false_alarm_frames": p["clean"]["false_alarm_frames"],
            "placement_clean_peak": p["clean"]["peak"],
            "placement_reversed_flagged_share": p["reversed"]["flagged_share"],
            "placement_shifted_flagged_share": p["shifted"]["flagged_share"],
            # frames from the first activity to the first flag, median over the sessions
            "placement_reversed_first_flag": p["reversed"]["first_flag_median"],
            "placement_shifted_first_flag": p["shifted"]["first_flag_median"],
            "placement_limit_over_clean_distance": got["limit_over_clean"][_shipped_limit()],
            "moved_over_clean_distance": round(got["moved_distance"] / got["clean_distance"],
                                               3),
            "gain_false_alarm_frames": g["clean"], "gain_4_flagged_share": g["gain 4"],
            # the same rule with its limit at the clean distance (no move considered)
            "placement_at_clean_distance": {
                "false_alarm_frames": c["clean"]["false_alarm_frames"],
                "clean_peak": c["clean"]["peak"],
                "reversed_flagged_share": c["reversed"]["flagged_share"],
                "shifted_flagged_share": c["shifted"]["flagged_share"]},
            "placement_where": _where(list(train.trials), sessions)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--results", type=Path, default=None,
                    help="the results file (default: "
                         "benchmarks/results/placement_report_seed<SEED>.json)")
    args = ap.parse_args(argv)
    if args.seed == 0:
        print("seed 0 is the tuning seed: report on another", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    jobs = [delayed(_user)(args.seed, d, f"S{i + 1}") for d in (1.0, 1.5)
            for i in range(N_SUBJECTS)]
    rows = Parallel(n_jobs=args.jobs)(jobs)
    place, gain = _shipped()
    out = {"command": "python benchmarks/placement_report.py " + " ".join(
               argv if argv is not None else sys.argv[1:]),
           "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1),
           "seed": args.seed, "placement_rule": place, "placement_limit": _shipped_limit(),
           "gain_rule": gain, "users": rows}
    path = args.results or _HERE / "results" / f"placement_report_seed{args.seed}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1) + "\n")
    for r in rows:
        wh = r["placement_where"]
        print(f"difficulty {r['difficulty']} {r['subject']}: placement false alarms "
              f"{r['placement_false_alarm_frames']} of {r['frames']} frames (peak "
              f"{r['placement_clean_peak']:.2f}; worst activity {wh['worst_activity']}, "
              f"others' median {wh['activity_peak_median']}, training LOO "
              f"{wh['training_trials_loo_peak']}), gain false alarms "
              f"{r['gain_false_alarm_frames']}; reversed flagged "
              f"{r['placement_reversed_flagged_share']:.3f}, shifted "
              f"{r['placement_shifted_flagged_share']:.3f} (first flags "
              f"{r['placement_reversed_first_flag']:g} / {r['placement_shifted_first_flag']:g}"
              f" frames), gain 4 flagged "
              f"{r['gain_4_flagged_share']:.3f}; limit {r['placement_limit_over_clean_distance']}"
              f" x clean, moved {r['moved_over_clean_distance']} x clean; at the clean "
              f"distance: {r['placement_at_clean_distance']}")
    print(f"results: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
