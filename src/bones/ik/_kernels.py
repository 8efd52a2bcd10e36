"""Numba kernels of the chain solvers: CCD, FABRIK, analytic two-bone and aim, batched.

A chain of n bones is held as plain arrays, 3D throughout (a 2D chain lies in z = 0 and turns
about +z):

- ``q`` (n, 4): local rotations (w, x, y, z) of the chain's bones, solved in place;
- ``seg`` (n, 3): each bone's segment in its own (rotated, unscaled) frame: from its head to
  the next bone's head, and for the last bone to its tip (the effector), scale included;
- ``base_p`` (3,), ``base_q`` (4,): the first bone's world head and the world rotation of the
  frame its local rotation is expressed in;
- limits per bone: ``kind`` (n,), ``axis`` (n, 3), ``lo``/``hi``/``swing`` (n,), ``rest`` (n, 4)
  (see :mod:`bones.ik._limits`).

World rotations are W[k] = W[k-1] · q[k] (W[-1] = base_q) and heads P[k+1] = P[k] + W[k] seg[k].
Every solver keeps the best state it met and reports its distance to the target.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bones.ik import _limits
from bones.math import _scalar as qv

CCD, FABRIK, TWO_BONE, AIM = range(4)
#: Pole modes of the two-bone solver: keep the current bend plane, bend toward a world point,
#: or (2D) bend to the side given by the sign in pole[0] (+1: the second bone turns
#: counter-clockwise from the first).
POLE_KEEP, POLE_POINT, POLE_SIGN = range(3)


@njit(cache=True)
def _q(a, k):
    return (a[k, 0], a[k, 1], a[k, 2], a[k, 3])


@njit(cache=True)
def _v(a, k):
    return (a[k, 0], a[k, 1], a[k, 2])


@njit(cache=True)
def _set_q(a, k, q):
    a[k, 0] = q[0]
    a[k, 1] = q[1]
    a[k, 2] = q[2]
    a[k, 3] = q[3]


@njit(cache=True)
def _set_v(a, k, v):
    a[k, 0] = v[0]
    a[k, 1] = v[1]
    a[k, 2] = v[2]


@njit(cache=True)
def _fk_from(k0, q, seg, base_q, P, W):
    """World rotations W[k] and heads P[k+1] for k >= k0 (P[0] is the fixed chain head)."""
    n = q.shape[0]
    for k in range(k0, n):
        parent = base_q if k == 0 else _q(W, k - 1)
        w = qv.mul(parent, _q(q, k))
        _set_q(W, k, w)
        _set_v(P, k + 1, qv.add(_v(P, k), qv.rotate(w, _v(seg, k))))


@njit(cache=True)
def _turn(k, turn_world, q, base_q, W, kind, axis, lo, hi, swing, rest):
    """Turn bone k by the world rotation `turn_world` about its head, within its limit; writes
    q[k] (W and P are left for :func:`_fk_from`)."""
    parent = base_q if k == 0 else _q(W, k - 1)
    local = qv.normalized(qv.mul(qv.conj(parent), qv.mul(turn_world, _q(W, k))))
    local = _limits.project(local, kind[k], _v(axis, k), lo[k], hi[k], swing[k], _q(rest, k))
    _set_q(q, k, local)


@njit(cache=True)
def _error(P, target):
    n = P.shape[0] - 1
    return qv.norm(qv.sub(_v(P, n), target))


@njit(cache=True)
def _end_iteration(close, q, seg, base_q, P, W, F, target, keep, kind, axis, lo, hi, swing,
                   rest, prev, best_err, best, reachable, tol):
    """End an iteration: the closing pair step (where `close`), then the new error, the best
    error so far (its rotations kept in best) and whether to stop because an out-of-reach
    target no longer draws the chain nearer."""
    if close:
        _close_pair(q, seg, base_q, P, W, F, target, keep, kind, axis, lo, hi, swing, rest)
    err = _error(P, target)
    if err < best_err:
        best_err = err
        best[:, :] = q
    return err, best_err, (not reachable) and prev - err <= 1e-3 * tol


@njit(cache=True)
def _ccd_sweep(n_active, q, seg, base_q, P, W, target, kind, axis, lo, hi, swing, rest):
    """Turn bones n_active-1 .. 0, each so the line from its head to the effector points at
    the target, within its limit."""
    n = q.shape[0]
    for k in range(n_active - 1, -1, -1):
        head = _v(P, k)
        turn = qv.arc(qv.sub(_v(P, n), head), qv.sub(target, head))
        _turn(k, turn, q, base_q, W, kind, axis, lo, hi, swing, rest)
        _fk_from(k, q, seg, base_q, P, W)


@njit(cache=True)
def _ccd(q, seg, base_q, P, W, F, target, n_active, kind, axis, lo, hi, swing, rest, tol,
         max_iter, best, keep, reachable):
    """Cyclic coordinate descent: each sweep turns bones n_active-1 .. 0, each so that the line
    from its head to the effector points at the target; on a whole chain the sweep ends with
    :func:`_close_pair`, and a target out of reach first gets the chain straightened toward
    it. Returns (error, sweeps)."""
    n = q.shape[0]
    err = _error(P, target)
    best_err = err
    best[:, :] = q
    if not reachable and n_active == n:
        lengths = np.empty(n)
        for k in range(n):
            lengths[k] = qv.norm(_v(seg, k))
        _straight_line(F, P, target, lengths)
        _aim_positions(F, q, seg, base_q, P, W, kind, axis, lo, hi, swing, rest)
        err = _error(P, target)
        if err < best_err:
            best_err = err
            best[:, :] = q
    it = 0
    while it < max_iter and best_err > tol:
        it += 1
        _ccd_sweep(n_active, q, seg, base_q, P, W, target, kind, axis, lo, hi, swing, rest)
        err, best_err, stalled = _end_iteration(n_active == n, q, seg, base_q, P, W, F, target,
                                                keep, kind, axis, lo, hi, swing, rest, err,
                                                best_err, best, reachable, tol)
        if stalled:
            break
    q[:, :] = best
    return best_err, it


@njit(cache=True)
def _aim_positions(F, q, seg, base_q, P, W, kind, axis, lo, hi, swing, rest):
    """Turn every bone, root first, so its segment points from its (actual) head to F[k+1]."""
    n = q.shape[0]
    for k in range(n):
        parent = base_q if k == 0 else _q(W, k - 1)
        current = qv.mul(parent, _q(q, k))
        _set_q(W, k, current)
        turn = qv.arc(qv.rotate(current, _v(seg, k)), qv.sub(_v(F, k + 1), _v(P, k)))
        _turn(k, turn, q, base_q, W, kind, axis, lo, hi, swing, rest)
        w = qv.mul(parent, _q(q, k))
        _set_q(W, k, w)
        _set_v(P, k + 1, qv.add(_v(P, k), qv.rotate(w, _v(seg, k))))


@njit(cache=True)
def _straight_line(F, P, target, lengths):
    """Joints F along the line from the chain's head toward the target, at the bone lengths."""
    direction = qv.sub(target, _v(P, 0))
    direction = qv.scaled(direction, 1.0 / max(qv.norm(direction), 1e-300))
    F[0, :] = P[0, :]
    for k in range(lengths.shape[0]):
        _set_v(F, k + 1, qv.add(_v(F, k), qv.scaled(direction, lengths[k])))


