"""World and bone colliders: the shapes contacts and springs keep bones out of.

World colliders are fixed in the world (the caller may replace them between frames, e.g. a
wall dragged in the editor): :class:`Plane` (a half-plane in 2D), :class:`Sphere` (a circle
in 2D), :class:`Capsule` (a segment swept by a radius; :func:`Segment` is one of radius 0)
and :class:`Box` (a rectangle in 2D). Each is solid on its inside: a plane's solid side is
the one its normal points away from.

Bone colliders ride on a bone (VRM spring bone colliders): :class:`BoneSphere` and
:class:`BoneCapsule`, offsets in the bone's local frame.

Every collider packs into one float64 row of :data:`COLUMNS` numbers (3D throughout, z = 0
for a 2D one) that the kernels and the NumPy reference read: kind, a (3), b (3), radius,
rotation (w, x, y, z). Distances are in the skeleton's units.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.math.quaternion import rotate_vectors

#: Collider kinds in a packed row's first column.
PLANE, SPHERE, CAPSULE, BOX = 0, 1, 2, 3
#: Columns of a packed collider row: kind, a (3), b (3), radius, rotation (4).
COLUMNS = 12


def _vector(value: ArrayLike, name: str, dim: int | None = None) -> NDArray[np.float64]:
    """`value` as a finite 2- or 3-vector (of `dim` components where given); ValueError
    naming `name` otherwise."""
    try:
        v = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a 2- or 3-vector of numbers, got {value!r}") from None
    if v.shape not in ((2,), (3,)) or (dim is not None and v.shape != (dim,)):
        want = f"a {dim}-vector" if dim else "a 2- or 3-vector"
        raise ValueError(f"{name} must be {want}, got shape {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    v.setflags(write=False)
    return v


def _radius(value: float, name: str, positive: bool = True) -> float:
    """`value` as a finite radius, > 0 (or >= 0 where not `positive`)."""
    try:
        r = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(r) or r < 0.0 or (positive and r == 0.0):
        bound = "> 0" if positive else ">= 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return r


def _pad3(v: NDArray[np.float64]) -> list[float]:
    return [float(v[0]), float(v[1]), float(v[2]) if v.shape[0] == 3 else 0.0]


@dataclass(frozen=True)
class Plane:
    """The half-space behind `normal` through `point` (a half-plane in 2D): points p with
    ``dot(p - point, normal) < 0`` are inside. The normal is made unit; a zero one is a
    ValueError."""

    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    name: str = "plane"

    def __init__(self, point: ArrayLike, normal: ArrayLike, name: str = "plane") -> None:
        p = _vector(point, "point")
        n = _vector(normal, "normal", p.shape[0])
        length = float(np.linalg.norm(n))
        if length < 1e-12:
            raise ValueError(f"normal must be a non-zero vector, got {n.tolist()}")
        n = n / length
        n.setflags(write=False)
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "normal", n)
        object.__setattr__(self, "name", str(name))

    @property
    def dim(self) -> int:
        return int(self.point.shape[0])

    def packed(self) -> NDArray[np.float64]:
        """The packed row (:data:`COLUMNS`,)."""
        return np.array([PLANE, *_pad3(self.point), *_pad3(self.normal), 0.0, 1, 0, 0, 0],
                        dtype=np.float64)


@dataclass(frozen=True)
class Sphere:
    """A ball (a disc in 2D) of `radius` > 0 about `center`."""

    center: NDArray[np.float64]
    radius: float
    name: str = "sphere"

    def __init__(self, center: ArrayLike, radius: float, name: str = "sphere") -> None:
        object.__setattr__(self, "center", _vector(center, "center"))
        object.__setattr__(self, "radius", _radius(radius, "radius"))
        object.__setattr__(self, "name", str(name))

    @property
    def dim(self) -> int:
        return int(self.center.shape[0])

    def packed(self) -> NDArray[np.float64]:
        c = _pad3(self.center)
        return np.array([SPHERE, *c, *c, self.radius, 1, 0, 0, 0], dtype=np.float64)


@dataclass(frozen=True)
class Capsule:
    """The points within `radius` of the segment from `a` to `b` (a stadium in 2D).

    radius may be 0 (a bare segment, a thin wall: see :func:`Segment`) where a != b; a
    capsule with a == b and radius 0 has no size and is a ValueError."""

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    radius: float
    name: str = "capsule"

    def __init__(self, a: ArrayLike, b: ArrayLike, radius: float, name: str = "capsule"
                 ) -> None:
        pa = _vector(a, "a")
        pb = _vector(b, "b", pa.shape[0])
        r = _radius(radius, "radius", positive=False)
        if r == 0.0 and float(np.linalg.norm(pb - pa)) < 1e-12:
            raise ValueError("a capsule of radius 0 needs a != b (it would have no size)")
        object.__setattr__(self, "a", pa)
        object.__setattr__(self, "b", pb)
        object.__setattr__(self, "radius", r)
        object.__setattr__(self, "name", str(name))

    @property
    def dim(self) -> int:
        return int(self.a.shape[0])

    def packed(self) -> NDArray[np.float64]:
        return np.array([CAPSULE, *_pad3(self.a), *_pad3(self.b), self.radius, 1, 0, 0, 0],
                        dtype=np.float64)


def Segment(a: ArrayLike, b: ArrayLike, name: str = "segment") -> Capsule:
    """A line segment from `a` to `b` (a != b): a :class:`Capsule` of radius 0."""
    return Capsule(a, b, 0.0, name)


@dataclass(frozen=True)
class Box:
    """A box (a rectangle in 2D) about `center` with half sizes `half_size` (each > 0),
    turned by `rotation`: radians counter-clockwise in 2D, a unit quaternion (w, x, y, z) in
    3D (normalised here; a zero one is a ValueError)."""

    center: NDArray[np.float64]
    half_size: NDArray[np.float64]
    rotation: NDArray[np.float64]
    name: str = "box"

    def __init__(self, center: ArrayLike, half_size: ArrayLike,
                 rotation: float | ArrayLike | None = None, name: str = "box") -> None:
        c = _vector(center, "center")
        h = _vector(half_size, "half_size", c.shape[0])
        if not (h > 0).all():
            raise ValueError(f"half_size must be > 0 on every axis, got {h.tolist()}")
        if c.shape[0] == 2:
            angle = 0.0 if rotation is None else _angle(rotation)
            q = np.array([math.cos(0.5 * angle), 0.0, 0.0, math.sin(0.5 * angle)])
        else:
            q = np.array([1.0, 0.0, 0.0, 0.0] if rotation is None else rotation,
                         dtype=np.float64)
            if q.shape != (4,) or not np.isfinite(q).all() or np.linalg.norm(q) < 1e-12:
                raise ValueError(f"rotation must be a non-zero finite quaternion (w, x, y, z), "
                                 f"got {rotation!r}")
            q = q / np.linalg.norm(q)
        q.setflags(write=False)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "half_size", h)
        object.__setattr__(self, "rotation", q)
        object.__setattr__(self, "name", str(name))

    @property
    def dim(self) -> int:
        return int(self.center.shape[0])

    def packed(self) -> NDArray[np.float64]:
        return np.array([BOX, *_pad3(self.center), *_pad3(self.half_size), 0.0,
                         *self.rotation], dtype=np.float64)


def _angle(value: object) -> float:
    try:
        a = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"rotation must be an angle in radians, got {value!r}") from None
    if not math.isfinite(a):
        raise ValueError(f"rotation must be finite, got {value!r}")
    return a


@dataclass(frozen=True)
class BoneSphere:
    """A sphere of `radius` >= 0 carried by `bone` (name or id), its centre at `offset` in
    the bone's local frame (VRM's sphere collider; a particle keeps its own hit radius
    from it, so a radius of 0, a point, still holds it off)."""

    bone: str | int
    offset: tuple[float, ...]
    radius: float
    name: str = "bone sphere"

    def __init__(self, bone: str | int, offset: ArrayLike, radius: float,
                 name: str = "bone sphere") -> None:
        object.__setattr__(self, "bone", bone)
        object.__setattr__(self, "offset", tuple(_vector(offset, "offset").tolist()))
        object.__setattr__(self, "radius", _radius(radius, "radius", positive=False))
        object.__setattr__(self, "name", str(name))


@dataclass(frozen=True)
class BoneCapsule:
    """A capsule of `radius` >= 0 carried by `bone`, from `offset` to `tail` in the bone's
    local frame (VRM's capsule collider)."""

    bone: str | int
    offset: tuple[float, ...]
    tail: tuple[float, ...]
    radius: float
    name: str = "bone capsule"

    def __init__(self, bone: str | int, offset: ArrayLike, tail: ArrayLike, radius: float,
                 name: str = "bone capsule") -> None:
        object.__setattr__(self, "bone", bone)
        object.__setattr__(self, "offset", tuple(_vector(offset, "offset").tolist()))
        object.__setattr__(self, "tail", tuple(_vector(tail, "tail").tolist()))
        object.__setattr__(self, "radius", _radius(radius, "radius", positive=False))
        object.__setattr__(self, "name", str(name))


WorldCollider = Plane | Sphere | Capsule | Box
BoneCollider = BoneSphere | BoneCapsule
WORLD_TYPES = (Plane, Sphere, Capsule, Box)


def pack(colliders: Sequence[WorldCollider], dim: int) -> NDArray[np.float64]:
    """World colliders as packed rows (C, :data:`COLUMNS`); ValueError naming the first one
    that is not a world collider or not `dim`-dimensional."""
    rows = np.zeros((len(colliders), COLUMNS))
    for i, c in enumerate(colliders):
        if not isinstance(c, WORLD_TYPES):
            raise ValueError(f"colliders[{i}] must be a Plane, Sphere, Capsule or Box, got "
                             f"{type(c).__name__}")
        if c.dim != dim:
            raise ValueError(f"colliders[{i}] ({c.name!r}) is {c.dim}D, the skeleton {dim}D")
        rows[i] = c.packed()
    return rows


# --------------------------------------------------------------------- NumPy reference
def signed_distance(packed: NDArray[np.float64], points: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Signed distance (negative inside) from 3D `points` (..., 3) to packed collider rows
    (12,) or (..., 12) of one kind (broadcast against the points), and the unit outward
    normal (..., 3) at the nearest surface point: the NumPy reference of the kernels'
    ``signed_distance``."""
    packed = np.asarray(packed, dtype=np.float64)
    kind = int(packed.reshape(-1, COLUMNS)[0, 0])
    a, b, r, q = packed[..., 1:4], packed[..., 4:7], packed[..., 7], packed[..., 8:12]
    p = np.asarray(points, dtype=np.float64)
    if kind == PLANE:
        d = np.einsum("...i,...i->...", p - a, b)
        return d, np.broadcast_to(b, p.shape).copy()
    if kind == BOX:
        return _box_distance(p, a, b, q)
    if kind == SPHERE:
        closest = np.broadcast_to(a, p.shape)
    else:
        ab = b - a
        t = np.clip(np.einsum("...i,...i->...", p - a, ab)
                    / np.maximum(np.einsum("...i,...i->...", ab, ab), 1e-300), 0.0, 1.0)
        closest = a + t[..., None] * ab
    v = p - closest
    n = np.linalg.norm(v, axis=-1)
    safe = np.where(n > 1e-300, n, 1.0)
    normal = np.where((n > 1e-300)[..., None], v / safe[..., None], np.array([0.0, 1.0, 0.0]))
    return n - r, normal


def _box_distance(p: NDArray[np.float64], center: NDArray[np.float64],
                  half: NDArray[np.float64], q: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    local = rotate_vectors(conj, p - center)
    # 2D boxes (z half size 0) ignore z
    flat = np.broadcast_to(half[..., 2] == 0.0, local.shape[:-1])
    local = local.copy()
    local[..., 2] = np.where(flat, 0.0, local[..., 2])
    excess = np.abs(local) - half
    excess[..., 2] = np.where(flat, -np.inf, excess[..., 2])
    outside = np.maximum(excess, 0.0)
    out_len = np.linalg.norm(outside, axis=-1)
    inner = np.max(excess, axis=-1)
    d = np.where(out_len > 0.0, out_len, inner)
    sign = np.where(local < 0.0, -1.0, 1.0)
    axis = np.argmax(excess, axis=-1)
    inside_n = np.zeros(local.shape)
    np.put_along_axis(inside_n, axis[..., None], np.take_along_axis(sign, axis[..., None], -1),
                      -1)
    safe = np.where(out_len > 0.0, out_len, 1.0)
    out_n = sign * outside / safe[..., None]
    local_n = np.where((out_len > 0.0)[..., None], out_n, inside_n)
    return d, rotate_vectors(q, local_n)
