"""`Morphs`: the morph targets (blend shapes) of one mesh, kept sparse.

A target moves some vertices by per-vertex deltas; a mesh with weights w (T,) is
``base + Σ_t w_t · delta_t`` (the glTF rule, applied before skinning). Each target keeps
only the vertices it moves, in CSR layout: target t owns entries ``offsets[t]:offsets[t+1]``
of ``indices`` (vertex ids, strictly increasing within a target) and of the delta arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.skin.skin import _array

ATTRIBUTES = ("positions", "normals", "tangents")
#: Weighted target entries (poses × moved vertices) below which :meth:`Morphs.apply` runs
#: NumPy rather than the Numba kernel (no Numba import for small work).
NUMPY_ENTRIES = 1 << 18


class Morphs:
    """The morph targets of one mesh of V vertices.

    - ``names`` (T,) target names (glTF ``extras.targetNames``; "target{t}" where unnamed).
    - ``weights`` (T,) default weights (the glTF mesh's or node's ``weights``; 0 by default).
    - ``vertex_count`` V, the mesh's vertex count.
    - ``offsets`` (T+1,) int64: target t's entries are ``offsets[t]:offsets[t+1]``.
    - ``indices`` (N,) int64 vertex id of each entry, strictly increasing within a target.
    - ``positions`` (N, D) position deltas in mesh units; optional ``normals`` (N, D) and
      ``tangents`` (N, 3) deltas (3D).
    - ``mesh``: the name under which clips key this mesh's weight tracks (the glTF mesh's
      name, shared by all its primitives); "" means the skin's own name.

    Arrays are read-only. Bad input raises ValueError naming the target and the entry.
    """

    def __init__(self, vertex_count: int, offsets: ArrayLike, indices: ArrayLike,
                 positions: ArrayLike, *, normals: ArrayLike | None = None,
                 tangents: ArrayLike | None = None, names: Sequence[str] | None = None,
                 weights: ArrayLike | None = None, mesh: str = "") -> None:
        self.vertex_count = int(vertex_count)
        self.offsets = _array(offsets, np.int64)
        self.indices = _array(indices, np.int64)
        self.positions = _array(positions, np.float64)
        self.normals = None if normals is None else _array(normals, np.float64)
        self.tangents = None if tangents is None else _array(tangents, np.float64)
        n_targets = len(self.offsets) - 1
        self.names = (tuple(f"target{t}" for t in range(n_targets)) if names is None
                      else tuple(str(n) for n in names))
        self.weights = _array(np.zeros(max(n_targets, 0)) if weights is None else weights,
                               np.float64)
        self.mesh = str(mesh)
        self._validate()

    def _validate(self) -> None:
        off, idx, v = self.offsets, self.indices, self.vertex_count
        if v < 0:
            raise ValueError(f"vertex_count must be >= 0, got {v}")
        if off.ndim != 1 or len(off) < 1 or off[0] != 0 or (np.diff(off) < 0).any():
            raise ValueError("offsets must be (T+1,) non-decreasing from 0, got "
                             f"{off.tolist()[:8]}")
        n = int(off[-1])
        if idx.shape != (n,):
            raise ValueError(f"indices must have shape ({n},) (offsets[-1]), got {idx.shape}")
        t_of = self.target_of_entries()
        if n:
            outside = (idx < 0) | (idx >= v)
            if outside.any():
                e = int(np.flatnonzero(outside)[0])
                raise ValueError(f"target {self._name(t_of[e])}: entry {e - off[t_of[e]]} "
                                 f"moves vertex {int(idx[e])}, but the mesh has {v} vertices")
            same = t_of[1:] == t_of[:-1]
            back = same & (idx[1:] <= idx[:-1])
            if back.any():
                e = int(np.flatnonzero(back)[0]) + 1
                raise ValueError(f"target {self._name(t_of[e])}: vertex ids must be strictly "
                                 f"increasing (entry {e - off[t_of[e]]}: {int(idx[e])})")
        for attr in ATTRIBUTES:
            arr = getattr(self, attr)
            if arr is None:
                continue
            width = (3,) if attr == "tangents" else (2, 3)
            if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] not in width:
                raise ValueError(f"{attr} deltas must have shape ({n}, "
                                 f"{'|'.join(map(str, width))}), got {arr.shape}")
            bad = ~np.isfinite(arr)
            if bad.any():
                e = int(np.flatnonzero(bad.any(axis=1))[0])
                raise ValueError(f"target {self._name(t_of[e])}: {attr} delta of vertex "
                                 f"{int(idx[e])} is {arr[e].tolist()}, not finite")
        if self.normals is not None and self.normals.shape[1] != self.dim:
            raise ValueError(f"normals deltas have width {self.normals.shape[1]}, positions "
                             f"{self.dim}")
        if len(self.names) != self.n_targets:
            raise ValueError(f"{len(self.names)} names for {self.n_targets} targets")
        w = self.weights
        if w.shape != (self.n_targets,) or not np.isfinite(w).all():
            raise ValueError(f"weights must be {self.n_targets} finite numbers (one per "
                             f"target), got {w.tolist()[:8]}")

    def _name(self, t: int) -> str:
        t = int(t)
        return f"{t} ({self.names[t]!r})" if t < len(self.names) else str(t)

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_dense(cls, positions: ArrayLike, *, normals: ArrayLike | None = None,
                   tangents: ArrayLike | None = None, **kwargs: Any) -> Morphs:
        """Targets from dense deltas (T, V, D) (normals (T, V, D), tangents (T, V, 3)):
        each target keeps the vertices where any of its deltas is not zero. `kwargs` as the
        constructor's (names, weights, mesh)."""
        p = np.asarray(positions, dtype=np.float64)
        if p.ndim != 3:
            raise ValueError(f"positions deltas must have shape (T, V, D), got {p.shape}")
        dense = {"positions": p}
        for attr, arr in (("normals", normals), ("tangents", tangents)):
            if arr is not None:
                dense[attr] = np.asarray(arr, dtype=np.float64)
                if dense[attr].shape[:2] != p.shape[:2]:
                    raise ValueError(f"{attr} deltas must have shape ({p.shape[0]}, "
                                     f"{p.shape[1]}, D), got {dense[attr].shape}")
        moved = np.zeros(p.shape[:2], dtype=bool)
        for arr in dense.values():
            moved |= (arr != 0).any(axis=2)
        t, v = np.nonzero(moved)
        offsets = np.concatenate([[0], np.cumsum(moved.sum(axis=1))])
        parts = {attr: arr[t, v] for attr, arr in dense.items()}
        return cls(p.shape[1], offsets, v, parts.pop("positions"), **parts, **kwargs)

    @classmethod
    def from_targets(cls, vertex_count: int, targets: Sequence[dict[str, ArrayLike]],
                     **kwargs: Any) -> Morphs:
        """Targets from one dict per target: ``indices`` (n,) vertex ids, increasing, and
        ``positions`` (n, D), optional ``normals`` and ``tangents`` deltas (n, D) of those
        vertices (2D arrays, (0, D) for a target that moves nothing). `kwargs` as the
        constructor's (names, weights, mesh)."""
        counts = [len(np.asarray(t["indices"])) for t in targets]
        offsets = np.concatenate([[0], np.cumsum(counts, dtype=np.int64)])
        joined: dict[str, Any] = {"indices": np.concatenate(
            [np.asarray(t["indices"], dtype=np.int64).reshape(-1) for t in targets]
            or [np.zeros(0, np.int64)])}
        for attr in ATTRIBUTES:
            have = [t.get(attr) is not None for t in targets]
            if attr == "positions" or any(have):
                if not all(have):
                    raise ValueError(f"target {have.index(False)}: no {attr} (every target "
                                     "needs the same attributes)")
                joined[attr] = np.concatenate([np.asarray(t[attr], dtype=np.float64)
                                               for t in targets] or [np.zeros((0, 3))])
        return cls(vertex_count, offsets, joined.pop("indices"), joined.pop("positions"),
                   **joined, **kwargs)

    # ----------------------------------------------------------------- shape
    @property
    def n_targets(self) -> int:
        """T, the number of targets."""
        return len(self.offsets) - 1

    @property
    def dim(self) -> int:
        """D of the position deltas, 2 or 3."""
        return self.positions.shape[1]

    @property
    def entries(self) -> int:
        """N, the number of (target, vertex) entries kept."""
        return len(self.indices)

    def target_of_entries(self) -> NDArray[np.int64]:
        """The target of each entry, (N,)."""
        return np.repeat(np.arange(self.n_targets), np.diff(self.offsets))

    def moved(self, t: int) -> NDArray[np.int64]:
        """The vertex ids target t moves, (n,)."""
        return self.indices[self.offsets[t]:self.offsets[t + 1]]

    def describe(self) -> list[str]:
        """One line per target for ``bones info``: name, default weight, vertices moved."""
        return [f"{name}: weight {w:.4g}, moves {int(c)} vertices"
                for name, w, c in zip(self.names, self.weights, np.diff(self.offsets),
                                      strict=True)]

    def __repr__(self) -> str:
        return (f"Morphs({self.n_targets} targets of {self.vertex_count} vertices, "
                f"{self.entries} entries)")

    def replace(self, **changes: Any) -> Morphs:
        """A copy with some constructor arguments changed."""
        fields = {f: getattr(self, f) for f in ("vertex_count", "offsets", "indices",
                                                 "positions", "normals", "tangents", "names",
                                                 "weights", "mesh")}
        fields.update(changes)
        return Morphs(**fields)

    # ----------------------------------------------------------------- evaluation
    def deltas(self, attribute: str = "positions") -> NDArray[np.float64]:
        """The (N, D) deltas of an attribute ("positions", "normals" or "tangents")."""
        if attribute not in ATTRIBUTES:
            raise ValueError(f"attribute must be one of {ATTRIBUTES}, got {attribute!r}")
        arr = getattr(self, attribute)
        if arr is None:
            raise ValueError(f"the targets have no {attribute} deltas")
        return arr

    def dense(self, attribute: str = "positions") -> NDArray[np.float64]:
        """The deltas as a dense (T, V, D) array (zero where a target does not move a
        vertex)."""
        d = self.deltas(attribute)
        out = np.zeros((self.n_targets, self.vertex_count, d.shape[1]))
        out[self.target_of_entries(), self.indices] = d
        return out

    def check_weights(self, weights: ArrayLike | None) -> NDArray[np.float64]:
        """`weights` (..., T) as float64 (the default weights where None); ValueError for
        another last axis or values that are not finite."""
        if weights is None:
            return self.weights
        w = np.asarray(weights, dtype=np.float64)
        if w.ndim < 1 or w.shape[-1] != self.n_targets:
            raise ValueError(f"morph weights must have shape (..., {self.n_targets}), got "
                             f"{w.shape}")
        if not np.isfinite(w).all():
            raise ValueError("morph weights must be finite")
        return w

    def apply(self, base: ArrayLike, weights: ArrayLike | None = None, *,
              attribute: str = "positions", backend: str = "auto",
              out: NDArray | None = None) -> NDArray:
        """``base + Σ_t weights[..., t] · delta_t``: base (V, D) (positions, normals or
        tangents, as `attribute` says) morphed by weights (..., T) (None: the default
        weights), (..., V, D) float64. Normals and tangents are not renormalised.

        backend: "numba" (the sparse kernel, parallel over weight rows), "numpy" (the
        reference), or "auto": NumPy for small work (under :data:`NUMPY_ENTRIES` weighted
        entries), else Numba. out: optional C-contiguous float32 or float64 array of the
        result's shape to write into (and compute in).
        """
        d = self.deltas(attribute)
        b = np.asarray(base, dtype=np.float64)
        if b.shape != (self.vertex_count, d.shape[1]):
            raise ValueError(f"base must have shape ({self.vertex_count}, {d.shape[1]}), got "
                             f"{b.shape}")
        w = self.check_weights(weights)
        shape = (*w.shape[:-1], *b.shape)
        if out is not None and (out.shape != shape or out.dtype not in (np.float32, np.float64)
                                or not out.flags.c_contiguous):
            raise ValueError(f"out must be a C-contiguous float32 or float64 array of shape "
                             f"{shape}")
        rows = w.reshape(-1, self.n_targets)
        flat = None if out is None else out.reshape(-1, *b.shape)
        result = morph_rows(rows, self.offsets, kernel_indices(self), d, b, backend, flat)
        return result.reshape(shape) if out is None else out


