"""Numba kernels that sample packed key tracks (see :mod:`bones.anim.packed`), alone, for one
character with its forward kinematics, and for crowds with a blend (their forward kinematics
runs after, in :meth:`bones.anim.ClipBank.world`).

Imported on first use (never by ``import bones.anim``). Every array is C-contiguous. The
packed clips arrive as two blobs, ``ints`` (int64) and ``floats`` (float64), whose first
entries are the offsets of the arrays they hold (see :data:`bones.anim.packed.INT_ARRAYS`
and :data:`bones.anim.packed.FLOAT_ARRAYS`); :func:`_int_views` and :func:`_float_views` cut
them apart again, so a call passes a handful of arrays however many the layout holds (each
array argument costs about 0.1 µs to pass from Python).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from bones.anim._blend_kernels import lerp_rows
from bones.anim.curves import (
    BEZIER,
    EXPO_IN,
    EXPO_IN_OUT,
    EXPO_OUT,
    LINEAR,
    SINE_IN,
    SINE_IN_OUT,
    SINE_OUT,
    SMOOTH,
    STEP,
)
from bones.anim.packed import BEZIER_ROWS, HERMITE_ROWS, LINEAR_ROWS, SLERP, VECTOR
from bones.math._scalar import sin_quarter, slerp_weights
from bones.pose import _kernels as _fk

# The pose package's forward kinematics (serial: one character needs no threads).
fk2d_serial, fk3d_serial = _fk.fk2d_serial, _fk.fk3d_serial

_BLOCK = 64  # rows per thread task
_EXPO_SCALE = 1.0 / 1023.0


# ----------------------------------------------------------------- scalar curves
@njit(cache=True, error_model="numpy", inline="always")
def _expo_in(u):
    return (2.0 ** (10.0 * u) - 1.0) * _EXPO_SCALE


@njit(cache=True, error_model="numpy", inline="always")
def _hermite_basis(u):
    """The cubic Hermite basis (h00, h10, h01, h11) at normalised time u: a segment's value
    is h00 p0 + h10 m0 + h01 p1 + h11 m1 for end values p and tangents m per unit u."""
    u2 = u * u
    u3 = u2 * u
    return 2.0 * u3 - 3.0 * u2 + 1.0, u3 - 2.0 * u2 + u, -2.0 * u3 + 3.0 * u2, u3 - u2


@njit(cache=True, error_model="numpy", inline="always")
def _bezier_coefficients(cx1, cx2):
    """(A, B, C) of a normalised cubic Bézier's x(s) = A s³ + B s² + C s whose inner control
    points have x coordinates cx1 and cx2."""
    return 1.0 + 3.0 * cx1 - 3.0 * cx2, 3.0 * cx2 - 6.0 * cx1, 3.0 * cx1


@njit(cache=True, error_model="numpy", inline="always")
def _bezier_solve(u, cx1, cy1, cx2, cy2, lo, hi, s):
    """y(s) of the normalised cubic Bézier where x(s) = u, 0 < u < 1, from s inside the
    bracket [lo, hi] of the root: Halley steps on the polynomial x(s) = A s³ + B s² + C s,
    kept inside the bracket (bisection otherwise), until |x(s) - u| < 1e-15 or the step is
    under 1e-14."""
    a, b, c = _bezier_coefficients(cx1, cx2)
    for _ in range(60):
        x = ((a * s + b) * s + c) * s - u
        if abs(x) < 1e-15:
            break
        if x > 0.0:
            hi = s
        else:
            lo = s
        dx = (3.0 * a * s + 2.0 * b) * s + c
        den = dx * dx - 0.5 * x * (6.0 * a * s + 2.0 * b)
        nxt = s - x * dx / den if dx > 1e-12 and den > 1e-300 else 0.5 * (lo + hi)
        if abs(nxt - s) < 1e-14:
            s = nxt
            break
        if nxt <= lo or nxt >= hi:
            nxt = 0.5 * (lo + hi)
        s = nxt
    return ((1.0 + 3.0 * cy1 - 3.0 * cy2) * s + 3.0 * cy2 - 6.0 * cy1) * s * s + 3.0 * cy1 * s


@njit(cache=True, error_model="numpy")
def bezier_weight(u, cx1, cy1, cx2, cy2):
    """y(s) of the normalised cubic Bézier where x(s) = u: :func:`_bezier_solve` from s = u
    in the bracket [0, 1]."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return _bezier_solve(u, cx1, cy1, cx2, cy2, 0.0, 1.0, u)


