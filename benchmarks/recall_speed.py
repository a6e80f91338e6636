"""Recall latency, memory footprint and small-D accuracy of every ReactiveRecall variant.

Run: ``.venv/bin/python benchmarks/recall_speed.py [--dim 10000] [--small-dim 2048]
[--seeds 20]``. Prints, per variant on the paper's profile:

- latency of one ``recall(adl, subtask, force_state)`` call at ``--dim`` (microseconds per query,
  median over runs and over all 300 profile queries; target under 20 us), and of
  ``recall_batch`` over all 300 queries (per query);
- fit time at ``--dim`` (milliseconds);
- memory footprint: bits in the program vectors, and in PVs plus item memories;
- recall accuracy over all 300 queries at ``--small-dim``, mean ± std (min) over ``--seeds``.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import time_us
from shared_control.data import default_profile
from shared_control.recall import VARIANTS, ReactiveRecall


def _measure(variant: str, dim: int, profile, queries) -> dict[str, float]:
    t0 = time.perf_counter()
    rr = ReactiveRecall(variant, dim=dim, random_state=0).fit(profile)
    fit_ms = (time.perf_counter() - t0) * 1e3
    # a spread of ADLs, sub-tasks and force states; median per-call time of each
    lat = [time_us(lambda q=q, rr=rr: rr.recall(*q), repeat=5, min_time_s=0.01)
           for q in queries[::7]]
    batch = time_us(lambda rr=rr: rr.recall_batch(queries), repeat=5) / len(queries)
    memories = (rr.adl_vectors_, rr.subtask_vectors_, rr.force_vectors_, rr.actuation_vectors_)
    return {"rr": rr, "fit_ms": fit_ms, "us": float(np.median(lat)), "batch_us": batch,
            "pv_bits": rr.n_bits_,
            "all_bits": rr.n_bits_ + sum(m.shape[0] for m in memories) * rr.dim_}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--small-dim", type=int, default=2048)
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args()

    profile = default_profile()
    queries = [(a, s, f) for a, s, f, _ in profile.items()]
    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}; profile {profile.name!r}: {len(queries)} queries, "
          f"{len(profile.actuations)} actuations; bits = PV bits (+ item memories: "
          f"ADLs, sub-tasks, force states, actuations)")
    for dim, with_acc in ((args.dim, False), (args.small_dim, True)):
        print(f"\nD = {dim}" + (f"; accuracy over all queries, {args.seeds} seeds" if with_acc
                                 else ""))
        head = (f"{'variant':<10} {'items per PV':<22} {'us/query':>9} {'batch us/q':>10} "
                f"{'fit ms':>7} {'PV bits':>8} {'all bits':>9}" + ("  accuracy" if with_acc
                                                                   else ""))
        print(head)
        print("-" * (len(head) + (30 if with_acc else 0)))
        for variant in VARIANTS:
            m = _measure(variant, dim, profile, queries)
            items = "+".join(str(n) for n in m["rr"].n_items_)
            line = (f"{variant:<10} {items:<22} {m['us']:>9.2f} {m['batch_us']:>10.2f} "
                    f"{m['fit_ms']:>7.1f} {m['pv_bits']:>8} {m['all_bits']:>9}")
            if with_acc:
                acc = np.array([ReactiveRecall(variant, dim=dim, random_state=s)
                                .fit(profile).recall_accuracy() for s in range(args.seeds)])
                line += (f"  {100 * acc.mean():6.2f}% ± {100 * acc.std():.2f} "
                         f"(min {100 * acc.min():.2f}%)")
            print(line)
    print("\npaper: two_pv 98.4% at D=10000 (PV1 97.9%, PV2 100%)")


if __name__ == "__main__":
    main()
