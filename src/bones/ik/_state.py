"""The state of one chain inside the IK kernels (Numba), read from a pose and written back.

A chain of n bones is held as plain arrays, 3D throughout (a 2D chain lies in z = 0 and turns
about +z):

- ``q`` (n, 4): local rotations (w, x, y, z) of the chain's bones, solved in place;
- ``seg`` (n, 3): each bone's segment in its own (rotated, unscaled) frame: from its head to
  the next bone's head, and for the last bone to its tip (the effector), scale included;
- ``P`` (n + 1, 3): the bones' world heads and, last, the effector; ``W`` (n, 4) their world
  rotations; ``base_q`` (a tuple): the world rotation of the frame the first bone's local
  rotation is expressed in.

World rotations are W[k] = W[k-1] · q[k] (W[-1] = base_q) and heads P[k+1] = P[k] + W[k] seg[k]:
inside a chain every bone follows its parent (IK refuses absolute flags below the chain's root),
so this is the plain case of the FK rule. Where the chain's root hangs from other bones, its
frame comes from :func:`bones.fk` (see :mod:`bones.ik.chain`), so the flag rules live in one
place.
"""

from __future__ import annotations

import math

from numba import njit

from bones.ik import _limits
from bones.ik._bundles import (
    BAD_SCALE,
    NEGATIVE_LENGTH,
    NOT_FINITE,
    STALL_FROM,
    STALL_RELATIVE,
    STALL_WINDOW,
    ZERO_ROTATION,
)
from bones.math import _scalar as qv


@njit(cache=True)
def q_at(a, k):
    return (a[k, 0], a[k, 1], a[k, 2], a[k, 3])


@njit(cache=True)
def v_at(a, k):
    return (a[k, 0], a[k, 1], a[k, 2])


@njit(cache=True)
def set_q(a, k, q):
    a[k, 0] = q[0]
    a[k, 1] = q[1]
    a[k, 2] = q[2]
    a[k, 3] = q[3]


@njit(cache=True)
def set_v(a, k, v):
    a[k, 0] = v[0]
    a[k, 1] = v[1]
    a[k, 2] = v[2]


@njit(cache=True)
def row(a, i):
    """Row i of a per-chain array whose first axis is 1 (shared by every chain) or N."""
    return i if a.shape[0] > 1 else 0


@njit(cache=True)
def point(a, i):
    """Row i of a (M, D) point array as a 3D tuple (z = 0 for D = 2)."""
    r = row(a, i)
    if a.shape[1] == 2:
        return (a[r, 0], a[r, 1], 0.0)
    return (a[r, 0], a[r, 1], a[r, 2])


@njit(cache=True)
def finite3(v):
    return math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])


@njit(cache=True)
def _translation(translation, r, j):
    """Bone j's local translation in pose row r as a 3D tuple (z = 0 in 2D)."""
    if translation.shape[2] == 2:
        return (translation[r, j, 0], translation[r, j, 1], 0.0)
    return (translation[r, j, 0], translation[r, j, 1], translation[r, j, 2])


@njit(cache=True)
def fk_from(k0, q, seg, base_q, P, W):
    """World rotations W[k] and heads P[k+1] for k >= k0 (P[0] is the fixed chain head)."""
    n = q.shape[0]
    for k in range(k0, n):
        parent = base_q if k == 0 else q_at(W, k - 1)
        w = qv.mul(parent, q_at(q, k))
        set_q(W, k, w)
        set_v(P, k + 1, qv.add(v_at(P, k), qv.rotate(w, v_at(seg, k))))


@njit(cache=True)
def turn(k, turn_world, q, base_q, W, lim):
    """Turn bone k by the world rotation `turn_world` about its head, within its limit; writes
    q[k] (W and P are left for :func:`fk_from`)."""
    parent = base_q if k == 0 else q_at(W, k - 1)
    local = qv.normalized(qv.mul(qv.conj(parent), qv.mul(turn_world, q_at(W, k))))
    set_q(q, k, _limits.project(local, lim, k))


@njit(cache=True)
def error(P, target):
    n = P.shape[0] - 1
    return qv.norm(qv.sub(v_at(P, n), target))


@njit(cache=True)
def stalled(it, best_err, ref):
    """(stop, new reference) after iteration `it` of a solver whose best error is `best_err`
    and was `ref` at the start of the current window (see :data:`STALL_WINDOW`); never
    before STALL_FROM iterations."""
    if it % STALL_WINDOW != 0:
        return False, ref
    return it >= STALL_FROM and best_err > ref * (1.0 - STALL_RELATIVE), best_err


@njit(cache=True)
def _fail(status, i, code, bone, field):
    status[i, 0] = code
    status[i, 1] = bone
    status[i, 2] = field
    return False


