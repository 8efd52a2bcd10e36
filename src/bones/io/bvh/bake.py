"""Any 3D skeleton's motion as BVH joints: rest-aligned frames, offsets and local rotations.

A BVH joint is a point with a rotating frame: no scale, no rest rotation, no length, no
absolute flags; with every channel at zero each joint's frame is the world's. To keep the
figure, the world motion is computed with :func:`bones.fk` (scales, rest rotations, lengths,
flags and scaled armature roots included) and re-expressed so that:

- at rest, every BVH frame is the world's: a joint's OFFSET is its rest head minus its
  parent's, in world axes (so the BVH's zero pose is the skeleton's setup pose);
- in motion, joint j's BVH world rotation is ``Q_j = R_j · R0_jᵀ``, where ``R_j`` is the
  rotation of its world linear part ``L_j = R_j · S_j`` (the polar decomposition, ``S_j``
  symmetric: scale, and shear from non-uniform parent scales) and ``R0_j`` that at rest;
- each joint's offset in its parent's BVH frame is ``Q_pᵀ · (head_j - head_p)``. It equals the
  OFFSET unless the joint's translation moves or its parent's scale changes the offset, and
  the writer gives such joints position channels.

Heads are then exactly the source's, up to rounding. For a skeleton that has only rotations
(a BVH file read back), ``Q`` is the product of the local rotations and every offset is the
joint's own translation, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bones.math import quaternion
from bones.pose.fk import fk
from bones.pose.pose import Pose
from bones.skeleton.skeleton import ABSOLUTE_POSITION, Skeleton

#: A world linear part within this of orthonormal (max |LᵀL - I|) is taken as a rotation.
ORTHONORMAL_TOLERANCE = 1e-12


@dataclass
class BakedMotion:
    """A motion as BVH joints. offset (J, 3): the OFFSETs (rest heads relative to the
    parent's, world axes; a root's world rest head); translation (F, J, 3): each joint's
    offset in its parent's BVH frame per frame (a root's world head); rotation (F, J, 4):
    each joint's local BVH rotation (unit quaternions, w >= 0); size: the largest distance
    of any head from the origin or between a joint and its parent, at least 1e-300."""

    offset: NDArray[np.float64]
    translation: NDArray[np.float64]
    rotation: NDArray[np.float64]
    size: float


def _polar(lin: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(R, S) with lin = R · S, R a rotation and S symmetric, for linear parts (..., 3, 3).

    Where lin is already orthonormal (to :data:`ORTHONORMAL_TOLERANCE`) R is lin itself
    and S the identity, exactly. A reflection (det < 0) goes into S, R stays a rotation.
    """
    rot = lin.copy()
    stretch = np.broadcast_to(np.eye(3), lin.shape).copy()
    gram = np.swapaxes(lin, -1, -2) @ lin
    skewed = np.abs(gram - np.eye(3)).max(axis=(-2, -1)) > ORTHONORMAL_TOLERANCE
    if np.any(skewed):
        m = lin[skewed]
        u, _, vt = np.linalg.svd(m)
        flip = np.linalg.det(u @ vt) < 0
        u[flip, :, 2] *= -1.0
        r = u @ vt
        rot[skewed] = r
        stretch[skewed] = np.swapaxes(r, -1, -2) @ m
    return rot, stretch


def _offsets(skeleton: Skeleton, pose: Pose, world: NDArray[np.float64],
             rot: NDArray[np.float64], stretch: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each joint's head relative to its parent's, in the parent's rotated frame
    (``R_pᵀ (head_j - head_p)``): ``S_p (t_j + length_p x)`` computed without the world
    heads (no cancellation), or from the heads for absolute positions; a root's world head.
    Shape (..., J, 3) for a pose of batch shape (...)."""
    parents = skeleton.parents
    child = parents >= 0
    p = np.where(child, parents, 0)
    local = pose.translation.copy()
    local[..., :, 0] += np.where(child, pose.length[..., p], 0.0)
    out = np.einsum("...jab,...jb->...ja", stretch[..., p, :, :], local)
    heads = world[..., :3, 3]
    absolute = child & ((skeleton.flags & ABSOLUTE_POSITION) != 0)
    if np.any(absolute):
        rot_t = np.swapaxes(rot[..., p, :, :], -1, -2)
        diff = np.einsum("...jab,...jb->...ja", rot_t, heads - heads[..., p, :])
        out[..., absolute, :] = diff[..., absolute, :]
    out[..., ~child, :] = heads[..., ~child, :]
    return out


def bake(skeleton: Skeleton, pose: Pose) -> BakedMotion:
    """The motion of `pose` (batch shape (F,)) on `skeleton` (3D) as BVH joints."""
    rest = skeleton.rest_pose()
    world0 = fk(skeleton, rest)
    world = fk(skeleton, pose)
    rot0, stretch0 = _polar(world0[..., :3, :3])
    rot, stretch = _polar(world[..., :3, :3])
    parents = skeleton.parents
    child = parents >= 0
    p = np.where(child, parents, 0)
    # Offsets in the parent's rotated frame R_p, then turned into its rest-aligned BVH frame
    # Q_p = R_p R0_p^T: Q_p^T d = R0_p (R_p^T d).
    local0 = _offsets(skeleton, rest, world0, rot0, stretch0)
    local = _offsets(skeleton, pose, world, rot, stretch)
    offset = np.where(child[:, None], np.einsum("jab,jb->ja", rot0[p], local0), local0)
    translation = np.where(child[:, None],
                           np.einsum("jab,fjb->fja", rot0[p], local), local)
    # Q_j = R_j R0_j^T; local BVH rotation Q_p^T Q_j = R0_p (R_p^T R_j) R0_j^T.
    rot0_t = np.swapaxes(rot0, -1, -2)
    relative = np.where(child[:, None, None], np.swapaxes(rot[:, p], -1, -2) @ rot, rot)
    rel_rest = np.where(child[:, None, None], rot0[p], np.eye(3))
    local_rot = rel_rest @ relative @ rot0_t
    size = max(float(np.abs(world[..., :3, 3]).max(initial=0.0)),
               float(np.abs(translation).max(initial=0.0)),
               float(np.abs(offset).max(initial=0.0)), 1e-300)
    return BakedMotion(offset, translation, quaternion.from_matrix(local_rot), size)
