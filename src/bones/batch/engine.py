"""The engine under a batch: a Dask ``LocalCluster`` (worker processes of one thread each,
``BONES_THREADS=1``) or an existing cluster by address; files grouped into tasks; results
streamed back as they finish; a task whose worker died twice split into single files, and a
single file whose worker died run again alone (a worker holds more than the task it runs, so
one file that kills its worker can take a neighbour's task down with it), so only the file
that kills its worker is lost. No call waits for ever: a finished task's rows that cannot be
fetched (its worker died after it finished) run once more, then are error rows, and a cluster
left without workers stops the batch with an error."""

from __future__ import annotations

import contextlib
import logging
import os
import time
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bones.batch.inputs import Input
from bones.batch.jobs import Job

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

#: Small files go to a task together, up to this many ...
GROUP_FILES = 16
#: ... or this many bytes of input, so a task is long enough that Dask's per-task cost stays
#: small beside it.
GROUP_BYTES = 1 << 20
#: Seconds to wait for a scheduler given by address.
CONNECT_TIMEOUT = 10.0
#: How often a task may lose its worker before it fails: once, so a task whose worker died
#: runs once more elsewhere.
ALLOWED_FAILURES = 1
#: Environment of every local worker: one thread per process for Numba and BLAS.
WORKER_ENV = {"BONES_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}
#: Dask settings of a local cluster: a task that lost its worker runs once more; workers
#: without the statistical profiler (it samples the task's stack every 10 ms, holding the
#: GIL, which a batch of small files does not need).
LOCAL_CONFIG = {"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                "distributed.worker.profile.enabled": False}

#: Seconds a batch waits with tasks left and no worker in the cluster before it stops with
#: an error (a nanny that could not restart its worker, workers killed from outside); an
#: adaptive cluster that scales up from none has this long to start one. The time counts
#: from the last sign of a worker: one seen in the cluster, one joining it (a worker that
#: joins and dies between two looks counts), or a task finishing.
NO_WORKER_LIMIT = 120.0
#: The limit instead while a local cluster's nannies are alive, each restarting the worker it
#: lost: a restart takes minutes on a machine loaded far past its cores.
RESTART_LIMIT = 600.0
#: Seconds between looks at the cluster while no task finishes.
WATCH_INTERVAL = 1.0
#: Seconds the rows of a finished task may take to arrive before they count as lost (their
#: worker died after the task finished, and Dask would wait for ever for a recompute).
RESULT_LIMIT = 60.0

#: The message of a file whose worker died on each try.
WORKER_DIED = ("{}: the worker process died twice on this file (a crash, the worker's memory "
               "limit or a file stuck past its time limit)")
#: The message of a file whose task finished twice but whose rows could not be fetched.
RESULT_LOST = ("{}: the task finished but its result was lost twice (the worker holding it "
               "died or did not answer within {:g} s)")


class LostResultError(Exception):
    """The rows of a finished task could not be fetched from the cluster."""


def default_workers() -> int:
    """One local worker per core this process may use."""
    from bones._threads import usable_cores

    return usable_cores()


def local_cluster(workers: int | None = None, *, memory_limit: str | int | None = None,
                  dashboard: bool = False) -> LocalCluster:
    """A LocalCluster of `workers` processes (default: one per core) of one thread each.

    memory_limit: per worker (bytes, or "2GiB"); a worker that passes it is restarted by its
    nanny and its task retried elsewhere once. dashboard: serve Dask's dashboard (its link
    is ``cluster.dashboard_link``); the scheduler's HTTP server takes a free port either way.
    """
    import dask
    from distributed import LocalCluster

    n = default_workers() if workers is None else workers
    if n < 1:
        raise ValueError(f"--workers must be at least 1, got {n}")
    # A local cluster closes the nanny of a worker that has not come back within Dask's
    # lost-worker timeout (15 s), read when the worker leaves, long after the cluster starts:
    # on a loaded machine a restart takes longer, and the cluster would be left without
    # workers. Nannies get RESTART_LIMIT seconds instead, for the rest of the process.
    dask.config.set({"distributed.deploy.lost-worker-timeout": f"{RESTART_LIMIT:g}s"})
    with dask.config.set(LOCAL_CONFIG):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                            memory_limit=memory_limit if memory_limit is not None else "auto",
                            dashboard_address=":0", scheduler_kwargs={"dashboard": dashboard},
                            env=dict(WORKER_ENV), silence_logs=logging.ERROR)


def connect(address: str, timeout: float = CONNECT_TIMEOUT) -> Client:
    """A client of the scheduler at `address` (``tcp://HOST:PORT``); ValueError in one line
    where it cannot be reached within `timeout` seconds."""
    from distributed import Client

    try:
        return Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError) as e:
        reason = " ".join(str(e).splitlines()) or type(e).__name__
        raise ValueError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s: "
                         f"{reason}") from None


