"""Joint limits of a chain for the IK kernels (Numba): the bundle of limit arrays and the
projection of one local rotation onto its limit.

A limit acts on delta = rest⁻¹ · q, the turn away from the bone's rest rotation, split into
swing · twist about the limit axis: a hinge keeps only the twist, clamped into [lo, hi]; a
ball-and-socket clamps the twist into [lo, hi] and the swing's angle to at most `swing`.
Angles are clamped by :func:`bones.math._scalar.clamp_angle` (the nearest allowed angle modulo
a full turn), the rule the editor's arrow keys use too. 2D bones are hinges about +z with an
identity rest, so their [lo, hi] is the local angle's.
"""

from __future__ import annotations

import math

from numba import njit

from bones.ik._bundles import BALL, HINGE, NONE, Limits  # noqa: F401  (BALL: for the kernels)
from bones.math import _scalar as qv


@njit(cache=True)
def unpack(packed):
    """The :class:`~bones.ik._bundles.Limits` of a chain from its packed array
    (:func:`~bones.ik._bundles.pack_limits`), as views of its columns."""
    return Limits(packed[:, 0], packed[:, 1:4], packed[:, 4], packed[:, 5], packed[:, 6],
                  packed[:, 7:11])


@njit(cache=True)
def twist_angle(delta, axis):
    """The angle in [-pi, pi) of the twist of `delta` about the unit `axis` (0 where delta is a
    half turn about an axis perpendicular to it)."""
    p = qv.dot((delta[1], delta[2], delta[3]), axis)
    if abs(p) < 1e-15 and abs(delta[0]) < 1e-15:
        return 0.0
    return qv.wrap(2.0 * math.atan2(p, delta[0]))


@njit(cache=True)
def axis_of(lim, k):
    return (lim.axis[k, 0], lim.axis[k, 1], lim.axis[k, 2])


@njit(cache=True)
def rest_of(lim, k):
    return (lim.rest[k, 0], lim.rest[k, 1], lim.rest[k, 2], lim.rest[k, 3])


@njit(cache=True)
def hinge_angle(q, lim, k):
    """Bone k's turn from rest about its limit axis, radians in [-pi, pi)."""
    return twist_angle(qv.mul(qv.conj(rest_of(lim, k)), q), axis_of(lim, k))


@njit(cache=True)
def project(q, lim, k):
    """The rotation nearest the unit quaternion q (a tuple) that bone k's limit allows, in the
    sense of the module docstring."""
    kind = lim.kind[k]
    if kind == NONE:
        return q
    rest = rest_of(lim, k)
    axis = axis_of(lim, k)
    delta = qv.mul(qv.conj(rest), q)
    raw = twist_angle(delta, axis)
    clamped = qv.clamp_angle(raw, lim.lo[k], lim.hi[k])
    p = qv.dot((delta[1], delta[2], delta[3]), axis)
    if clamped == raw and p * p + delta[0] * delta[0] > 1e-24:
        # within the range: the twist is delta's part about the axis (no sine or cosine)
        twist = qv.normalized((delta[0], p * axis[0], p * axis[1], p * axis[2]))
    else:
        twist = qv.axis_angle(axis, clamped)
    if kind == HINGE:
        return qv.normalized(qv.mul(rest, twist))
    sw = qv.mul(delta, qv.conj(qv.axis_angle(axis, raw)))
    if sw[0] < 0.0:
        sw = (-sw[0], -sw[1], -sw[2], -sw[3])
    s = qv.norm((sw[1], sw[2], sw[3]))
    angle = 2.0 * math.atan2(s, sw[0])
    swing = lim.swing[k]
    if angle > swing and s > 1e-15:
        f = math.sin(0.5 * swing) / s
        sw = (math.cos(0.5 * swing), sw[1] * f, sw[2] * f, sw[3] * f)
    return qv.normalized(qv.mul(rest, qv.mul(sw, twist)))
