"""Numba kernels of contacts: a point's signed distance to a packed collider
(:mod:`bones.physics.colliders`), the deepest point of a bone capsule against it, batched over
characters (:func:`query`; :func:`bones.physics.contacts.query_numpy` is the NumPy reference),
the 2D chain lift (:func:`lift2d`) and the whole contact solve of a frame in one call
(:func:`solve`: measuring, chain solves in rounds, the measurement of the result).

Points and vectors are 3D tuples (z = 0 in 2D); a collider is one packed row.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.ik import _dls, _limits
from bones.ik._kernels import _scratch as ik_scratch
from bones.ik._state import fk_from
from bones.math import _scalar as qv
from bones.physics.colliders import BOX, CAPSULE, PLANE, SPHERE

#: A 2D chain solve stops after this many steps that bring its effector no nearer.
STALL_STEPS = 4
#: Characters of :func:`solve` that share one set of scratch arrays (a thread's unit of
#: work).
BLOCK = 32


@njit(cache=True, inline="always")
def _row3(c, i):
    return (c[i], c[i + 1], c[i + 2])


@njit(cache=True)
def _box_local(half, local):
    """(signed distance, unit outward normal) of a point `local` in a box's own frame to the
    box of half sizes `half` about the origin (half[2] == 0: a 2D box)."""
    flat = half[2] == 0.0
    e0 = abs(local[0]) - half[0]
    e1 = abs(local[1]) - half[1]
    e2 = -math.inf if flat else abs(local[2]) - half[2]
    s0 = -1.0 if local[0] < 0.0 else 1.0
    s1 = -1.0 if local[1] < 0.0 else 1.0
    s2 = -1.0 if local[2] < 0.0 else 1.0
    o0, o1, o2 = max(e0, 0.0), max(e1, 0.0), max(e2, 0.0)
    out = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
    if out > 0.0:
        return out, (s0 * o0 / out, s1 * o1 / out, s2 * o2 / out)
    if e0 >= e1 and e0 >= e2:
        return e0, (s0, 0.0, 0.0)
    if e1 >= e2:
        return e1, (0.0, s1, 0.0)
    return e2, (0.0, 0.0, s2)


@njit(cache=True, inline="always")
def _box(c, p):
    q = (c[8], c[9], c[10], c[11])
    d, n = _box_local(_row3(c, 4), qv.rotate(qv.conj(q), qv.sub(p, _row3(c, 1))))
    return d, qv.rotate(q, n)


@njit(cache=True, inline="always")
def signed_distance(c, p):
    """(distance, unit outward normal) from point p to the packed collider row c; negative
    inside."""
    kind = int(c[0])
    a = _row3(c, 1)
    if kind == PLANE:
        n = _row3(c, 4)
        return qv.dot(qv.sub(p, a), n), n
    if kind == BOX:
        return _box(c, p)
    closest = a
    if kind == CAPSULE:
        b = _row3(c, 4)
        ab = qv.sub(b, a)
        t = qv.dot(qv.sub(p, a), ab) / max(qv.dot(ab, ab), 1e-300)
        closest = qv.add(a, qv.scaled(ab, min(max(t, 0.0), 1.0)))
    v = qv.sub(p, closest)
    n = qv.norm(v)
    if n > 1e-300:
        return n - c[7], qv.scaled(v, 1.0 / n)
    return -c[7], (0.0, 1.0, 0.0)


@njit(cache=True, inline="always")
def _along(h, seg, s):
    return (h[0] + seg[0] * s, h[1] + seg[1] * s, h[2] + seg[2] * s)


@njit(cache=True)
def segment_segment(p1, d1, p2, d2):
    """Parameters (s, t) in [0, 1] of the closest points p1 + s d1 and p2 + t d2 of two
    segments (Ericson, Real-Time Collision Detection, 5.1.9); s = 0 where they are
    parallel."""
    r = qv.sub(p1, p2)
    a = qv.dot(d1, d1)
    e = qv.dot(d2, d2)
    f = qv.dot(d2, r)
    if a <= 1e-300 and e <= 1e-300:
        return 0.0, 0.0
    if a <= 1e-300:
        return 0.0, qv.clamp(f / e, 0.0, 1.0)
    c = qv.dot(d1, r)
    if e <= 1e-300:
        return qv.clamp(-c / a, 0.0, 1.0), 0.0
    b = qv.dot(d1, d2)
    denom = a * e - b * b
    s = qv.clamp((b * f - c * e) / denom, 0.0, 1.0) if denom > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        return qv.clamp(-c / a, 0.0, 1.0), 0.0
    if t > 1.0:
        return qv.clamp((b - c) / a, 0.0, 1.0), 1.0
    return s, t


@njit(cache=True)
def _box_try(half, h, seg, s, best_d, best_s):
    """The better of (best_d, best_s) and the box distance at parameter s (clamped)."""
    s = min(max(s, 0.0), 1.0)
    d, _ = _box_local(half, _along(h, seg, s))
    if d < best_d:
        return d, s
    return best_d, best_s


@njit(cache=True)
def _corner(k, u, v, xk, xu, xv):
    """The point whose coordinates on axes k, u, v (a permutation of 0, 1, 2) are xk, xu,
    xv."""
    x = xk if k == 0 else (xu if u == 0 else xv)
    y = xk if k == 1 else (xu if u == 1 else xv)
    z = xk if k == 2 else (xu if u == 2 else xv)
    return (x, y, z)


@njit(cache=True)
def segment_box(half, h, seg):
    """(signed distance, parameter s) of the deepest point h + s seg of a segment against
    the box of half sizes `half` about the origin, all in the box's frame (half[2] == 0: 2D).

    The distance is convex along the segment. Where the segment is inside, it is the maximum
    of the linear functions +-x_i - half_i, so its minimum lies at an end or where two of
    them cross; outside, the nearest features are an end of the segment or (3D) an edge of
    the box, (2D) a corner."""
    axes = 2 if half[2] == 0.0 else 3
    best_d, best_s = _box_try(half, h, seg, 0.0, math.inf, 0.0)
    best_d, best_s = _box_try(half, h, seg, 1.0, best_d, best_s)
    for i in range(axes):
        if seg[i] != 0.0:
            best_d, best_s = _box_try(half, h, seg, -h[i] / seg[i], best_d, best_s)
        for j in range(i + 1, axes):
            for si in (-1.0, 1.0):
                for sj in (-1.0, 1.0):
                    slope = si * seg[i] - sj * seg[j]
                    if slope != 0.0:
                        s = (half[i] - half[j] - si * h[i] + sj * h[j]) / slope
                        best_d, best_s = _box_try(half, h, seg, s, best_d, best_s)
    if axes == 2:
        ss = max(seg[0] * seg[0] + seg[1] * seg[1], 1e-300)
        for cx in (-half[0], half[0]):
            for cy in (-half[1], half[1]):
                s = ((cx - h[0]) * seg[0] + (cy - h[1]) * seg[1]) / ss
                best_d, best_s = _box_try(half, h, seg, s, best_d, best_s)
        return best_d, best_s
    for k in range(3):
        u, v = (k + 1) % 3, (k + 2) % 3
        edge = (2.0 * half[0] if k == 0 else 0.0, 2.0 * half[1] if k == 1 else 0.0,
                2.0 * half[2] if k == 2 else 0.0)
        for su in (-1.0, 1.0):
            for sv in (-1.0, 1.0):
                start = _corner(k, u, v, -half[k], su * half[u], sv * half[v])
                s, _ = segment_segment(h, seg, start, edge)
                best_d, best_s = _box_try(half, h, seg, s, best_d, best_s)
    return best_d, best_s


@njit(cache=True, inline="always")
def deepest(c, h, t, cutoff):
    """The point of the segment h -> t nearest (or deepest into) collider c: (signed distance
    of the segment's axis, parameter s in [0, 1], outward normal there), in closed form:
    planes (an end), spheres (the nearest point of the segment), capsules (the closest points
    of two segments), boxes (:func:`segment_box`). Capsules and boxes whose bounding spheres
    lie more than `cutoff` apart get that lower bound of the distance, s = 0.5 and the
    normal between the centres."""
    kind = int(c[0])
    seg = qv.sub(t, h)
    if kind == PLANE:
        dh, n = signed_distance(c, h)
        dt, _ = signed_distance(c, t)
        if dt < dh:
            return dt, 1.0, n
        return dh, 0.0, n
    if kind == SPHERE:
        s = qv.dot(qv.sub(_row3(c, 1), h), seg) / max(qv.dot(seg, seg), 1e-300)
        s = min(max(s, 0.0), 1.0)
        d, n = signed_distance(c, _along(h, seg, s))
        return d, s, n
    m = _along(h, seg, 0.5)
    a = _row3(c, 1)
    if kind == BOX:
        half = _row3(c, 4)
        centre, reach = a, qv.norm(half)
    else:
        b = _row3(c, 4)
        centre = _along(a, qv.sub(b, a), 0.5)
        reach = 0.5 * qv.norm(qv.sub(b, a)) + c[7]
    gap = qv.norm(qv.sub(m, centre))
    bound = gap - 0.5 * qv.norm(seg) - reach
    if bound > cutoff:   # far apart: a lower bound of the distance is enough
        n = qv.scaled(qv.sub(m, centre), 1.0 / gap) if gap > 1e-300 else (0.0, 1.0, 0.0)
        return bound, 0.5, n
    if kind == BOX:
        q = (c[8], c[9], c[10], c[11])
        back = qv.conj(q)
        _, s = segment_box(half, qv.rotate(back, qv.sub(h, a)), qv.rotate(back, seg))
        d, n = signed_distance(c, _along(h, seg, s))
        return d, s, n
    ab = qv.sub(b, a)
    s, u = segment_segment(h, seg, a, ab)
    v = qv.sub(_along(h, seg, s), _along(a, ab, u))
    gap = qv.norm(v)
    if gap > 1e-12 * (qv.norm(seg) + qv.norm(ab)):
        return gap - c[7], s, qv.scaled(v, 1.0 / gap)
    return -c[7], s, _across(seg, ab)


@njit(cache=True)
def _across(seg, ab):
    """A unit normal of a capsule's axis ab at a point where the segment seg crosses it: in
    2D (z = 0) the axis' perpendicular, in 3D the common perpendicular of the two (any
    perpendicular of ab where they are parallel)."""
    if qv.norm(ab) <= 1e-300:
        return (0.0, 1.0, 0.0)
    if ab[2] == 0.0 and seg[2] == 0.0:
        n = (-ab[1], ab[0], 0.0)
    else:
        n = qv.cross(seg, ab)
        if qv.norm(n) <= 1e-12 * qv.norm(seg) * qv.norm(ab):
            n = qv.perpendicular(ab)
    return qv.scaled(n, 1.0 / qv.norm(n))


@njit(cache=True, inline="always")
def _packed_row(colliders, c):
    """Collider c's packed row as a tuple (read once; a row view of the array would cost a
    reference count per use)."""
    r = colliders
    return (r[c, 0], r[c, 1], r[c, 2], r[c, 3], r[c, 4], r[c, 5], r[c, 6], r[c, 7], r[c, 8],
            r[c, 9], r[c, 10], r[c, 11])


@njit(cache=True)
def measure_row(i, heads, tails, radii, colliders, cutoff, dist, param, normal):
    """Row i (one character) of :func:`query`."""
    for b in range(heads.shape[1]):
        h = (heads[i, b, 0], heads[i, b, 1], heads[i, b, 2])
        t = (tails[i, b, 0], tails[i, b, 1], tails[i, b, 2])
        for c in range(colliders.shape[0]):
            d, s, nrm = deepest(_packed_row(colliders, c), h, t, cutoff + radii[b])
            dist[i, b, c] = d - radii[b]
            param[i, b, c] = s
            normal[i, b, c, 0] = nrm[0]
            normal[i, b, c, 1] = nrm[1]
            normal[i, b, c, 2] = nrm[2]


@kernel_pair(min_per_thread=4096)
def query(heads, tails, radii, colliders, cutoff, dist, param, normal):
    """For N characters' B bone capsules against C colliders: dist (N, B, C) the capsules'
    signed distance (negative: penetrating by that much), param (N, B, C) where along each
    bone (0 head, 1 tail) the deepest point lies, normal (N, B, C, 3) the collider's outward
    normal there. heads, tails (N, B, 3); radii (B,); colliders (C, 12) packed rows; cutoff:
    capsules and boxes whose bounds lie further apart than this (plus the bone's radius) get
    a lower bound of the distance (see :func:`deepest`); inf for exact distances."""
    for i in prange(heads.shape[0]):
        measure_row(i, heads, tails, radii, colliders, cutoff, dist, param, normal)


@njit(cache=True, inline="always")
def _walk2d(angle, offset, scale, frame, reach, out_heads, out_pre):
    """Walk a 2D chain from its parent's world matrix `frame` (3, 3): each bone's head
    (written to out_heads (K, 2)) and its parent's world linear part (out_pre (K, 4): a00,
    a01, a10, a11); returns the effector, `reach` along the last bone's x axis."""
    p00, p01, p10, p11 = frame[0, 0], frame[0, 1], frame[1, 0], frame[1, 1]
    px, py = frame[0, 2], frame[1, 2]
    for k in range(angle.shape[0]):
        hx = p00 * offset[k, 0] + p01 * offset[k, 1] + px
        hy = p10 * offset[k, 0] + p11 * offset[k, 1] + py
        out_heads[k, 0], out_heads[k, 1] = hx, hy
        out_pre[k, 0], out_pre[k, 1], out_pre[k, 2], out_pre[k, 3] = p00, p01, p10, p11
        c, s = math.cos(angle[k]), math.sin(angle[k])
        a00, a01 = c * scale[k, 0], -s * scale[k, 1]
        a10, a11 = s * scale[k, 0], c * scale[k, 1]
        p00, p01, p10, p11 = (p00 * a00 + p01 * a10, p00 * a01 + p01 * a11,
                              p10 * a00 + p11 * a10, p10 * a01 + p11 * a11)
        px, py = hx, hy
    return p00 * reach + px, p10 * reach + py


