"""Time the bit-packed HDC operations, and torchhd's BSC equivalents when installed.

Run: ``.venv/bin/python benchmarks/hdc_ops.py [--dim 10000]`` (install the ``bench`` extra for
the torchhd column: ``.venv/bin/pip install -e ".[bench]"``). Prints microseconds per operation
and the ratio torchhd / shared-control, single-threaded on both sides.
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import time_us
from shared_control import hdc

N_CHANNELS = 59
N_LEVELS = 21


def ours(dim: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    a, b = hdc.random(2, dim, rng)
    many = hdc.random(N_CHANNELS, dim, rng)
    protos6 = hdc.random(6, dim, rng)
    protos19 = hdc.random(19, dim, rng)
    channels = hdc.random(N_CHANNELS, dim, rng)
    levels = hdc.LevelMemory(N_LEVELS, dim, random_state=1)
    frame = rng.random(N_CHANNELS)

    def encode_frame():
        idx = levels.quantize(frame)
        return hdc.bundle(hdc.bind(channels, levels.vectors[idx]))

    return {
        "bind": time_us(lambda: hdc.bind(a, b)),
        f"majority of {N_CHANNELS}": time_us(lambda: hdc.bundle(many)),
        "similarity 1 vs 6": time_us(lambda: hdc.similarity(a, protos6, dim)),
        "similarity 1 vs 19": time_us(lambda: hdc.similarity(a, protos19, dim)),
        f"encode {N_CHANNELS}-ch frame": time_us(encode_frame),
    }


def theirs(dim: int) -> dict[str, float] | None:
    try:
        import torch
        import torchhd
    except ImportError:
        return None
    torch.set_num_threads(1)
    g = torch.Generator().manual_seed(0)
    a, b = torchhd.random(2, dim, "BSC", generator=g)
    many = torchhd.random(N_CHANNELS, dim, "BSC", generator=g)
    protos6 = torchhd.random(6, dim, "BSC", generator=g)
    protos19 = torchhd.random(19, dim, "BSC", generator=g)
    channels = torchhd.random(N_CHANNELS, dim, "BSC", generator=g)
    levels = torchhd.level(N_LEVELS, dim, "BSC", generator=g)
    frame = torch.rand(N_CHANNELS, generator=g)

    def encode_frame():
        idx = torch.round(frame * (N_LEVELS - 1)).long()
        return torchhd.multiset(torchhd.bind(channels, levels[idx]))

    with torch.inference_mode():
        return {
            "bind": time_us(lambda: torchhd.bind(a, b)),
            f"majority of {N_CHANNELS}": time_us(lambda: torchhd.multiset(many)),
            "similarity 1 vs 6": time_us(lambda: torchhd.hamming_similarity(a, protos6)),
            "similarity 1 vs 19": time_us(lambda: torchhd.hamming_similarity(a, protos19)),
            f"encode {N_CHANNELS}-ch frame": time_us(encode_frame),
        }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=10_000, help="hypervector dimension D (bits)")
    args = ap.parse_args(argv)
    print(f"D={args.dim}, python {platform.python_version()}, {platform.machine()}")
    mine = ours(args.dim)
    other = theirs(args.dim)
    if other is None:
        print("torchhd not installed (pip install -e '.[bench]'): shared-control column only")
    print(f"{'operation':<24}{'shared-control us':>18}{'torchhd us':>12}{'ratio':>8}")
    for k, v in mine.items():
        if other is None:
            print(f"{k:<24}{v:>18.2f}")
        else:
            print(f"{k:<24}{v:>18.2f}{other[k]:>12.2f}{other[k] / v:>7.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
