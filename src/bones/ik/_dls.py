"""Damped least squares on a chain, within joint limits (Numba): Levenberg–Marquardt steps on
the effector's position.

Each iteration linearises the effector e(θ) about the current pose: a free or ball joint k
turns about the three world axes (columns u × (e - P[k])), a hinge about its world hinge axis
(one column). The step solves (J Jᵀ + μ I) y = target - e, a 3×3 system however long the chain,
and turns joint k by Jₖᵀ y. The damping μ = ν · trace(J Jᵀ) / 3 adapts: a step that brings the
effector nearer is kept and ν shrinks, one that does not is undone and ν grows, so the solver
moves like Gauss–Newton near a solution and like gradient descent where the chain is folded or
straight (singular). Limits: every turned joint is projected onto its limit
(:func:`bones.ik._limits.project`), and a hinge already at a limit that the step would push
further out is left out of that step (its column dropped and the system solved again), so the
other joints take up the motion instead of the step being wasted on the blocked one.
"""

from __future__ import annotations

import math

from numba import njit

from bones.ik import _limits
from bones.ik._bundles import STALL_WINDOW
from bones.ik._state import error, fk_from, q_at, set_q, v_at
from bones.math import _scalar as qv

#: Relative damping ν at the start, its factor after a kept and an undone step, its bounds.
NU_START, NU_DOWN, NU_UP, NU_MIN, NU_MAX = 1e-3, 0.3, 4.0, 1e-9, 1e9
#: The largest turn of one joint in one step, radians (the linearisation's trust region).
MAX_STEP = 0.6
#: Restarts from other starts where limits leave the solver stuck short of a reachable target:
#: the first from every limited joint at the middle of its range, the others from random
#: turns within the limits (a fixed sequence, so a solve is deterministic).
MAX_RESTARTS = 8
#: One descent ends where its error shrank by less than DESCENT_RELATIVE of itself over the last
#: STALL_WINDOW steps (a local minimum, often held by limits), or after DESCENT_STEPS steps.
DESCENT_RELATIVE = 1e-6
DESCENT_STEPS = 256
_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _solve3(a00, a01, a02, a11, a12, a22, b):
    """x with A x = b for a symmetric positive definite 3×3 A (Cholesky)."""
    l00 = math.sqrt(a00)
    l10 = a01 / l00
    l20 = a02 / l00
    l11 = math.sqrt(max(a11 - l10 * l10, 1e-300))
    l21 = (a12 - l20 * l10) / l11
    l22 = math.sqrt(max(a22 - l20 * l20 - l21 * l21, 1e-300))
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return (x0, x1, x2)


@njit(cache=True)
def _put_column(cols, axes, joint, m, u, r, k):
    """Column m: the effector's velocity u × r when joint k turns about the world axis u."""
    c = qv.cross(u, r)
    for d in range(3):
        cols[m, d] = c[d]
        axes[m, d] = u[d]
    joint[m] = k


@njit(cache=True)
def _columns(q, base_q, P, W, lim, active, cols, axes, joint):
    """The Jacobian's columns (effector velocity per unit turn) into cols (m, 3), each turn's
    world axis into axes and its joint into joint; returns m. Hinges not `active` are left
    out."""
    n = q.shape[0]
    tip = v_at(P, n)
    m = 0
    for k in range(n):
        r = qv.sub(tip, v_at(P, k))
        if lim.kind[k] == _limits.HINGE:
            if active[k]:
                parent = base_q if k == 0 else q_at(W, k - 1)
                u = qv.rotate(parent, qv.rotate(_limits.rest_of(lim, k),
                                                _limits.axis_of(lim, k)))
                _put_column(cols, axes, joint, m, u, r, k)
                m += 1
        else:
            _put_column(cols, axes, joint, m, (1.0, 0.0, 0.0), r, k)
            _put_column(cols, axes, joint, m + 1, (0.0, 1.0, 0.0), r, k)
            _put_column(cols, axes, joint, m + 2, (0.0, 0.0, 1.0), r, k)
            m += 3
    return m


