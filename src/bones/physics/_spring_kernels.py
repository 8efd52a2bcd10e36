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

from numba import njit, prange

from bones._threads import kernel_pair
from bones.math import _scalar as qv
from bones.physics._contact_kernels import signed_distance
from bones.physics.springs import (
    CARRY,
    COLLIDE_ROUNDS,
    DECAY,
    DRAG,
    FRAME_TURN,
    GRAVITY,
    HEAD,
    HIT_RADIUS,
    LENGTH,
    LIMIT,
    PIVOT,
    SEGMENT,
    STIFF_DIR,
    STIFF_PER_MASS,
    STIFFNESS,
    VRM,
    WIND_PER_MASS,
)


@njit(cache=True)
def _put3(a, i, k, c, v):
    a[i, k, c], a[i, k, c + 1], a[i, k, c + 2] = v[0], v[1], v[2]


@njit(cache=True)
def _put(a, i, k, v):
    for d in range(len(v)):
        a[i, k, d] = v[d]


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
def _column(world, i, j, c):
    """Column c of bone j's world matrix as a 3-vector (z = 0 in 2D): c = 0 the bone's axis,
    c = D its head."""
    if world.shape[2] == 3:
        return (world[i, j, 0, c], world[i, j, 1, c], 0.0)
    return (world[i, j, 0, c], world[i, j, 1, c], world[i, j, 2, c])


@kernel_pair(min_per_thread=4096)
def inputs(world, length, local, ids, ends, frames, parents, pivots, carriers, rest_dirs, out,
           frame_rotation):
    """The animated inputs of K simulated bones of N characters from world matrices
    (N, J, D+1, D+1) and lengths (N, J): out (N, K, INPUT_COLUMNS) (see
    :data:`bones.physics.springs.INPUT_COLUMNS`: the segment runs to the head of bone
    ends[k], or to the bone's own tip where ends[k] < 0; the stiffness direction is
    rest_dirs (K, 3) turned by the parent's world rotation; the carry frame is bone
    pivots[k]'s head and bone carriers[k]'s world rotation, the identity where < 0) and
    frame_rotation (N, K, 4) the world rotation of the frame bone k's local rotation is in
    (its parent's; the identity where frames[k] < 0). local (N, J, 4): the local rotations
    where every scale is uniform and positive and no angle absolute (then a bone whose
    parent is simulated too (parents[k] >= 0) composes its frame from the parent's), else
    an empty (N, 0, 4) array (every frame read from the world matrices)."""
    ident = (1.0, 0.0, 0.0, 0.0)
    for i in prange(world.shape[0]):
        for k in range(ids.shape[0]):
            j = ids[k]
            h = _column(world, i, j, world.shape[2] - 1)
            if ends[k] >= 0:
                e = _column(world, i, ends[k], world.shape[2] - 1)
            else:
                e = qv.add(h, qv.scaled(_column(world, i, j, 0), length[i, j]))
            seg = qv.sub(e, h)
            _put3(out, i, k, HEAD, h)
            _put3(out, i, k, SEGMENT, seg)
            out[i, k, LENGTH] = qv.norm(seg)
            parent = parents[k]
            if parent >= 0 and local.shape[1]:
                rot = qv.normalized(qv.mul(_q(frame_rotation, i, parent),
                                           _q(local, i, frames[k])))
            elif frames[k] >= 0:
                rot = _rotation_of(world, i, frames[k])
            else:
                rot = ident
            _put(frame_rotation, i, k, rot)
            _put3(out, i, k, STIFF_DIR, qv.rotate(rot, qv.row3(rest_dirs, k)))
            _put3(out, i, k, PIVOT, _column(world, i, pivots[k], world.shape[2] - 1))
            c = carriers[k]
            turn = rot if c == frames[k] else (_rotation_of(world, i, c) if c >= 0 else ident)
            for d in range(4):
                out[i, k, FRAME_TURN + d] = turn[d]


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
def _blend_at(fm, f0, f1, i, k, c, wm, w0, w1):
    """Column c..c+2 of the three frames' inputs blended by the weights."""
    return (fm[i, k, c] * wm + f0[i, k, c] * w0 + f1[i, k, c] * w1,
            fm[i, k, c + 1] * wm + f0[i, k, c + 1] * w0 + f1[i, k, c + 1] * w1,
            fm[i, k, c + 2] * wm + f0[i, k, c + 2] * w0 + f1[i, k, c + 2] * w1)


