"""The moved-array and gain statistics on every user of the tuning seed and on flexemg.

On twin seed 0 only (the tuning seed; never a reported figure). For each user, the sensor
statistics are fitted as ``SharedController.fit`` fits them (``SensorRanges.of`` on trials
0-3 of every ADL), at difficulties 1.0 and 1.5 (a user at each is one of ``users``). The
user's five continuous sessions (trials 4-8, rests and idle movement between the activities)
are then read window by window as ``ControllerSession.step`` reads
them, clean, with the array moved for the whole session (reversed, shifted by one electrode,
permuted: seeded draws) and at a gain of 3 and 4. The same for flexemg subject 001 (fitted on
Session 1's gesture frames, its three test sessions streamed back to back).

``emg_placement``: for every window read (mean level at least a multiple of the fitted rest
level: the gate), its distance to the nearest training shape over the clean distance (the
99.9th percentile of the training windows' leave-one-trial-out nearest distances); the
sustained rule of ``control._sensors`` (a low quantile of the last evaluated distances above
the limit, held until it falls below an exit share of it) is replayed for a grid of frames,
quantile, exit and gate at that limit (``table``, key ``frames/quantile/exit/from_rest``),
and the shipped rule for a grid of the limit itself (``limit_table``): the package's
geometric mean of the clean and the moved distance (the 1st percentile of the training
windows shifted by one electrode), a share of the way from the one to the other, and fixed
multiples of the clean distance; its moved rows add the smallest sustained quantile over the
limit a moved stream reaches (``moved_trough_min``: how far above the limit it stays).
Each user's ``clean_distance`` and ``moved_distance`` (log mV) are in ``users``. ``emg_gain``:
the 40-frame median log level over the typical one against the training windows' 99.9th
percentile plus a margin, for a grid of margin, persistence, exit and gate (``gain``). Per
setting: the frames flagged in clean streams (false alarms: any is too many; flexemg Session
3, recorded with the array elsewhere, is listed apart) and the share of activity frames
flagged in the faulty streams from the 21st frame of the first activity on. The row the
package ships (its constants and limit) is marked ``shipped``. ``posture`` (twin only:
flexemg has no accelerometer): a sustained rule on the angle between the window's mean
acceleration and the nearest fitted posture, for a grid of limit, frames and gate, clean
against the x and z axes swapped; ``posture_given_adl``: the same angle against the
postures of the true ADL only.

Run (writes ``benchmarks/results/placement_limits.json``; about 5 minutes on 2 cores)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/placement_limits.py
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import UTC, datetime
from itertools import product
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from joblib import Parallel, delayed

import shared_control.control._sensors as sensors
from _provenance import commit, machine  # this directory
from shared_control.control._sensors import SIGNAL_WINDOW_FRAMES, SensorRanges
from shared_control.data import default_profile, load_flexemg
from shared_control.experiments.scoreboard import user_data

_HERE = Path(__file__).resolve().parent
SEED = 0  # the tuning seed: never a reported figure
DIFFICULTIES = (1.0, 1.5)
N_SUBJECTS = 4
_FLEX = _HERE.parents[1] / "shared" / "data" / "flexemg"
_FLEX_TEST = ("001-Session1Test", "001-Session2Test", "001-Session3Test")
N_CHANNELS = 59
PERMUTATIONS = 3
#: The grid of the sustained rule: frames, quantile, exit share.
GRID_FRAMES = (20, 30, 40)
GRID_QUANTILE = (0.1, 0.25, 0.5)
GRID_EXIT = (0.8,)
#: Gates on the window's level (multiples of the fitted rest level) below which a window is
#: not evaluated.
GRID_FROM = (0.5, 1.0, 1.5, 2.0)
#: The limit, on the shipped rule: ``geometric`` is the package's (``sensors._placement_limit``:
#: the geometric mean of the clean and the moved distance); ``headroom h`` puts it h of the
#: way from the clean distance up to the moved one (0 is the clean distance, the limit of the
#: rows of ``table``); ``margin m`` at m x the clean distance, whatever the moved one.
GRID_HEADROOM = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.75)
GRID_MARGIN = (1.1, 1.2, 1.3, 1.5)
#: The fast tier of ``emg_placement`` (on the shipped rule and limit): the last n evaluated
#: windows and the factor over the limit their low quantile must pass (``fast_table``).
GRID_FAST_FRAMES = (5, 10, 15, 20)
GRID_FAST_FACTOR = (1.1, 1.25, 1.5, 2.0, 3.0)


def _moves(rng, n_channels: int = N_CHANNELS) -> dict:
    out = {"clean": None, "reversed": lambda e: e[:, ::-1],
           "shifted": lambda e: np.roll(e, 1, axis=1)}
    for d in range(PERMUTATIONS):
        order = rng.permutation(n_channels)
        out[f"permuted {d}"] = (lambda o: lambda e: e[:, o])(order)
    return out


def _distances(stats, emg: np.ndarray, limit: float | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: the window's mean level and its shape distance over ``limit`` (the fitted
    one by default; nan for the first frames, before a full window)."""
    w = SIGNAL_WINDOW_FRAMES
    c = np.cumsum(np.r_[np.zeros((1, emg.shape[1])), emg], axis=0)
    means = (c[w:] - c[:-w]) / w
    level = np.full(len(emg), np.nan)
    dist = np.full(len(emg), np.nan)
    level[w - 1:] = means.mean(axis=1)
    logs = np.log(np.maximum(means, sensors._TINY_MV))
    dist[w - 1:] = sensors._nearest(sensors._shape(logs), stats.shapes.astype(np.float64)) / (
        stats.shape_limit if limit is None else limit)
    return level, dist


