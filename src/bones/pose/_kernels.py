"""Numba kernels of forward kinematics, one per dimension, sharing one composition step.

Inputs are flattened to one batch axis N; every array is C-contiguous float64.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _attach(out, n, j, parent, lin, t, parent_length, flag):
    """Write the world matrix of bone j of pose n into out[n, j].

    lin (D, D) and t (D,) are the bone's local linear part and translation; the parent's world
    matrix is out[n, parent] (parent < j, already computed) and its length `parent_length`.
    flag bit 1 keeps the local linear part as the world one (absolute angle); bit 2 keeps t as
    the world origin (absolute position). A root (parent < 0) is its own world transform.
    """
    dim = t.shape[0]
    if parent < 0:
        for r in range(dim):
            for c in range(dim):
                out[n, j, r, c] = lin[r, c]
            out[n, j, r, dim] = t[r]
    else:
        if flag & 2:
            for r in range(dim):
                out[n, j, r, dim] = t[r]
        else:
            for r in range(dim):
                acc = out[n, parent, r, dim] + out[n, parent, r, 0] * parent_length
                for c in range(dim):
                    acc += out[n, parent, r, c] * t[c]
                out[n, j, r, dim] = acc
        if flag & 1:
            for r in range(dim):
                for c in range(dim):
                    out[n, j, r, c] = lin[r, c]
        else:
            for r in range(dim):
                for c in range(dim):
                    acc = 0.0
                    for k in range(dim):
                        acc += out[n, parent, r, k] * lin[k, c]
                    out[n, j, r, c] = acc
    for c in range(dim):
        out[n, j, dim, c] = 0.0
    out[n, j, dim, dim] = 1.0


@njit(cache=True, parallel=True)
def fk2d(angle, translation, scale, length, parents, flags, out):
    """2D world matrices. angle (N, J) radians, translation/scale (N, J, 2), length (N, J),
    parents/flags (J,), out (N, J, 3, 3)."""
    n_poses, n_bones = angle.shape
    for n in prange(n_poses):
        lin = np.empty((2, 2))
        for j in range(n_bones):
            c = np.cos(angle[n, j])
            s = np.sin(angle[n, j])
            sx = scale[n, j, 0]
            sy = scale[n, j, 1]
            lin[0, 0] = c * sx
            lin[0, 1] = -s * sy
            lin[1, 0] = s * sx
            lin[1, 1] = c * sy
            p = parents[j]
            plen = length[n, p] if p >= 0 else 0.0
            _attach(out, n, j, p, lin, translation[n, j], plen, flags[j])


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
            _attach(out, n, j, p, lin, translation[n, j], plen, flags[j])
