"""Can a statistic of the EMG window tell a reversed, shifted or permuted array from another day?

Three statistics of the 10-frame window (``SIGNAL_WINDOW_FRAMES``), each divided by its limit
fitted on the training frames, measured on the windows at or above half the fitted rest level
(where ``emg_pattern`` is checked):

- ``pattern``: the shipped ``emg_pattern`` distance (``SignalStats.pattern_distance`` over its
  ``pattern_limit``, which is 3.5x the training windows' 99.9th percentile);
- ``shape_knn``: the shipped ``emg_placement`` statistic (``SignalStats.shape_distance`` over
  its ``shape_limit``): the RMS distance of the window's log level minus its mean over the
  channels (blind to a common gain) to the nearest training window's (at most 2,000 kept),
  over the 99.9th percentile of the training windows' leave-one-trial-out distance;
- ``fluctuation``: the mean over the window's frames of ``d' P d / n_channels``, ``d`` the
  frame's log MAV minus the window's mean (blind to any per-channel gain) and ``P`` the inverse
  of the pooled training deviations' covariance (shrunk 0.2 to its diagonal), over the
  training windows' 99.9th percentile.

and ``placement``, the shipped persistence rule on it: the share of frames the sensor
checks (``SensorCheck().start(ranges)``, windowed EMG checks) flag ``emg_placement``, over
the active frames (window at or above the gate) and over every counted frame, each trial
streamed from its start.

Two faults that keep the array's shape, measured apart (``gain`` and ``acc_axes``):

- ``gain``: the shipped ``emg_gain`` statistic (``SignalStats.gain_level`` of the last
  ``GAIN_FRAMES`` frames) minus its limit, log units, on the active frames, and the share of
  the active frames the shipped rule flags, for EMG at 1x, 2x, 4x, 6x, 8x;
- ``acc_axes`` (twin only: flexemg has no accelerometer): the accelerometer's x and z axes
  swapped against clean, by two statistics of 40-frame windows, neither shipped:
  ``joint_knn``, the distance of (0.3 x the per-axis log variances, the unit mean direction,
  the three axis correlations) to the nearest training window's over the 99.9th percentile
  of the training windows' leave-one-trial-out distances; and ``emg_conditioned``, the
  median over 40 frames of the angle between the 10-frame mean acceleration and the nearest
  of the mean directions of the 20 training windows nearest in EMG shape, over its largest
  clean value.

On twin seed 0 (the tuning seed), user S1, fitted on trials 0-3 of every ADL and run on the
held-out trial 4 of every ADL; and on the real flexemg recordings (``../shared/data/flexemg``,
subject 001, fitted on the gesture frames of ``001-Session1Train``, run on the used frames of
the three test sessions, other days among them). Faults: none, channels reversed, shifted by
one electrode, permuted (one seeded draw).

Run (writes ``benchmarks/results/pattern_checks.json``; about 3 minutes)::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/pattern_checks.py
"""

from __future__ import annotations

import json
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from _provenance import commit, machine  # this directory
from shared_control.control._sensors import (
    GAIN_FRAMES,
    SIGNAL_WINDOW_FRAMES,
    SensorCheck,
    SensorRanges,
    _shape,
    _windows,
)
from shared_control.data import default_profile, load_flexemg
from shared_control.data.synthetic import generate

_HERE = Path(__file__).resolve().parent
_FLEX = _HERE.parents[1] / "shared" / "data" / "flexemg"
_FLEX_TEST = ("001-Session1Test", "001-Session2Test", "001-Session3Test")
SEED = 0
W = SIGNAL_WINDOW_FRAMES
_SHRINK = 0.2
_PCTS = (0.1, 5.0, 50.0, 99.9, 100.0)


def _log(x):
    return np.log(np.maximum(x, 1e-9))


def _deviations(emg):
    lg = _log(emg)
    idx = np.arange(W)[None, :] + np.arange(len(lg) - W + 1)[:, None]
    seg = lg[idx]  # (windows, W, channels)
    return seg - seg.mean(axis=1, keepdims=True)


