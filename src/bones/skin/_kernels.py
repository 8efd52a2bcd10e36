"""Numba skinning kernels, each compiled serial and parallel over (matrix set, block of
vertices) from one source (:func:`bones._threads.kernel_pair`).

Every kernel works in 3D (2D skins are embedded in the z = 0 plane by the caller) and in the
dtype of its arrays (float32 or float64), accumulating in that dtype. Influences are padded:
an unused slot has weight 0 and a valid bone id, so no kernel branches on padding. N is the
flattened batch of poses. Per-bone data come as flat rows (one row per matrix set) indexed
by bone id times a stride: this keeps each gather to one multiply-add.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.math import _scalar as qv

#: Vertices per parallel task.
BLOCK = 4096
#: Vertex influences (vertices × influences) per thread below which a kernel runs serially.
MIN_INFLUENCES_PER_THREAD = 1 << 16


@njit(cache=True, inline="always")
def _task_range(task, n_blocks, n_vertices):
    """Task -> (matrix set, first vertex, end vertex) of its block."""
    start = (task % n_blocks) * BLOCK
    return task // n_blocks, start, min(start + BLOCK, n_vertices)


@kernel_pair(MIN_INFLUENCES_PER_THREAD, fastmath=True)
def _lbs(mats, influences, out):
    """Linear blend skinning: out[n, v] = (Σ_k weights[v, k] · M[n, ids[v, k]]) · points[v].

    The 3×4 matrices are blended first (twelve multiply-adds per influence), then the blend
    transforms the point once. mats (N, J·12): each bone's 3×4 matrix [linear | translation]
    row-major, one after another; influences: :class:`bones.skin.skin.Influences` (ids
    (V, K) unsigned ints, weights (V, K), points (V, 3)); out (N, V, 3). With a zero
    translation column this blends vectors (normals).
    """
    ids, weights, points = influences
    n_vertices, n_k = ids.shape
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(mats.shape[0] * n_blocks):
        n, start, stop = _task_range(task, n_blocks, n_vertices)
        m = mats[n]
        o = out[n]
        for v in range(start, stop):
            px, py, pz = points[v, 0], points[v, 1], points[v, 2]
            a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = a8 = a9 = a10 = a11 = px - px  # dtype 0
            for k in range(n_k):
                b = ids[v, k] * 12
                w = weights[v, k]
                a0 += w * m[b]
                a1 += w * m[b + 1]
                a2 += w * m[b + 2]
                a3 += w * m[b + 3]
                a4 += w * m[b + 4]
                a5 += w * m[b + 5]
                a6 += w * m[b + 6]
                a7 += w * m[b + 7]
                a8 += w * m[b + 8]
                a9 += w * m[b + 9]
                a10 += w * m[b + 10]
                a11 += w * m[b + 11]
            o[v, 0] = a0 * px + a1 * py + a2 * pz + a3
            o[v, 1] = a4 * px + a5 * py + a6 * pz + a7
            o[v, 2] = a8 * px + a9 * py + a10 * pz + a11


@njit(cache=True, inline="always")
def _dq_add(q, b, w, pivot, acc):
    """acc (8 sums: real then dual part) plus w times bone b's dual quaternion q[b:b + 8],
    negated when its real part points away from `pivot` (the antipodal sign fix)."""
    if qv.qdot((q[b], q[b + 1], q[b + 2], q[b + 3]), pivot) < 0:
        w = -w
    return (acc[0] + w * q[b], acc[1] + w * q[b + 1], acc[2] + w * q[b + 2],
            acc[3] + w * q[b + 3], acc[4] + w * q[b + 4], acc[5] + w * q[b + 5],
            acc[6] + w * q[b + 6], acc[7] + w * q[b + 7])


@kernel_pair(MIN_INFLUENCES_PER_THREAD, fastmath=True)
def _dqs(dq, stretch, use_stretch, influences, out):
    """Dual-quaternion skinning with the antipodal sign fix.

    dq (N, J·8): each bone's unit dual quaternion of its rigid motion, real part (w, x, y, z)
    then dual part; stretch (N, J·9): each bone's stretch P (3×3, row-major), blended
    linearly first when use_stretch; influences: :class:`bones.skin.skin.Influences`, each
    vertex's heaviest influence first (the sign pivot); out (N, V, 3). A quaternion whose
    dot product with the pivot's is negative is negated before blending, so the blend takes
    the short way round. With a zero dual part this turns vectors (normals) by the blended
    rotation.
    """
    ids, weights, points = influences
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
            zero = px - px                 # the points' dtype
            acc = (zero, zero, zero, zero, zero, zero, zero, zero)
            for k in range(n_k):
                acc = _dq_add(q, ids[v, k] * 8, weights[v, k], pivot, acc)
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
            r = (rw / norm, rx / norm, ry / norm, rz / norm)
            d = (dw / norm, dx / norm, dy / norm, dz / norm)
            # p' = r p r* + 2 (w_r d_v - w_d r_v + r_v × d_v), all in the points' dtype
            turned = qv.rotate(r, (px, py, pz))
            u = (r[1], r[2], r[3])
            dv = (d[1], d[2], d[3])
            shift = qv.add(qv.sub(qv.scaled(dv, r[0]), qv.scaled(u, d[0])), qv.cross(u, dv))
            o[v, 0] = turned[0] + shift[0] + shift[0]
            o[v, 1] = turned[1] + shift[1] + shift[1]
            o[v, 2] = turned[2] + shift[2] + shift[2]


@njit(cache=True)
def rigid_dual_quaternions(rotation, translation, real, dual):
    """Unit dual quaternions of rigid motions x -> R x + t.

    rotation (M, 3, 3) rotation matrices; translation (M, 3); writes real (M, 4) = the unit
    quaternion (w, x, y, z) of R with w >= 0 and dual (M, 4) = ½ (0, t) ⊗ real.
    """
    for i in range(rotation.shape[0]):
        r = rotation[i]
        q = qv.from_matrix(((r[0, 0], r[0, 1], r[0, 2]), (r[1, 0], r[1, 1], r[1, 2]),
                            (r[2, 0], r[2, 1], r[2, 2])))
        t = (0.0, translation[i, 0], translation[i, 1], translation[i, 2])
        d = qv.mul(t, q)
        for c in range(4):
            real[i, c] = q[c]
            dual[i, c] = 0.5 * d[c]


LBS = _lbs
DQS = _dqs
lbs = _lbs.parallel
dqs = _dqs.parallel
