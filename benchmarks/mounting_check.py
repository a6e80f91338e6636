"""The ``acc_mounting`` rule: swapped or turned accelerometer axes, told at starts and rests.

During activity the directions of a swapped accelerometer lie among the training postures
(``posture`` in ``benchmarks/results/placement_limits.json``); where the arm's posture is
known they do not: every training trial starts with the forearm at rest, and the arm rests
between activities. This script replays the rule of ``control._sensors`` (the start posture
fitted on the training trials' first frames; the mean direction of a stream's first frames
after a reset, and of its last rest frames, against it and against its images through the
47 swapped or turned mountings) over a grid of its four settings, on the streams the
controller sees:

- ``trials``: every held-out activity streamed from a reset (the paper's protocol);
- ``sessions``: every continuous session streamed from one reset (rest and idle movement
  between the activities; the rest frames are the ones ``RestWatch`` calls rest with the
  fitted rest level and the recorded force state, as ``ControllerSession.step`` has them).

Each stream is read clean and with the mounting faults applied to the whole stream: the x
and z axes swapped (issue 32), the y and z axes swapped, and the sensor turned 90 degrees
about the forearm (a proper rotation: ``(x, -z, y)``). Per setting: the clean frames flagged
(false alarms: any is too many) and the share of a faulty stream's frames flagged from its
21st frame on (1 s: the issue's target is 95%).

The choice (``chosen``), on twin seed 0 only (the tuning seed; 4 users, difficulty 1.0 and
1.5, trials 0-3 of every ADL fitted, each user's five sessions of trials 4-8): among the
settings with no clean frame flagged, the highest share of the x/z swap's frames on the
user and kind of stream where it is lowest, then over all of them (shares within 0.005 are
equal); ties go to the smallest image limit (the fewest postures taken for a
mounting), then the largest mounting limit (the farthest from clean), then the fewest rest
frames and start frames (the soonest verdict). ``--seed S`` (S > 0) reports the shipped
setting on a seed that chose nothing.

Run (writes ``benchmarks/results/mounting_check.json``; about 3 minutes on 2 cores)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/mounting_check.py
"""

from __future__ import annotations

import argparse
import json
import math
import time
from datetime import UTC, datetime
from itertools import product
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

import shared_control.control._sensors as sensors
from _provenance import commit, machine  # this directory
from shared_control.control import RestWatch
from shared_control.control._sensors import SensorRanges
from shared_control.data import default_profile
from shared_control.experiments.scoreboard import user_data

_HERE = Path(__file__).resolve().parent
TUNING_SEED = 0
N_SUBJECTS = 4
DIFFICULTIES = (1.0, 1.5)
GRACE = 20  # frames (1 s) before a fault must be flagged
#: The grid: mounting limit (degrees), image limit (degrees), rest frames, start frames.
GRID_LIMIT = (20.0, 25.0, 30.0, 35.0, 40.0)
GRID_IMAGE = (10.0, 15.0, 20.0, 25.0)
GRID_REST = (10, 20, 40)
GRID_START = (1, 3, 5)
#: Mounting faults: name -> the reading of a sensor mounted so, from the true (n, 3) one.
FAULTS = {
    "x and z swapped": lambda a: a[:, [2, 1, 0]],
    "y and z swapped": lambda a: a[:, [0, 2, 1]],
    "turned 90 degrees about the forearm": lambda a: np.c_[a[:, 0], -a[:, 2], a[:, 1]],
}


