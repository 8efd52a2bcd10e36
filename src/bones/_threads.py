"""How many threads a Numba kernel runs on: serial for small work, parallel for large work,
never more threads than the cores that are free, and worker threads that sleep instead of
spinning while they wait.

- :func:`set_threads` (or the environment variable ``BONES_THREADS``) fixes the thread count
  for large work; ``set_threads(None)`` returns to the automatic choice: the cores this
  process may run on (``os.sched_getaffinity``) less those other processes are using now
  (the runnable count of ``/proc/loadavg``, else the one-minute load average).
- :func:`parallel_for` is the policy: the threads a kernel should use for `work_items`
  units of work (1 means "run the serial variant").
- :func:`kernel_pair` compiles one Python kernel twice, ``parallel=False`` and
  ``parallel=True`` (``prange`` is a plain ``range`` in the serial one), and
  :class:`KernelPair` calls the variant the policy picks.

Importing this module does not import Numba; :func:`configure_numba` (called by
:func:`kernel_pair`) sets the wait policy before the threading layer starts: GNU and Intel
OpenMP threads block at once (``OMP_WAIT_POLICY=PASSIVE``, ``KMP_BLOCKTIME=0``) unless the
user set those variables, so an idle worker never takes a core from another process.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

#: Environment variable with a fixed thread count for large work (as :func:`set_threads`).
ENV = "BONES_THREADS"
#: Work items below which a call runs serially unless the caller gives its own threshold.
DEFAULT_MIN_WORK = 1 << 14
#: Seconds for which a reading of the free cores is reused.
LOAD_REFRESH = 0.05

_fixed: int | None = None
_load_cache: list[float] = [-1.0, 1.0]   # [time read, free cores]


def _from_env() -> int | None:
    raw = os.environ.get(ENV, "").strip()
    if not raw:
        return None
    try:
        n = int(raw)
    except ValueError:
        raise ValueError(f"{ENV} must be a whole number of threads, got {raw!r}") from None
    if n < 1:
        raise ValueError(f"{ENV} must be at least 1, got {n}")
    return n


def set_threads(n: int | None) -> None:
    """Run large kernels on `n` threads (at least 1), whatever the load; None returns to the
    automatic choice (the free cores, or ``BONES_THREADS`` where it is set)."""
    global _fixed
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
        raise ValueError(f"threads must be a whole number of at least 1 or None, got {n!r}")
    _fixed = n


def usable_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _others_running() -> float:
    """Runnable threads of other processes now: /proc/loadavg's running count less the one
    reading it, else the one-minute load average."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            running = int(f.read().split()[3].split("/")[0])
        return max(running - 1, 0)
    except (OSError, IndexError, ValueError):
        try:
            return os.getloadavg()[0]
        except OSError:
            return 0.0


def free_cores() -> int:
    """Usable cores less those other processes keep busy now (at least 1), re-read at most
    every LOAD_REFRESH seconds."""
    now = time.monotonic()
    if now - _load_cache[0] > LOAD_REFRESH:
        _load_cache[0] = now
        _load_cache[1] = max(1, usable_cores() - round(_others_running()))
    return int(_load_cache[1])


def get_threads() -> int:
    """The threads large work runs on now: the fixed count, else the free cores."""
    fixed = _fixed if _fixed is not None else _from_env()
    return fixed if fixed is not None else free_cores()


def parallel_for(work_items: int, min_per_thread: int = DEFAULT_MIN_WORK) -> int:
    """Threads for a call doing `work_items` units of work: 1 (serial) below two threads'
    worth of `min_per_thread`, else at most :func:`get_threads` and one per
    `min_per_thread` items."""
    if work_items < 2 * min_per_thread:
        return 1
    return max(1, min(get_threads(), work_items // min_per_thread))


def configure_numba() -> None:
    """Make idle OpenMP workers block rather than spin (unless the user chose otherwise).
    Takes effect when Numba starts its threading layer, at the first parallel call."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    os.environ.setdefault("KMP_BLOCKTIME", "0")


class KernelPair:
    """One kernel compiled serial and parallel; calling it runs the variant
    :func:`parallel_for` picks for the work given. `chunk` is the number of ``prange``
    iterations a thread takes at a time (see :func:`run_parallel`)."""

    __slots__ = ("chunk", "min_per_thread", "parallel", "serial")

    def __init__(self, serial: Callable[..., Any], parallel: Callable[..., Any],
                 min_per_thread: int, chunk: int) -> None:
        self.serial = serial
        self.parallel = parallel
        self.min_per_thread = min_per_thread
        self.chunk = chunk

    def __call__(self, work_items: int, *args: Any) -> Any:
        n = parallel_for(work_items, self.min_per_thread)
        if n == 1:
            return self.serial(*args)
        return run_parallel(self.parallel, n, *args, chunk=self.chunk)


def run_parallel(kernel: Callable[..., Any], threads: int, *args: Any, chunk: int = 1) -> Any:
    """Call a parallel kernel on `threads` threads (capped at Numba's pool), handing out its
    ``prange`` iterations `chunk` at a time to whichever thread is free (dynamic scheduling:
    a thread that shares its core with another process takes fewer chunks instead of holding
    the others up, as equal static shares would), then restore the calling thread's
    settings."""
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    chunk_before = numba.set_parallel_chunksize(chunk)
    try:
        return kernel(*args)
    finally:
        numba.set_parallel_chunksize(chunk_before)
        numba.set_num_threads(before)


def _renamed(py_func: Callable[..., Any], suffix: str) -> Callable[..., Any]:
    """A copy of a function under another qualified name, so that Numba caches the two
    compilations in separate files."""
    import types

    copy = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__,
                              py_func.__defaults__, py_func.__closure__)
    copy.__qualname__ = f"{py_func.__qualname__}_{suffix}"
    copy.__doc__ = py_func.__doc__
    copy.__module__ = py_func.__module__
    return copy


def kernel_pair(min_per_thread: int = DEFAULT_MIN_WORK, chunk: int = 1, **options: Any
                ) -> Callable[[Callable[..., Any]], KernelPair]:
    """Decorator: compile a kernel with ``njit(cache=True, parallel=False, **options)`` and
    ``njit(cache=True, parallel=True, **options)`` from one source. Each variant compiles
    (or loads its cache) on its first call; `min_per_thread` and `chunk` go to
    :class:`KernelPair`."""
    configure_numba()
    from numba import njit

    def wrap(py_func: Callable[..., Any]) -> KernelPair:
        serial = njit(cache=True, **options)(_renamed(py_func, "serial"))
        parallel = njit(cache=True, parallel=True, **options)(_renamed(py_func, "parallel"))
        return KernelPair(serial, parallel, min_per_thread, chunk)

    return wrap