class _Fitted:
    def __init__(self, train):
        rng = np.random.default_rng(SEED)
        # no accelerometer in flexemg: gravity with sensor noise (the same for the twin)
        self.ranges = SensorRanges.of([SimpleNamespace(
            emg=e, acc=[0.0, 0.0, 1.0] + 0.01 * rng.standard_normal((len(e), 3)))
            for e in train])
        self.stats = self.ranges.signals
        self.gate = SensorCheck().start(self.ranges).pattern_from
        dev = np.concatenate([_deviations(e).reshape(-1, e.shape[1]) for e in train])
        cov = np.cov(dev.T)
        cov = (1 - _SHRINK) * cov + _SHRINK * np.diag(np.diag(cov))
        self.precision = np.linalg.inv(cov + np.eye(len(cov)) * 1e-9 * np.trace(cov) / len(cov))
        self.fluct_limit = float(np.percentile(np.concatenate(
            [self._fluct(e) for e in train]), 99.9))

    def _fluct(self, emg):
        d = _deviations(emg)
        return np.einsum("wtj,jk,wtk->wt", d, self.precision, d).mean(axis=1) / d.shape[2]

    def measure(self, emg):
        """Per active window: each statistic over its limit."""
        active = _windows(emg, W).mean(axis=1) >= self.gate
        means = _windows(emg, W)[active]
        st = self.stats
        return {"pattern": np.array([st.pattern_distance(_log(m)) for m in means])
                / st.pattern_limit,
                "shape_knn": np.array([st.shape_distance(_log(m)) for m in means])
                / st.shape_limit,
                "fluctuation": self._fluct(emg)[active] / self.fluct_limit}

    def placement(self, emg, used):
        """Frames flagged ``emg_placement`` by the shipped checks streaming ``emg`` from its
        start: (active counted frames, of them flagged, counted frames, of them flagged)."""
        run = SensorCheck().start(self.ranges)
        means = np.r_[np.zeros(W - 1), _windows(emg, W).mean(axis=1)]
        out = np.zeros(4, dtype=int)
        for i, v in enumerate(emg):
            run._emg_frame(v)
            flagged = "emg_placement" in run._emg_window(v)
            if used[i]:
                active = i >= W - 1 and means[i] >= self.gate
                out += (active, active and flagged, 1, flagged)
        return out


    def gain(self, emg, used):
        """Per active window of GAIN_FRAMES frames: the emg_gain statistic minus its limit;
        and the shipped rule's flagged share of the active counted frames."""
        st, run = self.stats, SensorCheck().start(self.ranges)
        means = np.r_[np.zeros(W - 1), _windows(emg, W).mean(axis=1)]
        stat, n = [], np.zeros(2, dtype=int)
        for i, v in enumerate(emg):
            run._emg_frame(v)
            flagged = "emg_gain" in run._emg_window(v)
            active = i >= GAIN_FRAMES - 1 and means[i] >= self.gate
            if active:
                stat.append(st.gain_level(emg[i - GAIN_FRAMES + 1:i + 1].mean(axis=0))
                            - st.gain_limit)
            if used[i] and active:
                n += (1, flagged)
        return np.array(stat), n


_GAINS = (1.0, 2.0, 4.0, 6.0, 8.0)


def _gain_table(fitted, tests):
    out = {}
    for name, trials in tests.items():
        for k in _GAINS:
            got = [fitted.gain(k * e, used) for e, used in trials]
            x = np.concatenate([g[0] for g in got])
            n = sum(g[1] for g in got)
            out.setdefault(name, {})[f"x{k:g}"] = {
                "over_limit_percentiles": dict(zip(map(str, _PCTS), np.percentile(
                    x, _PCTS).round(3).tolist(), strict=True)),
                "share_above_limit": float(np.mean(x > 0)),
                "active_frames": int(n[0]), "active_flagged": int(n[1]),
                "active_share": float(n[1] / max(n[0], 1))}
    return out


_L = 40  # frames of the accelerometer statistics
_K = 20  # EMG-nearest training windows of emg_conditioned


