"""Numba skinning kernels, parallel over (matrix set, block of vertices).

Every kernel works in 3D (2D skins are embedded in the z = 0 plane by the caller) and in the
dtype of its arrays (float32 or float64). Influences are padded: an unused slot has weight 0
and a valid bone id, so no kernel branches on padding. N is the flattened batch of poses.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: Vertices per parallel task.
BLOCK = 2048


@njit(cache=True, parallel=True, fastmath=True)
def lbs(mats, ids, weights, points, out):
    """Linear blend skinning: out[n, v] = Σ_k weights[v, k] · mats[n, ids[v, k]] · points[v].

    mats (N, J, 3, 4) affine rows [L | t]; ids (V, K) int32; weights (V, K); points (V, 3);
    out (N, V, 3). With t = 0 in mats this blends vectors (normals) instead of points.
    """
    n_sets = mats.shape[0]
    n_vertices, n_k = ids.shape
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(n_sets * n_blocks):
        n = task // n_blocks
        start = (task % n_blocks) * BLOCK
        stop = min(start + BLOCK, n_vertices)
        m = mats[n]
        for v in range(start, stop):
            px = points[v, 0]
            py = points[v, 1]
            pz = points[v, 2]
            b = ids[v, 0]
            w = weights[v, 0]
            x = w * (m[b, 0, 0] * px + m[b, 0, 1] * py + m[b, 0, 2] * pz + m[b, 0, 3])
            y = w * (m[b, 1, 0] * px + m[b, 1, 1] * py + m[b, 1, 2] * pz + m[b, 1, 3])
            z = w * (m[b, 2, 0] * px + m[b, 2, 1] * py + m[b, 2, 2] * pz + m[b, 2, 3])
            for k in range(1, n_k):
                b = ids[v, k]
                w = weights[v, k]
                x += w * (m[b, 0, 0] * px + m[b, 0, 1] * py + m[b, 0, 2] * pz + m[b, 0, 3])
                y += w * (m[b, 1, 0] * px + m[b, 1, 1] * py + m[b, 1, 2] * pz + m[b, 1, 3])
                z += w * (m[b, 2, 0] * px + m[b, 2, 1] * py + m[b, 2, 2] * pz + m[b, 2, 3])
            out[n, v, 0] = x
            out[n, v, 1] = y
            out[n, v, 2] = z


@njit(cache=True, parallel=True, fastmath=True)
def dqs(real, dual, stretch, use_stretch, ids, weights, points, out):
    """Dual-quaternion skinning with the antipodal sign fix.

    real, dual (N, J, 4): unit dual quaternions (w, x, y, z) of each bone's rigid motion;
    stretch (N, J, 3, 3): each bone's stretch P, blended linearly first when use_stretch;
    ids (V, K) int32 with each vertex's heaviest influence first (the sign pivot); weights
    (V, K); points (V, 3); out (N, V, 3). A quaternion whose dot product with the pivot's is
    negative is negated before blending, so the blend takes the short way round.
    With dual = 0 this rotates vectors (normals) by the blended rotation.
    """
    n_sets = real.shape[0]
    n_vertices, n_k = ids.shape
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(n_sets * n_blocks):
        n = task // n_blocks
        start = (task % n_blocks) * BLOCK
        stop = min(start + BLOCK, n_vertices)
        qr = real[n]
        qd = dual[n]
        st = stretch[n]
        for v in range(start, stop):
            px = points[v, 0]
            py = points[v, 1]
            pz = points[v, 2]
            b0 = ids[v, 0]
            rw = qr[b0, 0] * 0
            rx = rw
            ry = rw
            rz = rw
            dw = rw
            dx = rw
            dy = rw
            dz = rw
            sx = rw
            sy = rw
            sz = rw
            for k in range(n_k):
                b = ids[v, k]
                w = weights[v, k]
                dot = (qr[b, 0] * qr[b0, 0] + qr[b, 1] * qr[b0, 1] + qr[b, 2] * qr[b0, 2]
                       + qr[b, 3] * qr[b0, 3])
                if dot < 0:
                    w = -w
                rw += w * qr[b, 0]
                rx += w * qr[b, 1]
                ry += w * qr[b, 2]
                rz += w * qr[b, 3]
                dw += w * qd[b, 0]
                dx += w * qd[b, 1]
                dy += w * qd[b, 2]
                dz += w * qd[b, 3]
                if use_stretch:
                    a = abs(w)
                    sx += a * (st[b, 0, 0] * px + st[b, 0, 1] * py + st[b, 0, 2] * pz)
                    sy += a * (st[b, 1, 0] * px + st[b, 1, 1] * py + st[b, 1, 2] * pz)
                    sz += a * (st[b, 2, 0] * px + st[b, 2, 1] * py + st[b, 2, 2] * pz)
            if use_stretch:
                px = sx
                py = sy
                pz = sz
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
            out[n, v, 0] = px + ex + ex
            out[n, v, 1] = py + ey + ey
            out[n, v, 2] = pz + ez + ez
