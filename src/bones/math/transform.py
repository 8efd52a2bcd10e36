"""Homogeneous (D+1)×(D+1) transforms shared by 2D (D=2) and 3D (D=3).

A rotation is an angle in radians, shape (...), when D = 2, and a unit quaternion (w, x, y, z),
shape (..., 4), when D = 3. Scale is a vector of D factors along the local axes. A transform
built from translation t, rotation R and scale S is M = T(t) · R · S: scale first, then rotate,
then translate.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.math import quaternion, rotation2d


def rotation_shape(dim: int) -> tuple[int, ...]:
    """Trailing shape of one rotation: () for an angle (D=2), (4,) for a quaternion (D=3)."""
    if dim == 2:
        return ()
    if dim == 3:
        return (4,)
    raise ValueError(f"dimension must be 2 or 3, got {dim}")


def rotation_matrix(rotation: ArrayLike, dim: int) -> NDArray[np.float64]:
    """D×D rotation matrices: from angles (...) when dim=2, from quaternions (..., 4) when dim=3."""
    if dim == 2:
        return rotation2d.angle_matrix(rotation)
    if dim == 3:
        return quaternion.to_matrix(rotation)
    raise ValueError(f"dimension must be 2 or 3, got {dim}")


def linear(rotation: ArrayLike, scale: ArrayLike, dim: int) -> NDArray[np.float64]:
    """Linear parts R · S, shape (..., D, D), from rotations and scales (..., D)."""
    s = np.asarray(scale, dtype=np.float64)
    return rotation_matrix(rotation, dim) * s[..., None, :]


def sheared_linear(angle: ArrayLike, shear: ArrayLike, scale: ArrayLike) -> NDArray[np.float64]:
    """2D linear parts with shear, shape (..., 2, 2): angle (...) radians, shear (..., 2)
    radians (shear_x turns the x axis, shear_y the y axis), scale (..., 2):
    ``[[sx cos(r + shx), -sy sin(r + shy)], [sx sin(r + shx), sy cos(r + shy)]]``."""
    a = np.asarray(angle, dtype=np.float64)
    h = np.asarray(shear, dtype=np.float64)
    s = np.asarray(scale, dtype=np.float64)
    ax, ay = a + h[..., 0], a + h[..., 1]
    return np.stack([np.stack([s[..., 0] * np.cos(ax), -s[..., 1] * np.sin(ay)], axis=-1),
                     np.stack([s[..., 0] * np.sin(ax), s[..., 1] * np.cos(ay)], axis=-1)],
                    axis=-2)


def decompose_sheared(lin: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                               NDArray[np.float64]]:
    """Angle (...), shear (..., 2) and scale (..., 2) of 2D linear parts (..., 2, 2), the
    inverse of :func:`sheared_linear` with shear_x 0: the angle is the x axis' direction,
    scale the column lengths (a reflection shows as a negative scale_y) and shear_y the
    turn of the y axis from perpendicular, wrapped into [-pi, pi)."""
    m = np.asarray(lin, dtype=np.float64)
    angle, scale = decompose_linear(m)
    sy = np.where(scale[..., 1] == 0.0, 1.0, scale[..., 1])
    beta = np.arctan2(-m[..., 0, 1] / sy, m[..., 1, 1] / sy)
    shear = np.zeros((*angle.shape, 2))
    shear[..., 1] = rotation2d.wrap_angle(beta - angle)
    return angle, shear, scale


def compose(translation: ArrayLike, rotation: ArrayLike, scale: ArrayLike,
            shear: ArrayLike | None = None) -> NDArray[np.float64]:
    """Homogeneous matrices T · R · S, shape (..., D+1, D+1); D is translation's last axis.
    shear: 2D only, (..., 2) radians (see :func:`sheared_linear`)."""
    t = np.asarray(translation, dtype=np.float64)
    dim = t.shape[-1]
    lin = linear(rotation, scale, dim) if shear is None else sheared_linear(rotation, shear,
                                                                            scale)
    batch = np.broadcast_shapes(t.shape[:-1], lin.shape[:-2])
    out = np.zeros((*batch, dim + 1, dim + 1))
    out[..., :dim, :dim] = lin
    out[..., :dim, dim] = t
    out[..., dim, dim] = 1.0
    return out


def decompose_linear(lin: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotation and scale of linear parts R · S without shear, shape (..., D, D).

    Returns (rotation, scale): rotation as angles (...) for D=2 or quaternions (..., 4) for D=3,
    scale (..., D) as column lengths; a reflection shows as a negative last scale factor.
    """
    m = np.asarray(lin, dtype=np.float64)
    dim = m.shape[-1]
    # The column lengths by one einsum (summed in row order, as np.linalg.norm sums), a
    # reflection's sign set in place, the zero guard only where a length is zero.
    scale = np.sqrt(np.einsum("...ij,...ij->...j", m, m))
    last = scale[..., -1:]
    np.negative(last, out=last, where=(np.linalg.det(m) < 0)[..., None])
    rot = m / (scale if scale.all() else np.where(scale == 0.0, 1.0, scale))[..., None, :]
    if dim == 2:
        return rotation2d.angle_from_matrix(rot), scale
    return quaternion.from_matrix(rot), scale


def decompose(matrix: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                         NDArray[np.float64]]:
    """Translation (..., D), rotation and scale (..., D) of homogeneous matrices (..., D+1, D+1)."""
    m = np.asarray(matrix, dtype=np.float64)
    dim = m.shape[-1] - 1
    rotation, scale = decompose_linear(m[..., :dim, :dim])
    return m[..., :dim, dim].copy(), rotation, scale


def invert(matrix: ArrayLike) -> NDArray[np.float64]:
    """Inverses of affine homogeneous matrices, shape (..., D+1, D+1)."""
    m = np.asarray(matrix, dtype=np.float64)
    dim = m.shape[-1] - 1
    inv_lin = np.linalg.inv(m[..., :dim, :dim])
    out = np.zeros_like(m)
    out[..., :dim, :dim] = inv_lin
    out[..., :dim, dim] = -np.einsum("...ij,...j->...i", inv_lin, m[..., :dim, dim])
    out[..., dim, dim] = 1.0
    return out


def transform_points(matrix: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
    """Points (..., D) mapped by homogeneous matrices (..., D+1, D+1), broadcast together."""
    m = np.asarray(matrix, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    dim = m.shape[-1] - 1
    return np.einsum("...ij,...j->...i", m[..., :dim, :dim], p) + m[..., :dim, dim]