@njit(cache=True)
def lift_chain2d(theta, offset, scale, frame, reach, tx, ty, lo, hi, tol, damping, max_steps,
                 out, heads, pre, jac):
    """Turn one 2D chain of K bones (theta (K,) radians, root first, changed in place) so its
    effector reaches (tx, ty) within tol, by damped least squares on the 2-row Jacobian J:
    d_theta = J^T (J J^T + damping^2 I)^-1 e, e the effector's error, each angle then clamped
    to its limits [lo, hi] (K,) (:func:`bones.math._scalar.clamp_angle`); a joint at a limit
    that the step would push past is left out of J for that step.

    offset (K, 2): each bone's head in its parent's frame (the parent's length added), the
    root's in `frame` (3, 3), the world matrix of the root's parent; scale (K, 2); reach: the
    effector's distance along the last bone's x axis. out (K,): the angles of the nearest
    approach (the solve stops early where :data:`STALL_STEPS` steps bring it no nearer or
    every joint is held at a limit); heads (K, 2), pre (K, 4), jac (K, 2): scratch. Returns
    whether it stayed more than tol from the target."""
    n_bones = theta.shape[0]
    best = math.inf
    stalled = 0
    for _ in range(max_steps):
        ex, ey = _walk2d(theta, offset, scale, frame, reach, heads, pre)
        rx, ry = tx - ex, ty - ey
        err = math.sqrt(rx * rx + ry * ry)
        if err < best * (1.0 - 1e-6):
            stalled = 0
        else:
            stalled += 1
        if err < best:
            best = err
            out[:] = theta
        if best <= tol or stalled >= STALL_STEPS:
            break
        for k in range(n_bones):
            a00, a01, a10, a11 = pre[k, 0], pre[k, 1], pre[k, 2], pre[k, 3]
            det = a00 * a11 - a01 * a10
            if abs(det) <= 1e-300:
                jac[k, 0] = jac[k, 1] = 0.0
                continue
            # the effector's turn about this head: L perp(L^-1 (e - h)), L the parent's
            # linear part (the bone's rotation sits between it and the bone's scale)
            vx, vy = ex - heads[k, 0], ey - heads[k, 1]
            ux = (a11 * vx - a01 * vy) / det
            uy = (-a10 * vx + a00 * vy) / det
            jac[k, 0], jac[k, 1] = -a00 * uy + a01 * ux, -a10 * uy + a11 * ux
        for _pass in range(2):   # the step, then again without joints stuck at a limit
            m00 = m11 = damping * damping
            m01 = 0.0
            for k in range(n_bones):
                m00 += jac[k, 0] * jac[k, 0]
                m01 += jac[k, 0] * jac[k, 1]
                m11 += jac[k, 1] * jac[k, 1]
            det = m00 * m11 - m01 * m01
            wx = (m11 * rx - m01 * ry) / det
            wy = (-m01 * rx + m00 * ry) / det
            stuck = False
            for k in range(n_bones):
                step = jac[k, 0] * wx + jac[k, 1] * wy
                if hi[k] - lo[k] < 2.0 * math.pi and (
                        (theta[k] >= hi[k] and step > 0.0)
                        or (theta[k] <= lo[k] and step < 0.0)):
                    jac[k, 0] = jac[k, 1] = 0.0
                    stuck = True
            if not stuck:
                break
        moving = False
        for k in range(n_bones):
            step = jac[k, 0] * wx + jac[k, 1] * wy
            turned = qv.clamp_angle(theta[k] + step, lo[k], hi[k])
            moving = moving or turned != theta[k]
            theta[k] = turned
        if not moving:   # every joint held at a limit: the nearest approach is reached
            break
    return best > tol


