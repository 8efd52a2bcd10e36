"""bones batch: files per second for convert (BVH -> native JSON) and features (Parquet) over
1,000 generated BVH files, on a LocalCluster of 1 and 2 workers beside a plain loop over the
same work (bones.load / bones.save) in one process, in the same run; the scaling, the
batch's cost per task beyond the work, and Dask's own round trip per task.

    python benchmarks/bench_batch.py [--files N] [--busy N]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from bones._threads import usable_cores
from bones.batch import local_cluster, make_job, run
from bones.batch.inputs import discover
from bones.batch.sample_library import write_library

from common import busy, busy_from_argv, header, spread, three_runs

NOOP_TASKS = 500


def option(name: str, default: int) -> int:
    args = sys.argv[1:]
    return int(args[args.index(name) + 1]) if name in args else default


def plain_loop(job, items, out: Path) -> None:
    for item in items:
        job.run_file(item, out)


def noop(x: int) -> int:
    return x


def dask_round_trip(client) -> None:
    """Submit NOOP_TASKS no-op tasks and take them back as they finish."""
    from distributed import as_completed

    futures = [client.submit(noop, k, pure=False) for k in range(NOOP_TASKS)]
    for _ in as_completed(futures):
        pass


def main() -> None:
    from distributed import Client

    n = option("--files", 1000)
    header(f"bones batch over {n} generated BVH files (8-40 frames, 4-12 joints)")
    with tempfile.TemporaryDirectory() as tmp, busy(busy_from_argv()):
        root = Path(tmp)
        write_library(root / "lib", n, 0, seed=1)
        items = discover([root / "lib"])
        jobs = {"convert": make_job("convert", to="json"), "features": make_job("features")}
        counter = iter(range(10**6))

        def fresh() -> Path:
            return root / f"out{next(counter)}"

        results: dict[tuple[str, str], tuple[float, float, float]] = {}
        for name, job in jobs.items():
            plain_loop(job, items[:20], fresh())                 # imports, caches
            results[name, "loop"] = three_runs(lambda job=job: plain_loop(job, items, fresh()),
                                               repeat=1, warmup=0)
        tasks = {}
        overhead = {}
        for workers in (1, 2):
            start = time.perf_counter()
            cluster = local_cluster(workers)
            with Client(cluster) as client:
                startup = time.perf_counter() - start
                print(f"LocalCluster of {workers} worker(s) started in {startup:.2f} s")
                overhead[workers] = three_runs(lambda client=client: dask_round_trip(client),
                                               repeat=1, warmup=1)
                for name in jobs:
                    run(name, [root / "lib"], fresh(), client=client, resume=False,
                        **({"to": "json"} if name == "convert" else {}))   # warm workers

                    def batch(name=name, client=client):
                        report = run(name, [root / "lib"], fresh(), client=client,
                                     resume=False,
                                     **({"to": "json"} if name == "convert" else {}))
                        tasks[name] = report.tasks
                        assert report.counts["ok"] == n, report.errors[:3]

                    results[name, f"{workers}w"] = three_runs(batch, repeat=1, warmup=0)
            cluster.close()

    print()
    print(f"cores {usable_cores()}; one process per worker, one thread each")
    print(f"{'job':<9} {'plain loop (1 process)':>26} {'batch, 1 worker':>26} "
          f"{'batch, 2 workers':>26}   files/s, median (low-high) of 3 runs")
    for name in jobs:
        cells = []
        for kind in ("loop", "1w", "2w"):
            med, lo, hi = results[name, kind]
            cells.append(f"{n / med:.0f} ({n / hi:.0f}-{n / lo:.0f})")
        print(f"{name:<9} {cells[0]:>26} {cells[1]:>26} {cells[2]:>26}")
    print()
    for name in jobs:
        loop, one, two = (results[name, k][0] for k in ("loop", "1w", "2w"))
        per_file = loop / n
        per_task = (one - loop) / tasks[name]
        print(f"{name}: work {per_file * 1e3:.2f} ms/file in one process; 2 workers vs 1: "
              f"{one / two:.2f}x; batch vs loop: 1 worker {loop / one:.2f}x, 2 workers "
              f"{loop / two:.2f}x; {tasks[name]} tasks of <=16 files, batch cost beyond the "
              f"work {per_task * 1e3:.1f} ms/task ({per_task / 16 * 1e3:.2f} ms/file)")
    for workers, runs in overhead.items():
        print(f"Dask round trip per no-op task, {workers} worker(s): "
              f"{spread(runs, 1e3 / NOOP_TASKS, 'ms')}")


if __name__ == "__main__":
    main()
