"""What a fault that comes on during an activity does to the hand, told in 1 s or not.

Issue 32's sensor streams are clean frames and then the fault. The onset checks
(``control._sensors.mounting_steps`` and ``gain_steps``) tell a swap or a gain that comes on
in one frame, but not every one: a swap where the two axes read nearly the same turns the
reading too little, a gain below x3 or coming on over several frames makes no step. This
script measures what those untold onsets cost the user, with the shipped controller:

each user's controller (the shipped defaults) is fitted on trials 0-3 of every ADL and
streams every activity of the user's five continuous sessions from a reset (the recorded
force state), clean and with a fault from its frame 60 to its end (no rest comes to clear a
swap): the accelerometer's x and z axes swapped, y and z swapped, the sensor turned 90
degrees about the forearm, EMG at 3x and 4x on every channel, EMG rising to 4x over 2 s, and
the EMG array moved (channels reversed, shifted by one electrode: ``emg_placement`` waits
1.5 s of clear activity);
and, for the faults no onset check can tell, from the activity's first frame: y and z
swapped, EMG at 4x (measured from frame 0).

Per stream: *told* when a decision within 1 s of the onset (frames 60-79, or 0-19) is safe
for a sensor reason; then, over the frames from the onset to the end, the frames with the right
actuation, the safe frames, and the *harmful* frames (an opening actuation sent while an
object is held outside a release sub-task; ``metrics.evaluate``), beside the same frames of
the clean stream. Pooled per fault and per told / untold: the accuracy after the onset with
the fault and clean, and the harmful frames with the fault and clean.

It chooses nothing: ``--seed 0`` is the tuning seed, ``--seed 1`` and ``--seed 2`` report.

Run (writes ``benchmarks/results/onset_faults.json``, or ``onset_faults_seed<S>.json``;
6,331 s with ``--n-jobs 1`` beside other runs on 2 cores)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/onset_faults.py [--seed S]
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

import dead_channels  # this directory
from _provenance import commit, machine  # this directory
from shared_control.control import SharedController
from shared_control.data import default_profile
from shared_control.experiments import metrics
from shared_control.experiments.scoreboard import user_data

_HERE = Path(__file__).resolve().parent
N_SUBJECTS = 4
DIFFICULTIES = (1.0, 1.5)
ONSET = 60  # frame of an activity from which the fault is applied (issue 32)
GRACE = 20  # frames (1 s) within which a fault must be told
#: The reasons of the sensor checks: a safe decision for one of them is a told fault.
SENSOR_REASONS = frozenset(dead_channels.SENSOR_REASONS)


def _ramp(n: int, onset: int, frames: int) -> np.ndarray:
    """0 before ``onset``, rising linearly to 1 over ``frames`` frames, then 1 (a column)."""
    return np.clip((np.arange(n) - onset + 1) / frames, 0.0, 1.0)[:, None]


def _from(onset: int, f):
    """A fault ``f`` of (emg, acc) applied from frame ``onset`` on."""
    def fault(emg, acc):
        e, a = f(emg[onset:], acc[onset:])
        return np.r_[emg[:onset], e], np.r_[acc[:onset], a]
    return fault


def _xz(e, a):
    return e, a[:, [2, 1, 0]]


def _yz(e, a):
    return e, a[:, [0, 2, 1]]


def _turned(e, a):
    return e, np.c_[a[:, 0], -a[:, 2], a[:, 1]]


#: name -> (onset frame, fault of (emg, acc) for a whole activity).
FAULTS = {
    "acc x and z swapped": (ONSET, _from(ONSET, _xz)),
    "acc y and z swapped": (ONSET, _from(ONSET, _yz)),
    "acc turned 90 degrees about the forearm": (ONSET, _from(ONSET, _turned)),
    "EMG at 3x": (ONSET, _from(ONSET, lambda e, a: (3.0 * e, a))),
    "EMG at 4x": (ONSET, _from(ONSET, lambda e, a: (4.0 * e, a))),
    "EMG rising to 4x over 2 s": (
        ONSET, lambda e, a: (e * (1.0 + 3.0 * _ramp(len(e), ONSET, 40)), a)),
    "EMG channels reversed": (ONSET, _from(ONSET, lambda e, a: (e[:, ::-1], a))),
    "EMG array shifted by one electrode": (ONSET, _from(ONSET, lambda e, a: (
        np.roll(e, 1, axis=1), a))),
    "acc y and z swapped from the start": (0, _from(0, _yz)),
    "EMG at 4x from the start": (0, _from(0, lambda e, a: (4.0 * e, a))),
}


def _frames(ds, truth, profile):
    """Per frame: (right actuation, safe, harmful, safe for a sensor reason)."""
    want = metrics.true_actuations(profile, truth)
    opening = frozenset(metrics.OPENING_ACTUATIONS)
    held = frozenset(metrics.HELD_FORCE_STATES)
    release = metrics.release_subtasks(profile, truth.adl, opening)
    right = np.array([d.actuation == w for d, w in zip(ds, want, strict=True)])
    safe = np.array([bool(d.safe) for d in ds])
    harm = np.array([d.actuation in opening and fs in held and s not in release
                     for d, fs, s in zip(ds, truth.force_state, truth.subtask, strict=True)])
    sensor = np.array([bool(d.safe) and bool(SENSOR_REASONS & set(d.reasons)) for d in ds])
    return right, safe, harm, sensor


def _stream(ctrl, trial, emg, acc):
    s = ctrl.session()
    period = 1.0 / float(trial.frame_rate_hz)
    return [s.step(emg[i], acc[i], str(trial.force_state[i]), timestamp_s=i * period)
            for i in range(trial.n_frames)]


def _user(profile, subject: str, seed: int, difficulty: float) -> dict:
    """Fit one user's controller and stream every activity clean and with each fault."""
    train, sessions = user_data(profile, subject, seed=seed, difficulty=difficulty,
                                n_subjects=N_SUBJECTS)
    t0 = time.perf_counter()
    ctrl = SharedController(profile, random_state=0).fit(train)
    fit_s = time.perf_counter() - t0
    rows = {name: [] for name in FAULTS}
    n_clean = clean_flagged = 0
    for s in sessions:
        for t in s.activities:
            if t.n_frames < ONSET + GRACE + 1:
                continue
            truth = metrics.TrialTruth.from_trial(t)
            emg, acc = np.asarray(t.emg, float), np.asarray(t.acc, float)
            c_right, _, c_harm, c_sensor = _frames(_stream(ctrl, t, emg, acc), truth, profile)
            n_clean += t.n_frames
            clean_flagged += int(c_sensor.sum())
            for name, (on, fault) in FAULTS.items():
                fe, fa = fault(emg, acc)
                right, safe, harm, sensor = _frames(_stream(ctrl, t, fe, fa), truth, profile)
                after = slice(on, None)
                rows[name].append({
                    "adl": t.adl, "n": int(t.n_frames - on),
                    "told": bool(sensor[on:on + GRACE].any()),
                    "flagged_from_1s": int(sensor[on + GRACE:].sum()),
                    "n_from_1s": int(t.n_frames - on - GRACE),
                    "right": int(right[after].sum()), "right_clean": int(c_right[after].sum()),
                    "safe": int(safe[after].sum()),
                    "harmful": int(harm[after].sum()), "harmful_clean": int(c_harm[after].sum()),
                    "changed": int((right[after] != c_right[after]).sum())})
    return {"subject": subject, "difficulty": difficulty, "fit_s": round(fit_s, 1),
            "n_clean_frames": n_clean, "clean_sensor_flagged": clean_flagged, "rows": rows}