@kernel_pair(min_per_thread=128)
def lift2d(angle, offset, scale, frame, reach, target, lo, hi, tol, damping, max_steps,
           out, short):
    """:func:`lift_chain2d` over N chains of K bones: angle (N, K), offset (N, K, 2), scale
    (N, K, 2), frame (N, 3, 3), reach (N,), target (N, 2), lo and hi (K,); out (N, K) and
    short (N,) receive each chain's angles and whether it fell short."""
    n_chains, n_bones = angle.shape
    for i in prange(n_chains):
        theta = angle[i].copy()
        heads = np.empty((n_bones, 2))
        pre = np.empty((n_bones, 4))
        jac = np.empty((n_bones, 2))
        short[i] = lift_chain2d(theta, offset[i], scale[i], frame[i], reach[i], target[i, 0],
                                target[i, 1], lo, hi, tol, damping, max_steps, out[i], heads,
                                pre, jac)


# ------------------------------------------------------------------ the fused frame solve
# The walk: the bones whose world transforms the solve follows itself, in id order (parents
# first), one row each of (bone id, the row of its parent in the walk or -1, its parent's
# bone id or -1); a bone whose parent is not walked hangs in its parent's world matrix from
# FK. World transforms are 3D throughout (z = 0 in 2D): a linear part (three rows) and an
# origin.