@njit(cache=True)
def _turn_at(fm, f0, f1, i, k, wm, w0, w1):
    """The frame rotation of the carry blended by the weights (signs aligned to the
    frame's start), normalised."""
    q0 = _q(f0, i, k, FRAME_TURN)
    qm = qv.aligned(q0, _q(fm, i, k, FRAME_TURN))
    q1 = qv.aligned(q0, _q(f1, i, k, FRAME_TURN))
    return qv.normalized((qm[0] * wm + q0[0] * w0 + q1[0] * w1,
                          qm[1] * wm + q0[1] * w0 + q1[1] * w1,
                          qm[2] * wm + q0[2] * w0 + q1[2] * w1,
                          qm[3] * wm + q0[3] * w0 + q1[3] * w1))


@njit(cache=True)
def _q(a, i, k, c=0):
    """The quaternion a[i, k, c:c + 4] of a 3D array, as a tuple."""
    return (a[i, k, c], a[i, k, c + 1], a[i, k, c + 2], a[i, k, c + 3])


@njit(cache=True)
def _advance_one(i, fm, f0, f1, coll0, coll1, moving, mask, chain_of, parents, anchors, params,
                 weights, h, x, xp, last, last_turn, d_prev, d_cur, work, row):
    n_bones = parents.shape[0]
    ident = (1.0, 0.0, 0.0, 0.0)
    bad = -1
    for st in range(weights.shape[0]):
        f, wm, w0, w1 = weights[st, 0], weights[st, 1], weights[st, 2], weights[st, 3]
        for k in range(n_bones):
            p = params[k]
            a = _blend_at(fm, f0, f1, i, k, HEAD, wm, w0, w1)
            w = _blend_at(fm, f0, f1, i, k, SEGMENT, wm, w0, w1)
            length = fm[i, k, LENGTH] * wm + f0[i, k, LENGTH] * w0 + f1[i, k, LENGTH] * w1
            size = qv.norm(w)
            if size > 1e-300:
                w = qv.scaled(w, length / size)
            parent = parents[k]
            if parent < 0:
                hd = a
                turn = ident
            else:
                turn = _q(d_cur, i, parent)
                hd = qv.add(qv.vec3(work, i, parent, 0),
                            qv.rotate(turn, qv.sub(a, qv.vec3(work, i, parent, 3))))
            _put3(work, i, k, 0, hd)
            _put3(work, i, k, 3, a)
            anchor = anchors[k]
            if anchor == k:
                pivot = _blend_at(fm, f0, f1, i, k, PIVOT, wm, w0, w1)
                old = qv.vec3(last, i, k, 0)
                delta = qv.sub(pivot, old)
                _put3(last, i, k, 0, pivot)
                fed = _clamped(delta, p[LIMIT] * h)
                carry = qv.sub(delta, qv.scaled(fed, 1.0 - p[CARRY]))
                _put3(work, i, k, 6, carry)
                _put3(work, i, k, 9, old)
                if p[CARRY] > 0.0:
                    now = _turn_at(fm, f0, f1, i, k, wm, w0, w1)
                    rel = qv.mul(now, qv.conj(_q(last_turn, i, k)))
                    _put(last_turn, i, k, now)
                    spin = qv.slerp(ident, rel, p[CARRY])
                else:
                    spin = ident
                work[i, k, 12], work[i, k, 13] = spin[0], spin[1]
                work[i, k, 14], work[i, k, 15] = spin[2], spin[3]
            carry = qv.vec3(work, i, anchor, 6)
            spin = _q(work, i, anchor, 12)
            if spin[0] < 1.0:
                centre = qv.vec3(work, i, anchor, 9)
                xk = qv.add(qv.add(centre, carry),
                            qv.rotate(spin, qv.sub(qv.vec3(x, i, k, 0), centre)))
                xpk = qv.add(qv.add(centre, carry),
                             qv.rotate(spin, qv.sub(qv.vec3(xp, i, k, 0), centre)))
            else:
                xk = qv.add(qv.vec3(x, i, k, 0), carry)
                xpk = qv.add(qv.vec3(xp, i, k, 0), carry)
            rest_dir = qv.rotate(turn, w)
            velocity = qv.sub(xk, xpk)
            vrm = p[VRM] != 0.0
            if vrm:
                pull = qv.rotate(turn, _blend_at(fm, f0, f1, i, k, STIFF_DIR, wm, w0, w1))
                n = qv.norm(pull)
                unit = qv.scaled(pull, 1.0 / n) if n > 1e-300 else pull
                step = qv.add(qv.scaled(velocity, 1.0 - p[DRAG]),
                              qv.scaled(qv.add(qv.scaled(unit, p[STIFFNESS]),
                                               (p[GRAVITY], p[GRAVITY + 1], p[GRAVITY + 2])), h))
            else:
                target = qv.add(hd, rest_dir)
                pull = qv.add(qv.scaled(qv.sub(target, xk), p[STIFF_PER_MASS]),
                              (p[WIND_PER_MASS], p[WIND_PER_MASS + 1], p[WIND_PER_MASS + 2]))
                accel = qv.add(pull, (p[GRAVITY], p[GRAVITY + 1], p[GRAVITY + 2]))
                step = qv.add(qv.scaled(velocity, p[DECAY]), qv.scaled(accel, h * h))
            nxt = qv.add(xk, step)
            nxt = _on_sphere(nxt, hd, rest_dir, length)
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
def advance(fm, f0, f1, coll0, coll1, moving, mask, chain_of, parents, anchors, params,
            weights, h, x, xp, last, last_turn, d_prev, d_cur, work, rows, failed):
    """Fixed steps of N characters' K particles (see the module docstring).

    fm / f0 / f1 (N, K, INPUT_COLUMNS): the animated inputs (see
    :data:`bones.physics.springs.INPUT_COLUMNS`) one frame before the frame's start, at its
    start and at its end; coll0 / coll1 (N, C, 12) the packed colliders at the start and
    end, moving (C,) those that differ; mask (chains, C) which colliders each chain meets;
    chain_of, parents (the simulated parent or -1), anchors (the chain's first bone) (K,);
    params (K, PARAM_COLUMNS); weights (S, 4) per step: where in the frame it ends (0..1, for
    the colliders) and the weights of the three frames' inputs there (quadratic through the
    three, or linear between the last two); h the step in seconds. State, updated: x, xp
    (N, K, 3) the particles now and one step ago, last (N, K, 3) / last_turn (N, K, 4) each
    anchor's carry frame (pivot and rotation) at the last step, d_prev / d_cur (N, K, 4) the
    bones' world turns one step ago and now. work (N, K, 16), rows (N, 12): scratch.
    failed (N,): the
    first bone whose particle left the finite numbers, else -1.
    """
    for i in prange(f0.shape[0]):
        failed[i] = _advance_one(i, fm, f0, f1, coll0, coll1, moving, mask, chain_of, parents,
                                 anchors, params, weights, h, x, xp, last, last_turn, d_prev,
                                 d_cur, work, rows[i])


@kernel_pair(min_per_thread=4096)
def corrections(d_prev, d_cur, parents, frame_rotation, alpha, mix, out):
    """Each bone's local correction (N, K, 4): the turn C with new local = C · animated local,
    from the world turns interpolated at `alpha` between the last two steps, conjugated into
    the animated parent frame (frame_rotation (N, K, 4)) and eased toward the identity by
    mix (N, K) (0 the animation, 1 the simulation). Parents come before their children
    (parents[k] < k): out first holds the interpolated world turns, then is filled from the
    last bone back, so each parent's turn is read once computed and before it is replaced."""
    ident = (1.0, 0.0, 0.0, 0.0)
    for i in prange(d_cur.shape[0]):
        for k in range(parents.shape[0]):
            _put(out, i, k, qv.nlerp(_q(d_prev, i, k), _q(d_cur, i, k), alpha))
        for k in range(parents.shape[0] - 1, -1, -1):
            d = _q(out, i, k)
            parent = parents[k]
            if parent >= 0:
                d = qv.mul(qv.conj(_q(out, i, parent)), d)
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
