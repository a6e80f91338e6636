"""Timing helpers shared by the benchmark scripts."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def time_us(fn: Callable[[], object], *, repeat: int = 7, min_time_s: float = 0.05) -> float:
    """Median over ``repeat`` runs of the per-call time of ``fn`` in microseconds.

    Each run calls ``fn`` enough times to last at least ``min_time_s``, after one warm-up call
    (which also triggers any numba compilation).
    """
    fn()
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t0
        if dt >= min_time_s:
            break
        n *= 2
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        runs.append((time.perf_counter() - t0) / n)
    return float(np.median(runs) * 1e6)