@njit(cache=True)
def _fabrik(q, seg, base_q, P, W, F, target, kind, axis, lo, hi, swing, rest, tol, max_iter,
            best, keep, lengths, reachable, constrained):
    """Forward and backward reaching: move the joints along the chain toward the target and
    back to the fixed head, then turn the bones onto the new joints within their limits (where
    the chain is `constrained`, then a CCD sweep); each iteration ends with
    :func:`_close_pair`. Returns (error, iterations)."""
    n = q.shape[0]
    for k in range(n):
        lengths[k] = qv.norm(_v(seg, k))
    err = _error(P, target)
    best_err = err
    best[:, :] = q
    it = 0
    while it < max_iter and best_err > tol:
        it += 1
        if not reachable:
            _straight_line(F, P, target, lengths)
        else:
            _set_v(F, n, target)
            for k in range(n - 1, -1, -1):
                d = qv.sub(_v(P, k), _v(F, k + 1))
                dn = qv.norm(d)
                if dn < 1e-300:
                    d = qv.sub(_v(P, k), _v(P, k + 1))
                    dn = max(qv.norm(d), 1e-300)
                _set_v(F, k, qv.add(_v(F, k + 1), qv.scaled(d, lengths[k] / dn)))
            F[0, :] = P[0, :]
            for k in range(n):
                d = qv.sub(_v(F, k + 1), _v(F, k))
                dn = max(qv.norm(d), 1e-300)
                _set_v(F, k + 1, qv.add(_v(F, k), qv.scaled(d, lengths[k] / dn)))
        _aim_positions(F, q, seg, base_q, P, W, kind, axis, lo, hi, swing, rest)
        if constrained:  # limits bent the bones off the reached joints: a CCD sweep follows
            _ccd_sweep(n, q, seg, base_q, P, W, target, kind, axis, lo, hi, swing, rest)
        err, best_err, stalled = _end_iteration(True, q, seg, base_q, P, W, F, target, keep,
                                                kind, axis, lo, hi, swing, rest, err, best_err,
                                                best, reachable, tol)
        if stalled:
            break
    q[:, :] = best
    return best_err, it


