"""Forward kinematics: local poses to world matrices, head and tail points, and back."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bones.math.transform import decompose_linear
from bones.pose import _kernels
from bones.pose.pose import Pose
from bones.skeleton.skeleton import ABSOLUTE_ANGLE, ABSOLUTE_POSITION, Skeleton


def _check(skeleton: Skeleton, pose: Pose) -> None:
    if pose.dim != skeleton.dim:
        raise ValueError(f"pose is {pose.dim}D but the skeleton is {skeleton.dim}D")
    if pose.n_bones != skeleton.n_bones:
        raise ValueError(f"pose has {pose.n_bones} bones, the skeleton {skeleton.n_bones}")


def fk(skeleton: Skeleton, pose: Pose, out: NDArray[np.float64] | None = None
       ) -> NDArray[np.float64]:
    """World matrices of every bone, shape (..., J, D+1, D+1), for a pose of batch shape (...).

    The tutorial's rule, batched: a bone's origin is its parent's tip (parent's length along the
    parent's local +x axis) plus its own translation in the parent's frame, and its rotation and
    scale compose with the parent's. Flag 1 (absolute angle) makes the bone's rotation and scale
    its world ones; flag 2 (absolute position) makes its translation its world origin.

    out: optional float64 C-contiguous array of the result's shape to write into.
    """
    _check(skeleton, pose)
    dim, bones = skeleton.dim, skeleton.n_bones
    shape = (*pose.shape, bones, dim + 1, dim + 1)
    if out is None:
        out = np.empty(shape)
    elif out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float64 array of shape {shape}")
    n = int(np.prod(pose.shape, dtype=np.int64))
    flat = out.reshape(n, bones, dim + 1, dim + 1)
    trans = np.ascontiguousarray(pose.translation.reshape(n, bones, dim))
    scale = np.ascontiguousarray(pose.scale.reshape(n, bones, dim))
    length = np.ascontiguousarray(pose.length.reshape(n, bones))
    parents = np.ascontiguousarray(skeleton.parents)
    flags = np.ascontiguousarray(skeleton.flags)
    if dim == 2:
        rot = np.ascontiguousarray(pose.rotation.reshape(n, bones))
        _kernels.fk2d(rot, trans, scale, length, parents, flags, flat)
    else:
        rot = np.ascontiguousarray(pose.rotation.reshape(n, bones, 4))
        _kernels.fk3d(rot, trans, scale, length, parents, flags, flat)
    return out


def heads(world: NDArray[np.float64]) -> NDArray[np.float64]:
    """World origins (heads) of bones from world matrices (..., J, D+1, D+1): (..., J, D)."""
    dim = world.shape[-1] - 1
    return world[..., :dim, dim]


def tails(world: NDArray[np.float64], length: NDArray[np.float64]) -> NDArray[np.float64]:
    """World tips of bones, shape (..., J, D): each head plus `length` (..., J) along its
    world +x axis (the matrix's first column, so the bone's scale applies)."""
    dim = world.shape[-1] - 1
    return world[..., :dim, dim] + world[..., :dim, 0] * np.asarray(length)[..., None]


def parent_frames(skeleton: Skeleton, world: NDArray[np.float64],
                  length: NDArray[np.float64]) -> NDArray[np.float64]:
    """For every bone, the frame its local transform is expressed in: its parent's world matrix
    moved to the parent's tip, or the identity for a root. Shape (..., J, D+1, D+1)."""
    dim = skeleton.dim
    parents = skeleton.parents
    has_parent = parents >= 0
    safe = np.where(has_parent, parents, 0)
    frames = world[..., safe, :, :].copy()
    tip = np.asarray(length)[..., safe]
    frames[..., :dim, dim] += frames[..., :dim, 0] * tip[..., None]
    frames[..., ~has_parent, :, :] = np.eye(dim + 1)
    return frames


def pose_from_world(skeleton: Skeleton, world: NDArray[np.float64],
                    length: NDArray[np.float64] | None = None) -> Pose:
    """The local pose whose :func:`fk` is `world` (..., J, D+1, D+1): the inverse of fk.

    length: bone lengths (..., J); the skeleton's rest lengths by default. World matrices
    must be rotation·scale without shear in each bone's local frame.
    """
    dim = skeleton.dim
    world = np.asarray(world, dtype=np.float64)
    if world.shape[-3:] != (skeleton.n_bones, dim + 1, dim + 1):
        raise ValueError(f"world must have shape (..., {skeleton.n_bones}, {dim + 1}, "
                         f"{dim + 1}), got {world.shape}")
    if length is None:
        length = np.broadcast_to(skeleton.rest_length, world.shape[:-2])
    length = np.asarray(length, dtype=np.float64)
    frame = parent_frames(skeleton, world, length)
    root = skeleton.parents < 0
    abs_angle = root | (skeleton.flags & ABSOLUTE_ANGLE).astype(bool)
    abs_pos = root | (skeleton.flags & ABSOLUTE_POSITION).astype(bool)
    inv_lin = np.linalg.inv(frame[..., :dim, :dim])
    lin = np.where(abs_angle[:, None, None], world[..., :dim, :dim],
                   inv_lin @ world[..., :dim, :dim])
    rel = np.einsum("...ij,...j->...i", inv_lin, world[..., :dim, dim] - frame[..., :dim, dim])
    trans = np.where(abs_pos[:, None], world[..., :dim, dim], rel)
    rotation, scale = decompose_linear(lin)
    return Pose(trans, rotation, scale, length)
