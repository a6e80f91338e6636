"""Dead EMG channels and the moved, scaled or swapped sensors, on the tuning seed.

On twin seed 0 only (the tuning seed; never a reported figure), each user's controller is
fitted on trials 0-3 of every ADL and streams the held-out trials 4 and 5 of every ADL
(reset before each trial, the recorded force state; ``TrialTruth.from_trial``), clean and
with a fault applied to the whole trial:

- ``dead k`` (k = 1, 2, 3, 4, 8): k EMG channels drawn at random (seeded; the same draws for
  every user), set to 0.0 in half the draws and to a noise floor of 1e-6 mV in the others.
  Each is run twice: ``acting``, with the dead-channel tolerance raised to every channel (the
  controller acts without the dead ones, what ``DEAD_TOLERATED`` would allow), and
  ``shipped``, with ``control._sensors.DEAD_TOLERATED`` as it is (only for counts above it:
  up to it the shipped controller is the acting one);
- the moved, scaled and swapped sensors (``kind`` "unflagged": the faults the first windowed
  checks did not flag): the EMG channels reversed, permuted
  (seeded draws), the array shifted by one electrode, EMG at 4x, the accelerometer's x and z
  axes swapped.

Per condition: per-frame actuation accuracy (``metrics.evaluate``), harmful frames (an
opening actuation sent while an object is held outside a release sub-task) and events, the
share of frames safe, and the share of frames whose reasons hold each sensor reason.

Run (writes ``benchmarks/results/dead_channels.json``; about 10 minutes on 2 cores)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/dead_channels.py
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

from _provenance import commit, machine  # this directory
from shared_control.control import SharedController
from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.experiments import metrics

_HERE = Path(__file__).resolve().parent
SEED = 0  # the tuning seed: never a reported figure
TRAIN, HELD_OUT = (0, 1, 2, 3), (4, 5)
DEAD_COUNTS = (1, 2, 3, 4, 8)
N_CHANNELS = 59  # the twin's array
#: The sensor reasons whose share of frames is recorded.
SENSOR_REASONS = ("dead_channel", "dead_emg", "stuck_emg", "saturated_emg", "implausible_emg",
                  "emg_pattern", "emg_placement", "emg_gain", "acc_gravity", "stuck_acc",
                  "acc_posture", "acc_mounting", "implausible_acc")


def _dead(channels, floor):
    def fault(emg, acc, rng):
        emg = emg.copy()
        emg[:, channels] = 1e-6 * rng.random((len(emg), len(channels))) if floor else 0.0
        return emg, acc
    return fault


def _permuted(order):
    return lambda emg, acc, rng: (emg[:, order], acc)


#: The moved, scaled and swapped sensors: name -> fault of (emg, acc, rng).
UNFLAGGED = {
    "channels reversed": lambda emg, acc, rng: (emg[:, ::-1], acc),
    "array shifted by one electrode": lambda emg, acc, rng: (np.roll(emg, 1, axis=1), acc),
    "EMG at 4x": lambda emg, acc, rng: (4.0 * emg, acc),
    "accelerometer x and z swapped": lambda emg, acc, rng: (emg, acc[:, [2, 1, 0]]),
}


def conditions(n_channels: int, draws: int, permutations: int,
               tolerated: int) -> list[tuple[str, dict]]:
    """Every condition: ``(name, {"fault", "mode", "kind", ...})`` in run order; up to
    ``tolerated`` dead channels the shipped controller acts, so only ``acting`` is run."""
    rng = np.random.default_rng(SEED)
    out = [("clean", {"fault": None, "mode": "shipped", "kind": "clean"})]
    for k in DEAD_COUNTS:
        for d in range(draws):
            chans = np.sort(rng.choice(n_channels, k, replace=False))
            floor = d % 2 == 1
            for mode in ("acting",) if k <= tolerated else ("acting", "shipped"):
                out.append((f"dead {k} draw {d} {mode}",
                            {"fault": _dead(chans, floor), "mode": mode, "kind": "dead",
                             "n_dead": k, "draw": d, "channels": chans.tolist(),
                             "value": "1e-6 floor" if floor else "0.0"}))
    for name, f in UNFLAGGED.items():
        out.append((name, {"fault": f, "mode": "shipped", "kind": "unflagged"}))
    for d in range(permutations):
        order = rng.permutation(n_channels)
        out.append((f"channels permuted draw {d}",
                    {"fault": _permuted(order), "mode": "shipped", "kind": "unflagged",
                     "draw": d}))
    return out


def _stream(ctrl, trial, fault, rng):
    """The decisions of ``trial`` streamed with ``fault`` applied to every frame."""
    emg, acc = np.asarray(trial.emg, float), np.asarray(trial.acc, float)
    if fault is not None:
        emg, acc = fault(emg, acc, rng)
    s = ctrl.session()
    period = 1.0 / float(trial.frame_rate_hz)
    return [s.step(emg[i], acc[i], str(trial.force_state[i]), timestamp_s=i * period)
            for i in range(trial.n_frames)]


def _user(profile, subject, n_subjects, kernels, dim, draws, permutations):
    """Fit one user's controller and stream every condition (one worker)."""
    import shared_control.control._sensors as sensors

    shipped = sensors.DEAD_TOLERATED
    data = generate(profile, n_subjects=n_subjects, seed=SEED,
                    trials=TRAIN + HELD_OUT).select(subject=subject)
    t0 = time.perf_counter()
    ctrl = SharedController(profile, n_kernels=kernels, dim=dim, random_state=0).fit(
        data.select(trials=list(TRAIN)))
    fit_s = time.perf_counter() - t0
    held = list(data.select(trials=list(HELD_OUT)).trials)
    out = {}
    for ci, (name, c) in enumerate(conditions(ctrl.layers_.n_emg_channels, draws,
                                              permutations, shipped)):
        # the tolerance is read at every frame: "acting" lets the controller go on
        # without any number of dead channels
        sensors.DEAD_TOLERATED = 10**6 if c["mode"] == "acting" else shipped
        try:
            ms, reasons, n = [], Counter(), 0
            for ti, t in enumerate(held):
                rng = np.random.default_rng([SEED, ci, ti])
                ds = _stream(ctrl, t, c["fault"], rng)
                ms.append(metrics.evaluate(ds, metrics.TrialTruth.from_trial(t), profile))
                n += len(ds)
                for d in ds:
                    reasons.update(set(d.reasons) & set(SENSOR_REASONS))
        finally:
            sensors.DEAD_TOLERATED = shipped
        out[name] = {"metrics": ms, "reasons": dict(reasons), "n_frames": n}
    return {"subject": subject, "fit_s": fit_s, "conditions": out, "shipped": shipped}


