"""Drawing characters with pygame-ce.

``renderer = bones.runtime.pygame.Renderer(screen)`` then, each frame after the characters'
``update(dt)``, ``renderer.draw(characters)``. Three ways, chosen by what exists
(:attr:`Renderer.mode`):

- ``"window"``: the display was opened with ``pygame.OPENGL``. The characters are drawn
  with moderngl straight into the window (:meth:`draw` takes the background to clear to;
  then ``pygame.display.flip()``).
- ``"surface"``: a plain Surface, and a headless OpenGL context opens (EGL; Mesa's llvmpipe
  without a GPU). The Surface's picture is uploaded, the characters drawn over it
  off-screen, and the result written back into the Surface.
- ``"software"``: no OpenGL at all. A Numba rasteriser (:mod:`bones.runtime.raster`)
  draws the same triangles with the same texturing, two-colour tint and blend modes,
  nearest-texel sampled, into the Surface's pixels.

Every character of a frame lands in one vertex buffer (:class:`bones.render.slots.SlotFrame`),
drawn in one call per run of one atlas page and blend mode. Screen coordinates are
pygame's: pixels, x right, y down from the top-left corner.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pygame

from bones.render.slots import SlotFrame, pixel_matrix
from bones.runtime.character import Character
from bones.runtime.crowd import Placer

MODES = ("auto", "window", "surface", "software")


class Renderer:
    """Draws :class:`bones.runtime.Character` s onto a pygame Surface.

    surface: the Surface to draw on (None: the display surface). mode: one of
    :data:`MODES`; ``"auto"`` takes ``"window"`` for a display opened with
    ``pygame.OPENGL``, else ``"surface"`` where a headless OpenGL context opens, else
    ``"software"``.
    """

    def __init__(self, surface: pygame.Surface | None = None, *, mode: str = "auto") -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; known: {', '.join(MODES)}")
        self.surface = surface if surface is not None else pygame.display.get_surface()
        if self.surface is None and mode != "window":
            raise ValueError("no Surface to draw on: open the display first or pass one")
        self.placer = Placer()
        self._fbo = self._background = None
        if mode == "auto":
            mode = self._pick()
        self.mode = mode
        if mode in ("window", "surface"):
            self._open_gl(mode)
        else:
            from bones.runtime.raster import Rasterizer

            self._raster = Rasterizer()

    def _pick(self) -> str:
        flags = 0 if self.surface is None else self.surface.get_flags()
        # an OpenGL display's surface holds no pixels of its own (a plain one, PREALLOC,
        # may carry the OPENGL flag too where SDL draws windows through OpenGL)
        if flags & pygame.OPENGL and not flags & pygame.PREALLOC:
            return "window"
        from bones.render.context import NoContextError, headless_context

        try:
            headless_context()
        except NoContextError:
            return "software"
        return "surface"

    def _open_gl(self, mode: str) -> None:
        from bones.render.slots import SlotPainter

        if mode == "window":
            from bones.render.context import window_context

            self.ctx = window_context()
        else:
            from bones.render.context import headless_context

            self.ctx = headless_context()
        self.painter = SlotPainter(self.ctx)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels of what is drawn on."""
        if self.mode == "window":
            return tuple(pygame.display.get_window_size())
        return self.surface.get_size()


    def draw(self, characters: Sequence[Character] | Iterable[Character], *,
             background: tuple[float, ...] | None = None) -> None:
        """Draw the characters as they are posed now (after their ``update``).

        background: RGB(A) 0..1 to clear to first; None draws over what the Surface shows
        (in ``"window"`` mode, over what the window's framebuffer holds).
        """
        self.draw_frame(self.placer.gather(characters, y_down=True), background=background)

    def draw_frame(self, frame: SlotFrame, *, background: tuple[float, ...] | None = None
                   ) -> None:
        """Draw a frame's geometry (pixel coordinates, y down), over `background` as in
        :meth:`draw`."""
        if self.mode == "window":
            self._draw_window(frame, background)
        elif self.mode == "surface":
            self._draw_surface(frame, background)
        else:
            if background is not None:
                self.surface.fill(_rgb255(background))
            self._raster.draw(frame, self.surface)

    def _draw_window(self, frame: SlotFrame, background: tuple[float, ...] | None) -> None:
        w, h = self.size
        screen = self.ctx.screen
        screen.use()
        self.ctx.viewport = (0, 0, w, h)
        if background is not None:
            screen.clear(*_rgba(background))
        self.painter.draw(frame, pixel_matrix(w, h, y_down=True))

    def _target(self) -> Any:
        """The off-screen framebuffer of the Surface's size (remade when it changes)."""
        size = self.surface.get_size()
        if self._fbo is None or self._fbo.size != size:
            if self._fbo is not None:
                self._fbo.color_attachments[0].release()
                self._fbo.release()
            self._fbo = self.ctx.framebuffer(self.ctx.texture(size, 4))
        return self._fbo

    def _draw_surface(self, frame: SlotFrame, background: tuple[float, ...] | None) -> None:
        fbo = self._target()
        w, h = fbo.size
        alpha = bool(self.surface.get_flags() & pygame.SRCALPHA)
        fbo.use()
        self.ctx.viewport = (0, 0, w, h)
        if background is not None:
            fbo.clear(*_rgba(background))
        else:               # the Surface's picture, top row first into the texture's row 0
            fbo.color_attachments[0].write(pygame.image.tobytes(self.surface, "RGBA"))
            if alpha:
                _premultiply(fbo)
        # row 0 of the framebuffer is the Surface's top row: y down maps to clip -y
        self.painter.draw(frame, pixel_matrix(w, h, y_down=False))
        if alpha:
            rgba = np.frombuffer(fbo.read(components=4), np.uint8).reshape(h, w, 4)
            image = pygame.image.frombuffer(_unpremultiplied(rgba).tobytes(), (w, h), "RGBA")
            self.surface.fill((0, 0, 0, 0))
            self.surface.blit(image, (0, 0), special_flags=pygame.BLEND_RGBA_ADD)
        else:
            self.surface.blit(pygame.image.frombuffer(fbo.read(components=3), (w, h), "RGB"),
                              (0, 0))

    def release(self) -> None:
        """Free the GL objects made here (not the context)."""
        if self.mode in ("window", "surface"):
            self.painter.release()
            if self._fbo is not None:
                self._fbo.color_attachments[0].release()
                self._fbo.release()
                self._fbo = None


