"""Drawing slot draw lists: textured, tinted triangles in draw order with blend modes.

A frame's geometry is gathered in a :class:`SlotFrame` (plain NumPy, no OpenGL): each
:class:`bones.skin.slot_geometry.DrawList` added with its own 2×3 placement (a character's
position, scale and flip) lands in one interleaved vertex array and one index array, and
its batches become :class:`Run` s of (first index, index count, texture, blend mode),
neighbouring runs of the same texture and mode merged, so a crowd sharing one atlas page is
one draw call. :class:`SlotPainter` draws a frame with moderngl (``bones render`` and the
pygame-ce back-end); the arcade and pyglet back-ends draw the same frame through their own
GL wrappers with :data:`VERTEX_SHADER`, :data:`FRAGMENT_SHADER` and :data:`BLEND_FUNCS`.

Colours: the fragment shader computes premultiplied colour. A texel ``t`` (premultiplied
first where its page is not) is tinted by the vertex's light colour ``L`` (RGBA, straight
alpha) and dark colour ``D`` (RGB) as two-colour tint defines it: a texel of colour ``c``
becomes ``D + (L - D) c`` (white texels take L, black ones D), with alpha ``t.a · L.a``;
without a dark colour (D = 0) that is the ordinary tint ``L · c``. Blend modes on
premultiplied colour ``s`` over the framebuffer ``d``:

- normal: ``s + d (1 - s.a)``
- additive: ``s + d``
- multiply: ``s · d + d (1 - s.a)`` (``d · lerp(1, c, a)``)
- screen: ``s + d (1 - s)``

and alpha always ``s.a + d.a (1 - s.a)``. An attachment whose page has no picture (a missing
atlas PNG) is drawn with white texels: its slot colours only.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Floats per vertex of a frame: x, y, u, v, light RGBA, dark RGB.
VERTEX_FLOATS = 11
#: The vertex layout in moderngl's / arcade's notation and its attribute names.
VERTEX_FORMAT = "2f 2f 4f 3f"
VERTEX_ATTRIBUTES = ("in_pos", "in_uv", "in_light", "in_dark")

BLEND_MODES = ("normal", "additive", "multiply", "screen")

# OpenGL blend factors (the numbers of the GL headers, so every back-end can use them).
_ZERO, _ONE = 0, 1
_SRC_COLOR, _ONE_MINUS_SRC_COLOR = 0x0300, 0x0301
_SRC_ALPHA, _ONE_MINUS_SRC_ALPHA = 0x0302, 0x0303
_DST_COLOR = 0x0306

#: Blend mode -> (source RGB, destination RGB, source alpha, destination alpha) factors for
#: premultiplied fragment colour (glBlendFuncSeparate's arguments).
BLEND_FUNCS: dict[str, tuple[int, int, int, int]] = {
    "normal": (_ONE, _ONE_MINUS_SRC_ALPHA, _ONE, _ONE_MINUS_SRC_ALPHA),
    "additive": (_ONE, _ONE, _ONE, _ONE_MINUS_SRC_ALPHA),
    "multiply": (_DST_COLOR, _ONE_MINUS_SRC_ALPHA, _ONE, _ONE_MINUS_SRC_ALPHA),
    "screen": (_ONE, _ONE_MINUS_SRC_COLOR, _ONE, _ONE_MINUS_SRC_ALPHA),
}

VERTEX_SHADER = """
#version 330
uniform mat4 mvp;
in vec2 in_pos;
in vec2 in_uv;
in vec4 in_light;
in vec3 in_dark;
out vec2 v_uv;
out vec4 v_light;
out vec3 v_dark;
void main() {
    gl_Position = mvp * vec4(in_pos, 0.0, 1.0);
    v_uv = in_uv;
    v_light = in_light;
    v_dark = in_dark;
}
"""

FRAGMENT_SHADER = """
#version 330
uniform sampler2D page;
uniform bool premultiplied;
in vec2 v_uv;
in vec4 v_light;
in vec3 v_dark;
out vec4 f_color;
void main() {
    vec4 t = texture(page, v_uv);
    vec3 c = premultiplied ? t.rgb : t.rgb * t.a;
    f_color = vec4((v_dark * (t.a - c) + v_light.rgb * c) * v_light.a, t.a * v_light.a);
}
"""


def pixel_matrix(width: float, height: float, *, y_down: bool = True) -> NDArray[np.float64]:
    """The 4×4 matrix (row-major) from pixel coordinates of a `width` × `height` target to
    OpenGL clip space: x right from the left edge, y down from the top edge (`y_down`, as
    pygame's surfaces) or up from the bottom (arcade, pyglet)."""
    m = np.eye(4)
    m[0, 0], m[0, 3] = 2.0 / width, -1.0
    m[1, 1], m[1, 3] = (-2.0 / height, 1.0) if y_down else (2.0 / height, -1.0)
    return m


@dataclass(frozen=True)
class Run:
    """Indices ``first .. first + count`` of a frame drawn with one texture and blend mode:
    texture is an index into :attr:`SlotFrame.pages` (None: untextured, white texels)."""

    first: int
    count: int
    texture: int | None
    blend: str


@dataclass(frozen=True)
class Page:
    """One atlas page a frame draws from: its picture (H, W, 4) uint8 RGBA top row first,
    or None where the file is missing; whether its colours are premultiplied; its filter
    (``"nearest"`` or ``"linear"``)."""

    key: tuple[int, int]
    pixels: NDArray[np.uint8] | None
    premultiplied: bool
    nearest: bool


def page_pixels(page: Any, folder: str | os.PathLike | None = None,
                allow_paths: tuple[str | os.PathLike, ...] = ()) -> NDArray[np.uint8] | None:
    """An atlas page's picture as (H, W, 4) uint8 RGBA, top row first, decoded through the
    allow-list of :func:`bones.io.gltf.images.decode` (PNG, JPEG, WebP); None, with a
    warning, where the file is missing, lies outside `folder` (and `allow_paths`: an
    absolute path, one climbing out, or links leading out) or does not decode (its
    attachments then draw untextured); None where ``page.image_path`` is empty (no image).
    ``page.image_path`` is taken from `folder`, the asset's folder; with no folder (an atlas
    built in memory) it is read as given."""
    from bones.errors import FormatError
    from bones.io.files import read_regular, resolve_reference
    from bones.io.gltf.images import decode

    path = os.fspath(page.image_path)
    if not path:
        return None
    try:
        if folder is not None:
            path = os.fspath(resolve_reference(path, folder, allow_paths))
        return decode(read_regular(path, follow_links=True), None,
                      f"atlas page {page.name!r}", path)
    except (FormatError, OSError) as e:
        warnings.warn(f"atlas page {page.name!r}: {e}; drawn untextured", stacklevel=2)
        return None


class PageCache:
    """Atlas pages decoded once each, by (id of the atlas, page index), keeping the atlases
    alive so that their ids stay theirs."""

    def __init__(self) -> None:
        self._pages: dict[tuple[int, int], Page] = {}
        self._atlases: dict[int, Any] = {}

    def page(self, atlas: Any, index: int, folder: str | os.PathLike | None = None) -> Page:
        key = (id(atlas), int(index))
        found = self._pages.get(key)
        if found is None:
            p = atlas.pages[index]
            self._atlases[id(atlas)] = atlas
            found = self._pages[key] = Page(
                key, page_pixels(p, folder), bool(getattr(p, "premultiplied", False)),
                "nearest" in str(getattr(p, "filter", "linear")).lower())
        return found


class SlotFrame:
    """The geometry of one frame: every draw list added, placed and in the order added
    (the first drawn under the later ones), in one vertex array and one index array.

    :attr:`vertices` (N, :data:`VERTEX_FLOATS`) float32, :attr:`indices` (M,) uint32,
    :attr:`runs` the draw calls in order, :attr:`pages` the atlas pages the runs' textures
    index. The buffers are kept between frames (:meth:`clear` empties the frame without
    freeing them), so a steady crowd allocates nothing per frame.
    """

    def __init__(self, pages: PageCache | None = None) -> None:
        self.page_cache = pages or PageCache()
        self._vertices = np.empty((1024, VERTEX_FLOATS), np.float32)
        self._indices = np.empty(4096, np.uint32)
        self.clear()

    def clear(self) -> None:
        """Empty the frame (keeping its buffers)."""
        self.n_vertices = self.n_indices = 0
        self.runs: list[Run] = []
        self.pages: list[Page] = []
        self._page_slot: dict[tuple[int, int], int] = {}

    @property
    def vertices(self) -> NDArray[np.float32]:
        """The frame's vertices (N, :data:`VERTEX_FLOATS`): a view of the kept buffer."""
        return self._vertices[:self.n_vertices]

    @property
    def indices(self) -> NDArray[np.uint32]:
        """The frame's triangle vertex indices (M,), three per triangle, in draw order."""
        return self._indices[:self.n_indices]

    def _reserve(self, vertices: int, indices: int) -> None:
        need_v, need_i = self.n_vertices + vertices, self.n_indices + indices
        if need_v > len(self._vertices):
            grown = np.empty((max(need_v, 2 * len(self._vertices)), VERTEX_FLOATS), np.float32)
            grown[:self.n_vertices] = self.vertices
            self._vertices = grown
        if need_i > len(self._indices):
            grown_i = np.empty(max(need_i, 2 * len(self._indices)), np.uint32)
            grown_i[:self.n_indices] = self.indices
            self._indices = grown_i

    def _texture(self, atlas: Any, page: Any, folder: str | os.PathLike | None) -> int | None:
        if atlas is None or page is None or int(page) < 0:
            return None
        key = (id(atlas), int(page))
        slot = self._page_slot.get(key)
        if slot is None:
            slot = self._page_slot[key] = len(self.pages)
            self.pages.append(self.page_cache.page(atlas, int(page), folder))
        return slot

    def add(self, draw_list: Any, atlas: Any = None, transform: NDArray | None = None, *,
            folder: str | os.PathLike | None = None) -> None:
        """Append a :class:`bones.skin.slot_geometry.DrawList` drawn with `atlas`'s pages
        (its batches' page -1: untextured), its positions mapped by `transform` (2, 3)
        (x' = A · (x, y, 1); None: as they are). Relative page image paths are read from
        `folder`."""
        pos = np.asarray(draw_list.positions)
        n, m = len(pos), len(draw_list.indices)
        self._reserve(n, m)
        v = self._vertices[self.n_vertices:self.n_vertices + n]
        if transform is None:
            v[:, 0:2] = pos
        else:
            a = np.asarray(transform, dtype=np.float64)
            v[:, 0] = pos[:, 0] * a[0, 0] + pos[:, 1] * a[0, 1] + a[0, 2]
            v[:, 1] = pos[:, 0] * a[1, 0] + pos[:, 1] * a[1, 1] + a[1, 2]
        v[:, 2:4] = draw_list.uv
        v[:, 4:8] = draw_list.colors
        v[:, 8:11] = draw_list.dark
        first = self.n_indices
        np.add(draw_list.indices, self.n_vertices, out=self._indices[first:first + m],
               casting="unsafe")
        self.n_vertices += n
        self.n_indices += m
        for b in draw_list.batches:
            self.add_run(first + b.first_index, b.count, self._texture(atlas, b.page, folder),
                         b.blend)

    def add_many(self, draw_list: Any, positions: NDArray, atlas: Any = None, *,
                 folder: str | os.PathLike | None = None) -> None:
        """Append C copies of one draw list, each at its own positions (C, N, 2), already
        placed: a crowd showing the same attachments, colours and draw order in different
        poses and places, in the order given."""
        c, n = positions.shape[:2]
        idx = np.asarray(draw_list.indices)
        m = len(idx)
        self._reserve(c * n, c * m)
        v = self._vertices[self.n_vertices:self.n_vertices + c * n].reshape(c, n, VERTEX_FLOATS)
        v[..., 0:2] = positions
        v[..., 2:4] = draw_list.uv
        v[..., 4:8] = draw_list.colors
        v[..., 8:11] = draw_list.dark
        first = self.n_indices
        out = self._indices[first:first + c * m].reshape(c, m)
        np.add(idx[None, :], (self.n_vertices + n * np.arange(c, dtype=np.int64))[:, None],
               out=out, casting="unsafe")
        self.n_vertices += c * n
        self.n_indices += c * m
        batches = [(b.first_index, b.count, self._texture(atlas, b.page, folder), b.blend)
                   for b in draw_list.batches]
        for k in range(c):
            for start, count, texture, blend in batches:
                self.add_run(first + k * m + start, count, texture, blend)

    def add_triangles(self, positions: NDArray, colors: NDArray, triangles: NDArray) -> None:
        """Append untextured triangles: positions (V, 2) already placed, colours (V, 4)
        RGBA straight alpha, triangles (T, 3) vertex ids, drawn in normal blending."""
        n, m = len(positions), int(np.size(triangles))
        self._reserve(n, m)
        v = self._vertices[self.n_vertices:self.n_vertices + n]
        v[:, 0:2] = positions
        v[:, 2:4] = 0.5
        v[:, 4:8] = colors
        v[:, 8:11] = 0.0
        first = self.n_indices
        np.add(np.asarray(triangles).reshape(-1), self.n_vertices,
               out=self._indices[first:first + m], casting="unsafe")
        self.n_vertices += n
        self.n_indices += m
        self.add_run(first, m, None, "normal")

    def add_run(self, first: int, count: int, texture: int | None, blend: str) -> None:
        """Draw indices first .. first + count with a texture and blend mode, merged into
        the last run where that one ends at `first` with the same texture and mode."""
        if blend not in BLEND_FUNCS:
            raise ValueError(f"unknown blend mode {blend!r}; known: {', '.join(BLEND_MODES)}")
        if count <= 0:
            return
        last = self.runs[-1] if self.runs else None
        if (last is not None and last.texture == texture and last.blend == blend
                and last.first + last.count == first):
            self.runs[-1] = Run(last.first, last.count + count, texture, blend)
        else:
            self.runs.append(Run(first, count, texture, blend))


_WHITE = np.full((1, 1, 4), 255, np.uint8)


def texture_source(page: Page | None) -> tuple[tuple[int, int] | None, NDArray[np.uint8], bool]:
    """What a back-end makes a texture of for a run's page: (the key to keep it under, its
    pixels (H, W, 4) uint8 top row first, nearest filtering). A page without a picture and
    untextured runs share key None and one white texel."""
    if page is None or page.pixels is None:
        return None, _WHITE, False
    return page.key, np.ascontiguousarray(page.pixels), page.nearest


def premultiplied(page: Page | None) -> bool:
    """Whether a run's texels are premultiplied (the shader's ``premultiplied``)."""
    return page is not None and page.pixels is not None and page.premultiplied


class SlotPainter:
    """Draws :class:`SlotFrame` s with moderngl into the framebuffer in use.

    ctx: a moderngl context (a window's, or :func:`bones.render.headless_context`). One
    vertex buffer and one index buffer are written per frame; each run is one draw call.
    Textures are made once per atlas page and kept.
    """

    def __init__(self, ctx: Any) -> None:
        self.ctx = ctx
        self.program = ctx.program(vertex_shader=VERTEX_SHADER, fragment_shader=FRAGMENT_SHADER)
        self._vbo = ctx.buffer(reserve=VERTEX_FLOATS * 4 * 1024, dynamic=True)
        self._ibo = ctx.buffer(reserve=4 * 4096, dynamic=True)
        self._vao = self._vertex_array()
        self._textures: dict[tuple[int, int] | None, Any] = {}

    def _vertex_array(self) -> Any:
        return self.ctx.vertex_array(self.program, [(self._vbo, VERTEX_FORMAT,
                                                     *VERTEX_ATTRIBUTES)],
                                     index_buffer=self._ibo, index_element_size=4)

    def _texture(self, page: Page | None) -> Any:
        import moderngl

        key, pixels, nearest = texture_source(page)
        tex = self._textures.get(key)
        if tex is None:
            tex = self.ctx.texture((pixels.shape[1], pixels.shape[0]), 4, pixels.tobytes())
            f = moderngl.NEAREST if nearest else moderngl.LINEAR
            tex.filter = (f, f)
            tex.repeat_x = tex.repeat_y = False
            self._textures[key] = tex
        return tex

    def _upload(self, frame: SlotFrame) -> None:
        v, i = frame.vertices, frame.indices
        grown = False
        if v.nbytes > self._vbo.size:
            self._vbo.orphan(max(v.nbytes, 2 * self._vbo.size))
            grown = True
        if i.nbytes > self._ibo.size:
            self._ibo.orphan(max(i.nbytes, 2 * self._ibo.size))
            grown = True
        if grown:           # a vertex array keeps the buffers' sizes it was made with
            self._vao.release()
            self._vao = self._vertex_array()
        self._vbo.write(v)
        self._ibo.write(i)

    def draw(self, frame: SlotFrame, mvp: NDArray) -> None:
        """Draw the frame's runs in order with the 4×4 matrix `mvp` (row-major, world or
        pixel coordinates to clip space), blending as the runs say; the blend state is
        left as normal premultiplied blending."""
        import moderngl

        if not frame.runs:
            return
        self._upload(frame)
        self.program["mvp"].write(np.asarray(mvp, dtype=np.float32).T.tobytes())
        self.program["page"].value = 0
        ctx = self.ctx
        ctx.enable(moderngl.BLEND)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        shown = None
        for run in frame.runs:
            page = None if run.texture is None else frame.pages[run.texture]
            self._texture(page).use(0)
            pm = premultiplied(page)
            if pm is not shown:
                self.program["premultiplied"].value = shown = pm
            ctx.blend_func = BLEND_FUNCS[run.blend]
            self._vao.render(moderngl.TRIANGLES, vertices=run.count, first=run.first)
        ctx.blend_func = BLEND_FUNCS["normal"]

    def release(self) -> None:
        """Free the painter's GL objects (not the context)."""
        for tex in self._textures.values():
            tex.release()
        self._textures.clear()
        for obj in (self._vao, self._vbo, self._ibo, self.program):
            obj.release()
