"""Joint limits on a skeleton: copies with one bone's 2D angle range, 3D hinge or
ball-and-socket set (the fields are :class:`bones.Skeleton`'s; radians throughout)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from bones.ik.chain import bone_id
from bones.skeleton.skeleton import LIMIT_BALL, LIMIT_HINGE, BoneKey, Skeleton


def _set(skeleton: Skeleton, b: int, **values: object) -> Skeleton:
    changes = {}
    for name, value in values.items():
        arr = np.array(getattr(skeleton, name))
        arr[b] = value
        changes[name] = arr
    return skeleton.replace(**changes)


def _axis(skeleton: Skeleton, b: int, axis: ArrayLike) -> np.ndarray:
    """A limit axis as a 3-vector (the skeleton normalises it and refuses a zero one)."""
    arr = np.asarray(axis, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"bone {skeleton.names[b]!r}: a limit axis is a 3-vector, got shape "
                         f"{arr.shape}")
    return arr


def with_angle_limits(skeleton: Skeleton, bone: BoneKey, lo: float, hi: float) -> Skeleton:
    """A copy whose 2D bone `bone` turns only within [lo, hi] (its local angle, radians)."""
    b = bone_id(skeleton, bone)
    if skeleton.dim != 2:
        raise ValueError(f"bone {skeleton.names[b]!r}: angle limits are 2D; use with_hinge")
    return _set(skeleton, b, min_angle=lo, max_angle=hi)


def with_hinge(skeleton: Skeleton, bone: BoneKey, axis: ArrayLike, lo: float, hi: float
               ) -> Skeleton:
    """A copy where 3D bone `bone` is a hinge: it turns from its rest rotation only about
    `axis` (in its rest frame), by an angle in [lo, hi] (a knee)."""
    b = bone_id(skeleton, bone)
    return _set(skeleton, b, limit_kind=LIMIT_HINGE, limit_axis=_axis(skeleton, b, axis),
                limit_min=lo, limit_max=hi, limit_swing=np.pi)


def with_ball_socket(skeleton: Skeleton, bone: BoneKey, swing: float, twist_lo: float,
                     twist_hi: float, axis: ArrayLike = (1.0, 0.0, 0.0)) -> Skeleton:
    """A copy where 3D bone `bone` is a ball-and-socket: `axis` (in its rest frame, the bone's
    +x by default) swings at most `swing` radians away from rest and the bone twists about it
    by an angle in [twist_lo, twist_hi] (a shoulder)."""
    b = bone_id(skeleton, bone)
    return _set(skeleton, b, limit_kind=LIMIT_BALL, limit_axis=_axis(skeleton, b, axis),
                limit_min=twist_lo, limit_max=twist_hi, limit_swing=swing)