@njit(cache=True)
def _lower_segment(q, seg, k1=1):
    """Bone k1's head-to-effector vector in its own frame, later bones held rigid."""
    n = q.shape[0]
    v = _v(seg, n - 1)
    for k in range(n - 1, k1, -1):
        v = qv.add(_v(seg, k - 1), qv.rotate(_q(q, k), v))
    return v


@njit(cache=True)
def _two_bone_place(side, q, seg, base_q, P, W, F, target, reach, a, b, kind, axis, lo, hi,
                    swing, rest, k0=0):
    """Turn bones k0 and k0+1 (the bones after them rigid) to put their middle joint on the
    circle of the law of cosines, on the side `side` (a unit vector perpendicular to the target
    line), the effector at distance `reach` from bone k0's head toward the target."""
    head = _v(P, k0)
    t = qv.sub(target, head)
    c = qv.norm(t)
    if c < 1e-300:
        t = qv.sub(_v(P, q.shape[0]), head)
        c = max(qv.norm(t), 1e-300)
    t_hat = qv.scaled(t, 1.0 / c)
    cos_a = min(max((a * a + reach * reach - b * b) / (2.0 * a * max(reach, 1e-300)), -1.0),
                1.0)
    sin_a = math.sqrt(max(0.0, 1.0 - cos_a * cos_a))
    mid = qv.add(head, qv.add(qv.scaled(t_hat, a * cos_a), qv.scaled(side, a * sin_a)))
    _set_v(F, 1, mid)
    end = qv.add(head, qv.scaled(t_hat, reach))
    # bone k0 onto the middle joint
    current = qv.mul(base_q if k0 == 0 else _q(W, k0 - 1), _q(q, k0))
    _set_q(W, k0, current)
    _turn(k0, qv.arc(qv.rotate(current, _v(seg, k0)), qv.sub(mid, head)), q, base_q, W, kind,
          axis, lo, hi, swing, rest)
    _fk_from(k0, q, seg, base_q, P, W)
    # bone k0+1's head-to-effector line onto the end point
    lower = _lower_segment(q, seg, k0 + 1)
    w1 = _q(W, k0 + 1)
    _turn(k0 + 1, qv.arc(qv.rotate(w1, lower), qv.sub(end, _v(P, k0 + 1))), q, base_q, W,
          kind, axis, lo, hi, swing, rest)
    _fk_from(k0 + 1, q, seg, base_q, P, W)