@njit(cache=True)
def _hung_from(i, w, walk, world, lin, pos):
    """(linear part, origin) of the world frame walked bone w hangs in: its walked parent's
    (lin (W, 9), pos (W, 3)), else its parent's world matrix world[i, parent] from FK, else
    the identity."""
    up = walk[w, 1]
    if up >= 0:
        return ((lin[up, 0], lin[up, 1], lin[up, 2]), (lin[up, 3], lin[up, 4], lin[up, 5]),
                (lin[up, 6], lin[up, 7], lin[up, 8])), (pos[up, 0], pos[up, 1], pos[up, 2])
    parent = walk[w, 2]
    if parent < 0:
        return ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), (0.0, 0.0, 0.0)
    m = world[i, parent]
    if m.shape[0] == 3:
        return ((m[0, 0], m[0, 1], 0.0), (m[1, 0], m[1, 1], 0.0), (0.0, 0.0, 1.0)), \
            (m[0, 2], m[1, 2], 0.0)
    return ((m[0, 0], m[0, 1], m[0, 2]), (m[1, 0], m[1, 1], m[1, 2]),
            (m[2, 0], m[2, 1], m[2, 2])), (m[0, 3], m[1, 3], m[2, 3])


@njit(cache=True)
def _offset(i, j, parent, translation, length):
    """Bone j's head in its parent's frame: its translation from the parent's tip."""
    x = translation[i, j, 0] + (length[i, parent] if parent >= 0 else 0.0)
    z = translation[i, j, 2] if translation.shape[2] == 3 else 0.0
    return (x, translation[i, j, 1], z)


