"""The published flexemg protocol with our HDCClassifier.

Within-session: train on the 10 trials of ``--train`` (e.g. 001-Session1Train), test on the 10
trials of ``--test`` (001-Session1Test); 5 classes (rest + 4 gestures), n-grams of N frames
(100 ms each). Each training n-gram window (N consecutive used frames of one label, every start)
is one example; each test n-gram window is classified on its own and the accuracy is the
fraction of test windows classified correctly (the published evaluation classifies each test
n-gram). The last printed line is ``accuracy=0.XXXX``.

Usage::

    python benchmarks/flexemg_protocol.py --train ../shared/data/flexemg/001-Session1Train \\
        --test ../shared/data/flexemg/001-Session1Test [--dim 10000 --ngram 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from shared_control.data._flexemg import flexemg_windows, load_flexemg
from shared_control.recognition import HDCClassifier


def main(argv=None) -> float:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", required=True)
    ap.add_argument("--test", required=True)
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--ngram", type=int, default=5)
    ap.add_argument("--levels", type=int, default=21)
    ap.add_argument("--clip-quantile", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    train = load_flexemg(args.train)
    test = load_flexemg(args.test, normalization=(train.channel_min, train.channel_max))
    t_load = time.perf_counter() - t0
    Xtr, ytr = flexemg_windows(train, args.ngram)
    Xte, yte = flexemg_windows(test, args.ngram)
    t0 = time.perf_counter()
    clf = HDCClassifier(dim=args.dim, ngram=args.ngram, n_levels=args.levels,
                        clip_quantile=args.clip_quantile, random_state=args.seed)
    clf.fit(Xtr, ytr)
    t_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    pred = clf.predict(Xte)
    t_pred = time.perf_counter() - t0
    acc = float(np.mean(pred == yte))
    print(f"train={args.train} ({len(ytr)} windows)  test={args.test} ({len(yte)} windows)")
    print(f"dim={args.dim} ngram={args.ngram} levels={args.levels} seed={args.seed}")
    print(f"load {t_load:.2f} s, fit {t_fit:.2f} s, predict {t_pred:.2f} s")
    for c in clf.classes_:
        m = yte == c
        print(f"  {c:6s} {np.mean(pred[m] == c):.4f} ({m.sum()} windows)")
    print(f"accuracy={acc:.4f}")
    return acc


if __name__ == "__main__":
    main()
