"""`Skin`: one mesh bound to a skeleton by weighted bone influences, deformed by LBS or DQS."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from bones.pose.fk import fk
from bones.skin import reference
from bones.skin import weights as wt
from bones.skin.dualquat import dual_quaternions, embed_2d

if TYPE_CHECKING:
    from bones.skeleton.skeleton import Skeleton
    from bones.skin.deformer import Deformer
    from bones.skin.material import Material
    from bones.skin.morphs import Morphs

METHODS = ("lbs", "dqs")
BACKENDS = ("numba", "numpy")


def _array(a: ArrayLike, dtype: Any) -> NDArray:
    """`a` as a read-only array of `dtype`: itself when it already is one, else a copy."""
    if isinstance(a, np.ndarray) and a.dtype == dtype and not a.flags.writeable:
        return a
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


#: The last row of an affine (D+1, D+1) matrix, by D.
_AFFINE_ROWS = {2: np.array([0.0, 0.0, 1.0]), 3: np.array([0.0, 0.0, 0.0, 1.0])}


def _first_bad_row(bad: NDArray[np.bool_]) -> int:
    """The first row (vertex) with any True entry in a (V, ...) mask."""
    return int(np.argwhere(bad.reshape(len(bad), -1).any(axis=1))[0, 0])


def _check_rows(name: str, arr: NDArray | None, count: int, width: tuple[int, ...] | None
                ) -> None:
    """A per-vertex array must have `count` rows of one of the `width` sizes, all finite."""
    if arr is None:
        return
    if arr.ndim != 2 or arr.shape[0] != count or (width and arr.shape[1] not in width):
        want = "|".join(map(str, width)) if width else "K"
        raise ValueError(f"{name} must have shape ({count}, {want}), got {arr.shape}")
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        v = _first_bad_row(~np.isfinite(arr))
        raise ValueError(f"vertex {v}: {name} {arr[v].tolist()} is not finite")


class Skin:
    """A mesh whose vertices follow the bones of a skeleton.

    - ``positions`` (V, D) vertex positions in mesh space at bind time, D = 2 or 3.
    - ``bone_ids`` (V, K) int skeleton bone ids of each vertex's influences, padded with -1.
    - ``weights`` (V, K) non-negative weights (0 in padding), kept as given; see
      :meth:`normalized` and :meth:`unnormalized`.
    - ``inverse_bind`` (J, D+1, D+1) per skeleton bone: mesh space -> that bone's space at
      bind time (the identity for bones that do not influence the mesh).
    - optional ``normals`` (V, 3) (3D only), ``triangles`` (T, 3) vertex ids, ``uv`` (V, 2),
      ``colors`` (V, 3|4) in 0..1, ``texture`` (H, W, 4) uint8 RGBA, a ``name``, and a
      :class:`bones.skin.Material` ``material`` (None: the renderer's plain grey).
    - optional ``morphs``: :class:`bones.skin.Morphs`, morph targets of the V vertices,
      applied before skinning (the glTF order).

    Deforming is a pure function of world matrices from :func:`bones.fk`, batched over any
    leading shape, e.g. ``skin.deform(bones.fk(skeleton, clip.sample(times)))``.
    Arrays are read-only; :meth:`replace` makes a changed copy.
    """

    def __init__(
        self,
        positions: ArrayLike,
        bone_ids: ArrayLike,
        weights: ArrayLike,
        inverse_bind: ArrayLike,
        *,
        normals: ArrayLike | None = None,
        triangles: ArrayLike | None = None,
        uv: ArrayLike | None = None,
        colors: ArrayLike | None = None,
        texture: ArrayLike | None = None,
        name: str = "",
        morphs: Morphs | None = None,
        material: Material | None = None,
    ) -> None:
        self._take(positions, bone_ids, weights, inverse_bind, normals=normals,
                   triangles=triangles, uv=uv, colors=colors, texture=texture, name=name,
                   morphs=morphs, material=material)
        self._validate()

    @classmethod
    def from_checked(cls, positions: ArrayLike, bone_ids: ArrayLike, weights: ArrayLike,
                     inverse_bind: ArrayLike, **optional: Any) -> Skin:
        """A skin from per-vertex data the caller has already checked: the path for readers;
        `optional` as the constructor's keyword arguments (normals, triangles, uv, colors,
        texture, name, morphs, material).

        Everything but the inverse bind matrices is taken as checked (shapes as the
        constructor requires, finite values, bone ids in range or -1 with weight 0,
        non-negative weights of positive sum per vertex, triangle vertex ids in range); the
        inverse bind matrices get the constructor's checks (finite, affine, invertible;
        ValueError).
        The result equals ``Skin(positions, bone_ids, weights, inverse_bind, ...)``.
        """
        skin = cls.__new__(cls)
        skin._take(positions, bone_ids, weights, inverse_bind, **optional)
        skin._validate_bind(skin.positions.shape[1])
        skin._validate_morphs()
        return skin

    def _take(self, positions: ArrayLike, bone_ids: ArrayLike, weights: ArrayLike,
              inverse_bind: ArrayLike, *, normals: ArrayLike | None = None,
              triangles: ArrayLike | None = None, uv: ArrayLike | None = None,
              colors: ArrayLike | None = None, texture: ArrayLike | None = None,
              name: str = "", morphs: Morphs | None = None,
              material: Material | None = None) -> None:
        """Store the constructor's arguments as read-only arrays of their dtypes."""
        self.positions = _array(positions, np.float64)
        self.bone_ids = _array(bone_ids, np.int64)
        self.weights = _array(weights, np.float64)
        self.inverse_bind = _array(inverse_bind, np.float64)
        self.normals = None if normals is None else _array(normals, np.float64)
        self.triangles = None if triangles is None else _array(triangles, np.int64)
        self.uv = None if uv is None else _array(uv, np.float64)
        self.colors = None if colors is None else _array(colors, np.float64)
        self.texture = None if texture is None else _array(texture, np.uint8)
        self.name = str(name)
        self.morphs = morphs
        self.material = material

    # ----------------------------------------------------------------- validation
    def _validate(self) -> None:
        p = self.positions
        if p.ndim != 2 or p.shape[1] not in (2, 3):
            raise ValueError(f"positions must have shape (V, 2|3), got {p.shape}")
        count, dim = p.shape
        _check_rows("positions", p, count, (dim,))
        _check_rows("bone_ids", self.bone_ids, count, None)
        if self.weights.shape != self.bone_ids.shape:
            raise ValueError(f"weights must have the shape of bone_ids {self.bone_ids.shape}, "
                             f"got {self.weights.shape}")
        if self.bone_ids.shape[1] == 0 and count:
            raise ValueError("vertex 0: no influences (bone_ids has no columns)")
        self._validate_bind(dim)
        self._validate_influences()
        if self.normals is not None and dim != 3:
            raise ValueError("normals are for 3D skins; this one is 2D")
        _check_rows("normals", self.normals, count, (3,))
        _check_rows("uv", self.uv, count, (2,))
        _check_rows("colors", self.colors, count, (3, 4))
        if self.triangles is not None:
            t = self.triangles
            if t.ndim != 2 or t.shape[1] != 3:
                raise ValueError(f"triangles must have shape (T, 3), got {t.shape}")
            outside = (t < 0) | (t >= count)
            if outside.any():
                bad = np.flatnonzero(outside.any(axis=1))
                raise ValueError(f"triangle {int(bad[0])}: vertex ids {t[bad[0]].tolist()} "
                                 f"must be in 0..{count - 1}")
        if self.texture is not None and (self.texture.ndim != 3 or self.texture.shape[2] != 4):
            raise ValueError(f"texture must have shape (H, W, 4) RGBA, got "
                             f"{self.texture.shape}")
        self._validate_morphs()

    def _validate_morphs(self) -> None:
        m = self.morphs
        if m is None:
            return
        from bones.skin.morphs import Morphs

        if not isinstance(m, Morphs):
            raise TypeError(f"morphs must be a Morphs, got {type(m).__name__}")
        if m.vertex_count != self.n_vertices:
            raise ValueError(f"morph targets are of {m.vertex_count} vertices, the mesh has "
                             f"{self.n_vertices}")
        if m.dim != self.dim:
            raise ValueError(f"morph position deltas are {m.dim}D, the mesh {self.dim}D")
        if m.normals is not None and self.normals is None:
            raise ValueError("morph targets have normal deltas, the mesh has no normals")

    def _validate_bind(self, dim: int) -> None:
        ib = self.inverse_bind
        if ib.ndim != 3 or ib.shape[1:] != (dim + 1, dim + 1):
            raise ValueError(f"inverse_bind must have shape (J, {dim + 1}, {dim + 1}) for a "
                             f"{dim}D skin, got {ib.shape}")
        if not len(ib):
            return
        # The common case in two passes: a finite sum (every entry finite; a sum that
        # overflows takes the full checks) and affine last rows (NaN is never equal).
        if not (math.isfinite(np.add.reduce(ib, axis=None))
                and (ib[:, dim] == _AFFINE_ROWS[dim]).all()):
            self._validate_bind_entries(dim)
        lin = ib[:, :dim, :dim]
        det = np.linalg.det(lin)
        scale = np.abs(lin).max(axis=(1, 2))
        sound = np.abs(det) > 1e-12 * np.maximum(scale, 1e-300) ** dim
        if not sound.all():
            j = int(np.flatnonzero(~sound)[0])
            raise ValueError(f"bone {j}: inverse bind matrix cannot be inverted (determinant "
                             f"{det[j]:.3g}){self._influenced(j)}")

    def _validate_bind_entries(self, dim: int) -> None:
        """Finite inverse bind matrices with affine last rows, else a ValueError naming the
        first bone that breaks the rule."""
        ib = self.inverse_bind
        finite = np.isfinite(ib)
        if not finite.all():
            j = _first_bad_row(~finite)
            raise ValueError(f"bone {j}: inverse bind matrix is not finite"
                             f"{self._influenced(j)}")
        affine = _AFFINE_ROWS[dim]
        last = ib[:, dim] != affine
        if last.any():
            bad = np.flatnonzero(last.any(axis=1))
            raise ValueError(f"bone {int(bad[0])}: inverse bind matrix has last row "
                             f"{ib[bad[0], dim].tolist()}, expected {affine.tolist()} (affine)"
                             f"{self._influenced(int(bad[0]))}")

    def _influenced(self, bone: int) -> str:
        """' (it influences vertex v)' for the first vertex bone influences, else ''."""
        users = np.flatnonzero((self.bone_ids == bone).any(axis=1))
        return f" (it influences vertex {int(users[0])})" if users.size else ""

    def _validate_influences(self) -> None:
        ids, w, n_bones = self.bone_ids, self.weights, len(self.inverse_bind)
        bad = (ids < -1) | (ids >= n_bones)
        padding = ids < 0
        if not bad.any() and np.isfinite(w).all() and not (w < 0).any() \
                and not (padding & (w != 0)).any() and (w.sum(axis=1) > 0).all():
            return
        if bad.any():
            v = _first_bad_row(bad)
            k = int(np.flatnonzero(bad[v])[0])
            raise ValueError(f"vertex {v}: influence {k} names bone {int(ids[v, k])}, but "
                             f"there are {n_bones} bones (ids 0..{n_bones - 1}, -1 for none)")
        if not np.isfinite(w).all():
            v = _first_bad_row(~np.isfinite(w))
            raise ValueError(f"vertex {v}: weights {w[v].tolist()} are not finite")
        for mask, what in ((w < 0, "is negative"),
                           (padding & (w != 0), "is on a padding slot (bone id -1)")):
            if mask.any():
                v = _first_bad_row(mask)
                k = int(np.flatnonzero(mask[v])[0])
                raise ValueError(f"vertex {v}: weight {w[v, k]} of influence {k} {what}")
        zero = np.flatnonzero(~(w.sum(axis=1) > 0))
        if zero.size:
            raise ValueError(f"vertex {int(zero[0])}: its weights are all zero, so no bone "
                             "moves it")

    # ----------------------------------------------------------------- shape
    @property
    def dim(self) -> int:
        """D: 2 or 3."""
        return self.positions.shape[1]

    @property
    def n_vertices(self) -> int:
        """V, the number of vertices."""
        return self.positions.shape[0]

    @property
    def n_bones(self) -> int:
        """J, the number of skeleton bones the bind matrices are given for."""
        return self.inverse_bind.shape[0]

    @property
    def morph_key(self) -> str | None:
        """The name clips key this skin's morph weights by (:meth:`bones.Clip.sample_morphs`):
        its targets' mesh name, or the skin's name where that is empty; None without
        targets."""
        return None if self.morphs is None else (self.morphs.mesh or self.name)

    @property
    def n_influences(self) -> int:
        """K, the padded number of influences per vertex."""
        return self.bone_ids.shape[1]

    def used_bones(self) -> NDArray[np.int64]:
        """Ids of the bones that influence some vertex with a weight above 0, sorted, (n,)."""
        return np.unique(self.bone_ids[self.weights > 0])

    def __repr__(self) -> str:
        return f"Skin({self.describe()})"

    def describe(self) -> str:
        """One line for ``bones info``: size, influences, bones used, attributes."""
        parts = [f"{self.name or 'skin'}: {self.n_vertices} vertices"]
        if self.triangles is not None:
            parts.append(f"{len(self.triangles)} triangles")
        parts.append(f"{self.dim}D")
        parts.append(f"up to {self.n_influences} influences per vertex")
        parts.append(f"{len(self.used_bones())} of {self.n_bones} bones")
        for attr in ("normals", "uv", "colors"):
            if getattr(self, attr) is not None:
                parts.append(attr)
        if self.texture is not None:
            parts.append(f"texture {self.texture.shape[1]}x{self.texture.shape[0]}")
        if self.morphs is not None:
            parts.append(f"{self.morphs.n_targets} morph targets")
        return ", ".join(parts)

    def replace(self, **changes: Any) -> Skin:
        """A copy with some constructor arguments changed."""
        fields = {f: getattr(self, f) for f in ("positions", "bone_ids", "weights",
                                                 "inverse_bind", "normals", "triangles", "uv",
                                                 "colors", "texture", "name", "morphs",
                                                 "material")}
        fields.update(changes)
        return Skin(**fields)

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_rest(cls, skeleton: Skeleton, positions: ArrayLike, bone_ids: ArrayLike,
                  weights: ArrayLike, **kwargs: Any) -> Skin:
        """A skin whose mesh-space positions are laid over the skeleton's rest pose: the
        inverse bind matrices are the inverses of the rest pose's world matrices."""
        world = fk(skeleton, skeleton.rest_pose())
        dim = skeleton.dim
        singular = np.flatnonzero(np.abs(np.linalg.det(world[:, :dim, :dim])) < 1e-300)
        if singular.size:
            raise ValueError(f"bone {skeleton.names[singular[0]]!r}: its rest pose has zero "
                             "scale, so no bind matrix can be made from it")
        return cls(positions, bone_ids, weights, np.linalg.inv(world), **kwargs)

    @classmethod
    def from_tutorial_mesh(cls, mesh: Any, skeleton: Skeleton, *, normalize: bool = True,
                           **kwargs: Any) -> Skin:
        """A skin from the tutorial's mesh (:func:`bones.io.tutorial.text.parse_mesh`'s result,
        with positions, bone_ids and weights), bound at the skeleton's rest pose.

        normalize: scale each vertex's weights to sum to 1 (the tutorial's files do not
        always; its formula assumes they do).
        """
        w = wt.normalize_weights(mesh.weights) if normalize else mesh.weights
        return cls.from_rest(skeleton, mesh.positions, mesh.bone_ids, w, **kwargs)

    @classmethod
    def from_influences(cls, positions: ArrayLike, vertex: ArrayLike, bone: ArrayLike,
                        weight: ArrayLike, inverse_bind: ArrayLike, **kwargs: Any) -> Skin:
        """A skin from sparse influence triplets (vertex id, bone id, weight), each (N,)."""
        ids, w = wt.pad_influences(vertex, bone, weight, len(np.asarray(positions)))
        return cls(positions, ids, w, inverse_bind, **kwargs)

    # ----------------------------------------------------------------- weight tools
    def unnormalized(self, tolerance: float = 1e-4) -> NDArray[np.int64]:
        """Ids of the vertices whose weights do not sum to 1 within `tolerance`."""
        return wt.unnormalized_vertices(self.weights, tolerance)

    def normalized(self) -> Skin:
        """A copy whose weights sum to 1 at every vertex."""
        return self.replace(weights=wt.normalize_weights(self.weights))

    def pruned(self, k: int) -> Skin:
        """A copy keeping each vertex's k heaviest influences, renormalised."""
        ids, w = wt.prune_influences(self.bone_ids, self.weights, k)
        return self.replace(bone_ids=ids, weights=w)

    # ----------------------------------------------------------------- deforming
    def skinning_matrices(self, world: ArrayLike) -> NDArray[np.float64]:
        """world (..., J, D+1, D+1) times the inverse bind matrices: mesh space at bind time ->
        world space in the pose, shape (..., J, D+1, D+1), float64."""
        w = np.asarray(world)
        want = (self.n_bones, self.dim + 1, self.dim + 1)
        if w.ndim < 3 or w.shape[-3:] != want:
            raise ValueError(f"world must have shape (..., {', '.join(map(str, want))}) for "
                             f"this skin, got {w.shape}")
        w = w.astype(np.float64, copy=False)
        finite = np.isfinite(w).all(axis=(-1, -2)).reshape(-1, self.n_bones).all(axis=0)
        if not finite.all():
            raise ValueError(f"bone {int(np.flatnonzero(~finite)[0])}: world matrix is not "
                             "finite")
        return w @ self.inverse_bind

    def deform(self, world: ArrayLike, method: str = "lbs", *, backend: str = "numba",
               dtype: DTypeLike | None = None, out: NDArray | None = None,
               morph_weights: ArrayLike | None = None) -> NDArray:
        """Vertex positions in the pose(s) given by world matrices, shape (..., V, D).

        world: (..., J, D+1, D+1) from :func:`bones.fk`, any leading batch shape.
        method: "lbs", linear blend v' = Σ wᵢ Mᵢ v with Mᵢ = worldᵢ · inverse_bindᵢ; or
        "dqs", dual-quaternion skinning (rigid parts blended as dual quaternions with the
        antipodal sign fix, any stretch blended linearly first).
        backend: "numba" (parallel kernels, the default) or "numpy" (the reference).
        dtype: float32 or float64; by default float32 when world is float32, else float64.
        out: optional C-contiguous array of the result's shape and dtype to write into.
        morph_weights: for a skin with :attr:`morphs`, the target weights (..., T),
        broadcast against world's batch shape (None: the default weights). The targets
        move the mesh first, then the bones skin it (the glTF order): v = base + Σ_t w_t
        delta_t, then v' = Σ wᵢ Mᵢ v. ValueError for weights on a skin without targets.
        """
        dt = _result_dtype(world, dtype)
        if (method == "lbs" and backend == "numba" and self.dim == 3 and self.morphs is None
                and morph_weights is None):
            fast = self._lbs_3d(world, dt, out)
            if fast is not None:
                return fast
        mats = self.skinning_matrices(world)
        return self._run(mats, method, backend, dt, out, normals=False,
                         morph_weights=morph_weights)

    def _lbs_3d(self, world: ArrayLike, dt: np.dtype, out: NDArray | None) -> NDArray | None:
        """:meth:`deform`'s LBS of a 3D skin without targets, straight from the world
        matrices (:func:`bones.skin.deformer.lbs_from_world`); None where world is not a
        finite float array of this skin's shape or `out` does not fit (the general path
        then checks them and says why)."""
        w = np.asarray(world)
        want = (self.n_bones, 4, 4)
        if (w.ndim < 3 or w.shape[-3:] != want or w.dtype not in (np.float32, np.float64)
                or not math.isfinite(np.add.reduce(w, axis=None, dtype=np.float64))):
            return None
        batch = w.shape[:-3]
        shape = (*batch, self.n_vertices, 3)
        if out is not None and (out.shape != shape or out.dtype != dt
                                or not out.flags.c_contiguous):
            return None
        from bones.skin.deformer import lbs_from_world

        n = math.prod(batch)
        result = np.empty(shape, dtype=dt) if out is None else out
        lbs_from_world(np.ascontiguousarray(w).reshape(n, *want), self.inverse_bind,
                       kernel_inputs(self, dt, False), np.empty((n, *want), dtype=dt),
                       result.reshape(n, self.n_vertices, 3), no_normals(dt))
        return result

    def deform_normals(self, world: ArrayLike, method: str = "lbs", *, backend: str = "numba",
                       dtype: DTypeLike | None = None, out: NDArray | None = None,
                       morph_weights: ArrayLike | None = None) -> NDArray:
        """Unit vertex normals (3D skins with normals) in the pose(s), shape (..., V, 3).

        Normals move by the inverse transpose of each bone's linear part (scaled to unit
        size, so a uniformly scaled bone turns normals by its rotation alone): under
        "lbs" those matrices are blended, under "dqs" the blended rotation turns the normal
        after the blended inverse-transposed stretch. Morph targets' normal deltas are
        added first (as :meth:`deform` does with positions). Arguments as for
        :meth:`deform`.
        """
        if self.normals is None:
            raise ValueError(f"skin {self.name!r} has no normals")
        dt = _result_dtype(world, dtype)
        mats = self.skinning_matrices(world)
        return self._run(mats, method, backend, dt, out, normals=True,
                         morph_weights=morph_weights)

    def deformer(self, method: str = "lbs", *, shape: tuple[int, ...] = (),
                 dtype: DTypeLike = np.float32, normals: bool = False) -> Deformer:
        """Skinning prepared for poses of batch `shape`, kept buffers and all: see
        :class:`bones.skin.deformer.Deformer`. It skins the unmorphed mesh: for a skin with
        :attr:`morphs`, :meth:`deform` with ``morph_weights`` applies them."""
        from bones.skin.deformer import Deformer

        return Deformer(self, method, shape=shape, dtype=dtype, normals=normals)

    def _morph_rows(self, mats: NDArray[np.float64], morph_weights: ArrayLike | None,
                    normals: bool) -> tuple[NDArray[np.float64], NDArray | None]:
        """(mats broadcast to the batch of mats and weights, the weights (n, T) of each of
        its n poses), or (mats, None) where no target moves the mesh (no targets, no
        deltas for the attribute, or weights all zero)."""
        m = self.morphs
        if m is None:
            if morph_weights is not None:
                raise ValueError(f"skin {self.name!r} has no morph targets to weight")
            return mats, None
        w = m.check_weights(morph_weights)
        batch = np.broadcast_shapes(mats.shape[:-3], w.shape[:-1])
        mats = np.broadcast_to(mats, (*batch, *mats.shape[-3:]))
        if (normals and m.normals is None) or not w.any():
            return mats, None
        rows = np.ascontiguousarray(np.broadcast_to(w, (*batch, m.n_targets))
                                    ).reshape(-1, m.n_targets)
        return mats, rows

    def _run(self, mats: NDArray[np.float64], method: str, backend: str, dt: np.dtype,
             out: NDArray | None, normals: bool, morph_weights: ArrayLike | None = None
             ) -> NDArray:
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        mats, rows = self._morph_rows(mats, morph_weights, normals)
        batch = mats.shape[:-3]
        n = int(np.prod(batch, dtype=np.int64))
        shape = (*batch, self.n_vertices, self.dim)
        if out is not None and (out.shape != shape or out.dtype != dt
                                or not out.flags.c_contiguous):
            raise ValueError(f"out must be a C-contiguous {dt} array of shape {shape}")
        flat = mats.reshape(n, self.n_bones, self.dim + 1, self.dim + 1)
        if self.dim == 2:
            flat = embed_2d(flat)
        inputs = kernel_inputs(self, dt, normals)
        direct = out is not None and self.dim == 3 and backend == "numba"
        result = out.reshape(n, self.n_vertices, 3) if direct else None
        run = run_lbs if method == "lbs" else run_dqs
        if rows is None:
            result = run(flat, inputs, dt, backend, normals, result)
        else:
            from bones.skin.morphs import run_morphed

            result = run_morphed(self.morphs, rows, flat, inputs, dt, backend,
                                          normals, result, run, method)
        if normals:
            length = np.linalg.norm(result, axis=-1, keepdims=True)
            result /= np.where(length > 0, length, 1).astype(dt)
        if direct:
            return out
        final = result[..., : self.dim].reshape(shape)
        if out is None:
            return np.ascontiguousarray(final)
        out[...] = final
        return out