@njit(cache=True)
def _walk(i, pose, walk, lin, pos):
    """The world transforms of the walked bones of character i from its current rotations
    (the FK rule with every bone following its parent)."""
    if pose[2].shape[2] == 2:
        _walk_planar(i, pose, walk, lin, pos)
        return
    rot, translation, scale, length, world = pose[1], pose[2], pose[3], pose[4], pose[5]
    for w in range(walk.shape[0]):
        j = walk[w, 0]
        frame, origin = _hung_from(i, w, walk, world, lin, pos)
        q = qv.normalized((rot[i, j, 0], rot[i, j, 1], rot[i, j, 2], rot[i, j, 3]))
        local = qv.scaled_columns(qv.to_matrix(q), (scale[i, j, 0], scale[i, j, 1],
                                                    scale[i, j, 2]))
        head = qv.add(origin, qv.mat_vec(frame, _offset(i, j, walk[w, 2], translation,
                                                          length)))
        m = qv.mat_mul(frame, local)
        for r in range(3):
            lin[w, 3 * r], lin[w, 3 * r + 1], lin[w, 3 * r + 2] = m[r][0], m[r][1], m[r][2]
            pos[w, r] = head[r]


@njit(cache=True)
def _walk_planar(i, pose, walk, lin, pos):
    """:func:`_walk` of a 2D pose, on 2 x 2 linear parts (rows 0, 1 and columns 0, 1 of
    lin; z stays 0)."""
    rot, translation, scale, length, world = pose[1], pose[2], pose[3], pose[4], pose[5]
    for w in range(walk.shape[0]):
        j, up, parent = walk[w, 0], walk[w, 1], walk[w, 2]
        if up >= 0:
            a00, a01, a10, a11 = lin[up, 0], lin[up, 1], lin[up, 3], lin[up, 4]
            px, py = pos[up, 0], pos[up, 1]
        elif parent >= 0:
            a00, a01, px = world[i, parent, 0, 0], world[i, parent, 0, 1], world[i, parent, 0, 2]
            a10, a11, py = world[i, parent, 1, 0], world[i, parent, 1, 1], world[i, parent, 1, 2]
        else:
            a00, a01, a10, a11, px, py = 1.0, 0.0, 0.0, 1.0, 0.0, 0.0
        ox = translation[i, j, 0] + (length[i, parent] if parent >= 0 else 0.0)
        oy = translation[i, j, 1]
        c, s = math.cos(rot[i, j, 0]), math.sin(rot[i, j, 0])
        sx, sy = scale[i, j, 0], scale[i, j, 1]
        lin[w, 0] = (a00 * c + a01 * s) * sx
        lin[w, 1] = (a01 * c - a00 * s) * sy
        lin[w, 3] = (a10 * c + a11 * s) * sx
        lin[w, 4] = (a11 * c - a10 * s) * sy
        lin[w, 2] = lin[w, 5] = lin[w, 6] = lin[w, 7] = 0.0
        lin[w, 8] = 1.0
        pos[w, 0] = a00 * ox + a01 * oy + px
        pos[w, 1] = a10 * ox + a11 * oy + py
        pos[w, 2] = 0.0


