"""A :class:`bones.Skin` on the GPU: static vertex buffers, its material's textures, the
morph target deltas and the bone palette texture.

Per vertex: rest position, normal, uv, colour, and up to 8 (bone id, weight) pairs. A vertex
with more than 8 influences keeps its 8 heaviest, renormalised; :meth:`Renderer.draw_skin`
with ``gpu=False`` deforms on the CPU instead (exact for any count). Morph targets are float
textures the vertex shader reads by vertex id, kept sparse: per vertex its run of entries,
per entry the position (and normal) delta and its target, and the targets' weights.
"""

from __future__ import annotations

from typing import Any

import moderngl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.skin.dualquat import embed_2d
from bones.skin.weights import sort_influences

#: Bone influences per vertex the GPU path takes.
MAX_INFLUENCES = 8

#: The colour of a mesh with no material, neither vertex colours nor a texture (textured
#: ones: white).
DEFAULT_COLOR = (0.8, 0.8, 0.8, 1.0)

#: Width in texels of the morph delta texture (rows of it hold consecutive texels).
MORPH_TEXTURE_WIDTH = 4096


def influences(bone_ids: Any, weights: Any, k: int = MAX_INFLUENCES
               ) -> tuple[NDArray[np.int32], NDArray[np.float32]]:
    """The `k` heaviest (bone id, weight) pairs of each vertex, padded with (0, 0) and
    renormalised to sum to 1: ids (V, k) int32, weights (V, k) float32. Input ids (V, K) are
    padded with -1."""
    ids, w = sort_influences(bone_ids, weights)
    ids, w = ids[:, :k], np.where(ids[:, :k] >= 0, w[:, :k], 0.0)
    pad = k - ids.shape[1]
    ids = np.pad(np.maximum(ids, 0), ((0, 0), (0, pad)))
    w = np.pad(w, ((0, 0), (0, pad)))
    total = w.sum(axis=1, keepdims=True)
    w = np.where(total > 0, w / np.where(total > 0, total, 1.0), 0.0)
    return ids.astype(np.int32), w.astype(np.float32)


def palette(world: NDArray[np.float64], inverse_bind: NDArray[np.float64]
            ) -> NDArray[np.float32]:
    """Skinning matrices world · inverse_bind as 4×4 (J, 4, 4) float32; 2D (J, 3, 3) ones are
    embedded with z passed through."""
    m = world @ inverse_bind
    return (embed_2d(m) if m.shape[-1] == 3 else m).astype(np.float32)


