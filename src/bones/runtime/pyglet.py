"""Drawing characters in a pyglet 2 window: a pyglet :class:`ShaderProgram` of the slot
shaders, pyglet buffer objects and a vertex array, one draw call per run.

``renderer = bones.runtime.pyglet.Renderer()`` (with the window's context current); in
``on_draw``, after ``window.clear()``: ``renderer.draw(characters)``. Characters stand in
pyglet's pixel coordinates (x right, y up from the bottom-left corner). Every character of
a frame is in one vertex buffer (:class:`bones.render.slots.SlotFrame`), drawn one
``glDrawElements`` per run of one atlas page and blend mode, with the two-colour tint and
blend modes of :mod:`bones.render.slots`. Headless: ``pyglet.options["headless"] = True``
(EGL) before making the window.
"""

from __future__ import annotations

import ctypes
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

try:
    import pyglet
    from pyglet import gl
    from pyglet.graphics.shader import Shader, ShaderProgram
    from pyglet.graphics.vertexarray import VertexArray
    from pyglet.graphics.vertexbuffer import BufferObject
except ImportError as e:  # the optional extra
    raise ImportError('bones.runtime.pyglet needs pyglet 2: pip install "bones[runtime]"'
                      ) from e

from bones.render.slots import (
    BLEND_FUNCS,
    FRAGMENT_SHADER,
    VERTEX_ATTRIBUTES,
    VERTEX_FLOATS,
    VERTEX_SHADER,
    Page,
    pixel_matrix,
    premultiplied,
    texture_source,
)
from bones.runtime.character import Character
from bones.runtime.crowd import Placer

#: Floats of each attribute, in VERTEX_ATTRIBUTES' order.
_WIDTHS = (2, 2, 4, 3)


class Renderer:
    """Draws :class:`bones.runtime.Character` s into the current pyglet window."""

    def __init__(self) -> None:
        self.placer = Placer()
        self.program = ShaderProgram(Shader(VERTEX_SHADER, "vertex"),
                                     Shader(FRAGMENT_SHADER, "fragment"))
        self._vbo = BufferObject(VERTEX_FLOATS * 4 * 1024)
        self._ibo = BufferObject(4 * 4096)
        self._vao = VertexArray()
        self._textures: dict[tuple[int, int] | None, Any] = {}
        stride, offset = VERTEX_FLOATS * 4, 0
        with self._vao:
            self._vbo.bind()
            for name, width in zip(VERTEX_ATTRIBUTES, _WIDTHS, strict=True):
                loc = self.program.attributes[name]["location"]
                gl.glEnableVertexAttribArray(loc)
                gl.glVertexAttribPointer(loc, width, gl.GL_FLOAT, gl.GL_FALSE, stride, offset)
                offset += 4 * width
            self._ibo.bind_to_index_buffer()

    def _texture(self, page: Page | None) -> Any:
        key, pixels, nearest = texture_source(page)
        tex = self._textures.get(key)
        if tex is None:
            h, w = pixels.shape[:2]
            # rows as given: the top row becomes texel row 0, where v = 0 samples
            tex = pyglet.image.ImageData(w, h, "RGBA", pixels.tobytes(), pitch=4 * w
                                         ).get_texture()
            f = gl.GL_NEAREST if nearest else gl.GL_LINEAR
            gl.glBindTexture(tex.target, tex.id)
            for param, value in ((gl.GL_TEXTURE_MIN_FILTER, f), (gl.GL_TEXTURE_MAG_FILTER, f),
                                 (gl.GL_TEXTURE_WRAP_S, gl.GL_CLAMP_TO_EDGE),
                                 (gl.GL_TEXTURE_WRAP_T, gl.GL_CLAMP_TO_EDGE)):
                gl.glTexParameteri(tex.target, param, value)
            self._textures[key] = tex
        return tex


    def _upload(self, buffer: BufferObject, data: NDArray) -> None:
        if data.nbytes > buffer.size:
            buffer.size = max(data.nbytes, 2 * buffer.size)
        buffer.bind()
        gl.glBufferData(gl.GL_ARRAY_BUFFER, buffer.size, None, buffer.usage)
        gl.glBufferSubData(gl.GL_ARRAY_BUFFER, 0, data.nbytes, data.ctypes.data)

    def draw(self, characters: Iterable[Character], mvp: NDArray | None = None) -> None:
        """Draw the characters as posed now. mvp: the 4×4 matrix (row-major) from their
        pixel coordinates to clip space (default: the viewport's pixels, y up)."""
        frame = self.placer.gather(characters, y_down=False)
        if not frame.runs:
            return
        if mvp is None:
            view = (gl.GLint * 4)()
            gl.glGetIntegerv(gl.GL_VIEWPORT, view)
            mvp = pixel_matrix(view[2], view[3], y_down=False)
        self._upload(self._vbo, np.ascontiguousarray(frame.vertices))
        self._upload(self._ibo, np.ascontiguousarray(frame.indices))
        program = self.program
        program.use()
        program["mvp"] = tuple(np.asarray(mvp, np.float64).T.reshape(-1))
        program["page"] = 0
        gl.glEnable(gl.GL_BLEND)
        gl.glActiveTexture(gl.GL_TEXTURE0)
        self._vao.bind()
        for run in frame.runs:
            page = None if run.texture is None else frame.pages[run.texture]
            tex = self._texture(page)
            gl.glBindTexture(tex.target, tex.id)
            program["premultiplied"] = premultiplied(page)
            gl.glBlendFuncSeparate(*BLEND_FUNCS[run.blend])
            gl.glDrawElements(gl.GL_TRIANGLES, run.count, gl.GL_UNSIGNED_INT,
                              ctypes.c_void_p(4 * run.first))
        self._vao.unbind()
        program.stop()
        gl.glBlendFunc(gl.GL_SRC_ALPHA, gl.GL_ONE_MINUS_SRC_ALPHA)   # pyglet's default
