"""Limited chains and poses within their limits: the cases the IK tests and benchmarks solve
(and a quick way to try the solvers).

``hinge_chain(6)`` is a 6-bone 3D arm whose joints are hinges about z and y in turn, each
turning within ±1.5 rad; ``ball_chain(4)`` a chain of ball-and-socket joints;
``pose_within_limits`` a batch of random poses that keep every limit, whose tips are targets
the chain can reach.
"""

from __future__ import annotations

import numpy as np

from bones.math import quaternion
from bones.pose.fk import fk, tails
from bones.pose.pose import Pose
from bones.skeleton.builder import SkeletonBuilder
from bones.skeleton.skeleton import LIMIT_BALL, LIMIT_HINGE, Skeleton


def hinge_chain(bones: int, limit: float = 1.5, length: float = 1.0) -> Skeleton:
    """A straight 3D chain along +x of `bones` bones named b0, b1, ..., each a hinge turning
    within [-limit, limit] radians about z (even bones) or y (odd bones)."""
    b = SkeletonBuilder(3)
    prev = None
    for i in range(bones):
        prev = b.add_bone(f"b{i}", prev, length=length, limit_kind=LIMIT_HINGE,
                          limit_axis=(0.0, 0.0, 1.0) if i % 2 == 0 else (0.0, 1.0, 0.0),
                          limit_min=-limit, limit_max=limit)
    return b.build()


def ball_chain(bones: int, swing: float = 1.0, twist: float = 0.5, length: float = 1.0
               ) -> Skeleton:
    """A straight 3D chain along +x of ball-and-socket joints: each bone's +x swings at most
    `swing` radians from rest and twists about it within [-twist, twist]."""
    b = SkeletonBuilder(3)
    prev = None
    for i in range(bones):
        prev = b.add_bone(f"b{i}", prev, length=length, limit_kind=LIMIT_BALL,
                          limit_min=-twist, limit_max=twist, limit_swing=swing)
    return b.build()


def pose_within_limits(skeleton: Skeleton, count: int, rng: np.random.Generator) -> Pose:
    """`count` random poses (batch (count,)) of a 3D skeleton: every hinge at an angle drawn
    uniformly from its range, every ball-and-socket swung by up to its cone (about a random
    axis) and twisted within its range, other bones at rest."""
    if skeleton.dim != 3:
        raise ValueError("pose_within_limits draws 3D joint limits; this skeleton is 2D")
    rest = skeleton.rest_pose().broadcast_to((count,))
    j = skeleton.n_bones
    axis = skeleton.limit_axis
    lo = np.where(np.isfinite(skeleton.limit_min), skeleton.limit_min, -np.pi)
    hi = np.where(np.isfinite(skeleton.limit_max), skeleton.limit_max, np.pi)
    twist = quaternion.from_axis_angle(axis, rng.uniform(lo, hi, (count, j)))
    perp = np.cross(axis, rng.normal(size=(count, j, 3)))
    perp /= np.linalg.norm(perp, axis=-1, keepdims=True)
    swing = quaternion.from_axis_angle(perp, rng.uniform(0, 1, (count, j))
                                       * skeleton.limit_swing)
    ball = quaternion.multiply(swing, twist)
    kind = skeleton.limit_kind[:, None]
    delta = np.where(kind == LIMIT_HINGE, twist,
                     np.where(kind == LIMIT_BALL, ball, quaternion.identity((count, j))))
    return rest.replace(rotation=quaternion.multiply(rest.rotation, delta))


def tip_positions(skeleton: Skeleton, pose: Pose) -> np.ndarray:
    """World tips (..., 3) of the skeleton's last bone in `pose`."""
    return tails(fk(skeleton, pose), pose.length)[..., -1, :]