def _acc_features(acc):
    m = _windows(acc, _L)
    cov = np.stack([_windows(acc[:, [i]] * acc[:, [j]], _L)[:, 0] - m[:, i] * m[:, j]
                    for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))], axis=1)
    var = np.maximum(cov[:, :3], 1e-12)
    sd = np.sqrt(var)
    corr = cov[:, 3:] / np.stack([sd[:, 0] * sd[:, 1], sd[:, 0] * sd[:, 2],
                                  sd[:, 1] * sd[:, 2]], axis=1)
    return np.hstack([0.3 * np.log(var), m / np.linalg.norm(m, axis=1, keepdims=True), corr])


def _nearest_rows(x, ref):
    r2 = (ref * ref).sum(axis=1)
    return np.sqrt(np.maximum(np.concatenate([
        ((x[i:i + 512] ** 2).sum(axis=1)[:, None] + r2 - 2 * x[i:i + 512] @ ref.T).min(axis=1)
        for i in range(0, len(x), 512)]), 0.0))


def _acc_axes(train, test):
    """The two accelerometer statistics on clean and x/z-swapped held-out trials."""
    from numpy.lib.stride_tricks import sliding_window_view

    feats = [_acc_features(np.asarray(t.acc, float)) for t in train]
    grp = np.concatenate([np.full(len(f), t.trial) for f, t in zip(feats, train, strict=True)])
    feats = np.concatenate(feats)
    keep = np.arange(0, len(feats), max(1, len(feats) // 3000))
    ref, g = feats[keep], grp[keep]
    limit = float(np.percentile(np.concatenate(
        [_nearest_rows(ref[g == k], ref[g != k]) for k in np.unique(g)]), 99.9))
    logs = np.concatenate([_log(_windows(np.asarray(t.emg, float), W)) for t in train])
    accm = np.concatenate([_windows(np.asarray(t.acc, float), W) for t in train])
    sel = np.arange(0, len(logs), -(-len(logs) // 2000))
    shapes = _shape(logs[sel])
    dirs = accm[sel] / np.linalg.norm(accm[sel], axis=1, keepdims=True)
    s2 = (shapes * shapes).sum(axis=1)

    def conditioned(emg, acc):
        x = _shape(_log(_windows(emg, W)))
        a = _windows(acc, W)
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        nn = np.argpartition((x * x).sum(axis=1)[:, None] + s2 - 2 * x @ shapes.T, _K,
                             axis=1)[:, :_K]
        ang = np.degrees(np.arccos(np.clip(np.einsum("wkj,wj->wk", dirs[nn], a).max(axis=1),
                                           -1, 1)))
        return np.median(sliding_window_view(ang, _L), axis=1)

    out, clean_max = {}, None
    for fault, f in (("clean", lambda a: a), ("xz_swapped", lambda a: a[:, [2, 1, 0]])):
        knn = np.concatenate([_nearest_rows(_acc_features(f(np.asarray(t.acc, float))), ref)
                              for t in test]) / limit
        cond = np.concatenate([conditioned(np.asarray(t.emg, float),
                                           f(np.asarray(t.acc, float))) for t in test])
        clean_max = float(cond.max()) if clean_max is None else clean_max
        out[fault] = {
            "joint_knn": {"percentiles": dict(zip(map(str, _PCTS), np.percentile(
                knn, _PCTS).round(3).tolist(), strict=True)),
                "share_above_1": float(np.mean(knn > 1.0))},
            "emg_conditioned": {"percentiles_deg": dict(zip(map(str, _PCTS), np.percentile(
                cond, _PCTS).round(2).tolist(), strict=True)),
                "share_above_clean_max": float(np.mean(cond > clean_max))}}
    return out


def _faults(n):
    perm = np.random.default_rng(SEED).permutation(n)
    return {"clean": lambda e: e, "reversed": lambda e: e[:, ::-1],
            "shifted": lambda e: np.roll(e, 1, axis=1), "permuted": lambda e: e[:, perm]}


def _table(fitted, tests):
    """``tests``: name -> list of (EMG frames, counted-frame mask) per trial. The window
    statistics are taken over the counted frames joined; the rule streams every frame."""
    out = {}
    for name, trials in tests.items():
        for fault, f in _faults(trials[0][0].shape[1]).items():
            got = [fitted.measure(f(e[used])) for e, used in trials]
            row = out.setdefault(name, {})[fault] = {
                k: {"n_windows": int(sum(len(g[k]) for g in got)),
                    "percentiles": dict(zip(map(str, _PCTS), np.percentile(
                        np.concatenate([g[k] for g in got]), _PCTS).round(3).tolist(),
                        strict=True)),
                    "share_above_1": float(np.mean(np.concatenate([g[k] for g in got]) > 1.0))}
                for k in got[0]}
            n = sum(fitted.placement(f(e), used) for e, used in trials)
            row["placement"] = {"active_frames": int(n[0]), "active_flagged": int(n[1]),
                                "active_share": float(n[1] / max(n[0], 1)),
                                "frames": int(n[2]), "flagged": int(n[3]),
                                "share": float(n[3] / max(n[2], 1))}
    return out


def main() -> None:
    t0 = time.perf_counter()
    data = generate(default_profile(), n_subjects=2, seed=SEED, trials=range(5)).select(
        subject="S1")
    twin = _Fitted([t.emg for t in data.trials if t.trial < 4])
    twin_tests = {"S1 trial 4": [(t.emg, np.ones(t.n_frames, dtype=bool))
                                 for t in data.trials if t.trial == 4]}
    table = {"twin": _table(twin, twin_tests)}
    gain = {"twin": _gain_table(twin, twin_tests)}
    acc_axes = _acc_axes([t for t in data.trials if t.trial < 4],
                         [t for t in data.trials if t.trial == 4])
    if _FLEX.is_dir():
        train = load_flexemg(_FLEX / "001-Session1Train", normalization="none")
        flex = _Fitted([t.emg[t.labels != "rest"] for t in train.trials])
        flex_tests = {n: [
            (np.asarray(t.emg, dtype=np.float64), np.asarray(t.used, dtype=bool))
            for t in load_flexemg(_FLEX / n, normalization="none").trials]
            for n in _FLEX_TEST}
        table["flexemg"] = _table(flex, flex_tests)
        gain["flexemg"] = _gain_table(flex, flex_tests)
    for ds, rows in table.items():
        for name, faults in rows.items():
            for fault, stats in faults.items():
                cells = "  ".join(f"{k} p5 {v['percentiles']['5.0']:5.2f} p50 "
                                  f"{v['percentiles']['50.0']:5.2f} max "
                                  f"{v['percentiles']['100.0']:5.2f}" for k, v in stats.items()
                                  if k != "placement")
                p = stats["placement"]
                print(f"{ds:8s} {name:17s} {fault:9s} {cells}  emg_placement "
                      f"{p['active_share']:.3f} of active, {p['share']:.3f} of all")
    for ds, rows in gain.items():
        for name, ks in rows.items():
            for k, v in ks.items():
                print(f"{ds:8s} {name:17s} gain {k:4s} over limit p5 "
                      f"{v['over_limit_percentiles']['5.0']:6.2f} max "
                      f"{v['over_limit_percentiles']['100.0']:6.2f}  emg_gain "
                      f"{v['active_share']:.3f} of active")
    for fault, v in acc_axes.items():
        print(f"twin acc {fault:10s} joint_knn above 1 {v['joint_knn']['share_above_1']:.3f}  "
              f"emg_conditioned above clean max "
              f"{v['emg_conditioned']['share_above_clean_max']:.3f}")
    path = _HERE / "results" / "pattern_checks.json"
    out = {"command": "python benchmarks/pattern_checks.py " + " ".join(sys.argv[1:]),
           "commit": commit(), "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1), "seed": SEED,
           "window_frames": W, "percentiles": list(_PCTS), "table": table,
           "gain": gain, "acc_axes": acc_axes}
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"results: {path}; wall {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
