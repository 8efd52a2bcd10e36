"""Rigid skins: one polygon per bone, moving rigidly with it (the tutorial's first skins).

A polygon is drawn in its bone's frame at angle 0 (the tutorial's horizontal-mesh rule: the
bone starts at the origin and runs along +x for its length), so the bone's world matrix from
:func:`bones.fk` places it. Its first two vertices are where a parent's joint meets it, its
last two where its children's joints meet it (see :mod:`bones.skin.joints`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.skeleton.skeleton import Skeleton
from bones.skin.skin import Skin


@dataclass(frozen=True)
class BonePolygon:
    """A polygon on one bone: ``points`` (N, D) in the bone's frame at angle 0 (N >= 3),
    optional per-vertex ``colors`` (N, 3|4) in 0..1 and ``uv`` (N, 2). ``start`` and ``end``
    are the vertex indices a joint joins to the parent and to the children (the tutorial's
    first two and last two)."""

    bone: int
    points: NDArray[np.float64]
    colors: NDArray[np.float64] | None = None
    uv: NDArray[np.float64] | None = None
    start: tuple[int, int] = (0, 1)
    end: tuple[int, int] = (-2, -1)

    def __post_init__(self) -> None:
        pts = np.array(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3) or len(pts) < 3:
            raise ValueError(f"bone {self.bone}: polygon points must have shape (N >= 3, 2|3), "
                             f"got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"bone {self.bone}: polygon vertex "
                             f"{int(np.argwhere(~np.isfinite(pts))[0, 0])} is not finite")
        object.__setattr__(self, "points", pts)
        for attr, widths in (("colors", (3, 4)), ("uv", (2,))):
            value = getattr(self, attr)
            if value is None:
                continue
            arr = np.array(value, dtype=np.float64)
            if arr.shape[0] != len(pts) or arr.ndim != 2 or arr.shape[1] not in widths:
                raise ValueError(f"bone {self.bone}: polygon {attr} must have shape "
                                 f"({len(pts)}, {'|'.join(map(str, widths))}), got {arr.shape}")
            object.__setattr__(self, attr, arr)
        for attr in ("start", "end"):
            idx = tuple(int(i) for i in getattr(self, attr))
            if len(idx) != 2 or any(not -len(pts) <= i < len(pts) for i in idx):
                raise ValueError(f"bone {self.bone}: polygon {attr} must be two vertex indices "
                                 f"of its {len(pts)} vertices, got {idx}")
            object.__setattr__(self, attr, idx)


@dataclass(frozen=True)
class RigidSkin:
    """Polygons attached to bones of one skeleton, at most one per bone.

    The polygons' vertices are stored end to end: :attr:`points` (P, D), their bones
    :attr:`point_bones` (P,), and polygon p owns vertices ``offsets[p]:offsets[p + 1]``.
    """

    skeleton: Skeleton
    polygons: tuple[BonePolygon, ...]
    _by_bone: dict[int, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        polys = tuple(self.polygons)
        object.__setattr__(self, "polygons", polys)
        by_bone: dict[int, int] = {}
        for p, poly in enumerate(polys):
            name = self.skeleton.names[self.skeleton.index(poly.bone)]
            if poly.points.shape[1] != self.skeleton.dim:
                raise ValueError(f"bone {name!r}: polygon is {poly.points.shape[1]}D, the "
                                 f"skeleton {self.skeleton.dim}D")
            if poly.bone in by_bone:
                raise ValueError(f"bone {name!r} has two polygons")
            by_bone[int(poly.bone)] = p
        object.__setattr__(self, "_by_bone", by_bone)

    def polygon_of(self, bone: int) -> int | None:
        """The index of the polygon on `bone`, or None."""
        return self._by_bone.get(int(bone))

    @cached_property
    def offsets(self) -> NDArray[np.int64]:
        """(n_polygons + 1,) start of each polygon's vertices in :attr:`points`."""
        return np.concatenate([[0], np.cumsum([len(p.points) for p in self.polygons])])

    @cached_property
    def points(self) -> NDArray[np.float64]:
        """All polygon vertices (P, D), each in its bone's frame."""
        if not self.polygons:
            return np.zeros((0, self.skeleton.dim))
        return np.concatenate([p.points for p in self.polygons])

    @cached_property
    def point_bones(self) -> NDArray[np.int64]:
        """The bone of every vertex, (P,)."""
        return np.repeat([p.bone for p in self.polygons],
                         np.diff(self.offsets)).astype(np.int64)

    @cached_property
    def colors(self) -> NDArray[np.float64] | None:
        """Per-vertex RGBA (P, 4), white where a polygon has no colours; None if none has."""
        if all(p.colors is None for p in self.polygons):
            return None
        rows = []
        for p in self.polygons:
            c = np.ones((len(p.points), 4))
            if p.colors is not None:
                c[:, : p.colors.shape[1]] = p.colors
            rows.append(c)
        return np.concatenate(rows)

    @cached_property
    def skin(self) -> Skin:
        """The same polygons as a :class:`Skin`: one influence of weight 1 per vertex and
        identity bind matrices (the points already are in their bones' frames)."""
        dim, n_bones = self.skeleton.dim, self.skeleton.n_bones
        uv = None
        if self.polygons and all(p.uv is not None for p in self.polygons):
            uv = np.concatenate([p.uv for p in self.polygons])
        return Skin(self.points, self.point_bones[:, None], np.ones((len(self.points), 1)),
                    np.tile(np.eye(dim + 1), (n_bones, 1, 1)), triangles=self.triangles(),
                    uv=uv, colors=self.colors, name="rigid polygons")

    def place(self, world: ArrayLike, lengths: ArrayLike | None = None, **kwargs: Any
              ) -> NDArray:
        """World positions of every vertex, (..., P, D), for world matrices (..., J, D+1, D+1)
        from :func:`bones.fk`; keyword arguments go to :meth:`Skin.deform`.

        lengths: the pose's bone lengths (..., J) (``pose.length``) to stretch each polygon
        along its bone by length / rest length, for clips that animate lengths; by default
        polygons keep the size they were drawn at.
        """
        if lengths is not None:
            world = np.array(world, dtype=np.float64)
            rest = self.skeleton.rest_length
            ratio = np.asarray(lengths, dtype=np.float64) / np.where(rest > 0, rest, 1.0)
            world[..., :, 0] *= np.where(rest > 0, ratio, 1.0)[..., None]
        return self.skin.deform(world, **kwargs)

    def split(self, placed: NDArray) -> list[NDArray]:
        """Placed vertices (..., P, D) as one (..., N_p, D) array per polygon, for drawing."""
        return [placed[..., a:b, :] for a, b in zip(self.offsets[:-1], self.offsets[1:],
                                                    strict=True)]

    def triangles(self) -> NDArray[np.int64]:
        """Triangle fans of every polygon from its first vertex, (T, 3) indices into
        :attr:`points` (right for convex polygons such as the tutorial's quads)."""
        fans = [np.stack([np.full(len(p.points) - 2, a), np.arange(a + 1, b - 1),
                          np.arange(a + 2, b)], axis=1)
                for p, a, b in zip(self.polygons, self.offsets[:-1], self.offsets[1:],
                                   strict=True)]
        return np.concatenate(fans) if fans else np.zeros((0, 3), dtype=np.int64)


