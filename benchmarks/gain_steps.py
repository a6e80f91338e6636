"""The ``emg_gain`` steps: an amplifier gain switched in use, told in the frame after it.

The 2 s statistic of ``emg_gain`` needs 40 frames of the new level and 10 evaluations above
its limit (2.5 s) and a strong contraction of the user's own reaches it too. A gain switched
during use shows a form that a contraction does not have: in one frame every channel's level
is multiplied by the same factor, and the frames on either side are steady. This script
chooses the three limits of ``control._sensors.gain_steps`` (the median over the channels of
the log ratio of two frames, its 10th percentile, and the steadiness of the frames on either
side) over a grid, on:

- the clean streams of twin seed 0 (every user's five continuous sessions, and each of their
  activities streamed from a reset, at difficulties 1.0 and 1.5), and the real flexemg
  recordings of subject 001 (every trial of its four sessions, all frames, from a reset; the
  sensor statistics fitted on the gesture frames of ``001-Session1Train``): any gain step
  found in them is a false alarm;
- the same activities with a gain of 2, 3 or 4 on every channel from their frame 60 (the
  issue's streams), and every session with it from 60 frames into each activity: the share
  of those onsets told in the frame after them.

``chosen``: among the settings with no step in any clean stream, the highest share of the
gain-4 onsets told for the user where it is lowest, then over all users; ties go to the
largest median and 10th-percentile limits, then the smallest steadiness limit (the fewest
frames taken for a step). ``shipped`` replays the shipped rule exactly (``SensorCheck``, frame
by frame) with and without the steps, on the clean sessions and activities, on flexemg and on
the activities with the gain from frame 60: the frames ``emg_gain`` flags (clean: any is too
many) and the share of a gain's frames flagged from 1 s after its onset. ``--seed S`` (S > 0)
reports the shipped setting on a seed that chose nothing (flexemg is the same on every seed).

Run (writes ``benchmarks/results/gain_steps.json``; about 5 minutes on 2 cores)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/gain_steps.py
"""

from __future__ import annotations

import argparse
import json
import math
import time
from datetime import UTC, datetime
from itertools import product
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from joblib import Parallel, delayed

import shared_control.control._sensors as sensors
from _provenance import commit, machine  # this directory
from shared_control.control._sensors import SensorCheck, SensorRanges
from shared_control.data import default_profile, load_flexemg
from shared_control.experiments.scoreboard import user_data

_HERE = Path(__file__).resolve().parent
_FLEX = _HERE.parents[1] / "shared" / "data" / "flexemg"
_FLEX_SESSIONS = ("001-Session1Train", "001-Session1Test", "001-Session2Test",
                  "001-Session3Test")
TUNING_SEED = 0
N_SUBJECTS = 4
DIFFICULTIES = (1.0, 1.5)
GRACE = 20  # frames (1 s) before a fault must be flagged
ONSET = 60  # frame of an activity from which a gain is applied (issue 32)
GAINS = (2.0, 3.0, 4.0)
GRID_LOG = (0.9, 1.0, 1.1, 1.2)
GRID_LOW = (0.5, 0.6, 0.7, 0.8)
GRID_SMOOTH = (0.2, 0.3, 0.4, 0.5)
GRID_FROM = (0.0, 1.0, 1.5)
_NAMES = ("GAIN_STEP_LOG", "GAIN_STEP_LOW", "GAIN_STEP_SMOOTH", "GAIN_STEP_FROM_REST")
DEEP_REST = 0.2  # the level of a deep rest before an activity, of the activity's first frame


class _Setting:
    """The step limits set for the duration of a ``with`` (None: the steps off)."""

    def __init__(self, values: tuple[float, float, float, float] | None) -> None:
        self.values = (math.inf, math.inf, 0.0, 0.0) if values is None else values

    def __enter__(self) -> None:
        self.old = tuple(getattr(sensors, n) for n in _NAMES)
        for n, v in zip(_NAMES, self.values, strict=True):
            setattr(sensors, n, v)

    def __exit__(self, *exc) -> None:
        for n, v in zip(_NAMES, self.old, strict=True):
            setattr(sensors, n, v)


def _still(rng, n: int) -> np.ndarray:
    """A still arm's accelerometer (flexemg has none): 1 g on z, 0.01 g noise."""
    return np.c_[0.01 * rng.standard_normal((n, 2)), 1.0 + 0.01 * rng.standard_normal(n)]