@njit(cache=True, error_model="numpy", inline="always")
def bezier_weight_tabled(u, cx1, cy1, cx2, cy2, table, t0, steps):
    """:func:`bezier_weight` from the segment's table of s at u = k / steps (table[t0 ..
    t0 + steps], see :func:`bones.anim.packed.bezier_table`): the
    bracket of u's table step and a start interpolated in it, so the solve takes two or
    three steps instead of eight or more."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    x = u * steps
    k = min(int(x), steps - 1)
    lo = table[t0 + k]
    hi = table[t0 + k + 1]
    s = lo + (hi - lo) * (x - k)
    return _bezier_solve(u, cx1, cy1, cx2, cy2, max(lo - 1e-12, 0.0), min(hi + 1e-12, 1.0),
                         s)


@njit(cache=True, error_model="numpy")
def ease_weight(code, u, cx1, cy1, cx2, cy2):
    """The weight w(u) of an easing curve (every code but smooth/hermite), u in [0, 1]; the
    formulas of :mod:`bones.anim.curves`."""
    if code == STEP:
        return 0.0
    if code == LINEAR:
        return u
    if code == SINE_IN:
        return 1.0 - math.cos(0.5 * math.pi * u)
    if code == SINE_OUT:
        return math.sin(0.5 * math.pi * u)
    if code == SINE_IN_OUT:
        return 0.5 * (1.0 - math.cos(math.pi * u))
    if code == EXPO_IN:
        return _expo_in(u)
    if code == EXPO_OUT:
        return 1.0 - _expo_in(1.0 - u)
    if code == EXPO_IN_OUT:
        if u < 0.5:
            return 0.5 * _expo_in(2.0 * u)
        return 1.0 - 0.5 * _expo_in(2.0 - 2.0 * u)
    if code == BEZIER:
        return bezier_weight(u, cx1, cy1, cx2, cy2)
    return u


@njit(cache=True, error_model="numpy", inline="always")
def local_time(t, duration, wrap, reverse):
    """Clip-local seconds of play time t: wrap 0 clamp, 1 loop, 2 pingpong (the rule of
    :func:`bones.anim.clip.local_time`, one time)."""
    if duration <= 0.0:
        return duration if reverse else 0.0
    if wrap == 0:
        local = min(max(t, 0.0), duration)
    elif wrap == 1:
        local = t % duration
    else:
        m = t % (2.0 * duration)
        local = 2.0 * duration - m if m > duration else m
    return duration - local if reverse else local


# ----------------------------------------------------------------- packed layout
_NI = 20  # int arrays in the blob; their offsets are ints[0 .. _NI], the float arrays'
_FO = _NI + 1  # offsets follow at ints[_FO .. _FO + 11]


@njit(cache=True, error_model="numpy", inline="always")
def _int_views(ints):
    """The int arrays of the blob, in the order of packed.INT_ARRAYS."""
    return (ints[ints[0]:ints[1]], ints[ints[1]:ints[2]], ints[ints[2]:ints[3]],
            ints[ints[3]:ints[4]], ints[ints[4]:ints[5]], ints[ints[5]:ints[6]],
            ints[ints[6]:ints[7]], ints[ints[7]:ints[8]], ints[ints[8]:ints[9]],
            ints[ints[9]:ints[10]], ints[ints[10]:ints[11]], ints[ints[11]:ints[12]],
            ints[ints[12]:ints[13]], ints[ints[13]:ints[14]], ints[ints[14]:ints[15]],
            ints[ints[15]:ints[16]], ints[ints[16]:ints[17]], ints[ints[17]:ints[18]],
            ints[ints[18]:ints[19]], ints[ints[19]:ints[20]])


@njit(cache=True, error_model="numpy", inline="always")
def _float_views(ints, floats):
    """The float arrays of the blob, in the order of packed.FLOAT_ARRAYS."""
    o = ints[_FO:_FO + 12]
    return (floats[o[0]:o[1]], floats[o[1]:o[2]], floats[o[2]:o[3]], floats[o[3]:o[4]],
            floats[o[4]:o[5]], floats[o[5]:o[6]], floats[o[6]:o[7]], floats[o[7]:o[8]],
            floats[o[8]:o[9]], floats[o[9]:o[10]], floats[o[10]:o[11]])


@njit(cache=True, error_model="numpy", inline="always")
def _key_row(n, g, i, u, soa0, soa_c0, soa_q0, soa_vals, comp_dst, comp_stride, run_c,
             run_g0, quat_dst, quat_stride, normalise, scratch, out):
    """An all-linear time group on segment i at normalised time u, from its key rows (see
    :class:`bones.anim.packed.PackedClips`), straight into the pose: component k goes to
    out[comp_dst[k] + n comp_stride[k]], in runs of components that lie side by side in
    both the row and the pose (run_c: each run's first component, group g's runs from
    run_g0[g]; see :func:`_runs`), each run one loop the compiler vectorises; quaternion r's
    four to out[quat_dst[r] + n quat_stride[r] + c]. The quaternions are interpolated by one
    branch-free slerp (equal keys and nlerp carry a tiny arc whose weights are 1 - u and u;
    normalise: the group has nlerp quaternions) over the group's R quaternions at once into
    scratch (>= 4 R), a loop over contiguous columns of the key rows that the compiler
    vectorises (see :func:`_slerp_rows`), then scattered into the pose."""
    c_lo, c_hi = soa_c0[g], soa_c0[g + 1]
    q_lo, q_hi = soa_q0[g], soa_q0[g + 1]
    nv = c_hi - c_lo
    nr = q_hi - q_lo
    q = nv + 6 * nr
    a = soa0[g] + i * q  # the key row of the segment's start; b = a + q its end
    b = a + q
    for k in range(run_g0[g], run_g0[g + 1]):
        first, end = run_c[k], run_c[k + 1]
        d = comp_dst[first] + n * comp_stride[first]
        m = end - first
        sa, sb = a + first - c_lo, b + first - c_lo
        _lerp_run(soa_vals[sa: sa + m], soa_vals[sb: sb + m], u, out[d: d + m])
    if nr == 0:
        return
    qa, qb = a + nv, b + nv
    _slerp_rows(soa_vals[qa: qa + 6 * nr], soa_vals[qb: qb + 4 * nr], u, nr, normalise,
                scratch)
    for r in range(nr):
        tgt = quat_dst[q_lo + r] + n * quat_stride[q_lo + r]
        out[tgt] = scratch[r]
        out[tgt + 1] = scratch[nr + r]
        out[tgt + 2] = scratch[2 * nr + r]
        out[tgt + 3] = scratch[3 * nr + r]


@njit(cache=True, error_model="numpy", inline="always")
def _lerp_run(a, b, u, out):
    """out = a + (b - a) u, elementwise over equal-length 1D slices (a loop over slices, not
    offsets into larger arrays, is one the compiler vectorises)."""
    for c in range(out.shape[0]):
        out[c] = a[c] + (b[c] - a[c]) * u


@njit(cache=True, error_model="numpy", inline="always")
def _slerp_rows(ra, rb, u, nr, normalise, scratch):
    """The nr quaternions of a key row pair at normalised time u into scratch (w (nr) | x |
    y | z): ra the start row's quaternion columns (w, x, y, z, θ, 1/sin θ; nr each), rb
    the end row's (w, x, y, z); one branch-free slerp (equal keys and nlerp carry a tiny arc
    whose weights are 1 - u and u), divided by its length where `normalise` (a group with
    nlerp tracks): slerp between unit keys is unit to rounding already."""
    v = 1.0 - u
    aw, ax, ay, az = ra[:nr], ra[nr: 2 * nr], ra[2 * nr: 3 * nr], ra[3 * nr: 4 * nr]
    theta, isin = ra[4 * nr: 5 * nr], ra[5 * nr: 6 * nr]
    bw, bx, by, bz = rb[:nr], rb[nr: 2 * nr], rb[2 * nr: 3 * nr], rb[3 * nr: 4 * nr]
    ow, ox = scratch[:nr], scratch[nr: 2 * nr]
    oy, oz = scratch[2 * nr: 3 * nr], scratch[3 * nr: 4 * nr]
    for r in range(nr):
        wa = sin_quarter(v * theta[r]) * isin[r]
        wb = sin_quarter(u * theta[r]) * isin[r]
        q0 = wa * aw[r] + wb * bw[r]
        q1 = wa * ax[r] + wb * bx[r]
        q2 = wa * ay[r] + wb * by[r]
        q3 = wa * az[r] + wb * bz[r]
        inv = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3) if normalise else 1.0
        ow[r] = q0 * inv
        ox[r] = q1 * inv
        oy[r] = q2 * inv
        oz[r] = q3 * inv


@njit(cache=True, error_model="numpy", inline="always")
def _hermite_row(n, g, i, u, soa0, soa_c0, soa_vals, comp_dst, comp_stride, run_c, run_g0,
                 out):
    """A time group of Hermite key rows (smooth, hermite and linear segments of vector
    tracks; see :class:`bones.anim.packed.PackedClips`) on segment i at normalised time u,
    straight into the pose by runs as :func:`_key_row`."""
    c_lo = soa_c0[g]
    nv = soa_c0[g + 1] - c_lo
    a = soa0[g] + i * 3 * nv
    b = a + 3 * nv
    h00, h10, h01, h11 = _hermite_basis(u)
    for k in range(run_g0[g], run_g0[g + 1]):
        first, end = run_c[k], run_c[k + 1]
        d = comp_dst[first] + n * comp_stride[first]
        m = end - first
        sa, sb = a + first - c_lo, b + first - c_lo
        va, vb = soa_vals[sa: sa + m], soa_vals[sb: sb + m]
        ma, mb = soa_vals[sa + nv: sa + nv + m], soa_vals[sa + 2 * nv: sa + 2 * nv + m]
        dst = out[d: d + m]
        for c in range(m):
            dst[c] = h00 * va[c] + h10 * ma[c] + h01 * vb[c] + h11 * mb[c]


@njit(cache=True, error_model="numpy", inline="always")
def _bezier_row(n, g, i, u, soa0, soa_c0, soa_vals, comp_dst, comp_stride, run_c, run_g0,
                steps, scratch, out):
    """A time group of Bézier key rows (monotone Bézier and linear segments of vector tracks;
    see :class:`bones.anim.packed.PackedClips`) on segment i at normalised time u.

    Every component's curve is solved at once, a loop the compiler vectorises: from the
    start its table gives (u's table step is the same for all), two Halley steps kept
    inside the step's bracket; the few whose |x(s) - u| is still over 1e-15 (a curve whose
    slope vanishes there) finish by :func:`_bezier_solve`. The weights y(s) go to scratch
    (>= 2 V), the values into the pose by runs as :func:`_key_row`."""
    c_lo = soa_c0[g]
    nv = soa_c0[g + 1] - c_lo
    a = soa0[g] + i * (6 + steps) * nv
    b = a + (6 + steps) * nv
    x = u * steps
    step = min(int(x), steps - 1)
    frac = x - step
    t0 = a + (5 + step) * nv  # the table's column at the step's start; t0 + nv its end
    cx1s, cy1s = soa_vals[a + nv: a + 2 * nv], soa_vals[a + 2 * nv: a + 3 * nv]
    cx2s, cy2s = soa_vals[a + 3 * nv: a + 4 * nv], soa_vals[a + 4 * nv: a + 5 * nv]
    los, his = soa_vals[t0: t0 + nv], soa_vals[t0 + nv: t0 + 2 * nv]
    weight, miss = scratch[:nv], scratch[nv: 2 * nv]
    for c in range(nv):
        cx1 = cx1s[c]
        cx2 = cx2s[c]
        lo = los[c]
        hi = his[c]
        ca, cb, cc = _bezier_coefficients(cx1, cx2)
        s = lo + (hi - lo) * frac
        for _ in range(2):
            fx = ((ca * s + cb) * s + cc) * s - u
            dx = (3.0 * ca * s + 2.0 * cb) * s + cc
            ddx = 6.0 * ca * s + 2.0 * cb
            s = min(max(s - fx * dx / max(dx * dx - 0.5 * fx * ddx, 1e-300), lo), hi)
        cy1 = cy1s[c]
        cy2 = cy2s[c]
        weight[c] = (((1.0 + 3.0 * cy1 - 3.0 * cy2) * s + 3.0 * cy2 - 6.0 * cy1) * s
                     + 3.0 * cy1) * s
        miss[c] = abs(((ca * s + cb) * s + cc) * s - u)
    for c in range(nv):
        if miss[c] > 1e-15 and u > 0.0:
            lo = los[c]
            hi = his[c]
            weight[c] = _bezier_solve(u, cx1s[c], cy1s[c], cx2s[c], cy2s[c],
                                      max(lo - 1e-12, 0.0), min(hi + 1e-12, 1.0),
                                      lo + (hi - lo) * frac)
    for k in range(run_g0[g], run_g0[g + 1]):
        first, end = run_c[k], run_c[k + 1]
        d = comp_dst[first] + n * comp_stride[first]
        m = end - first
        sa, sb, w = a + first - c_lo, b + first - c_lo, first - c_lo
        va, vb, f = soa_vals[sa: sa + m], soa_vals[sb: sb + m], weight[w: w + m]
        dst = out[d: d + m]
        for c in range(m):
            dst[c] = va[c] + (vb[c] - va[c]) * f[c]


@njit(cache=True, error_model="numpy", inline="always")
def _segment(t, key_t, k0, count, step, i):
    """The segment i with key_t[k0+i] <= t < key_t[k0+i+1], for key_t[k0] < t <
    key_t[k0+count-1]: first the cached segment i (or the next one, for times that move
    forward), else by division for evenly spaced keys (step = 1 / spacing > 0), else by
    bisection. Every route gives the same segment."""
    last = count - 2
    if 0 <= i <= last and key_t[k0 + i] <= t:
        if t < key_t[k0 + i + 1]:
            return i
        if i < last and t < key_t[k0 + i + 2]:
            return i + 1
    if step > 0.0:
        i = min(max(int((t - key_t[k0]) * step), 0), last)
        while i > 0 and key_t[k0 + i] > t:
            i -= 1
        while i < last and key_t[k0 + i + 1] <= t:
            i += 1
        return i
    i = 0
    top = count - 1
    while top - i > 1:
        mid = (i + top) >> 1
        if key_t[k0 + mid] <= t:
            i = mid
        else:
            top = mid
    return i


@njit(cache=True, error_model="numpy")
def _rows(lo, hi, clip_ids, times, clip_group0, key0, group_track0, seg0, val0, width, kind,
          seg_code, soa0, soa_kind, soa_c0, soa_q0, comp_dst, comp_stride, run_c, run_g0,
          quat_dst, quat_stride, group_nlerp, seg_tab, key_t, inv_step, seg_bez, bez_tab, steps,
          vals, tan_in, tan_out, seg_theta, seg_isin, soa_vals, rest, fill, tbase, tstride,
          cursor, scratch, out):
    """Rows lo..hi-1: every track of clip clip_ids[n] at clip-local time times[n], written
    for row n (component c of track tr at out[tbase[tr] + n tstride[tr] + c]); the packed
    arrays of :class:`bones.anim.packed.PackedClips` one by one (so the compiler sees each
    as an argument: measurably faster than views out of a tuple). cursor (G,) holds each
    time group's last segment (-1: none yet) and is updated; comp_dst, comp_stride, run_c,
    run_g0, quat_dst and quat_stride: where the key rows' components and quaternions go,
    group_nlerp (G,): the key-row groups with nlerp quaternions, scratch: room for 4
    numbers per key-row quaternion and 2 per key-row component (see :func:`_key_row`,
    :func:`_hermite_row`, :func:`_bezier_row`). fill: the setup pose's
    runs written first for each row, see :func:`_fill_row`."""
    for n in range(lo, hi):
        _fill_row(n, times.shape[0], rest, fill, out)
        t = times[n]
        clip = clip_ids[n]
        for g in range(clip_group0[clip], clip_group0[clip + 1]):
            k0 = key0[g]
            count = key0[g + 1] - k0
            # hold: the key whose values hold (before the first key or after the last),
            # else -1 and the segment i with key_t[k0+i] <= t < key_t[k0+i+1].
            hold, i, u, h = -1, 0, 0.0, 0.0
            if count == 1 or t <= key_t[k0]:
                hold = 0
            elif t >= key_t[k0 + count - 1]:
                hold = count - 1
            else:
                i = _segment(t, key_t, k0, count, inv_step[g], cursor[g])
                cursor[g] = i
                t0 = key_t[k0 + i]
                h = key_t[k0 + i + 1] - t0
                u = (t - t0) / h
                rows = soa_kind[g]
                if rows == LINEAR_ROWS:
                    _key_row(n, g, i, u, soa0, soa_c0, soa_q0, soa_vals, comp_dst,
                             comp_stride, run_c, run_g0, quat_dst, quat_stride,
                             group_nlerp[g], scratch, out)
                    continue
                if rows == HERMITE_ROWS:
                    _hermite_row(n, g, i, u, soa0, soa_c0, soa_vals, comp_dst, comp_stride,
                                 run_c, run_g0, out)
                    continue
                if rows == BEZIER_ROWS:
                    _bezier_row(n, g, i, u, soa0, soa_c0, soa_vals, comp_dst, comp_stride,
                                run_c, run_g0, steps, scratch, out)
                    continue
            _group(n, g, hold, i, u, h, group_track0, seg0, val0, width, kind, seg_code,
                   seg_tab, seg_bez, bez_tab, steps, vals, tan_in, tan_out, seg_theta, seg_isin,
                   tbase, tstride, out)


@njit(cache=True, error_model="numpy", inline="always")
def _runs(soa_c0, comp_dst, comp_stride):
    """Runs of key-row components that land side by side in the pose: run_c (runs + 1,) each
    run's first component (and the end), run_g0 (G+1,) each time group's runs."""
    groups = soa_c0.shape[0] - 1
    run_c = np.empty(comp_dst.shape[0] + 1, dtype=np.int64)
    run_g0 = np.empty(groups + 1, dtype=np.int64)
    runs = 0
    for g in range(groups):
        run_g0[g] = runs
        for k in range(soa_c0[g], soa_c0[g + 1]):
            if (k == soa_c0[g] or comp_dst[k] != comp_dst[k - 1] + 1
                    or comp_stride[k] != comp_stride[k - 1]):
                run_c[runs] = k
                runs += 1
    run_g0[groups] = runs
    run_c[runs] = comp_dst.shape[0]
    return run_c, run_g0


@njit(cache=True, error_model="numpy", inline="always")
def _run_rows(lo, hi, clip_ids, times, ints, floats, tbase, tstride, fill, cursor, out):
    """:func:`_rows` over the blobs' arrays, with the key rows' destinations for this
    (tbase, tstride)."""
    iv, fv = _int_views(ints), _float_views(ints, floats)
    soa_c0, soa_track, soa_c, soa_quat = iv[13], iv[15], iv[16], iv[17]
    comp_dst = np.empty(soa_track.shape[0], dtype=np.int64)
    comp_stride = np.empty(soa_track.shape[0], dtype=np.int64)
    for k in range(soa_track.shape[0]):
        comp_dst[k] = tbase[soa_track[k]] + soa_c[k]
        comp_stride[k] = tstride[soa_track[k]]
    run_c, run_g0 = _runs(soa_c0, comp_dst, comp_stride)
    quat_dst = np.empty(soa_quat.shape[0], dtype=np.int64)
    quat_stride = np.empty(soa_quat.shape[0], dtype=np.int64)
    for k in range(soa_quat.shape[0]):
        quat_dst[k] = tbase[soa_quat[k]]
        quat_stride[k] = tstride[soa_quat[k]]
    # the key-row groups with nlerp quaternions (their rows' results need normalising)
    soa_q0, kind = iv[14], iv[6]
    group_nlerp = np.zeros(soa_q0.shape[0] - 1, dtype=np.bool_)
    for g in range(soa_q0.shape[0] - 1):
        for k in range(soa_q0[g], soa_q0[g + 1]):
            if kind[soa_quat[k]] != SLERP:
                group_nlerp[g] = True
    _rows(lo, hi, clip_ids, times, iv[0], iv[1], iv[2], iv[3], iv[4], iv[5], iv[6], iv[7],
          iv[12], iv[19], soa_c0, iv[14], comp_dst, comp_stride, run_c, run_g0, quat_dst,
          quat_stride, group_nlerp, iv[18], fv[0], fv[1], fv[2], fv[10], iv[8][2], fv[3],
          fv[4], fv[5], fv[6], fv[7], fv[9], fv[8], fill, tbase, tstride, cursor,
          np.empty(max(4 * soa_quat.shape[0], 2 * soa_track.shape[0]) + 1), out)


@njit(cache=True, error_model="numpy", inline="always")
def _group(n, g, hold, i, u, h, group_track0, seg0, val0, width, kind, seg_code, seg_tab,
           seg_bez, bez_tab, steps, vals, tan_in, tan_out, seg_theta, seg_isin, tbase,
           tstride, out):
    """The tracks of time group g for row n, one at a time, any curve: holding key `hold`
    (>= 0), or on segment i at normalised time u of a segment h seconds long; Bézier
    segments with a table (seg_tab >= 0, into bez_tab, `steps` steps) solve from it."""
    # The weight of the last eased segment, reused by the next track of the group with the
    # same curve (a bone's channels usually share one).
    memo_code, memo_f = -1, 0.0
    memo_b0, memo_b1, memo_b2, memo_b3 = 0.0, 0.0, 0.0, 0.0
    # the cubic Hermite basis at u (for smooth and hermite segments)
    h00, h10, h01, h11 = _hermite_basis(u)
    h10 *= h
    h11 *= h
    for tr in range(group_track0[g], group_track0[g + 1]):
        w = width[tr]
        tgt = tbase[tr] + n * tstride[tr]
        if hold >= 0:
            src = val0[tr] + hold * w
            for c in range(w):
                out[tgt + c] = vals[src + c]
            continue
        a = val0[tr] + i * w
        b = a + w
        s0 = seg0[tr] + i
        code = seg_code[s0]
        mode = kind[tr]
        if code >= SMOOTH:  # SMOOTH and HERMITE: cubic Hermite with tangents
            norm = 0.0
            for c in range(w):
                v = (h00 * vals[a + c] + h10 * tan_out[a + c] + h01 * vals[b + c]
                     + h11 * tan_in[b + c])
                out[tgt + c] = v
                norm += v * v
            if mode != VECTOR:
                inv = 1.0 / math.sqrt(norm)
                for c in range(w):
                    out[tgt + c] *= inv
            continue
        if code == LINEAR:
            f = u
        elif code == STEP:
            f = 0.0
        else:
            b0 = seg_bez[4 * s0]
            b1 = seg_bez[4 * s0 + 1]
            b2 = seg_bez[4 * s0 + 2]
            b3 = seg_bez[4 * s0 + 3]
            if not (code == memo_code and (code != BEZIER or (
                    b0 == memo_b0 and b1 == memo_b1 and b2 == memo_b2
                    and b3 == memo_b3))):
                memo_code = code
                if code == BEZIER and seg_tab[s0] >= 0:
                    memo_f = bezier_weight_tabled(u, b0, b1, b2, b3, bez_tab, seg_tab[s0],
                                                  steps)
                else:
                    memo_f = ease_weight(code, u, b0, b1, b2, b3)
                memo_b0, memo_b1, memo_b2, memo_b3 = b0, b1, b2, b3
            f = memo_f
        if mode == VECTOR:
            for c in range(w):
                out[tgt + c] = vals[a + c] + (vals[b + c] - vals[a + c]) * f
            continue
        dot = (vals[a] * vals[b] + vals[a + 1] * vals[b + 1] + vals[a + 2] * vals[b + 2]
               + vals[a + 3] * vals[b + 3])
        sign = -1.0 if dot < 0.0 else 1.0
        if mode == SLERP:
            wa, wb = slerp_weights(f, seg_theta[s0], seg_isin[s0])
        else:
            wa, wb = 1.0 - f, f
        wb *= sign
        q0 = wa * vals[a] + wb * vals[b]
        q1 = wa * vals[a + 1] + wb * vals[b + 1]
        q2 = wa * vals[a + 2] + wb * vals[b + 2]
        q3 = wa * vals[a + 3] + wb * vals[b + 3]
        inv = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        out[tgt] = q0 * inv
        out[tgt + 1] = q1 * inv
        out[tgt + 2] = q2 * inv
        out[tgt + 3] = q3 * inv


#: No setup-pose runs to write (the fill of a call that samples every channel itself).
_NO_FILL = np.zeros((0, 5), dtype=np.int64)


@njit(cache=True, error_model="numpy", inline="always")
def _fill_row(n, rows, rest, fill, out):
    """Row n of `rows` poses: the setup pose's runs of columns that the tracks do not write,
    fill (R, 5) int64 per run: (block, stride, column, first, count), rest[first: first +
    count] to out[block rows + n stride + column ...] (block: the run's field's first
    number per pose in a field-major buffer, 0 for flat rows)."""
    for k in range(fill.shape[0]):
        d = fill[k, 0] * rows + n * fill[k, 1] + fill[k, 2]
        m = fill[k, 4]
        _copy_run(rest[fill[k, 3]: fill[k, 3] + m], out[d: d + m])


@njit(cache=True, error_model="numpy", inline="always")
def _copy_run(src, dst):
    for c in range(dst.shape[0]):
        dst[c] = src[c]


@njit(cache=True, error_model="numpy", inline="always")
def _fill(buf, row0, rest, n):
    """Rows 0..n-1 of buf (flat, F per row from row0) set to the setup pose `rest` (F,)."""
    f = rest.shape[0]
    for r in range(n):
        for c in range(f):
            buf[row0 + r * f + c] = rest[c]


# ----------------------------------------------------------------- entry points
@njit(cache=True, error_model="numpy")
def sample(clip_ids, times, ints, floats, tbase, tstride, fill, cursor, out):
    """Write every track of clip clip_ids[n] at clip-local time times[n] into out.

    clip_ids/times (N,); ints/floats the packed blobs; out a 1D buffer of N poses:
    component c of track tr at time n lives at out[tbase[tr] + n tstride[tr] + c] (so one
    kernel writes row-major flat poses or field-major Pose arrays). fill (R, 5) int64: the
    runs of the setup pose written into each pose first (see :func:`_fill_row`; none where
    out already holds them). cursor (G,) int64: each time group's segment cache, -1 where
    unknown; kept between calls by a caller whose times move forward.
    """
    _run_rows(0, times.shape[0], clip_ids, times, ints, floats, tbase, tstride, fill, cursor,
              out)


@njit(cache=True, error_model="numpy", parallel=True)
def sample_parallel(clip_ids, times, ints, floats, tbase, tstride, fill, cursor, out):
    """:func:`sample` with blocks of rows spread over Numba's threads, each block with its own
    copy of the cursor."""
    n = times.shape[0]
    blocks = (n + _BLOCK - 1) // _BLOCK
    for k in prange(blocks):
        _run_rows(k * _BLOCK, min(n, (k + 1) * _BLOCK), clip_ids, times, ints, floats, tbase,
                  tstride, fill, cursor.copy(), out)


@njit(cache=True, error_model="numpy", inline="always")
def _world(ints, buf, world):
    """Forward kinematics of the one flat pose buf (F,) into world (1, J, D+1, D+1), by the
    pose package's serial kernel (in 2D with the pose's shear where the packed clips carry
    shear, ``meta[3]``)."""
    iv = _int_views(ints)
    meta, parents, bits = iv[8], iv[9], iv[10]
    j, d = meta[0], meta[1]
    e = j * d  # translation and scale widths
    r = j * (1 if d == 2 else 4)  # rotation width
    # C-contiguous copies (a few numbers): views cut out of buf and reshaped here break the
    # kernel once it is loaded from Numba's cache (a crash where a fresh compile works)
    translation = np.ascontiguousarray(buf[:e]).reshape((1, j, d))
    scale = np.ascontiguousarray(buf[e + r: 2 * e + r]).reshape((1, j, d))
    length = np.ascontiguousarray(buf[2 * e + r: 2 * e + r + j]).reshape((1, j))
    if d == 2:
        angle = np.ascontiguousarray(buf[e: e + r]).reshape((1, j))
        first = 2 * e + r + j
        if meta[3]:
            shear = np.ascontiguousarray(buf[first: first + 2 * j]).reshape((1, j, 2))
        else:
            shear = np.empty((0, j, 2))
        fk2d_serial(angle, shear, translation, scale, length, parents, bits, world)
    else:
        quat = np.ascontiguousarray(buf[e: e + r]).reshape((1, j, 4))
        fk3d_serial(quat, translation, scale, length, parents, bits, world)


@njit(cache=True, error_model="numpy")
def sample_one(t, wrap, reverse, duration, ints, floats, cursor, base, buf, world,
               with_world):
    """One character at play time t seconds: the clip (clip 0 of the blobs) sampled into buf
    (F,), the flat pose, over `base` (F,) (the setup pose, or the pose below for a mixer:
    the columns the clip does not key keep base's values), and with_world its world
    matrices into world (1, J, D+1, D+1).

    wrap 0 clamp, 1 loop, 2 pingpong; reverse plays backwards; duration seconds. cursor as
    in :func:`sample`.
    """
    iv = _int_views(ints)
    target = iv[11]
    for c in range(base.shape[0]):
        buf[c] = base[c]
    times = np.empty(1)
    times[0] = local_time(t, duration, wrap, reverse)
    _run_rows(0, 1, np.zeros(1, dtype=np.int64), times, ints, floats, target, target,
              _NO_FILL, cursor, buf)
    if with_world:
        _world(ints, buf, world)


#: What :func:`crowd` returns for its inputs: fine, a play time that is not finite, a weight
#: that is negative or not finite, a character whose weights are all 0, a clip index outside
#: the bank.
CROWD_OK, CROWD_BAD_TIME, CROWD_BAD_WEIGHT, CROWD_ZERO_WEIGHTS, CROWD_BAD_CLIP = 0, 1, 2, 3, 4


@njit(cache=True, error_model="numpy")
def crowd_checks(clip_ids, play_times, weights, n_bank):
    """:data:`CROWD_OK` or the first problem (:data:`CROWD_BAD_TIME` ...) of crowd inputs
    (N, L)."""
    n_chars, n_clips = clip_ids.shape
    for c in range(n_chars):
        total = 0.0
        for m in range(n_clips):
            if not math.isfinite(play_times[c, m]):
                return CROWD_BAD_TIME
            w = weights[c, m]
            if not (math.isfinite(w) and w >= 0.0):
                return CROWD_BAD_WEIGHT
            if clip_ids[c, m] < 0 or clip_ids[c, m] >= n_bank:
                return CROWD_BAD_CLIP
            total += w
        if not total > 0.0:
            return CROWD_ZERO_WEIGHTS
    return CROWD_OK


@njit(cache=True, error_model="numpy")
def crowd(clip_ids, play_times, weights, durations, wrap, ints, floats, pose_buf):
    """N characters each blending L clips: clip_ids/play_times/weights (N, L), weights
    normalised per character by running sums (as :func:`bones.anim.blend.blend_many_flat`:
    pose k is blended in by w_k / (w_0 + ... + w_k), by the pairwise rule of
    :func:`bones.anim._blend_kernels.lerp_rows`). play_times in seconds, mapped into each
    clip's durations[clip] seconds by wrap (0 clamp, 1 loop, 2 pingpong).

    Returns :func:`crowd_checks` of the inputs (:data:`CROWD_OK`, or the problem, in which
    case nothing is written). pose_buf (N F,): the result as field-major Pose blocks
    (translation (N, J, D), rotation, scale, length, and shear in 2D).
    """
    status = crowd_checks(clip_ids, play_times, weights, durations.shape[0])
    if status != CROWD_OK:
        return status
    n_chars, n_clips = clip_ids.shape
    iv, fv = _int_views(ints), _float_views(ints, floats)
    rest, target, width, meta = fv[8], iv[11], iv[5], iv[8]
    j, d = meta[0], meta[1]
    r = 1 if d == 2 else 4
    jd, jr = j * d, j * r
    f = rest.shape[0]
    # only the flat columns that some clip keys are sampled and blended (the others are the
    # setup pose in every character): `keyed` of them in flat order, so that the rotation
    # columns stay side by side and each quaternion whole; place[col] their index, or -1
    place = np.full(f, -1, dtype=np.int64)
    for tr in range(target.shape[0]):
        for c in range(width[tr]):
            place[target[tr] + c] = 0
    keyed, rot0, rot1 = 0, 0, 0
    for col in range(f):
        if place[col] >= 0:
            place[col] = keyed
            keyed += 1
        if col == jd - 1:
            rot0 = keyed
        if col == jd + jr - 1:
            rot1 = keyed
    cols = np.empty(keyed, dtype=np.int64)
    for col in range(f):
        if place[col] >= 0:
            cols[place[col]] = col
    # every (clip slot, character) sample as a row of the keyed columns, slot-major so that
    # each slot's rows are one contiguous block, then each character's blend
    n_rows = n_chars * n_clips
    ids = np.empty(n_rows, dtype=np.int64)
    times = np.empty(n_rows)
    for m in range(n_clips):
        for c in range(n_chars):
            clip = clip_ids[c, m]
            ids[m * n_chars + c] = clip
            times[m * n_chars + c] = local_time(play_times[c, m], durations[clip], wrap, False)
    rows = np.empty((n_rows, keyed))
    flat_rows = rows.reshape(-1)
    _fill(flat_rows, 0, rest[cols], n_rows)
    tbase = np.empty(target.shape[0], dtype=np.int64)
    for tr in range(target.shape[0]):
        tbase[tr] = place[target[tr]]
    _run_rows(0, n_rows, ids, times, ints, floats, tbase,
              np.full(target.shape[0], keyed, dtype=np.int64), _NO_FILL,
              np.full(iv[1].shape[0] - 1, -1, dtype=np.int64), flat_rows)
    # the running blend, one slot at a time over all characters, in place in slot 0's
    # block: pose m enters by w_m / (w_0 + ... + w_m)
    res = rows[:n_chars]
    total = weights[:, 0].copy()
    frac = np.empty((n_chars, 1))
    for m in range(1, n_clips):
        for c in range(n_chars):
            total[c] += weights[c, m]
            frac[c, 0] = weights[c, m] / total[c] if total[c] > 0.0 else 0.0
        lerp_rows(res, rows[m * n_chars: (m + 1) * n_chars], frac, rot0, rot1, d == 3, res)
    # field-major: translation (N, J, D), rotation (N, J, R), scale, length, shear (N, J, 2)
    # in 2D, each field's row in runs of columns that are all keyed (from res) or all not
    # (the setup pose)
    jh = 2 * j if d == 2 else 0
    block0 = (0, jd * n_chars, (jd + jr) * n_chars, (2 * jd + jr) * n_chars,
              (2 * jd + jr + j) * n_chars)
    col0 = (0, jd, jd + jr, 2 * jd + jr, 2 * jd + jr + j)
    widths = (jd, jr, jd, j, jh)
    runs = np.empty((f, 4), dtype=np.int64)  # (field, first column in it, count, keyed index)
    n_runs = 0
    for k in range(5):
        for c in range(widths[k]):
            at = place[col0[k] + c]
            if (c > 0 and (at < 0) == (runs[n_runs - 1, 3] < 0)
                    and (at < 0 or at == runs[n_runs - 1, 3] + runs[n_runs - 1, 2])):
                runs[n_runs - 1, 2] += 1
                continue
            runs[n_runs, 0], runs[n_runs, 1], runs[n_runs, 2], runs[n_runs, 3] = k, c, 1, at
            n_runs += 1
    for n in range(n_chars):
        row = res[n]
        for q in range(n_runs):
            k, c, m, at = runs[q, 0], runs[q, 1], runs[q, 2], runs[q, 3]
            dst = block0[k] + n * widths[k] + c
            src = rest[col0[k] + c: col0[k] + c + m] if at < 0 else row[at: at + m]
            _copy_run(src, pose_buf[dst: dst + m])
    return CROWD_OK
