"""Numba kernels of spring chains (:mod:`bones.physics.springs`): the animated inputs read
from world matrices, and fixed steps of the tip particles, batched over characters.
:func:`bones.physics.springs.advance_numpy` and :func:`~bones.physics.springs.inputs_numpy`
are the NumPy references.

Each simulated bone k has one particle: the world point its segment ends at (the next bone's
head, or its own tip). Per step, in parent-first order, the bone's head follows its simulated
parent, the particle moves (Verlet) under the bone's forces, is put back at the segment's
length from the head and pushed out of colliders, and the bone's world turn ``D[k]`` (the
shortest turn from its animated direction, after the parent's turn, to the particle) is kept
for the output. Arrays: 3D throughout (z = 0 in 2D); quaternions (w, x, y, z).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.math import _scalar as qv
from bones.physics._contact_kernels import signed_distance

#: Columns of the per-bone parameter rows (see :func:`bones.physics.springs.Springs`).
STIFFNESS, DAMPING, MASS, INERTIA, LIMIT, HIT_RADIUS, DRAG, VRM = range(8)
GRAVITY, WIND, MIX = 8, 11, 14
PARAM_COLUMNS = 15
#: Rounds of sliding a particle out of colliders along its bone's length (a curved collider
#: or a second one can leave it inside after one); fewer where one moves nothing.
COLLIDE_ROUNDS = 4


@njit(cache=True)
def _v(a, i, k):
    return (a[i, k, 0], a[i, k, 1], a[i, k, 2])


@njit(cache=True)
def _q(a, i, k):
    return (a[i, k, 0], a[i, k, 1], a[i, k, 2], a[i, k, 3])


@njit(cache=True)
def _put(a, i, k, v):
    for d in range(len(v)):
        a[i, k, d] = v[d]


@njit(cache=True)
def _blend(a, b, c, wa, wb, wc):
    return (a[0] * wa + b[0] * wb + c[0] * wc, a[1] * wa + b[1] * wb + c[1] * wc,
            a[2] * wa + b[2] * wb + c[2] * wc)


@njit(cache=True)
def _segment(a, b, c, wa, wb, wc):
    """The segment vector between three frames' a, b, c by the interpolation weights: the
    blended vector, at the blended length."""
    v = _blend(a, b, c, wa, wb, wc)
    n = qv.norm(v)
    length = qv.norm(a) * wa + qv.norm(b) * wb + qv.norm(c) * wc
    if n < 1e-300:
        return v
    return qv.scaled(v, length / n)


@njit(cache=True)
def _column_scale(world, i, j, c):
    n = math.sqrt(world[i, j, 0, c] ** 2 + world[i, j, 1, c] ** 2 + world[i, j, 2, c] ** 2)
    return 1.0 / n if n > 1e-300 else 0.0


@njit(cache=True)
def _rotation_of(world, i, j):
    """The unit quaternion of bone j's world rotation (columns normalised), 2D or 3D."""
    dim = world.shape[2] - 1
    if dim == 2:
        a = math.atan2(world[i, j, 1, 0], world[i, j, 0, 0])
        return (math.cos(0.5 * a), 0.0, 0.0, math.sin(0.5 * a))
    c0 = _column_scale(world, i, j, 0)
    c1 = _column_scale(world, i, j, 1)
    c2 = _column_scale(world, i, j, 2)
    r = ((world[i, j, 0, 0] * c0, world[i, j, 0, 1] * c1, world[i, j, 0, 2] * c2),
         (world[i, j, 1, 0] * c0, world[i, j, 1, 1] * c1, world[i, j, 1, 2] * c2),
         (world[i, j, 2, 0] * c0, world[i, j, 2, 1] * c1, world[i, j, 2, 2] * c2))
    return qv.from_matrix(r)


@njit(cache=True)
def _point(world, i, j):
    dim = world.shape[2] - 1
    if dim == 2:
        return (world[i, j, 0, 2], world[i, j, 1, 2], 0.0)
    return (world[i, j, 0, 3], world[i, j, 1, 3], world[i, j, 2, 3])


