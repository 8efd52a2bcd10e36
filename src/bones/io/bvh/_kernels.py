"""Numba kernels of the BVH reader: the MOTION number scanner (exact, resumable, also in
pieces on several threads) and Euler channels to quaternions (each joint's track keys
written where the Track keeps them, checked and sign-aligned).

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
#: Mantissas below this are doubles exactly (2**53).
_EXACT_MANTISSA = 1 << 53
#: Exponent digits beyond this magnitude no longer change whether a number is finite.
_EXPONENT_CAP = 1 << 40

#: :func:`scan` results: the block is read; the first bad token is at ``state[AT]``; the
#: batch of hard tokens is full; the token at ``state[AT]`` needs float() to say whether it
#: is finite (its magnitude is 1e308 or more, below 1e309).
DONE, BAD, FULL, CHECK = 0, 1, 2, 3
#: The scanner's state (int64 array of STATE_SIZE), kept between calls: the byte it is at,
#: values and rows seen, line, whether a row is open and its value count so far, the hard
#: tokens in the batch, and whether the token at AT was checked finite (1) by the caller.
AT, N_VALUES, N_ROWS, LINE, IN_ROW, ROW_VALUES, N_HARD, APPROVED = range(8)
STATE_SIZE = 8


@njit(cache=True)
def scan(buf, pow10, values, row_counts, row_lines, state, hard):
    """Parse the white-space separated decimal numbers of `buf` (uint8, its last byte a
    space, tab, CR or LF) into `values`, with each non-blank line's value count and line
    index in `row_counts` / `row_lines`, from where `state` (see :data:`AT`...) says and
    updating it. Returns DONE, BAD, FULL or CHECK.

    A number is ``[+-]digits[.digits][e[+-]digits]`` or ``[+-].digits[e...]``. One of at
    most 18 digits whose integer mantissa is below 2**53 and whose exponent is within
    +-22 is computed exactly (one correctly rounded product or quotient of two doubles,
    as Clinger's fast path: identical to float()). Zeros are zero. Any other finite one is
    a hard token: its value index, first byte and end byte go into the next column of
    `hard` (3, K) for the caller to convert with float(), and the scan stops with FULL
    when K are waiting. Values beyond ``values.size`` and rows beyond ``row_counts.size``
    are counted and checked but not stored. Lines end at LF, CR LF or CR.
    """
    n = buf.shape[0]
    cap_values = values.shape[0]
    cap_rows = row_counts.shape[0]
    cap_hard = hard.shape[1]
    i = state[AT]
    nv = state[N_VALUES]
    nrows = state[N_ROWS]
    line = state[LINE]
    in_row = state[IN_ROW] != 0
    row_n = state[ROW_VALUES]
    n_hard = state[N_HARD]
    approved = state[APPROVED] != 0
    status = DONE
    while i < n:
        c = buf[i]
        if c == 32 or c == 9:
            i += 1
            continue
        if c == 10 or c == 13:
            i += 1
            if c == 13 and i < n and buf[i] == 10:
                i += 1
            line += 1
            if in_row and nrows <= cap_rows:
                row_counts[nrows - 1] = row_n
            in_row = False
            continue
        start = i
        if c == 43 or c == 45:
            i += 1
        first_digit = i
        # Every token ends before the block's last byte (white space), so the loops below
        # stop inside the buffer without checking its end. The integer and fraction digits
        # have a loop each: one loop for both, or a helper for the loop, ran 35-60% slower.
        mant = 0
        c = buf[i]
        while 48 <= c <= 57:
            mant = mant * 10 + (c - 48)
            i += 1
            c = buf[i]
        digits = i - first_digit
        fraction = 0
        if c == 46:
            i += 1
            first = i
            c = buf[i]
            while 48 <= c <= 57:
                mant = mant * 10 + (c - 48)
                i += 1
                c = buf[i]
            fraction = i - first
            digits += fraction
        if digits == 0:
            status = BAD
            i = start
            break
        exp10 = -fraction
        if c == 101 or c == 69:
            i += 1
            c = buf[i]
            eneg = c == 45
            if c == 43 or c == 45:
                i += 1
                c = buf[i]
            if not 48 <= c <= 57:
                status = BAD
                i = start
                break
            e = 0
            while 48 <= c <= 57:
                if e < _EXPONENT_CAP:
                    e = e * 10 + (c - 48)
                i += 1
                c = buf[i]
            exp10 += -e if eneg else e
        if not (c == 32 or c == 9 or c == 10 or c == 13):
            status = BAD
            i = start
            break
        hard_token = False
        if digits <= 18 and mant < _EXACT_MANTISSA and -22 <= exp10 <= 22:
            v = float(mant)
            if exp10 < 0:
                v = v / pow10[-exp10]
            elif exp10 > 0:
                v = v * pow10[exp10]
        elif digits <= 18 and mant == 0:
            v = 0.0
        else:
            lead = _leading_exponent(buf, start, i)
            if lead == _ZERO:
                v = 0.0
            elif lead >= 309:
                status = BAD
                i = start
                break
            elif lead == 308 and not approved:
                status = CHECK
                i = start
                break
            else:
                hard_token = True
                v = 0.0
        approved = False
        if buf[start] == 45:
            v = -v
        if not in_row:
            if nrows < cap_rows:
                row_lines[nrows] = line
            nrows += 1
            in_row = True
            row_n = 0
        if nv < cap_values:
            values[nv] = v
            if hard_token:
                hard[0, n_hard] = nv
                hard[1, n_hard] = start
                hard[2, n_hard] = i
                n_hard += 1
        nv += 1
        row_n += 1
        if n_hard == cap_hard:
            status = FULL
            break
    if in_row and nrows <= cap_rows:
        row_counts[nrows - 1] = row_n
    state[AT] = i
    state[N_VALUES] = nv
    state[N_ROWS] = nrows
    state[LINE] = line
    state[IN_ROW] = 1 if in_row else 0
    state[ROW_VALUES] = row_n
    state[N_HARD] = n_hard
    state[APPROVED] = 1 if approved else 0
    return status


#: :func:`scan_split`'s status of a piece it could not place (more rows than the arrays
#: hold before it).
UNPLACED = -1


@njit(cache=True, parallel=True)
def scan_split(buf, pow10, bounds, width, values, row_counts, row_lines, states, hards,
               statuses):
    """:func:`scan` of the pieces ``buf[bounds[p]:bounds[p + 1]]`` (P pieces, each but the
    last ending with LF) in parallel, each from a fresh state, placed where it belongs if
    every line before it is a row of `width` values: its values from (LFs before it) *
    width, its rows from (LFs before it). states (P, STATE_SIZE), hards (P, 3, K) and
    statuses (P,) take each piece's results; a piece that cannot be placed gets UNPLACED.
    Returns the LFs before each piece and in all (P + 1,). The caller checks that each
    piece but the last ended with that many rows, values and lines, and nothing to convert:
    then the arrays hold what one :func:`scan` of the whole buffer gives.
    """
    pieces = bounds.shape[0] - 1
    line_feeds = np.zeros(pieces + 1, dtype=np.int64)
    for p in prange(pieces):
        count = 0
        for i in range(bounds[p], bounds[p + 1]):
            count += buf[i] == 10
        line_feeds[p + 1] = count
    for p in range(pieces):
        line_feeds[p + 1] += line_feeds[p]
    for p in prange(pieces):
        rows = line_feeds[p]
        states[p, LINE] = rows
        last = p == pieces - 1
        row_stop = row_counts.shape[0] if last else min(line_feeds[p + 1], row_counts.shape[0])
        value_stop = values.shape[0] if last else min(line_feeds[p + 1] * width,
                                                       values.shape[0])
        if rows > row_stop or rows * width > value_stop:
            statuses[p] = UNPLACED
            continue
        statuses[p] = scan(buf[bounds[p]:bounds[p + 1]], pow10,
                           values[rows * width:value_stop], row_counts[rows:row_stop],
                           row_lines[rows:row_stop], states[p], hards[p])
    return line_feeds


#: :func:`_leading_exponent` of a number whose digits are all zero.
_ZERO = -(1 << 62)


@njit(cache=True)
def _leading_exponent(buf, start, stop):
    """The power of ten of the first non-zero digit of the valid number ``buf[start:stop]``
    (2 for 123.4, -2 for 0.05), or _ZERO where every digit is zero."""
    i = start
    if buf[i] == 43 or buf[i] == 45:
        i += 1
    k = i
    while k < stop and 48 <= buf[k] <= 57:
        k += 1
    place = k - i - 1  # the power of ten of the digit at i
    lead = _ZERO
    while i < stop and buf[i] != 101 and buf[i] != 69:
        c = buf[i]
        if c == 46:
            i += 1
            continue
        if c != 48:
            lead = place
            break
        place -= 1
        i += 1
    if lead == _ZERO:
        return _ZERO
    while i < stop and buf[i] != 101 and buf[i] != 69:
        i += 1
    if i < stop:
        i += 1
        neg = buf[i] == 45
        if buf[i] == 43 or buf[i] == 45:
            i += 1
        e = 0
        while i < stop:
            if e < _EXPONENT_CAP:
                e = e * 10 + (buf[i] - 48)
            i += 1
        lead += -e if neg else e
    return lead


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
