"""Time IntentModel.fit and prediction on a large corpus of plain sequences.

Prints the fit time for 2,000 sequences of about 10 segments (target: under 2 s), with and
without the duration-aware hazard, and the per-step cost of prediction.

Usage: ``python benchmarks/intent_fit.py [--n-sequences 2000] [--repeats 5]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from shared_control.intent import IntentModel


def make_corpus(n_sequences: int, seed: int = 0):
    """Random trials of 6 ADLs: a habitual chain with one loop each, about 10 segments long."""
    rng = np.random.default_rng(seed)
    seqs, inds = [], []
    for n in range(n_sequences):
        a = n % 6
        head = [f"s{j}" for j in range(3)]
        loop = [f"s{j}" for j in range(3, 3 + 1 + a % 2)]
        tail = [f"s{j}" for j in range(5, 8)]
        seq, ind = list(head), [0] * len(head)
        reps = int(rng.integers(1, 4))
        for r in range(reps):
            seq += loop
            ind += [int(r == reps - 1)] * len(loop)
        seq += tail
        ind += [0] * len(tail)
        # Occasional deviations from the habit so that every row has some spread.
        for t in range(len(seq)):
            if rng.random() < 0.05:
                seq[t] = f"s{int(rng.integers(0, 8))}"
        seqs.append((f"adl{a}", seq))
        inds.append(ind)
    return seqs, inds


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-sequences", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    seqs, inds = make_corpus(args.n_sequences)
    n_segments = sum(len(s) for _, s in seqs)
    print(
        f"corpus: {len(seqs)} sequences, {n_segments} segments "
        f"({n_segments / len(seqs):.1f} per sequence), 6 ADLs"
    )
    for label, kwargs, use_inds in [
        ("markov chain (no indicators)", {"use_indicator": False}, False),
        ("indicator DBN", {}, True),
        ("indicator DBN + duration hazard", {"duration_aware": True}, True),
    ]:
        t = best_of(
            lambda kw=kwargs, ui=use_inds: IntentModel(**kw).fit(seqs, inds if ui else None),
            args.repeats,
        )
        print(f"fit  {label:34s} {t * 1e3:8.1f} ms  (target < 2000 ms)")
    model = IntentModel().fit(seqs, inds)
    adl, seq = seqs[0]
    n_calls = 20000
    t0 = time.perf_counter()
    for n in range(n_calls):
        model.predict_proba_next(adl, seq[n % (len(seq) - 1)], n % 2)
    single = (time.perf_counter() - t0) / n_calls
    print(f"predict_proba_next, one step       {single * 1e6:8.1f} us")
    prevs = [s for _, q in seqs if _ == adl for s in q][:10000]
    t = best_of(lambda: model.predict_proba_next_batch(adl, prevs, [0] * len(prevs)), args.repeats)
    print(f"predict_proba_next_batch           {t / len(prevs) * 1e6:8.2f} us per step")
    duration = IntentModel(duration_aware=True).fit(seqs, inds)
    t0 = time.perf_counter()
    steps = 0
    for (a, q), i in zip(seqs[:500], inds[:500], strict=True):
        duration.predict_proba_sequence(a, q, i)
        steps += len(q) - 1
    print(
        f"duration-aware predict_proba_sequence {(time.perf_counter() - t0) / steps * 1e6:5.1f}"
        " us per step"
    )
    t = best_of(lambda: model.network(adl), 1)
    print(f"network(adl) incl. first pgmpy import {t * 1e3:8.1f} ms")
    t = best_of(lambda: model.network(adl), args.repeats)
    print(f"network(adl) build                  {t * 1e3:8.1f} ms")


if __name__ == "__main__":
    main()
