"""Numba kernels of collider distances: a point's signed distance to a packed collider
(:mod:`bones.physics.colliders`) and the deepest point of a bone capsule against it, batched
over characters. :func:`bones.physics.contacts.query_numpy` is the NumPy reference.

Points and vectors are 3D tuples (z = 0 in 2D); a collider is one packed row.
"""

from __future__ import annotations

import math

from numba import njit, prange

from bones._threads import kernel_pair
from bones.math import _scalar as qv

PLANE, SPHERE, CAPSULE, BOX = 0, 1, 2, 3
#: Golden-section steps of the search for a capsule's deepest point along a bone: the
#: bracket shrinks to 0.618**GOLDEN_STEPS (1e-13) of the bone.
GOLDEN_STEPS = 64
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0


@njit(cache=True)
def _row3(c, i):
    return (c[i], c[i + 1], c[i + 2])


@njit(cache=True)
def _box(c, p):
    a = _row3(c, 1)
    half = _row3(c, 4)
    q = (c[8], c[9], c[10], c[11])
    local = qv.rotate(qv.conj(q), qv.sub(p, a))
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
        n = (s0 * o0 / out, s1 * o1 / out, s2 * o2 / out)
        return out, qv.rotate(q, n)
    if e0 >= e1 and e0 >= e2:
        return e0, qv.rotate(q, (s0, 0.0, 0.0))
    if e1 >= e2:
        return e1, qv.rotate(q, (0.0, s1, 0.0))
    return e2, qv.rotate(q, (0.0, 0.0, s2))


@njit(cache=True)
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


@njit(cache=True)
def _lerp3(a, b, f):
    return (a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f)


@njit(cache=True)
def _along(h, seg, s):
    return (h[0] + seg[0] * s, h[1] + seg[1] * s, h[2] + seg[2] * s)


@njit(cache=True)
def deepest(c, h, t, cutoff):
    """The point of the segment h -> t nearest (or deepest into) collider c: (signed distance
    of the segment's axis, parameter s in [0, 1], outward normal there). Exact for planes
    (an end) and spheres (the nearest point); a golden-section search of the convex distance
    along the segment for capsules and boxes, unless their bounding spheres lie more than
    `cutoff` apart: then that lower bound of the distance, s = 0.5 and the normal between
    the centres."""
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
        centre = _lerp3(a, b, 0.5)
        reach = 0.5 * qv.norm(qv.sub(b, a)) + c[7]
    gap = qv.norm(qv.sub(m, centre))
    bound = gap - 0.5 * qv.norm(seg) - reach
    if bound > cutoff:   # far apart: a lower bound of the distance is enough
        n = qv.scaled(qv.sub(m, centre), 1.0 / gap) if gap > 1e-300 else (0.0, 1.0, 0.0)
        return bound, 0.5, n
    lo, hi = 0.0, 1.0
    x1 = hi - _INV_PHI * (hi - lo)
    x2 = lo + _INV_PHI * (hi - lo)
    f1, _ = signed_distance(c, _along(h, seg, x1))
    f2, _ = signed_distance(c, _along(h, seg, x2))
    for _ in range(GOLDEN_STEPS):
        if f1 <= f2:
            hi = x2
            x2, f2 = x1, f1
            x1 = hi - _INV_PHI * (hi - lo)
            f1, _ = signed_distance(c, _along(h, seg, x1))
        else:
            lo = x1
            x1, f1 = x2, f2
            x2 = lo + _INV_PHI * (hi - lo)
            f2, _ = signed_distance(c, _along(h, seg, x2))
    s = 0.5 * (lo + hi)
    d, n = signed_distance(c, _along(h, seg, s))
    for end in (0.0, 1.0):   # the minimum may sit at an end the bracket only approaches
        de, ne = signed_distance(c, _along(h, seg, end))
        if de < d:
            d, s, n = de, end, ne
    return d, s, n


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
