"""Per-bone preparation for dual-quaternion skinning: skinning matrices split into a rigid
motion (a unit dual quaternion) and the stretch left over.

A skinning matrix M = [L | t] (linear part L, translation t) is written L = R · P with R the
closest rotation (polar decomposition, by SVD) and P = Rᵀ L the stretch (the identity for a
rigid bone). Dual-quaternion skinning blends P linearly, then blends the rigid parts as dual
quaternions (Kavan et al. 2008, "Geometric skinning with approximate dual quaternion blending").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bones.math import quaternion


def polar(linear: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotation R (det +1) and stretch P = Rᵀ L of 3×3 linear parts L, shapes (..., 3, 3)."""
    u, _, vt = np.linalg.svd(linear)
    r = u @ vt
    flip = np.linalg.det(r) < 0
    if np.any(flip):
        u = u.copy()
        u[flip, :, -1] *= -1.0
        r = u @ vt
    return r, np.swapaxes(r, -1, -2) @ linear


def dual_quaternions(matrices: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Rigid parts and stretch of 3D homogeneous matrices (..., 4, 4).

    Returns (real, dual, stretch): real (..., 4) unit quaternions (w, x, y, z) of R, dual
    (..., 4) = ½ (0, t) ⊗ real, stretch (..., 3, 3) = P, so that M v = R (P v) + t.
    """
    rotation, stretch = polar(matrices[..., :3, :3])
    real = quaternion.from_matrix(rotation)
    t = matrices[..., :3, 3]
    pure = np.concatenate([np.zeros((*t.shape[:-1], 1)), t], axis=-1)
    dual = 0.5 * quaternion.multiply(pure, real)
    return real, dual, stretch


def is_rigid(stretch: NDArray[np.float64], tolerance: float = 1e-9) -> bool:
    """Whether every stretch (..., 3, 3) is the identity within `tolerance`."""
    return bool(np.all(np.abs(stretch - np.eye(3)) <= tolerance))


def embed_2d(matrices: NDArray[np.float64]) -> NDArray[np.float64]:
    """2D homogeneous matrices (..., 3, 3) as 3D ones (..., 4, 4) acting on the z = 0 plane."""
    out = np.zeros((*matrices.shape[:-2], 4, 4), dtype=matrices.dtype)
    out[..., :2, :2] = matrices[..., :2, :2]
    out[..., :2, 3] = matrices[..., :2, 2]
    out[..., 2, 2] = 1.0
    out[..., 3, 3] = 1.0
    return out
