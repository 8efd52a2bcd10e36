"""Numba kernels of spring chains (:mod:`bones.physics.springs`), batched over characters:
:func:`frame` does a whole 3D frame in one pass per character (the chains' world transforms
from the local pose, the fixed steps of the tip particles, the corrections written into the
output rotations); :func:`inputs` (animated inputs from world matrices), :func:`advance` and
:func:`corrections` are the same stages one at a time, for 2D poses after FK.
:func:`bones.physics.springs.advance_numpy`, :func:`~bones.physics.springs.inputs_numpy` and
:func:`~bones.physics.springs.corrections_numpy` are the NumPy references.

Scratch arrays have leading axes (T, B): the characters split into T runs of consecutive
ones that the parallel loop hands out (run t uses row t, so no two threads share one), each
taken B characters at a time, bone by bone across the B (one character's bones depend on
each other, B characters do not: the processor overlaps their work); their contents do
not outlive a block.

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
from bones.physics.colliders import CAPSULE, SPHERE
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


@njit(cache=True, inline="always")
def _put3(a, i, k, c, v):
    a[i, k, c], a[i, k, c + 1], a[i, k, c + 2] = v[0], v[1], v[2]


@njit(cache=True, inline="always")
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
def inputs(world, length, ids, ends, frames, pivots, carriers, rest_dirs, out, frame_rotation):
    """The animated inputs of K simulated bones of N characters from world matrices
    (N, J, D+1, D+1) and lengths (N, J): out (N, K, INPUT_COLUMNS) (see
    :data:`bones.physics.springs.INPUT_COLUMNS`: the segment runs to the head of bone
    ends[k], or to the bone's own tip where ends[k] < 0; the stiffness direction is
    rest_dirs (K, 3) turned by the parent's world rotation; the carry frame is bone
    pivots[k]'s head and bone carriers[k]'s world rotation, the identity where < 0) and
    frame_rotation (N, K, 4) the world rotation of the frame bone k's local rotation is in
    (its parent's; the identity where frames[k] < 0)."""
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
            rot = _rotation_of(world, i, frames[k]) if frames[k] >= 0 else ident
            _put(frame_rotation, i, k, rot)
            _put3(out, i, k, STIFF_DIR, qv.rotate(rot, qv.row3(rest_dirs, k)))
            _put3(out, i, k, PIVOT, _column(world, i, pivots[k], world.shape[2] - 1))
            c = carriers[k]
            turn = rot if c == frames[k] else (_rotation_of(world, i, c) if c >= 0 else ident)
            for d in range(4):
                out[i, k, FRAME_TURN + d] = turn[d]


@njit(cache=True, inline="always")
def _clamped(v, most):
    n = qv.norm(v)
    if n > most:
        return qv.scaled(v, most / n)
    return v


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
def _apart(c, x, radius):
    """Whether x is at least `radius` outside the sphere or capsule row c (by its squared
    distance: no square root); False for the other kinds."""
    kind = int(c[0])
    if kind != SPHERE and kind != CAPSULE:
        return False
    reach = c[7] + radius
    if reach <= 0.0:
        return False
    a = (c[1], c[2], c[3])
    closest = a
    if kind == CAPSULE:
        ab = (c[4] - c[1], c[5] - c[2], c[6] - c[3])
        t = qv.dot(qv.sub(x, a), ab) / max(qv.dot(ab, ab), 1e-300)
        closest = qv.add(a, qv.scaled(ab, min(max(t, 0.0), 1.0)))
    v = qv.sub(x, closest)
    return qv.dot(v, v) >= reach * reach


@njit(cache=True, inline="always")
def _collide(x, i, f, coll0, coll1, moving, mask, chain, radius, head, length, vrm, row):
    """x slid out of every collider of the chain's mask (at fraction f of the frame) to a
    distance of at least `radius`, keeping `length` from `head`; and whether any moved it.
    vrm: as VRMC_springBone does it instead: pushed straight out, then put back at `length`
    along the line from the head. moving (C,): the colliders that move during the frame (the
    others are read as they are). row (12,): scratch the collider's row is read into (no
    view of the colliders made per particle)."""
    pushed = False
    for c in range(coll0.shape[1]):
        if not mask[chain, c]:
            continue
        if moving[c]:
            for d in range(12):
                row[d] = coll0[i, c, d] + (coll1[i, c, d] - coll0[i, c, d]) * f
            q = qv.normalized((row[8], row[9], row[10], row[11]))
            row[8], row[9], row[10], row[11] = q[0], q[1], q[2], q[3]
        else:
            for d in range(12):
                row[d] = coll1[i, c, d]
        if _apart(row, x, radius):
            continue
        dist, n = signed_distance(row, x)
        if dist < radius:
            if vrm:
                x = _on_sphere(qv.add(x, qv.scaled(n, radius - dist)), head, n, length)
            else:
                x = _slide(x, head, length, n, radius - dist)
            pushed = True
    return x, pushed


@njit(cache=True, inline="always")
def _blend_at(fm, f0, f1, i, k, c, wm, w0, w1):
    """Column c..c+2 of the three frames' inputs blended by the weights (frames of weight 0
    are not read: a step at a frame's end reads that frame alone)."""
    if wm == 0.0:
        if w0 == 0.0:
            return (f1[i, k, c] * w1, f1[i, k, c + 1] * w1, f1[i, k, c + 2] * w1)
        return (f0[i, k, c] * w0 + f1[i, k, c] * w1,
                f0[i, k, c + 1] * w0 + f1[i, k, c + 1] * w1,
                f0[i, k, c + 2] * w0 + f1[i, k, c + 2] * w1)
    return (fm[i, k, c] * wm + f0[i, k, c] * w0 + f1[i, k, c] * w1,
            fm[i, k, c + 1] * wm + f0[i, k, c + 1] * w0 + f1[i, k, c + 1] * w1,
            fm[i, k, c + 2] * wm + f0[i, k, c + 2] * w0 + f1[i, k, c + 2] * w1)


@njit(cache=True, inline="always")
def _blend1(fm, f0, f1, i, k, c, wm, w0, w1):
    """Column c of the three frames' inputs blended by the weights (as :func:`_blend_at`)."""
    if wm == 0.0:
        if w0 == 0.0:
            return f1[i, k, c] * w1
        return f0[i, k, c] * w0 + f1[i, k, c] * w1
    return fm[i, k, c] * wm + f0[i, k, c] * w0 + f1[i, k, c] * w1


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
def _q(a, i, k, c=0):
    """The quaternion a[i, k, c:c + 4] of a 3D array, as a tuple."""
    return (a[i, k, c], a[i, k, c + 1], a[i, k, c + 2], a[i, k, c + 3])


@njit(cache=True)
def _advance_block(lo, hi, fm, f0, f1, coll0, coll1, moving, mask, chain_of, parents, anchors,
                   params, weights, h, x, xp, last, last_turn, d_prev, d_cur, work, row,
                   failed):
    """The steps of characters lo..hi-1 (see :func:`advance`), bone by bone across the
    block (one character's bones depend on each other, the block's characters do not: the
    processor overlaps them); work (B, K, 16) and row (12,) scratch. failed[i]: -2 skips
    character i, else the first bone whose particle left the finite numbers is kept (-1
    none)."""
    n_bones = parents.shape[0]
    ident = (1.0, 0.0, 0.0, 0.0)
    for st in range(weights.shape[0]):
        f, wm, w0, w1 = weights[st, 0], weights[st, 1], weights[st, 2], weights[st, 3]
        blended = wm != 0.0 or w0 != 0.0
        for k in range(n_bones):
            p = params[k]
            parent = parents[k]
            anchor = anchors[k]
            vrm = p[VRM] != 0.0
            for i in range(lo, hi):
                if failed[i] == -2:
                    continue
                ii = i - lo
                a = _blend_at(fm, f0, f1, i, k, HEAD, wm, w0, w1)
                w = _blend_at(fm, f0, f1, i, k, SEGMENT, wm, w0, w1)
                length = _blend1(fm, f0, f1, i, k, LENGTH, wm, w0, w1)
                if blended:     # a frame's own segment already has its length
                    size = qv.norm(w)
                    if size > 1e-300:
                        w = qv.scaled(w, length / size)
                if parent < 0:
                    hd = a
                    turn = ident
                else:
                    turn = _q(d_cur, i, parent)
                    hd = qv.add(qv.vec3(work, ii, parent, 0),
                                qv.rotate(turn, qv.sub(a, qv.vec3(work, ii, parent, 3))))
                _put3(work, ii, k, 0, hd)
                _put3(work, ii, k, 3, a)
                if anchor == k:
                    pivot = _blend_at(fm, f0, f1, i, k, PIVOT, wm, w0, w1)
                    old = qv.vec3(last, i, k, 0)
                    delta = qv.sub(pivot, old)
                    _put3(last, i, k, 0, pivot)
                    fed = _clamped(delta, p[LIMIT] * h)
                    carry = qv.sub(delta, qv.scaled(fed, 1.0 - p[CARRY]))
                    _put3(work, ii, k, 6, carry)
                    _put3(work, ii, k, 9, old)
                    if p[CARRY] > 0.0:
                        now = _turn_at(fm, f0, f1, i, k, wm, w0, w1)
                        rel = qv.mul(now, qv.conj(_q(last_turn, i, k)))
                        _put(last_turn, i, k, now)
                        spin = qv.slerp(ident, rel, p[CARRY])
                    else:
                        spin = ident
                    work[ii, k, 12], work[ii, k, 13] = spin[0], spin[1]
                    work[ii, k, 14], work[ii, k, 15] = spin[2], spin[3]
                carry = qv.vec3(work, ii, anchor, 6)
                spin = _q(work, ii, anchor, 12)
                if spin[0] < 1.0:
                    centre = qv.vec3(work, ii, anchor, 9)
                    xk = qv.add(qv.add(centre, carry),
                                qv.rotate(spin, qv.sub(qv.vec3(x, i, k, 0), centre)))
                    xpk = qv.add(qv.add(centre, carry),
                                 qv.rotate(spin, qv.sub(qv.vec3(xp, i, k, 0), centre)))
                else:
                    xk = qv.add(qv.vec3(x, i, k, 0), carry)
                    xpk = qv.add(qv.vec3(xp, i, k, 0), carry)
                rest_dir = qv.rotate(turn, w)
                velocity = qv.sub(xk, xpk)
                if vrm:
                    pull = qv.rotate(turn, _blend_at(fm, f0, f1, i, k, STIFF_DIR, wm, w0, w1))
                    n = qv.norm(pull)
                    unit = qv.scaled(pull, 1.0 / n) if n > 1e-300 else pull
                    gravity = (p[GRAVITY], p[GRAVITY + 1], p[GRAVITY + 2])
                    step = qv.add(qv.scaled(velocity, 1.0 - p[DRAG]),
                                  qv.scaled(qv.add(qv.scaled(unit, p[STIFFNESS]), gravity), h))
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
                if failed[i] < 0 and not (math.isfinite(nxt[0]) and math.isfinite(nxt[1])
                                          and math.isfinite(nxt[2])):
                    failed[i] = k
                _put(xp, i, k, xk)
                _put(x, i, k, nxt)
                _put(d_prev, i, k, _q(d_cur, i, k))
                _put(d_cur, i, k, _turned(rest_dir, qv.sub(nxt, hd), length, turn))


@njit(cache=True, inline="always")
def _turned(a, b, length, turn):
    """The shortest turn from a to b (both `length` long, as :func:`bones.math._scalar.arc`)
    after `turn` (unit): one square root and one division for both."""
    nab = length * length
    if not nab > 1e-300:
        return turn
    d = qv.dot(a, b)
    if d < (-1.0 + 1e-12) * nab:
        return qv.normalized(qv.mul(qv.arc(a, b), turn))
    c = qv.cross(a, b)
    return qv.normalized(qv.mul((nab + d, c[0], c[1], c[2]), turn))


@njit(cache=True, inline="always")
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
    bones' world turns one step ago and now. work (T, B, K, 16), rows (T, 12): scratch.
    failed (N,) (-1 on entry): the first bone whose particle left the finite numbers, else
    -1.
    """
    n, blocks, lanes = f0.shape[0], work.shape[0], work.shape[1]
    for t in prange(blocks):
        for lo in range(t * n // blocks, (t + 1) * n // blocks, lanes):
            hi = min(lo + lanes, (t + 1) * n // blocks)
            _advance_block(lo, hi, fm, f0, f1, coll0, coll1, moving, mask, chain_of, parents,
                           anchors, params, weights, h, x, xp, last, last_turn, d_prev, d_cur,
                           work[t], rows[t], failed)


@njit(cache=True)
def _nlerp(a, b, t):
    """:func:`bones.math._scalar.nlerp` made unit by :func:`~bones.math._scalar.unit`."""
    b = qv.aligned(a, b)
    return qv.unit((a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t,
                    a[2] + (b[2] - a[2]) * t, a[3] + (b[3] - a[3]) * t))


@njit(cache=True)
def _correct_block(lo, hi, d_prev, d_cur, parents, frame_rotation, alpha, mix, out, failed):
    """The local corrections of characters lo..hi-1 into out (B, K, 4) (see
    :func:`corrections`); characters with failed[i] == -2 are left out."""
    ident = (1.0, 0.0, 0.0, 0.0)
    n_bones = parents.shape[0]
    for k in range(n_bones):
        for i in range(lo, hi):
            _put(out, i - lo, k, _nlerp(_q(d_prev, i, k), _q(d_cur, i, k), alpha))
    for k in range(n_bones - 1, -1, -1):
        parent = parents[k]
        for i in range(lo, hi):
            if failed[i] == -2:
                continue
            d = _q(out, i - lo, k)
            if parent >= 0:
                d = qv.mul(qv.conj(_q(out, i - lo, parent)), d)
            frame = _q(frame_rotation, i, k)
            c = qv.mul(qv.conj(frame), qv.mul(d, frame))
            m = mix[i, k]
            _put(out, i - lo, k, c if m >= 1.0 else qv.slerp(ident, c, m))


@kernel_pair(min_per_thread=4096)
def corrections(d_prev, d_cur, parents, frame_rotation, alpha, mix, out, failed):
    """Each bone's local correction (N, K, 4): the turn C with new local = C · animated local,
    from the world turns interpolated at `alpha` between the last two steps, conjugated into
    the animated parent frame (frame_rotation (N, K, 4)) and eased toward the identity by
    mix (N, K) (0 the animation, 1 the simulation). Parents come before their children
    (parents[k] < k): out first holds the interpolated world turns, then is filled from the
    last bone back, so each parent's turn is read once computed and before it is replaced.
    Characters with failed[i] == -2 (N,) are left out."""
    for i in prange(d_cur.shape[0]):
        _correct_block(i, i + 1, d_prev, d_cur, parents, frame_rotation, alpha, mix, out[i:],
                       failed)


# ----------------------------------------------------------------- one pass per 3D frame
@njit(cache=True)
def _uniform(lo, hi, scale, need):
    """Whether every bone of `need` has a uniform positive scale in characters lo..hi-1."""
    for i in range(lo, hi):
        for m in range(need.shape[0]):
            j = need[m]
            s = scale[i, j, 0]
            if not (s > 0.0 and scale[i, j, 1] == s and scale[i, j, 2] == s):
                return False
    return True


@njit(cache=True)
def _world_similar(lo, hi, translation, rotation, scale, length, need, need_parent,
                   need_flags, wpos, wrot, wscale, waxis):
    """World transforms of the bones `need` (parents first) of characters lo..hi-1 where
    each has a uniform scale: head wpos (B, M, 3), unit rotation wrot (B, M, 4), scale
    wscale (B, M) and x axis waxis (B, M, 3) (the world matrix's first column), as FK
    composes them (flag bit 1: the local rotation and scale are the world ones; bit 2: the
    translation is the head)."""
    for m in range(need.shape[0]):
        j = need[m]
        p = need_parent[m]
        f = need_flags[m] if p >= 0 else 3
        parent_bone = need[max(p, 0)]
        for i in range(lo, hi):
            ii = i - lo
            q = qv.unit((rotation[i, j, 0], rotation[i, j, 1], rotation[i, j, 2],
                         rotation[i, j, 3]))
            s = scale[i, j, 0]
            tr = (translation[i, j, 0], translation[i, j, 1], translation[i, j, 2])
            if f & 2:
                origin = tr
            else:
                local = (tr[0] + length[i, parent_bone], tr[1], tr[2])
                origin = qv.add(qv.scaled(qv.rotate(_q(wrot, ii, p), local), wscale[ii, p]),
                                qv.vec3(wpos, ii, p))
            if not f & 1:
                q = qv.unit(qv.mul(_q(wrot, ii, p), q))
                s *= wscale[ii, p]
            w, x, y, z = q
            _put3(wpos, ii, m, 0, origin)
            _put(wrot, ii, m, q)
            wscale[ii, m] = s
            waxis[ii, m, 0] = s * (1.0 - 2.0 * (y * y + z * z))
            waxis[ii, m, 1] = s * (2.0 * (x * y + w * z))
            waxis[ii, m, 2] = s * (2.0 * (x * z - w * y))


@njit(cache=True)
def _world_general(lo, hi, translation, rotation, scale, length, need, need_parent,
                   need_flags, wpos, wrot, waxis, wlin):
    """As :func:`_world_similar` for any scales: the world linear parts wlin (B, M, 3, 3)
    as FK multiplies them, the rotations read from their normalised columns."""
    for m in range(need.shape[0]):
        j = need[m]
        p = need_parent[m]
        f = need_flags[m] if p >= 0 else 3
        parent_bone = need[max(p, 0)]
        for i in range(lo, hi):
            ii = i - lo
            q = (rotation[i, j, 0], rotation[i, j, 1], rotation[i, j, 2], rotation[i, j, 3])
            lin = qv.scaled_columns(qv.to_matrix(q), (scale[i, j, 0], scale[i, j, 1],
                                                      scale[i, j, 2]))
            tr = (translation[i, j, 0], translation[i, j, 1], translation[i, j, 2])
            pl = wlin[ii, max(p, 0)]     # read only where p >= 0
            p_lin = ((pl[0, 0], pl[0, 1], pl[0, 2]), (pl[1, 0], pl[1, 1], pl[1, 2]),
                     (pl[2, 0], pl[2, 1], pl[2, 2]))
            if f & 2:
                origin = tr
            else:
                local = (tr[0] + length[i, parent_bone], tr[1], tr[2])
                origin = qv.add(qv.mat_vec(p_lin, local), qv.vec3(wpos, ii, p))
            if not f & 1:
                lin = qv.mat_mul(p_lin, lin)
            for r in range(3):
                wlin[ii, m, r, 0], wlin[ii, m, r, 1], wlin[ii, m, r, 2] = lin[r]
                waxis[ii, m, r] = lin[r][0]
            _put3(wpos, ii, m, 0, origin)
            _put(wrot, ii, m, _unit_rotation(lin))


@njit(cache=True)
def _unit_rotation(lin):
    """The unit quaternion of a linear part (three rows) with its columns normalised."""
    c0 = _inverse_or_zero(math.sqrt(lin[0][0] ** 2 + lin[1][0] ** 2 + lin[2][0] ** 2))
    c1 = _inverse_or_zero(math.sqrt(lin[0][1] ** 2 + lin[1][1] ** 2 + lin[2][1] ** 2))
    c2 = _inverse_or_zero(math.sqrt(lin[0][2] ** 2 + lin[1][2] ** 2 + lin[2][2] ** 2))
    return qv.from_matrix(((lin[0][0] * c0, lin[0][1] * c1, lin[0][2] * c2),
                           (lin[1][0] * c0, lin[1][1] * c1, lin[1][2] * c2),
                           (lin[2][0] * c0, lin[2][1] * c1, lin[2][2] * c2)))


@njit(cache=True)
def _inverse_or_zero(n):
    return 1.0 / n if n > 1e-300 else 0.0


@njit(cache=True, inline="always")
def _placed(ii, m, v, general, wpos, wrot, wscale, wlin):
    """The world point of v (a 3-vector in bone slot m's frame) of block character ii."""
    if general:
        lin = wlin[ii, m]
        return (lin[0, 0] * v[0] + lin[0, 1] * v[1] + lin[0, 2] * v[2] + wpos[ii, m, 0],
                lin[1, 0] * v[0] + lin[1, 1] * v[1] + lin[1, 2] * v[2] + wpos[ii, m, 1],
                lin[2, 0] * v[0] + lin[2, 1] * v[1] + lin[2, 2] * v[2] + wpos[ii, m, 2])
    return qv.add(qv.scaled(qv.rotate(_q(wrot, ii, m), v), wscale[ii, m]),
                  qv.vec3(wpos, ii, m))


@njit(cache=True)
def _read_block(lo, hi, translation, rotation, scale, length, need, need_parent, need_flags,
                slots, ids, rest_dirs, coll_slots, coll_shape, c_world, inputs,
                frame_rotation, colliders, wpos, wrot, wscale, waxis, wlin, failed):
    """Characters lo..hi-1's animated inputs (as :func:`inputs` reads them from world
    matrices) and bone collider rows, from their local pose; failed[i] = -2 where a number
    read is not finite."""
    general = not _uniform(lo, hi, scale, need)
    if general:
        _world_general(lo, hi, translation, rotation, scale, length, need, need_parent,
                       need_flags, wpos, wrot, waxis, wlin)
    else:
        _world_similar(lo, hi, translation, rotation, scale, length, need, need_parent,
                       need_flags, wpos, wrot, wscale, waxis)
    ident = (1.0, 0.0, 0.0, 0.0)
    for k in range(ids.shape[0]):
        m, end, fr, pv, cr = slots[k, 0], slots[k, 1], slots[k, 2], slots[k, 3], slots[k, 4]
        rest = qv.row3(rest_dirs, k)
        j = ids[k]
        for i in range(lo, hi):
            ii = i - lo
            h = qv.vec3(wpos, ii, m)
            if end >= 0:
                e = qv.vec3(wpos, ii, end)
            else:
                e = qv.add(h, qv.scaled(qv.vec3(waxis, ii, m), length[i, j]))
            seg = qv.sub(e, h)
            rot = _q(wrot, ii, fr) if fr >= 0 else ident
            pivot = qv.vec3(wpos, ii, pv)
            turn = _q(wrot, ii, cr) if cr >= 0 else ident
            _put3(inputs, i, k, HEAD, h)
            _put3(inputs, i, k, SEGMENT, seg)
            inputs[i, k, LENGTH] = qv.norm(seg)
            _put3(inputs, i, k, STIFF_DIR, qv.rotate(rot, rest))
            _put3(inputs, i, k, PIVOT, pivot)
            for d in range(4):
                inputs[i, k, FRAME_TURN + d] = turn[d]
                frame_rotation[i, k, d] = rot[d]
            if not math.isfinite(h[0] + h[1] + h[2] + seg[0] + seg[1] + seg[2] + rot[0]
                                 + rot[1] + rot[2] + rot[3] + pivot[0] + pivot[1] + pivot[2]
                                 + turn[0] + turn[1] + turn[2] + turn[3]):
                failed[i] = -2
    for c in range(coll_slots.shape[0]):
        m = coll_slots[c]
        row = c_world + c
        for i in range(lo, hi):
            ii = i - lo
            a = _placed(ii, m, (coll_shape[c, 1], coll_shape[c, 2], coll_shape[c, 3]), general,
                        wpos, wrot, wscale, wlin)
            b = _placed(ii, m, (coll_shape[c, 4], coll_shape[c, 5], coll_shape[c, 6]), general,
                        wpos, wrot, wscale, wlin)
            colliders[i, row, 0] = coll_shape[c, 0]
            _put3(colliders, i, row, 1, a)
            _put3(colliders, i, row, 4, b)
            colliders[i, row, 7] = coll_shape[c, 7]
            colliders[i, row, 8], colliders[i, row, 9] = 1.0, 0.0
            colliders[i, row, 10], colliders[i, row, 11] = 0.0, 0.0
            if not math.isfinite(a[0] + a[1] + a[2] + b[0] + b[1] + b[2]):
                failed[i] = -2


@njit(cache=True)
def _write_one(i, ii, ids, rotation, out_rotation, corr):
    """Character i's output rotations: the pose's, with bone ids[k] turned by the
    corrections corr[ii, k] (new = C · old, with the old one's sign)."""
    for j in range(rotation.shape[1]):
        for d in range(4):
            out_rotation[i, j, d] = rotation[i, j, d]
    for k in range(ids.shape[0]):
        j = ids[k]
        old = (rotation[i, j, 0], rotation[i, j, 1], rotation[i, j, 2], rotation[i, j, 3])
        _put(out_rotation, i, j, qv.aligned(old, qv.mul(_q(corr, ii, k), old)))


@kernel_pair(min_per_thread=2048)
def frame(read, write, translation, rotation, scale, length, need, need_parent, need_flags,
          slots, ids, rest_dirs, coll_slots, coll_shape, c_world, fm, f0, f1, frame_rotation,
          coll0, coll1, moving, mask, chain_of, parents, anchors, params, weights, h, x, xp,
          last, last_turn, d_prev, d_cur, alpha, mix, out_rotation, wpos, wrot, wscale, waxis,
          wlin, work, rows, corr, failed):
    """One 3D frame of N characters, each in one pass: read (when `read`) its animated
    inputs into f1 (N, K, INPUT_COLUMNS), frame_rotation (N, K, 4) and the bone colliders'
    rows of coll1 straight from the local pose (translation, scale (N, J, 3), rotation
    (N, J, 4) unit, length (N, J)), computing only the world transforms of the bones `need`
    (M,) (parents first; need_parent (M,) their parents' places in it, need_flags (M,)
    their skeleton flags); run the steps of :func:`advance` (none where weights is empty);
    and (when `write`) write out_rotation (N, J, 4): the pose's rotations with the chain
    bones turned by the corrections of :func:`corrections` (alpha, mix (N, K)).

    slots (K, 5): the places in `need` of each simulated bone, of its segment's end bone,
    its frame bone, its pivot and its carrier (-1: none, as in :func:`inputs`); ids (K,)
    the bones; coll_slots (B,) the places of the bone colliders' bones, coll_shape (B, 8):
    kind, offset (3), tail (3) in the bone's frame, radius; c_world: the world colliders
    before them in the packed rows. Scratch of T blocks of B characters: wpos (T, B, M, 3),
    wrot (T, B, M, 4), wscale (T, B, M), waxis (T, B, M, 3), wlin (T, B, M, 3, 3), work
    (T, B, K, 16), rows (T, 12), corr (T, B, K, 4). failed (N,): -1, or -2 where a number
    read is not finite (nothing else done for that character), or the first bone whose
    particle left the finite numbers.
    """
    n, blocks, lanes = rotation.shape[0], work.shape[0], work.shape[1]
    for t in prange(blocks):
        for lo in range(t * n // blocks, (t + 1) * n // blocks, lanes):
            hi = min(lo + lanes, (t + 1) * n // blocks)
            for i in range(lo, hi):
                failed[i] = -1
            if read:
                _read_block(lo, hi, translation, rotation, scale, length, need, need_parent,
                            need_flags, slots, ids, rest_dirs, coll_slots, coll_shape,
                            c_world, f1, frame_rotation, coll1, wpos[t], wrot[t], wscale[t],
                            waxis[t], wlin[t], failed)
            if weights.shape[0]:
                _advance_block(lo, hi, fm, f0, f1, coll0, coll1, moving, mask, chain_of,
                               parents, anchors, params, weights, h, x, xp, last, last_turn,
                               d_prev, d_cur, work[t], rows[t], failed)
            if write:
                _correct_block(lo, hi, d_prev, d_cur, parents, frame_rotation, alpha, mix,
                               corr[t], failed)
                for i in range(lo, hi):
                    if failed[i] != -2:
                        _write_one(i, i - lo, ids, rotation, out_rotation, corr[t])
