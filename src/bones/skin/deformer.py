"""`Deformer`: skinning prepared once for one skin, method, dtype and pose batch shape, the
game-loop and editor case (the same mesh deformed every frame).

It keeps the kernels' inputs (the skin's influences in their layout, see
:func:`bones.skin.skin.kernel_inputs`) and every buffer a call needs (the skinning matrices,
the kernel's matrix layout, the results), so that a call of LBS positions allocates nothing
and checks only the shape of the world matrices. Under "lbs" with normals, positions and
normals come from one pass over the influences.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import DTypeLike, NDArray

from bones.skin import skin as sk
from bones.skin.dualquat import embed_2d

if TYPE_CHECKING:
    from bones.skin.skin import Skin


class Deformer:
    """``d = skin.deformer(shape=(), dtype=np.float32)`` then ``positions = d(world)``.

    world: (*shape, J, D+1, D+1) world matrices from :func:`bones.fk` (finite: a call does
    not check them, :meth:`Skin.deform` does). The result is ``d.positions`` (*shape, V, D)
    of `dtype`, a buffer the object keeps and overwrites on every call (pass ``out=`` for
    your own); with ``normals=True`` (3D skins with normals) ``d.normals`` (*shape, V, 3)
    holds the unit normals of the same call. method "lbs" or "dqs" as for
    :meth:`Skin.deform`.
    """

    __slots__ = ("_columns", "_flat", "_inputs", "_no_normals", "_normal_columns",
                 "_normal_flat", "_normal_inputs", "_result", "_skinning", "dtype", "method",
                 "normals", "positions", "shape", "skin")

    def __init__(self, skin: Skin, method: str = "lbs", *, shape: tuple[int, ...] = (),
                 dtype: DTypeLike = np.float32, normals: bool = False) -> None:
        if method not in sk.METHODS:
            raise ValueError(f"method must be one of {sk.METHODS}, got {method!r}")
        dt = np.dtype(dtype)
        if dt not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {dt}")
        if normals and skin.normals is None:
            raise ValueError(f"skin {skin.name!r} has no normals")
        self.skin, self.method, self.dtype = skin, method, dt
        self.shape = tuple(int(s) for s in shape)
        n = int(np.prod(self.shape, dtype=np.int64))
        d, j, v = skin.dim, skin.n_bones, skin.n_vertices
        self._skinning = np.empty((n, j, d + 1, d + 1))
        self._flat = self._skinning if d == 3 else np.empty((n, j, 4, 4))
        # the kernels' layout: each bone's 4x4 matrix transposed, (n, J, 4, 4) seen as (n, 16 J)
        self._columns = np.empty((n, j, 4, 4), dtype=dt)
        self._normal_columns = np.empty((n, j, 4, 4), dtype=dt) if normals else None
        self._normal_flat = np.zeros((n, j, 4, 4)) if normals else None
        self._inputs = sk.kernel_inputs(skin, dt, normals=False)
        self._no_normals = sk.no_normals(dt)
        self._normal_inputs = sk.kernel_inputs(skin, dt, normals=True) if normals else None
        self.positions = np.empty((*self.shape, v, d), dtype=dt)
        # the kernels write (n, V, 3); a 2D skin's results are cut out of a buffer of those
        self._result = (self.positions.reshape(n, v, 3) if d == 3
                        else np.empty((n, v, 3), dtype=dt))
        self.normals = np.empty((*self.shape, v, 3), dtype=dt) if normals else None

    def __call__(self, world: NDArray, out: NDArray | None = None) -> NDArray:
        """Vertex positions (*shape, V, D) in the poses of `world`; also fills
        :attr:`normals` when the deformer was made with them."""
        d, j = self.skin.dim, self.skin.n_bones
        want = (*self.shape, j, d + 1, d + 1)
        if np.shape(world) != want:
            raise ValueError(f"world must have shape {want} for this deformer, got "
                             f"{np.shape(world)}")
        if out is not None and (out.shape != self.positions.shape or out.dtype != self.dtype
                                or not out.flags.c_contiguous):
            raise ValueError(f"out must be a C-contiguous {self.dtype} array of shape "
                             f"{self.positions.shape}")
        if d == 3 and self.method == "lbs" and self.normals is None:
            return self._lbs_positions(world, out)
        np.matmul(np.reshape(world, self._skinning.shape), self.skin.inverse_bind,
                  out=self._skinning)
        if d == 2:
            self._flat[...] = embed_2d(self._skinning)
        if self.method == "dqs":
            return self._dqs(out)
        result = (out.reshape(self._result.shape) if out is not None and d == 3
                  else self._result)
        self._columns[...] = np.swapaxes(self._flat, -1, -2)
        self._lbs(result)
        if d == 3:
            return out if out is not None else self.positions
        target = self.positions if out is None else out
        target[...] = result[..., :2].reshape(target.shape)
        return target

    def _lbs_positions(self, world: NDArray, out: NDArray | None) -> NDArray:
        """3D LBS positions: the kernel's matrices made from `world` in one compiled pass
        (no float64 skinning matrices in between), then the kernel."""
        from bones.skin import _kernels

        w = np.reshape(world, self._skinning.shape)
        if w.dtype not in (np.float32, np.float64):
            w = w.astype(np.float64)
        _kernels.skinning_columns(w, self.skin.inverse_bind, self._columns)
        result = out.reshape(self._result.shape) if out is not None else self._result
        self._lbs(result)
        return out if out is not None else self.positions

    def _lbs(self, result: NDArray) -> None:
        from bones.skin import _kernels

        n = len(result)
        flat_out = result.reshape(n, -1)
        work = n * self._inputs.ids.size
        if self.normals is None:
            _kernels.LBS(work, self._columns.reshape(n, -1), self._inputs, flat_out,
                         *self._no_normals)
            return
        normal = self._normal_flat               # translation column stays 0
        normal[..., :3, :3] = sk.normal_linear(self._flat[..., :3, :3])
        normal[..., 3, 3] = 1.0
        self._normal_columns[...] = np.swapaxes(normal, -1, -2)
        _kernels.LBS(work, self._columns.reshape(n, -1), self._inputs, flat_out,
                     self._normal_columns.reshape(n, -1), self._normal_inputs.points,
                     self.normals.reshape(n, -1))

    def _dqs(self, out: NDArray | None) -> NDArray:
        target = self.positions if out is None else out
        n, v = len(self._flat), self.skin.n_vertices
        result = sk.run_dqs(self._flat, self._inputs, self.dtype, "numba", False,
                            target.reshape(n, v, 3) if self.skin.dim == 3 else None)
        if self.skin.dim == 2:
            target[...] = result[..., :2].reshape(target.shape)
        if self.normals is not None:
            got = sk.run_dqs(self._flat, self._normal_inputs, self.dtype, "numba", True,
                             self.normals.reshape(n, v, 3))
            got /= np.maximum(np.linalg.norm(got, axis=-1, keepdims=True), 1e-30).astype(
                self.dtype)
        return target
