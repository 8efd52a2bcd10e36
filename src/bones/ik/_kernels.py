"""Numba kernels of the chain solvers: CCD, FABRIK, analytic two-bone and aim, and the batched
entry point that runs any method (DLS included) over many chains.

The chain state (``q``, ``seg``, ``P``, ``W``, ``base_q``) is described in
:mod:`bones.ik._state`; ``F`` (n + 1, 3) holds joint positions a solver aims the bones at, and
``lim`` the chain's :class:`bones.ik._limits.Limits`. Every solver keeps the best state it met
and reports its distance to the target.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bones.ik import _dls, _limits, _state
from bones.ik._bundles import (
    BAD_TARGET,
    CCD,
    DLS,
    FABRIK,
    OK,
    POLE_POINT,
    POLE_SIGN,
    TWO_BONE,
    Goal,
    Output,
    PoseArrays,
    Settings,
)
from bones.ik._state import error as _error
from bones.ik._state import fk_from as _fk_from
from bones.ik._state import q_at as _q
from bones.ik._state import set_q as _set_q
from bones.ik._state import set_v as _set_v
from bones.ik._state import stalled
from bones.ik._state import turn as _turn
from bones.ik._state import v_at as _v
from bones.math import _scalar as qv


@njit(cache=True)
def _end_iteration(close, q, seg, base_q, P, W, F, target, keep, lim, prev, best_err, best,
                   reachable, tol):
    """End an iteration: the closing pair step (where `close`), then the new error, the best
    error so far (its rotations kept in best) and whether to stop because an out-of-reach
    target no longer draws the chain nearer."""
    if close:
        _close_pair(q, seg, base_q, P, W, F, target, keep, lim)
    err = _error(P, target)
    if err < best_err:
        best_err = err
        best[:, :] = q
    return err, best_err, (not reachable) and prev - err <= 1e-3 * tol


@njit(cache=True)
def _ccd_sweep(n_active, q, seg, base_q, P, W, target, lim):
    """Turn bones n_active-1 .. 0, each so the line from its head to the effector points at
    the target, within its limit."""
    n = q.shape[0]
    for k in range(n_active - 1, -1, -1):
        head = _v(P, k)
        turn = qv.arc(qv.sub(_v(P, n), head), qv.sub(target, head))
        _turn(k, turn, q, base_q, W, lim)
        _fk_from(k, q, seg, base_q, P, W)


@njit(cache=True)
def _ccd(q, seg, base_q, P, W, F, target, n_active, lim, tol,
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
        _aim_positions(F, q, seg, base_q, P, W, lim)
        err = _error(P, target)
        if err < best_err:
            best_err = err
            best[:, :] = q
    it = 0
    ref = best_err
    while it < max_iter and best_err > tol:
        it += 1
        _ccd_sweep(n_active, q, seg, base_q, P, W, target, lim)
        err, best_err, stop = _end_iteration(n_active == n, q, seg, base_q, P, W, F, target,
                                             keep, lim, err, best_err, best, reachable, tol)
        stop_now, ref = stalled(it, best_err, ref)
        if stop or stop_now:
            break
    q[:, :] = best
    return best_err, it


@njit(cache=True)
def _aim_positions(F, q, seg, base_q, P, W, lim):
    """Turn every bone, root first, so its segment points from its (actual) head to F[k+1]."""
    n = q.shape[0]
    for k in range(n):
        parent = base_q if k == 0 else _q(W, k - 1)
        current = qv.mul(parent, _q(q, k))
        _set_q(W, k, current)
        turn = qv.arc(qv.rotate(current, _v(seg, k)), qv.sub(_v(F, k + 1), _v(P, k)))
        _turn(k, turn, q, base_q, W, lim)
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
def _fabrik(q, seg, base_q, P, W, F, target, lim, tol, max_iter,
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
    ref = best_err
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
        _aim_positions(F, q, seg, base_q, P, W, lim)
        if constrained:  # limits bent the bones off the reached joints: a CCD sweep follows
            _ccd_sweep(n, q, seg, base_q, P, W, target, lim)
        err, best_err, stop = _end_iteration(True, q, seg, base_q, P, W, F, target, keep, lim,
                                             err, best_err, best, reachable, tol)
        stop_now, ref = stalled(it, best_err, ref)
        if stop or stop_now:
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
def _two_bone_place(side, q, seg, base_q, P, W, F, target, reach, a, b, lim, k0=0):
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
    _turn(k0, qv.arc(qv.rotate(current, _v(seg, k0)), qv.sub(mid, head)), q, base_q, W, lim)
    _fk_from(k0, q, seg, base_q, P, W)
    # bone k0+1's head-to-effector line onto the end point
    lower = _lower_segment(q, seg, k0 + 1)
    w1 = _q(W, k0 + 1)
    _turn(k0 + 1, qv.arc(qv.rotate(w1, lower), qv.sub(end, _v(P, k0 + 1))), q, base_q, W,
          lim)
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
def _close_pair(q, seg, base_q, P, W, F, target, keep, lim):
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
    _two_bone_place(side, q, seg, base_q, P, W, F, target, reach, a, b, lim, pair)
    after = _error(P, target)
    if after > 1e-12 * (a + b):  # limits in the way: try the bend mirrored
        first = q.copy()
        q[:, :] = keep
        _fk_from(0, q, seg, base_q, P, W)
        _two_bone_place(qv.scaled(side, -1.0), q, seg, base_q, P, W, F, target, reach, a, b,
                        lim, pair)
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
def _two_bone(q, seg, base_q, P, W, F, target, pole, pole_mode, softness, lim, tol, max_iter,
              best, keep):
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
    if pole_mode == POLE_SIGN and pole[0] != 0.0:
        perp = (-t_hat[1], t_hat[0], 0.0)
        side = qv.scaled(perp, -1.0 if pole[0] > 0.0 else 1.0)
    elif pole_mode == POLE_POINT:
        side = _side(qv.sub(pole, head), t_hat, P, a)
    else:
        side = _side(qv.sub(_v(P, 1), head), t_hat, P, a)
    if a < 1e-300 or b < 1e-300:
        return _ccd(q, seg, base_q, P, W, F, target, min(n, 2), lim, tol, max_iter, best, keep,
                    c <= full)
    start = q.copy()
    _two_bone_place(side, q, seg, base_q, P, W, F, target, reach, a, b, lim)
    goal = qv.add(head, qv.scaled(t_hat, reach))
    err = qv.norm(qv.sub(_v(P, n), goal))
    if err > tol:
        first = q.copy()
        q[:, :] = start
        _fk_from(0, q, seg, base_q, P, W)
        _two_bone_place(qv.scaled(side, -1.0), q, seg, base_q, P, W, F, target, reach, a, b,
                        lim)
        other = qv.norm(qv.sub(_v(P, n), goal))
        if other >= err:
            q[:, :] = first
            _fk_from(0, q, seg, base_q, P, W)
        else:
            err = other
    it = 1
    if err > tol and max_iter > 1:
        _, extra = _ccd(q, seg, base_q, P, W, F, goal, 2, lim,
                        tol, max_iter - 1, best, keep, True)
        it += extra
        _fk_from(0, q, seg, base_q, P, W)  # _ccd returns the best rotations, not their joints
    return _error(P, target), it


@njit(cache=True)
def _aim(q, seg, base_q, P, W, target, aim_axis, has_axis, up, up_axis, has_up, lim):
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
    _turn(0, qv.mul(turned, qv.conj(current)), q, base_q, W, lim)
    _fk_from(0, q, seg, base_q, P, W)
    got = qv.rotate(_q(W, 0), local_axis)
    if qv.norm(want) < 1e-300:
        return 0.0
    return abs(math.atan2(qv.norm(qv.cross(got, want)), qv.dot(got, want)))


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
def _scratch(n):
    """Work arrays of one chain of n bones, row blocks of two allocations (slices cost nothing
    where reshapes would cost more than the arrays): q, seg, P, W, F, best, keep, lengths, and
    the DLS solver's cols, axes, joint, active (0/1), step, theta."""
    buf = np.empty((18 * n + 2, 4))
    ints = np.empty(4 * n, dtype=np.int64)
    m = n + 1  # joint positions: the heads and the effector
    p = 2 * n
    w = p + m
    f = w + n
    b = f + m
    k = b + n
    e = k + n
    c = e + n
    a = c + 3 * n
    s = a + 3 * n
    t = s + 3 * n
    return (buf[:n], buf[n:p, :3], buf[p:w, :3], buf[w:f], buf[f:b, :3], buf[b:k], buf[k:e],
            buf[e:c, 0], buf[c:a, :3], buf[a:s, :3], ints[:3 * n], ints[3 * n:], buf[s:t, 0],
            buf[t:t + n, 0])


