"""(c) Memory: a clip as bone tracks vs the same motion baked as per-frame vertex positions
of its skinned mesh (the tutorial's argument for bones), on the Fox of glTF-Sample-Assets
(24 joints, a 1,728-vertex mesh, clips Survey, Walk and Run).

The glTF is read here with pygltflib only (no bones reader), its LINEAR channels made into
bones Tracks; figures are bytes and ratios, so the machine's load does not matter.

    PYTHONPATH=src python benchmarks/bench_anim_memory.py [path/to/Fox.glb]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pygltflib

import bones
from bones.anim import Clip, Track

from common import DATA

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def accessor(gltf: pygltflib.GLTF2, index: int) -> np.ndarray:
    """A float32 accessor as an array (K, C) (the Fox's animation data are all float32)."""
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    data = gltf.binary_blob()
    start = view.byteOffset + (acc.byteOffset or 0)
    width = COMPONENTS[acc.type]
    raw = np.frombuffer(data, dtype=np.float32, count=acc.count * width, offset=start)
    return raw.reshape(acc.count, width)


def skeleton_of(gltf: pygltflib.GLTF2) -> tuple[bones.Skeleton, dict[int, str]]:
    """The skin's joints in parent-first order (structure only: the bytes need no rest pose)."""
    joints = gltf.skins[0].joints
    parent = {c: i for i, n in enumerate(gltf.nodes) for c in (n.children or [])}
    order: list[int] = []
    while len(order) < len(joints):
        for j in joints:
            if j not in order and (parent.get(j) not in joints or parent.get(j) in order):
                order.append(j)
    names = {j: f"{gltf.nodes[j].name or 'joint'}_{j}" for j in order}
    parents = [order.index(parent[j]) if parent.get(j) in joints else -1 for j in order]
    return bones.Skeleton([names[j] for j in order], parents, dim=3), names


def clips_of(gltf: pygltflib.GLTF2, skeleton: bones.Skeleton, names: dict[int, str]
             ) -> tuple[list[Clip], list[int]]:
    clips, gltf_bytes = [], []
    for anim in gltf.animations:
        tracks, used = [], 0
        for ch in anim.channels:
            sampler = anim.samplers[ch.sampler]
            times, values = accessor(gltf, sampler.input)[:, 0], accessor(gltf, sampler.output)
            used += times.nbytes + values.nbytes
            if ch.target.path == "rotation":
                values = values[:, [3, 0, 1, 2]]        # glTF (x, y, z, w) -> (w, x, y, z)
            tracks.append(Track(names[ch.target.node], ch.target.path, times - times[0],
                                values))
        clips.append(Clip(anim.name, skeleton, tracks))
        gltf_bytes.append(used)
    return clips, gltf_bytes


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else DATA / "gltf" / "Fox.glb"
    gltf = pygltflib.GLTF2().load(str(path))
    skeleton, names = skeleton_of(gltf)
    clips, gltf_bytes = clips_of(gltf, skeleton, names)
    vertices = gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION].count
    print(f"{path.name}: {skeleton.n_bones} joints, mesh of {vertices} vertices")
    print(f"  {'clip':<8} {'s':>5} {'keys':>6} {'glTF f32':>10} {'bones f64':>10} "
          f"{'baked @30fps':>13} {'baked @60fps':>13} {'ratio 30':>9} {'ratio 60':>9} "
          f"{'vs glTF 30':>10}")
    for clip, raw in zip(clips, gltf_bytes, strict=True):
        baked = {fps: int(np.ceil(clip.duration * fps)) * vertices * 3 * 4 for fps in (30, 60)}
        print(f"  {clip.name:<8} {clip.duration:5.2f} {clip.key_count:6d} {raw:10,d} "
              f"{clip.nbytes:10,d} {baked[30]:13,d} {baked[60]:13,d} "
              f"{baked[30] / clip.nbytes:8.1f}x {baked[60] / clip.nbytes:8.1f}x "
              f"{baked[30] / raw:9.1f}x")
    print("  baked = frames x vertices x 3 float32 positions (no normals); bones = the Track "
          "arrays in float64; ratio = baked / bones; vs glTF = baked @30 fps / the file's own "
          "float32 key data")


if __name__ == "__main__":
    main()
