"""Numba kernels of forward kinematics, one per dimension, each compiled serial and parallel
over poses from one source (:func:`bones._threads.kernel_pair`).

Inputs are flattened to one batch axis N; every array is C-contiguous float64. The names and
argument order ``fk2d(angle, shear, translation, scale, length, parents, bits, out)`` and
``fk3d(quat, translation, scale, length, parents, flags, out)`` are stable (other kernels'
callers use them directly; ``bits`` is :func:`bones.pose.fk.kernel_bits`): they are the
parallel variants; ``fk2d_serial`` and ``fk3d_serial`` run on the calling thread, and
``FK2D`` / ``FK3D`` pick one by the work's size (``FK3D(n_poses * n_bones, quat, ...)``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.math import _scalar as qv

#: Bone-poses per thread below which FK runs serially (a thread costs a few microseconds to
#: wake; FK costs about 10-40 ns per bone-pose).
MIN_BONES_PER_THREAD = 20_000
#: Poses a thread takes at a time from the parallel loop.
POSES_PER_CHUNK = 64


@njit(cache=True, inline="always")
def _attach3(out, n, j, parent, lin, t, parent_length, flag):
    """Write the 3D world matrix of bone j of pose n into out[n, j].

    lin (three rows) and t (3 floats) are the bone's local linear part and translation; the
    parent's world matrix is out[n, parent] (parent < j, already computed) and its length
    `parent_length`. flag bit 1 keeps the local linear part as the world one (absolute
    angle); bit 2 keeps t as the world origin (absolute position). A root (parent < 0) is its
    own world transform.
    """
    w = out[n, j]
    if parent < 0:
        world_lin = lin
        origin = t
    else:
        pw = out[n, parent]
        p_lin = ((pw[0, 0], pw[0, 1], pw[0, 2]), (pw[1, 0], pw[1, 1], pw[1, 2]),
                 (pw[2, 0], pw[2, 1], pw[2, 2]))
        if flag & 2:
            origin = t
        else:
            local = (t[0] + parent_length, t[1], t[2])
            origin = qv.add(qv.mat_vec(p_lin, local), (pw[0, 3], pw[1, 3], pw[2, 3]))
        world_lin = lin if flag & 1 else qv.mat_mul(p_lin, lin)
    for r in range(3):
        w[r, 0] = world_lin[r][0]
        w[r, 1] = world_lin[r][1]
        w[r, 2] = world_lin[r][2]
        w[r, 3] = origin[r]
        w[3, r] = 0.0
    w[3, 3] = 1.0


@njit(cache=True, inline="always")
def _local2d(angle, shx, shy, sx, sy):
    """The local 2x2 ``[[sx cos(r + shx), -sy sin(r + shy)], [sx sin(r + shx),
    sy cos(r + shy)]]`` as (a00, a01, a10, a11)."""
    return (sx * np.cos(angle + shx), -sy * np.sin(angle + shy), sx * np.sin(angle + shx),
            sy * np.cos(angle + shy))


@njit(cache=True, inline="always")
def _inherited2d(bits, p, a, angle, shx, shy, sx, sy, parent_turned):
    """The world 2x2 of a bone whose inherit bits (rotation 2, scale 4, reflection 8) are not
    all set, as (w00, w01, w10, w11): p and a are the parent's world and the bone's local
    2x2 as (m00, m01, m10, m11); angle, shear, scale the bone's local values; parent_turned
    whether the parent's rotation θ is ρ + π (see :func:`_parent_turned`). The formulas are
    :func:`bones.fk`'s."""
    if (bits & 6) == 0:
        return a
    rho = np.arctan2(p[2], p[0])
    det = p[0] * p[3] - p[1] * p[2]
    if bits & 4:
        m = p
        if (bits & 2) == 0:
            theta = rho + np.pi if (bits & 8) != 0 and parent_turned else rho
            c, s = np.cos(theta), np.sin(theta)
            # P · R(-theta)
            m = (p[0] * c - p[1] * s, p[0] * s + p[1] * c, p[2] * c - p[3] * s,
                 p[2] * s + p[3] * c)
        w = _mul(m, a)
        if (bits & 8) == 0 and det < 0:
            c2, s2 = np.cos(2 * rho), np.sin(2 * rho)
            w = _mul((c2, s2, s2, -c2), w)
        return w
    c, s = np.cos(rho), np.sin(rho)
    if det >= 0:
        return _mul((c, -s, s, c), a)
    w = _mul((c, -s, s, c), _local2d(-angle, shx, shy, sx, sy))
    if bits & 8:
        return (w[0], -w[1], w[2], -w[3])
    return w


@njit(cache=True, inline="always")
def _parent_turned(parent_sx, parent_decomposed, p00):
    """Whether a parent's world rotation, as DragonBones' runtime reads it, is ρ + π: its
    local scale_x is negative and its rotation is its own turn (a root, or a bone without
    INHERIT_SCALE: not `parent_decomposed`) or read back from a matrix whose x axis points
    to -x (p00 < 0)."""
    return parent_sx < 0 and (not parent_decomposed or p00 < 0)


