"""Numba kernel of the pairwise pose blend on flat rows (see :mod:`bones.anim.blend`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def lerp_rows(a, b, w, rot0, rot1, quat, out):
    """out[n] = a[n] + (b[n] - a[n]) w[n] per column, rotations the short way.

    a, b, w float64 of shape (N, F) or (1, F) (one row for all), w also (N, 1) or (1, 1)
    (one weight for all columns); out (N, F), which may be a or b itself (each column is
    read before it is written). Columns rot0..rot1 hold rotations: 2D angles
    (quat False),
    wrapped to the short difference, or quaternions (quat True) in groups of 4 blended by
    nlerp on the short arc with the weight of the group's first column. Weight 0 keeps a,
    weight 1 gives b, equal values stay as they are.
    """
    n_rows, n_cols = out.shape
    for n in range(n_rows):
        ra = n if a.shape[0] > 1 else 0
        rb = n if b.shape[0] > 1 else 0
        rw = n if w.shape[0] > 1 else 0
        wc = 1 if w.shape[1] > 1 else 0
        # the columns before and after the rotations, each a branch-free loop
        for lo, hi in ((0, rot0), (rot1, n_cols)):
            for f in range(lo, hi):
                x, y, t = a[ra, f], b[rb, f], w[rw, f * wc]
                out[n, f] = x if (t == 0.0 or x == y) else (y if t == 1.0 else x + (y - x) * t)
        if not quat:
            for f in range(rot0, rot1):
                x, y, t = a[ra, f], b[rb, f], w[rw, f * wc]
                if t == 0.0 or x == y:
                    out[n, f] = x
                elif t == 1.0:
                    out[n, f] = y
                else:
                    d = y - x
                    if d < -math.pi or d >= math.pi:  # the short way round
                        d = (d + math.pi) % TWO_PI - math.pi
                    out[n, f] = x + d * t
            continue
        for g in range(rot0, rot1, 4):
            t = w[rw, g * wc]
            same = (a[ra, g] == b[rb, g] and a[ra, g + 1] == b[rb, g + 1]
                    and a[ra, g + 2] == b[rb, g + 2] and a[ra, g + 3] == b[rb, g + 3])
            if t == 0.0 or same:
                for c in range(4):
                    out[n, g + c] = a[ra, g + c]
                continue
            if t == 1.0:
                for c in range(4):
                    out[n, g + c] = b[rb, g + c]
                continue
            dot = 0.0
            for c in range(4):
                dot += a[ra, g + c] * b[rb, g + c]
            sign = -1.0 if dot < 0.0 else 1.0
            norm = 0.0
            for c in range(4):
                v = a[ra, g + c] + (sign * b[rb, g + c] - a[ra, g + c]) * t
                out[n, g + c] = v
                norm += v * v
            inv = 1.0 / math.sqrt(norm)
            for c in range(4):
                out[n, g + c] *= inv


@njit(cache=True)
def lerp_row(a, b, w, rot0, rot1, quat, out):
    """:func:`lerp_rows` of one row a (F,) toward b (F,) by one weight w into out (F,)."""
    weights = np.empty((1, 1))
    weights[0, 0] = w
    lerp_rows(a.reshape((1, -1)), b.reshape((1, -1)), weights, rot0, rot1, quat,
              out.reshape((1, -1)))
