"""The shipped emg_placement and emg_gain rules on a seed no choice has seen: false alarms.

``benchmarks/placement_limits.py`` chose the rules on twin seed 0; this script reports them
(and only them: no grid, nothing to choose from) on another seed, by default seed 1, at
difficulty 1.0 and 1.5: for every user, the frames each rule flags in the user's five clean
continuous sessions, the largest sustained placement quantile over its limit (1.0 flags), and
the share of activity frames flagged with the array reversed and at a gain of 4.

Run (writes ``benchmarks/results/placement_report_seed<S>.json``; a few minutes)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/placement_report.py --seed 1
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

import shared_control.control._sensors as sensors
from _provenance import commit, machine  # this directory
from placement_limits import N_SUBJECTS, _evaluate  # this directory
from shared_control.data import default_profile
from shared_control.experiments.scoreboard import user_data

_HERE = Path(__file__).resolve().parent


def _shipped() -> tuple[str, str]:
    s = sensors
    return (f"{s.PLACEMENT_FRAMES}/{s.PLACEMENT_QUANTILE}/{s.PLACEMENT_EXIT}/"
            f"{s.ACTIVITY_FROM_REST}",
            f"{s.GAIN_MARGIN}/{s.GAIN_PERSIST}/{s.GAIN_EXIT}/{s.ACTIVITY_FROM_REST}")


def _user(seed: int, difficulty: float, subject: str) -> dict:
    train, sessions = user_data(default_profile(), subject, seed=seed, difficulty=difficulty,
                                n_subjects=N_SUBJECTS)
    streams = [(np.asarray(s.emg, float), np.asarray(s.activity) >= 0) for s in sessions]
    got = _evaluate(list(train.trials), streams)
    place, gain = _shipped()
    p, g = got["rows"][place], got["gain"]["rows"][gain]
    return {"subject": subject, "difficulty": difficulty,
            "frames": int(sum(len(e) for e, _ in streams)),
            "placement_false_alarm_frames": p["clean"]["false_alarm_frames"],
            "placement_clean_peak": p["clean"]["peak"],
            "placement_reversed_flagged_share": p["reversed"]["flagged_share"],
            "gain_false_alarm_frames": g["clean"], "gain_4_flagged_share": g["gain 4"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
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
           "seed": args.seed, "placement_rule": place, "gain_rule": gain, "users": rows}
    path = _HERE / "results" / f"placement_report_seed{args.seed}.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    for r in rows:
        print(f"difficulty {r['difficulty']} {r['subject']}: placement false alarms "
              f"{r['placement_false_alarm_frames']} of {r['frames']} frames (peak "
              f"{r['placement_clean_peak']:.2f}), gain false alarms "
              f"{r['gain_false_alarm_frames']}; reversed flagged "
              f"{r['placement_reversed_flagged_share']:.3f}, gain 4 flagged "
              f"{r['gain_4_flagged_share']:.3f}")
    print(f"results: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
