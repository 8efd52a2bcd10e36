"""Joint limits on a skeleton, as functions: copies with one bone's 2D angle range, 3D hinge or
ball-and-socket set. The setters live on :class:`bones.Skeleton`
(``skeleton.with_hinge(...)``); these are the same calls for code that reads better with
``ik.with_hinge(skeleton, ...)``.
"""

from __future__ import annotations

from numpy.typing import ArrayLike

from bones.skeleton.skeleton import BoneKey, Skeleton


def with_angle_limits(skeleton: Skeleton, bone: BoneKey, lo: float, hi: float) -> Skeleton:
    """:meth:`bones.Skeleton.with_angle_limits`."""
    return skeleton.with_angle_limits(bone, lo, hi)


def with_hinge(skeleton: Skeleton, bone: BoneKey, axis: ArrayLike, lo: float, hi: float
               ) -> Skeleton:
    """:meth:`bones.Skeleton.with_hinge`."""
    return skeleton.with_hinge(bone, axis, lo, hi)


def with_ball_socket(skeleton: Skeleton, bone: BoneKey, swing: float, twist_lo: float,
                     twist_hi: float, axis: ArrayLike = (1.0, 0.0, 0.0)) -> Skeleton:
    """:meth:`bones.Skeleton.with_ball_socket`."""
    return skeleton.with_ball_socket(bone, swing, twist_lo, twist_hi, axis)
