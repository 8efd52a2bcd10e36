"""Unit quaternions stored as (w, x, y, z), batched over leading dimensions.

A quaternion q rotates a vector v as q v q*; `multiply(a, b)` rotates by b first, then a.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _as_quat(q: ArrayLike, name: str = "q") -> NDArray[np.float64]:
    a = np.asarray(q, dtype=np.float64)
    if a.shape[-1:] != (4,):
        raise ValueError(f"{name} must have shape (..., 4) as (w, x, y, z), got {a.shape}")
    return a


def identity(shape: tuple[int, ...] = ()) -> NDArray[np.float64]:
    """Identity rotations of the given batch shape, shape (*shape, 4)."""
    return np.broadcast_to(IDENTITY, (*shape, 4)).copy()


def multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Hamilton products a ⊗ b, shapes (..., 4) broadcast together."""
    a, b = _as_quat(a, "a"), _as_quat(b, "b")
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def conjugate(q: ArrayLike) -> NDArray[np.float64]:
    """Conjugates (the inverse of unit quaternions), shape (..., 4)."""
    q = _as_quat(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def normalize(q: ArrayLike) -> NDArray[np.float64]:
    """Quaternions scaled to unit length, shape (..., 4). Zero quaternions are an error."""
    q = _as_quat(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0.0) or not np.all(np.isfinite(n)):
        raise ValueError("cannot normalise a zero or non-finite quaternion")
    return q / n


def from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> NDArray[np.float64]:
    """Rotations by `angle` radians (shape (...)) about unit-normalised `axis` (shape (..., 3))."""
    ax = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(ax, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError("rotation axis must not be zero")
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * ax / n], axis=-1)


def _matrix_terms() -> NDArray[np.float64]:
    """(16, 9): the products q_k q_l (row 4k + l) -> 2·(rotation matrix - identity), row-major,
    in the form 1 - 2(y² + z²), 2(xy - wz), ... that the kernels use."""
    w, x, y, z = range(4)
    terms = {  # matrix entry -> ((k, l, sign), ...)
        0: ((y, y, -1), (z, z, -1)), 1: ((x, y, 1), (w, z, -1)), 2: ((x, z, 1), (w, y, 1)),
        3: ((x, y, 1), (w, z, 1)), 4: ((x, x, -1), (z, z, -1)), 5: ((y, z, 1), (w, x, -1)),
        6: ((x, z, 1), (w, y, -1)), 7: ((y, z, 1), (w, x, 1)), 8: ((x, x, -1), (y, y, -1)),
    }
    c = np.zeros((16, 9))
    for entry, products in terms.items():
        for k, m, sign in products:
            c[4 * k + m, entry] += 2.0 * sign
    return c


_MATRIX_TERMS = _matrix_terms()
_EYE_FLAT = np.eye(3).ravel()


def to_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices of unit quaternions, shape (..., 4) -> (..., 3, 3).

    Entries as in :func:`bones.math._scalar.to_matrix`: 1 - 2(y² + z²), 2(xy - wz), ...
    """
    q = _as_quat(q)
    products = (q[..., :, None] * q[..., None, :]).reshape(*q.shape[:-1], 16)
    return (products @ _MATRIX_TERMS + _EYE_FLAT).reshape(*q.shape[:-1], 3, 3)


def _from_matrix_terms() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(9, 20) weights and (20,) constants taking a rotation matrix's entries (row-major) to
    the four candidates of :func:`from_matrix` (rows 0..3 of a (4, 4), 4 |q_c| q for c = w,
    x, y, z) followed by the trace and the diagonal that choose among them."""
    def e(i: int, j: int) -> int:
        return 3 * i + j

    # Each entry: (constant, [(sign, row, column), ...]).
    diag = [(1, 0, 0), (1, 1, 1), (1, 2, 2)]
    d21, d02, d10 = [(1, 2, 1), (-1, 1, 2)], [(1, 0, 2), (-1, 2, 0)], [(1, 1, 0), (-1, 0, 1)]
    s01, s02, s12 = [(1, 0, 1), (1, 1, 0)], [(1, 0, 2), (1, 2, 0)], [(1, 1, 2), (1, 2, 1)]

    def flipped(c: int) -> list[tuple[int, int, int]]:  # +m_cc - the other diagonal entries
        return [(1 if k == c else -1, k, k) for k in range(3)]

    entries = [(1, diag), (0, d21), (0, d02), (0, d10),
               (0, d21), (1, flipped(0)), (0, s01), (0, s02),
               (0, d02), (0, s01), (1, flipped(1)), (0, s12),
               (0, d10), (0, s02), (0, s12), (1, flipped(2)),
               (0, diag), (0, [(1, 0, 0)]), (0, [(1, 1, 1)]), (0, [(1, 2, 2)])]
    weights, ones = np.zeros((9, len(entries))), np.zeros(len(entries))
    for col, (constant, parts) in enumerate(entries):
        ones[col] = constant
        for sign, i, j in parts:
            weights[e(i, j), col] += sign
    return weights, ones


_FROM_MATRIX_TERMS, _FROM_MATRIX_ONES = _from_matrix_terms()


def from_matrix(m: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternions (w >= 0) of rotation matrices, shape (..., 3, 3) -> (..., 4).

    Uses the largest-diagonal branch per matrix, so it is stable for every rotation.
    """
    m = np.asarray(m, dtype=np.float64)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices must have shape (..., 3, 3), got {m.shape}")
    batch = m.shape[:-2]
    terms = m.reshape(-1, 9) @ _FROM_MATRIX_TERMS
    terms += _FROM_MATRIX_ONES
    choice = terms[:, 16:].argmax(axis=1)
    q = terms[:, :16].reshape(-1, 4, 4)[np.arange(len(terms)), choice]
    norm = np.sqrt(np.einsum("ij,ij->i", q, q))
    # Dividing by -norm where w < 0 normalises and turns q to the w >= 0 side at once.
    q /= np.where(q[:, 0] < 0, -norm, norm)[:, None]
    return q.reshape(*batch, 4)


def rotate_vectors(q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """Vectors v (shape (..., 3)) rotated by unit quaternions q (shape (..., 4))."""
    q = _as_quat(q)
    v = np.asarray(v, dtype=np.float64)
    u, w = q[..., 1:], q[..., :1]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def align_signs(reference: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """q with its sign flipped wherever its dot product with `reference` is negative.

    q and -q are the same rotation; interpolating from `reference` to the aligned q takes the
    short way round. Shapes (..., 4) broadcast together.
    """
    reference, q = _as_quat(reference, "reference"), _as_quat(q)
    dot = np.sum(reference * q, axis=-1, keepdims=True)
    return np.where(dot < 0.0, -q, q)


def nlerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """Normalised linear interpolation from a to b, the short way, at fractions t (...)."""
    a = _as_quat(a, "a")
    b = align_signs(a, b)
    t = np.asarray(t, dtype=np.float64)[..., None]
    q = a + (b - a) * t
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def slerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """Spherical linear interpolation from a to b (short way round) at fractions t (shape (...)).

    Constant angular speed; falls back to nlerp where the two rotations nearly coincide.
    """
    a = _as_quat(a, "a")
    b = align_signs(a, b)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.clip(np.sum(a * b, axis=-1, keepdims=True), -1.0, 1.0)
    theta = np.arccos(dot)
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-9
    safe = np.where(near, 1.0, sin_theta)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    q = wa * a + wb * b
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
