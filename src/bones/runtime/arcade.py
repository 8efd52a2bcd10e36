"""Drawing characters in an arcade 3 window, through arcade's own GL API (``window.ctx``:
its program, buffers, geometry and textures).

``renderer = bones.runtime.arcade.Renderer(window.ctx)``; in ``on_draw``, after
``self.clear()``: ``renderer.draw(characters)``. Characters stand in arcade's pixel
coordinates (x right, y up from the bottom-left corner); every character of a frame is in
one vertex buffer, one draw call per run of one atlas page and blend mode
(:class:`bones.render.slots.SlotFrame`), with the slot shaders, two-colour tint and blend
modes of :mod:`bones.render.slots`. Headless: ``ARCADE_HEADLESS=1`` (EGL) before importing
arcade.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

try:
    import arcade
    from arcade.gl import BufferDescription
except ImportError as e:  # the optional extra
    raise ImportError('bones.runtime.arcade needs arcade 3: pip install "bones[runtime]"'
                      ) from e

from bones.render.slots import (
    BLEND_FUNCS,
    FRAGMENT_SHADER,
    VERTEX_ATTRIBUTES,
    VERTEX_FLOATS,
    VERTEX_FORMAT,
    VERTEX_SHADER,
    Page,
    pixel_matrix,
    premultiplied,
    texture_source,
)
from bones.runtime.character import Character
from bones.runtime.crowd import Placer


class Renderer:
    """Draws :class:`bones.runtime.Character` s into arcade's active framebuffer.

    ctx: the window's :class:`arcade.ArcadeContext` (None: the current window's).
    """

    def __init__(self, ctx: Any = None) -> None:
        self.ctx = ctx if ctx is not None else arcade.get_window().ctx
        self.placer = Placer()
        self.program = self.ctx.program(vertex_shader=VERTEX_SHADER,
                                        fragment_shader=FRAGMENT_SHADER)
        self._vbo = self.ctx.buffer(reserve=VERTEX_FLOATS * 4 * 1024, usage="dynamic")
        self._ibo = self.ctx.buffer(reserve=4 * 4096, usage="dynamic")
        self._geometry = self._make_geometry()
        self._textures: dict[tuple[int, int] | None, Any] = {}

    def _make_geometry(self) -> Any:
        return self.ctx.geometry(
            [BufferDescription(self._vbo, VERTEX_FORMAT, list(VERTEX_ATTRIBUTES))],
            index_buffer=self._ibo, index_element_size=4, mode=self.ctx.TRIANGLES)

    def _texture(self, page: Page | None) -> Any:
        key, pixels, nearest = texture_source(page)
        tex = self._textures.get(key)
        if tex is None:
            f = self.ctx.NEAREST if nearest else self.ctx.LINEAR
            tex = self.ctx.texture((pixels.shape[1], pixels.shape[0]), components=4,
                                   data=pixels.tobytes(), filter=(f, f),
                                   wrap_x=self.ctx.CLAMP_TO_EDGE,
                                   wrap_y=self.ctx.CLAMP_TO_EDGE)
            self._textures[key] = tex
        return tex


    def draw(self, characters: Iterable[Character], mvp: NDArray | None = None) -> None:
        """Draw the characters as posed now. mvp: the 4×4 matrix (row-major) from their
        pixel coordinates to clip space (default: the viewport's pixels, y up)."""
        frame = self.placer.gather(characters, y_down=False)
        if not frame.runs:
            return
        if mvp is None:
            _, _, w, h = self.ctx.viewport
            mvp = pixel_matrix(w, h, y_down=False)
        v, i = frame.vertices, frame.indices
        if v.nbytes > self._vbo.size or i.nbytes > self._ibo.size:
            self._vbo.orphan(max(v.nbytes, 2 * self._vbo.size))
            self._ibo.orphan(max(i.nbytes, 2 * self._ibo.size))
            self._geometry = self._make_geometry()
        self._vbo.write(v.tobytes())
        self._ibo.write(i.tobytes())
        self.program["mvp"] = tuple(np.asarray(mvp, np.float64).T.reshape(-1))
        self.program["page"] = 0
        ctx = self.ctx
        ctx.enable(ctx.BLEND)
        previous = ctx.blend_func
        try:
            for run in frame.runs:
                page = None if run.texture is None else frame.pages[run.texture]
                self._texture(page).use(0)
                self.program["premultiplied"] = premultiplied(page)
                ctx.blend_func = BLEND_FUNCS[run.blend]
                self._geometry.render(self.program, first=run.first, vertices=run.count)
        finally:
            ctx.blend_func = previous