@njit(cache=True)
def _side(toward, t_hat, P, a, k0=0):
    """The unit vector perpendicular to the target line `t_hat` toward the point `toward`
    (relative to bone k0's head), else toward the current joint k0+1, else a fixed one."""
    side = qv.sub(toward, qv.scaled(t_hat, qv.dot(toward, t_hat)))
    if qv.norm(side) < 1e-9 * max(a, 1e-300):
        mid = qv.sub(_v(P, k0 + 1), _v(P, k0))
        side = qv.sub(mid, qv.scaled(t_hat, qv.dot(mid, t_hat)))
    if qv.norm(side) < 1e-9 * max(a, 1e-300):
        # a straight chain: bend within the z = 0 plane where the line allows (2D chains)
        side = (-t_hat[1], t_hat[0], 0.0)
        if qv.norm(side) < 0.1:
            return qv.perpendicular(t_hat)
    return qv.scaled(side, 1.0 / qv.norm(side))


@njit(cache=True)
def _close_pair(q, seg, base_q, P, W, F, target, keep, kind, axis, lo, hi, swing, rest):
    """The closing step of an iteration: solve two neighbouring joints analytically, the bones
    before them fixed and after them rigid, in their current bend plane. The first pair from
    the root whose reach holds the target is taken (else the root pair, as near as it gets);
    where limits block the bend the mirrored bend is tried; the step is kept only where it
    brings the effector nearer the target."""
    n = q.shape[0]
    if n < 2:
        return
    before = _error(P, target)
    pair = -1
    for k0 in range(n - 1):
        c = qv.norm(qv.sub(target, _v(P, k0)))
        a = qv.norm(_v(seg, k0))
        b = qv.norm(_lower_segment(q, seg, k0 + 1))
        if a > 1e-300 and b > 1e-300 and c > 1e-300 and abs(a - b) <= c <= a + b:
            pair = k0
            break
    if pair < 0:
        pair = 0
    head = _v(P, pair)
    t = qv.sub(target, head)
    c = qv.norm(t)
    a = qv.norm(_v(seg, pair))
    b = qv.norm(_lower_segment(q, seg, pair + 1))
    if c < 1e-300 or a < 1e-300 or b < 1e-300:
        return
    keep[:, :] = q
    t_hat = qv.scaled(t, 1.0 / c)
    side = _side(qv.sub(_v(P, pair + 1), head), t_hat, P, a, pair)
    reach = min(max(c, abs(a - b)), a + b)
    _two_bone_place(side, q, seg, base_q, P, W, F, target, reach, a, b, kind, axis, lo, hi,
                    swing, rest, pair)
    after = _error(P, target)
    if after > 1e-12 * (a + b):  # limits in the way: try the bend mirrored
        first = q.copy()
        q[:, :] = keep
        _fk_from(0, q, seg, base_q, P, W)
        _two_bone_place(qv.scaled(side, -1.0), q, seg, base_q, P, W, F, target, reach, a, b,
                        kind, axis, lo, hi, swing, rest, pair)
        mirrored = _error(P, target)
        if mirrored >= after:
            q[:, :] = first
            _fk_from(0, q, seg, base_q, P, W)
        else:
            after = mirrored
    if after >= before:
        q[:, :] = keep
        _fk_from(0, q, seg, base_q, P, W)