def _placement_fit(train) -> tuple[float, float]:
    """The clean and moved distances (log mV) the package's limit is placed between, as
    ``SensorRanges.of`` fits them on ``train``."""
    w = SIGNAL_WINDOW_FRAMES
    segs = [s for s in sensors._segments(train) if s.n_frames >= w]
    _, logs, groups = sensors._training_logs(segs, w)
    _, clean, moved = sensors._placement_fit(logs, groups)
    return clean, moved


def _tally(per, move, run):
    """Flagged and judged frames, the peak and trough quantiles and the first flagged frame of
    each stream of ``per`` under ``run(levels, distances, active) -> (flags, peak, trough)``:
    a clean stream (``move`` None) counts every flagged frame, a moved one its active frames
    from 20 after its first activity."""
    n_flag = n_act = 0
    firsts = []
    peak, trough = 0.0, np.inf
    for lv, d, a in per:
        f, p, t = run(lv, d, a)
        peak, trough = max(peak, p), min(trough, t)
        start = int(np.flatnonzero(a)[0]) + 20
        judged = a.copy()
        judged[:start] = False
        n_flag += int(f.sum()) if move is None else int(f[judged].sum())
        n_act += int(judged.sum())
        hit = np.flatnonzero(f)
        firsts.append(int(hit[0]) - start + 20 if len(hit) else -1)
    return n_flag, n_act, peak, trough, firsts


def _replay(level, dist, active, rest, frames, quantile, exit_share, from_rest,
            fast: tuple[int, float] | None = None):
    """Flags per frame of the sustained rule over the evaluated windows, and the largest and
    the smallest quantile it compared with the limit. ``fast`` ``(n, factor)`` adds the fast
    tier: flagged at once when the same quantile of the last n evaluated windows is above
    ``factor`` x the limit (``None``: the sustained rule alone)."""
    k = max(1, round(quantile * frames))
    fk = max(1, round(quantile * fast[0])) if fast else 0
    ring: list[float] = []
    bad = False
    peak, trough = 0.0, np.inf
    flags = np.zeros(len(level), bool)
    for i in range(len(level)):
        if np.isfinite(level[i]) and level[i] >= from_rest * rest:
            ring.append(dist[i])
            if len(ring) > frames:
                ring.pop(0)
            if len(ring) == frames:
                low = np.partition(np.asarray(ring), k - 1)[k - 1]
                peak = max(peak, float(low))
                trough = min(trough, float(low))
                bad = low > (exit_share if bad else 1.0)
            if fast and not bad and len(ring) >= fast[0]:
                bad = np.partition(np.asarray(ring[-fast[0]:]), fk - 1)[fk - 1] > fast[1]
        flags[i] = bad
    return flags, peak, trough