@njit(cache=True, inline="always")
def _mul(p, a):
    """The 2x2 product p · a of (m00, m01, m10, m11) tuples."""
    return (p[0] * a[0] + p[1] * a[2], p[0] * a[1] + p[1] * a[3],
            p[2] * a[0] + p[3] * a[2], p[2] * a[1] + p[3] * a[3])


@kernel_pair(MIN_BONES_PER_THREAD, POSES_PER_CHUNK)
def _fk2d(angle, shear, translation, scale, length, parents, bits, out):
    """2D world matrices. angle (N, J) radians, shear (N, J, 2) radians or (0, J, 2) for
    none, translation/scale (N, J, 2), length (N, J), parents (J,), bits (J,) the effective
    inherit bits (:func:`bones.pose.fk.kernel_bits`), out (N, J, 3, 3).

    A 2D affine map is six numbers, so the composition is written out in scalars: a bone's
    local linear part a (rotation, shear and scale) and translation t, its parent's world
    matrix P; with every bit set (the common case) the world linear part is P·a and the
    origin P·(parent length + t); other bits take :func:`_inherited2d`'s linear part, and
    without bit 1 the origin is t.
    """
    n_poses, n_bones = angle.shape
    sheared = shear.shape[0] != 0
    for n in prange(n_poses):
        for j in range(n_bones):
            r = angle[n, j]
            sx = scale[n, j, 0]
            sy = scale[n, j, 1]
            if sheared:
                shx = shear[n, j, 0]
                shy = shear[n, j, 1]
                a00, a01, a10, a11 = _local2d(r, shx, shy, sx, sy)
            else:
                shx = 0.0
                shy = 0.0
                c = np.cos(r)
                s = np.sin(r)
                a00 = c * sx
                a01 = -s * sy
                a10 = s * sx
                a11 = c * sy
            tx = translation[n, j, 0]
            ty = translation[n, j, 1]
            w = out[n, j]
            p = parents[j]
            f = bits[j] if p >= 0 else 0
            if f & 1:
                pw = out[n, p]
                ox = length[n, p] + tx
                w[0, 2] = pw[0, 0] * ox + pw[0, 1] * ty + pw[0, 2]
                w[1, 2] = pw[1, 0] * ox + pw[1, 1] * ty + pw[1, 2]
            else:
                w[0, 2] = tx
                w[1, 2] = ty
            lin = f & 14
            if lin == 14:
                pw = out[n, p]
                w[0, 0] = pw[0, 0] * a00 + pw[0, 1] * a10
                w[0, 1] = pw[0, 0] * a01 + pw[0, 1] * a11
                w[1, 0] = pw[1, 0] * a00 + pw[1, 1] * a10
                w[1, 1] = pw[1, 0] * a01 + pw[1, 1] * a11
            elif lin == 0:
                w[0, 0] = a00
                w[0, 1] = a01
                w[1, 0] = a10
                w[1, 1] = a11
            else:
                pw = out[n, p]
                decomposed = parents[p] >= 0 and (bits[p] & 4) != 0
                turned = _parent_turned(scale[n, p, 0], decomposed, pw[0, 0])
                m = _inherited2d(lin, (pw[0, 0], pw[0, 1], pw[1, 0], pw[1, 1]),
                                 (a00, a01, a10, a11), r, shx, shy, sx, sy, turned)
                w[0, 0] = m[0]
                w[0, 1] = m[1]
                w[1, 0] = m[2]
                w[1, 1] = m[3]
            w[2, 0] = 0.0
            w[2, 1] = 0.0
            w[2, 2] = 1.0


@kernel_pair(MIN_BONES_PER_THREAD, POSES_PER_CHUNK)
def _fk3d(quat, translation, scale, length, parents, flags, out):
    """3D world matrices. quat (N, J, 4) unit (w, x, y, z), translation/scale (N, J, 3),
    length (N, J), parents/flags (J,), out (N, J, 4, 4)."""
    n_poses, n_bones = quat.shape[0], quat.shape[1]
    for n in prange(n_poses):
        for j in range(n_bones):
            q = (quat[n, j, 0], quat[n, j, 1], quat[n, j, 2], quat[n, j, 3])
            s = (scale[n, j, 0], scale[n, j, 1], scale[n, j, 2])
            lin = qv.scaled_columns(qv.to_matrix(q), s)
            t = (translation[n, j, 0], translation[n, j, 1], translation[n, j, 2])
            p = parents[j]
            plen = length[n, p] if p >= 0 else 0.0
            _attach3(out, n, j, p, lin, t, plen, flags[j])


FK2D = _fk2d
FK3D = _fk3d
fk2d = _fk2d.parallel
fk3d = _fk3d.parallel
fk2d_serial = _fk2d.serial
fk3d_serial = _fk3d.serial
