"""Timing helper shared by the animation benchmarks.

The machine these ran on was shared and loaded, so each figure is the best of several runs;
`cpu` also gives the process CPU time per call (all threads), which load disturbs less for
single-threaded code.
"""

from __future__ import annotations

import time
from collections.abc import Callable


def best(fn: Callable[[], object], repeat: int = 7, number: int = 1) -> float:
    """The best of `repeat` runs of `number` calls, in wall seconds per call (after a warm-up)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times)


def cpu(fn: Callable[[], object], number: int = 10) -> float:
    """Process CPU seconds per call over `number` calls (after a warm-up)."""
    fn()
    t0 = time.process_time()
    for _ in range(number):
        fn()
    return (time.process_time() - t0) / number