def _shipped_fast() -> tuple[int, float] | None:
    """The package's fast tier, ``(windows, factor)``, or ``None`` without one."""
    n = getattr(sensors, "PLACEMENT_FAST_FRAMES", 0)
    return (n, sensors.PLACEMENT_FAST_FACTOR) if n else None


def _user(profile, subject: str, difficulty: float) -> dict:
    train, sessions = user_data(profile, subject, seed=SEED, difficulty=difficulty,
                                n_subjects=N_SUBJECTS)
    streams = [(np.asarray(s.emg, float), np.asarray(s.activity) >= 0) for s in sessions]
    out = {"subject": f"{subject} at {difficulty:g}", "difficulty": difficulty} | _evaluate(
        list(train.trials), streams)
    ranges = SensorRanges.of(list(train.trials))
    out["posture"] = _posture_rows(ranges, [(np.asarray(s.emg, float), np.asarray(s.acc, float),
                                             np.asarray(s.activity) >= 0) for s in sessions])
    out["posture_given_adl"] = _adl_posture_angles(train, sessions)
    return out


def _flexemg(name: str) -> dict:
    """Subject 001 of flexemg: ranges fitted on the gesture frames of Session 1's training
    recording (as ``fit`` sees activities), each test session's trials streamed back to back
    (their used frames, rest included); the accelerometer, which the recordings lack, is a
    still arm (1 g on z, 0.01 g noise)."""
    rng = np.random.default_rng(SEED)

    def still(n):
        return np.c_[0.01 * rng.standard_normal((n, 2)), 1.0 + 0.01 * rng.standard_normal(n)]

    train = [SimpleNamespace(emg=t.emg[t.labels != "rest"],
                             acc=still(int((t.labels != "rest").sum())))
             for t in load_flexemg(_FLEX / "001-Session1Train", normalization="none").trials]
    test = load_flexemg(_FLEX / name, normalization="none").trials
    emg = np.concatenate([t.emg[t.used] for t in test])
    active = np.concatenate([t.labels[t.used] != "rest" for t in test])
    return {"subject": f"flexemg {name}"} | _evaluate(train, [(emg, active)])


GAIN_MARGINS = (0.2, 0.3, 0.4, 0.5)
GAIN_PERSISTS = (10, 20)
GAIN_EXITS = (1.0, 2.0, 3.0)
GAINS = (3.0, 4.0)