@njit(cache=True)
def _solve_one(i, pose, ids, lim, goal, settings, out, scratch):
    """Solve chain i of the batch (see :func:`solve_range`)."""
    n = ids.shape[0]
    q, seg, P, W, F, best, keep, lengths, cols, axes, joint, active, step, theta = scratch
    stats = out.stats
    for d in range(3):
        out.status[i, d] = 0
    stats[i, 0] = np.inf
    stats[i, 1] = 0.0
    stats[i, 2] = 0.0
    stats[i, 3] = 1.0
    target = _state.point(goal.target, i)
    if not _state.finite3(target):
        out.status[i, 0] = BAD_TARGET
        return
    bq, ok = _state.read_chain(i, pose, ids, q, seg, P, out.status)
    if not ok:
        return
    for k in range(n):  # a start outside the limits is first brought inside
        _set_q(q, k, _limits.project(_q(q, k), lim, k))
    method = settings.method
    softness = settings.softness
    if method == TWO_BONE and settings.stretch:
        stats[i, 3] = _stretch(q, seg, P, target, softness)
        softness = 0.0
    _fk_from(0, q, seg, bq, P, W)
    total = 0.0
    longest = 0.0
    for k in range(n):
        length_k = qv.norm(_v(seg, k))
        total += length_k
        longest = max(longest, length_k)
    dist = qv.norm(qv.sub(target, _v(P, 0)))
    slack = 1e-12 * max(total, 1.0)
    reachable = dist <= total + slack
    stats[i, 2] = 1.0 if reachable and dist >= 2.0 * longest - total - slack else 0.0
    tol = settings.tolerance
    max_iter = settings.max_iterations
    if method == DLS:
        err, it = _dls.dls(q, seg, bq, P, W, target, lim, tol, max_iter, best, keep, cols,
                           axes, joint, active, step, theta)
    elif method == CCD:
        err, it = _ccd(q, seg, bq, P, W, F, target, n, lim, tol, max_iter, best, keep,
                       reachable)
    elif method == FABRIK:
        err, it = _fabrik(q, seg, bq, P, W, F, target, lim, tol, max_iter, best, keep,
                          lengths, reachable, settings.constrained)
    elif method == TWO_BONE:
        pole = _state.point(goal.pole, i)
        err, it = _two_bone(q, seg, bq, P, W, F, target, pole, settings.pole_mode, softness,
                            lim, tol, max_iter, best, keep)
    else:
        up = _state.point(goal.up, i)
        err = _aim(q, seg, bq, P, W, target, settings.aim_axis, settings.has_axis, up,
                   settings.up_axis, settings.has_up, lim)
        stats[i, 2] = 1.0
        it = 1
    stats[i, 0] = err
    stats[i, 1] = it
    _state.write_chain(i, pose, ids, q, lim, out)