@njit(cache=True)
def _two_bone(q, seg, base_q, P, W, F, target, pole, pole_mode, softness, kind, axis, lo, hi,
              swing, rest, tol, max_iter, best, keep):
    """Analytic two-bone solve (law of cosines) on the first two bones, the others rigid, with
    a bend side, softness near full reach and, where limits bend the answer, CCD refinement
    of the two bones. Returns (error, iterations)."""
    n = q.shape[0]
    head = _v(P, 0)
    a = qv.norm(_v(seg, 0))
    b = qv.norm(_lower_segment(q, seg))
    t = qv.sub(target, head)
    c = qv.norm(t)
    full = a + b
    reach = c
    if softness > 0.0:
        hard = full * (1.0 - softness)
        if c > hard:
            soft = full * softness
            reach = hard + soft * (1.0 - math.exp(-(c - hard) / soft))
    reach = min(max(reach, abs(a - b)), full)
    t_hat = (1.0, 0.0, 0.0) if c < 1e-300 else qv.scaled(t, 1.0 / c)
    if pole_mode == POLE_SIGN and pole[0, 0] != 0.0:
        perp = (-t_hat[1], t_hat[0], 0.0)
        side = qv.scaled(perp, -1.0 if pole[0, 0] > 0.0 else 1.0)
    elif pole_mode == POLE_POINT:
        side = _side(qv.sub(_v(pole, 0), head), t_hat, P, a)
    else:
        side = _side(qv.sub(_v(P, 1), head), t_hat, P, a)
    if a < 1e-300 or b < 1e-300:
        return _ccd(q, seg, base_q, P, W, F, target, min(n, 2), kind, axis, lo, hi, swing,
                    rest, tol, max_iter, best, keep, c <= full)
    start = q.copy()
    _two_bone_place(side, q, seg, base_q, P, W, F, target, reach, a, b, kind, axis, lo, hi,
                    swing, rest)
    goal = qv.add(head, qv.scaled(t_hat, reach))
    err = qv.norm(qv.sub(_v(P, n), goal))
    if err > tol:
        first = q.copy()
        q[:, :] = start
        _fk_from(0, q, seg, base_q, P, W)
        _two_bone_place(qv.scaled(side, -1.0), q, seg, base_q, P, W, F, target, reach, a, b,
                        kind, axis, lo, hi, swing, rest)
        other = qv.norm(qv.sub(_v(P, n), goal))
        if other >= err:
            q[:, :] = first
            _fk_from(0, q, seg, base_q, P, W)
        else:
            err = other
    it = 1
    if err > tol and max_iter > 1:
        _, extra = _ccd(q, seg, base_q, P, W, F, goal, 2, kind, axis, lo, hi, swing, rest,
                        tol, max_iter - 1, best, keep, True)
        it += extra
        _fk_from(0, q, seg, base_q, P, W)  # _ccd returns the best rotations, not their joints
    return _error(P, target), it


@njit(cache=True)
def _aim(q, seg, base_q, P, W, target, aim_axis, has_axis, up, up_axis, has_up, kind, axis,
         lo, hi, swing, rest):
    """Turn the first bone so that its aim axis (local; by default the line from its head to
    the effector, or +x) points at the target, and where an up vector is given, twist it so
    its local up axis leans toward it. Returns the angle left between aim and target."""
    n = q.shape[0]
    head = _v(P, 0)
    if has_axis:
        local_axis = (aim_axis[0], aim_axis[1], aim_axis[2])
    else:
        local_axis = _v(seg, 0)
        if n > 1:
            local_axis = qv.add(local_axis, qv.rotate(_q(q, 1), _lower_segment(q, seg)))
        if qv.norm(local_axis) < 1e-300:
            local_axis = (1.0, 0.0, 0.0)
    want = qv.sub(target, head)
    current = _q(W, 0)
    turned = qv.mul(qv.arc(qv.rotate(current, local_axis), want), current)
    if has_up and qv.norm(want) > 1e-300:
        d = qv.scaled(want, 1.0 / qv.norm(want))
        have = qv.rotate(turned, (up_axis[0], up_axis[1], up_axis[2]))
        have = qv.sub(have, qv.scaled(d, qv.dot(have, d)))
        goal = qv.sub(up, qv.scaled(d, qv.dot(up, d)))
        if qv.norm(have) > 1e-12 and qv.norm(goal) > 1e-12:
            angle = math.atan2(qv.dot(qv.cross(have, goal), d), qv.dot(have, goal))
            turned = qv.mul(qv.axis_angle(d, angle), turned)
    _turn(0, qv.mul(turned, qv.conj(current)), q, base_q, W, kind, axis, lo, hi, swing, rest)
    _fk_from(0, q, seg, base_q, P, W)
    got = qv.rotate(_q(W, 0), local_axis)
    if qv.norm(want) < 1e-300:
        return 0.0
    return abs(math.atan2(qv.norm(qv.cross(got, want)), qv.dot(got, want)))


@njit(cache=True)
def _constrained(kind, lo, hi, dim):
    """Whether any limit of the chain can hold a bone back (2D bones are free hinges about z
    unless their angle range is narrower than a full turn)."""
    for k in range(kind.shape[0]):
        if kind[k] == _limits.BALL or (kind[k] == _limits.HINGE
                                        and (dim == 3 or hi[k] - lo[k] < 2.0 * math.pi)):
            return True
    return False


