"""Numba skinning kernels, parallel over (matrix set, block of vertices).

Every kernel works in 3D (2D skins are embedded in the z = 0 plane by the caller) and in the
dtype of its arrays (float32 or float64). Influences are padded: an unused slot has weight 0
and a valid bone id, so no kernel branches on padding. N is the flattened batch of poses.
Per-bone data come as flat rows (one row per matrix set) indexed by bone id times a stride:
this lets the compiler keep the gathers to one multiply-add each.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: Vertices per parallel task.
BLOCK = 4096
#: Influences per vertex come in groups of this many (padded), unrolled in the LBS kernel.
GROUP = 4


@njit(cache=True, inline="always")
def _task_range(task, n_blocks, n_vertices):
    """Task -> (matrix set, first vertex, end vertex) of its block."""
    start = (task % n_blocks) * BLOCK
    return task // n_blocks, start, min(start + BLOCK, n_vertices)


@njit(cache=True, inline="always")
def _blend(m, b, w, px, py, pz, acc):
    """acc (4 sums) plus w times the homogeneous matrix at m[b:b + 16] (column-major: four
    columns of four rows) applied to (px, py, pz, 1). The four lanes are alike, so the
    compiler turns them into one SIMD multiply-add per column."""
    return (acc[0] + w * (m[b] * px + m[b + 4] * py + m[b + 8] * pz + m[b + 12]),
            acc[1] + w * (m[b + 1] * px + m[b + 5] * py + m[b + 9] * pz + m[b + 13]),
            acc[2] + w * (m[b + 2] * px + m[b + 6] * py + m[b + 10] * pz + m[b + 14]),
            acc[3] + w * (m[b + 3] * px + m[b + 7] * py + m[b + 11] * pz + m[b + 15]))


@njit(cache=True, parallel=True, fastmath=True)
def lbs(mats, ids, weights, points, out):
    """Linear blend skinning: out[n, v] = Σ_k weights[v, k] · M[n, ids[v, k]] · points[v].

    mats (N, J·16): each bone's homogeneous 4×4 matrix in column-major order, one after
    another; ids (V, K) unsigned ints and weights (V, K), K a multiple of GROUP; points
    (V, 3); out (N, V, 3). With a zero translation column this blends vectors (normals).
    """
    n_vertices, n_k = ids.shape
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(mats.shape[0] * n_blocks):
        n, start, stop = _task_range(task, n_blocks, n_vertices)
        m = mats[n]
        o = out[n]
        for v in range(start, stop):
            px, py, pz = points[v, 0], points[v, 1], points[v, 2]
            zero = px - px  # the points' dtype: px * 0 would promote float32 to float64
            acc = (zero, zero, zero, zero)
            for k in range(0, n_k, GROUP):
                acc = _blend(m, ids[v, k] * 16, weights[v, k], px, py, pz, acc)
                acc = _blend(m, ids[v, k + 1] * 16, weights[v, k + 1], px, py, pz, acc)
                acc = _blend(m, ids[v, k + 2] * 16, weights[v, k + 2], px, py, pz, acc)
                acc = _blend(m, ids[v, k + 3] * 16, weights[v, k + 3], px, py, pz, acc)
            o[v, 0] = acc[0]
            o[v, 1] = acc[1]
            o[v, 2] = acc[2]


@njit(cache=True, inline="always")
def _dq_add(q, b, w, pivot, acc):
    """acc (8 sums: real then dual part) plus w times bone b's dual quaternion q[b:b + 8],
    negated when its real part points away from `pivot` (the antipodal sign fix)."""
    if q[b] * pivot[0] + q[b + 1] * pivot[1] + q[b + 2] * pivot[2] + q[b + 3] * pivot[3] < 0:
        w = -w
    return (acc[0] + w * q[b], acc[1] + w * q[b + 1], acc[2] + w * q[b + 2],
            acc[3] + w * q[b + 3], acc[4] + w * q[b + 4], acc[5] + w * q[b + 5],
            acc[6] + w * q[b + 6], acc[7] + w * q[b + 7])


@njit(cache=True, parallel=True, fastmath=True)
def dqs(dq, stretch, use_stretch, ids, weights, points, out):
    """Dual-quaternion skinning with the antipodal sign fix.

    dq (N, J·8): each bone's unit dual quaternion of its rigid motion, real part (w, x, y, z)
    then dual part; stretch (N, J·9): each bone's stretch P (3×3, row-major), blended
    linearly first when use_stretch; ids (V, K) unsigned ints with each vertex's heaviest
    influence first (the sign pivot) and weights (V, K), K a multiple of GROUP; points
    (V, 3); out (N, V, 3). A quaternion whose dot product with the pivot's is negative is
    negated before blending, so the blend takes the short way round. With a zero dual part
    this turns vectors (normals) by the blended rotation.
    """
    n_vertices, n_k = ids.shape
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(dq.shape[0] * n_blocks):
        n, start, stop = _task_range(task, n_blocks, n_vertices)
        q = dq[n]
        st = stretch[n]
        o = out[n]
        for v in range(start, stop):
            px, py, pz = points[v, 0], points[v, 1], points[v, 2]
            c = ids[v, 0] * 8
            pivot = (q[c], q[c + 1], q[c + 2], q[c + 3])
            zero = px - px  # the points' dtype: px * 0 would promote float32 to float64
            acc = (zero, zero, zero, zero, zero, zero, zero, zero)
            for k in range(0, n_k, GROUP):
                acc = _dq_add(q, ids[v, k] * 8, weights[v, k], pivot, acc)
                acc = _dq_add(q, ids[v, k + 1] * 8, weights[v, k + 1], pivot, acc)
                acc = _dq_add(q, ids[v, k + 2] * 8, weights[v, k + 2], pivot, acc)
                acc = _dq_add(q, ids[v, k + 3] * 8, weights[v, k + 3], pivot, acc)
            rw, rx, ry, rz, dw, dx, dy, dz = acc
            if use_stretch:
                sx = sy = sz = zero
                for k in range(n_k):
                    s = ids[v, k] * 9
                    w = weights[v, k]
                    sx += w * (st[s] * px + st[s + 1] * py + st[s + 2] * pz)
                    sy += w * (st[s + 3] * px + st[s + 4] * py + st[s + 5] * pz)
                    sz += w * (st[s + 6] * px + st[s + 7] * py + st[s + 8] * pz)
                px, py, pz = sx, sy, sz
            norm = np.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
            rw /= norm
            rx /= norm
            ry /= norm
            rz /= norm
            dw /= norm
            dx /= norm
            dy /= norm
            dz /= norm
            # p' = p + 2 r × (r × p + w p) + 2 (w d − d_w r + r × d), without mixing dtypes
            cx = ry * pz - rz * py + rw * px
            cy = rz * px - rx * pz + rw * py
            cz = rx * py - ry * px + rw * pz
            ex = ry * cz - rz * cy + rw * dx - dw * rx + ry * dz - rz * dy
            ey = rz * cx - rx * cz + rw * dy - dw * ry + rz * dx - rx * dz
            ez = rx * cy - ry * cx + rw * dz - dw * rz + rx * dy - ry * dx
            o[v, 0] = px + ex + ex
            o[v, 1] = py + ey + ey
            o[v, 2] = pz + ez + ez


@njit(cache=True)
def rigid_dual_quaternions(rotation, translation, real, dual):
    """Unit dual quaternions of rigid motions x -> R x + t.

    rotation (M, 3, 3) rotation matrices; translation (M, 3); writes real (M, 4) = the unit
    quaternion (w, x, y, z) of R with w >= 0 (Shepperd's method, stable for every rotation)
    and dual (M, 4) = ½ (0, t) ⊗ real.
    """
    for i in range(rotation.shape[0]):
        r = rotation[i]
        trace = r[0, 0] + r[1, 1] + r[2, 2]
        if trace > 0:
            s = 2.0 * np.sqrt(trace + 1.0)
            w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (
                r[1, 0] - r[0, 1]) / s
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
            w, x, y, z = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (
                r[0, 2] + r[2, 0]) / s
        elif r[1, 1] > r[2, 2]:
            s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
            w, x, y, z = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (
                r[1, 2] + r[2, 1]) / s
        else:
            s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
            w, x, y, z = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (
                r[1, 2] + r[2, 1]) / s, 0.25 * s
        norm = np.sqrt(w * w + x * x + y * y + z * z)
        if w < 0:
            norm = -norm
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        tx, ty, tz = translation[i, 0], translation[i, 1], translation[i, 2]
        real[i, 0], real[i, 1], real[i, 2], real[i, 3] = w, x, y, z
        dual[i, 0] = -0.5 * (tx * x + ty * y + tz * z)
        dual[i, 1] = 0.5 * (tx * w + ty * z - tz * y)
        dual[i, 2] = 0.5 * (ty * w + tz * x - tx * z)
        dual[i, 3] = 0.5 * (tz * w + tx * y - ty * x)
