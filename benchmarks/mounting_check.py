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

The mounting steps (``step_table``: a swap that appears during an activity, told by the
reading turning at once into an image of itself; ``control._sensors.mounting_steps``) are
chosen after the start and rest settings, with those shipped, over a grid of their three
limits: the whole rule (start, rest and steps) on the clean streams, on the faulty streams
above, and on the streams with the fault from the middle of an activity (``mid-activity``:
every held-out activity streamed from a reset with the fault from its frame 60, as the
issue's streams are, and every session up to the start of the activity after each one with
the fault from 60 frames into that activity), the share of the frames flagged from 20 frames
after the onset, and the share of those streams told within 1 s. ``step_chosen``: among the
step settings with no clean frame flagged, the highest share of the mid-activity x/z swap's
frames for the user where it is lowest, then over all users; ties go to the largest jump,
then the smallest match and smoothness limits (the fewest readings taken for a step).

The near images (``near_table``: a mounting whose image of the start posture lies within
the mounting limit of it, as a y/z swap's does on the twin, about 21 degrees) are chosen
last, with everything else shipped. A stream's start is judged against them once its
first second held no rest frame (``control._sensors.NEAR_START_FRAMES``: a continuous
session begins at rest, in an idle posture). The grid: the margin by which a posture must
be nearer the near image than the start posture; what a rest says of them (``clear``: a
rest only clears the flag; ``flag``: it sets and clears it as a start does; ``keep``: a flag
a near image set stands until a reset); and whether the last rest frame before an
activity is judged as a start is (``onsets``, else ``starts``). ``near_chosen``: among the
settings with no clean frame flagged by the whole rule, the highest share of the frames of
a y/z swap from the start (from the 21st) for the user and kind of stream where it is
lowest, then over all of them; ties go to the largest margin, then to the rest that reads
the most (``flag``, ``clear``, ``keep``), then to no onsets. The streams from a reset carry
the rest frames the rest watch finds in them, as the sessions do.

The choice (``chosen``), on twin seed 0 only (the tuning seed; 4 users, difficulty 1.0 and
1.5, trials 0-3 of every ADL fitted, each user's five sessions of trials 4-8): among the
settings with no clean frame flagged, the highest share of the x/z swap's frames on the
user and kind of stream where it is lowest, then over all of them (shares within 0.005 are
equal); ties go to the smallest image limit (the fewest postures taken for a
mounting), then the largest mounting limit (the farthest from clean), then the fewest rest
frames and start frames (the soonest verdict). ``--seed S`` (S > 0) reports the shipped
setting on a seed that chose nothing.

Run (writes ``benchmarks/results/mounting_check.json``; about 2 minutes on 2 cores)::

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
ONSET = 60  # frame of an activity from which a mid-activity fault is applied (issue 32)
#: The grid: mounting limit (degrees), image limit (degrees), rest frames, start frames.
GRID_LIMIT = (20.0, 25.0, 30.0, 35.0, 40.0)
GRID_IMAGE = (10.0, 15.0, 20.0, 25.0)
GRID_REST = (10, 20, 40)
GRID_START = (1, 3, 5)
#: The mounting steps' grid: jump, smoothness and match limits (g).
GRID_STEP_JUMP = (0.1, 0.15, 0.2, 0.3)
GRID_STEP_SMOOTH = (0.05, 0.08, 0.1, 0.15)
GRID_STEP_MATCH = (0.03, 0.05, 0.1)
#: The near images' grid, with the other settings shipped: the margin (degrees; None: not
#: judged), what a rest says of them, and whether the onsets after rests are judged.
GRID_NEAR = tuple([(None, "keep", False)] + [
    (m, rest, onsets) for onsets in (True, False) for rest in ("keep", "clear", "flag")
    for m in (2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)])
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
              n_rest: int, n_start: int, steps: np.ndarray | None = None,
              near: np.ndarray | None = None) -> np.ndarray:
    """The flag per frame of one stream from a reset (the rule of ``_SensorRun``: the start
    is judged within the check of frame ``n_start - 1``, a rest frame after its check;
    ``steps``: the stream's ``mounting_steps``, None to leave them out)."""
    n = len(units)
    none = np.zeros((0, 3))
    flags_at_rest = _NEAR["rest"] == "flag"
    # the postures judged, in the order the check reads them: (frame, order within the
    # frame, from a rest, verdict); a rest frame's verdict holds from the frame after it
    seen = []
    start = units[:n_start].sum(axis=0)
    if n >= n_start:
        seen.append((n_start - 1, 0, 0, int(sensors.mounting_judgements(
            start, ref, images)[0])))
    idx = np.flatnonzero(rest)
    if len(idx) >= n_rest:
        c = np.cumsum(np.r_[np.zeros((1, 3)), units[idx]], axis=0)
        sums = c[n_rest:] - c[:-n_rest]  # the ring after the rest frame idx[n_rest - 1 + k]
        v = sensors.mounting_judgements(sums, ref, images, near, near_flags=flags_at_rest)
        seen += [(int(j) + 1, 1, 1, int(x)) for j, x in zip(idx[n_rest - 1:], v, strict=True)
                 if x >= 0]
    if near is not None and len(near):
        k = sensors.NEAR_START_FRAMES
        if n >= k and not rest[:k - 1].any():
            seen.append((k - 1, 2, 0, int(sensors.mounting_judgements(
                start, ref, images, near)[0])))
        if _NEAR["onsets"]:
            j = np.flatnonzero(rest[:-1] & ~rest[1:])  # j: the last rest frame
            j = j[j + 2 < n]
            if len(j):
                v = sensors.mounting_judgements(units[j], ref, none, near)
                seen += [(int(i) + 2, 2, 0, int(x)) for i, x in zip(j, v, strict=True)]
    seen.sort(key=lambda x: (x[0], x[1]))
    event = np.full(n + 1, -1)  # event[i]: the verdict that holds from frame i on
    kept = False
    for at, _, is_rest, v in seen:
        if v < 0 or (is_rest and kept):
            continue
        kept = v == 2 and _NEAR["rest"] == "keep"
        event[at] = min(v, 1)
    # forward fill of the last verdict (none before the first: not flagged)
    pos = np.where(event >= 0, np.arange(n + 1), -1)
    last = np.maximum.accumulate(pos)
    flag = np.where(last >= 0, event[np.maximum(last, 0)], 0)[:n].astype(bool)
    if steps is None or not (steps >= 0).any():
        return flag
    # The steps, in order: each sets the state from where a step is judged (after a start
    # or rest verdict of the same frame) to the next verdict or step.
    at_verdict = np.flatnonzero(event[:n] >= 0)
    how, prev = -1, -1  # the mounting of the last step's state (-1: none), its frame
    bad = False
    for j in np.flatnonzero(steps >= 0):
        k = int(steps[j])
        if last[j] > prev or prev < 0:  # a verdict since the last step, or the first step
            bad, how = bool(flag[j]), -1
        if not bad:
            bad, how = True, k
        elif how >= 0:
            how = int(sensors._MOUNT_AFTER[k, how])
            bad = how >= 0
        nxt = at_verdict[np.searchsorted(at_verdict, j, side="right"):]
        later = np.flatnonzero(steps[j + 1:] >= 0)
        end = min(nxt[0] if len(nxt) else n, j + 1 + later[0] if len(later) else n)
        flag[j:end] = bad
        prev = j
    return flag


def _rest_frames(emg: np.ndarray, force: np.ndarray, level: float) -> np.ndarray:
    run = RestWatch().start(level)
    out = np.zeros(len(emg), dtype=bool)
    if run is None:
        return out
    for i, (e, fs) in enumerate(zip(emg, force, strict=True)):
        run.update(e, str(fs) != "no_contact")
        out[i] = run.resting
    return out


#: The near images' rule replayed here beside the margin of ``control._sensors``: what a rest
#: says (``clear``, shipped: a rest only clears the flag; ``flag``: it sets it too; ``keep``:
#: a flag a near image set stands through rests) and whether the last rest frame before an
#: activity is judged as a start is (``onsets``; not shipped).
SHIPPED_NEAR_RULE = ("clear", False)
_NEAR = dict(zip(("rest", "onsets"), SHIPPED_NEAR_RULE, strict=True))


def _near_key(margin: float | None, rest: str, onsets: bool) -> str:
    """``off``, or the margin, what a rest says of the near images and whether the onsets
    after rests are judged (``onsets`` or ``starts``)."""
    return "off" if margin is None else f"{margin:g}/{rest}/{'onsets' if onsets else 'starts'}"


def _user(profile, subject: str, seed: int, difficulty: float, grid, step_grid,
          near_grid) -> dict:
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
            # from a reset, as ``ControllerSession`` streams them: the rest watch runs too
            streams.append(("trials", np.asarray(t.acc, float),
                            _rest_frames(np.asarray(t.emg, float), t.force_state,
                                         ranges.emg_rest_level)))
    rows = {}
    for limit, image, n_rest, n_start in grid:
        old = sensors.MOUNT_LIMIT_DEG, sensors.MOUNT_IMAGE_DEG, sensors.START_FRAMES
        sensors.MOUNT_LIMIT_DEG, sensors.MOUNT_IMAGE_DEG = limit, image
        sensors.START_FRAMES = n_start
        try:
            ref = sensors._start_posture(sensors._segments(train.trials))
            images = None if ref is None else sensors.mounting_images(ref)
            near = None if ref is None else sensors.mounting_near_images(ref)
            row = {"fitted": ref is not None}
            for kind in ("trials", "sessions"):
                clean = total = 0
                per_fault = {f: [0, 0] for f in FAULTS}
                for k, acc, rest in streams:
                    if k != kind or ref is None:
                        continue
                    clean += int(_verdicts(_units(acc), rest, ref, images, n_rest,
                                           n_start, near=near).sum())
                    total += len(acc)
                    for f, fault in FAULTS.items():
                        v = _verdicts(_units(fault(acc)), rest, ref, images, n_rest, n_start,
                                      near=near)
                        per_fault[f][0] += int(v[GRACE:].sum())
                        per_fault[f][1] += max(0, len(v) - GRACE)
                row[kind] = {"clean_flagged": clean, "clean_frames": total} | {
                    f: (a / b if b else 0.0) for f, (a, b) in per_fault.items()}
        finally:
            sensors.MOUNT_LIMIT_DEG, sensors.MOUNT_IMAGE_DEG, sensors.START_FRAMES = old
        rows[f"{limit:g}/{image:g}/{n_rest}/{n_start}"] = row
    return {"subject": subject, "difficulty": difficulty, "start_spread_deg": spread,
            "fitted_start_posture": None if stats is None or stats.start_posture is None
            else [float(x) for x in stats.start_posture], "rows": rows,
            "steps": _step_rows(train, sessions, streams, step_grid),
            "near": _near_rows(train, sessions, streams, near_grid)}


def _near_rows(train, sessions, streams, near_grid) -> dict:
    """The whole rule as shipped (start, rest and steps) per near-image setting."""
    shipped = [(sensors.MOUNT_STEP_JUMP_G, sensors.MOUNT_STEP_SMOOTH_G,
                sensors.MOUNT_STEP_MATCH_G)]
    old = sensors.MOUNT_NEAR_MARGIN_DEG, dict(_NEAR)
    rows = {}
    try:
        for margin, rest, onsets in near_grid:
            sensors.MOUNT_NEAR_MARGIN_DEG = margin
            _NEAR.update(rest=rest, onsets=onsets)
            got = _step_rows(train, sessions, streams, shipped)
            if got:
                rows[_near_key(margin, rest, onsets)] = next(iter(got.values()))
    finally:
        sensors.MOUNT_NEAR_MARGIN_DEG = old[0]
        _NEAR.update(old[1])
    return rows


def _mid_streams(sessions, streams) -> list[tuple[str, np.ndarray, np.ndarray, int]]:
    """The streams with a fault from the middle of an activity: ``(kind, acc, rest, onset)``;
    every held-out activity from a reset with the fault from its frame ONSET, and every
    session up to the start of the activity after each one, with the fault from ONSET
    frames into it (the stream ends where the next activity starts, after its rest)."""
    out = [("trials", acc, rest, ONSET) for kind, acc, rest in streams
           if kind == "trials" and len(acc) >= ONSET + GRACE + 1]
    for s, (_, acc, rest) in zip(sessions, [x for x in streams if x[0] == "sessions"],
                                 strict=True):
        starts = [int(np.flatnonzero(s.activity == k)[0]) for k in range(len(s.activities))]
        for k, first in enumerate(starts):
            end = starts[k + 1] if k + 1 < len(starts) else len(acc)
            if end - first >= ONSET + GRACE + 1:
                out.append(("sessions", acc[:end], rest[:end], first + ONSET))
    return out


def _step_rows(train, sessions, streams, step_grid) -> dict:
    """The whole rule (start, rest and steps, shipped start and rest settings) per step
    setting: clean frames flagged, and the share of each fault's frames flagged from GRACE
    frames after its onset, from the start and from the middle of an activity."""
    ref = sensors._start_posture(sensors._segments(train.trials))
    if ref is None:
        return {}
    images, near = sensors.mounting_images(ref), sensors.mounting_near_images(ref)
    n_rest, n_start = sensors.MOUNT_REST_FRAMES, sensors.START_FRAMES
    mid = _mid_streams(sessions, streams)
    rows = {}
    for jump, smooth, match in step_grid:
        old = (sensors.MOUNT_STEP_JUMP_G, sensors.MOUNT_STEP_SMOOTH_G,
               sensors.MOUNT_STEP_MATCH_G)
        (sensors.MOUNT_STEP_JUMP_G, sensors.MOUNT_STEP_SMOOTH_G,
         sensors.MOUNT_STEP_MATCH_G) = jump, smooth, match
        try:
            row = {}
            for kind in ("trials", "sessions"):
                clean = total = 0
                start = {f: [0, 0] for f in FAULTS}
                middle = {f: [0, 0, 0, 0] for f in FAULTS}  # flagged, frames, told, streams
                for k, acc, rest in streams:
                    if k != kind:
                        continue
                    clean += int(_verdicts(_units(acc), rest, ref, images, n_rest, n_start,
                                           sensors.mounting_steps(acc), near).sum())
                    total += len(acc)
                    for f, fault in FAULTS.items():
                        b = fault(acc)
                        v = _verdicts(_units(b), rest, ref, images, n_rest, n_start,
                                      sensors.mounting_steps(b), near)
                        start[f][0] += int(v[GRACE:].sum())
                        start[f][1] += max(0, len(v) - GRACE)
                for k, acc, rest, onset in mid:
                    if k != kind:
                        continue
                    for f, fault in FAULTS.items():
                        b = acc.copy()
                        b[onset:] = fault(acc[onset:])
                        v = _verdicts(_units(b), rest, ref, images, n_rest, n_start,
                                      sensors.mounting_steps(b), near)[onset + GRACE:]
                        middle[f][0] += int(v.sum())
                        middle[f][1] += len(v)
                        middle[f][2] += int(v[0])
                        middle[f][3] += 1
                row[kind] = {"clean_flagged": clean, "clean_frames": total} | {
                    f: (a / b if b else 0.0) for f, (a, b) in start.items()} | {
                    f"{f} mid-activity": (a / b if b else 0.0)
                    for f, (a, b, _, _) in middle.items()} | {
                    f"{f} mid-activity told within 1 s": (c / d if d else 0.0)
                    for f, (_, _, c, d) in middle.items()}
        finally:
            (sensors.MOUNT_STEP_JUMP_G, sensors.MOUNT_STEP_SMOOTH_G,
             sensors.MOUNT_STEP_MATCH_G) = old
        rows[f"{jump:g}/{smooth:g}/{match:g}"] = row
    return rows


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


def _combine_steps(users: list[dict], key: str, field: str = "steps") -> dict:
    out = {"clean_flagged": 0}
    shares: dict[str, list[float]] = {}
    for u in users:
        r = u[field].get(key, {})
        for kind, row in r.items():
            out["clean_flagged"] += row["clean_flagged"]
            for f, v in row.items():
                if f not in ("clean_flagged", "clean_frames"):
                    shares.setdefault(f, []).append(v)
                    shares.setdefault(f"{kind} {f}", []).append(v)
    out |= {f"{f}_mean": float(np.mean(v)) for f, v in shares.items()}
    out |= {f"{f}_min": float(np.min(v)) for f, v in shares.items()}
    return out


def _summary(name: str, key: str, table: dict, out: dict, label: str, fault: str) -> str:
    """The last line's part for one table: its shipped and chosen keys, clean frames flagged
    and one fault's lowest and mean share."""
    if key not in table:
        return ""
    r = table[key]
    return (f" {name}_shipped={key} {name}_chosen={out.get(f'{name}_chosen')} "
            f"{name}_clean_flagged={r['clean_flagged']} "
            f"{label}_min={r[fault + '_min']:.3f} {label}_mean={r[fault + '_mean']:.3f}")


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
    step_shipped = (sensors.MOUNT_STEP_JUMP_G, sensors.MOUNT_STEP_SMOOTH_G,
                    sensors.MOUNT_STEP_MATCH_G)
    step_grid = (list(product(GRID_STEP_JUMP, GRID_STEP_SMOOTH, GRID_STEP_MATCH))
                 if args.seed == TUNING_SEED else [step_shipped])
    near_shipped = (sensors.MOUNT_NEAR_MARGIN_DEG, *SHIPPED_NEAR_RULE)
    near_grid = GRID_NEAR if args.seed == TUNING_SEED else (near_shipped,)
    users = Parallel(n_jobs=args.n_jobs)(
        delayed(_user)(profile, f"S{k + 1}", args.seed, d, grid, step_grid, near_grid)
        for d in DIFFICULTIES for k in range(N_SUBJECTS))
    keys = list(users[0]["rows"])
    table = {k: _combine(users, k) for k in keys}
    ship_key = "{:g}/{:g}/{}/{}".format(*shipped)
    step_keys = list(users[0]["steps"])
    step_table = {k: _combine_steps(users, k) for k in step_keys}
    step_key = "{:g}/{:g}/{:g}".format(*step_shipped)
    near_keys = list(users[0]["near"])
    near_table = {k: _combine_steps(users, k, "near") for k in near_keys}
    near_key = _near_key(*near_shipped)
    out = {"seed": args.seed, "tuning": args.seed == TUNING_SEED, "commit": commit(),
           "machine": machine(), "date": datetime.now(UTC).isoformat(timespec="seconds"),
           "grace_frames": GRACE, "onset_frame": ONSET, "shipped": ship_key,
           "table": table, "step_shipped": step_key, "step_table": step_table,
           "near_shipped": near_key, "near_table": near_table, "users": users}
    if args.seed == TUNING_SEED:
        ok = [k for k in keys if table[k]["clean_flagged"] == 0]

        def rank(k):
            limit, image, n_rest, n_start = (float(x) for x in k.split("/"))
            r = table[k]
            return (-round(min(r["trials_x_z_min"], r["sessions_x_z_min"]), 2),
                    -round(r["x and z swapped_mean"], 2), image, -limit, n_rest, n_start)

        out["chosen"] = min(ok, key=rank) if ok else None
        ok = [k for k in step_keys if step_table[k]["clean_flagged"] == 0]

        def step_rank(k):
            jump, smooth, match = (float(x) for x in k.split("/"))
            r = step_table[k]
            return (-round(r["x and z swapped mid-activity_min"], 2),
                    -round(r["x and z swapped mid-activity_mean"], 2), -jump, match, smooth)

        out["step_chosen"] = min(ok, key=step_rank) if ok else None
        ok = [k for k in near_keys if near_table[k]["clean_flagged"] == 0]

        def near_rank(k):
            r = near_table[k]
            margin = float("inf") if k == "off" else float(k.split("/")[0])
            # ties: the largest margin, then the rest that reads the most, then the fewest
            # postures judged (no onsets)
            order = ("flag", "clear", "keep")
            rest = k.split("/")[1] if k != "off" else None
            return (-round(r["y and z swapped_min"], 2), -round(r["y and z swapped_mean"], 2),
                    -margin, order.index(rest) if rest else 3, k.endswith("/onsets"))

        out["near_chosen"] = min(ok, key=near_rank) if ok else None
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
          + _summary("step", step_key, step_table, out, "x_z_mid",
                     "x and z swapped mid-activity")
          + _summary("near", near_key, near_table, out, "y_z_start", "y and z swapped")
          + f" elapsed_s={out['elapsed_s']:.0f}")
    assert math.isfinite(out["elapsed_s"])


if __name__ == "__main__":
    main()