def morph_rows(rows: NDArray[np.float64], offsets: NDArray[np.int64],
               indices: NDArray[np.int32], deltas: NDArray[np.float64],
               base: NDArray[np.float64], backend: str, out: NDArray | None = None
               ) -> NDArray:
    """base (V, C) morphed by each row of weights rows (R, T) with CSR targets (offsets
    (T+1,), indices (N,) int32 (:func:`kernel_indices`), deltas (N, C)): (R, V, C), into
    `out` where given (in its dtype, else float64), on `backend` as :meth:`Morphs.apply`
    takes it."""
    if backend == "auto":
        backend = "numpy" if len(rows) * len(indices) < NUMPY_ENTRIES else "numba"
    if backend not in ("numpy", "numba"):
        raise ValueError(f"backend must be 'auto', 'numba' or 'numpy', got {backend!r}")
    dt = np.float64 if out is None else out.dtype
    if backend == "numpy":
        result = morph_numpy(rows, offsets, indices, deltas.astype(dt, copy=False),
                             base.astype(dt, copy=False))
        if out is None:
            return result
        out[...] = result
        return out
    from bones.skin import _morph_kernels

    if out is None:
        out = np.empty((len(rows), *base.shape))
    _morph_kernels.morph(np.ascontiguousarray(rows, dtype=dt), offsets, indices,
                         np.ascontiguousarray(deltas, dtype=dt),
                         np.ascontiguousarray(base, dtype=dt), out)
    return out