class Influences(NamedTuple):
    """A skin's per-vertex inputs in the kernels' layout, made once per dtype and kept.

    ids (V, K) unsigned bone ids, heaviest influence first, padding as bone 0; weights
    (V, K) in the kernel dtype, 0 in padding; points (V, 3) positions (or normals), a 2D
    skin's in the z = 0 plane."""

    ids: NDArray
    weights: NDArray
    points: NDArray


def _result_dtype(world: ArrayLike, dtype: DTypeLike | None) -> np.dtype:
    if dtype is None:
        dtype = np.float32 if np.asarray(world).dtype == np.float32 else np.float64
    dt = np.dtype(dtype)
    if dt not in (np.float32, np.float64):
        raise ValueError(f"dtype must be float32 or float64, got {dt}")
    return dt


def kernel_inputs(skin: Skin, dt: np.dtype, normals: bool) -> Influences:
    """The skin's :class:`Influences` for a dtype, of its positions or its normals; kept on
    the skin once made. Each vertex's influences are sorted heaviest first and the columns
    in which every weight is 0 are left out."""
    cache = skin.__dict__.setdefault("_kernel_cache", {})
    key = (dt, normals)
    if key not in cache:
        ids, w = wt.sort_influences(skin.bone_ids, skin.weights)
        # heaviest first: the columns past the most influences any vertex has weigh 0
        used = int((w > 0).sum(axis=1).max(initial=1))
        ids, w = ids[:, :used], w[:, :used]
        ids = np.ascontiguousarray(np.where(ids < 0, 0, ids), dtype=_id_dtype(skin.n_bones))
        w = np.ascontiguousarray(w, dtype=dt)     # padding weighs 0 already
        src = skin.normals if normals else skin.positions
        points = np.zeros((skin.n_vertices, 3), dtype=dt)
        points[:, : src.shape[1]] = src
        cache[key] = Influences(ids, w, points)
    return cache[key]


