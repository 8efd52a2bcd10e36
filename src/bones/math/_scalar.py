"""Scalar rotation and vector maths for every Numba kernel: one home, inlined by Numba.

Quaternions are (w, x, y, z) tuples of floats and vectors (x, y, z) tuples, so the solvers
allocate nothing in their inner loops. ``mul(a, b)`` rotates by b first, then a.
"""

from __future__ import annotations

import math

from numba import njit

_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def mul(a, b):
    """Hamilton product a ⊗ b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@njit(cache=True)
def conj(q):
    return (q[0], -q[1], -q[2], -q[3])


@njit(cache=True)
def normalized(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


@njit(cache=True)
def rotate(q, v):
    """The vector v rotated by the unit quaternion q."""
    w, x, y, z = q
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty,
            v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx)


@njit(cache=True)
def axis_angle(axis, angle):
    """The turn by `angle` radians about the unit vector `axis`."""
    s = math.sin(0.5 * angle)
    return (math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s)


@njit(cache=True)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def scaled(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@njit(cache=True)
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True)
def perpendicular(a):
    """A unit vector perpendicular to `a`, the one nearest +z where it can be (so that a
    planar (x, y) vector gets the plane's normal), else nearest +x."""
    n = norm(a)
    ref = (0.0, 0.0, 1.0) if abs(a[2]) < 0.9 * n else (1.0, 0.0, 0.0)
    d = dot(ref, a) / (n * n)
    p = sub(ref, scaled(a, d))
    return scaled(p, 1.0 / norm(p))


@njit(cache=True)
def arc(a, b):
    """The shortest turn taking the direction of a to the direction of b (identity where either
    is zero; a half turn about :func:`perpendicular` where they are opposite)."""
    na = norm(a)
    nb = norm(b)
    if na < 1e-300 or nb < 1e-300:
        return (1.0, 0.0, 0.0, 0.0)
    c = cross(a, b)
    d = dot(a, b) / (na * nb)
    if d < -1.0 + 1e-12:
        p = perpendicular(a)
        return (0.0, p[0], p[1], p[2])
    w = 1.0 + d
    inv = 1.0 / (na * nb)
    return normalized((w, c[0] * inv, c[1] * inv, c[2] * inv))


@njit(cache=True)
def wrap(angle):
    """The angle wrapped into [-pi, pi)."""
    return (angle + math.pi) % _TWO_PI - math.pi


@njit(cache=True)
def clamp_angle(angle, lo, hi):
    """The angle (radians, any turn) moved to the nearest angle of [lo, hi] modulo a full turn;
    unchanged where the range spans a full turn or more (then every angle is allowed)."""
    if not hi - lo < _TWO_PI:
        return angle
    mid = 0.5 * (lo + hi)
    a = mid + wrap(angle - mid)
    return min(max(a, lo), hi)
