"""BVH reading speed in MB/s: bones against bvhio, bvh (20tab) and ikpy's reader, side by side.

Each reader gets the same files in one run; the figure is the file size over the best of
several wall-clock times. For bones, "parse" is the document (hierarchy + the MOTION block
as a (frames, channels) array), "clip build only" turns a parsed document into a Clip (one
quaternion/vector track per animated joint), and "load" is `bones.load`, both together.
NumPy's loadtxt of the bare MOTION block is the yardstick.
Run: ``PYTHONPATH=src python benchmarks/bvh_parse.py [FILES...]``.
"""

from __future__ import annotations

import io
import sys
import warnings
from pathlib import Path

import numpy as np

import bones
from bones.io.bvh import asset as bvh_asset
from bones.io.bvh import document as bvh

from common import DATA, best_time

DEFAULT = ["01_01.bvh", "Boxing_Toes.bvh", "test_mocapbank.bvh", "test_freebvh.bvh"]


def _readers(path: Path) -> dict:
    import bvh as bvh20tab
    import bvhio
    from ikpy.bvh import BVH as IKPY_BVH

    data = path.read_bytes()
    text = data.decode()
    start = text.index("Frame Time")
    block = text[text.index("\n", start) + 1:]

    def twentytab():
        m = bvh20tab.Bvh(text)
        return [[float(v) for v in f] for f in m.frames]

    doc = bvh.parse(data, path)
    return {
        "bones parse": lambda: bvh.parse(data, path),
        "bones clip build only": lambda: bvh_asset.document_clip(doc, "clip"),
        "bones load (with clip)": lambda: bones.load(path),
        "numpy loadtxt (MOTION only)": lambda: np.loadtxt(io.StringIO(block)),
        "ikpy": lambda: IKPY_BVH.parse_bvh(str(path)),
        "bvh (20tab)": twentytab,
        "bvhio": lambda: bvhio.readAsBvh(str(path)),
    }


def main(files: list[str]) -> None:
    warnings.simplefilter("ignore")
    paths = [Path(f) if Path(f).exists() else DATA / "bvh" / f for f in files]
    print("BVH reading, MB/s (best of several runs; higher is better)")
    totals: dict[str, float] = {}
    size = 0
    for path in paths:
        mb = path.stat().st_size / 1e6
        size += path.stat().st_size
        print(f"\n{path.name} ({mb:.2f} MB)")
        for name, fn in _readers(path).items():
            slow = name in ("bvhio", "bvh (20tab)")
            t = best_time(fn, repeat=1 if slow else 5)
            totals[name] = totals.get(name, 0.0) + t
            print(f"  {name:<28} {mb / t:8.1f} MB/s   {t * 1e3:9.1f} ms")
    base = totals["bones load (with clip)"]
    print(f"\nall files ({size / 1e6:.2f} MB); ratio = that reader's time / bones load's")
    for name, t in totals.items():
        print(f"  {name:<28} {size / 1e6 / t:8.1f} MB/s   ratio {t / base:6.2f}")


if __name__ == "__main__":
    main(sys.argv[1:] or DEFAULT)
