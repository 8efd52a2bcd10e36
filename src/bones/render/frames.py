"""Rendering an asset's animation to frames, and to a file of any export kind."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from bones.render import export
from bones.render.camera import Camera
from bones.render.limits import check_drawn_poses, check_gl_size, check_onion, check_size
from bones.render.scene import DEFAULT_VIEW, Scene, View

if TYPE_CHECKING:
    from bones.io.asset import Asset
    from bones.render.renderer import Renderer

#: Frames sampled (with their onion ghosts) in one batch while rendering: enough to
#: vectorise sampling and FK, few enough that memory does not grow with the clip.
FRAMES_PER_BATCH = 64


def render_frames(scene: Scene, times: ArrayLike, size: tuple[int, int], *,
                  camera: Camera | None = None, view: View = DEFAULT_VIEW,
                  fps: float = 30.0, samples: int = 4, renderer: Renderer | None = None,
                  progress: bool = False) -> Iterator[export.Frame]:
    """Frames (H, W, 4) uint8 of the scene at each time (T,) seconds, one at a time.

    camera: None frames the whole animation over `times` automatically. renderer: reuse one
    of this size (a headless one is made by default: 4× multisampled). progress: show a
    progress bar on stderr once rendering has taken more than a second. Poses are sampled
    :data:`FRAMES_PER_BATCH` frames at a time.
    """
    from tqdm import tqdm

    from bones.render.renderer import Renderer

    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    w, h = check_size(size)
    check_drawn_poses(len(t), check_onion(view.onion))
    cam = camera or scene.auto_camera(t, w / h)
    r = renderer or Renderer.headless((w, h), samples=samples)
    bar = tqdm(total=len(t), desc="rendering", unit="frame", delay=1.0, file=sys.stderr,
               disable=not progress, leave=False)
    try:
        for first in range(0, len(t), FRAMES_PER_BATCH):
            batch = t[first:first + FRAMES_PER_BATCH]
            world, length, offsets, valid = scene.poses(batch, view, fps)
            morphs = scene.morphs(batch, view, fps)
            for k in range(len(world)):
                scene.draw_posed(r, cam, world[k], length[k], offsets, valid[k], view,
                                 morphs={m: w[k] for m, w in morphs.items()},
                                 time=float(batch[k]))
                bar.update()
                yield r.read()
    finally:
        bar.close()
        if renderer is None:
            r.release()


@dataclass(frozen=True)
class Export:
    """What an export wrote: the files, the frame count and size."""

    paths: list[Path]
    frames: int
    size: tuple[int, int]


def export_animation(asset: Asset, out: str | os.PathLike, *, clip: str | None = None,
                     fps: float = 30.0, size: tuple[int, int] = (400, 400),
                     camera: Camera | None = None, time: float | None = None,
                     view: View = DEFAULT_VIEW, sheet: bool = False, samples: int = 4,
                     progress: bool = False, rigid: Sequence[Any] = ()) -> Export:
    """Render `asset` to `out`, the kind chosen by its suffix (see :mod:`bones.render.export`).

    clip: the clip to play (the first one by default; none: the setup pose). time: render one
    frame at that time in seconds (a .png is then one image; without it a clip makes a
    numbered PNG sequence). rigid: :class:`bones.skin.RigidSkin` polygons to draw with
    their joint fills. Every argument is checked before any rendering (see
    :func:`check_export`).
    """
    if clip is None and asset.clips:
        clip = next(iter(asset.clips))
    scene = Scene(asset, clip, rigid=rigid)
    kind, fps, size, times = check_export(scene, out, fps=fps, size=size, time=time,
                                          onion=view.onion, sheet=sheet)
    cam = camera or scene.auto_camera(times, size[0] / size[1])
    frames = render_frames(scene, times, size, camera=cam, view=view, fps=fps,
                           samples=samples, progress=progress)
    return _write(kind, out, frames, len(times), fps, size, clip)


def _write(kind: str, out: str | os.PathLike, frames: Iterator[export.Frame], n: int,
           fps: float, size: tuple[int, int], clip: str | None) -> Export:
    """Write `n` frames of `size` to `out` as its `kind` says, closing `frames` (and the
    renderers behind them) afterwards, also when a writer fails."""
    try:
        if kind == "png":
            paths = ([export.write_png(out, next(frames))] if n == 1
                     else export.write_png_sequence(out, frames, n))
        elif kind == "gif":
            paths = [export.write_gif(out, frames, fps)]
        elif kind == "mp4":
            paths = [export.write_mp4(out, frames, fps, size)]
        else:
            paths = list(export.write_sprite_sheet(out, frames, fps, name=clip or "frame",
                                                   meta={"clip": clip}))
    finally:
        frames.close()
    return Export(paths, n, size)


def export_comparison(assets: Sequence[tuple[Asset, str | None]], out: str | os.PathLike, *,
                      fps: float = 30.0, size: tuple[int, int] = (400, 400),
                      time: float | None = None, view: View = DEFAULT_VIEW,
                      samples: int = 4, progress: bool = False,
                      orbit: tuple[float, float] | None = None) -> Export:
    """Render several assets side by side in one picture or video (a source clip and the same
    clip retargeted, say): each (asset, clip name or None for its first clip) in a panel of
    `size` pixels with its own camera framing its whole animation, panels left to right, so
    the output is (len(assets) · width) × height. Frame times come from the first asset's
    clip (`time`: one frame); the others are sampled at the same times (held at their ends).
    orbit: (yaw, pitch) radians of the 3D cameras. Everything is checked before rendering,
    as :func:`export_animation` checks it.
    """
    if len(assets) < 2:
        raise ValueError("a comparison needs two assets or more")
    scenes = [Scene(asset, clip if clip is not None or not asset.clips
                    else next(iter(asset.clips))) for asset, clip in assets]
    kind, fps, size, times = check_export(scenes[0], out, fps=fps, size=size, time=time,
                                          onion=view.onion)
    whole = (size[0] * len(scenes), size[1])
    export.check_held_frames(kind, len(times), whole)
    extra = {} if orbit is None else {"yaw": orbit[0], "pitch": orbit[1]}
    panels = [render_frames(scene, times, size, view=view, fps=fps, samples=samples,
                            progress=progress and k == 0,
                            camera=scene.auto_camera(times, size[0] / size[1],
                                                     **(extra if scene.skeleton.dim == 3
                                                        else {})))
              for k, scene in enumerate(scenes)]

    def side_by_side() -> Iterator[export.Frame]:
        try:
            for row in zip(*panels, strict=True):
                yield np.concatenate(row, axis=1)
        finally:
            for panel in panels:
                panel.close()

    name = scenes[0].clip.name if scenes[0].clip is not None else None
    return _write(kind, out, side_by_side(), len(times), fps, whole, name)


def check_export(scene: Scene, out: str | os.PathLike, *, fps: float = 30.0,
                 size: tuple[int, int] = (400, 400), time: float | None = None,
                 onion: int = 0, sheet: bool = False
                 ) -> tuple[str, float, tuple[int, int], np.ndarray]:
    """Everything an export of `scene` to `out` asks for, checked before any work: the
    output's kind and folder, the fps, the size (against the GL context's maximum too, which
    opens the shared headless context), the onion ghosts and the frames, the ghosts they
    draw and what a GIF or sprite sheet holds in memory. Returns (kind, fps, size, frame
    times (T,) in seconds); ValueError naming what is out of bounds."""
    from bones.render.context import headless_context

    kind = export.output_kind(out, sheet=sheet)
    fps = export.check_fps(fps, kind)
    export.check_output_folder(out)
    size = check_size(size)
    check_onion(onion)
    times = np.array([time], dtype=np.float64) if time is not None else scene.times(fps)
    if not np.isfinite(times).all():
        raise ValueError(f"time must be a finite number of seconds, got {time}")
    check_drawn_poses(len(times), onion)
    export.check_held_frames(kind, len(times), size)
    check_gl_size(size, headless_context())
    return kind, fps, size, times