def _rgba(color: tuple[float, ...]) -> tuple[float, float, float, float]:
    c = tuple(float(v) for v in color)
    return (*c[:3], c[3] if len(c) > 3 else 1.0)


def _rgb255(color: tuple[float, ...]) -> tuple[int, ...]:
    return tuple(round(255 * min(max(v, 0.0), 1.0)) for v in _rgba(color))


def _premultiply(fbo: Any) -> None:
    """Premultiply the straight-alpha picture just written into the framebuffer's texture."""
    w, h = fbo.size
    rgba = np.frombuffer(fbo.read(components=4), np.uint8).reshape(h, w, 4).astype(np.uint16)
    rgba[..., :3] = (rgba[..., :3] * rgba[..., 3:] + 127) // 255
    fbo.color_attachments[0].write(rgba.astype(np.uint8).tobytes())


def _unpremultiplied(rgba: np.ndarray) -> np.ndarray:
    """Straight-alpha colours (H, W, 4) uint8 of premultiplied ones (0 where alpha is 0)."""
    a = rgba[..., 3:].astype(np.uint32)
    rgb = np.where(a > 0, (rgba[..., :3] * 255 + a // 2) // np.maximum(a, 1), 0)
    return np.concatenate([np.minimum(rgb, 255).astype(np.uint8), rgba[..., 3:]], axis=-1)
