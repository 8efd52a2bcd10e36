"""Writing rendered frames: PNG (one or a numbered sequence), GIF, MP4 (H.264), sprite sheets.

Frames are (H, W, 4) uint8 RGBA arrays, top row first, all of one size. Every writer checks its
arguments before any work (see :func:`output_kind`) and writes atomically: a crash or an error
leaves an existing file as it was. Pillow and ffmpeg load when a writer first runs.
"""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from bones.io.files import write_bytes_atomic, write_text_atomic

if TYPE_CHECKING:
    from PIL import Image

#: Output suffixes and the kind of export each one makes (.json: a sprite sheet's frame
#: rectangles, with the atlas written beside it as .png).
KINDS = {".png": "png", ".gif": "gif", ".mp4": "mp4", ".json": "sheet"}

Frame = NDArray[np.uint8]


def output_kind(path: str | os.PathLike, *, sheet: bool = False) -> str:
    """The export kind for an output path: 'png', 'gif', 'mp4' or 'sheet' (a .json path, or
    a .png path with `sheet`). Raises ValueError naming the suffixes understood."""
    suffix = Path(path).suffix.lower()
    if suffix not in KINDS:
        raise ValueError(f"{path}: unknown output suffix {suffix or '(none)'!r}; expected one "
                         f"of {', '.join(KINDS)} (.json writes a sprite sheet and its .png)")
    if sheet and suffix not in (".png", ".json"):
        raise ValueError(f"{path}: a sprite sheet is written as .png + .json, not {suffix}")
    return "sheet" if sheet else KINDS[suffix]


#: The longest a GIF frame can show, in hundredths of a second: its delay is a 16-bit count.
GIF_MAX_DELAY = 65535

#: The slowest rate an MP4 is written at (a frame every 1000 s). ffmpeg's MP4 muxer stores
#: frame times as 32-bit counts of ticks of 10,000 to 20,000 per second; much slower rates
#: overflow them (from about a frame every 27,000 s with B-frames) and fail only after every
#: frame has been rendered.
MP4_MIN_FPS = 0.001


#: The shortest GIF frame, in hundredths of a second: browsers play shorter delays slower.
GIF_MIN_DELAY = 2


