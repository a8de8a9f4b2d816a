"""Timing shared by the benchmarks."""
from __future__ import annotations

import time


def per_call_us(fn, n=20000, repeat=5):
    """Best of `repeat` runs of n calls, us per call: the least disturbed run, as timeit
    does; on this shared 2-core machine other processes only ever add time."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6