def _id_dtype(n_bones: int) -> type:
    """The narrowest unsigned type for bone ids: fewer bytes to read per vertex, and no
    negative-index checks in the kernels."""
    return np.uint8 if n_bones <= 256 else np.uint16 if n_bones <= 65536 else np.uint32


def normal_linear(lin: NDArray[np.float64]) -> NDArray[np.float64]:
    """The matrices that carry normals for linear parts (..., 3, 3): the inverse transpose,
    scaled to unit size (a rotation times a uniform scale gives the rotation). Computed as
    the cofactor matrix, so a bone scaled to zero (a common way to hide parts) gives zero
    instead of an error."""
    # column j of the cofactor matrix is the cross product of the columns after j, taken
    # for all three columns at once by rolling columns and rows (np.cross costs ~60 µs a call)
    after, next_after = lin[..., :, [1, 2, 0]], lin[..., :, [2, 0, 1]]
    cof = (after[..., [1, 2, 0], :] * next_after[..., [2, 0, 1], :]
           - after[..., [2, 0, 1], :] * next_after[..., [1, 2, 0], :])
    det = (lin[..., :, 0] * cof[..., :, 0]).sum(axis=-1)
    cof *= np.where(det < 0, -1.0, 1.0)[..., None, None]
    size = np.linalg.norm(cof, axis=(-2, -1)) / np.sqrt(3.0)
    return cof / np.where(size > 0, size, 1.0)[..., None, None]


