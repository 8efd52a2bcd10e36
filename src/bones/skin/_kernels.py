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


@njit(cache=True, parallel=True, fastmath=True)
def lbs(mats, ids, weights, points, out):
    """Linear blend skinning: out[n, v] = Σ_k weights[v, k] · M[n, ids[v, k]] · points[v].

    mats (N, J·12): each bone's affine rows [L | t] (3×4, row-major) one after another;
    ids (V, K) int32; weights (V, K); points (V, 3); out (N, V, 3). With t = 0 this blends
    vectors (normals) instead of points.
    """
    n_sets = mats.shape[0]
    n_vertices, n_k = ids.shape
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(n_sets * n_blocks):
        n = task // n_blocks
        start = (task % n_blocks) * BLOCK
        stop = min(start + BLOCK, n_vertices)
        m = mats[n]
        o = out[n]
        for v in range(start, stop):
            px = points[v, 0]
            py = points[v, 1]
            pz = points[v, 2]
            x = px * 0
            y = x
            z = x
            for k in range(n_k):
                b = ids[v, k] * 12
                w = weights[v, k]
                x += w * (m[b] * px + m[b + 1] * py + m[b + 2] * pz + m[b + 3])
                y += w * (m[b + 4] * px + m[b + 5] * py + m[b + 6] * pz + m[b + 7])
                z += w * (m[b + 8] * px + m[b + 9] * py + m[b + 10] * pz + m[b + 11])
            o[v, 0] = x
            o[v, 1] = y
            o[v, 2] = z


@njit(cache=True, parallel=True, fastmath=True)
def dqs(real, dual, stretch, use_stretch, ids, weights, points, out):
    """Dual-quaternion skinning with the antipodal sign fix.

    real, dual (N, J·4): each bone's unit dual quaternion (w, x, y, z) of its rigid motion;
    stretch (N, J·9): each bone's stretch P (3×3, row-major), blended linearly first when
    use_stretch; ids (V, K) int32 with each vertex's heaviest influence first (the sign
    pivot); weights (V, K); points (V, 3); out (N, V, 3). A quaternion whose dot product with
    the pivot's is negative is negated before blending, so the blend takes the short way
    round. With dual = 0 this turns vectors (normals) by the blended rotation.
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
        o = out[n]
        for v in range(start, stop):
            px = points[v, 0]
            py = points[v, 1]
            pz = points[v, 2]
            c = ids[v, 0] * 4
            pw = qr[c]
            pxq = qr[c + 1]
            pyq = qr[c + 2]
            pzq = qr[c + 3]
            rw = px * 0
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
                b = ids[v, k] * 4
                w = weights[v, k]
                if qr[b] * pw + qr[b + 1] * pxq + qr[b + 2] * pyq + qr[b + 3] * pzq < 0:
                    w = -w
                rw += w * qr[b]
                rx += w * qr[b + 1]
                ry += w * qr[b + 2]
                rz += w * qr[b + 3]
                dw += w * qd[b]
                dx += w * qd[b + 1]
                dy += w * qd[b + 2]
                dz += w * qd[b + 3]
                if use_stretch:
                    a = abs(w)
                    s = ids[v, k] * 9
                    sx += a * (st[s] * px + st[s + 1] * py + st[s + 2] * pz)
                    sy += a * (st[s + 3] * px + st[s + 4] * py + st[s + 5] * pz)
                    sz += a * (st[s + 6] * px + st[s + 7] * py + st[s + 8] * pz)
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
            o[v, 0] = px + ex + ex
            o[v, 1] = py + ey + ey
            o[v, 2] = pz + ez + ez
