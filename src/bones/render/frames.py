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
            world, length, offsets, valid = scene.poses(t[first:first + FRAMES_PER_BATCH],
                                                        view, fps)
            for k in range(len(world)):
                scene.draw_posed(r, cam, world[k], length[k], offsets, valid[k], view)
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
    n = len(times)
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
        frames.close()                  # frees the renderer, also when a writer fails
    return Export(paths, n, size)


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