def gif_timing(n: int, fps: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Which of `n` frames at `fps` a GIF shows, (M,) indices, and each one's delay in
    hundredths of a second, (M,), so that the GIF lasts as long as the animation.

    Frame k begins at round(100 · k / fps) centiseconds and lasts until the next one begins,
    so the rounding is spread over the frames and never adds up: at 30 fps the delays go
    3, 4, 3, 3, 4, 3, ... and 30 frames last exactly 1 s. Above 50 fps a frame would last
    less than :data:`GIF_MIN_DELAY`, so the GIF shows, every 2 cs, the frame current at that
    moment (the others are dropped) and still ends on time; an animation shorter than that
    is one frame of 2 cs.
    """
    starts = np.round(np.arange(n + 1) * (100.0 / fps)).astype(np.int64)
    end = starts[-1]
    if 100.0 / fps >= GIF_MIN_DELAY or n <= 1:
        return np.arange(n), np.maximum(np.diff(starts), GIF_MIN_DELAY)
    shown_at = np.arange(0, max(end, 1), GIF_MIN_DELAY)    # one frame at least
    if len(shown_at) > 1 and end - shown_at[-1] < GIF_MIN_DELAY:
        shown_at = shown_at[:-1]                # the last frame takes the odd centisecond
    shown = np.searchsorted(starts[:n], shown_at, side="right") - 1
    return shown, np.maximum(np.diff(np.append(shown_at, end)), GIF_MIN_DELAY)


def check_fps(fps: float, kind: str | None = None) -> float:
    """`fps` (frames per second) as a float; ValueError unless it is finite and positive and,
    for an export `kind` ('gif', 'mp4', see :func:`output_kind`), one that kind can store: a
    GIF frame lasts at most 655.35 s (fps 0.00153 or more), an MP4 is written at fps
    :data:`MP4_MIN_FPS` or more."""
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps:g}")
    if not math.isfinite(1000.0 / fps):
        raise ValueError(f"fps {fps:g} is too small: a frame's length in milliseconds "
                         "is not a finite number")
    if kind == "gif" and 100.0 / fps > GIF_MAX_DELAY:
        raise ValueError(f"fps {fps:g} is too slow for a GIF: a frame would last "
                         f"{1.0 / fps:g} s, and a GIF frame lasts at most "
                         f"{GIF_MAX_DELAY / 100:g} s (fps 0.00153 or more)")
    if kind == "mp4" and fps < MP4_MIN_FPS:
        raise ValueError(f"fps {fps:g} is too slow for an MP4: a frame would last "
                         f"{1.0 / fps:g} s; MP4s are written at fps {MP4_MIN_FPS:g} or more "
                         f"(a frame every {1.0 / MP4_MIN_FPS:g} s)")
    return fps


#: Bytes of RGBA frames a GIF or sprite sheet may hold in memory at once (they keep every
#: frame until they are written): 4 GiB.
MAX_HELD_BYTES = 4 << 30


def check_held_frames(kind: str, count: int, size: tuple[int, int]) -> None:
    """ValueError where `count` frames of `size` (width, height) pixels are more than a
    `kind` that holds every frame ('gif', 'sheet') may keep in memory (:data:`MAX_HELD_BYTES`);
    PNG sequences and MP4s stream their frames and take any count."""
    held = count * size[0] * size[1] * 4
    if kind in ("gif", "sheet") and held > MAX_HELD_BYTES:
        raise ValueError(f"{count:,} frames of {size[0]}x{size[1]} would hold "
                         f"{held / (1 << 30):.1f} GiB in memory for a {kind} (at most "
                         f"{MAX_HELD_BYTES >> 30} GiB): lower --fps or --size, or write an "
                         "MP4 or a PNG sequence")


def check_output_folder(path: str | os.PathLike) -> Path:
    """The folder `path` is written into (its parent, "." for a bare name); ValueError naming
    `path` unless that folder exists. Checked before rendering, as the writers only find out
    once every frame is made."""
    folder = Path(path).parent
    if not folder.is_dir():
        why = f"{folder} is not a folder" if folder.exists() else f"no folder {folder}"
        raise ValueError(f"{path}: cannot write there: {why}")
    return folder


def _png_bytes(frame: Frame) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(frame).save(buf, format="PNG", compress_level=3)
    return buf.getvalue()


def sequence_paths(path: str | os.PathLike, n: int) -> list[Path]:
    """The numbered files of an n-frame PNG sequence: ``walk.png`` -> ``walk_0000.png``, ..."""
    p = Path(path)
    digits = max(4, len(str(n - 1)))
    return [p.with_name(f"{p.stem}_{k:0{digits}d}{p.suffix}") for k in range(n)]


def write_png(path: str | os.PathLike, frame: Frame) -> Path:
    """One frame as a PNG."""
    write_bytes_atomic(path, _png_bytes(frame))
    return Path(path)


def write_png_sequence(path: str | os.PathLike, frames: Iterable[Frame], n: int) -> list[Path]:
    """n frames as ``STEM_0000.png`` ... beside `path`; returns the paths written."""
    paths = sequence_paths(path, n)
    for p, frame in zip(paths, frames, strict=True):
        write_bytes_atomic(p, _png_bytes(frame))
    return paths


def _rgb(frame: Frame) -> Image.Image:
    """An RGBA frame composited over black as an RGB image."""
    from PIL import Image

    if frame.shape[2] == 4:
        a = frame[..., 3:4].astype(np.uint16)
        frame = (frame[..., :3].astype(np.uint16) * a // 255).astype(np.uint8)
    return Image.fromarray(np.ascontiguousarray(frame[..., :3]))


def write_gif(path: str | os.PathLike, frames: Iterable[Frame], fps: float) -> Path:
    """An endlessly looping GIF at `fps` frames per second that lasts as long as the frames
    do: GIF stores delays in hundredths of a second, and :func:`gif_timing` spreads the
    rounding over the frames (and drops frames above 50 fps).

    Each frame is quantised before saving, to one 255-colour palette made from up to 8 of
    the frames spread over the animation (fast octree, no dithering: bones and flat meshes
    have few colours), so Pillow does no per-frame colour search of its own and colours
    stay steady from frame to frame. Identical consecutive frames are stored once with their
    delays summed (Pillow does so), so a still stretch keeps its length in time.
    """
    from PIL import Image

    check_fps(fps, "gif")
    rgb = [_rgb(frame) for frame in frames]
    if not rgb:
        raise ValueError(f"{path}: no frames to write")
    shown, delays = gif_timing(len(rgb), fps)
    rgb = [rgb[k] for k in shown]
    pick = np.unique(np.linspace(0, len(rgb) - 1, min(len(rgb), 8)).round().astype(int))
    sample = np.concatenate([np.asarray(rgb[k]) for k in pick], axis=0)
    palette = Image.fromarray(sample).quantize(255, method=Image.Quantize.FASTOCTREE)
    images = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in rgb]
    _check_still_stretches(path, images, delays)
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], loop=0,
                   duration=[int(d) * 10 for d in delays], optimize=False, disposal=1)
    write_bytes_atomic(path, buf.getvalue())
    return Path(path)


def _check_still_stretches(path: str | os.PathLike, images: list[Image.Image],
                           delays: NDArray[np.int64]) -> None:
    """ValueError where identical consecutive frames, which the GIF stores as one frame with
    their delays (centiseconds, one per image) summed, would last longer than a GIF frame
    can (655.35 s)."""
    if delays.sum() <= GIF_MAX_DELAY:
        return                                  # the whole GIF is shorter than that
    ends = np.concatenate([[0], np.cumsum(delays)])
    start, previous = 0, None
    for k, im in enumerate([*images, None]):
        current = None if im is None else im.tobytes()
        if current is not None and current == previous:
            continue
        if ends[k] - ends[start] > GIF_MAX_DELAY:
            raise ValueError(f"{path}: frames {start} to {k - 1} are identical, "
                             f"{(ends[k] - ends[start]) / 100:g} s that a GIF stores as one "
                             f"frame, which lasts at most {GIF_MAX_DELAY / 100:g} s; write an "
                             "MP4 or a shorter stretch of the clip")
        start, previous = k, current


def write_mp4(path: str | os.PathLike, frames: Iterable[Frame], fps: float,
              size: tuple[int, int], *, quality: int = 20) -> Path:
    """An H.264 MP4 (yuv420p, plays everywhere) at `fps`. size: the frames' (width, height);
    an odd width or height is padded by one black pixel (H.264 in 4:2:0 needs even sizes).
    quality: x264's constant rate factor (lower is better, 18-28 is usual)."""
    import imageio_ffmpeg

    check_fps(fps, "mp4")
    w, h = size
    ew, eh = w + w % 2, h + h % 2
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".mp4",
                               dir=target.parent if str(target.parent) else ".")
    os.close(fd)
    try:
        writer = imageio_ffmpeg.write_frames(
            tmp, (ew, eh), fps=fps, codec="libx264", pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p", macro_block_size=1, quality=None,
            output_params=["-crf", str(quality), "-preset", "veryfast"],
            ffmpeg_log_level="error")
        writer.send(None)
        count = 0
        try:
            for frame in frames:
                rgb = np.asarray(_rgb(frame))
                if (ew, eh) != (w, h):
                    rgb = np.pad(rgb, ((0, eh - h), (0, ew - w), (0, 0)))
                writer.send(np.ascontiguousarray(rgb))
                count += 1
        finally:
            writer.close()                  # ends ffmpeg, also when a frame fails
        if not count:
            raise ValueError(f"{path}: no frames to write")
        write_bytes_atomic(target, Path(tmp).read_bytes())
    finally:
        Path(tmp).unlink(missing_ok=True)
    return target


