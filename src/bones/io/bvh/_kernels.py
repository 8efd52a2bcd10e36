"""Numba kernels of the BVH reader: the MOTION number scanner and Euler channels to quaternions
(each joint's track keys written where the Track keeps them, checked and sign-aligned).

Imported on first use by :mod:`bones.io.bvh.numtext` and :mod:`bones.io.bvh.channels`, and only
for work above their size thresholds (small files never load Numba).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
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
    row_n = 0  # values of the current row, stored into row_counts when it ends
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
            if in_row and nrows <= cap_rows:
                row_counts[nrows - 1] = row_n
            in_row = False
            continue
        start = i
        neg = False
        if c == 43 or c == 45:
            neg = c == 45
            i += 1
        # The common case first: at most 18 digits in all (they fit int64 exactly), read
        # without counting; longer mantissas are read again below, keeping 18 digits.
        mant = 0
        j = i
        while j < n and 48 <= buf[j] <= 57:
            mant = mant * 10 + (buf[j] - 48)
            j += 1
        digits = j - i
        exp10 = 0
        if j < n and buf[j] == 46:
            j += 1
            first = j
            while j < n and 48 <= buf[j] <= 57:
                mant = mant * 10 + (buf[j] - 48)
                j += 1
            exp10 = first - j
            digits -= exp10
        if digits <= 18:
            i = j
        else:
            mant = 0
            digits = 0
            significant = 0  # digits in mant, leading zeros not counted; 18 fit int64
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
            return _ended(nv, nrows, line, start, in_row, row_n, row_counts)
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
                return _ended(nv, nrows, line, start, in_row, row_n, row_counts)
            exp10 += -e if eneg else e
        if i < n and not (buf[i] == 32 or buf[i] == 9 or buf[i] == 10 or buf[i] == 13):
            return _ended(nv, nrows, line, start, in_row, row_n, row_counts)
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
                return _ended(nv, nrows, line, start, in_row, row_n, row_counts)
        if neg:
            v = -v
        if not in_row:
            if nrows < cap_rows:
                row_lines[nrows] = line
            nrows += 1
            in_row = True
            row_n = 0
        if nv < cap_values:
            values[nv] = v
        nv += 1
        row_n += 1
    return _ended(nv, nrows, line + 1, -1, in_row, row_n, row_counts)


@njit(cache=True, inline="always")
def _ended(nv, nrows, lines, bad, in_row, row_n, row_counts):
    """:func:`scan`'s result, with the value count of the row it stopped in stored."""
    if in_row and nrows <= row_counts.shape[0]:
        row_counts[nrows - 1] = row_n
    return nv, nrows, lines, bad


#: Joint-frames a thread converts at least, when the conversion runs in parallel.
MIN_KEYS_PER_THREAD = 1 << 15
#: Frames whose half-angle sines and cosines are computed together: one vectorised loop
#: over their rows of the MOTION block (contiguous), then the products.
_BLOCK = 64


@njit(cache=True)
def half_angle_sincos(degrees, sines, cosines):
    """sines / cosines (N,) of half of each angle of degrees (N,), any finite angle. The
    branch-free loop does every angle below SINCOS_DEGREES_MAX and vectorises; a second
    pass, only where some angle is larger, redoes those."""
    huge = 0
    for i in range(degrees.shape[0]):
        sines[i], cosines[i] = _scalar.sincos_degrees_reduced(0.5 * degrees[i])
        huge += not abs(degrees[i]) < _scalar.SINCOS_DEGREES_MAX
    if huge:
        for i in range(degrees.shape[0]):
            if not abs(degrees[i]) < _scalar.SINCOS_DEGREES_MAX:
                sines[i], cosines[i] = _scalar.sincos_degrees(0.5 * degrees[i])


@kernel_pair(MIN_KEYS_PER_THREAD)
def rotation_tracks(values, cols, axes, unit_slack, out):
    """Unit quaternions (R, F, 4) of R joints' rotation channels over F frames, each joint's
    keys one contiguous block as its Track keeps them (parallel over blocks of frames).

    values (F, C) C-contiguous: the MOTION numbers (degrees); cols / axes (R, 3) each
    joint's rotation columns and axes (0 x, 1 y, 2 z) in CHANNELS order, -1 padded. The
    channels compose intrinsically, q = q_a0 ⊗ q_a1 ⊗ q_a2. A key whose length (summed in
    component order) is more than `unit_slack` from 1 is divided by it.
    """
    frames, width = values.shape
    flat = values.reshape(-1)
    for block in prange((frames + _BLOCK - 1) // _BLOCK):
        start = block * _BLOCK
        stop = min(frames, start + _BLOCK)
        lo = start * width
        n = (stop - start) * width
        sines = np.empty(n)
        cosines = np.empty(n)
        half_angle_sincos(flat[lo:lo + n], sines, cosines)
        for f in range(start, stop):
            row = (f - start) * width
            for r in range(cols.shape[0]):
                q = (1.0, 0.0, 0.0, 0.0)
                for k in range(3):
                    c = cols[r, k]
                    if c < 0:
                        break
                    s = sines[row + c]
                    a = axes[r, k]
                    q = _scalar.mul(q, (cosines[row + c], s if a == 0 else 0.0,
                                        s if a == 1 else 0.0, s if a == 2 else 0.0))
                w, x, y, z = q
                length = math.sqrt(w * w + x * x + y * y + z * z)
                if abs(length - 1.0) > unit_slack:
                    w, x, y, z = w / length, x / length, y / length, z / length
                out[r, f, 0] = w
                out[r, f, 1] = x
                out[r, f, 2] = y
                out[r, f, 3] = z


@njit(cache=True)
def any_flip(keys):
    """Whether some key of keys (R, F, 4) points away from the one before it (a negative
    4D dot product, summed in component order)."""
    for r in range(keys.shape[0]):
        for f in range(1, keys.shape[1]):
            if keys[r, f, 0] * keys[r, f - 1, 0] + keys[r, f, 1] * keys[r, f - 1, 1] \
                    + keys[r, f, 2] * keys[r, f - 1, 2] + keys[r, f, 3] * keys[r, f - 1, 3] < 0.0:
                return True
    return False


@njit(cache=True)
def sign_aligned(keys, out):
    """out (R, F, 4): unit keys (R, F, 4) with each key flipped to lie within 90 degrees of
    the one before it (as :func:`bones.anim.track.unit_aligned` aligns them)."""
    for r in range(keys.shape[0]):
        sign = 1.0
        for f in range(keys.shape[1]):
            if f > 0 and keys[r, f, 0] * keys[r, f - 1, 0] + keys[r, f, 1] * keys[r, f - 1, 1] \
                    + keys[r, f, 2] * keys[r, f - 1, 2] + keys[r, f, 3] * keys[r, f - 1, 3] < 0.0:
                sign = -sign
            for k in range(4):
                out[r, f, k] = sign * keys[r, f, k]
