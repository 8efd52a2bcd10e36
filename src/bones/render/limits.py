"""How much work one render may ask for, checked before any work: the picture's size, onion
ghosts, frames. Light to import (no OpenGL, no Pillow): the command line checks its options
with these before it reads the file.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import moderngl

#: The widest or tallest picture rendered, in pixels (the GL context may allow less: see
#: :func:`check_gl_size`).
MAX_SIDE = 16384
#: The most pixels in one picture: 64 Mpx (8192x8192). A 4× multisampled frame of that size
#: takes about 2.5 GiB of GL memory (colour and depth, then the resolved copy).
MAX_PIXELS = 8192 * 8192
#: The most frames one export renders: an hour at 25 fps is 90,000 frames; more is an fps
#: typed wrong, and would otherwise run out of memory before the first frame.
MAX_FRAMES = 100_000
#: The most onion ghosts drawn on each side of a frame.
MAX_ONION = 100
#: The most poses one export draws: frames × (2 · onion + 1).
MAX_DRAWN_POSES = 2_000_000


def check_size(size: Any, name: str = "size") -> tuple[int, int]:
    """A picture size (width, height) in pixels as two ints; ValueError (about the option
    `name`) unless each is 1 to :data:`MAX_SIDE` and they make at most :data:`MAX_PIXELS`
    pixels."""
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (width, height), got {size!r}") from None
    if w <= 0 or h <= 0 or w > MAX_SIDE or h > MAX_SIDE:
        raise ValueError(f"{name} must be between 1x1 and {MAX_SIDE}x{MAX_SIDE} pixels, "
                         f"got {w}x{h}")
    if w * h > MAX_PIXELS:
        raise ValueError(f"{name} {w}x{h} is {w * h / 1e6:.0f} Mpx; at most "
                         f"{MAX_PIXELS / 1e6:.0f} Mpx (8192x8192) are rendered")
    return w, h


def gl_max_size(ctx: moderngl.Context) -> tuple[int, int]:
    """The largest (width, height) the GL context renders off-screen: its renderbuffer and
    viewport limits."""
    info = ctx.info
    side = int(info.get("GL_MAX_RENDERBUFFER_SIZE", MAX_SIDE))
    dims = info.get("GL_MAX_VIEWPORT_DIMS", (side, side))
    return min(side, int(dims[0])), min(side, int(dims[1]))


def check_gl_size(size: tuple[int, int], ctx: moderngl.Context) -> tuple[int, int]:
    """`size` (see :func:`check_size`); ValueError where it is more than the GL context
    `ctx` can render."""
    w, h = check_size(size)
    mw, mh = gl_max_size(ctx)
    if w > mw or h > mh:
        raise ValueError(f"size {w}x{h} is more than this OpenGL driver renders "
                         f"({mw}x{mh} at most)")
    return w, h


def check_onion(onion: int, name: str = "onion") -> int:
    """`onion` ghosts on each side of a frame; ValueError (about the option `name`) unless
    0 to :data:`MAX_ONION`."""
    if not 0 <= onion <= MAX_ONION:
        raise ValueError(f"{name} must be 0 to {MAX_ONION} ghost frames on each side, "
                         f"got {onion}")
    return onion


def check_drawn_poses(frames: int, onion: int) -> None:
    """ValueError where `frames` frames with `onion` ghosts on each side draw more than
    :data:`MAX_DRAWN_POSES` poses."""
    drawn = frames * (2 * onion + 1)
    if drawn > MAX_DRAWN_POSES:
        raise ValueError(f"{frames:,} frames with {onion} onion ghosts on each side draw "
                         f"{drawn:,} poses; at most {MAX_DRAWN_POSES:,} are drawn (lower "
                         "--fps or --onion)")
