"""The tutorial's ways of moving a puppet, as functions from a pose to a new pose.

Moving the puppet to a point, rotating a bone within its angle limits, setting a bone's
length, and reading a bone's state back. Each takes a Skeleton and an unbatched or batched
Pose and returns a new Pose; bones are given by name or id.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.math import quaternion, rotation2d
from bones.pose.fk import fk, heads, parent_frames, tails
from bones.pose.pose import Pose
from bones.skeleton.skeleton import ABSOLUTE_POSITION, BoneKey, Skeleton


def move_to(skeleton: Skeleton, pose: Pose, point: ArrayLike, bone: BoneKey | None = None
            ) -> Pose:
    """Move `bone` (the first root by default), and so everything hanging from it, so that its
    head lands on the world `point` (D,) or (..., D). The tutorial's left click."""
    b = skeleton.roots[0] if bone is None else skeleton.index(bone)
    dim = skeleton.dim
    world = fk(skeleton, pose)
    delta = np.asarray(point, dtype=np.float64) - heads(world)[..., b, :]
    if skeleton.parents[b] >= 0 and not skeleton.flags[b] & ABSOLUTE_POSITION:
        frame = parent_frames(skeleton, world, pose.length)[..., b, :dim, :dim]
        delta = np.linalg.solve(frame, delta[..., None])[..., 0]
    trans = pose.translation.copy()
    trans[..., b, :] += delta
    return pose.replace(translation=trans)


def clamp_angle(angle: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.float64]:
    """Angles (radians, any turn) moved to the nearest angle of [lo, hi] modulo a full turn,
    broadcast together: :func:`bones.math.rotation2d.clamp_angle` (the batched form of the
    kernels' :func:`bones.math._scalar.clamp_angle`, the one rule of "within limits" that IK
    keeps too), with an angle already within [lo, hi] kept bit for bit and open limits
    (-inf, +inf) taken without warnings. A range of a full turn or more allows every angle.
    """
    angle, lo, hi = np.broadcast_arrays(np.asarray(angle, dtype=np.float64),
                                        np.asarray(lo, dtype=np.float64),
                                        np.asarray(hi, dtype=np.float64))
    with np.errstate(invalid="ignore"):  # mid-range of open limits: not used, but NaN
        clamped = rotation2d.clamp_angle(angle, lo, hi)
    return np.where((angle >= lo) & (angle <= hi), angle, clamped)


def clamp_angles(skeleton: Skeleton, pose: Pose) -> Pose:
    """The pose with every 2D angle moved into its bone's [min_angle, max_angle] by
    :func:`clamp_angle`."""
    _require_2d(skeleton, "angle limits")
    return pose.replace(rotation=clamp_angle(pose.rotation, skeleton.min_angle,
                                             skeleton.max_angle))


def set_angle(skeleton: Skeleton, pose: Pose, bone: BoneKey, angle: ArrayLike) -> Pose:
    """A 2D bone's local angle set to `angle` radians, moved into its limits by
    :func:`clamp_angle`."""
    _require_2d(skeleton, "set_angle")
    b = skeleton.index(bone)
    rot = pose.rotation.copy()
    rot[..., b] = clamp_angle(angle, skeleton.min_angle[b], skeleton.max_angle[b])
    return pose.replace(rotation=rot)


def rotate(skeleton: Skeleton, pose: Pose, bone: BoneKey, delta: ArrayLike,
           axis: ArrayLike = (0.0, 0.0, 1.0)) -> Pose:
    """Rotate a bone (and so its subtree) by `delta` radians.

    2D: the local angle changes by delta, moved into the bone's limits by :func:`clamp_angle`
    (the tutorial's left/right keys). 3D: the local rotation turns by delta about `axis`,
    given in the bone's own frame.
    """
    b = skeleton.index(bone)
    if skeleton.dim == 2:
        return set_angle(skeleton, pose, b, pose.rotation[..., b] + np.asarray(delta))
    turn = quaternion.from_axis_angle(axis, delta)
    rot = pose.rotation.copy()
    rot[..., b, :] = quaternion.normalize(quaternion.multiply(rot[..., b, :], turn))
    return pose.replace(rotation=rot)


def set_length(skeleton: Skeleton, pose: Pose, bone: BoneKey, length: ArrayLike) -> Pose:
    """A bone's length set to `length` (never negative: ValueError). The up/down keys."""
    b = skeleton.index(bone)
    value = np.asarray(length, dtype=np.float64)
    if not np.all(np.isfinite(value)) or np.any(value < 0):
        raise ValueError(f"bone {skeleton.names[b]!r}: length {length} must be finite and >= 0")
    lengths = pose.length.copy()
    lengths[..., b] = value
    return pose.replace(length=lengths)


@dataclass(frozen=True)
class BoneState:
    """One bone of an unbatched pose, read back: local values and world head/tip."""

    name: str
    id: int
    parent: str | None
    translation: tuple[float, ...]
    rotation: float | tuple[float, float, float, float]
    length: float
    flags: int
    min_angle: float
    max_angle: float
    head: tuple[float, ...]
    tail: tuple[float, ...]


def bone_state(skeleton: Skeleton, pose: Pose, bone: BoneKey) -> BoneState:
    """Everything about one bone of an unbatched pose: local x, y, angle, length, limits,
    and its world head and tail."""
    if pose.shape != ():
        raise ValueError(f"bone_state reads an unbatched pose, got batch shape {pose.shape}")
    b = skeleton.index(bone)
    world = fk(skeleton, pose)
    p = skeleton.parents[b]
    rot = pose.rotation[b]
    return BoneState(
        name=skeleton.names[b], id=b, parent=None if p < 0 else skeleton.names[p],
        translation=tuple(float(v) for v in pose.translation[b]),
        rotation=float(rot) if skeleton.dim == 2 else tuple(float(v) for v in rot),
        length=float(pose.length[b]), flags=int(skeleton.flags[b]),
        min_angle=float(skeleton.min_angle[b]), max_angle=float(skeleton.max_angle[b]),
        head=tuple(float(v) for v in heads(world)[b]),
        tail=tuple(float(v) for v in tails(world, pose.length)[b]),
    )


def _require_2d(skeleton: Skeleton, what: str) -> None:
    if skeleton.dim != 2:
        raise ValueError(f"{what} apply to 2D angles; this skeleton is {skeleton.dim}D")