@njit(cache=True)
def _measure(i, pose, plan, colliders, cutoff, state, lin, pos):
    """Walk character i and measure its capsules into row i of state (dist, param, normal,
    heads, tails); returns its deepest penetration in units of each bone's tolerance."""
    walk, on_walk, radii, tols = plan[0], plan[1], plan[7], plan[8]
    length = pose[4]
    dist, heads, tails = state[0], state[3], state[4]
    _walk(i, pose, walk, lin, pos)
    for k in range(on_walk.shape[0]):
        w = on_walk[k]
        reach = length[i, walk[w, 0]]
        for r in range(3):
            heads[i, k, r] = pos[w, r]
            tails[i, k, r] = pos[w, r] + lin[w, 3 * r] * reach
    measure_row(i, heads, tails, radii, colliders, cutoff, dist, state[1], state[2])
    worst = math.inf
    for k in range(on_walk.shape[0]):
        for c in range(colliders.shape[0]):
            worst = min(worst, dist[i, k, c] / tols[k])
    return worst


@njit(cache=True)
def _lift2d_chain(i, k, path, pose, plan, ids, s, target, tol, keep_short, lin, pos, work):
    """Turn the 2D chain `path` (contact positions, root first) of character i so the point
    at s along contact bone k reaches `target`; see :meth:`Contacts._lift`."""
    walk, on_walk, limits, reach_scale, lift_steps = plan[0], plan[1], plan[6], plan[9], \
        plan[10]
    rot, translation, scale, length = pose[1], pose[2], pose[3], pose[4]
    n = path.shape[0]
    theta, out, offset, scl, lo, hi = work[0], work[1], work[2], work[3], work[4], work[5]
    heads, pre, jac, frame = work[6], work[7], work[8], work[9]
    w0 = on_walk[path[0]]
    m, origin = _hung_from(i, w0, walk, pose[5], lin, pos)
    frame[0, 0], frame[0, 1], frame[0, 2] = m[0][0], m[0][1], origin[0]
    frame[1, 0], frame[1, 1], frame[1, 2] = m[1][0], m[1][1], origin[1]
    frame[2, 0], frame[2, 1], frame[2, 2] = 0.0, 0.0, 1.0
    for x in range(n):
        j = ids[x]
        theta[x] = rot[i, j, 0]
        off = _offset(i, j, walk[on_walk[path[x]], 2], translation, length)
        offset[x, 0], offset[x, 1] = off[0], off[1]
        scl[x, 0], scl[x, 1] = scale[i, j, 0], scale[i, j, 1]
        lo[x], hi[x] = limits[path[x], 4], limits[path[x], 5]
    short = lift_chain2d(theta[:n], offset[:n], scl[:n], frame, s * length[i, ids[n - 1]],
                         target[0], target[1], lo[:n], hi[:n], tol, 1e-3 * reach_scale[k],
                         lift_steps, out[:n], heads[:n], pre[:n], jac[:n])
    if keep_short or not short:
        for x in range(n):
            rot[i, ids[x], 0] = out[x]
    return short