@njit(cache=True)
def _uniform(scale, i, j, dim):
    """The bone's uniform positive scale, or -1 where its scale is uneven or not positive."""
    s = scale[i, j, 0]
    for d in range(1, dim):
        if abs(scale[i, j, d] - s) > 1e-9 * abs(s):
            return -1.0
    return s if s > 0.0 else -1.0


@njit(cache=True)
def _setup(i, quat, trans, scale, length, path, flags, n, dim, q, seg, P):
    """Chain state of pose i from its local transforms, by the FK rule along `path` (the chain
    root's ancestors from the skeleton root down, then the chain's n bones): fills q (n, 4),
    seg (n, 3) and P[0] (the chain's head); returns (base_q, -1) or (identity, k) where path
    bone k has an uneven, zero or negative scale."""
    m = path.shape[0]
    first = m - n
    wq = (1.0, 0.0, 0.0, 0.0)
    c = 1.0
    head = (0.0, 0.0, 0.0)
    base_q = wq
    for k in range(m):
        j = path[k]
        s = _uniform(scale, i, j, dim)
        if s < 0.0:
            return (1.0, 0.0, 0.0, 0.0), k
        local = qv.normalized(_q(quat[i], j))
        t = _v(trans[i], j)
        if k == first and k > 0 and not flags[k] & 1:
            base_q = wq
        if k == 0 or flags[k] & 2:
            head = t
        else:
            offset = (t[0] + length[i, path[k - 1]], t[1], t[2])
            head = qv.add(head, qv.scaled(qv.rotate(wq, offset), c))
        if k == 0 or flags[k] & 1:
            wq = local
            c = s
        else:
            wq = qv.mul(wq, local)
            c = c * s
        if k >= first:
            r = k - first
            _set_q(q, r, local)
            nxt = (0.0, 0.0, 0.0) if k == m - 1 else _v(trans[i], path[k + 1])
            _set_v(seg, r, qv.scaled((length[i, j] + nxt[0], nxt[1], nxt[2]), c))
            if r == 0:
                _set_v(P, 0, head)
    return base_q, -1


@njit(cache=True)
def _stretch(q, seg, P, target, softness):
    """Lengthen the first two segments by one factor so the target is within (soft) reach,
    bones after them rigid; the factor."""
    a = qv.norm(_v(seg, 0))
    lower = _lower_segment(q, seg)
    b = qv.norm(lower)
    full = a + b
    dist = qv.norm(qv.sub(target, _v(P, 0)))
    reach = min(dist, full)
    if softness > 0.0:
        hard = full * (1.0 - softness)
        if dist > hard:
            soft = full * softness
            reach = min(hard + soft * (1.0 - math.exp(-(dist - hard) / soft)), full)
    if dist <= reach or reach <= 0.0:
        return 1.0
    # The reach a f + |f seg1 + rest| must grow to full dist / reach (rest: the rigid bones
    # after the pair, which do not stretch): Newton steps from the factor of a bare pair.
    goal = full * dist / reach
    s1 = _v(seg, 1)
    rest = qv.sub(lower, s1)
    f = dist / reach
    for _ in range(30):
        v = qv.add(qv.scaled(s1, f), rest)
        nv = qv.norm(v)
        g = a * f + nv - goal
        slope = a + qv.dot(v, s1) / max(nv, 1e-300)
        if abs(g) <= 1e-14 * goal or slope <= 0.0:
            break
        f -= g / slope
    for k in range(2):
        for d in range(3):
            seg[k, d] *= f
    return f