def run_lbs(flat: NDArray[np.float64], inputs: Influences, dt: np.dtype, backend: str,
            normals: bool, out: NDArray | None) -> NDArray:
    """LBS of inputs' points by the (N, J, 4, 4) matrices `flat` (normal matrices made from
    them when `normals`), (N, V, 3) of dtype dt, into `out` where given (Numba backend)."""
    if normals:
        flat = flat.copy()
        flat[..., :3, :3] = normal_linear(flat[..., :3, :3])
        flat[..., :3, 3] = 0.0
    if backend == "numpy":
        mats = np.ascontiguousarray(flat[..., :3, :], dtype=dt)
        return reference.lbs(mats, *inputs).astype(dt, copy=False)
    return lbs_columns(np.ascontiguousarray(np.swapaxes(flat, -1, -2), dtype=dt), inputs, dt,
                       out)


def lbs_columns(columns: NDArray, inputs: Influences, dt: np.dtype, out: NDArray | None
                ) -> NDArray:
    """The Numba LBS kernel on (N, J, 4, 4) transposed skinning matrices `columns` of dtype
    dt: positions (N, V, 3), into `out` where given."""
    from bones.skin import _kernels

    if out is None:
        out = np.empty((len(columns), len(inputs.points), 3), dtype=dt)
    _kernels.LBS(out.shape[0] * inputs.ids.size, columns.reshape(len(columns), -1),
                 inputs, out.reshape(len(out), -1), *no_normals(dt))
    return out


