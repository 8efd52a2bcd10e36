"""Plain NumPy skinning, the reference the Numba kernels are tested against.

Same inputs as :mod:`bones.skin._kernels` (3D, padded influences) but any influence order:
gathers every influence's matrix or dual quaternion and sums with einsum. Memory grows as
N·V·K·12 numbers, so this is for checking, not for speed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bones.math import quaternion


def lbs(mats: NDArray, ids: NDArray, weights: NDArray, points: NDArray) -> NDArray:
    """v' = Σ_k w_k M_k v. mats (N, J, 3, 4), ids/weights (V, K), points (V, 3) -> (N, V, 3)."""
    blended = np.einsum("vk,nvkij->nvij", weights, mats[:, ids])
    return np.einsum("nvij,vj->nvi", blended[..., :3], points) + blended[..., 3]


def dqs(real: NDArray, dual: NDArray, stretch: NDArray | None, ids: NDArray, weights: NDArray,
        points: NDArray) -> NDArray:
    """Dual-quaternion blend of each vertex's influences, signs aligned to its heaviest one.

    real, dual (N, J, 4); stretch (N, J, 3, 3) blended linearly first, or None for rigid bones;
    ids/weights (V, K); points (V, 3). Returns (N, V, 3).
    """
    qr, qd = real[:, ids], dual[:, ids]
    heaviest = np.argmax(weights, axis=1)
    pivot = np.take_along_axis(qr, heaviest[None, :, None, None], axis=2)
    signed = weights * np.where(np.sum(qr * pivot, axis=-1) < 0, -1.0, 1.0)
    br = np.einsum("nvk,nvkc->nvc", signed, qr)
    bd = np.einsum("nvk,nvkc->nvc", signed, qd)
    norm = np.linalg.norm(br, axis=-1, keepdims=True)
    r, d = br / norm, bd / norm
    if stretch is None:
        p = np.broadcast_to(points, (*br.shape[:-1], 3))
    else:
        p = np.einsum("vk,nvkij,vj->nvi", weights, stretch[:, ids], points)
    w, u = r[..., :1], r[..., 1:]
    translation = 2.0 * (w * d[..., 1:] - d[..., :1] * u + np.cross(u, d[..., 1:]))
    return quaternion.rotate_vectors(r, p) + translation