def _pool(rows: list[dict]) -> dict:
    n = sum(r["n"] for r in rows)
    if not n:
        return {"streams": 0}
    return {"streams": len(rows), "frames": n,
            "accuracy": sum(r["right"] for r in rows) / n,
            "accuracy_clean": sum(r["right_clean"] for r in rows) / n,
            "safe_share": sum(r["safe"] for r in rows) / n,
            "harmful": sum(r["harmful"] for r in rows),
            "harmful_clean": sum(r["harmful_clean"] for r in rows),
            "flagged_from_1s": sum(r["flagged_from_1s"] for r in rows)
            / max(1, sum(r["n_from_1s"] for r in rows))}


def summarize(users: list[dict], difficulties=DIFFICULTIES) -> dict:
    """Per difficulty and fault: the share of streams told, and the pools of all, told and
    untold streams (accuracy after the onset with the fault and clean, harmful frames)."""
    out = {}
    for d in difficulties:
        us = [u for u in users if u["difficulty"] == d]
        out[str(d)] = {"clean_sensor_flagged": sum(u["clean_sensor_flagged"] for u in us),
                       "clean_frames": sum(u["n_clean_frames"] for u in us)}
        for name in FAULTS:
            rows = [r for u in us for r in u["rows"][name]]
            out[str(d)][name] = {
                "told_share": float(np.mean([r["told"] for r in rows])),
                "told_share_per_user": {u["subject"]: float(np.mean(
                    [r["told"] for r in u["rows"][name]])) for u in us},
                "all": _pool(rows), "told": _pool([r for r in rows if r["told"]]),
                "untold": _pool([r for r in rows if not r["told"]])}
    return out


