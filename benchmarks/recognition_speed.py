"""Speed of the recognition layer: streaming HDC encode, sub-task predict, one CV fold's fit.

Prints:

- per-frame streaming encode latency of both spatial encoders (``weighted``, ``level``;
  D=10,000, 59 channels): :meth:`StreamingEncoder.push` (quantise + spatial + n-gram + window
  counts) and the window read-out, and the batch path's throughput; side by side with
  torchhd's level-style spatial encoder (``bind`` of channel and level vectors, ``multiset``)
  when ``import torchhd`` works;
- :class:`SubtaskClassifier` single-window ``predict_proba`` latency (MiniRocket, 10,000
  kernels, default features; target <= 5 ms);
- fit time of one leave-one-trial-out fold on the synthetic twin (ADLRecognizer on one
  subject's 24 training trials; SubtaskClassifier on one (subject, ADL), ``features="auto"``
  and fixed).

Usage::

    python benchmarks/recognition_speed.py [--dim 10000] [--repeats 2000]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.recognition import (
    ENCODERS,
    ADLRecognizer,
    HDCClassifier,
    SubtaskClassifier,
    subtask_windows,
)


def _stats(ts) -> str:
    a = np.asarray(ts) * 1e6
    return f"median {np.median(a):8.2f} us   p99 {np.percentile(a, 99):8.2f} us"


def _torchhd(frames: np.ndarray, dim: int, n_levels: int, repeats: int) -> None:
    try:
        import torch
        import torchhd
    except Exception as exc:  # optional extra
        print(f"torchhd: not available ({type(exc).__name__}: {exc}); skipped")
        return
    torch.set_num_threads(1)
    c = frames.shape[1]
    for vsa in ("BSC", "MAP"):
        ids = torchhd.random(c, dim, vsa=vsa)
        levels = torchhd.level(n_levels, dim, vsa=vsa)
        x = torch.as_tensor(frames)
        lv = torch.clamp((x * (n_levels - 1)).round().long(), 0, n_levels - 1)
        ts = []
        with torch.no_grad():
            for i in range(repeats):
                t0 = time.perf_counter()
                hv = torchhd.multiset(torchhd.bind(ids, levels[lv[i % len(lv)]]))
                if vsa == "MAP":
                    hv = torchhd.hard_quantize(hv)
                ts.append(time.perf_counter() - t0)
        print(f"torchhd {torchhd.__version__} {vsa:3s} spatial encode (bind + multiset):"
              f"   {_stats(ts)}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=2000)
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")

    t0 = time.perf_counter()
    ds = generate(default_profile(), n_subjects=1, n_trials=5, seed=0)
    print(f"synthetic twin: 1 subject, {len(ds)} trials, generated in "
          f"{time.perf_counter() - t0:.1f} s")
    emg = np.concatenate([t.emg for t in ds])
    n_ch = emg.shape[1]

    # --- streaming HDC encode, both spatial encoders (public API only)
    frames = emg[: args.repeats]
    windows = np.ascontiguousarray(emg[: 100 * 20].reshape(20, 100, n_ch).transpose(0, 2, 1))
    for enc in ENCODERS:
        clf = HDCClassifier(dim=args.dim, ngram=5, encoder=enc, random_state=0)
        clf.fit(windows, np.arange(20) % 2)
        print(f"D={args.dim}, {n_ch} channels, encoder={enc}, {clf.n_levels_} levels")
        se = clf.streaming_encoder(100)
        for f in frames[:10]:
            se.push(f)  # warm-up (loads the cached kernels)
        se.reset()
        ts = []
        for f in frames:
            t1 = time.perf_counter()
            se.push(f)
            ts.append(time.perf_counter() - t1)
        print(f"  StreamingEncoder.push (spatial + n-gram + counts): {_stats(ts)}")
        ts = []
        for _ in range(200):
            t1 = time.perf_counter()
            se.predict_proba()
            ts.append(time.perf_counter() - t1)
        print(f"  StreamingEncoder.predict_proba (window majority):  {_stats(ts)}")
        clf.encode_sequence(emg[:300], 100, 40)
        t1 = time.perf_counter()
        _, starts = clf.encode_sequence(emg, 100, 40)
        dt = time.perf_counter() - t1
        print(f"  batch encode of a recording: {emg.shape[0]} frames -> {len(starts)} windows "
              f"in {dt:.2f} s ({1e6 * dt / emg.shape[0]:.1f} us per frame)")
    level = HDCClassifier(dim=args.dim, ngram=5, encoder="level", random_state=0)
    level.fit(windows, np.arange(20) % 2)
    norm = np.clip((frames - level.channel_low_) / np.where(
        level.channel_high_ > level.channel_low_, level.channel_high_ - level.channel_low_, 1.0),
        0.0, 1.0)
    _torchhd(norm, args.dim, 21, min(args.repeats, 500))

    # --- sub-task classifier
    xs, ys = zip(*(subtask_windows(t) for t in ds.select(adl="open_jar")), strict=True)
    X, y = np.concatenate(xs), np.concatenate(ys)
    st = SubtaskClassifier(random_state=0).fit(X, y)
    st.predict_proba(X[:1])
    ts = []
    for i in range(50):
        a = time.perf_counter()
        st.predict_proba(X[i % len(X) : i % len(X) + 1])
        ts.append(time.perf_counter() - a)
    print(f"SubtaskClassifier.predict_proba, one window (MiniRocket 10k, features "
          f"{'+'.join(st.features_)}): median {1e3 * np.median(ts):.2f} ms   "
          f"p99 {1e3 * np.percentile(ts, 99):.2f} ms  (target <= 5 ms)")

    # --- one fold's fit
    train = ds.exclude(trials=0)
    a = time.perf_counter()
    rec = ADLRecognizer(dim=args.dim, random_state=0).fit(train)
    fit_s = time.perf_counter() - a
    a = time.perf_counter()
    for t in ds.select(trials=0):
        rec.predict_trial(t)
    pred_s = time.perf_counter() - a
    n_frames = sum(t.n_frames for t in train)
    print(f"ADLRecognizer fit, one LOTO fold ({len(train)} trials, {n_frames} frames, with "
          f"indicator): {fit_s:.2f} s; predict the 6 held-out trials: {pred_s:.2f} s")
    xtr = [subtask_windows(t) for t in ds.select(adl="open_jar").exclude(trials=0)]
    Xtr, ytr = np.concatenate([x for x, _ in xtr]), np.concatenate([v for _, v in xtr])
    for feats in ("auto", ("raw", "mstd", "jerk")):
        ts = []
        for _ in range(3):
            a = time.perf_counter()
            SubtaskClassifier(features=feats, random_state=0).fit(Xtr, ytr)
            ts.append(time.perf_counter() - a)
        name = feats if isinstance(feats, str) else "+".join(feats)
        print(f"SubtaskClassifier fit, one (subject, ADL) LOTO fold ({len(ytr)} windows), "
              f"features={name}: median of 3 {np.median(ts):.2f} s")


if __name__ == "__main__":
    main()
