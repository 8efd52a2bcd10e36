"""Projection of one local rotation onto its joint limit, for the IK kernels (Numba).

A limit acts on delta = rest⁻¹ · q, the turn away from the bone's rest rotation, split into
swing · twist about the limit axis: a hinge keeps only the twist, clamped into [lo, hi]; a
ball-and-socket clamps the twist into [lo, hi] and the swing's angle to at most `swing`.
2D bones are hinges about +z with an identity rest, so their [lo, hi] is the local angle's.
"""

from __future__ import annotations

import math

from numba import njit

from bones.math import _scalar as qv

NONE, HINGE, BALL = 0, 1, 2


@njit(cache=True)
def twist_angle(delta, axis):
    """The angle in [-pi, pi) of the twist of `delta` about the unit `axis` (0 where delta is a
    half turn about an axis perpendicular to it)."""
    p = qv.dot((delta[1], delta[2], delta[3]), axis)
    if abs(p) < 1e-15 and abs(delta[0]) < 1e-15:
        return 0.0
    return qv.wrap(2.0 * math.atan2(p, delta[0]))


@njit(cache=True)
def project(q, kind, axis, lo, hi, swing, rest):
    """The rotation nearest q that `kind` (NONE, HINGE, BALL) allows, in the sense above.

    q, rest: unit quaternions (tuples); axis: unit 3-vector; lo, hi, swing: radians.
    """
    if kind == NONE:
        return q
    delta = qv.mul(qv.conj(rest), q)
    theta = qv.clamp_angle(twist_angle(delta, axis), lo, hi)
    twist = qv.axis_angle(axis, theta)
    if kind == HINGE:
        return qv.normalized(qv.mul(rest, twist))
    raw_twist = qv.axis_angle(axis, twist_angle(delta, axis))
    sw = qv.mul(delta, qv.conj(raw_twist))
    if sw[0] < 0.0:
        sw = (-sw[0], -sw[1], -sw[2], -sw[3])
    s = qv.norm((sw[1], sw[2], sw[3]))
    angle = 2.0 * math.atan2(s, sw[0])
    if angle > swing and s > 1e-15:
        k = math.sin(0.5 * swing) / s
        sw = (math.cos(0.5 * swing), sw[1] * k, sw[2] * k, sw[3] * k)
    return qv.normalized(qv.mul(rest, qv.mul(sw, twist)))
