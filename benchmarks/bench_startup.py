"""Start-up: each ``bones`` command on a small file against ``python -c "import numpy"``.

Run:  PYTHONPATH=src python benchmarks/bench_startup.py [--busy 2] [--repeat 1]

Every figure is the wall-clock time of a fresh process (the best of REPEAT runs, 1 by
default, as the median and range of three such figures), quiet and then beside BUSY busy
processes (2 by default), and its ratio to NumPy's own import in the same conditions;
``import numba`` is shown for scale. The
files: the tutorial's snake, a hand-written 3-joint BVH of 4 frames and the snake as native
JSON (written to a temporary folder). Kernels' caches are warm (one run before timing).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from bones.samples import SMALL_BVH

from common import DATA, REPO, busy, busy_from_argv, header, spread, three_runs


def cases(folder: Path) -> list[tuple[str, list[str]]]:
    """(label, argv after ``python``) of every timed process."""
    snake = DATA / "gpwiki" / "snakeSkel.txt"
    if not snake.exists():
        sys.exit(f"missing {snake}: set BONES_DATA to the shared data folder")
    bvh, native = folder / "small.bvh", folder / "snake.json"
    bvh.write_text(SMALL_BVH)
    run_bones(["convert", str(snake), str(native)])
    bones = ["-m", "bones"]
    return [
        ("import numpy", ["-c", "import numpy"]),
        ("import numba", ["-c", "import numba"]),
        ("bones --help", [*bones, "--help"]),
        ("info snake.txt", [*bones, "info", str(snake)]),
        ("dump snake.txt", [*bones, "dump", str(snake)]),
        ("pose snake.txt --json", [*bones, "pose", str(snake), "--json"]),
        ("convert snake.txt -> .json", [*bones, "convert", str(snake), str(folder / "a.json")]),
        ("info small.bvh", [*bones, "info", str(bvh)]),
        ("pose small.bvh --time 0.1", [*bones, "pose", str(bvh), "--time", "0.1", "--json"]),
        ("convert small.bvh -> .json", [*bones, "convert", str(bvh), str(folder / "b.json")]),
        ("pose snake.json --json", [*bones, "pose", str(native), "--json"]),
    ]


def environment() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(REPO / "src"))


def run_bones(args: list[str]) -> None:
    subprocess.run([sys.executable, "-m", "bones", *args], check=True, env=environment(),
                   capture_output=True)


def timer(argv: list[str]):
    env = environment()

    def call() -> None:
        subprocess.run([sys.executable, *argv], check=True, env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return call


def measure(rows: list[tuple[str, list[str]]], repeat: int) -> dict[str, tuple]:
    return {label: three_runs(timer(argv), repeat=repeat, warmup=1) for label, argv in rows}


def main() -> int:
    header("bones start-up: a fresh process per run, against python -c 'import numpy'")
    sys.stdout.flush()                  # before the busy processes fork
    n_busy = busy_from_argv(2)
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 1
    with tempfile.TemporaryDirectory() as tmp:
        rows = cases(Path(tmp))
        quiet = measure(rows, repeat)
        with busy(n_busy):
            loaded = measure(rows, repeat)
    base_q, base_b = quiet["import numpy"][0], loaded["import numpy"][0]
    print(f"best of {repeat} runs, median (range) of three; ratio = median / median of "
          "'import numpy' in the same conditions (goal: commands at most 2.0x)")
    print(f"{'':30} {'quiet s':>24} {'ratio':>6}   {f'beside {n_busy} busy s':>24} {'ratio':>6}")
    for label, _ in rows:
        q, b = quiet[label], loaded[label]
        print(f"{label:30} {spread(q):>24} {q[0] / base_q:6.2f}   {spread(b):>24} "
              f"{b[0] / base_b:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