def morph_numpy(rows: NDArray, offsets: NDArray[np.int64], indices: NDArray[np.int64],
                deltas: NDArray, base: NDArray) -> NDArray:
    """The reference: base (V, C) plus, per row of weights rows (R, T), each target's
    weighted deltas (N, C) at its vertices, (R, V, C) in base's dtype. One vectorised step
    per target (over all rows and the target's vertices)."""
    out = np.empty((len(rows), *base.shape), dtype=base.dtype)
    out[:] = base
    for t in range(len(offsets) - 1):
        a, b = offsets[t], offsets[t + 1]
        if a < b:
            out[:, indices[a:b]] += rows[:, t, None, None] * deltas[a:b]
    return out


def kernel_indices(morphs: Morphs) -> NDArray[np.int32]:
    """The targets' vertex ids as int32 (the kernels' layout: fewer bytes per entry); kept
    on the targets once made."""
    cache = morphs.__dict__.setdefault("_padded", {})
    if "indices" not in cache:
        cache["indices"] = morphs.indices.astype(np.int32)
    return cache["indices"]


def padded_deltas(morphs: Morphs, attribute: str, dt: np.dtype) -> NDArray:
    """An attribute's deltas (N, 3) in dtype dt, a 2D mesh's with z = 0 (the kernels'
    layout); kept on the targets once made."""
    cache = morphs.__dict__.setdefault("_padded", {})
    key = (attribute, np.dtype(dt))
    if key not in cache:
        d = morphs.deltas(attribute)
        out = np.zeros((len(d), 3), dtype=dt)
        out[:, : d.shape[1]] = d
        cache[key] = out
    return cache[key]


