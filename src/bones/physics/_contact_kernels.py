"""Numba kernels of collider distances: a point's signed distance to a packed collider
(:mod:`bones.physics.colliders`) and the deepest point of a bone capsule against it, batched
over characters. :func:`bones.physics.contacts.query_numpy` is the NumPy reference.

Points and vectors are 3D tuples (z = 0 in 2D); a collider is one packed row.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.math import _scalar as qv
from bones.physics.colliders import BOX, CAPSULE, PLANE, SPHERE

#: A 2D chain solve stops after this many steps that bring its effector no nearer.
STALL_STEPS = 4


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


@kernel_pair(min_per_thread=4096)
def query(heads, tails, radii, colliders, cutoff, dist, param, normal):
    """For N characters' B bone capsules against C colliders: dist (N, B, C) the capsules'
    signed distance (negative: penetrating by that much), param (N, B, C) where along each
    bone (0 head, 1 tail) the deepest point lies, normal (N, B, C, 3) the collider's outward
    normal there. heads, tails (N, B, 3); radii (B,); colliders (C, 12) packed rows; cutoff:
    capsules and boxes whose bounds lie further apart than this (plus the bone's radius) get
    a lower bound of the distance (see :func:`deepest`); inf for exact distances."""
    n_chars, n_bones = heads.shape[0], heads.shape[1]
    n_colliders = colliders.shape[0]
    for i in prange(n_chars):
        for b in range(n_bones):
            h = (heads[i, b, 0], heads[i, b, 1], heads[i, b, 2])
            t = (tails[i, b, 0], tails[i, b, 1], tails[i, b, 2])
            for c in range(n_colliders):
                d, s, nrm = deepest(colliders[c], h, t, cutoff + radii[b])
                dist[i, b, c] = d - radii[b]
                param[i, b, c] = s
                normal[i, b, c, 0] = nrm[0]
                normal[i, b, c, 1] = nrm[1]
                normal[i, b, c, 2] = nrm[2]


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


@kernel_pair(min_per_thread=128)
def lift2d(angle, offset, scale, frame, reach, target, lo, hi, tol, damping, max_steps,
           out, short):
    """Turn N 2D chains of K bones (angles (N, K) radians, root first) so each effector
    reaches its target (N, 2) within tol, by damped least squares on the 2-row Jacobian J:
    d_theta = J^T (J J^T + damping^2 I)^-1 e, e the effector's error, each angle then clamped
    to its limits [lo, hi] (K,) (:func:`bones.math._scalar.clamp_angle`); a joint at a limit
    that the step would push past is left out of J for that step.

    offset (N, K, 2): each bone's head in its parent's frame (the parent's length added),
    the root's in `frame` (N, 3, 3), the world matrix of the root's parent; scale (N, K, 2);
    reach (N,): the effector's distance along the last bone's x axis. out (N, K): the angles
    of the nearest approach (the solve stops early where :data:`STALL_STEPS` steps bring it
    no nearer or every joint is held at a limit); short (N,): whether it stayed more than tol
    from the target."""
    n_chains, n_bones = angle.shape
    for i in prange(n_chains):
        theta = angle[i].copy()
        heads = np.empty((n_bones, 2))
        pre = np.empty((n_bones, 4))
        jac = np.empty((n_bones, 2))
        best = math.inf
        stalled = 0
        for _ in range(max_steps):
            ex, ey = _walk2d(theta, offset[i], scale[i], frame[i], reach[i], heads, pre)
            rx, ry = target[i, 0] - ex, target[i, 1] - ey
            err = math.sqrt(rx * rx + ry * ry)
            if err < best * (1.0 - 1e-6):
                stalled = 0
            else:
                stalled += 1
            if err < best:
                best = err
                out[i, :] = theta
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
        short[i] = best > tol
