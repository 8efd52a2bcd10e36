"""bones batch: files per second for convert (BVH -> native JSON) and features (Parquet) over
1,000 generated BVH files, on a LocalCluster of 1 and 2 workers beside a plain loop over the
same work (bones.load / bones.save) in one process, in the same run; the scaling, the
batch's cost per task beyond the work, and Dask's own round trip per task.

    python benchmarks/bench_batch.py [--files N] [--busy N]
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bones._threads import usable_cores
from bones.batch import local_cluster, make_job, run
from bones.batch.inputs import discover
from bones.batch.sample_library import Rig, bvh_text, motion, write_library

from common import busy, busy_from_argv, header, spread, three_runs

NOOP_TASKS = 500
#: Files of AMASS's mean length (1,600 frames at 120 fps) on SMPL's 24-joint skeleton,
#: timed in one process: the per-file cost docs/batch.md scales to AMASS.
LONG_FILES, LONG_FRAMES = 12, 1600
SMPL_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20,
                21)
SMPL = Rig("smpl", tuple(f"J{k:02d}" for k in range(24)), SMPL_PARENTS,
           ((0, 0, 0), *(((-1) ** k * 8.0, -9.0 if k in (1, 2) else 12.0, 1.0)
                         for k in range(1, 24))),
           "ZXY", {10: (0, -4, 10), 11: (0, -4, 10), 15: (0, 15, 0), 22: (8, 0, 0),
                   23: (-8, 0, 0)}, 95.0)


def write_smpl_like(folder: Path) -> None:
    """LONG_FILES BVH files of LONG_FRAMES frames on the 24-joint SMPL tree."""
    rng = np.random.default_rng(3)
    folder.mkdir(parents=True)
    for k in range(LONG_FILES):
        (folder / f"smpl_{k:02d}.bvh").write_text(
            bvh_text(SMPL, motion(SMPL, LONG_FRAMES, 1 / 120, rng), 1 / 120))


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

        write_smpl_like(root / "long")
        long_items = discover([root / "long"])
        results: dict[tuple[str, str], tuple[float, float, float]] = {}
        for name, job in jobs.items():
            plain_loop(job, items[:20], fresh())                 # imports, caches
            results[name, "loop"] = three_runs(lambda job=job: plain_loop(job, items, fresh()),
                                               repeat=1, warmup=0)
            results[name, "long"] = three_runs(
                lambda job=job: plain_loop(job, long_items, fresh()), repeat=1, warmup=1)
        tasks: dict[str, int] = {}
        per_task: dict[tuple[str, int], list[float]] = {}
        work: dict[str, list[float]] = {}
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

                    def batch(name=name, client=client, workers=workers):
                        report = run(name, [root / "lib"], fresh(), client=client,
                                     resume=False,
                                     **({"to": "json"} if name == "convert" else {}))
                        assert report.counts["ok"] == n, report.errors[:3]
                        t = report.timings()
                        idle = workers * t["wall_seconds"] - t["work_seconds"]
                        per_task.setdefault((name, workers), []).append(idle / report.tasks)
                        work.setdefault(name, []).append(t["work_seconds"] / n)
                        tasks[name] = report.tasks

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
        print(f"{name}: {loop / n * 1e3:.2f} ms/file in one process, "
              f"{statistics.median(work[name]) * 1e3:.2f} ms/file inside the workers; "
              f"2 workers vs 1: {one / two:.2f}x; batch vs loop: 1 worker {loop / one:.2f}x, "
              f"2 workers {loop / two:.2f}x")
        for workers in (1, 2):
            runs = per_task[name, workers]
            print(f"  {tasks[name]} tasks of <=16 files on {workers} worker(s): worker time "
                  f"not spent on files {statistics.median(runs) * 1e3:.1f} "
                  f"({min(runs) * 1e3:.1f}-{max(runs) * 1e3:.1f}) ms/task")
    for name in jobs:
        print(f"{name}: {LONG_FRAMES}-frame files on a 24-joint skeleton in one process: "
              f"{spread(results[name, 'long'], 1e3 / LONG_FILES, 'ms/file')}")
    for workers, runs in overhead.items():
        print(f"Dask round trip per no-op task, {workers} worker(s): "
              f"{spread(runs, 1e3 / NOOP_TASKS, 'ms')}")


if __name__ == "__main__":
    main()