def _gain_stat(stats, emg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: the 10-frame mean level (the gate) and the gain statistic of the last
    GAIN_FRAMES frames (nan before)."""
    w, g = SIGNAL_WINDOW_FRAMES, sensors.GAIN_FRAMES
    c = np.cumsum(np.r_[np.zeros((1, emg.shape[1])), emg], axis=0)
    level = np.full(len(emg), np.nan)
    level[w - 1:] = ((c[w:] - c[:-w]) / w).mean(axis=1)
    stat = np.full(len(emg), np.nan)
    stat[g - 1:] = np.median(np.log(np.maximum((c[g:] - c[:-g]) / g, sensors._TINY_MV))
                             - stats.emg_log_mean, axis=1)
    return level, stat


def _gain_rows(ranges, streams) -> dict:
    """The emg_gain rule's false alarms and flagged shares over its grid."""
    stats = ranges.signals
    base = stats.gain_limit - sensors.GAIN_MARGIN  # the training windows' 99.9th percentile
    cases = {"clean": 1.0} | {f"gain {x:g}": x for x in GAINS}
    rows: dict = {}
    peaks: dict = {}
    for name, gain in cases.items():
        per = [(_gain_stat(stats, gain * emg), active) for emg, active in streams]
        if name == "clean":
            # how far above the training percentile a clean stream stays for `persist`
            # evaluated frames in a row (the margin a limit needs), per gate
            for persist, fr in product(GAIN_PERSISTS, GRID_FROM):
                top = -np.inf
                for (level, stat), _ in per:
                    ev = stat[np.isfinite(stat) & (level >= fr * ranges.emg_rest_level)]
                    if len(ev) >= persist:
                        run = np.lib.stride_tricks.sliding_window_view(ev, persist).min(axis=1)
                        top = max(top, float(run.max()))
                peaks[f"{persist}/{fr}"] = round(top - base, 3)
        for margin, persist, ex, fr in product(GAIN_MARGINS, GAIN_PERSISTS, GAIN_EXITS,
                                               GRID_FROM):
            limit = base + margin
            n_flag = n_act = 0
            for (level, stat), active in per:
                bad, above = False, 0
                flags = np.zeros(len(level), bool)
                for i in range(len(level)):
                    if np.isfinite(stat[i]) and level[i] >= fr * ranges.emg_rest_level:
                        above = above + 1 if stat[i] > limit else 0
                        bad = (stat[i] > limit - ex) if bad else (
                            above >= persist)
                    flags[i] = bad
                judged = active.copy()
                judged[:int(np.flatnonzero(active)[0]) + 20] = False
                n_flag += int(flags.sum()) if name == "clean" else int(flags[judged].sum())
                n_act += int(judged.sum())
            rows.setdefault(f"{margin}/{persist}/{ex}/{fr}", {})[name] = (
                n_flag if name == "clean" else round(n_flag / max(n_act, 1), 4))
    return {"clean_peak_above_percentile": peaks, "rows": rows}


POSTURE_DEG = (8.0, 10.0, 12.0, 15.0, 20.0)
POSTURE_FRAMES = (30, 60)
POSTURE_FROM = (0.0, 1.5)


def _posture_angles(stats, acc: np.ndarray) -> np.ndarray:
    """Per frame: the angle (degrees) between the 10-frame mean acceleration and the nearest
    fitted posture (nan before a full window)."""
    w = SIGNAL_WINDOW_FRAMES
    c = np.cumsum(np.r_[np.zeros((1, 3)), acc], axis=0)
    mean = (c[w:] - c[:-w]) / w
    unit = mean / np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-12)
    out = np.full(len(acc), np.nan)
    out[w - 1:] = np.degrees(np.arccos(np.clip((unit @ stats.postures.T).max(axis=1), -1, 1)))
    return out


def _adl_posture_angles(train, sessions) -> dict:
    """Percentiles (10, 50, 90, 99, 99.9) of the angle, degrees, between each activity
    window's mean acceleration and the nearest training window's of the same (true) ADL:
    what a posture check told the ADL by the EMG could see at best."""
    def dirs(acc):
        w = SIGNAL_WINDOW_FRAMES
        c = np.cumsum(np.r_[np.zeros((1, 3)), acc], axis=0)
        m = (c[w:] - c[:-w]) / w
        return m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-12)

    ref: dict = {}
    for t in train.trials:
        ref.setdefault(t.adl, []).append(dirs(np.asarray(t.acc, float))[::5])
    ref = {k: np.concatenate(v) for k, v in ref.items()}
    out = {}
    for name, swap in (("clean", False), ("acc x and z swapped", True)):
        angles = []
        for s in sessions:
            for t in s.activities:
                a = np.asarray(t.acc, float)
                d = dirs(a[:, [2, 1, 0]] if swap else a)
                angles.append(np.degrees(np.arccos(np.clip((d @ ref[t.adl].T).max(axis=1),
                                                           -1.0, 1.0))))
        out[name] = [round(float(x), 1) for x in np.percentile(np.concatenate(angles),
                                                                [10, 50, 90, 99, 99.9])]
    return out


