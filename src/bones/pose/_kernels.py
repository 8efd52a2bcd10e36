"""Numba kernels of forward kinematics, one per dimension.

Inputs are flattened to one batch axis N; every array is C-contiguous float64.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _attach3(out, n, j, parent, lin, t, parent_length, flag):
    """Write the 3D world matrix of bone j of pose n into out[n, j].

    lin (3, 3) and t (3,) are the bone's local linear part and translation; the parent's world
    matrix is out[n, parent] (parent < j, already computed) and its length `parent_length`.
    flag bit 1 keeps the local linear part as the world one (absolute angle); bit 2 keeps t as
    the world origin (absolute position). A root (parent < 0) is its own world transform.
    """
    if parent < 0:
        for r in range(3):
            for c in range(3):
                out[n, j, r, c] = lin[r, c]
            out[n, j, r, 3] = t[r]
    else:
        if flag & 2:
            for r in range(3):
                out[n, j, r, 3] = t[r]
        else:
            for r in range(3):
                acc = out[n, parent, r, 3] + out[n, parent, r, 0] * parent_length
                for c in range(3):
                    acc += out[n, parent, r, c] * t[c]
                out[n, j, r, 3] = acc
        if flag & 1:
            for r in range(3):
                for c in range(3):
                    out[n, j, r, c] = lin[r, c]
        else:
            for r in range(3):
                for c in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += out[n, parent, r, k] * lin[k, c]
                    out[n, j, r, c] = acc
    for c in range(3):
        out[n, j, 3, c] = 0.0
    out[n, j, 3, 3] = 1.0


@njit(cache=True, parallel=True)
def fk2d(angle, translation, scale, length, parents, flags, out):
    """2D world matrices. angle (N, J) radians, translation/scale (N, J, 2), length (N, J),
    parents/flags (J,), out (N, J, 3, 3).

    A 2D affine map is six numbers, so the composition is written out in scalars: a bone's
    local linear part a = R(angle)·S and translation t, its parent's world matrix P, then the
    world linear part is P·a (or a, absolute angle) and the origin P·(parent length + t)
    (or t, absolute position).
    """
    n_poses, n_bones = angle.shape
    for n in prange(n_poses):
        for j in range(n_bones):
            c = np.cos(angle[n, j])
            s = np.sin(angle[n, j])
            sx = scale[n, j, 0]
            sy = scale[n, j, 1]
            a00 = c * sx
            a01 = -s * sy
            a10 = s * sx
            a11 = c * sy
            tx = translation[n, j, 0]
            ty = translation[n, j, 1]
            w = out[n, j]
            p = parents[j]
            f = flags[j] if p >= 0 else 3
            if f & 2:
                w[0, 2] = tx
                w[1, 2] = ty
            else:
                pw = out[n, p]
                ox = length[n, p] + tx
                w[0, 2] = pw[0, 0] * ox + pw[0, 1] * ty + pw[0, 2]
                w[1, 2] = pw[1, 0] * ox + pw[1, 1] * ty + pw[1, 2]
            if f & 1:
                w[0, 0] = a00
                w[0, 1] = a01
                w[1, 0] = a10
                w[1, 1] = a11
            else:
                pw = out[n, p]
                w[0, 0] = pw[0, 0] * a00 + pw[0, 1] * a10
                w[0, 1] = pw[0, 0] * a01 + pw[0, 1] * a11
                w[1, 0] = pw[1, 0] * a00 + pw[1, 1] * a10
                w[1, 1] = pw[1, 0] * a01 + pw[1, 1] * a11
            w[2, 0] = 0.0
            w[2, 1] = 0.0
            w[2, 2] = 1.0


@njit(cache=True, parallel=True)
def fk3d(quat, translation, scale, length, parents, flags, out):
    """3D world matrices. quat (N, J, 4) unit (w, x, y, z), translation/scale (N, J, 3),
    length (N, J), parents/flags (J,), out (N, J, 4, 4)."""
    n_poses, n_bones = quat.shape[0], quat.shape[1]
    for n in prange(n_poses):
        lin = np.empty((3, 3))
        for j in range(n_bones):
            w = quat[n, j, 0]
            x = quat[n, j, 1]
            y = quat[n, j, 2]
            z = quat[n, j, 3]
            sx = scale[n, j, 0]
            sy = scale[n, j, 1]
            sz = scale[n, j, 2]
            lin[0, 0] = (1.0 - 2.0 * (y * y + z * z)) * sx
            lin[0, 1] = 2.0 * (x * y - w * z) * sy
            lin[0, 2] = 2.0 * (x * z + w * y) * sz
            lin[1, 0] = 2.0 * (x * y + w * z) * sx
            lin[1, 1] = (1.0 - 2.0 * (x * x + z * z)) * sy
            lin[1, 2] = 2.0 * (y * z - w * x) * sz
            lin[2, 0] = 2.0 * (x * z - w * y) * sx
            lin[2, 1] = 2.0 * (y * z + w * x) * sy
            lin[2, 2] = (1.0 - 2.0 * (x * x + y * y)) * sz
            p = parents[j]
            plen = length[n, p] if p >= 0 else 0.0
            _attach3(out, n, j, p, lin, translation[n, j], plen, flags[j])