def write_sprite_sheet(path: str | os.PathLike, frames: Iterable[Frame], fps: float, *,
                       name: str = "frame", columns: int | None = None,
                       meta: dict | None = None) -> tuple[Path, Path]:
    """A sprite sheet: every frame in one PNG atlas (rows of `columns`, a near-square grid by
    default) and a JSON of frame rectangles in the TexturePacker "hash" layout that Phaser,
    PixiJS, Godot importers and others read: ``{"frames": {"NAME_0000": {"frame": {"x", "y",
    "w", "h"}, "duration": ms, ...}}, "meta": {"image", "size", "fps", ...}}``.

    path: the .json (the atlas is the same name with .png) or the .png (the .json beside it).
    Returns (json path, png path).
    """
    check_fps(fps, "sheet")
    stack = [np.asarray(f) for f in frames]
    if not stack:
        raise ValueError(f"{path}: no frames to write")
    n, (h, w) = len(stack), stack[0].shape[:2]
    cols = columns or math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    k = np.arange(n)
    xs, ys = (k % cols) * w, (k // cols) * h
    cells = np.zeros((rows * cols, h, w, 4), np.uint8)
    cells[:n] = np.stack(stack)
    atlas = cells.reshape(rows, cols, h, w, 4).transpose(0, 2, 1, 3, 4).reshape(
        rows * h, cols * w, 4)
    json_path, png_path = Path(path).with_suffix(".json"), Path(path).with_suffix(".png")
    digits = max(4, len(str(n - 1)))
    doc = {
        "frames": {f"{name}_{i:0{digits}d}": {
            "frame": {"x": int(xs[i]), "y": int(ys[i]), "w": int(w), "h": int(h)},
            "rotated": False, "trimmed": False,
            "spriteSourceSize": {"x": 0, "y": 0, "w": int(w), "h": int(h)},
            "sourceSize": {"w": int(w), "h": int(h)},
            "duration": round(1000.0 / fps, 3)} for i in range(n)},
        "meta": {"app": "bones", "image": png_path.name, "format": "RGBA8888",
                 "size": {"w": int(cols * w), "h": int(rows * h)}, "scale": "1",
                 "fps": fps, "frameCount": n, **(meta or {})},
    }
    write_bytes_atomic(png_path, _png_bytes(atlas))
    write_text_atomic(json_path, json.dumps(doc, indent=1) + "\n")
    return json_path, png_path