def _posture_rows(ranges, streams) -> dict:
    """A sustained posture rule (the 10th percentile of the last N evaluated angles above a
    limit) on clean and x/z-swapped accelerometer streams."""
    stats = ranges.signals
    rows: dict = {}
    for name, swap in (("clean", False), ("acc x and z swapped", True)):
        per = []
        for emg, acc, active in streams:
            a = acc[:, [2, 1, 0]] if swap else acc
            w = SIGNAL_WINDOW_FRAMES
            c = np.cumsum(np.r_[0.0, emg.mean(axis=1)])
            level = np.r_[np.full(w - 1, np.nan), (c[w:] - c[:-w]) / w]
            per.append((level, _posture_angles(stats, a), active))
        for deg, frames, fr in product(POSTURE_DEG, POSTURE_FRAMES, POSTURE_FROM):
            n_flag = n_act = 0
            for level, ang, active in per:
                f, _, _ = _replay(level if fr else np.where(np.isfinite(ang), 1.0, np.nan),
                               ang / deg, active, ranges.emg_rest_level if fr else 1.0,
                               frames, 0.1, 0.8, fr if fr else 1.0)
                judged = active.copy()
                judged[:int(np.flatnonzero(active)[0]) + 20] = False
                n_flag += int(f.sum()) if not swap else int(f[judged].sum())
                n_act += int(judged.sum())
            rows.setdefault(f"{deg}/{frames}/{fr}", {})[name] = (
                n_flag if not swap else round(n_flag / max(n_act, 1), 4))
    return rows


def _limits(clean: float, moved: float) -> dict:
    """The limit grid: name -> limit over the clean distance."""
    out = {"geometric": sensors._placement_limit(clean, moved) / clean}
    out |= {f"headroom {h:g}": 1.0 + h * max(0.0, moved - clean) / clean for h in GRID_HEADROOM}
    return out | {f"margin {m:g}": m for m in GRID_MARGIN}


def _shipped_limit() -> str:
    return "geometric"


def _fast_key(fast: tuple[int, float] | None) -> str:
    return "none" if fast is None else f"{fast[0]}/{fast[1]:g}"


def _evaluate(train, streams) -> dict:
    ranges = SensorRanges.of(train)
    stats = ranges.signals
    clean_d, moved_d = _placement_fit(train)
    limits = _limits(clean_d, moved_d)
    rng = np.random.default_rng(SEED)
    moves = _moves(rng, stats.n_channels)
    at_limit = limits[_shipped_limit()]
    rows: dict = {}
    limit_rows: dict = {}
    fast_rows: dict = {}
    percentiles: dict = {}
    for name, move in moves.items():
        per = []
        for emg, active in streams:
            if move is not None:
                emg = move(emg)
            # over the clean distance: the rows of the rule's grid keep their limit
            level, dist = _distances(stats, emg, clean_d)
            per.append((level, dist, active))
        percentiles[name] = {}
        for fr in GRID_FROM:
            ev = np.concatenate([d[(lv >= fr * ranges.emg_rest_level) & np.isfinite(d)]
                                 for lv, d, _ in per])
            percentiles[name][f"from {fr}"] = {
                "share_evaluated": round(len(ev) / sum(len(d) for _, d, _ in per), 3),
                "percentiles_1_25_50_75_99.9": [round(float(x), 3) for x in np.percentile(
                    ev, [1, 25, 50, 75, 99.9])] if len(ev) else []}
        for frames, q, ex, fr in product(GRID_FRAMES, GRID_QUANTILE, GRID_EXIT, GRID_FROM):
            n_flag, n_act, peak, _, firsts = _tally(
                per, move, lambda lv, d, a, args=(frames, q, ex, fr):
                _replay(lv, d, a, ranges.emg_rest_level, *args))
            key = f"{frames}/{q}/{ex}/{fr}"
            rows.setdefault(key, {})[name] = _row(move is None, n_flag, n_act, peak, firsts)
        # the limit grid on the shipped rule (with its fast tier)
        for lname, scale in limits.items():
            n_flag, n_act, peak, trough, firsts = _tally(
                per, move, lambda lv, d, a, scale=scale:
                _replay(lv, d / scale, a, ranges.emg_rest_level, sensors.PLACEMENT_FRAMES,
                        sensors.PLACEMENT_QUANTILE, sensors.PLACEMENT_EXIT,
                        sensors.ACTIVITY_FROM_REST, _shipped_fast()))
            row = _row(move is None, n_flag, n_act, peak, firsts)
            if move is not None:  # how far above the limit the moved stream always stays
                row["trough"] = round(trough, 3)
            limit_rows.setdefault(lname, {})[name] = row
        # the fast tier's grid on the shipped sustained rule and limit ("none": without it)
        for fast in [None, *product(GRID_FAST_FRAMES, GRID_FAST_FACTOR)]:
            n_flag, n_act, peak, _, firsts = _tally(
                per, move, lambda lv, d, a, fast=fast:
                _replay(lv, d / at_limit, a, ranges.emg_rest_level, sensors.PLACEMENT_FRAMES,
                        sensors.PLACEMENT_QUANTILE, sensors.PLACEMENT_EXIT,
                        sensors.ACTIVITY_FROM_REST, fast))
            fast_rows.setdefault(_fast_key(fast), {})[name] = _row(
                move is None, n_flag, n_act, peak, firsts)
    return {"rest_level": ranges.emg_rest_level, "shape_limit": stats.shape_limit,
            "clean_distance": clean_d, "moved_distance": moved_d,
            "limit_over_clean": {k: round(v, 4) for k, v in limits.items()},
            "percentiles": percentiles, "rows": rows, "limit_rows": limit_rows,
            "fast_rows": fast_rows,
            "gain": _gain_rows(ranges, streams)}