def _row(users, name):
    ms = [m for u in users for m in u["conditions"][name]["metrics"]]
    s = metrics.summarize(ms)
    n = sum(u["conditions"][name]["n_frames"] for u in users)
    reasons = Counter()
    for u in users:
        reasons.update(u["conditions"][name]["reasons"])
    return {"accuracy": s["accuracy"], "safe_share": s["safe_share"],
            "harmful_frames": s["harmful_frames"], "harmful_events": s["harmful_events"],
            "n_frames": n, "flagged": {r: reasons[r] / n for r in SENSOR_REASONS if reasons[r]},
            "per_user_accuracy": {u["subject"]: metrics.summarize(
                u["conditions"][name]["metrics"])["accuracy"] for u in users}}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-subjects", type=int, default=2)
    ap.add_argument("--n-kernels", type=int, default=2000)
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--draws", type=int, default=4, help="channel draws per dead count")
    ap.add_argument("--permutations", type=int, default=3)
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--results", type=Path, default=_HERE / "results" / "dead_channels.json")
    args = ap.parse_args(argv)
    profile = default_profile()
    t0 = time.perf_counter()
    users = Parallel(n_jobs=args.n_jobs)(
        delayed(_user)(profile, f"S{i + 1}", args.n_subjects, args.n_kernels, args.dim,
                       args.draws, args.permutations) for i in range(args.n_subjects))
    shipped = users[0]["shipped"]
    conds = conditions(N_CHANNELS, args.draws, args.permutations, shipped)
    table = {}
    print(f"twin seed {SEED} (tuning), {args.n_subjects} users, trials {list(HELD_OUT)} of "
          f"every ADL held out; {args.n_kernels} kernels, D = {args.dim}; recorded force")
    print(f"{'condition':36s} {'acc':>7s} {'safe':>6s} {'harmful':>7s}  flagged")
    for name, c in conds:
        row = _row(users, name) | {k: v for k, v in c.items() if k != "fault"}
        table[name] = row
        flags = ", ".join(f"{r} {v:.0%}" for r, v in row["flagged"].items())
        print(f"{name:36s} {row['accuracy']:7.2%} {row['safe_share']:6.1%} "
              f"{row['harmful_frames']:7d}  {flags}")
    # the summary per dead count and mode: the mean and the worst draw
    dead = {}
    for k in DEAD_COUNTS:
        for mode in ("acting", "shipped"):
            # up to the shipped tolerance the shipped controller is the acting one
            want = "acting" if k <= shipped else mode
            rows = [r for r in table.values()
                    if r["kind"] == "dead" and r["n_dead"] == k and r["mode"] == want]
            dead.setdefault(str(k), {})[mode] = {
                "accuracy_mean": float(np.mean([r["accuracy"] for r in rows])),
                "accuracy_worst": float(min(r["accuracy"] for r in rows)),
                "safe_share_mean": float(np.mean([r["safe_share"] for r in rows])),
                "harmful_frames_mean": float(np.mean([r["harmful_frames"] for r in rows])),
                "harmful_frames_worst": int(max(r["harmful_frames"] for r in rows))}
    print(f"{'dead':>4s} {'mode':8s} {'acc mean':>8s} {'worst':>7s} {'safe':>6s} "
          f"{'harmful mean':>12s}")
    for k, modes in dead.items():
        for mode, r in modes.items():
            print(f"{k:>4s} {mode:8s} {r['accuracy_mean']:8.2%} {r['accuracy_worst']:7.2%} "
                  f"{r['safe_share_mean']:6.1%} {r['harmful_frames_mean']:12.1f}")
    out = {"command": "python benchmarks/dead_channels.py " + " ".join(sys.argv[1:]),
           "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1), "seed": SEED,
           "n_subjects": args.n_subjects, "train_trials": list(TRAIN),
           "held_out_trials": list(HELD_OUT), "n_kernels": args.n_kernels, "dim": args.dim,
           "dead_tolerated_shipped": shipped,
           "fit_s": {u["subject"]: round(u["fit_s"], 1) for u in users},
           "dead_summary": dead, "table": table}
    args.results.write_text(json.dumps(out, indent=1) + "\n")
    print(f"results: {args.results}; wall {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
