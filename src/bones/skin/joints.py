"""Joint fill: the tutorial's parent-side drawing, hiding the gaps between bone polygons.

At every bone that has a polygon and children with polygons, the joint polygon gathers the
parent's end vertices and each child's start vertices, all placed in the world by the pose,
and orders them by angle about their centroid. That makes a polygon star-shaped about its
centre for any number of children (the tutorial's list of vertices in gathering order
crosses itself as soon as the bones bend), drawn as a triangle fan from the centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.skin.rigid import RigidSkin


@dataclass(frozen=True)
class JointLayout:
    """Which polygon vertices make each joint: joint j is at bone ``bones[j]`` and gathers
    :attr:`RigidSkin.points` indices ``vertex_ids[offsets[j]:offsets[j + 1]]``."""

    bones: NDArray[np.int64]
    vertex_ids: NDArray[np.int64]
    offsets: NDArray[np.int64]

    @property
    def segment(self) -> NDArray[np.int64]:
        """The joint of every gathered vertex, (M,)."""
        return np.repeat(np.arange(len(self.bones)), np.diff(self.offsets))


def joint_layout(rigid: RigidSkin) -> JointLayout:
    """The joints of a rigid skin: one per bone with a polygon and children with polygons."""
    sk = rigid.skeleton
    bones, ids, offsets = [], [], [0]
    for b in range(sk.n_bones):
        p = rigid.polygon_of(b)
        kids = [rigid.polygon_of(c) for c in sk.children(b)]
        kids = [k for k in kids if k is not None]
        if p is None or not kids:
            continue
        gathered = [_vertex(rigid, p, i) for i in rigid.polygons[p].end]
        for k in kids:
            gathered += [_vertex(rigid, k, i) for i in rigid.polygons[k].start]
        bones.append(b)
        ids += gathered
        offsets.append(offsets[-1] + len(gathered))
    return JointLayout(np.array(bones, dtype=np.int64), np.array(ids, dtype=np.int64),
                       np.array(offsets, dtype=np.int64))


def _vertex(rigid: RigidSkin, polygon: int, index: int) -> int:
    """The index in rigid.points of vertex `index` (negative counts from the end)."""
    n = len(rigid.polygons[polygon].points)
    return int(rigid.offsets[polygon] + index % n)


@dataclass(frozen=True)
class JointFill:
    """Joint polygons in one or many poses.

    ``points`` (..., M, D): the ring of every joint, joint j owning ``offsets[j]:offsets[j+1]``,
    in counter-clockwise order about ``centers`` (..., n_joints, D); ``bones`` (n_joints,)
    the parent bone of each joint.
    """

    bones: NDArray[np.int64]
    offsets: NDArray[np.int64]
    points: NDArray[np.float64]
    centers: NDArray[np.float64]

    def polygons(self) -> list[NDArray[np.float64]]:
        """One (..., N_j, D) ring per joint, ready to draw as a polygon."""
        return [self.points[..., a:b, :] for a, b in zip(self.offsets[:-1], self.offsets[1:],
                                                         strict=True)]

    def mesh(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Every joint as a triangle fan from its centre: vertices (..., M + n_joints, D)
        (the rings, then the centres) and triangles (M, 3) indices into them."""
        m = self.points.shape[-2]
        seg = np.repeat(np.arange(len(self.bones)), np.diff(self.offsets))
        nxt = np.arange(m) + 1
        nxt[self.offsets[1:] - 1] = self.offsets[:-1]
        tris = np.stack([m + seg, np.arange(m), nxt], axis=1)
        return np.concatenate([self.points, self.centers], axis=-2), tris


def fill_joints(rigid: RigidSkin, world: ArrayLike, placed: ArrayLike | None = None,
                lengths: ArrayLike | None = None) -> JointFill:
    """The joint polygons of a 2D rigid skin in the pose(s) of world matrices
    (..., J, 3, 3) from :func:`bones.fk`. placed: the skin's vertices already placed by
    :meth:`RigidSkin.place` for these matrices, to save placing them again; lengths: as for
    :meth:`RigidSkin.place`."""
    if rigid.skeleton.dim != 2:
        raise ValueError("joint fill draws 2D polygons; this skeleton is 3D")
    layout = joint_layout(rigid)
    if placed is None:
        placed = rigid.place(world, lengths)
    pts = np.asarray(placed, dtype=np.float64)
    ring = pts[..., layout.vertex_ids, :]
    seg = layout.segment
    counts = np.diff(layout.offsets)
    if not len(layout.bones):
        return JointFill(layout.bones, layout.offsets, ring, ring[..., :0, :])
    centers = np.add.reduceat(ring, layout.offsets[:-1], axis=-2) / counts[:, None]
    rel = ring - centers[..., seg, :]
    angle = np.arctan2(rel[..., 1], rel[..., 0])
    order = np.argsort(seg * 8.0 + angle, axis=-1, kind="stable")
    ring = np.take_along_axis(ring, order[..., None], axis=-2)
    return JointFill(layout.bones, layout.offsets, ring, centers)