@njit(cache=True)
def _axis(world, i, j):
    dim = world.shape[2] - 1
    if dim == 2:
        return (world[i, j, 0, 0], world[i, j, 1, 0], 0.0)
    return (world[i, j, 0, 0], world[i, j, 1, 0], world[i, j, 2, 0])


@kernel_pair(min_per_thread=4096)
def inputs(world, length, ids, ends, frames, heads, segments, frame_rotation):
    """The animated inputs of K simulated bones of N characters from world matrices
    (N, J, D+1, D+1) and lengths (N, J): heads (N, K, 3), segments (N, K, 3) (to the head
    of bone ends[k], or to the bone's own tip where ends[k] < 0) and frame_rotation (N, K, 4)
    the world rotation of the frame bone k's local rotation is in (its parent's; the identity
    where frames[k] < 0)."""
    for i in prange(world.shape[0]):
        for k in range(ids.shape[0]):
            j = ids[k]
            h = _point(world, i, j)
            if ends[k] >= 0:
                e = _point(world, i, ends[k])
            else:
                e = qv.add(h, qv.scaled(_axis(world, i, j), length[i, j]))
            _put(heads, i, k, h)
            _put(segments, i, k, qv.sub(e, h))
            if frames[k] >= 0:
                _put(frame_rotation, i, k, _rotation_of(world, i, frames[k]))
            else:
                _put(frame_rotation, i, k, (1.0, 0.0, 0.0, 0.0))


@njit(cache=True)
def _clamped(v, most):
    n = qv.norm(v)
    if n > most:
        return qv.scaled(v, most / n)
    return v


@njit(cache=True)
def _slide(x, head, length, n, gap):
    """x moved to the nearest point at `length` from `head` (where it already is) that lies
    `gap` further along the unit normal n: on the circle where that sphere meets the plane
    through x + gap n across n; straight out along n where the plane is beyond reach."""
    q = qv.add(x, qv.scaled(n, gap))
    offset = qv.dot(qv.sub(q, head), n)
    rest = length * length - offset * offset
    if rest <= 0.0:
        return q
    centre = qv.add(head, qv.scaled(n, offset))
    v = qv.sub(x, centre)
    v = qv.sub(v, qv.scaled(n, qv.dot(v, n)))
    size = qv.norm(v)
    if size < 1e-300:
        return q
    return qv.add(centre, qv.scaled(v, math.sqrt(rest) / size))


@njit(cache=True)
def _collide(x, i, f, coll0, coll1, moving, mask, chain, radius, head, length, vrm, row):
    """x slid out of every collider of the chain's mask (at fraction f of the frame) to a
    distance of at least `radius`, keeping `length` from `head`; and whether any moved it.
    vrm: as VRMC_springBone does it instead: pushed straight out, then put back at `length`
    along the line from the head. moving (C,): the colliders that move during the frame (the
    others are read as they are)."""
    pushed = False
    for c in range(coll0.shape[1]):
        if not mask[chain, c]:
            continue
        if moving[c]:
            for d in range(12):
                row[d] = coll0[i, c, d] + (coll1[i, c, d] - coll0[i, c, d]) * f
            q = qv.normalized((row[8], row[9], row[10], row[11]))
            row[8], row[9], row[10], row[11] = q[0], q[1], q[2], q[3]
            dist, n = signed_distance(row, x)
        else:
            dist, n = signed_distance(coll1[i, c], x)
        if dist < radius:
            if vrm:
                x = _on_sphere(qv.add(x, qv.scaled(n, radius - dist)), head, n, length)
            else:
                x = _slide(x, head, length, n, radius - dist)
            pushed = True
    return x, pushed