def _row(clean: bool, n_flag: int, n_act: int, peak: float, firsts: list) -> dict:
    return ({"false_alarm_frames": n_flag, "peak": round(peak, 3)} if clean else
            {"flagged_share": round(n_flag / max(n_act, 1), 4),
             "first_flag_median": float(np.median(firsts))})


def _table(users: list[dict], rows: str, shipped: str | None) -> dict:
    """Per key of ``users[i][rows]``: the twin users' false alarms (summed), clean peak and
    least flagged share per move; flexemg's per session (Session 3 apart)."""
    table = {}
    for key in users[0][rows]:
        row: dict = {"false_alarm_frames": 0}
        moved: dict = {}
        firsts: dict = {}
        troughs: dict = {}
        for u in users:
            got = u[rows][key]
            if u["subject"].startswith("flexemg"):
                v = got["clean"]["false_alarm_frames"]
                row[u["subject"] + " clean flagged"] = v
                row[u["subject"] + " clean peak"] = got["clean"]["peak"]
                if not u["subject"].endswith("Session3Test"):
                    row["flexemg_false_alarm_frames"] = row.get(
                        "flexemg_false_alarm_frames", 0) + v
                    for name, m in got.items():
                        if name != "clean":
                            fm = row.setdefault("flexemg_flagged_share_min", {})
                            fm[name] = min(fm.get(name, 1.0), m["flagged_share"])
                continue
            for name, v in got.items():
                if name == "clean":
                    row["false_alarm_frames"] += v["false_alarm_frames"]
                    row["clean_peak"] = max(row.get("clean_peak", 0.0), v["peak"])
                else:
                    moved.setdefault(name, []).append(v["flagged_share"])
                    firsts.setdefault(name, []).append(v["first_flag_median"])
                    if "trough" in v:
                        troughs.setdefault(name, []).append(v["trough"])
        row["flagged_share_min"] = {n: min(v) for n, v in moved.items()}
        # frames from the first activity to the first flag (median over a user's streams),
        # over the twin users: the mean and the slowest user's
        row["first_flag_median_mean"] = {n: round(float(np.mean(v)), 1)
                                         for n, v in firsts.items()}
        row["first_flag_median_max"] = {n: max(v) for n, v in firsts.items()}
        if troughs:  # the smallest sustained quantile over the limit of a moved twin stream
            row["moved_trough_min"] = {n: min(v) for n, v in troughs.items()}
        row["shipped"] = key == shipped
        table[key] = row
    return table


