"""Scalar rotation and vector maths for every Numba kernel: one home, inlined by Numba.

Quaternions are (w, x, y, z) tuples of floats, vectors (x, y, z) tuples and 3×3 matrices
tuples of three rows, so kernels allocate nothing in their inner loops. ``mul(a, b)`` rotates
by b first, then a. :mod:`bones.math.quaternion` and :mod:`bones.math.rotation2d` are the
batched NumPy API over the same formulas (tests/test_math.py checks that they agree).
"""

from __future__ import annotations

import math

from bones._threads import configure_numba

configure_numba()   # before any kernel starts Numba's threading layer

from numba import njit  # noqa: E402

_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
_RADIANS_PER_DEGREE = math.pi / 180.0
# Taylor coefficients (-1)^k / (2k+1)! of sin, k = 1..9: the series to x^19 is within
# 3e-16 of sin on [0, pi/2].
_S1, _S2, _S3, _S4, _S5, _S6, _S7, _S8, _S9 = (
    (-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 10))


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
    """q divided by its length (one division, four multiplications)."""
    inv = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] * inv, q[1] * inv, q[2] * inv, q[3] * inv)


@njit(cache=True)
def unit(q):
    """q scaled to unit length without a square root where it is within 1e-6 of it (one
    Newton step of 1 / sqrt: |result|² is 1 within 1e-12, the direction exact), else
    :func:`normalized`. For quaternions kept unit up to rounding."""
    n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    if abs(n2 - 1.0) < 1e-6:
        f = 1.5 - 0.5 * n2
        return (q[0] * f, q[1] * f, q[2] * f, q[3] * f)
    return normalized(q)


@njit(cache=True)
def rotate(q, v):
    """The vector v rotated by the unit quaternion q (in the inputs' float type: float32
    stays float32)."""
    w, x, y, z = q
    tx = y * v[2] - z * v[1]
    ty = z * v[0] - x * v[2]
    tz = x * v[1] - y * v[0]
    tx += tx
    ty += ty
    tz += tz
    return (v[0] + w * tx + y * tz - z * ty,
            v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx)


@njit(cache=True)
def axis_angle(axis, angle):
    """The turn by `angle` radians about the unit vector `axis`."""
    s = math.sin(0.5 * angle)
    return (math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s)


@njit(cache=True, inline="always")
def row3(a, i):
    """The 3-vector a[i, :3] of a 2D array, as a tuple."""
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(cache=True, inline="always")
def vec3(a, i, j, c=0):
    """The 3-vector a[i, j, c:c + 3] of a 3D array, as a tuple."""
    return (a[i, j, c], a[i, j, c + 1], a[i, j, c + 2])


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
    nab = na * nb
    d = dot(a, b)
    if d < (-1.0 + 1e-12) * nab:
        p = perpendicular(a)
        return (0.0, p[0], p[1], p[2])
    # (|a| |b| + a·b, a × b) is the half turn's quaternion times 2 |a| |b| cos(half angle)
    c = cross(a, b)
    return normalized((nab + d, c[0], c[1], c[2]))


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


@njit(cache=True)
def qdot(a, b):
    """The 4D dot product of two quaternions (cosine of half the angle between them)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]


@njit(cache=True)
def aligned(reference, q):
    """q, or -q where that is nearer `reference` (the same rotation, the short way round)."""
    if qdot(reference, q) < 0.0:
        return (-q[0], -q[1], -q[2], -q[3])
    return q


@njit(cache=True)
def nlerp(a, b, t):
    """Normalised linear interpolation from a to b, the short way, at fraction t."""
    b = aligned(a, b)
    return normalized((a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t,
                       a[2] + (b[2] - a[2]) * t, a[3] + (b[3] - a[3]) * t))


@njit(cache=True)
def slerp(a, b, t):
    """Spherical linear interpolation from a to b (short way round) at fraction t: constant
    angular speed; nlerp where the two rotations nearly coincide."""
    b = aligned(a, b)
    d = min(qdot(a, b), 1.0)
    theta = math.acos(d)
    s = math.sin(theta)
    if s < 1e-9:
        wa = 1.0 - t
        wb = t
    else:
        wa = math.sin((1.0 - t) * theta) / s
        wb = math.sin(t * theta) / s
    return normalized((wa * a[0] + wb * b[0], wa * a[1] + wb * b[1],
                       wa * a[2] + wb * b[2], wa * a[3] + wb * b[3]))


@njit(cache=True)
def to_matrix(q):
    """The rotation matrix of a unit quaternion, as three rows."""
    w, x, y, z = q
    return ((1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
            (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
            (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)))


@njit(cache=True)
def from_matrix(r):
    """The unit quaternion (w >= 0) of a rotation matrix given as three rows, by the
    largest-diagonal branch (Shepperd's method), stable for every rotation."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        q = (1.0 + trace, r21 - r12, r02 - r20, r10 - r01)
    elif r00 >= r11 and r00 >= r22:
        q = (r21 - r12, 1.0 + r00 - r11 - r22, r01 + r10, r02 + r20)
    elif r11 >= r22:
        q = (r02 - r20, r01 + r10, 1.0 - r00 + r11 - r22, r12 + r21)
    else:
        q = (r10 - r01, r02 + r20, r12 + r21, 1.0 - r00 - r11 + r22)
    q = normalized(q)
    if q[0] < 0.0:
        return (-q[0], -q[1], -q[2], -q[3])
    return q


@njit(cache=True)
def mat_vec(m, v):
    """The 3×3 matrix m (three rows) times the vector v."""
    return (m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2])