@njit(cache=True)
def _solve_one(i, method, quat, trans, scale, length, path, flags, dim, target, pole,
               pole_mode, softness, stretch, aim_axis, has_axis, up, up_axis, has_up, kind,
               axis, lo, hi, swing, rest, tol, max_iter, q_out, err_out, iter_out, reach_out,
               factor_out, bad_out, scratch):
    n = q_out.shape[1]
    qi = q_out[i]
    seg, P, W, F, best, keep, start, lengths = scratch
    bq, bad = _setup(i, quat, trans, scale, length, path, flags, n, dim, qi, seg, P)
    bad_out[i] = bad
    factor_out[i] = 1.0
    if bad >= 0:
        err_out[i] = np.inf
        iter_out[i] = 0
        reach_out[i] = False
        return
    start[:, :] = qi
    for k in range(n):  # a start outside the limits is first brought inside
        _set_q(qi, k, _limits.project(_q(qi, k), kind[k], _v(axis, k), lo[k], hi[k], swing[k],
                                      _q(rest, k)))
    tgt = _v(target, i)
    if method == TWO_BONE and stretch:
        factor_out[i] = _stretch(qi, seg, P, tgt, softness)
        softness = 0.0
    _fk_from(0, qi, seg, bq, P, W)
    total = 0.0
    longest = 0.0
    for k in range(n):
        length_k = qv.norm(_v(seg, k))
        total += length_k
        longest = max(longest, length_k)
    dist = qv.norm(qv.sub(tgt, _v(P, 0)))
    slack = 1e-12 * max(total, 1.0)
    reachable = dist <= total + slack
    reach_out[i] = reachable and dist >= 2.0 * longest - total - slack
    if method == CCD:
        err, it = _ccd(qi, seg, bq, P, W, F, tgt, n, kind, axis, lo, hi, swing, rest, tol,
                       max_iter, best, keep, reachable)
    elif method == FABRIK:
        err, it = _fabrik(qi, seg, bq, P, W, F, tgt, kind, axis, lo, hi, swing, rest, tol,
                          max_iter, best, keep, lengths, reachable,
                          _constrained(kind, lo, hi, dim))
    elif method == TWO_BONE:
        err, it = _two_bone(qi, seg, bq, P, W, F, tgt, pole[i:i + 1], pole_mode, softness,
                            kind, axis, lo, hi, swing, rest, tol, max_iter, best, keep)
    else:
        err = _aim(qi, seg, bq, P, W, tgt, aim_axis, has_axis, _v(up, i), up_axis, has_up,
                   kind, axis, lo, hi, swing, rest)
        reach_out[i] = True
        it = 1
    for k in range(n):
        if qv.dot((qi[k, 0], qi[k, 1], qi[k, 2]), (start[k, 0], start[k, 1], start[k, 2])) \
                + qi[k, 3] * start[k, 3] < 0.0:
            for d in range(4):
                qi[k, d] = -qi[k, d]
    err_out[i] = err
    iter_out[i] = it


@njit(cache=True, nogil=True)
def solve_range(start, stop, method, quat, trans, scale, length, path, flags, dim, target, pole,
                pole_mode, softness, stretch, aim_axis, has_axis, up, up_axis, has_up, kind,
                axis, lo, hi, swing, rest, tol, max_iter, q_out, err_out, iter_out, reach_out,
                factor_out, bad_out):
    """Solve chains start..stop-1 of N (without the GIL, so threads can share a batch).

    quat (N, J, 4), trans (N, J, 3), scale (N, J, 3), length (N, J): every bone's local pose
    (2D poses as turns about +z in z = 0); path (P,) ids from the skeleton root down to the
    chain's tip, the chain being the last n; flags (P,) their flags; dim: 2 or 3 (which scale
    components must agree); target, pole, up (N, 3); limits as in the module docstring.
    Writes the chain's local rotations q_out (N, n, 4) (sign-aligned with the input), the error
    err_out (N,), iterations iter_out (N,), reachability reach_out (N,), the two-bone stretch
    factor factor_out (N,) and bad_out (N,): -1, or the path index of a bone whose scale IK
    cannot take (that chain is left unsolved).
    """
    n = q_out.shape[1]
    scratch = (np.empty((n, 3)), np.empty((n + 1, 3)), np.empty((n, 4)), np.empty((n + 1, 3)),
               np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4)), np.empty(n))
    for i in range(start, stop):
        _solve_one(i, method, quat, trans, scale, length, path, flags, dim, target, pole,
                   pole_mode, softness, stretch, aim_axis, has_axis, up, up_axis, has_up, kind,
                   axis, lo, hi, swing, rest, tol, max_iter, q_out, err_out, iter_out,
                   reach_out, factor_out, bad_out, scratch)