def _units(a: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(a, axis=1, keepdims=True)
    return np.where(n > 0.1, a / np.where(n > 0.1, n, 1.0), 0.0)


def _verdicts(units: np.ndarray, rest: np.ndarray, ref: np.ndarray, images: np.ndarray,
              n_rest: int, n_start: int) -> np.ndarray:
    """The flag per frame of one stream from a reset (the rule of ``_SensorRun``: the start
    is judged within the check of frame ``n_start - 1``, a rest frame after its check)."""
    n = len(units)
    event = np.full(n + 1, -1)  # event[i]: the verdict that holds from frame i on
    if n >= n_start:
        event[n_start - 1] = sensors.mounting_judgements(units[:n_start].sum(axis=0), ref,
                                                         images)[0]
    idx = np.flatnonzero(rest)
    if len(idx) >= n_rest:
        c = np.cumsum(np.r_[np.zeros((1, 3)), units[idx]], axis=0)
        sums = c[n_rest:] - c[:-n_rest]  # the ring after the rest frame idx[n_rest - 1 + k]
        v = sensors.mounting_judgements(sums, ref, images)
        at = idx[n_rest - 1:] + 1
        keep = v >= 0
        event[at[keep]] = v[keep]
    # forward fill of the last verdict (none before the first: not flagged)
    pos = np.where(event >= 0, np.arange(n + 1), -1)
    last = np.maximum.accumulate(pos)
    flag = np.where(last >= 0, event[np.maximum(last, 0)], 0)
    return flag[:n].astype(bool)


def _rest_frames(emg: np.ndarray, force: np.ndarray, level: float) -> np.ndarray:
    run = RestWatch().start(level)
    out = np.zeros(len(emg), dtype=bool)
    if run is None:
        return out
    for i, (e, fs) in enumerate(zip(emg, force, strict=True)):
        run.update(e, str(fs) != "no_contact")
        out[i] = run.resting
    return out


def _user(profile, subject: str, seed: int, difficulty: float, grid) -> dict:
    train, sessions = user_data(profile, subject, seed=seed, difficulty=difficulty,
                                n_subjects=N_SUBJECTS)
    ranges = SensorRanges.of(train.trials)
    stats = ranges.signals
    starts = [sensors._unit(np.asarray(t.acc[:3], float).mean(axis=0)) for t in train.trials]
    ref0 = sensors._unit(np.mean(starts, axis=0))
    spread = float(np.degrees(np.arccos(np.clip(np.min(np.asarray(starts) @ ref0), -1, 1))))
    streams = []  # (kind, acc, rest)
    for s in sessions:
        streams.append(("sessions", np.asarray(s.acc, float),
                        _rest_frames(np.asarray(s.emg, float), s.force_state,
                                     ranges.emg_rest_level)))
        for t in s.activities:
            streams.append(("trials", np.asarray(t.acc, float),
                            np.zeros(t.n_frames, dtype=bool)))
    rows = {}
    for limit, image, n_rest, n_start in grid:
        old = sensors.MOUNT_LIMIT_DEG, sensors.MOUNT_IMAGE_DEG, sensors.START_FRAMES
        sensors.MOUNT_LIMIT_DEG, sensors.MOUNT_IMAGE_DEG = limit, image
        sensors.START_FRAMES = n_start
        try:
            ref = sensors._start_posture(sensors._segments(train.trials))
            images = None if ref is None else sensors.mounting_images(ref)
            row = {"fitted": ref is not None}
            for kind in ("trials", "sessions"):
                clean = total = 0
                per_fault = {f: [0, 0] for f in FAULTS}
                for k, acc, rest in streams:
                    if k != kind or ref is None:
                        continue
                    clean += int(_verdicts(_units(acc), rest, ref, images, n_rest,
                                           n_start).sum())
                    total += len(acc)
                    for f, fault in FAULTS.items():
                        v = _verdicts(_units(fault(acc)), rest, ref, images, n_rest, n_start)
                        per_fault[f][0] += int(v[GRACE:].sum())
                        per_fault[f][1] += max(0, len(v) - GRACE)
                row[kind] = {"clean_flagged": clean, "clean_frames": total} | {
                    f: (a / b if b else 0.0) for f, (a, b) in per_fault.items()}
        finally:
            sensors.MOUNT_LIMIT_DEG, sensors.MOUNT_IMAGE_DEG, sensors.START_FRAMES = old
        rows[f"{limit:g}/{image:g}/{n_rest}/{n_start}"] = row
    return {"subject": subject, "difficulty": difficulty, "start_spread_deg": spread,
            "fitted_start_posture": None if stats is None or stats.start_posture is None
            else [float(x) for x in stats.start_posture], "rows": rows}


def _combine(users: list[dict], key: str) -> dict:
    out = {"clean_flagged": 0}
    shares = {f: [] for f in FAULTS}
    for u in users:
        r = u["rows"][key]
        for kind in ("trials", "sessions"):
            if kind not in r:
                continue
            out["clean_flagged"] += r[kind]["clean_flagged"]
            for f in FAULTS:
                shares[f].append(r[kind][f])
            out[f"{kind}_x_z_min"] = min(out.get(f"{kind}_x_z_min", 1.0),
                                          r[kind]["x and z swapped"])
    out |= {f"{f}_mean": float(np.mean(v)) if v else 0.0 for f, v in shares.items()}
    out |= {f"{f}_min": float(np.min(v)) if v else 0.0 for f, v in shares.items()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=TUNING_SEED)
    ap.add_argument("--results", type=Path,
                    default=_HERE / "results" / "mounting_check.json")
    ap.add_argument("--n-jobs", type=int, default=2)
    args = ap.parse_args()
    t0 = time.perf_counter()
    profile = default_profile()
    shipped = (sensors.MOUNT_LIMIT_DEG, sensors.MOUNT_IMAGE_DEG, sensors.MOUNT_REST_FRAMES,
               sensors.START_FRAMES)
    grid = (list(product(GRID_LIMIT, GRID_IMAGE, GRID_REST, GRID_START))
            if args.seed == TUNING_SEED else [shipped])
    users = Parallel(n_jobs=args.n_jobs)(
        delayed(_user)(profile, f"S{k + 1}", args.seed, d, grid)
        for d in DIFFICULTIES for k in range(N_SUBJECTS))
    keys = list(users[0]["rows"])
    table = {k: _combine(users, k) for k in keys}
    ship_key = "{:g}/{:g}/{}/{}".format(*shipped)
    out = {"seed": args.seed, "tuning": args.seed == TUNING_SEED, "commit": commit(),
           "machine": machine(), "date": datetime.now(UTC).isoformat(timespec="seconds"),
           "grace_frames": GRACE, "shipped": ship_key, "table": table, "users": users}
    if args.seed == TUNING_SEED:
        ok = [k for k in keys if table[k]["clean_flagged"] == 0]

        def rank(k):
            limit, image, n_rest, n_start = (float(x) for x in k.split("/"))
            r = table[k]
            return (-round(min(r["trials_x_z_min"], r["sessions_x_z_min"]), 2),
                    -round(r["x and z swapped_mean"], 2), image, -limit, n_rest, n_start)

        out["chosen"] = min(ok, key=rank) if ok else None
    out["elapsed_s"] = time.perf_counter() - t0
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps(out, indent=1) + "\n")
    r = table[ship_key] if ship_key in table else None
    print(f"seed={args.seed} shipped={ship_key} chosen={out.get('chosen')} "
          + ("" if r is None else
             f"clean_flagged={r['clean_flagged']} "
             f"x_z_trials_min={r['trials_x_z_min']:.3f} "
             f"x_z_sessions_min={r['sessions_x_z_min']:.3f} "
             f"y_z_mean={r['y and z swapped_mean']:.3f} "
             f"turned_mean={r['turned 90 degrees about the forearm_mean']:.3f}")
          + f" elapsed_s={out['elapsed_s']:.0f}")
    assert math.isfinite(out["elapsed_s"])


if __name__ == "__main__":
    main()