@njit(cache=True)
def _settings(s):
    """The :class:`~bones.ik._bundles.Settings` from their packed array
    (:func:`~bones.ik._bundles.pack_settings`)."""
    return Settings(int(s[0]), s[1], int(s[2]), int(s[3]), s[4], s[5] != 0.0, s[6:9],
                    s[9] != 0.0, s[10:13], s[13] != 0.0, s[14] != 0.0)


@njit(cache=True, nogil=True)
def solve_range(start, stop, pose, ids, lim, goal, settings, out):
    """Solve chains start..stop-1 of a batch of N (without the GIL, so threads can share a
    batch).

    pose, goal, out: plain tuples in the field order of the named bundles
    :class:`~bones.ik._bundles.PoseArrays` (every bone's local pose, 2D angles as (M, J, 1)),
    :class:`~bones.ik._bundles.Goal` and :class:`~bones.ik._bundles.Output` (a named tuple
    costs microseconds to pass into Numba, a plain one almost nothing; inside they are named
    again); lim and settings: the chain's :class:`~bones.ik._bundles.Limits` and the solve's
    :class:`~bones.ik._bundles.Settings` packed into one array each
    (:func:`~bones.ik._bundles.pack_limits`, :func:`~bones.ik._bundles.pack_settings`);
    ids (n,): the chain's bone ids, root first. `out` is written for every chain; one
    whose input cannot be solved keeps the input rotations and has a status code.
    """
    pose = PoseArrays(*pose)
    lim = _limits.unpack(lim)
    goal = Goal(*goal)
    settings = _settings(settings)
    out = Output(*out)
    scratch = _scratch(ids.shape[0])
    for i in range(start, stop):
        _solve_one(i, pose, ids, lim, goal, settings, out, scratch)
        if out.status[i, 0] != OK:
            r = _state.row(pose.rotation, i)
            out.rotation[i] = pose.rotation[r]


@njit(cache=True)
def solve_pose(rotation, translation, scale, length, frame, target, ids, lim, settings,
               out_rotation):
    """Solve one chain of one pose toward one target: the single-call path of
    :class:`bones.ik.Chain` (nothing reshaped or allocated per call but the scratch).

    rotation, translation, scale, length, frame: the pose as in
    :class:`~bones.ik._bundles.PoseArrays` with M = 1; target (D,); ids, lim and settings as in
    :func:`solve_range`; out_rotation (J, 1) 2D angles or (J, 4) quaternions receives the
    solved rotations. Returns (error, iterations, reachable (0/1), stretch factor, status code,
    bone, field) as :class:`~bones.ik._bundles.Output` has them.
    """
    pose = PoseArrays(rotation, translation, scale, length, frame)
    goal = target[None]
    out = Output(out_rotation[None], np.empty((1, 4)), np.empty((1, 3), dtype=np.int64))
    _solve_one(0, pose, ids, _limits.unpack(lim), Goal(goal, goal, goal), _settings(settings),
               out, _scratch(ids.shape[0]))
    stats = out.stats
    status = out.status
    return (stats[0, 0], stats[0, 1], stats[0, 2], stats[0, 3], status[0, 0], status[0, 1],
            status[0, 2])
