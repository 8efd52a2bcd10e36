"""One pass over a block of white-space separated decimal numbers, in a Numba kernel.

Used for BVH's MOTION block: the whole block is read into one flat float64 array together
with the number of values on every non-blank line, so the caller checks the row lengths and
reshapes with NumPy instead of touching values one at a time in Python.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

_POW10 = np.array([10.0 ** k for k in range(23)])


@njit(cache=True)
def _scan(buf, pow10, values, row_counts, row_lines):
    """Parse `buf` (uint8) into `values`; per non-blank line its value count and line index.

    Values are float()'s to a few units in the last place (not always correctly rounded).
    Returns (n_values, n_rows, n_lines, bad): bad is the byte offset of the first token that
    is not a decimal number (``[+-]digits[.digits][e[+-]digits]`` or ``[+-].digits...``), or
    -1. Lines end at LF, CR LF or CR; spaces and tabs separate values.
    """
    n = buf.shape[0]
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
            row_counts[nrows] = 0
            row_lines[nrows] = line
            nrows += 1
            in_row = True
        values[nv] = v
        nv += 1
        row_counts[nrows - 1] += 1
    return nv, nrows, line + 1, -1


def scan_numbers(block: bytes | memoryview) -> tuple[NDArray[np.float64], NDArray[np.int64],
                                                     NDArray[np.int64], int, int]:
    """All numbers in `block`, in order, with the layout of the lines that hold them.

    Returns (values (N,), row_counts (R,), row_lines (R,), bad, bad_line): row_counts[r]
    values sit on the r-th non-blank line, which is line row_lines[r] (0-based) of the block;
    bad is the byte offset of the first token that is not a finite decimal number, or -1,
    and bad_line its 0-based line (values then holds what came before it). Memory is
    bounded by the block's size, never by a count the file declares.
    """
    buf = np.frombuffer(block, dtype=np.uint8)
    cap_values = buf.size // 2 + 1
    cap_rows = int(np.count_nonzero((buf == 10) | (buf == 13))) + 1
    values = np.empty(cap_values)
    row_counts = np.empty(cap_rows, dtype=np.int64)
    row_lines = np.empty(cap_rows, dtype=np.int64)
    nv, nrows, line, bad = _scan(buf, _POW10, values, row_counts, row_lines)
    return values[:nv], row_counts[:nrows], row_lines[:nrows], int(bad), int(line)
