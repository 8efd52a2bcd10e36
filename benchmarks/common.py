"""Helpers shared by the benchmark scripts: timing and where the shared test data lives."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("BONES_DATA", REPO.parent / "shared" / "data"))


def best_time(call: Callable[[], object], repeat: int = 7, warmup: int = 1) -> float:
    """The fastest of `repeat` wall-clock runs of `call`, in seconds, after `warmup` runs."""
    for _ in range(warmup):
        call()
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best
