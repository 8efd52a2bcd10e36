"""The renderer: draws bones, joints, names, grids and skinned meshes with moderngl.

One class for both uses:

- **In a window** (the puppet editor): create the window's GL context first (pygame-ce with
  ``pygame.OPENGL``), then ``ctx = moderngl.create_context()`` and ``r = Renderer(ctx)``. Each
  frame: ``r.begin(camera, size=window_size)``, the ``draw_*`` calls, then
  ``pygame.display.flip()``. It draws into ``ctx.screen``.
- **Headless**: ``r = Renderer.headless((width, height))`` opens an EGL context (Mesa's llvmpipe
  where there is no GPU) and an off-screen framebuffer; ``r.read()`` returns the picture.

Every ``draw_*`` takes world coordinates (2D points are drawn at z = 0) and colours as RGBA
floats in 0..1. Widths and sizes are in pixels.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import moderngl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.pose.fk import heads, tails
from bones.render import shaders
from bones.render.camera import Camera, Camera2D, OrbitCamera
from bones.render.context import headless_context
from bones.render.labels import LabelAtlas
from bones.render.limits import check_gl_size, check_size
from bones.render.mesh import GpuMesh, pad3, with_normals
from bones.render.shading import (
    back_to_front,
    blended,
    depths,
    material_of,
    set_material,
)
from bones.skeleton.skeleton import Skeleton

#: The tutorial's bone colours: red at the head, green at the tail; selected blue to yellow.
HEAD_COLOR = (1.0, 0.0, 0.0, 1.0)
TAIL_COLOR = (0.0, 1.0, 0.0, 1.0)
SELECTED_HEAD_COLOR = (0.0, 0.0, 1.0, 1.0)
SELECTED_TAIL_COLOR = (1.0, 1.0, 0.0, 1.0)
JOINT_COLOR = (1.0, 1.0, 1.0, 1.0)
#: The tutorial's joint fill polygons: blue.
JOINT_FILL_COLOR = (0.0, 0.0, 1.0, 1.0)
BACKGROUND = (0.0, 0.0, 0.0, 1.0)

_QUAD = np.array([[0, -1], [1, -1], [1, 1], [0, -1], [1, 1], [0, 1]], dtype="f4")
_SQUARE = np.array([[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], dtype="f4")
_UNIT = np.array([[0, 0], [1, 0], [1, 1], [0, 0], [1, 1], [0, 1]], dtype="f4")


def _colors(color: ArrayLike, n: int, what: str = "color") -> NDArray[np.float32]:
    """RGB or RGBA colours, one (3|4,) or per item (n, 3|4), as (n, 4) float32."""
    c = np.asarray(color, dtype=np.float32)
    if c.shape[-1:] not in ((3,), (4,)) or c.ndim > 2 or (c.ndim == 2 and len(c) != n):
        raise ValueError(f"{what} must be RGB(A) of shape (3|4,) or ({n}, 3|4), got {c.shape}")
    if c.shape[-1] == 3:
        c = np.concatenate([c, np.ones((*c.shape[:-1], 1), np.float32)], axis=-1)
    return np.ascontiguousarray(np.broadcast_to(c, (n, 4)))


class _Stream:
    """A growable dynamic vertex buffer with the vertex arrays bound to it."""

    def __init__(self, ctx: moderngl.Context, program: moderngl.Program, corners: np.ndarray,
                 layout: str, names: tuple[str, ...]) -> None:
        self.buffer = ctx.buffer(reserve=4096, dynamic=True)
        self.corners = ctx.buffer(corners.tobytes())
        self.vao = ctx.vertex_array(program, [(self.corners, "2f", "in_corner"),
                                              (self.buffer, layout + "/i", *names)])

    def draw(self, data: np.ndarray) -> None:
        raw = np.ascontiguousarray(data, dtype="f4")
        if not len(raw):
            return
        if raw.nbytes > self.buffer.size:
            self.buffer.orphan(max(raw.nbytes, 2 * self.buffer.size))
        self.buffer.write(raw.tobytes())
        self.vao.render(moderngl.TRIANGLES, vertices=6, instances=len(raw))

    def release(self) -> None:
        for obj in (self.vao, self.buffer, self.corners):
            obj.release()


class Renderer:
    """Draws into a window's framebuffer (``size`` None) or an off-screen one of ``size``.

    ctx: a moderngl context (a window's, or :func:`bones.render.headless_context`).
    size: (width, height) in pixels for an off-screen framebuffer; None draws into whatever
      framebuffer is the context's screen (a window).
    samples: multisampling of the off-screen framebuffer (0 for none; 4 smooths edges).
    """

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int] | None = None, *,
                 samples: int = 0) -> None:
        self.ctx = ctx
        self.matrix = np.eye(4)
        self.viewport = (1, 1)
        self.camera: Camera = Camera2D()
        self._fbo = self._resolve = None
        self._target: moderngl.Framebuffer = ctx.screen
        if size is not None:
            w, h = check_gl_size(size, ctx)
            self._fbo = self._framebuffer((w, h), samples)
            if samples:
                self._resolve = self._framebuffer((w, h), 0)
            self.viewport = (w, h)
        self._line = ctx.program(vertex_shader=shaders.LINE_VS, fragment_shader=shaders.COLOR_FS)
        self._point = ctx.program(vertex_shader=shaders.POINT_VS,
                                  fragment_shader=shaders.POINT_FS)
        self._text = ctx.program(vertex_shader=shaders.TEXT_VS, fragment_shader=shaders.TEXT_FS)
        self.mesh_program = ctx.program(vertex_shader=shaders.MESH_VS,
                                        fragment_shader=shaders.MESH_FS)
        self._feedback_program = ctx.program(vertex_shader=shaders.MESH_VS,
                                             varyings=["gl_Position"])
        self._lines = _Stream(ctx, self._line, _QUAD, "3f 3f 4f 4f",
                              ("in_a", "in_b", "in_ca", "in_cb"))
        self._points = _Stream(ctx, self._point, _SQUARE, "3f 4f 1f",
                               ("in_pos", "in_color", "in_size"))
        self._labels = _Stream(ctx, self._text, _UNIT, "3f 4f 4f",
                               ("in_anchor", "in_rect", "in_uv"))
        self._atlas = LabelAtlas(ctx)
        self._tri_buffer = ctx.buffer(reserve=4096, dynamic=True)
        self._tri_vao = ctx.vertex_array(self.mesh_program, [(self._tri_buffer, "3f 4f",
                                                              "in_pos", "in_color")],
                                         skip_errors=True)
        # id(skin) -> (the skin, the skin drawn: with normals made for lighting, its buffers)
        self._meshes: dict[int, tuple[Any, Any, GpuMesh]] = {}
        self._palette: moderngl.Texture | None = None
        self._slots: tuple[Any, Any] | None = None      # (SlotPainter, SlotFrame), on use

    @classmethod
    def headless(cls, size: tuple[int, int], *, samples: int = 0) -> Renderer:
        """A renderer with its own off-screen framebuffer on the shared EGL context. Raises
        :class:`bones.render.NoContextError` (saying what to install) where none opens."""
        return cls(headless_context(), size, samples=samples)

    def _framebuffer(self, size: tuple[int, int], samples: int) -> moderngl.Framebuffer:
        color = self.ctx.renderbuffer(size, 4, samples=samples)
        depth = self.ctx.depth_renderbuffer(size, samples=samples)
        return self.ctx.framebuffer(color, depth)

    @property
    def is3d(self) -> bool:
        """Whether the current camera is a 3D (orbit) one."""
        return isinstance(self.camera, OrbitCamera)

    @property
    def size(self) -> tuple[int, int]:
        """The (width, height) being drawn to."""
        return self.viewport

    # ------------------------------------------------------------------ frame
    def begin(self, camera: Camera, *, size: tuple[int, int] | None = None,
              background: ArrayLike | None = BACKGROUND) -> None:
        """Start a frame: bind the target, set the viewport and the camera, clear it.

        size: the window's (width, height) in pixels when drawing into a window (its current
        size after a resize); ignored for an off-screen renderer. background: RGB(A) to clear
        to, or None to keep what is there.
        """
        if self._fbo is not None:
            target = self._fbo
        else:
            target = self.ctx.screen
            self.viewport = check_size(size or target.size)
        target.use()
        self._target = target
        self.ctx.viewport = (0, 0, *self.viewport)
        w, h = self.viewport
        self.matrix = np.asarray(camera.matrix(w / h), dtype=np.float64)
        self.camera = camera
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE,
                               moderngl.ONE_MINUS_SRC_ALPHA)
        self.ctx.disable(moderngl.CULL_FACE)
        if background is not None:
            c = _colors(background, 1, "background")[0]
            target.clear(*(float(v) for v in c), depth=1.0)
        for prog in (self._line, self._point, self._text, self.mesh_program,
                     self._feedback_program):
            prog["mvp"].write(self.matrix.T.astype("f4").tobytes())
        for prog in (self._line, self._point, self._text):
            prog["viewport"].value = (float(w), float(h))

    def read(self) -> NDArray[np.uint8]:
        """The picture drawn so far, (height, width, 4) uint8 RGBA, top row first."""
        fbo = self._fbo if self._fbo is not None else self.ctx.screen
        if self._resolve is not None:
            self.ctx.copy_framebuffer(self._resolve, self._fbo)
            fbo = self._resolve
        w, h = self.viewport
        data = fbo.read(viewport=(0, 0, w, h), components=4, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(h, w, 4)[::-1].copy()

    def release(self) -> None:
        """Free the GL objects this renderer made (not the context); it draws no more."""
        for *_, mesh in self._meshes.values():
            mesh.release()
        self._meshes.clear()
        for fbo in (self._fbo, self._resolve):
            if fbo is not None:
                for att in (*fbo.color_attachments, fbo.depth_attachment):
                    att.release()
                fbo.release()
        self._fbo = self._resolve = None
        if self._slots is not None:
            self._slots[0].release()
            self._slots = None
        for stream in (self._lines, self._points, self._labels):
            stream.release()
        self._atlas.release()
        for obj in (self._tri_vao, self._tri_buffer, self._palette, self._line, self._point,
                    self._text, self.mesh_program, self._feedback_program):
            if obj is not None:
                obj.release()
        self._palette = None

    def _overlay(self) -> None:
        """Gizmos (lines, points, labels) draw over everything: no depth test."""
        self.ctx.disable(moderngl.DEPTH_TEST)

    # ---------------------------------------------------------------- gizmos
    def draw_lines(self, a: ArrayLike, b: ArrayLike, color_a: ArrayLike = HEAD_COLOR,
                   color_b: ArrayLike | None = None, width: float = 2.0) -> None:
        """Segments from points a (N, 2|3) to b (N, 2|3), colours blended from color_a at a to
        color_b at b (one RGB(A) or one per segment; color_b defaults to color_a)."""
        pa, pb = pad3(a), pad3(b)
        if pa.shape != pb.shape:
            raise ValueError(f"line ends a and b differ in shape: {pa.shape} and {pb.shape}")
        n = len(pa)
        ca = _colors(color_a, n, "color_a")
        cb = ca if color_b is None else _colors(color_b, n, "color_b")
        self._overlay()
        self._line["width"].value = float(width)
        self._lines.draw(np.concatenate([pa, pb, ca, cb], axis=1))

    def draw_points(self, points: ArrayLike, color: ArrayLike = JOINT_COLOR,
                    size: float | ArrayLike = 6.0) -> None:
        """Round dots of `size` pixels across at points (N, 2|3)."""
        p = pad3(points)
        n = len(p)
        s = np.broadcast_to(np.asarray(size, np.float32), (n,))[:, None]
        self._overlay()
        self._points.draw(np.concatenate([p, _colors(color, n), s], axis=1))

    def draw_labels(self, anchors: ArrayLike, texts: list[str],
                    color: ArrayLike = (1.0, 1.0, 1.0, 1.0), offset: tuple[float, float] = (4, 2)
                    ) -> None:
        """Text labels: texts[i] drawn with its top-left corner `offset` pixels (x right, y
        down) from the screen position of anchors[i] (N, 2|3)."""
        p = pad3(anchors)
        if len(texts) != len(p):
            raise ValueError(f"{len(texts)} labels for {len(p)} anchor points")
        if not len(p):
            return
        texture, rects, uvs = self._atlas.layout(texts)
        rects[:, :2] += np.asarray(offset, np.float32)
        self._overlay()
        texture.use(0)
        self._text["atlas"].value = 0
        self._text["color"].value = tuple(float(v) for v in _colors(color, 1)[0])
        self._labels.draw(np.concatenate([p, rects, uvs], axis=1))

    def draw_bones(self, skeleton: Skeleton, world: ArrayLike, length: ArrayLike | None = None,
                   *, selected: int | str | None = None, joints: bool = True,
                   names: bool = False, width: float = 2.0, alpha: float = 1.0) -> None:
        """A skeleton as the tutorial draws it: each bone a line from red at its head to green
        at its tail (the `selected` bone, id or name, blue to yellow), joints as white dots,
        bone names beside their heads when `names`.

        world: the bones' world matrices (J, D+1, D+1) from :func:`bones.fk`; length: the
        pose's bone lengths (J,) (the skeleton's rest lengths by default). A joint of length 0
        (BVH, glTF) is drawn from its parent's tail to its head instead. alpha fades it all
        (onion-skin ghosts).
        """
        w = np.asarray(world, dtype=np.float64)
        d, j = skeleton.dim, skeleton.n_bones
        if w.shape != (j, d + 1, d + 1):
            raise ValueError(f"world must have shape ({j}, {d + 1}, {d + 1}) for this "
                             f"skeleton, got {w.shape}")
        ln = skeleton.rest_length if length is None else np.asarray(length, np.float64)
        head, tail = heads(w), tails(w, ln)
        par = skeleton.parents
        joint = (ln == 0) & (par >= 0)
        start = np.where(joint[:, None], tail[np.maximum(par, 0)], head)
        end = np.where(joint[:, None], head, tail)
        keep = np.linalg.norm(end - start, axis=1) > 0
        sel = np.zeros(j, bool)
        if selected is not None:
            sel[skeleton.index(selected)] = True
        ca = np.where(sel[:, None], SELECTED_HEAD_COLOR, HEAD_COLOR)
        cb = np.where(sel[:, None], SELECTED_TAIL_COLOR, TAIL_COLOR)
        ca[:, 3] = cb[:, 3] = alpha
        self.draw_lines(start[keep], end[keep], ca[keep], cb[keep], width)
        if joints:
            self.draw_points(head, (*JOINT_COLOR[:3], alpha), width + 3.0)
        if names:
            self.draw_labels(head, list(skeleton.names), (1.0, 1.0, 1.0, alpha))

    def draw_grid(self, *, step: float | None = None, color: ArrayLike = (0.3, 0.3, 0.3, 1.0),
                  axes: bool = True) -> None:
        """A grid under the scene with the x axis red and the y axis green (and z blue in 3D).

        2D: lines every `step` world units across the camera's view (by default the power of
        ten that gives 2 to 20 cells across it). 3D: a ground grid on y = 0 around the
        camera's target.
        """
        cam = self.camera
        if isinstance(cam, Camera2D):
            span = max(cam.right - cam.left, cam.top - cam.bottom)
            aspect = self.viewport[0] / self.viewport[1]
            cx, cy = (cam.left + cam.right) / 2, (cam.bottom + cam.top) / 2
            half = span * max(aspect, 1 / aspect)
            lo, hi = np.array([cx - half, cy - half]), np.array([cx + half, cy + half])
            s = step or 10.0 ** np.floor(np.log10(span / 2.0))
            xs = np.arange(np.ceil(lo[0] / s), np.floor(hi[0] / s) + 1) * s
            ys = np.arange(np.ceil(lo[1] / s), np.floor(hi[1] / s) + 1) * s
            a = np.concatenate([np.stack([xs, np.full_like(xs, lo[1])], 1),
                                np.stack([np.full_like(ys, lo[0]), ys], 1)])
            b = np.concatenate([np.stack([xs, np.full_like(xs, hi[1])], 1),
                                np.stack([np.full_like(ys, hi[0]), ys], 1)])
            n_axes = 2
            ax_a = np.array([[lo[0], 0.0], [0.0, lo[1]]])
            ax_b = np.array([[hi[0], 0.0], [0.0, hi[1]]])
        else:
            t = np.asarray(cam.target)
            s = step or 10.0 ** np.floor(np.log10(cam.distance / 2.0))
            k = np.arange(-10, 11) * s
            cx, cz = np.round(t[0] / s) * s, np.round(t[2] / s) * s
            e = 10 * s
            a = np.concatenate([np.stack([cx + k, 0 * k, np.full_like(k, cz - e)], 1),
                                np.stack([np.full_like(k, cx - e), 0 * k, cz + k], 1)])
            b = np.concatenate([np.stack([cx + k, 0 * k, np.full_like(k, cz + e)], 1),
                                np.stack([np.full_like(k, cx + e), 0 * k, cz + k], 1)])
            n_axes = 3
            ax_a = np.zeros((3, 3))
            ax_b = np.eye(3) * e
        self.draw_lines(a, b, color, width=1.0)
        if axes:
            c = np.eye(4)[:n_axes] * 0.45
            c[:, 3] = 1.0
            self.draw_lines(ax_a, ax_b, c, width=1.5)

    # ---------------------------------------------------------------- meshes
    def mesh(self, skin: Any) -> GpuMesh:
        """The GPU buffers of a :class:`bones.Skin` (made on first use, then kept). A 3D
        skin without normals gets vertex normals from its triangles, for lighting."""
        return self._prepared(skin)[1]

    def _prepared(self, skin: Any) -> tuple[Any, GpuMesh]:
        key = id(skin)
        if key not in self._meshes:
            drawn = with_normals(skin)
            self._meshes[key] = (skin, drawn, GpuMesh(self.ctx, self.mesh_program, drawn))
        return self._meshes[key][1:]

    def draw_skin(self, skin: Any, world: ArrayLike, *, gpu: bool = True,
                  tint: ArrayLike = (1.0, 1.0, 1.0, 1.0), lit: bool | None = None,
                  points: bool = False, method: str = "lbs",
                  morph_weights: ArrayLike | None = None) -> None:
        """A skinned mesh posed by the bones' world matrices (J, D+1, D+1), in its material.

        gpu: morph and skin on the GPU (morph deltas and the bone palette in float
        textures, up to 8 influences per vertex); False deforms on the CPU with
        ``skin.deform`` (exact for any number of influences); the material is drawn alike.
        method: "lbs" (linear blend) or "dqs" (dual quaternions: always on the CPU).
        morph_weights: the skin's morph target weights (T,) (None: its default weights).
        tint: RGBA multiplying the mesh's colours. lit: one directional light and ambient
        (3D meshes with normals by default). points: draw the vertices as dots (a mesh
        without triangles always is, as in the tutorial). A BLEND material's triangles are
        drawn back to front; :meth:`draw_skins` also orders whole meshes.
        """
        self._draw_posed(self._pose(skin, world, gpu, method, morph_weights), tint, lit,
                         points)

    def draw_skins(self, skins: Sequence[Any], world: ArrayLike, *, gpu: bool = True,
                   tint: ArrayLike = (1.0, 1.0, 1.0, 1.0), method: str = "lbs",
                   morph_weights: Mapping[str, ArrayLike] | None = None) -> None:
        """Several skins posed by the same world matrices: the opaque and masked ones first
        in their order, then the blended ones back to front (farthest mean depth first).
        morph_weights: weights (T,) by mesh name, as :meth:`bones.Clip.sample_morphs` keys
        them (``skin.morphs.mesh``, or the skin's name where that is empty); skins not named
        take their default weights."""
        weights = morph_weights or {}
        later = []
        for skin in skins:
            key = getattr(skin, "morph_key", None)    # rigid skins have no targets
            posed = self._pose(skin, world, gpu, method, weights.get(key))
            if blended(posed.skin):
                later.append(posed)
            else:
                self._draw_posed(posed, tint, None, False)
        later.sort(key=lambda p: -float(depths(p.clip()).mean()) if p.mesh.n_vertices else 0)
        for posed in later:
            self._draw_posed(posed, tint, None, False)

    def _pose(self, skin: Any, world: ArrayLike, gpu: bool, method: str,
              morph_weights: ArrayLike | None) -> _Posed:
        if method not in ("lbs", "dqs"):
            raise ValueError(f"skinning method must be 'lbs' or 'dqs', got {method!r}")
        skin, mesh = self._prepared(skin)
        w = np.asarray(world, dtype=np.float64)
        weights = None
        if morph_weights is not None:
            if mesh.morphs is None:
                raise ValueError(f"skin {skin.name!r} has no morph targets to weight")
            weights = np.asarray(morph_weights, dtype=np.float64)
            if weights.shape != (len(mesh.morphs.names),):
                raise ValueError(f"skin {skin.name!r}: morph_weights must have shape "
                                 f"({len(mesh.morphs.names)},), got {weights.shape}")
        return _Posed(self, skin, mesh, w, weights, gpu and mesh.gpu_ok and method == "lbs",
                      method)

    def _draw_posed(self, posed: _Posed, tint: ArrayLike, lit: bool | None,
                    points: bool) -> None:
        skin, mesh = posed.skin, posed.mesh
        mat = material_of(skin)
        t = _colors(tint, 1, "tint")[0]
        if points or not mesh.has_triangles:
            self.draw_points(posed.cpu()[0], (0.9, 0.9, 0.9, float(t[3])), 4.0)
            return
        lit = (self.is3d and mesh.has_normals) if lit is None else lit
        prog = self.mesh_program
        set_material(prog, skin, self.camera, t, lit)
        if self.is3d:
            self.ctx.enable(moderngl.DEPTH_TEST)
        else:
            self.ctx.disable(moderngl.DEPTH_TEST)
        cull = self.is3d and not mat.double_sided
        if cull:
            self.ctx.enable(moderngl.CULL_FACE)
            self.ctx.front_face = "ccw"
            self.ctx.cull_face = "back"
        order = back_to_front(posed.clip(), mesh.triangles) if blended(skin) else None
        self._target.depth_mask = not blended(skin)
        try:
            if posed.gpu:
                self._palette = mesh.bind_palette(self._palette, posed.world)
                mesh.bind_morphs((prog,), posed.weights)
                mesh.draw(skinned=True, order=order)
            else:
                mesh.bind_morphs((prog,), False)
                positions, normals = posed.cpu()
                mesh.draw(skinned=False, positions=positions, normals=normals, order=order)
        finally:
            self._target.depth_mask = True
            if cull:
                self.ctx.disable(moderngl.CULL_FACE)

    def draw_rigid(self, rigid: Any, world: ArrayLike, *, joints: bool = True,
                   joint_color: ArrayLike = JOINT_FILL_COLOR, gpu: bool = True,
                   tint: ArrayLike = (1.0, 1.0, 1.0, 1.0)) -> None:
        """A :class:`bones.skin.RigidSkin` (one polygon per bone, moving rigidly with it) posed
        by world matrices (J, D+1, D+1), over its joint fills (2D: the polygon the tutorial
        draws between a bone's end and its children's starts, blue by default)."""
        w = np.asarray(world, dtype=np.float64)
        t = _colors(tint, 1, "tint")[0]
        if joints and rigid.skeleton.dim == 2 and rigid.polygons:
            from bones.skin import fill_joints

            verts, tri = fill_joints(rigid, w).mesh()
            if len(tri):
                self.draw_triangles(verts, tri, _colors(joint_color, 1, "joint_color")[0] * t)
        self.draw_skin(rigid.skin, w, gpu=gpu, tint=t)

    def gpu_vertices(self, skin: Any, world: ArrayLike, *,
                     morph_weights: ArrayLike | None = None) -> NDArray[np.float64]:
        """Where the GPU puts the skin's vertices under the current camera (after
        :meth:`begin`): window pixels (V, 2), x right and y down from the top-left corner, as
        :func:`bones.render.project` computes them from ``skin.deform(world,
        morph_weights=...)`` on the CPU (from each vertex's 8 heaviest influences,
        renormalised, where it has more). Read back by transform feedback; for tests and
        picking."""
        posed = self._pose(skin, world, True, "lbs", morph_weights)
        clip = self._gpu_clip(posed.mesh, posed.world, posed.weights)
        ndc = clip[:, :2] / clip[:, 3:4]
        width, height = self.viewport
        return np.stack([(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height], 1)

    def _gpu_clip(self, mesh: GpuMesh, world: NDArray[np.float64],
                  weights: NDArray | None) -> NDArray[np.float64]:
        """Clip-space positions (V, 4) of a mesh morphed and skinned on the GPU."""
        self._palette = mesh.bind_palette(self._palette, world)
        self._feedback_program["palette"].value = 1
        mesh.bind_morphs((self._feedback_program,), weights)
        return mesh.feedback(self._feedback_program).astype(np.float64)

    def draw_slots(self, draw_list: Any, atlas: Any = None, *,
                   folder: str | None = None) -> None:
        """A character's slots: a :class:`bones.skin.slot_geometry.DrawList` (world
        coordinates) textured from `atlas`'s pages (relative paths read from `folder`; a
        page whose picture is missing draws untextured, with a warning), tinted, in its
        draw order and blend modes (see :mod:`bones.render.slots`)."""
        from bones.render.slots import SlotFrame, SlotPainter

        if self._slots is None:
            self._slots = (SlotPainter(self.ctx), SlotFrame())
        painter, frame = self._slots
        frame.clear()
        frame.add(draw_list, atlas, folder=folder)
        self.ctx.disable(moderngl.DEPTH_TEST)
        painter.draw(frame, self.matrix)
        self.ctx.blend_func = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE,
                               moderngl.ONE_MINUS_SRC_ALPHA)

    def draw_triangles(self, positions: ArrayLike, triangles: ArrayLike,
                       color: ArrayLike = (0.8, 0.8, 0.8, 1.0)) -> None:
        """Flat triangles (T, 3) of vertex ids into positions (V, 2|3), one colour or one per
        vertex (V, 3|4): rigid polygons and joint fills already placed in the world."""
        p = pad3(positions)
        tri = np.asarray(triangles, dtype=np.int64)
        if tri.ndim != 2 or tri.shape[1] != 3 or (tri.size and (tri.min() < 0
                                                                  or tri.max() >= len(p))):
            raise ValueError(f"triangles must be (T, 3) vertex ids below {len(p)}")
        c = _colors(color, len(p))
        data = np.ascontiguousarray(np.concatenate([p, c], axis=1)[tri.reshape(-1)], "f4")
        if not len(data):
            return
        self.ctx.disable(moderngl.DEPTH_TEST)
        if data.nbytes > self._tri_buffer.size:
            self._tri_buffer.orphan(max(data.nbytes, 2 * self._tri_buffer.size))
        self._tri_buffer.write(data.tobytes())
        prog = self.mesh_program
        set_material(prog, None, self.camera, np.ones(4), False)
        prog["skinned"].value = False
        prog["textured"].value = False
        prog["emissive_textured"].value = False
        prog["morphed"].value = False
        self._tri_vao.render(moderngl.TRIANGLES, vertices=len(data))


class _Posed:
    """A skin about to be drawn with its pose: morph weights, world matrices, and where it
    is deformed; the CPU's deformed vertices and the clip-space positions made on demand,
    once each."""

    def __init__(self, renderer: Renderer, skin: Any, mesh: GpuMesh, world: NDArray,
                 weights: NDArray | None, gpu: bool, method: str) -> None:
        self.renderer, self.skin, self.mesh, self.world = renderer, skin, mesh, world
        self.weights, self.gpu, self.method = weights, gpu, method
        self._cpu: tuple[NDArray, NDArray | None] | None = None
        self._clip: NDArray | None = None

    def cpu(self) -> tuple[NDArray, NDArray | None]:
        """Positions (V, D) and normals (V, 3) or None, morphed and skinned on the CPU."""
        if self._cpu is None:
            skin, w, method = self.skin, self.world, self.method
            morph = {} if self.mesh.morphs is None else {"morph_weights": self.weights}
            pos = skin.deform(w, method, **morph)
            nrm = (skin.deform_normals(w, method, **morph) if self.mesh.has_normals
                   else None)
            self._cpu = pos, nrm
        return self._cpu

    def clip(self) -> NDArray[np.float64]:
        """Clip-space positions (V, 4) where this path puts the vertices."""
        if self._clip is None:
            if self.gpu:
                self._clip = self.renderer._gpu_clip(self.mesh, self.world, self.weights)
            else:
                p = pad3(self.cpu()[0]).astype(np.float64)
                self._clip = np.concatenate([p, np.ones((len(p), 1))], 1) @ \
                    self.renderer.matrix.T
        return self._clip