@contextlib.contextmanager
def open_client(client: Client | None = None, *, scheduler: str | None = None,
                workers: int | None = None, memory_limit: str | int | None = None,
                dashboard: bool = False, timeout: float = CONNECT_TIMEOUT
                ) -> Iterator[Client]:
    """The client to run on: `client` as given, one of `scheduler`, or a fresh
    :func:`local_cluster` (closed at the end)."""
    if client is not None:
        yield client
        return
    if scheduler is not None:
        if memory_limit is not None or workers is not None:
            raise ValueError("--workers and --memory-limit are set on a cluster's own "
                             "workers; they go with a local cluster, not --scheduler")
        c = connect(scheduler, timeout)
        try:
            yield c
        finally:
            c.close()
        return
    from distributed import Client

    cluster = local_cluster(workers, memory_limit=memory_limit, dashboard=dashboard)
    try:
        with Client(cluster) as c:
            yield c
    finally:
        cluster.close()


def group_inputs(items: Sequence[Input], max_files: int = GROUP_FILES,
                 max_bytes: int = GROUP_BYTES) -> list[list[Input]]:
    """`items` in order, cut into tasks of at most `max_files` files and, past the first
    file, `max_bytes` bytes of input."""
    groups: list[list[Input]] = []
    size = 0
    for item in items:
        try:
            n = os.stat(item.path).st_size
        except OSError:
            n = 0
        if not groups or len(groups[-1]) >= max_files or size + n > max_bytes:
            groups.append([])
            size = 0
        groups[-1].append(item)
        size += n
    return groups