def _fast_chosen(table: dict) -> str:
    """The fast tier's choice: among the settings that flag no clean frame on the twin or on
    flexemg Sessions 1-2, flag no smaller share of any moved stream than the sustained rule
    alone, and keep one step of margin (the next smaller factor of the grid with as many
    windows flags no clean frame either: a setting next to a false alarm on the tuning seed
    is not chosen), the earliest first flag (mean over the moves of the mean over the users);
    ties go to the larger factor, then the more windows. ``none`` when no setting
    qualifies."""
    base = table["none"]["flagged_share_min"]

    def clean(key: str) -> bool:
        row = table[key]
        return row["false_alarm_frames"] == 0 and row.get("flexemg_false_alarm_frames", 0) == 0

    def ok(key: str) -> bool:
        n, f = key.split("/")
        lower = [x for x in GRID_FAST_FACTOR if x < float(f)]
        return (bool(lower) and clean(key) and clean(f"{n}/{max(lower):g}")
                and all(table[key]["flagged_share_min"][m] >= v for m, v in base.items()))

    def rank(key: str):
        n, f = key.split("/")
        return (round(float(np.mean(list(table[key]["first_flag_median_mean"].values()))), 1),
                -float(f), -int(n))

    good = [k for k in table if k != "none" and ok(k)]
    return min(good, key=rank) if good else "none"