@njit(cache=True)
def _lift3d_chain(i, k, path, pose, plan, ids, s, target, tol, keep_short, lin, pos):
    """Turn the 3D chain `path` of character i so the point at s along contact bone k
    reaches `target`, by :func:`bones.ik._dls.dls` within the chain's limits
    (:func:`bones.ik._limits.project`), as :class:`bones.ik.Chain` solves it; the bones and
    the frame they hang in have uniform scales (the caller checks)."""
    walk, on_walk, limits, max_iterations = plan[0], plan[1], plan[6], plan[11]
    rot, translation, scale, length = pose[1], pose[2], pose[3], pose[4]
    n = path.shape[0]
    q, seg, P, W, _aims, best, keep, _lengths, cols, axes, joint, active, step, theta = \
        ik_scratch(n)
    packed = np.empty((n, limits.shape[1]))
    for x in range(n):
        packed[x] = limits[path[x]]
    lim = _limits.unpack(packed)
    w0 = on_walk[path[0]]
    m, origin = _hung_from(i, w0, walk, pose[5], lin, pos)
    c = qv.norm((m[0][0], m[1][0], m[2][0]))
    u = 1.0 / c
    base_q = qv.from_matrix(((m[0][0] * u, m[0][1] * u, m[0][2] * u),
                             (m[1][0] * u, m[1][1] * u, m[1][2] * u),
                             (m[2][0] * u, m[2][1] * u, m[2][2] * u)))
    head = qv.add(origin, qv.mat_vec(m, _offset(i, ids[0], walk[w0, 2], translation, length)))
    for r in range(3):
        P[0, r] = head[r]
    for x in range(n):
        j = ids[x]
        c *= scale[i, j, 0]
        turn = _limits.project(qv.normalized((rot[i, j, 0], rot[i, j, 1], rot[i, j, 2],
                                              rot[i, j, 3])), lim, x)
        for r in range(4):
            q[x, r] = turn[r]
        nxt = (0.0, 0.0, 0.0) if x == n - 1 else (translation[i, ids[x + 1], 0],
                                                  translation[i, ids[x + 1], 1],
                                                  translation[i, ids[x + 1], 2])
        reach = length[i, j] * (s if x == n - 1 else 1.0)
        seg[x, 0], seg[x, 1], seg[x, 2] = c * (reach + nxt[0]), c * nxt[1], c * nxt[2]
    fk_from(0, q, seg, base_q, P, W)
    err, _steps = _dls.dls(q, seg, base_q, P, W, (target[0], target[1], target[2]), lim,
                           tol, max_iterations, best, keep, cols, axes, joint, active, step, theta)
    short = err > tol
    if keep_short or not short:
        for x in range(n):
            j = ids[x]
            sign = 1.0 if q[x, 0] * rot[i, j, 0] + q[x, 1] * rot[i, j, 1] \
                + q[x, 2] * rot[i, j, 2] + q[x, 3] * rot[i, j, 3] >= 0.0 else -1.0
            for r in range(4):
                rot[i, j, r] = sign * q[x, r]
    return short


@njit(cache=True)
def _lift(i, k, path, start, col, depth, pose, plan, state, keep_short, lin, pos, work,
          stale):
    """Move contact bone k's deepest point against collider `col` (as measured) out along
    the collider's normal onto the surface by turning the chain path[start:] of character
    i; returns whether it fell short (its nearest approach taken where `keep_short`, else
    the rotations kept). stale: whether an earlier lift turned bones since lin and pos were
    walked."""
    walk, on_walk, tols = plan[0], plan[1], plan[8]
    param, normal, heads, tails = state[1], state[2], state[3], state[4]
    tol = tols[k]
    s = param[i, k, col]
    out = -depth + 2.0 * tol
    target, ids = work[13], work[12]
    for r in range(3):
        target[r] = heads[i, k, r] + s * (tails[i, k, r] - heads[i, k, r]) \
            + out * normal[i, k, col, r]
    chain = path[start:]
    for x in range(chain.shape[0]):
        ids[x] = walk[on_walk[chain[x]], 0]
    ids = ids[:chain.shape[0]]
    if stale:   # the frames as earlier lifts of this round left them
        _walk(i, pose, walk, lin, pos)
    if pose[2].shape[2] == 2:
        return _lift2d_chain(i, k, chain, pose, plan, ids, s, target, tol, keep_short, lin,
                             pos, work)
    return _lift3d_chain(i, k, chain, pose, plan, ids, s, target, tol, keep_short, lin, pos)


@njit(cache=True)
def _round(i, pose, plan, state, deepest_first, lin, pos, work, touching):
    """One round over the chains of character i (see :meth:`Contacts._solve_round`)."""
    members, starts, paths, path_len, tols = plan[2], plan[3], plan[4], plan[5], plan[8]
    dist = state[0]
    n_colliders = dist.shape[2]
    deepest, col = work[10], work[11]
    lifted = False
    for k in range(members.shape[0]):
        c_best = 0
        for c in range(1, n_colliders):
            if dist[i, k, c] < dist[i, k, c_best]:
                c_best = c
        col[k] = c_best
        deepest[k] = dist[i, k, c_best]
        touching[k] = deepest[k] <= 2.5 * tols[k]
    for g in range(starts.shape[0] - 1):
        first = -1
        for m in range(starts[g], starts[g + 1]):
            k = members[m]
            if deepest[k] < -tols[k]:
                if first < 0 or (deepest_first and deepest[k] < deepest[first]):
                    first = k
                if not deepest_first:
                    break
        if first < 0:
            continue
        k = first
        path = paths[k, :path_len[k]]
        start = 0
        if not deepest_first:   # below the lowest touching bone above k
            for x in range(path.shape[0] - 1):
                if touching[path[x]]:
                    start = x + 1
            if start == path.shape[0] - 1 and state[1][i, k, col[k]] <= 0.0:
                start = 0
        short = _lift(i, k, path, start, col[k], deepest[k], pose, plan, state, start == 0,
                      lin, pos, work, lifted)
        lifted = True
        if start != 0 and short:   # the shorter chain could not: all of it
            _lift(i, k, path, 0, col[k], deepest[k], pose, plan, state, True, lin, pos, work,
                  True)