class Tasks:
    """The tasks of one batch on a client: submitted at once, yielding each file's row as
    its task finishes (:meth:`rows`); :meth:`cancel` drops what has not run."""

    def __init__(self, client: Client, job: Job, groups: list[list[Input]],
                 out_dir: Path | None, time_limit: float | None,
                 no_worker_limit: float = NO_WORKER_LIMIT) -> None:
        from distributed import as_completed

        self.client, self.job = client, job
        self.no_worker_limit = no_worker_limit
        self.args = (None if out_dir is None else str(out_dir), time_limit)
        self.submitted = 0
        self.pending: dict[Any, list[Input]] = {}
        self.suspects: list[Input] = []     # single files whose worker died beside others
        self.alone = False                  # True once suspects run one at a time
        self.lost: set[tuple[str, ...]] = set()     # groups whose result was lost once
        self.worker_seen = time.monotonic()         # the last sign of a worker
        self.watching = False                       # True while subscribed to events
        self.done = as_completed()
        for group in groups:
            self._submit(group)

    def _submit(self, group: list[Input]) -> None:
        from bones.batch.task import run_group

        future = self.client.submit(run_group, self.job, group, *self.args, pure=False,
                                    key=f"bones-{self.job.name}-{uuid.uuid4().hex}")
        self.pending[future] = group
        self.done.add(future)
        self.submitted += 1

    def rows(self) -> Iterator[dict[str, Any]]:
        self.client.subscribe_topic("all", self._on_event)
        self.watching = True
        try:
            yield from self._rows()
            self.alone = True
            while self.suspects:
                self._submit([self.suspects.pop(0)])
                yield from self._rows()
        finally:
            self._stop_watching()

    def _stop_watching(self) -> None:
        """Stop taking the scheduler's events (the batch ended or was cancelled)."""
        if self.watching:
            self.watching = False
            self.client.unsubscribe_topic("all")

    def _on_event(self, event: tuple[float, Any]) -> None:
        """A scheduler event (called on the client's event loop): a worker joining the
        cluster is a sign of a worker, even where it dies before the next look."""
        _, message = event
        if isinstance(message, dict) and message.get("action") == "add-worker":
            self.worker_seen = time.monotonic()

    def _rows(self) -> Iterator[dict[str, Any]]:
        """The rows of the tasks in flight as they finish; a single file whose worker died
        while other tasks were in flight becomes a suspect to run alone later."""
        from distributed import KilledWorker

        for future in self._finished():
            group = self.pending.pop(future)
            try:
                rows = self._result(future)
            except LostResultError:
                future.cancel()
                paths = tuple(str(item.path) for item in group)
                if paths not in self.lost:
                    self.lost.add(paths)
                    self._submit(group)
                    continue
                rows = [failed_row(item, "LostResult", RESULT_LOST.format(item.path,
                                                                          RESULT_LIMIT))
                        for item in group]
            except KilledWorker:
                if len(group) > 1:         # find the file that kills its worker
                    for item in group:
                        self._submit([item])
                    continue
                if not self.alone:
                    self.suspects.append(group[0])
                    continue
                rows = [failed_row(group[0], "KilledWorker", WORKER_DIED.format(group[0].path))]
            except Exception as e:          # the task itself failed (not one file)
                message = " ".join(str(e).splitlines())
                rows = [failed_row(item, type(e).__name__, message) for item in group]
            finally:
                future.release()
            yield from rows

    def _result(self, future: Any) -> list[dict[str, Any]]:
        """The rows of a finished task, waiting at most :data:`RESULT_LIMIT` seconds;
        LostResultError where Dask lost them (their worker died) or they do not come."""
        deadline = time.monotonic() + RESULT_LIMIT
        while True:
            try:
                return future.result(timeout=WATCH_INTERVAL)
            except TimeoutError:
                if future.status == "lost" or time.monotonic() >= deadline:
                    raise LostResultError(future.key) from None

    def _finished(self) -> Iterator[Any]:
        """Each future as it finishes. RuntimeError where tasks are left and no worker has
        been seen for :attr:`no_worker_limit` seconds (:data:`RESTART_LIMIT` while local
        nannies are restarting their workers), where Dask would wait for ever."""
        from distributed import wait

        self.worker_seen = time.monotonic()
        while not self.done.is_empty():
            if self.done.has_ready():
                self.worker_seen = time.monotonic()
                yield from self.done.next_batch(block=False)
                continue
            try:
                wait(list(self.pending), timeout=WATCH_INTERVAL, return_when="FIRST_COMPLETED")
            except TimeoutError:
                pass
            else:
                self.worker_seen = time.monotonic()
                yield from self.done.next_batch(block=True)
                continue
            if self.client.nthreads():
                self.worker_seen = time.monotonic()
                continue
            limit = RESTART_LIMIT if self._restarting() else self.no_worker_limit
            if time.monotonic() - self.worker_seen >= limit:
                left = sum(len(group) for group in self.pending.values())
                raise RuntimeError(f"the Dask cluster has had no worker for {limit:g} s; "
                                   f"{left} files were not run")

    def _restarting(self) -> bool:
        """Whether the client's local cluster has nannies alive (each restarting the worker
        process it lost); False for a cluster reached by address."""
        from distributed import Nanny
        from distributed.core import Status

        cluster = getattr(self.client, "cluster", None)
        nannies = getattr(cluster, "workers", {}).values()
        return any(isinstance(n, Nanny) and n.status == Status.running for n in nannies)

    def cancel(self) -> None:
        self._stop_watching()
        self.suspects.clear()
        if self.pending:
            self.client.cancel(list(self.pending))
            self.pending.clear()


def failed_row(item: Input, error: str, message: str) -> dict[str, Any]:
    """The row of a file whose task failed as a whole."""
    return {"file": str(item.path), "rel": str(item.rel), "status": "error", "error": error,
            "message": message, "seconds": 0.0, "worker": ""}