def _deep_rest(rng, emg: np.ndarray, acc: np.ndarray, n: int = 20):
    """An activity after ``n`` frames of a deep rest: its first frame at DEEP_REST of its
    level with a live sensor's frame-to-frame fluctuation, so that the activity starts with
    every channel multiplied at once (the hardest clean case for the steps)."""
    rest = np.tile(emg[:1] * DEEP_REST, (n, 1)) * np.exp(0.15 * rng.standard_normal(
        (n, emg.shape[1])))
    still = np.tile(acc[:1], (n, 1)) + 0.005 * rng.standard_normal((n, 3))
    return np.r_[rest, emg], np.r_[still, acc]


def _twin(profile, subject: str, seed: int, difficulty: float):
    rng = np.random.default_rng(seed)
    train, sessions = user_data(profile, subject, seed=seed, difficulty=difficulty,
                                n_subjects=N_SUBJECTS)
    clean = []  # (kind, emg, acc)
    mid = []  # (kind, emg, acc, onset)
    for s in sessions:
        emg, acc = np.asarray(s.emg, float), np.asarray(s.acc, float)
        clean.append(("sessions", emg, acc))
        starts = [int(np.flatnonzero(s.activity == k)[0]) for k in range(len(s.activities))]
        for k, t in enumerate(s.activities):
            te, ta = np.asarray(t.emg, float), np.asarray(t.acc, float)
            clean.append(("trials", te, ta))
            clean.append(("from a deep rest", *_deep_rest(rng, te, ta)))
            if len(te) >= ONSET + GRACE + 1:
                mid.append(("trials", te, ta, ONSET))
            end = starts[k + 1] if k + 1 < len(starts) else len(emg)
            if end - starts[k] >= ONSET + GRACE + 1:
                mid.append(("sessions", emg[:end], acc[:end], starts[k] + ONSET))
    return SensorRanges.of(train.trials), clean, mid


def _flexemg():
    rng = np.random.default_rng(0)
    train = [SimpleNamespace(emg=t.emg[t.labels != "rest"],
                             acc=_still(rng, int((t.labels != "rest").sum())))
             for t in load_flexemg(_FLEX / "001-Session1Train", normalization="none").trials]
    clean = []
    for name in _FLEX_SESSIONS:
        for t in load_flexemg(_FLEX / name, normalization="none").trials:
            e = np.asarray(t.emg, float)
            clean.append((name, e, _still(rng, len(e))))
    return SensorRanges.of(train), clean


def _told(emg: np.ndarray, onset: int, gain: float, active_from: float) -> bool:
    """Whether the gain step at ``onset`` is judged in the frame after it."""
    b = emg[onset - 3:onset + 2].copy()
    b[3:] *= gain
    return int(sensors.gain_steps(b, active_from)[-1]) > 0


def _grid_rows(ranges, clean, mid, grid) -> dict:
    rows = {}
    for setting in grid:
        active_from = setting[3] * ranges.emg_rest_level
        with _Setting(setting):
            row: dict = {"clean_steps": {}}
            for kind, emg, _ in clean:
                row["clean_steps"][kind] = row["clean_steps"].get(kind, 0) + int(
                    (sensors.gain_steps(emg, active_from) > 0).sum())
            for g in GAINS if mid else ():
                for kind in ("trials", "sessions"):
                    hits = [_told(e, on, g, active_from) for k, e, _, on in mid if k == kind]
                    row[f"gain {g:g} {kind} told"] = float(np.mean(hits)) if hits else 0.0
        rows["{:g}/{:g}/{:g}/{:g}".format(*setting)] = row
    return rows