@njit(cache=True)
def _hinge_angles(q, lim, theta):
    """Every hinge's angle from rest about its axis into theta (n,), radians in [-pi, pi)."""
    for k in range(q.shape[0]):
        if lim.kind[k] == _limits.HINGE:
            theta[k] = _limits.hinge_angle(q_at(q, k), lim, k)


@njit(cache=True)
def _step(m, cols, e, nu, step):
    """The damped least-squares turns step[:m] toward the effector move e, at most MAX_STEP
    radians per column."""
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for c in range(m):
        x, y, z = cols[c, 0], cols[c, 1], cols[c, 2]
        a00 += x * x
        a01 += x * y
        a02 += x * z
        a11 += y * y
        a12 += y * z
        a22 += z * z
    mu = nu * (a00 + a11 + a22) / 3.0 + 1e-300
    y = _solve3(a00 + mu, a01, a02, a11 + mu, a12, a22 + mu, e)
    biggest = 0.0
    for c in range(m):
        step[c] = cols[c, 0] * y[0] + cols[c, 1] * y[1] + cols[c, 2] * y[2]
        biggest = max(biggest, abs(step[c]))
    if biggest > MAX_STEP:
        f = MAX_STEP / biggest
        for c in range(m):
            step[c] *= f


@njit(cache=True)
def _blocked(theta, lim, m, joint, step, active):
    """Mark inactive every hinge at a limit of its range (under a full turn) that the step
    turns further out; whether any was. theta: the hinges' angles (:func:`_hinge_angles`)."""
    found = False
    for c in range(m):
        k = joint[c]
        if lim.kind[k] != _limits.HINGE or not lim.hi[k] - lim.lo[k] < _TWO_PI:
            continue
        s = step[c]
        if (s < 0.0 and abs(qv.wrap(theta[k] - lim.lo[k])) < 1e-9) or \
                (s > 0.0 and abs(qv.wrap(theta[k] - lim.hi[k])) < 1e-9):
            active[k] = False
            found = True
    return found


@njit(cache=True)
def _apply(q, base_q, W, lim, theta, m, axes, joint, step):
    """Turn each joint by its columns' step about their world axes, within its limit (a hinge
    straight to its clamped new angle)."""
    c = 0
    while c < m:
        k = joint[c]
        if lim.kind[k] == _limits.HINGE:
            angle = qv.clamp_angle(theta[k] + step[c], lim.lo[k], lim.hi[k])
            turn = qv.axis_angle(_limits.axis_of(lim, k), angle)
            set_q(q, k, qv.normalized(qv.mul(_limits.rest_of(lim, k), turn)))
            c += 1
            continue
        omega = (0.0, 0.0, 0.0)
        while c < m and joint[c] == k:
            omega = qv.add(omega, qv.scaled(v_at(axes, c), step[c]))
            c += 1
        parent = base_q if k == 0 else q_at(W, k - 1)
        local = qv.rotate(qv.conj(parent), omega)
        angle = qv.norm(local)
        if angle > 1e-300:
            turn = qv.axis_angle(qv.scaled(local, 1.0 / angle), angle)
            set_q(q, k, _limits.project(qv.normalized(qv.mul(turn, q_at(q, k))), lim, k))


@njit(cache=True)
def _descend(q, seg, base_q, P, W, target, lim, tol, budget, keep, cols, axes, joint, active,
             step, theta):
    """Levenberg–Marquardt steps from the current state until the target is reached, the
    error stops shrinking (see DESCENT_RELATIVE) or `budget` steps are spent; returns
    (error, steps). The state left is the best met."""
    n = q.shape[0]
    err = error(P, target)
    nu = NU_START
    ref = err
    it = 0
    while it < budget and err > tol:
        it += 1
        e = qv.sub(target, v_at(P, n))
        for k in range(n):
            active[k] = True
        _hinge_angles(q, lim, theta)
        m = _columns(q, base_q, P, W, lim, active, cols, axes, joint)
        _step(m, cols, e, nu, step)
        for _ in range(n):
            if not _blocked(theta, lim, m, joint, step, active):
                break
            m = _columns(q, base_q, P, W, lim, active, cols, axes, joint)
            if m == 0:
                break
            _step(m, cols, e, nu, step)
        keep[:, :] = q
        _apply(q, base_q, W, lim, theta, m, axes, joint, step)
        fk_from(0, q, seg, base_q, P, W)
        now = error(P, target)
        if now < err:
            err = now
            nu = max(nu * NU_DOWN, NU_MIN)
        else:
            q[:, :] = keep
            fk_from(0, q, seg, base_q, P, W)
            nu *= NU_UP
            if nu > NU_MAX:
                break
        if it % STALL_WINDOW == 0:
            if err > ref * (1.0 - DESCENT_RELATIVE):
                break
            ref = err
    return err, it