@njit(cache=True)
def _advance_one(i, hm, sm, h0, s0, h1, s1, coll0, coll1, moving, mask, chain_of, parents,
                 anchors, params, weights, h, x, xp, last, d_prev, d_cur, scratch, row):
    n_bones = parents.shape[0]
    head = scratch[0]
    anim = scratch[1]
    moved = scratch[2]
    bad = -1
    for st in range(weights.shape[0]):
        f, wm, w0, w1 = weights[st, 0], weights[st, 1], weights[st, 2], weights[st, 3]
        for k in range(n_bones):
            p = params[k]
            a = _blend(_v(hm, i, k), _v(h0, i, k), _v(h1, i, k), wm, w0, w1)
            w = _segment(_v(sm, i, k), _v(s0, i, k), _v(s1, i, k), wm, w0, w1)
            parent = parents[k]
            if parent < 0:
                hd = a
                turn = (1.0, 0.0, 0.0, 0.0)
            else:
                turn = _q(d_cur, i, parent)
                hd = qv.add((head[parent, 0], head[parent, 1], head[parent, 2]),
                            qv.rotate(turn, qv.sub(a, (anim[parent, 0], anim[parent, 1],
                                                       anim[parent, 2]))))
            head[k, 0], head[k, 1], head[k, 2] = hd
            anim[k, 0], anim[k, 1], anim[k, 2] = a
            anchor = anchors[k]
            if anchor == k:
                delta = qv.sub(a, _v(last, i, k))
                _put(last, i, k, a)
                fed = _clamped(delta, p[LIMIT] * h)
                carry = qv.sub(delta, qv.scaled(fed, p[INERTIA]))
                moved[k, 0], moved[k, 1], moved[k, 2] = carry
            carry = (moved[anchor, 0], moved[anchor, 1], moved[anchor, 2])
            xk = qv.add(_v(x, i, k), carry)
            xpk = qv.add(_v(xp, i, k), carry)
            rest_dir = qv.rotate(turn, w)
            length = qv.norm(w)
            velocity = qv.sub(xk, xpk)
            if p[VRM] != 0.0:
                unit = qv.scaled(rest_dir, 1.0 / length) if length > 1e-300 else rest_dir
                step = qv.add(qv.scaled(velocity, 1.0 - p[DRAG]),
                              qv.scaled(qv.add(qv.scaled(unit, p[STIFFNESS]),
                                               (p[GRAVITY], p[GRAVITY + 1], p[GRAVITY + 2])), h))
            else:
                target = qv.add(hd, rest_dir)
                force = qv.add(qv.scaled(qv.sub(target, xk), p[STIFFNESS]),
                               (p[WIND], p[WIND + 1], p[WIND + 2]))
                accel = qv.add(qv.scaled(force, 1.0 / p[MASS]),
                               (p[GRAVITY], p[GRAVITY + 1], p[GRAVITY + 2]))
                step = qv.add(qv.scaled(velocity, math.exp(-p[DAMPING] * h)),
                              qv.scaled(accel, h * h))
            nxt = qv.add(xk, step)
            nxt = _on_sphere(nxt, hd, rest_dir, length)
            vrm = p[VRM] != 0.0
            for _ in range((1 if vrm else COLLIDE_ROUNDS) if coll0.shape[1] else 0):
                nxt, pushed = _collide(nxt, i, f, coll0, coll1, moving, mask, chain_of[k],
                                       p[HIT_RADIUS], hd, length, vrm, row)
                if not pushed:
                    break
            if bad < 0 and not (math.isfinite(nxt[0]) and math.isfinite(nxt[1])
                                and math.isfinite(nxt[2])):
                bad = k
            _put(xp, i, k, xk)
            _put(x, i, k, nxt)
            _put(d_prev, i, k, _q(d_cur, i, k))
            _put(d_cur, i, k, qv.normalized(qv.mul(qv.arc(rest_dir, qv.sub(nxt, hd)), turn)))
    return bad