def _replay(ranges, emg: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """``emg_gain`` per frame of one stream from a reset (the shipped ``SensorCheck``)."""
    run = SensorCheck().start(ranges)
    out = np.zeros(len(emg), dtype=bool)
    for i in range(len(emg)):
        out[i] = "emg_gain" in run.emg(emg[i])
        run.acc(acc[i])
    return out


def _shipped_rows(ranges, clean, mid, shipped) -> dict:
    rows = {}
    for name, setting in (("with steps", shipped), ("without steps", None)):
        with _Setting(setting):
            row: dict = {"clean_flagged": {}, "clean_frames": {}}
            for kind, emg, acc in clean:
                row["clean_flagged"][kind] = row["clean_flagged"].get(kind, 0) + int(
                    _replay(ranges, emg, acc).sum())
                row["clean_frames"][kind] = row["clean_frames"].get(kind, 0) + len(emg)
            for g in GAINS if mid else ():
                flagged = frames = 0
                for kind, emg, acc, onset in mid:
                    if kind != "trials":
                        continue
                    b = emg.copy()
                    b[onset:] *= g
                    f = _replay(ranges, b, acc)[onset + GRACE:]
                    flagged += int(f.sum())
                    frames += len(f)
                row[f"gain {g:g} trials flagged"] = flagged / frames if frames else 0.0
        rows[name] = row
    return rows


def _user(profile, subject: str | None, seed: int, difficulty: float | None, grid,
          shipped) -> dict:
    if subject is None:
        ranges, clean = _flexemg()
        mid = []
        name = {"subject": "flexemg 001"}
    else:
        ranges, clean, mid = _twin(profile, subject, seed, difficulty)
        name = {"subject": subject, "difficulty": difficulty}
    return name | {"grid": _grid_rows(ranges, clean, mid, grid),
                   "shipped": _shipped_rows(ranges, clean, mid, shipped)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=TUNING_SEED)
    ap.add_argument("--results", type=Path, default=None)
    ap.add_argument("--n-jobs", type=int, default=2)
    args = ap.parse_args()
    results = args.results or _HERE / "results" / (
        "gain_steps.json" if args.seed == TUNING_SEED else f"gain_steps_seed{args.seed}.json")
    t0 = time.perf_counter()
    profile = default_profile()
    shipped = tuple(float(getattr(sensors, n)) for n in _NAMES)
    tuning = args.seed == TUNING_SEED
    grid = list(product(GRID_LOG, GRID_LOW, GRID_SMOOTH, GRID_FROM)) if tuning else [shipped]
    jobs = [(f"S{k + 1}", d) for d in DIFFICULTIES for k in range(N_SUBJECTS)]
    if _FLEX.exists():
        jobs.append((None, None))
    users = Parallel(n_jobs=args.n_jobs)(
        delayed(_user)(profile, s, args.seed, d, grid, shipped) for s, d in jobs)
    keys = list(users[0]["grid"])
    table = {}
    for k in keys:
        rows = [u["grid"][k] for u in users]
        r = {"clean_steps": sum(sum(x["clean_steps"].values()) for x in rows),
             "flexemg_clean_steps": sum(sum(u["grid"][k]["clean_steps"].values())
                                        for u in users if u["subject"].startswith("flexemg"))}
        for g in GAINS:
            told = [(x[f"gain {g:g} trials told"] + x[f"gain {g:g} sessions told"]) / 2
                    for x in rows if f"gain {g:g} trials told" in x]
            r[f"gain {g:g} told_min"] = float(np.min(told))
            r[f"gain {g:g} told_mean"] = float(np.mean(told))
        table[k] = r
    ship_key = "{:g}/{:g}/{:g}/{:g}".format(*shipped)
    out = {"seed": args.seed, "tuning": tuning, "commit": commit(), "machine": machine(),
           "date": datetime.now(UTC).isoformat(timespec="seconds"), "grace_frames": GRACE,
           "onset_frame": ONSET, "flexemg": _FLEX.exists(), "shipped": ship_key,
           "table": table, "users": users}
    if tuning:
        ok = [k for k in keys if table[k]["clean_steps"] == 0]

        def rank(k):
            log, low, smooth, start = (float(x) for x in k.split("/"))
            r = table[k]
            return (-round(r["gain 4 told_min"], 2), -round(r["gain 4 told_mean"], 2),
                    -log, -low, smooth, start)

        out["chosen"] = min(ok, key=rank) if ok else None
    out["elapsed_s"] = time.perf_counter() - t0
    results.parent.mkdir(parents=True, exist_ok=True)
    results.write_text(json.dumps(out, indent=1) + "\n")
    r = table[ship_key]
    flags = {n: sum(sum(u["shipped"][n]["clean_flagged"].values()) for u in users)
             for n in ("with steps", "without steps")}
    g4 = {n: np.mean([u["shipped"][n]["gain 4 trials flagged"] for u in users
                      if "gain 4 trials flagged" in u["shipped"][n]])
          for n in ("with steps", "without steps")}
    print(f"seed={args.seed} shipped={ship_key} chosen={out.get('chosen')} "
          f"clean_steps={r['clean_steps']} gain4_told_min={r['gain 4 told_min']:.3f} "
          f"gain4_told_mean={r['gain 4 told_mean']:.3f} "
          f"clean_flagged_with={flags['with steps']} clean_flagged_without="
          f"{flags['without steps']} gain4_trials_flagged_with={g4['with steps']:.3f} "
          f"gain4_trials_flagged_without={g4['without steps']:.3f} "
          f"elapsed_s={out['elapsed_s']:.0f}")


if __name__ == "__main__":
    main()