def bone_quad(bone: int, length: float, width: float, colors: ArrayLike | None = None
              ) -> BonePolygon:
    """The tutorial's quad on a bone: (0, w/2), (0, -w/2), (l, -w/2), (l, w/2)."""
    h = 0.5 * width
    pts = np.array([[0.0, h], [0.0, -h], [length, -h], [length, h]])
    return BonePolygon(bone, pts, None if colors is None else np.asarray(colors, float))


def gen_quads(skeleton: Skeleton, width: float = 10.0, *,
              colors: ArrayLike | str | None = "random", seed: int = 0,
              bones: Sequence[int] | None = None) -> RigidSkin:
    """The tutorial's ``boneGenQuads``: a horizontal quad of the bone's rest length and
    `width` on every bone of a 2D skeleton (or on `bones`; default every bone of length > 0).

    colors: "random" (a random colour per vertex from `seed`, as the tutorial does), None,
    one (3|4) colour, (J, 3|4) colours per bone or (J, 4, 3|4) per vertex, in 0..1.
    """
    if skeleton.dim != 2:
        raise ValueError(f"gen_quads makes 2D polygons; the skeleton is {skeleton.dim}D")
    if not width > 0:
        raise ValueError(f"width must be > 0, got {width}")
    ids = (np.flatnonzero(skeleton.rest_length > 0) if bones is None
           else skeleton.indices(bones))
    if isinstance(colors, str):
        if colors != "random":
            raise ValueError(f"colors must be 'random', None or an array, got {colors!r}")
        table = np.random.default_rng(seed).integers(0, 256, (skeleton.n_bones, 4, 3)) / 256
    elif colors is None:
        table = None
    else:
        c = np.asarray(colors, dtype=np.float64)
        shaped = {1: c[None, None], 2: c[:, None], 3: c}.get(c.ndim)
        try:
            table = np.broadcast_to(shaped, (skeleton.n_bones, 4, c.shape[-1]))
        except (TypeError, ValueError):
            raise ValueError(f"colors must be one (3|4) colour, (J, 3|4) per bone or "
                             f"(J, 4, 3|4) per vertex, got shape {c.shape}") from None
    return RigidSkin(skeleton, tuple(
        bone_quad(int(b), float(skeleton.rest_length[b]), width,
                  None if table is None else table[b]) for b in ids))
