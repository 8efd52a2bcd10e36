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

#: Linear parts whose columns are orthonormal to this tolerance count as rotations (a
#: float32 rotation matrix is orthonormal to about 1e-7).
RIGID_TOLERANCE = 1e-6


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


def is_rotation(linear: NDArray[np.float64], tolerance: float = RIGID_TOLERANCE) -> bool:
    """Whether every 3×3 linear part (..., 3, 3) is a rotation within `tolerance`."""
    gram = np.swapaxes(linear, -1, -2) @ linear
    return bool(np.all(np.abs(gram - np.eye(3)) <= tolerance)
                and np.all(np.linalg.det(linear) > 0))


def dual_quaternions(matrices: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                NDArray[np.float64] | None]:
    """Rigid parts and stretch of 3D homogeneous matrices (..., 4, 4).

    Returns (real, dual, stretch): real (..., 4) unit quaternions (w, x, y, z) of R, dual
    (..., 4) = ½ (0, t) ⊗ real, and stretch (..., 3, 3) = P so that M v = R (P v) + t, or
    None when every linear part already is a rotation (P = I).
    """
    lin = matrices[..., :3, :3]
    if is_rotation(lin):
        rotation, stretch = lin, None
    else:
        rotation, stretch = polar(lin)
    from bones.skin import _kernels

    batch = matrices.shape[:-2]
    real = np.empty((*batch, 4))
    dual = np.empty((*batch, 4))
    _kernels.rigid_dual_quaternions(np.ascontiguousarray(rotation).reshape(-1, 3, 3),
                                    np.ascontiguousarray(matrices[..., :3, 3]).reshape(-1, 3),
                                    real.reshape(-1, 4), dual.reshape(-1, 4))
    return real, dual, stretch


def embed_2d(matrices: NDArray[np.float64]) -> NDArray[np.float64]:
    """2D homogeneous matrices (..., 3, 3) as 3D ones (..., 4, 4) acting on the z = 0 plane."""
    out = np.zeros((*matrices.shape[:-2], 4, 4), dtype=matrices.dtype)
    out[..., :2, :2] = matrices[..., :2, :2]
    out[..., :2, 3] = matrices[..., :2, 2]
    out[..., 2, 2] = 1.0
    out[..., 3, 3] = 1.0
    return out
