"""Numba kernels of the BVH reader: the MOTION number scanner and Euler channels to quaternions.

Imported on first use by :mod:`bones.io.bvh.numtext` and :mod:`bones.io.bvh.channels`, and only
for work above their size thresholds (small files never load Numba).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bones.math import _scalar

#: Powers of ten a double holds exactly, for the scanner's fast path.
POW10 = np.array([10.0 ** k for k in range(23)])


@njit(cache=True)
def scan(buf, pow10, values, row_counts, row_lines):
    """Parse `buf` (uint8) into `values`; per non-blank line its value count and line index.

    Values are float()'s to a few units in the last place (not always correctly rounded).
    Values beyond ``values.size`` and rows beyond ``row_counts.size`` are counted and checked
    but not stored, so the caller sizes the arrays to what it can use. Returns
    (n_values, n_rows, n_lines, bad): bad is the byte offset of the first token that is not a
    finite decimal number (``[+-]digits[.digits][e[+-]digits]`` or ``[+-].digits...``), or
    -1. Lines end at LF, CR LF or CR; spaces and tabs separate values.
    """
    n = buf.shape[0]
    cap_values = values.shape[0]
    cap_rows = row_counts.shape[0]
    i = 0
    nv = 0
    nrows = 0
    line = 0
    in_row = False
    while i < n:
        c = buf[i]
        if c == 32 or c == 9:
            i += 1
            continue
        if c == 10 or c == 13:
            if c == 13 and i + 1 < n and buf[i + 1] == 10:
                i += 1
            i += 1
            line += 1
            in_row = False
            continue
        start = i
        neg = False
        if c == 43 or c == 45:
            neg = c == 45
            i += 1
        mant = 0
        digits = 0
        significant = 0  # digits in mant, leading zeros not counted; at most 18 fit int64
        exp10 = 0
        while i < n and 48 <= buf[i] <= 57:
            if significant < 18:
                mant = mant * 10 + (buf[i] - 48)
                significant += mant != 0
            else:
                exp10 += 1
            digits += 1
            i += 1
        if i < n and buf[i] == 46:
            i += 1
            while i < n and 48 <= buf[i] <= 57:
                if significant < 18:
                    mant = mant * 10 + (buf[i] - 48)
                    significant += mant != 0
                    exp10 -= 1
                digits += 1
                i += 1
        if digits == 0:
            return nv, nrows, line, start
        if i < n and (buf[i] == 101 or buf[i] == 69):
            i += 1
            eneg = False
            if i < n and (buf[i] == 43 or buf[i] == 45):
                eneg = buf[i] == 45
                i += 1
            e = 0
            edigits = 0
            while i < n and 48 <= buf[i] <= 57:
                if e < 100000:
                    e = e * 10 + (buf[i] - 48)
                edigits += 1
                i += 1
            if edigits == 0:
                return nv, nrows, line, start
            exp10 += -e if eneg else e
        if i < n and not (buf[i] == 32 or buf[i] == 9 or buf[i] == 10 or buf[i] == 13):
            return nv, nrows, line, start
        v = float(mant)
        if -22 <= exp10 < 0:
            v = v / pow10[-exp10]
        elif 0 < exp10 <= 22:
            v = v * pow10[exp10]
        elif exp10 != 0 and mant != 0:  # zero stays zero (0e999 is not 0 * inf)
            # Two factors, so that 10**exp10 alone neither underflows nor overflows where
            # the value itself is a double (2.2250738585072014e-308: 10**-324 is 0).
            # Float exponents: Numba raises to an integer power by repeated squaring, which
            # loses several units in the last place; pow() with a float exponent does not.
            half = float(exp10 // 2)
            v = v * 10.0 ** half * 10.0 ** (exp10 - half)
            if v > 1.7976931348623157e308:
                return nv, nrows, line, start
        if neg:
            v = -v
        if not in_row:
            if nrows < cap_rows:
                row_counts[nrows] = 0
                row_lines[nrows] = line
            nrows += 1
            in_row = True
        if nv < cap_values:
            values[nv] = v
        nv += 1
        if nrows <= cap_rows:
            row_counts[nrows - 1] += 1
    return nv, nrows, line + 1, -1


@njit(cache=True)
def euler_to_quaternions(values, cols, axes, out):
    """Unit quaternions (F, R, 4) of R joints' rotation channels over F frames.

    values (F, C): the MOTION numbers (degrees); cols / axes (R, 3): each joint's rotation
    columns and axes (0 x, 1 y, 2 z) in CHANNELS order, -1 padded. The channels compose
    intrinsically, q = q_a0 ⊗ q_a1 ⊗ q_a2. out[f, r] is written for every frame and joint,
    frame by frame, so both arrays are walked in memory order.
    """
    frames = values.shape[0]
    half = math.pi / 360.0
    for f in range(frames):
        for r in range(cols.shape[0]):
            q = (1.0, 0.0, 0.0, 0.0)
            for k in range(3):
                c = cols[r, k]
                if c < 0:
                    break
                h = values[f, c] * half
                s = math.sin(h)
                a = axes[r, k]
                q = _scalar.mul(q, (math.cos(h), s if a == 0 else 0.0, s if a == 1 else 0.0,
                                    s if a == 2 else 0.0))
            out[f, r, 0] = q[0]
            out[f, r, 1] = q[1]
            out[f, r, 2] = q[2]
            out[f, r, 3] = q[3]