def no_normals(dt: np.dtype) -> tuple[NDArray, NDArray, NDArray]:
    """The normal arguments of the LBS kernel for a positions-only call: no normal matrices,
    (normal_mats (0, 0), normals (0, 3), out_normals (0, 0))."""
    return np.empty((0, 0), dt), np.empty((0, 3), dt), np.empty((0, 0), dt)


def run_dqs(flat: NDArray[np.float64], inputs: Influences, dt: np.dtype, backend: str,
            normals: bool, out: NDArray | None) -> NDArray:
    """DQS of inputs' points (or, when `normals`, turning them as normals) by the (N, J, 4,
    4) matrices `flat`, (N, V, 3) of dtype dt, into `out` where given (Numba backend)."""
    real, dual, stretch = dual_quaternions(flat)
    rigid = stretch is None
    if rigid:
        stretch = np.zeros((*real.shape[:-1], 3, 3))      # not read by the kernel
    if normals:
        dual = np.zeros_like(dual)
        if not rigid:
            stretch = normal_linear(stretch)
    real, dual, stretch = (np.ascontiguousarray(a, dtype=dt) for a in (real, dual, stretch))
    if backend == "numpy":
        return reference.dqs(real, dual, None if rigid else stretch,
                             *inputs).astype(dt, copy=False)
    from bones.skin import _kernels

    if out is None:
        out = np.empty((len(real), len(inputs.points), 3), dtype=dt)
    n = len(real)
    dq = np.concatenate([real, dual], axis=-1).reshape(n, -1)
    _kernels.DQS(out.shape[0] * inputs.ids.size, dq, stretch.reshape(n, -1), not rigid, inputs,
                 out)
    return out

