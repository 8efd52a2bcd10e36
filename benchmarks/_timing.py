"""CPU time per call, beside `common.best_time`'s wall time: the machine these ran on was
shared and loaded, and process CPU time (all threads) is disturbed less by that for
single-threaded code."""

from __future__ import annotations

import time
from collections.abc import Callable


def cpu(fn: Callable[[], object], number: int = 10) -> float:
    """Process CPU seconds per call over `number` calls (after a warm-up)."""
    fn()
    t0 = time.process_time()
    for _ in range(number):
        fn()
    return (time.process_time() - t0) / number