def run_morphed(morphs: Morphs, rows: NDArray[np.float64], flat: NDArray[np.float64],
                inputs: Any, dt: np.dtype, backend: str, normals: bool,
                out: NDArray | None, run: Any, method: str) -> NDArray:
    """Skinning of morphed points, (n, V, 3) of dtype dt: the points of `inputs`
    (:class:`bones.skin.skin.Influences`) morphed by weight row k of rows (n, T), then
    skinned by matrix set k of flat (n, J, 4, 4) with `run` (:func:`bones.skin.skin.run_lbs`
    or ``run_dqs``; normals as they say).

    Positions by LBS on the Numba backend take the fused kernel (morph and skin per block
    of vertices). Everything else uses that skinning is affine in the point for each vertex
    and pose (v -> A v + b, with b = 0 for normals): the unmorphed points are skinned, and
    once more moved by each unit axis, which gives A's columns; the result is
    skin(base) + A · delta for the morphed delta of each vertex in each pose.
    """
    attribute = "normals" if normals else "positions"
    deltas = padded_deltas(morphs, attribute, dt)
    if method == "lbs" and not normals and backend == "numba":
        from bones.skin import _morph_kernels

        columns = np.ascontiguousarray(np.swapaxes(flat, -1, -2), dtype=dt)
        if out is None:
            out = np.empty((len(flat), morphs.vertex_count, 3), dtype=dt)
        _morph_kernels.morph_lbs(np.ascontiguousarray(rows, dtype=dt), morphs.offsets,
                                 kernel_indices(morphs), deltas, columns.reshape(len(flat), -1),
                                 inputs, out.reshape(len(out), -1))
        return out
    moved = morph_rows(rows, morphs.offsets, kernel_indices(morphs), deltas.astype(np.float64),
                       np.zeros((morphs.vertex_count, 3)),
                       "numpy" if backend == "numpy" else "auto")
    base = run(flat, inputs, dt, backend, normals, None)
    result = base.astype(np.float64)
    for axis in range(morphs.dim):
        unit = inputs.points.copy()
        unit[:, axis] += 1
        column = run(flat, inputs._replace(points=unit), dt, backend, normals, None) - base
        result += column * moved[..., axis:axis + 1]
    result = result.astype(dt, copy=False)
    if out is None:
        return result
    out[...] = result
    return out