@njit(cache=True)
def _on_sphere(x, centre, fallback, length):
    """x moved along the line from `centre` to lie `length` from it (toward `fallback` where
    x sits on the centre)."""
    v = qv.sub(x, centre)
    n = qv.norm(v)
    if n < 1e-300:
        v = fallback
        n = qv.norm(v)
        if n < 1e-300:
            return centre
    return qv.add(centre, qv.scaled(v, length / n))


@kernel_pair(min_per_thread=2048)
def advance(hm, sm, h0, s0, h1, s1, coll0, coll1, moving, mask, chain_of, parents, anchors,
            params, weights, h, x, xp, last, d_prev, d_cur, failed):
    """Fixed steps of N characters' K particles (see the module docstring).

    hm, sm / h0, s0 / h1, s1 (N, K, 3): the animated heads and segments one frame before
    the frame's start, at its start and at its end; coll0 / coll1 (N, C, 12) the packed
    colliders at the start and end, moving (C,) those that differ; mask (chains, C) which
    colliders each chain meets; chain_of, parents (the simulated parent or -1), anchors (the
    chain's first bone) (K,); params (K, PARAM_COLUMNS); weights (S, 4) per step: where in
    the frame it ends (0..1, for the colliders) and the weights of the three frames' inputs
    there (quadratic through the three, or linear between the last two); h the step in
    seconds. State, updated: x, xp (N, K, 3) the particles now
    and one step ago, last (N, K, 3) each anchor's head at the last step, d_prev / d_cur
    (N, K, 4) the bones' world turns one step ago and now. failed (N,): the first bone whose
    particle left the finite numbers, else -1.
    """
    n_bones = parents.shape[0]
    for i in prange(h0.shape[0]):
        scratch = np.empty((3, n_bones, 3))
        row = np.empty(12)
        failed[i] = _advance_one(i, hm, sm, h0, s0, h1, s1, coll0, coll1, moving, mask, chain_of,
                                 parents, anchors, params, weights, h, x, xp, last, d_prev, d_cur,
                                 scratch, row)


@kernel_pair(min_per_thread=4096)
def corrections(d_prev, d_cur, parents, frame_rotation, alpha, mix, out):
    """Each bone's local correction (N, K, 4): the turn C with new local = C · animated local,
    from the world turns interpolated at `alpha` between the last two steps, conjugated into
    the animated parent frame (frame_rotation (N, K, 4)) and eased toward the identity by
    mix (N, K) (0 the animation, 1 the simulation)."""
    ident = (1.0, 0.0, 0.0, 0.0)
    n_bones = parents.shape[0]
    for i in prange(d_cur.shape[0]):
        turns = np.empty((n_bones, 4))
        for k in range(n_bones):
            d = qv.nlerp(_q(d_prev, i, k), _q(d_cur, i, k), alpha)
            turns[k, 0], turns[k, 1], turns[k, 2], turns[k, 3] = d
            parent = parents[k]
            if parent >= 0:
                dp = (turns[parent, 0], turns[parent, 1], turns[parent, 2], turns[parent, 3])
                d = qv.mul(qv.conj(dp), d)
            frame = _q(frame_rotation, i, k)
            c = qv.mul(qv.conj(frame), qv.mul(d, frame))
            m = mix[i, k]
            _put(out, i, k, c if m >= 1.0 else qv.slerp(ident, c, m))


@kernel_pair(min_per_thread=8192)
def turn_rotations(corrections, ids, rotation):
    """rotation (N, J, 4) local quaternions, in place: bone ids[k] turned by corrections
    (N, K, 4) (new = C · old), with the old one's sign."""
    for i in prange(rotation.shape[0]):
        for k in range(ids.shape[0]):
            j = ids[k]
            old = (rotation[i, j, 0], rotation[i, j, 1], rotation[i, j, 2], rotation[i, j, 3])
            new = qv.aligned(old, qv.mul(_q(corrections, i, k), old))
            rotation[i, j, 0] = new[0]
            rotation[i, j, 1] = new[1]
            rotation[i, j, 2] = new[2]
            rotation[i, j, 3] = new[3]
