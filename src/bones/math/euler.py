"""Euler angles in all six Tait-Bryan orders, to and from unit quaternions (w, x, y, z).

An order is three distinct axis letters, e.g. ``"ZYX"``, and angles are given in that order.

- **Intrinsic** (``intrinsic=True``, the default): rotate about the first axis, then about the
  *rotated* second axis, then about the twice-rotated third axis. For order "ABC" and angles
  (a, b, c) the matrix is ``R = R_A(a) · R_B(b) · R_C(c)``. This is BVH's convention: a joint
  with ``CHANNELS 3 Zrotation Yrotation Xrotation`` has ``R = Rz · Ry · Rx``. SciPy spells it
  with capitals: ``Rotation.from_euler("ZYX", ...)``.
- **Extrinsic** (``intrinsic=False``): rotate about the *fixed* world axes, first axis first.
  For order "abc" and angles (a, b, c) the matrix is ``R = R_C(c) · R_B(b) · R_A(a)``, which
  equals the intrinsic rotation of the reversed order with reversed angles. SciPy spells it
  in lower case: ``Rotation.from_euler("zyx", ...)``.

Angles are radians unless ``degrees=True``. Everything is batched over leading dimensions.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.math import quaternion

#: The six Tait-Bryan orders.
ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")

_AXIS = {"X": 0, "Y": 1, "Z": 2}


def _axes(order: str) -> tuple[int, int, int]:
    o = order.upper()
    if o not in ORDERS:
        raise ValueError(f"Euler order must be one of {', '.join(ORDERS)}, got {order!r}")
    return _AXIS[o[0]], _AXIS[o[1]], _AXIS[o[2]]


def from_axis_sequence(axes: Sequence[int], angles: ArrayLike) -> NDArray[np.float64]:
    """The rotation R_axes[0](angles[..., 0]) · R_axes[1](angles[..., 1]) · ... as quaternions.

    axes: coordinate axes 0 (x), 1 (y), 2 (z), any count and repeats allowed;
    angles: radians, shape (..., len(axes)). Returns shape (..., 4). This is how BVH channels
    compose: in the order CHANNELS lists them, each about the already rotated axes.
    """
    a = np.asarray(angles, dtype=np.float64)
    if a.shape[-1:] != (len(axes),):
        raise ValueError(f"angles must have shape (..., {len(axes)}), got {a.shape}")
    q = quaternion.identity(a.shape[:-1])
    for k, axis in enumerate(axes):
        if axis not in (0, 1, 2):
            raise ValueError(f"axis {k} must be 0, 1 or 2, got {axis}")
        q = quaternion.multiply(q, quaternion.from_axis_angle(np.eye(3)[axis], a[..., k]))
    return q


def from_euler(angles: ArrayLike, order: str = "ZYX", *, intrinsic: bool = True,
               degrees: bool = False) -> NDArray[np.float64]:
    """Unit quaternions (..., 4) of Euler angles (..., 3) given in `order` (see the module)."""
    a = np.asarray(angles, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"Euler angles must have shape (..., 3), got {a.shape}")
    if degrees:
        a = np.deg2rad(a)
    axes = _axes(order)
    if not intrinsic:
        axes, a = axes[::-1], a[..., ::-1]
    return from_axis_sequence(axes, a)


def to_euler(q: ArrayLike, order: str = "ZYX", *, intrinsic: bool = True,
             degrees: bool = False) -> NDArray[np.float64]:
    """Euler angles (..., 3) in `order` of unit quaternions (..., 4), the inverse of from_euler.

    The middle angle lies in [-pi/2, pi/2], the others in [-pi, pi]. At gimbal lock (middle
    angle ±pi/2) the third angle is set to 0 and the first carries the whole rotation.
    """
    m = quaternion.to_matrix(quaternion.normalize(q))
    i, j, k = _axes(order if intrinsic else order[::-1])
    # +1 for the cyclic orders XYZ, YZX, ZXY; -1 for the others.
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    s = np.clip(sign * m[..., i, k], -1.0, 1.0)
    middle = np.arcsin(s)
    locked = np.abs(s) > 1.0 - 1e-12
    first = np.where(locked, np.arctan2(sign * m[..., k, j], m[..., j, j]),
                     np.arctan2(-sign * m[..., j, k], m[..., k, k]))
    third = np.where(locked, 0.0, np.arctan2(-sign * m[..., i, j], m[..., i, i]))
    out = np.stack([first, middle, third], axis=-1)
    if not intrinsic:
        out = out[..., ::-1]
    return np.rad2deg(out) if degrees else out