@njit(cache=True)
def _uniform(seed):
    """The next state of a Park–Miller generator and a number in [0, 1) from it."""
    seed = (seed * 48271) % 2147483647
    return seed, seed / 2147483647.0


@njit(cache=True)
def _restart(q, lim, attempt, seed):
    """A new start for restart `attempt` (1, 2, ...): first every limited joint at the middle
    of its range, then random turns within the limits; returns the generator's state."""
    for k in range(q.shape[0]):
        kind = lim.kind[k]
        lo, hi = lim.lo[k], lim.hi[k]
        narrow = hi - lo < _TWO_PI
        if attempt == 1:
            if kind == _limits.NONE or (kind == _limits.HINGE and not narrow):
                continue
            twist = 0.5 * (lo + hi) if narrow else 0.0
            turn = qv.axis_angle(_limits.axis_of(lim, k), twist)
        else:
            seed, u = _uniform(seed)
            twist = lo + u * (hi - lo) if narrow else (2.0 * u - 1.0) * math.pi
            if kind == _limits.HINGE:
                turn = qv.axis_angle(_limits.axis_of(lim, k), twist)
            else:
                seed, a = _uniform(seed)
                seed, b = _uniform(seed)
                seed, c = _uniform(seed)
                cone = lim.swing[k] if kind == _limits.BALL else 0.5 * math.pi
                swing_axis = qv.perpendicular(_limits.axis_of(lim, k))
                swing_axis = qv.rotate(qv.axis_angle(_limits.axis_of(lim, k),
                                                     2.0 * math.pi * a), swing_axis)
                if kind == _limits.NONE:
                    swing_axis = qv.sub((a, b, c), (0.5, 0.5, 0.5))
                    if qv.norm(swing_axis) < 1e-9:
                        swing_axis = (1.0, 0.0, 0.0)
                    swing_axis = qv.scaled(swing_axis, 1.0 / qv.norm(swing_axis))
                    twist = 0.0
                turn = qv.mul(qv.axis_angle(swing_axis, cone * b),
                              qv.axis_angle(_limits.axis_of(lim, k), twist))
        set_q(q, k, _limits.project(qv.normalized(qv.mul(_limits.rest_of(lim, k), turn)),
                                    lim, k))
    return seed


@njit(cache=True)
def dls(q, seg, base_q, P, W, target, lim, tol, max_iter, best, keep, cols, axes, joint,
        active, step, theta):
    """Damped least squares from the current chain state toward `target`, restarting (at most
    MAX_RESTARTS times, within the same `max_iter` steps) from other starts where it stopped
    short of the target (limits hold it in a local minimum; for a target out of reach, in
    one that is not the nearest); returns (error, steps) and leaves the best state met.
    Scratch: best and keep (n, 4), cols and axes (3n, 3), joint (3n,) int, active (n,) bool,
    step (3n,), theta (n,)."""
    best_err, it = _descend(q, seg, base_q, P, W, target, lim, tol,
                            min(max_iter, DESCENT_STEPS), keep, cols, axes, joint, active, step,
                            theta)
    best[:, :] = q
    seed = 1
    attempt = 0
    while best_err > tol and it < max_iter and attempt < MAX_RESTARTS:
        attempt += 1
        seed = _restart(q, lim, attempt, seed)
        fk_from(0, q, seg, base_q, P, W)
        err, used = _descend(q, seg, base_q, P, W, target, lim, tol,
                             min(max_iter - it, DESCENT_STEPS), keep, cols, axes, joint, active,
                             step, theta)
        it += used
        if err < best_err:
            best_err = err
            best[:, :] = q
    q[:, :] = best
    fk_from(0, q, seg, base_q, P, W)
    return best_err, it
