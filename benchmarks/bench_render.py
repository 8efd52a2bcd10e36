"""Rendering and export speed on this machine's OpenGL (llvmpipe where there is no GPU).

Run:  PYTHONPATH=src python benchmarks/bench_render.py [--frames 120] [--size 512]

Prints, side by side in one run:
  1. frames/s drawing a skinned mesh at SIZE×SIZE with read-back, skinned on the GPU (bone
     palette texture) and on the CPU (Skin.deform each frame, then upload): Fox.glb where the
     glTF reader can load it, and a synthetic 50,000-triangle, 4-influence mesh (the issue's
     reference: about 57 frames/s with read-back on llvmpipe);
  2. seconds to export FRAMES frames to MP4 (H.264) and to GIF, our quantise-first GIF writer
     beside Pillow saving the RGB frames itself;
  3. frames/s of the tube in an OPAQUE material beside the same in a BLEND one (its
     triangles sorted back to front every frame), GPU skinning;
  4. frames/s of the tube with 20 morph targets (10% of the vertices each) animated by a
     weights track, morphed on the GPU (delta texture) beside on the CPU (Skin.deform).
Sections 3 and 4 give the median and range of three runs of FRAMES frames each.
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

import bones
from bones.math.quaternion import from_axis_angle
from bones.render import Renderer
from bones.render import export as ex

from common import header, three_runs

DATA = Path(os.environ.get("BONES_DATA", Path(__file__).resolve().parents[2] / "shared" /
                           "data"))
if not DATA.exists():
    DATA = Path("/work/shared/data")


def tube_skin(triangles: int = 50_000, bones_n: int = 24):
    """A bent tube of `triangles` triangles around a chain of bones, 4 influences a vertex."""
    b = bones.SkeletonBuilder(dim=3)
    parent = None
    for i in range(bones_n):
        parent = b.add_bone(f"b{i}", parent, translation=(0.0, 0.25 if i else 0.0, 0.0),
                            rotation=from_axis_angle((0, 0, 1), 0.05))
    skel = b.build()
    rest = bones.fk(skel, skel.rest_pose())
    rings, around = bones_n * 10, triangles // (2 * bones_n * 10)
    t = np.linspace(0, 1, rings)
    a = np.linspace(0, 2 * np.pi, around, endpoint=False)
    centre = rest[np.minimum((t * bones_n).astype(int), bones_n - 1), :3, 3]
    pos = (centre[:, None] + 0.08 * np.stack([np.cos(a), 0 * a, np.sin(a)], -1)[None]
           ).reshape(-1, 3)
    nrm = np.repeat(np.stack([np.cos(a), 0 * a, np.sin(a)], -1)[None], rings, 0).reshape(-1, 3)
    r, c = np.meshgrid(np.arange(rings - 1), np.arange(around), indexing="ij")
    v0, v1 = r * around + c, r * around + (c + 1) % around
    quads = np.stack([v0, v1, v1 + around, v0, v1 + around, v0 + around], -1)
    tri = quads.reshape(-1, 3)
    f = t * bones_n - 0.5
    base = np.clip(np.floor(f).astype(int) - 1, 0, bones_n - 4)
    ids = np.repeat(base[:, None] + np.arange(4), around, 0)
    w = np.exp(-((np.repeat(f, around)[:, None] - ids) ** 2))
    w /= w.sum(1, keepdims=True)
    skin = bones.Skin(pos, ids, w, np.linalg.inv(rest), normals=nrm, triangles=tri)
    tracks = [bones.Track(f"b{i}", "rotation", [0.0, 1.0, 2.0],
                          [from_axis_angle((0, 0, 1), 0.05), from_axis_angle((1, 0, 1), 0.15),
                           from_axis_angle((0, 0, 1), 0.05)]) for i in range(bones_n)]
    clip = bones.Clip("bend", skel, tracks)
    return bones.Asset(skel, {"bend": clip}, [skin], source="<tube>")


def fox():
    path = DATA / "gltf" / "Fox.glb"
    try:
        asset = bones.load(path)
    except Exception as e:  # the glTF reader may not be there
        print(f"  (Fox.glb not loaded: {str(e).splitlines()[0][:100]})")
        return None
    return asset if asset.skins and asset.clips else None


def frames_per_second(asset, size: int, frames: int) -> dict[str, float]:
    """Frames/s of render_frames (the export path: a batch of poses, then draw and read back
    each frame), no multisampling, meshes only."""
    from bones.render.frames import render_frames
    from bones.render.scene import Scene, View

    scene = Scene(asset, next(iter(asset.clips)))
    times = np.linspace(0, scene.duration, frames, endpoint=False)
    r = Renderer.headless((size, size))
    cam = scene.auto_camera(times)
    out = {}
    for label, gpu in (("GPU skinning", True), ("CPU skinning", False)):
        view = View(bones=False, gpu=gpu)
        for _ in render_frames(scene, times[:2], (size, size), camera=cam, view=view,
                               renderer=r):
            pass
        start = time.perf_counter()
        for _ in render_frames(scene, times, (size, size), camera=cam, view=view, renderer=r):
            pass
        out[label] = frames / (time.perf_counter() - start)
    r.release()
    return out


def with_material(asset, material):
    """The asset with its one skin in `material`."""
    skin = asset.skins[0].replace(material=material)
    return bones.Asset(asset.skeleton, asset.clips, [skin], source=asset.source)


def with_morphs(asset, targets: int = 20, share: float = 0.1, seed: int = 0):
    """The asset's one skin with `targets` morph targets, each moving a random `share` of the
    vertices, and its clip animating their weights (a key every 0.1 s)."""
    from bones.anim import WeightsTrack
    from bones.skin.morphs import Morphs

    rng = np.random.default_rng(seed)
    skin = asset.skins[0]
    v = skin.n_vertices
    dense = np.zeros((targets, v, 3))
    for t in range(targets):
        moved = rng.choice(v, int(share * v), replace=False)
        dense[t, moved] = rng.normal(0, 0.004, (len(moved), 3))
    morphs = Morphs.from_dense(dense, mesh="tube")
    clip = next(iter(asset.clips.values()))
    times = np.arange(0, clip.duration + 1e-9, 0.1)
    track = WeightsTrack("tube", times, rng.uniform(0, 1, (len(times), targets)))
    morphed = bones.Clip(clip.name, clip.skeleton, clip.tracks, morph_tracks=[track])
    return bones.Asset(asset.skeleton, {clip.name: morphed},
                       [skin.replace(morphs=morphs, name="tube")], source=asset.source)


def fps_runs(asset, size: int, frames: int, gpu: bool) -> tuple[float, float, float]:
    """(median, lowest, highest) frames/s over three runs of `frames` frames of render_frames
    (no multisampling, meshes only)."""
    from bones.render.frames import render_frames
    from bones.render.scene import Scene, View

    scene = Scene(asset, next(iter(asset.clips)))
    times = np.linspace(0, scene.duration, frames, endpoint=False)
    r = Renderer.headless((size, size))
    cam = scene.auto_camera(times)
    view = View(bones=False, gpu=gpu)

    def run():
        for _ in render_frames(scene, times, (size, size), camera=cam, view=view, renderer=r):
            pass

    med, lo, hi = three_runs(run, repeat=1, warmup=1)
    r.release()
    return frames / med, frames / hi, frames / lo


def _fps(runs: tuple[float, float, float]) -> str:
    return f"{runs[0]:7.1f} ({runs[1]:.1f}-{runs[2]:.1f})"


def export_seconds(frames: int, size: int) -> dict[str, float]:
    from bones.render.frames import export_animation, render_frames
    from bones.render.scene import Scene
    from bones.samples import animated_human

    walker = animated_human()
    fps = frames / walker.clips["walk"].duration
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("walk.mp4", "walk.gif"):
            start = time.perf_counter()
            export_animation(walker, Path(tmp) / name, fps=fps, size=(size, size))
            out[f"export {frames} frames to {name[-3:].upper()}"] = time.perf_counter() - start
        scene = Scene(walker, "walk")
        shots = list(render_frames(scene, scene.times(fps), (size, size)))
        start = time.perf_counter()
        ex.write_gif(Path(tmp) / "q.gif", iter(shots), fps)
        out["GIF writing only, quantised first (ours)"] = time.perf_counter() - start
        start = time.perf_counter()
        rgb = [Image.fromarray(s[..., :3]) for s in shots]
        rgb[0].save(io.BytesIO(), format="GIF", save_all=True, append_images=rgb[1:],
                    duration=round(1000 / fps), loop=0)
        out["GIF writing only, Pillow from RGB (peer)"] = time.perf_counter() - start
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=120)
    p.add_argument("--size", type=int, default=512)
    a = p.parse_args(argv)
    header("bones rendering and export")
    ctx = bones.render.headless_context()
    print(f"OpenGL: {ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']}); "
          f"{os.cpu_count()} CPUs")
    print(f"1. skinned mesh at {a.size}x{a.size} with read-back (frames/s)")
    meshes = [("tube, 50,000 triangles, 4 influences", tube_skin())]
    f = fox()
    if f is not None:
        tri = sum(len(s.triangles) for s in f.skins)
        meshes.insert(0, (f"Fox.glb, {tri} triangles, textured", f))
    for label, asset in meshes:
        fps = frames_per_second(asset, a.size, a.frames)
        g, c = fps["GPU skinning"], fps["CPU skinning"]
        print(f"  {label}: GPU {g:7.1f}   CPU {c:7.1f}   GPU/CPU {g / c:5.2f}x")
    print("  reference (issue 7): about 57 frames/s, 50,000-triangle skinned mesh, llvmpipe")
    print(f"2. export of {a.frames} frames of the built-in walker at {a.size}x{a.size} (s)")
    res = export_seconds(a.frames, a.size)
    for k, v in res.items():
        print(f"  {k:<44} {v:7.2f}")
    ours = res["GIF writing only, quantised first (ours)"]
    peer = res["GIF writing only, Pillow from RGB (peer)"]
    print(f"  Pillow-from-RGB / ours: {peer / ours:5.2f}x")
    from bones.skin.material import Material

    tube = tube_skin()
    print(f"3. materials, the tube at {a.size}x{a.size}, GPU skinning (frames/s, median "
          "(range) of 3 runs)")
    opaque = fps_runs(with_material(tube, Material(base_color=(0.8, 0.4, 0.2, 1.0),
                                                   metallic=0.0, roughness=0.5)),
                      a.size, a.frames, True)
    blend = fps_runs(with_material(tube, Material(base_color=(0.8, 0.4, 0.2, 0.5),
                                                  metallic=0.0, roughness=0.5,
                                                  alpha_mode="BLEND")),
                     a.size, a.frames, True)
    print(f"  OPAQUE {_fps(opaque)}   BLEND {_fps(blend)}   OPAQUE/BLEND "
          f"{opaque[0] / blend[0]:5.2f}x")
    morphed = with_morphs(tube)
    print(f"4. morphs, the tube with 20 targets x 10% of {tube.skins[0].n_vertices} vertices "
          f"(frames/s, median (range) of 3 runs)")
    gpu, cpu = (fps_runs(morphed, a.size, a.frames, g) for g in (True, False))
    print(f"  GPU morphs {_fps(gpu)}   CPU morphs {_fps(cpu)}   GPU/CPU "
          f"{gpu[0] / cpu[0]:5.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
