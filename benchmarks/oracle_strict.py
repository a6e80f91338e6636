"""The oracle's strict and lenient success per ADL: what the simulation and the profile allow.

Plays the twin's trials 0-1 of every ADL (``generate(default_profile(), n_subjects=1,
n_trials=2, seed=0)``) whole with ``OracleController`` (the profile's actuation of the true
sub-task and the simulated force state) at placement seeds 0-2, and counts per ADL the strict
successes, the lenient ones, which placement checks failed (``EpisodeResult.place_checks``)
and each episode's ``place_error_m`` (m; None where no placement distance applies).

Run (writes ``benchmarks/results/oracle_strict.json``)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/oracle_strict.py
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path

import gymnasium

from _provenance import commit, machine  # this directory
from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.sim import ENV_ID, OracleController, run_episode

OUT = Path(__file__).resolve().parent / "results" / "oracle_strict.json"


def main() -> None:
    t0 = time.perf_counter()
    profile = default_profile()
    env = gymnasium.make(ENV_ID)
    table: dict[str, dict] = {}
    try:
        for t in generate(profile, n_subjects=1, n_trials=2, seed=0).trials:
            row = table.setdefault(t.adl, {"episodes": 0, "strict": 0, "lenient": 0,
                                           "failed_checks": Counter(), "place_error_m": []})
            for seed in (0, 1, 2):
                r = run_episode(env, OracleController(profile, t), t, profile=profile,
                                seed=seed)
                row["episodes"] += 1
                row["strict"] += bool(r.strict_success)
                row["lenient"] += bool(r.success)
                row["failed_checks"].update(k for k, ok in (r.place_checks or {}).items()
                                            if not ok)
                # Per episode (trial, seed), as run: how far the object ended from its spot.
                row["place_error_m"].append(r.place_error_m)
    finally:
        env.close()
    print(f"{'ADL':16s} {'episodes':>8s} {'strict':>6s} {'lenient':>7s}  failed checks")
    for adl, row in table.items():
        row["failed_checks"] = dict(row["failed_checks"])
        print(f"{adl:16s} {row['episodes']:8d} {row['strict']:6d} {row['lenient']:7d}  "
              f"{row['failed_checks']}")
    n = sum(r["episodes"] for r in table.values())
    strict = sum(r["strict"] for r in table.values())
    lenient = sum(r["lenient"] for r in table.values())
    print(f"all: {strict}/{n} strict, {lenient}/{n} lenient")
    OUT.write_text(json.dumps({
        "command": "python benchmarks/oracle_strict.py " + " ".join(sys.argv[1:]),
        "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1),
        "per_adl": table, "strict": strict, "lenient": lenient, "episodes": n}, indent=1)
        + "\n")
    print(f"results: {OUT}")


if __name__ == "__main__":
    main()
