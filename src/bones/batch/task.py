"""What a worker runs: one task of a batch, a group of files done one after another, each
under the per-file time limit, each giving one report row (a bad file is a row with its
error, never a failed task)."""

from __future__ import annotations

import contextlib
import ctypes
import os
import resource
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from bones.batch.inputs import Input
from bones.batch.jobs import Job

#: Loop turns within which a pending asynchronous exception is handed over (a few suffice).
_PENDING_CHECKS = 1_000_000
#: After the time limit has passed this many times over, a file stuck in compiled code
#: (where the soft limit cannot reach it) ends its worker process; the scheduler then
#: retries the task elsewhere once.
HARD_LIMIT_FACTOR = 3.0


class TimeLimitError(TimeoutError):
    """A file took longer than the batch's per-file time limit."""


def run_group(job: Job, items: list[Input], out_dir: str | None,
              time_limit: float | None = None) -> list[dict[str, Any]]:
    """Run `job` on each of `items`; one row per file: file, rel, status ("ok" or "error"),
    error (the exception's class), message, seconds, worker (host:pid), worker_peak_mib
    (the worker process's peak resident memory so far), and the job's fields. time_limit:
    seconds per file (None: none)."""
    from bones._threads import set_threads

    set_threads(1)                         # one worker process is one core
    out = Path(out_dir) if out_dir is not None else None
    where = f"{os.uname().nodename}:{os.getpid()}"
    rows = []
    for item in items:
        row: dict[str, Any] = {"file": str(item.path), "rel": str(item.rel)}
        start = time.perf_counter()
        try:
            with limited_time(time_limit, str(item.path)):
                fields = job.run_file(item, out)
            row.update(status="ok", error="", message="", **fields)
        except Exception as e:
            row.update(status="error", error=type(e).__name__,
                       message=" ".join(str(e).splitlines()) or type(e).__name__)
        row.update(seconds=time.perf_counter() - start, worker=where,
                   worker_peak_mib=round(peak_memory_mib(), 1))
        rows.append(row)
    return rows


def peak_memory_mib() -> float:
    """This process's peak resident memory in MiB (Linux reports KiB, macOS bytes)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1 << 20) if sys.platform == "darwin" else peak / 1024


@contextlib.contextmanager
def limited_time(seconds: float | None, what: str) -> Iterator[None]:
    """Raise :class:`TimeLimitError` in this thread once `seconds` have passed (at its
    next Python instruction), and end the process after :data:`HARD_LIMIT_FACTOR` times as
    long where it has not come back from compiled code by then."""
    if seconds is None:
        yield
        return
    thread = threading.get_ident()
    lock = threading.Lock()
    state = {"done": False, "fired": False}

    def soft() -> None:
        with lock:
            if not state["done"]:
                state["fired"] = True
                _raise_in(thread, TimeLimitError)

    def hard() -> None:
        if not state["done"]:
            os.kill(os.getpid(), signal.SIGKILL)

    timers = [threading.Timer(seconds, soft), threading.Timer(seconds * HARD_LIMIT_FACTOR, hard)]
    for t in timers:
        t.daemon = True
        t.start()
    delivered = False
    try:
        yield
    except TimeLimitError:
        delivered = True
        raise TimeLimitError(f"{what}: took longer than the time limit of {seconds:g} s"
                                ) from None
    finally:
        with lock:
            state["done"] = True
            fired = state["fired"]
        for t in timers:
            t.cancel()
        if fired and not delivered:
            _take_pending()
    if fired:
        raise TimeLimitError(f"{what}: took longer than the time limit of {seconds:g} s")


def _raise_in(thread: int, exc: type[BaseException]) -> None:
    """Raise `exc` asynchronously in the thread `thread`, at its next Python instruction."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread), ctypes.py_object(exc))


def _take_pending() -> None:
    """Take delivery of a TimeLimitError the timer raised in this thread after the work
    had finished: CPython hands it over at the loop's first eval-breaker check. (Cancelling
    it instead, with PyThreadState_SetAsyncExc(thread, NULL), leaves CPython 3.11's eval
    breaker set, and every later instruction of the thread slows to a crawl.)"""
    try:
        for _ in range(_PENDING_CHECKS):
            pass
    except TimeLimitError:
        pass
