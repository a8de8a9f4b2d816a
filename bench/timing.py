"""Timing shared by the benchmarks."""
from __future__ import annotations

import time


def per_call_us(fn, n=20000, repeat=5):
    """
    Best of `repeat` runs of n calls, us per call.

    The least disturbed run, as timeit does; on this shared 2-core machine other processes
    only ever add time.
    """
    return interleaved_per_call_us({'fn': (fn, n)}, rounds=repeat)['fn']


def interleaved_per_call_us(calls, rounds=6):
    """
    Best per-call time (us) of each of calls {name: (fn, n)}, timed in turn in each round.

    A figure that is a ratio of two (ours against a reference) is taken this way: each
    round times both within moments of each other, so a busy spell on this shared
    machine slows both, or is left out of both bests.
    """
    best = {name: float('inf') for name in calls}
    for _ in range(rounds):
        for name, (fn, n) in calls.items():
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            best[name] = min(best[name], (time.perf_counter() - t0) / n)
    return {name: t * 1e6 for name, t in best.items()}
