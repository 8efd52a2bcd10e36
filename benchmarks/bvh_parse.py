"""BVH reading speed in MB/s: bones against NumPy's loadtxt and the Python BVH readers.

Each reader gets the same files in one run. For bones, "load (with clip)" is `bones.load`
(hierarchy, the MOTION block as a (frames, channels) array and the Clip of one quaternion or
vector track per animated joint), "parse" the document alone and "clip build" the Clip from
a parsed document. NumPy's loadtxt of the bare MOTION block is the yardstick; bvhio, bvh
(20tab) and ikpy's reader are compared where they are installed (a missing one is named and
skipped). Every figure is the median (and range) of three runs, each the best of several.

Run: ``PYTHONPATH=src python benchmarks/bvh_parse.py [--busy N] [FILES...]``
(``--busy N`` runs N busy processes beside the measurement).
"""

from __future__ import annotations

import importlib.util
import io
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

import bones
from bones.io.bvh import asset as bvh_asset
from bones.io.bvh import document as bvh

from common import DATA, busy, busy_from_argv, header, spread, three_runs

DEFAULT = ["01_01.bvh", "Boxing_Toes.bvh", "test_mocapbank.bvh", "test_freebvh.bvh"]
#: Peers: (label, module to look for, how slow: repeats per run).
PEERS = (("bvhio", "bvhio", 1), ("bvh (20tab)", "bvh", 1), ("ikpy", "ikpy", 3))


def _peer(label: str, path: Path, text: str) -> Callable[[], object]:
    if label == "bvhio":
        import bvhio

        return lambda: bvhio.readAsBvh(str(path))
    if label == "bvh (20tab)":
        import bvh as bvh20tab

        return lambda: [[float(v) for v in f] for f in bvh20tab.Bvh(text).frames]
    from ikpy.bvh import BVH as IKPY_BVH

    return lambda: IKPY_BVH.parse_bvh(str(path))


def _readers(path: Path, peers: list[tuple[str, int]]) -> dict[str, tuple[Callable, int]]:
    data = path.read_bytes()
    text = data.decode()
    start = text.index("Frame Time")
    block = text[text.index("\n", start) + 1:]
    doc = bvh.parse(data, path)
    out = {
        "bones load (with clip)": (lambda: bones.load(path), 7),
        "bones parse": (lambda: bvh.parse(data, path), 7),
        "bones clip build": (lambda: bvh_asset.document_clip(doc, "clip"), 7),
        "numpy loadtxt (MOTION only)": (lambda: np.loadtxt(io.StringIO(block)), 3),
    }
    for label, repeat in peers:
        out[label] = (_peer(label, path, text), repeat)
    return out


def main(files: list[str]) -> None:
    header("BVH reading, MB/s: median (range) of three runs; higher is better")
    warnings.simplefilter("ignore")
    peers = []
    for label, module, repeat in PEERS:
        if importlib.util.find_spec(module) is None:
            print(f"{label}: not installed, skipped (pip install {module})")
        else:
            peers.append((label, repeat))
    paths = [Path(f) if Path(f).exists() else DATA / "bvh" / f for f in files]
    totals: dict[str, float] = {}
    size = 0
    for path in paths:
        mb = path.stat().st_size / 1e6
        size += path.stat().st_size
        print(f"\n{path.name} ({mb:.2f} MB)")
        for name, (fn, repeat) in _readers(path, peers).items():
            runs = three_runs(fn, repeat=repeat)
            totals[name] = totals.get(name, 0.0) + runs[0]
            rate = (mb / runs[0], mb / runs[2], mb / runs[1])
            print(f"  {name:<28} {spread(rate, 1.0, 'MB/s'):>34}   "
                  f"{spread(runs, 1e3, 'ms')}")
    base = totals["bones load (with clip)"]
    print(f"\nall files ({size / 1e6:.2f} MB, medians summed); ratio = that reader's time / "
          "bones load's")
    for name, t in totals.items():
        print(f"  {name:<28} {size / 1e6 / t:8.1f} MB/s   ratio {t / base:6.2f}")


if __name__ == "__main__":
    n_busy = busy_from_argv()
    argv = sys.argv[1:]
    if "--busy" in argv:
        i = argv.index("--busy")
        argv = argv[:i] + argv[i + 2:]
    with busy(n_busy):
        main(argv or DEFAULT)
