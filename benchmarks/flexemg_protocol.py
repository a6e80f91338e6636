"""The published flexemg protocol with our HDCClassifier, with optional recalibration.

Within-session: train on the 10 trials of ``--train`` (e.g. 001-Session1Train), test on the 10
trials of ``--test`` (001-Session1Test); 5 classes (rest + 4 gestures), n-grams of N frames
(100 ms each). Each training n-gram window (N consecutive used frames of one label, every start)
is one example; each test n-gram window is classified on its own and the accuracy is the
fraction of test windows classified correctly (the published evaluation classifies each test
n-gram). Across sessions: ``--test`` from another session.

Recalibration: with ``--adapt DIR --adapt-trials K`` the fitted model is updated in place with
the windows of the first K trials (by trial number) of DIR (``HDCClassifier.adapt``: channel
range, electrode shift over ``arraymap.mat`` when it sits next to the session folders, and the
prototypes bundled with weight ``--weight``) before testing. Every session is normalised with
the training session's channel range (as the published code does for test data).

``--emg-lda`` classifies the same test windows (``--ngram`` frames) with
:class:`~shared_control.recognition.EMGSubtaskClassifier` instead (the mean log-MAV of the
window's frames, a shrunk linear discriminant): the streaming controller's EMG sub-task
evidence, checked on real EMG (gestures here, not sub-tasks).

The last printed line is ``accuracy=0.XXXX``.

Usage::

    python benchmarks/flexemg_protocol.py --train ../shared/data/flexemg/001-Session1Train \\
        --test ../shared/data/flexemg/001-Session1Test [--dim 10000 --ngram 5 --seed 0]
    python benchmarks/flexemg_protocol.py --train .../001-Session1Train \\
        --test .../001-Session3Test --adapt .../001-Session3Train --adapt-trials 1
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from shared_control.data import flexemg_windows, load_flexemg, load_flexemg_arraymap
from shared_control.recognition import ENCODERS, EMGSubtaskClassifier, HDCClassifier


def _first_trials(folder: str, k: int) -> list[int]:
    numbers = sorted(int(p.stem.split("-")[1]) for p in Path(folder).glob("*-0*.mat"))
    if len(numbers) < k:
        raise SystemExit(f"{folder}: {len(numbers)} trials, --adapt-trials asks for {k}")
    return numbers[:k]


def main(argv=None) -> float:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", required=True)
    ap.add_argument("--test", required=True)
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--ngram", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--encoder", choices=ENCODERS, default="weighted")
    ap.add_argument("--levels", type=int, default=None, help="n_levels (default: the encoder's)")
    ap.add_argument("--anchor", type=float, default=0.04)
    ap.add_argument("--clip-quantile", type=float, default=0.0)
    ap.add_argument("--adapt", default=None, help="session folder to recalibrate on")
    ap.add_argument("--adapt-trials", type=int, default=1)
    ap.add_argument("--weight", type=float, default=0.5,
                    help="weight of the new session in the prototypes (adapt)")
    ap.add_argument("--no-shift", action="store_true", help="no electrode-shift search")
    ap.add_argument("--emg-lda", action="store_true",
                    help="EMGSubtaskClassifier(frames=--ngram) instead of the HDC classifier")
    ap.add_argument("--no-renormalize", action="store_true", help="keep the channel range")
    ap.add_argument("--channel-step", type=int, default=1,
                    help="read every K-th electrode from the first (a device reading fewer)")
    args = ap.parse_args(argv)
    if args.channel_step < 1:
        raise SystemExit(f"--channel-step must be >= 1, got {args.channel_step}")
    t0 = time.perf_counter()
    train = load_flexemg(args.train)
    norm = (train.channel_min, train.channel_max)
    test = load_flexemg(args.test, normalization=norm)
    adapt = None
    if args.adapt:
        adapt = load_flexemg(args.adapt, normalization=norm,
                             trials=_first_trials(args.adapt, args.adapt_trials))
    t_load = time.perf_counter() - t0
    Xtr, ytr = flexemg_windows(train, args.ngram)
    Xte, yte = flexemg_windows(test, args.ngram)
    if args.channel_step > 1:  # windows are (n_cases, n_channels, n_timepoints)
        Xtr = np.ascontiguousarray(Xtr[:, ::args.channel_step])
        Xte = np.ascontiguousarray(Xte[:, ::args.channel_step])
    if args.emg_lda:
        lda = EMGSubtaskClassifier(frames=args.ngram).fit(Xtr, ytr)
        acc = float(np.mean(lda.predict(Xte) == yte))
        print(f"train={args.train} ({len(ytr)} windows)  test={args.test} ({len(yte)} windows)")
        print(f"EMGSubtaskClassifier(frames={args.ngram})")
        print(f"accuracy={acc:.4f}")
        return acc
    t0 = time.perf_counter()
    clf = HDCClassifier(dim=args.dim, ngram=args.ngram, n_levels=args.levels,
                        encoder=args.encoder, anchor=args.anchor,
                        clip_quantile=args.clip_quantile, random_state=args.seed)
    clf.fit(Xtr, ytr)
    t_fit = time.perf_counter() - t0
    print(f"train={args.train} ({len(ytr)} windows)  test={args.test} ({len(yte)} windows)")
    print(f"dim={args.dim} ngram={args.ngram} encoder={args.encoder} levels={clf.n_levels_} "
          f"anchor={args.anchor} seed={args.seed}")
    if adapt is not None:
        before = float(np.mean(clf.predict(Xte) == yte))
        Xa, ya = flexemg_windows(adapt, args.ngram)
        if args.channel_step > 1:
            Xa = np.ascontiguousarray(Xa[:, ::args.channel_step])
        grid_file = Path(args.adapt).parent / "arraymap.mat"
        grid = None if args.no_shift or not grid_file.is_file() else load_flexemg_arraymap(
            grid_file)
        t0 = time.perf_counter()
        clf.adapt(Xa, ya, weight=args.weight, renormalize=not args.no_renormalize, grid=grid)
        print(f"adapt={args.adapt} trials {[t.trial for t in adapt.trials]} ({len(ya)} "
              f"windows) weight={args.weight} shift={clf.shift_} "
              f"{time.perf_counter() - t0:.2f} s; accuracy before adapt {before:.4f}")
    t0 = time.perf_counter()
    pred = clf.predict(Xte)
    t_pred = time.perf_counter() - t0
    acc = float(np.mean(pred == yte))
    print(f"load {t_load:.2f} s, fit {t_fit:.2f} s, predict {t_pred:.2f} s")
    for c in clf.classes_:
        m = yte == c
        print(f"  {c:6s} {np.mean(pred[m] == c):.4f} ({m.sum()} windows)")
    print(f"accuracy={acc:.4f}")
    return acc


if __name__ == "__main__":
    main()
