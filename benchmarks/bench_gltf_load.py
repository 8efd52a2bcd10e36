"""glTF load time per file: ``bones.load`` against the floor of parsing its JSON and against
pygltflib's own load, side by side as ratios in one run.

"json" is ``json.loads`` of the file's JSON (the GLB JSON chunk, or the .gltf text): no
reader can be faster. "pygltflib" is ``GLTF2.load`` (its container and dataclasses only: no
arrays, skeleton, skins or clips). "bones" is ``bones.load`` with everything built, and
"bones parts" splits it into what the reader does and the Skeleton, Skin, Track and Clip
constructors it calls. Each figure is the median (and range) of three best-of-7 runs.
Run: ``PYTHONPATH=src python benchmarks/bench_gltf_load.py [--busy N] [FILES...]``.
"""

from __future__ import annotations

import json
import statistics
import struct
import sys
import time
import warnings
from pathlib import Path

import bones

from common import DATA, busy, busy_from_argv, header, spread, three_runs

DEFAULT = ["RiggedSimple.glb", "SimpleSkin.gltf", "InterpolationTest.glb", "RiggedFigure.glb",
           "CesiumMan.glb", "Fox.glb", "RecursiveSkeletons.glb"]


def _json_text(path: Path) -> bytes:
    data = path.read_bytes()
    if data[:4] == b"glTF":
        length = struct.unpack_from("<I", data, 12)[0]
        return data[20: 20 + length]
    return data


def _constructors_share(path: Path) -> float:
    """The fraction of one ``bones.load`` spent in the Skeleton, Skin, Track and Clip
    constructors (the reader's ``Skeleton.from_checked``, ``Skin.from_checked`` and its
    track and clip builders, which take ``Track.from_checked`` for LINEAR channels and
    ``Clip.from_checked``; the median over 21 loads)."""
    from bones.io.gltf import animations
    from bones.skeleton.skeleton import Skeleton
    from bones.skin import Skin

    spent = [0.0]
    originals = {}

    def timed(owner, name):
        # A class keeps its own descriptor (a classmethod) to put back.
        originals[(owner, name)] = vars(owner)[name] if isinstance(owner, type) else \
            getattr(owner, name)
        real = getattr(owner, name)

        def call(*args, **kwargs):
            start = time.perf_counter()
            try:
                return real(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - start
        setattr(owner, name, call)

    for owner, name in ((Skeleton, "from_checked"), (Skin, "from_checked"), (animations, "_track"),
                        (animations, "_clip")):
        timed(owner, name)
    shares = []
    try:
        for _ in range(21):
            spent[0] = 0.0
            start = time.perf_counter()
            bones.load(path)
            shares.append(spent[0] / (time.perf_counter() - start))
    finally:
        for (owner, name), real in originals.items():
            setattr(owner, name, real)
    return statistics.median(shares)


def main() -> None:
    header("glTF load: bones.load against JSON parsing and pygltflib, per file")
    import pygltflib

    names = [a for a in sys.argv[1:] if not a.startswith("--") and not a.isdigit()]
    paths = [Path(n) if Path(n).exists() else DATA / "gltf" / n for n in names or DEFAULT]
    paths = [p for p in paths if p.exists()]
    if not paths:
        print(f"no glTF files found (looked in {DATA / 'gltf'})")
        return
    warnings.simplefilter("ignore")
    print(f"{'file':24s} {'KiB':>6s}  {'json ms':>22s}  {'pygltflib ms':>22s}  "
          f"{'bones ms':>22s}  bones/json  bones/pygltflib  constructors")
    with busy(busy_from_argv()):
        for path in paths:
            text = _json_text(path)
            floor = three_runs(lambda t=text: json.loads(t))
            peer = three_runs(lambda p=path: pygltflib.GLTF2.load(str(p)), repeat=3)
            ours = three_runs(lambda p=path: bones.load(p), repeat=5)
            share = _constructors_share(path)
            print(f"{path.name:24s} {path.stat().st_size / 1024:6.0f}  "
                  f"{spread(floor, 1e3):>22s}  {spread(peer, 1e3):>22s}  "
                  f"{spread(ours, 1e3):>22s}  {ours[0] / floor[0]:10.1f}  "
                  f"{ours[0] / peer[0]:15.2f}  {share:11.0%}")


if __name__ == "__main__":
    main()
