"""Planar rotations: an angle in radians, counter-clockwise, +x right and +y up."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def angle_matrix(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices of angles.

    angle: radians, shape (...). Returns shape (..., 2, 2): [[cos, -sin], [sin, cos]].
    """
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)


def angle_from_matrix(linear: ArrayLike) -> NDArray[np.float64]:
    """The angle of the first column of 2×2 linear parts, shape (..., 2, 2) -> (...), radians."""
    m = np.asarray(linear, dtype=np.float64)
    return np.arctan2(m[..., 1, 0], m[..., 0, 0])


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped into [-pi, pi), same shape, radians."""
    a = np.asarray(angle, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def clamp_angle(angle: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.float64]:
    """Angles (radians, any turn) moved to the nearest angle of [lo, hi] modulo a full turn,
    shapes broadcast together; unchanged where the range spans a full turn or more. The
    batched form of :func:`bones.math._scalar.clamp_angle`, the one clamp rule."""
    a = np.asarray(angle, dtype=np.float64)
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    mid = 0.5 * (lo + hi)
    near = np.minimum(np.maximum(mid + wrap_angle(a - mid), lo), hi)
    return np.where(hi - lo < 2.0 * np.pi, near, a)