@njit(cache=True)
def _rounds(i, pose, plan, colliders, cutoff, state, deepest_first, lin, pos, work,
            touching):
    """Measure character i, then solve and measure again in rounds until nothing
    penetrates by more than its tolerance or the rounds are spent; its deepest
    penetration in units of the tolerances."""
    worst = _measure(i, pose, plan, colliders, cutoff, state, lin, pos)
    for _ in range(plan[12]):
        if worst >= -1.0:
            break
        _round(i, pose, plan, state, deepest_first, lin, pos, work, touching)
        worst = _measure(i, pose, plan, colliders, cutoff, state, lin, pos)
    return worst


@njit(cache=True)
def _keep(i, state, kept, forward):
    """Copy row i of the state (dist, param, normal, heads, tails) to row 0 of `kept`
    (forward) or back."""
    if forward:
        kept[0][0], kept[1][0], kept[2][0] = state[0][i], state[1][i], state[2][i]
        kept[3][0], kept[4][0] = state[3][i], state[4][i]
    else:
        state[0][i], state[1][i], state[2][i] = kept[0][0], kept[1][0], kept[2][0]
        state[3][i], state[4][i] = kept[3][0], kept[4][0]


@kernel_pair(min_per_thread=16)
def solve(pose, plan, colliders, cutoff, state):
    """The contact solve of N characters in one call (:meth:`bones.physics.Contacts.apply`).

    pose: (rotation (N, J, R) the input, 2D angles as R = 1, quaternions R = 4; rotation
    (N, J, R) the output, a copy of the input that the solve turns in place; translation and
    scale (N, J, D); length (N, J); world (N, J, D+1, D+1) FK's world matrices of the input).
    plan: (walk (W, 3) (see above); on_walk (B,) each contact bone's walk row; members (B,)
    the contact bones grouped by chain root, starts (G + 1,) where each group begins; paths
    (B, L) per contact bone the contact bones from its chain's root down to it, path_len
    (B,); limits (B, 11) packed as :func:`bones.ik._bundles.pack_limits`; radii, tols (B,)
    the capsules' radii and how far each may stay inside; reach_scale (B,) its chain's
    length; lift_steps, max_iterations: steps of a 2D and a 3D chain solve; rounds).
    colliders (C, 12); cutoff: see :func:`query`. state: (dist (N, B, C), param (N, B, C),
    normal (N, B, C, 3), heads, tails (N, B, 3)) receive the measurement of the result.

    Per character: rounds of the deepest touch of each chain lifted by the whole chain;
    where it stays inside, rounds from the input again of the highest penetrating bone
    lifted by the bones below the lowest one touching, the better kept."""
    n = pose[0].shape[0]
    n_bones, n_colliders = plan[1].shape[0], colliders.shape[0]
    blocks = (n + BLOCK - 1) // BLOCK
    for block in prange(blocks):
        lin = np.empty((plan[0].shape[0], 9))
        pos = np.empty((plan[0].shape[0], 3))
        k_max = plan[4].shape[1]
        work = (np.empty(k_max), np.empty(k_max), np.empty((k_max, 2)), np.empty((k_max, 2)),
                np.empty(k_max), np.empty(k_max), np.empty((k_max, 2)), np.empty((k_max, 4)),
                np.empty((k_max, 2)), np.empty((3, 3)), np.empty(n_bones),
                np.empty(n_bones, dtype=np.int64), np.empty(k_max, dtype=np.int64),
                np.empty(3))
        touching = np.empty(n_bones, dtype=np.bool_)
        kept = (np.empty((1, n_bones, n_colliders)), np.empty((1, n_bones, n_colliders)),
                np.empty((1, n_bones, n_colliders, 3)), np.empty((1, n_bones, 3)),
                np.empty((1, n_bones, 3)))
        turned = np.empty((n_bones, pose[0].shape[2]))
        walk, on_walk = plan[0], plan[1]
        for i in range(BLOCK * block, min(BLOCK * block + BLOCK, n)):
            worst = _rounds(i, pose, plan, colliders, cutoff, state, True, lin, pos, work,
                            touching)
            if worst >= -1.0:
                continue
            _keep(i, state, kept, True)
            for k in range(n_bones):
                j = walk[on_walk[k], 0]
                turned[k] = pose[1][i, j]
                pose[1][i, j] = pose[0][i, j]
            other = _rounds(i, pose, plan, colliders, cutoff, state, False, lin, pos, work,
                            touching)
            if not other > worst:
                _keep(i, state, kept, False)
                for k in range(n_bones):
                    pose[1][i, walk[on_walk[k], 0]] = turned[k]