def _acc(pool: dict) -> str:
    return (f"{pool['accuracy']:7.2%}/{pool['accuracy_clean']:7.2%}" if pool["streams"]
            else "-")


def _harm(pool: dict) -> str:
    return f"{pool['harmful']}/{pool['harmful_clean']}" if pool["streams"] else "-"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--difficulties", default="1.0,1.5",
                    help="comma-separated twin difficulties (default both)")
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--results", type=Path, default=None)
    args = ap.parse_args(argv)
    results = args.results or _HERE / "results" / (
        "onset_faults.json" if args.seed == 0 else f"onset_faults_seed{args.seed}.json")
    difficulties = tuple(float(d) for d in args.difficulties.split(","))
    profile = default_profile()
    t0 = time.perf_counter()
    users = Parallel(n_jobs=args.n_jobs)(
        delayed(_user)(profile, f"S{i + 1}", args.seed, d)
        for d in difficulties for i in range(N_SUBJECTS))
    table = summarize(users, difficulties)
    print(f"twin seed {args.seed}, {N_SUBJECTS} users, every session activity from a reset "
          f"with the fault from frame {ONSET} (or 0); recorded force; accuracy and harmful frames "
          "from the onset, with the fault / clean")
    print(f"{'difficulty':>10s} {'fault':42s} {'told':>6s} {'untold acc':>17s} "
          f"{'untold harm':>11s} {'told acc':>17s} {'told harm':>10s}")
    for d, t in table.items():
        print(f"{d:>10s} clean streams: {t['clean_sensor_flagged']} of {t['clean_frames']} "
              "frames safe for a sensor reason")
        for name in FAULTS:
            r = t[name]
            u, k = r["untold"], r["told"]
            print(f"{d:>10s} {name:42s} {r['told_share']:6.1%} {_acc(u):>17s} "
                  f"{_harm(u):>11s} {_acc(k):>17s} {_harm(k):>10s}")
    out = {"command": "python benchmarks/onset_faults.py " + " ".join(sys.argv[1:]),
           "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1),
           "seed": args.seed, "n_subjects": N_SUBJECTS, "onset": ONSET, "grace": GRACE,
           "fit_s": {f"{u['subject']} at {u['difficulty']}": u["fit_s"] for u in users},
           "table": table,
           "streams": {f"{u['subject']} at {u['difficulty']}": u["rows"] for u in users}}
    results.write_text(json.dumps(out, indent=1) + "\n")
    print(f"results: {results}; wall {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
