"""Timing helper shared by the animation benchmarks: best wall time of several runs."""

from __future__ import annotations

import time
from collections.abc import Callable


def best(fn: Callable[[], object], repeat: int = 7, number: int = 1) -> float:
    """The best of `repeat` runs of `number` calls, in seconds per call (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times)