def _print_rows(table: dict, label: str = "") -> None:
    for key, row in table.items():
        worst = min(row["flagged_share_min"].values())
        s3 = row.get("flexemg 001-Session3Test clean flagged", -1)
        fpk = max(row.get(f"flexemg {n} clean peak", 0.0) for n in _FLEX_TEST[:2])
        print(f"{label}{key:>18}  false_alarms={row['false_alarm_frames']:5d}  "
              f"peak={row['clean_peak']:.2f} flexemg_peak={fpk:.2f}  "
              f"flexemg_s12={row.get('flexemg_false_alarm_frames', -1):5d}  "
              f"flexemg_s3={s3:5d}  "
              f"moved_min={worst:.3f}  flexemg_moved_min="
              f"{min(row.get('flexemg_flagged_share_min', {'-': -1}).values()):.3f}  "
              f"{'shipped' if row['shipped'] else ''}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--results", type=Path, default=_HERE / "results" / "placement_limits.json")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    profile = default_profile()
    subjects = [f"S{i + 1}" for i in range(N_SUBJECTS)]
    jobs = [delayed(_user)(profile, s, d) for d in DIFFICULTIES for s in subjects]
    if _FLEX.is_dir():
        jobs += [delayed(_flexemg)(n) for n in _FLEX_TEST]
    users = Parallel(n_jobs=args.jobs)(jobs)
    shipped = (f"{sensors.PLACEMENT_FRAMES}/{sensors.PLACEMENT_QUANTILE}/"
               f"{sensors.PLACEMENT_EXIT}/{sensors.ACTIVITY_FROM_REST}")
    shipped_gain = (f"{sensors.GAIN_MARGIN}/{sensors.GAIN_PERSIST}/{sensors.GAIN_EXIT}/"
                    f"{sensors.ACTIVITY_FROM_REST}")
    # the rows of the rule's grid are at the clean distance (headroom 0), not the package's
    table = _table(users, "rows", None)
    limit_table = _table(users, "limit_rows", _shipped_limit())
    fast_table = _table(users, "fast_rows", _fast_key(_shipped_fast()))
    gain = {key: {u["subject"]: u["gain"]["rows"][key] for u in users}
            for key in users[0]["gain"]["rows"]}
    # emg_gain's choice: among the settings at the shipped gate (shared with emg_placement)
    # with no clean frame flagged on the twin or flexemg Sessions 1-2, the highest share of a
    # gain of 4's frames for the user where it is lowest, then of a gain of 3's; ties go to
    # the smallest margin, persistence and exit
    def _gain_summary(per: dict) -> tuple[int, float, float]:
        twin = [v for k, v in per.items() if not k.startswith("flexemg")]
        fa = sum(v["clean"] for v in twin) + sum(
            v["clean"] for k, v in per.items()
            if k.startswith("flexemg") and not k.endswith("Session3Test"))
        return fa, min(v["gain 4"] for v in twin), min(v["gain 3"] for v in twin)

    ok = [k for k, per in gain.items() if k.endswith(f"/{sensors.ACTIVITY_FROM_REST}")
          and _gain_summary(per)[0] == 0]

    def _gain_rank(k: str):
        margin, persist, ex, _ = (float(x) for x in k.split("/"))
        _, g4, g3 = _gain_summary(gain[k])
        return (-round(g4, 3), -round(g3, 3), margin, persist, ex)

    out = {"command": "python benchmarks/placement_limits.py " + " ".join(argv or sys.argv[1:]),
           "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1), "seed": SEED,
           "grid_key": "frames/quantile/exit/from_rest", "table": table,
           "limit_key": "the limit on the shipped rule (headroom h: h of the way from the "
                        "clean distance to the moved one; margin m: m x the clean distance)",
           "limit_table": limit_table,
           "gain_key": "margin/persist/exit/from_rest", "gain": gain,
           "gain_chosen": min(ok, key=_gain_rank) if ok else None,
           "fast_key": "windows/factor of the fast tier on the shipped rule and limit "
                       "(none: the sustained rule alone); first_flag_median_mean: frames "
                       "from the first activity to the first flag, mean over the twin users",
           "fast_table": fast_table, "fast_chosen": _fast_chosen(fast_table),
           "shipped": {"placement": shipped, "placement_limit": _shipped_limit(),
                       "placement_fast": _fast_key(_shipped_fast()), "gain": shipped_gain},
           "users": users}
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps(out, indent=1) + "\n")
    _print_rows(table)
    _print_rows(limit_table, f"limit ({shipped}) ")
    _print_rows(fast_table, "fast ")
    for key, row in fast_table.items():
        print(f"fast {key:>8}  first flag, mean over users: {row['first_flag_median_mean']}  "
              f"slowest user: {row['first_flag_median_max']}")
    print(f"fast tier chosen: {out['fast_chosen']}")
    print("moved / clean distance: " + "; ".join(
        f"{u['subject']} {u['moved_distance'] / u['clean_distance']:.2f}" for u in users))
    for key, per in gain.items():
        twin = [v for k, v in per.items() if not k.startswith("flexemg")]
        fa = sum(v["clean"] for v in twin)
        ffa = sum(v["clean"] for k, v in per.items() if k.startswith("flexemg")
                  and not k.endswith("Session3Test"))
        if key.endswith("/1.0/0.5"):
            continue
        print(f"gain {key:>12}  false_alarms={fa:5d} flexemg_s12={ffa:5d}  " + "  ".join(
            f"{g}: min {min(v[g] for v in twin):.3f}" for g in twin[0] if g != "clean")
              + ("  shipped" if key == shipped_gain else ""))
    twin = [u for u in users if "posture" in u]
    for key in twin[0]["posture"]:
        fa = sum(u["posture"][key]["clean"] for u in twin)
        sw = min(u["posture"][key]["acc x and z swapped"] for u in twin)
        print(f"posture {key:>12}  false_alarms={fa:5d}  swapped_min={sw:.3f}")
    for u in twin:
        print(f"posture given the ADL, {u['subject']}: {u['posture_given_adl']}")
    print("gain: clean peak above the training percentile (persist/from_rest): " + "; ".join(
        f"{u['subject']} {u['gain']['clean_peak_above_percentile']}" for u in users))
    return 0


if __name__ == "__main__":
    sys.exit(main())