@njit(cache=True)
def mat_mul(a, b):
    """The product of two 3×3 matrices given as three rows each."""
    return ((a[0][0] * b[0][0] + a[0][1] * b[1][0] + a[0][2] * b[2][0],
             a[0][0] * b[0][1] + a[0][1] * b[1][1] + a[0][2] * b[2][1],
             a[0][0] * b[0][2] + a[0][1] * b[1][2] + a[0][2] * b[2][2]),
            (a[1][0] * b[0][0] + a[1][1] * b[1][0] + a[1][2] * b[2][0],
             a[1][0] * b[0][1] + a[1][1] * b[1][1] + a[1][2] * b[2][1],
             a[1][0] * b[0][2] + a[1][1] * b[1][2] + a[1][2] * b[2][2]),
            (a[2][0] * b[0][0] + a[2][1] * b[1][0] + a[2][2] * b[2][0],
             a[2][0] * b[0][1] + a[2][1] * b[1][1] + a[2][2] * b[2][1],
             a[2][0] * b[0][2] + a[2][1] * b[1][2] + a[2][2] * b[2][2]))


@njit(cache=True)
def scaled_columns(m, s):
    """The 3×3 matrix m (three rows) times diag(s): column c scaled by s[c]."""
    return ((m[0][0] * s[0], m[0][1] * s[1], m[0][2] * s[2]),
            (m[1][0] * s[0], m[1][1] * s[1], m[1][2] * s[2]),
            (m[2][0] * s[0], m[2][1] * s[1], m[2][2] * s[2]))


@njit(cache=True)
def clamp(x, lo, hi):
    """x limited to [lo, hi]."""
    return min(max(x, lo), hi)


@njit(cache=True, inline="always")
def sin_quarter(x):
    """sin x for x in [0, pi/2] (the arcs of a short-way slerp) by its Taylor series to x^19,
    within 3e-16; branch-free, so that loops over it vectorise."""
    z = x * x
    return x * (1.0 + z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (
        _S5 + z * (_S6 + z * (_S7 + z * (_S8 + z * _S9)))))))))


#: Angles (degrees) below which :func:`sincos_degrees_reduced` holds: deg - 90 k is exact.
SINCOS_DEGREES_MAX = 1e15


@njit(cache=True, inline="always")
def sincos_degrees_reduced(deg):
    """(sin, cos) of an angle in degrees for |deg| < :data:`SINCOS_DEGREES_MAX`, within 5e-16
    of math.sin / math.cos of its radians; branch-free, so that loops over it vectorise.

    The angle is reduced to [-45, 45] degrees exactly (deg - 90 k has no rounding error), so
    large angles lose nothing to the rounding of pi and whole quarter turns give exact 0 and
    ±1; sin and cos of the reduced angle t come from :func:`sin_quarter`, the cosine as
    1 - 2 sin²(t/2).
    """
    k = math.floor(deg * (1.0 / 90.0) + 0.5)
    t = (deg - k * 90.0) * _RADIANS_PER_DEGREE
    s = sin_quarter(t)
    h = sin_quarter(0.5 * t)
    c = 1.0 - 2.0 * h * h  # cos t, exactly 1 at t = 0
    quarter = k - 4.0 * math.floor(k * 0.25)  # 0, 1, 2 or 3
    odd = (quarter == 1.0) | (quarter == 3.0)
    sin_out = c if odd else s
    cos_out = s if odd else c
    return (-sin_out if quarter >= 2.0 else sin_out,
            -cos_out if (quarter == 1.0) | (quarter == 2.0) else cos_out)


@njit(cache=True, inline="always")
def sincos_degrees(deg):
    """(sin, cos) of an angle in degrees, any angle: :func:`sincos_degrees_reduced`, of the
    angle modulo 360 from :data:`SINCOS_DEGREES_MAX` on (exact there: such doubles are
    whole multiples of 1/8); NaN for inf and NaN."""
    if not abs(deg) < SINCOS_DEGREES_MAX:
        if not math.isfinite(deg):
            return math.nan, math.nan
        deg = deg % 360.0
    return sincos_degrees_reduced(deg)


@njit(cache=True, inline="always")
def slerp_weights(f, theta, inv_sin):
    """(wa, wb) of slerp by f between unit quaternions theta radians apart (as 4-vectors,
    theta in [0, pi/2] on the short arc) with inv_sin = 1 / sin(theta): sin((1-f) theta) /
    sin(theta) and sin(f theta) / sin(theta); (1 - f, f) where the keys are equal
    (inv_sin 0). Arcs outside [0, pi/2] (f outside [0, 1]) take math.sin."""
    if inv_sin == 0.0:
        return 1.0 - f, f
    a, b = (1.0 - f) * theta, f * theta
    if 0.0 <= a <= _HALF_PI and 0.0 <= b <= _HALF_PI:
        return sin_quarter(a) * inv_sin, sin_quarter(b) * inv_sin
    return math.sin(a) * inv_sin, math.sin(b) * inv_sin
