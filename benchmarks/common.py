"""Helpers shared by the benchmark scripts: timing, the load beside a run, and where the shared
test data lives.

Every script reports each figure as the median and range of three runs (:func:`three_runs`),
prints the machine's load (:func:`load_line`) and can run beside busy processes
(:func:`busy`, usually from a ``--busy N`` option: :func:`busy_from_argv`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import statistics
import sys
import time
from collections.abc import Callable, Iterator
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


def three_runs(call: Callable[[], object], repeat: int = 7, warmup: int = 1
               ) -> tuple[float, float, float]:
    """(median, lowest, highest) over three runs of :func:`best_time`, in seconds."""
    runs = [best_time(call, repeat, warmup) for _ in range(3)]
    return statistics.median(runs), min(runs), max(runs)


def spread(runs: tuple[float, float, float], scale: float = 1.0, unit: str = "") -> str:
    """"median (low–high) unit" for a :func:`three_runs` result times `scale`."""
    med, lo, hi = (v * scale for v in runs)
    return f"{med:.4g} ({lo:.4g}–{hi:.4g}){' ' + unit if unit else ''}"


def load_line() -> str:
    """The machine's load averages (1, 5, 15 minutes) and core count, as `uptime` shows them."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} on {os.cpu_count()} cores"


def _spin(stop: multiprocessing.synchronize.Event) -> None:
    x = 0
    while not stop.is_set():
        for _ in range(100_000):
            x += 1


@contextlib.contextmanager
def busy(n: int) -> Iterator[None]:
    """Run `n` processes that each keep one core busy while the block runs."""
    stop = multiprocessing.Event()
    procs = [multiprocessing.Process(target=_spin, args=(stop,), daemon=True) for _ in range(n)]
    for p in procs:
        p.start()
    time.sleep(0.2 if n else 0.0)
    try:
        yield
    finally:
        stop.set()
        for p in procs:
            p.join(5)


def busy_from_argv(default: int = 0) -> int:
    """The N of a ``--busy N`` command-line option (busy processes beside the run)."""
    args = sys.argv[1:]
    if "--busy" in args:
        return int(args[args.index("--busy") + 1])
    return default


def header(title: str) -> None:
    """Print the benchmark's title, the command that ran it and the load before it starts."""
    print(title)
    print("command:", " ".join([os.path.basename(sys.executable), *sys.argv]))
    print(load_line())