def vertex_normals(positions: NDArray, triangles: NDArray) -> NDArray[np.float64]:
    """Unit vertex normals (V, 3) of a 3D mesh: the area-weighted sum of the normals of the
    triangles (T, 3) around each vertex (counter-clockwise faces point out); (0, 0, 0) for a
    vertex on no triangle of any area."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    face = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    n = np.zeros_like(p)
    for corner in range(3):
        np.add.at(n, t[:, corner], face)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def with_normals(skin: Any) -> Any:
    """The skin itself, or for a 3D skin with triangles and no normals, a copy with
    :func:`vertex_normals` at bind time (so that it can be lit)."""
    tri = getattr(skin, "triangles", None)
    if (getattr(skin, "normals", None) is not None or tri is None or not len(tri)
            or np.asarray(skin.positions).shape[1] != 3):
        return skin
    return skin.replace(normals=vertex_normals(skin.positions, tri))


def pad3(points: ArrayLike) -> NDArray[np.float32]:
    """Points (..., 2|3) as (N, 3) float32, z = 0 for 2D."""
    p = np.asarray(points, dtype=np.float32)
    if p.ndim == 0 or p.shape[-1] not in (2, 3):
        raise ValueError(f"points must have shape (..., 2|3), got {p.shape}")
    p = p.reshape(-1, p.shape[-1])
    if p.shape[1] == 2:
        p = np.concatenate([p, np.zeros((len(p), 1), np.float32)], axis=1)
    return p


class GpuMesh:
    """Vertex and index buffers of one skin, and its base-colour texture."""

    def __init__(self, ctx: moderngl.Context, program: moderngl.Program, skin: Any) -> None:
        self.ctx = ctx
        self.program = program
        pos = pad3(skin.positions)
        v = len(pos)
        self.n_vertices = v
        normals = getattr(skin, "normals", None)
        self.has_normals = normals is not None
        nrm = pad3(normals) if self.has_normals else np.zeros((v, 3), np.float32)
        uv = getattr(skin, "uv", None)
        uv = np.zeros((v, 2), np.float32) if uv is None else np.asarray(uv, np.float32)
        colors = getattr(skin, "colors", None)
        material = getattr(skin, "material", None)
        base = material.base_color_texture if material is not None else None
        texture = base.image if base is not None else getattr(skin, "texture", None)
        if colors is None:
            plain = ((1.0, 1.0, 1.0, 1.0) if texture is not None or material is not None
                     else DEFAULT_COLOR)
            col = np.broadcast_to(np.asarray(plain, np.float32), (v, 4))
        else:
            col = np.asarray(colors, np.float32)
            if col.shape[1] == 3:
                col = np.concatenate([col, np.ones((v, 1), np.float32)], axis=1)
        ids, w = influences(skin.bone_ids, skin.weights)
        self.n_bones = len(skin.inverse_bind)
        self.n_influences = int(np.asarray(skin.bone_ids).shape[1])
        self.gpu_ok = self.n_influences <= MAX_INFLUENCES
        self.inverse_bind = np.asarray(skin.inverse_bind, dtype=np.float64)
        floats = np.concatenate([pos, nrm, uv, col, w], axis=1).astype("f4")
        self._static = ctx.buffer(floats.tobytes())
        self._ids = ctx.buffer(ids.tobytes())
        self._dynamic = ctx.buffer(reserve=max(v * 24, 4), dynamic=True)
        tri = getattr(skin, "triangles", None)
        self.has_triangles = tri is not None and len(tri) > 0
        self._index = (ctx.buffer(np.asarray(tri, np.int32).tobytes())
                       if self.has_triangles else None)
        static = (self._static, "3f 3f 2f 4f 4f 4f", "in_pos", "in_normal", "in_uv",
                  "in_color", "in_weights0", "in_weights1")
        ids_fmt = (self._ids, "4i 4i", "in_joints0", "in_joints1")
        self._gpu_vao = ctx.vertex_array(program, [static, ids_fmt], self._index,
                                         index_element_size=4, skip_errors=True)
        cpu_static = (self._static, "12x 12x 2f 4f 4f 4f", "in_uv", "in_color", "in_weights0",
                      "in_weights1")
        self._cpu_vao = ctx.vertex_array(
            program, [(self._dynamic, "3f 3f", "in_pos", "in_normal"), cpu_static, ids_fmt],
            self._index, index_element_size=4, skip_errors=True)
        self._attributes = [static, ids_fmt]
        self._feedback: moderngl.VertexArray | None = None
        self.triangles = np.asarray(tri, np.int32) if self.has_triangles else None
        self.texture = None if texture is None else _image_texture(ctx, texture)
        glow = material.emissive_texture if material is not None else None
        self.emissive_texture = None if glow is None else _image_texture(ctx, glow.image)
        self.morphs = getattr(skin, "morphs", None)
        self._index_map = self._deltas = self._morph_weights = None
        self.morph_stride = 0
        if self.morphs is not None and len(self.morphs.names):
            self._index_map, self._deltas, self.morph_stride = _delta_textures(ctx,
                                                                               self.morphs)
            self._morph_weights = ctx.texture((len(self.morphs.names), 1), 1, dtype="f4")
            self._morph_weights.filter = moderngl.NEAREST, moderngl.NEAREST

    @property
    def n_targets(self) -> int:
        """Morph targets the mesh has (0 without morphs)."""
        return 0 if self._deltas is None else len(self.morphs.names)

    def bind_morphs(self, programs: tuple[moderngl.Program, ...],
                    weights: NDArray | None) -> None:
        """Upload morph target weights (T,) (None: the targets' default weights) and bind the
        index, delta and weight textures (units 6, 3 and 4) for the programs; a mesh without
        morphs, or ``weights`` False, binds none (positions come morphed from the CPU)."""
        on = self._deltas is not None and weights is not False
        if on:
            w = self.morphs.weights if weights is None else weights
            w = np.asarray(w, np.float32).reshape(self.n_targets)
            self._morph_weights.write(w.tobytes())
            self._deltas.use(3)
            self._morph_weights.use(4)
            self._index_map.use(6)
        for prog in programs:
            _uniform(prog, "morphed", on)
            if on:
                _uniform(prog, "morph_stride", self.morph_stride)
                _uniform(prog, "morph_index", 6)
                _uniform(prog, "morph_deltas", 3)
                _uniform(prog, "morph_weights", 4)

    def bind_palette(self, texture: moderngl.Texture | None, world: NDArray[np.float64]
                     ) -> moderngl.Texture:
        """Upload the skinning matrices of `world` (J, D+1, D+1) into `texture` (made or
        remade to fit) on unit 1; returns the texture to reuse next time."""
        if world.shape[0] != self.n_bones:
            raise ValueError(f"world has {world.shape[0]} bones, the skin's inverse bind "
                             f"matrices {self.n_bones}")
        m = palette(world, self.inverse_bind)
        if texture is None or texture.size != (4, self.n_bones):
            if texture is not None:
                texture.release()
            texture = self.ctx.texture((4, self.n_bones), 4, dtype="f4")
            texture.filter = moderngl.NEAREST, moderngl.NEAREST
        texture.write(np.ascontiguousarray(m.transpose(0, 2, 1)).tobytes())
        texture.use(1)
        self.program["palette"].value = 1
        return texture

    def draw(self, *, skinned: bool, positions: NDArray | None = None,
             normals: NDArray | None = None, order: NDArray | None = None) -> None:
        """Draw the triangles, skinned by the bound palette or at the given positions (V, D)
        and normals (V, 3). order: the triangles' drawing order (T,) (blending back to
        front); None keeps the mesh's own."""
        prog = self.program
        prog["skinned"].value = skinned
        prog["textured"].value = self.texture is not None
        _uniform(prog, "emissive_textured", self.emissive_texture is not None)
        if self.texture is not None:
            self.texture.use(2)
            prog["base_color"].value = 2
        if self.emissive_texture is not None:
            self.emissive_texture.use(5)
            prog["emissive_map"].value = 5
        if order is not None and self._index is not None:
            self._index.write(np.ascontiguousarray(self.triangles[order]).tobytes())
        if skinned:
            prog["influences"].value = min(self.n_influences, MAX_INFLUENCES)
            self._gpu_vao.render(moderngl.TRIANGLES)
            return
        p = pad3(np.asarray(positions).reshape(self.n_vertices, -1))
        n = (np.zeros_like(p) if normals is None
             else np.asarray(normals, np.float32).reshape(self.n_vertices, 3))
        self._dynamic.write(np.concatenate([p, n], axis=1).astype("f4").tobytes())
        self._cpu_vao.render(moderngl.TRIANGLES)

    def feedback(self, program: moderngl.Program) -> NDArray[np.float32]:
        """Clip-space positions (V, 4) of the vertices as the GPU skins them with the bound
        palette, captured by transform feedback from `program` (the mesh vertex shader
        built with ``varyings=["gl_Position"]``)."""
        if self._feedback is None:
            self._feedback = self.ctx.vertex_array(program, self._attributes,
                                                   skip_errors=True)
        program["skinned"].value = True
        program["influences"].value = min(self.n_influences, MAX_INFLUENCES)
        out = self.ctx.buffer(reserve=self.n_vertices * 16)
        self._feedback.transform(out, moderngl.POINTS, vertices=self.n_vertices)
        clip = np.frombuffer(out.read(), np.float32).reshape(self.n_vertices, 4).copy()
        out.release()
        return clip

    def release(self) -> None:
        for obj in (self._feedback, self._gpu_vao, self._cpu_vao, self._static, self._ids,
                    self._dynamic, self._index, self.texture, self.emissive_texture,
                    self._index_map, self._deltas, self._morph_weights):
            if obj is not None:
                obj.release()