@njit(cache=True)
def _local_rotation(rotation, r, j):
    """Bone j's local rotation as a (w, x, y, z) tuple, unnormalised (a 2D angle as a turn
    about +z)."""
    if rotation.shape[2] == 1:
        half = 0.5 * rotation[r, j, 0]
        return (math.cos(half), 0.0, 0.0, math.sin(half))
    return (rotation[r, j, 0], rotation[r, j, 1], rotation[r, j, 2], rotation[r, j, 3])


@njit(cache=True)
def _uniform_scale(scale, r, j):
    """The bone's uniform positive scale, or -1 where it is uneven or not positive."""
    s = scale[r, j, 0]
    for d in range(1, scale.shape[2]):
        if abs(scale[r, j, d] - s) > 1e-9 * abs(s):
            return -1.0
    return s if s > 0.0 else -1.0


@njit(cache=True)
def _check_bone(pose, r, j, status, i):
    """Whether bone j of pose row r can be solved; else the status says what is wrong."""
    dim = pose.translation.shape[2]
    for d in range(dim):
        if not math.isfinite(pose.translation[r, j, d]):
            return _fail(status, i, NOT_FINITE, j, 0)
        if not math.isfinite(pose.scale[r, j, d]):
            return _fail(status, i, NOT_FINITE, j, 2)
    norm2 = 0.0
    for d in range(pose.rotation.shape[2]):
        v = pose.rotation[r, j, d]
        if not math.isfinite(v):
            return _fail(status, i, NOT_FINITE, j, 1)
        norm2 += v * v
    if pose.rotation.shape[2] == 4 and norm2 < 1e-24:
        return _fail(status, i, ZERO_ROTATION, j, 1)
    length = pose.length[r, j]
    if not math.isfinite(length):
        return _fail(status, i, NOT_FINITE, j, 3)
    if length < 0.0:
        return _fail(status, i, NEGATIVE_LENGTH, j, 3)
    if _uniform_scale(pose.scale, r, j) < 0.0:
        return _fail(status, i, BAD_SCALE, j, 2)
    return True


@njit(cache=True)
def read_chain(i, pose, ids, q, seg, P, status):
    """Chain i's state from the pose: fills q, seg and P[0]; returns (base_q, ok). Where a bone
    cannot be solved (not finite, a zero quaternion, a negative length, an uneven scale) ok is
    False and status[i] says which bone and field."""
    n = ids.shape[0]
    r = row(pose.rotation, i)
    for k in range(n):
        if not _check_bone(pose, r, ids[k], status, i):
            return (1.0, 0.0, 0.0, 0.0), False
    if pose.frame.shape[0] == 0:
        head = _translation(pose.translation, r, ids[0])
        base_q = (1.0, 0.0, 0.0, 0.0)
        c = 1.0
    else:
        f = row(pose.frame, i)
        fr = pose.frame
        head = (fr[f, 0], fr[f, 1], fr[f, 2])
        base_q = (fr[f, 3], fr[f, 4], fr[f, 5], fr[f, 6])
        c = fr[f, 7]
    set_v(P, 0, head)
    for k in range(n):
        j = ids[k]
        c *= _uniform_scale(pose.scale, r, j)
        set_q(q, k, qv.normalized(_local_rotation(pose.rotation, r, j)))
        nxt = (0.0, 0.0, 0.0) if k == n - 1 else _translation(pose.translation, r, ids[k + 1])
        set_v(seg, k, qv.scaled((pose.length[r, j] + nxt[0], nxt[1], nxt[2]), c))
    return base_q, True


@njit(cache=True)
def write_chain(i, pose, ids, q, lim, out):
    """Row i of out.rotation: the pose's rotations with the chain's solved ones, 2D angles as
    the turn nearest the input angle moved into the bone's limits by
    :func:`bones.math._scalar.clamp_angle`, 3D quaternions with the input's sign."""
    r = row(pose.rotation, i)
    out.rotation[i] = pose.rotation[r]
    planar = out.rotation.shape[2] == 1
    for k in range(ids.shape[0]):
        j = ids[k]
        if planar:
            solved = 2.0 * math.atan2(q[k, 3], q[k, 0])
            before = pose.rotation[r, j, 0]
            angle = before + qv.wrap(solved - before)
            out.rotation[i, j, 0] = qv.clamp_angle(angle, lim.lo[k], lim.hi[k])
        else:
            s = 0.0
            for d in range(4):
                s += q[k, d] * pose.rotation[r, j, d]
            sign = -1.0 if s < 0.0 else 1.0
            for d in range(4):
                out.rotation[i, j, d] = sign * q[k, d]