def _uniform(prog: moderngl.Program, name: str, value: Any) -> None:
    """Set a uniform where the program uses it (GLSL drops unused ones)."""
    u = prog.get(name, None)
    if u is not None:
        u.value = value


def _image_texture(ctx: moderngl.Context, image: NDArray) -> moderngl.Texture:
    """An RGBA (H, W, 4) uint8 image as a mipmapped, repeating texture (row 0 at v = 0)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    tex = ctx.texture((img.shape[1], img.shape[0]), 4, img.tobytes())
    tex.build_mipmaps()
    tex.filter = moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR
    tex.repeat_x = tex.repeat_y = True
    return tex


def morph_texels(morphs: Any) -> tuple[NDArray[np.int32], NDArray[np.float32], int]:
    """The morph targets as the vertex shader reads them, sparse and ordered by vertex:
    per vertex (V, 2) int32 its first entry and its entry count; per entry, ``stride``
    texels (E·stride, 4) float32: the position delta with the entry's target id in w, and
    where the targets have normal deltas (stride 2) the normal delta; and the stride."""
    vertex = np.asarray(morphs.indices, np.int64)
    target = morphs.target_of_entries()
    order = np.lexsort((target, vertex))
    counts = np.bincount(vertex, minlength=morphs.vertex_count)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    index = np.stack([first, counts], 1).astype(np.int32)
    normals = getattr(morphs, "normals", None)
    stride = 1 if normals is None else 2
    texels = np.zeros((len(order), stride, 4), np.float32)
    texels[:, 0, :3] = pad3(np.asarray(morphs.positions)[order])
    texels[:, 0, 3] = target[order]
    if normals is not None:
        texels[:, 1, :3] = np.asarray(normals, np.float32)[order]
    return index, texels.reshape(-1, 4), stride


def _rows(ctx: moderngl.Context, data: NDArray, components: int, dtype: str
          ) -> moderngl.Texture:
    """Items (N, components) as a NEAREST texture of rows MORPH_TEXTURE_WIDTH wide."""
    width = MORPH_TEXTURE_WIDTH
    rows = max(1, -(-len(data) // width))
    full = np.zeros((rows * width, components), data.dtype)
    full[:len(data)] = data
    tex = ctx.texture((width, rows), components, full.tobytes(), dtype=dtype)
    tex.filter = moderngl.NEAREST, moderngl.NEAREST
    return tex


def _delta_textures(ctx: moderngl.Context, morphs: Any
                    ) -> tuple[moderngl.Texture, moderngl.Texture, int]:
    index, texels, stride = morph_texels(morphs)
    return _rows(ctx, index, 2, "i4"), _rows(ctx, texels, 4, "f4"), stride
