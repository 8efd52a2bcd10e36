"""Numba kernel of :class:`bones.anim.slot_tracks.SlotTimelines`: every colour track of a
clip sampled at one time, written into the slots' colours.

Imported on first use. It calls :func:`bones.anim._kernels.ease_weight` (the curve
formulas of :mod:`bones.anim.curves`); after changing that kernel, delete the cached
``*.nbi``/``*.nbc`` files of this module so that it is compiled again.
"""

from __future__ import annotations

from numba import njit

from bones.anim._kernels import ease_weight


@njit(cache=True, error_model="numpy")
def sample_colors(t, times, start, count, values, code, bezier, color_dst, dark_dst,
                  colors, dark):
    """Sample T colour tracks at time t seconds.

    times (N,) every track's key times, track i's at start[i] : start[i] + count[i];
    values (N, 4) each key's numbers (padded); code (N,) the curve of the segment each key
    starts, bezier (N, 4, 4) its control points per component. color_dst / dark_dst
    (T, 4): the flat index in colors (S * 4,) / dark (S * 3,) each component is written
    to, -1 where it is not. Before its first key a track gives its first key's numbers,
    from its last key on its last key's.
    """
    for i in range(start.shape[0]):
        k0 = start[i]
        n = count[i]
        lo, hi = 0, n          # lo: the number of keys at or before t
        while lo < hi:
            mid = (lo + hi) >> 1
            if times[k0 + mid] <= t:
                lo = mid + 1
            else:
                hi = mid
        a = k0 + max(lo - 1, 0)
        held = lo == 0 or lo >= n
        u = 0.0
        if not held:
            u = (t - times[a]) / (times[a + 1] - times[a])
        for c in range(4):
            value = values[a, c]
            if not held:
                w = ease_weight(code[a], u, bezier[a, c, 0], bezier[a, c, 1], bezier[a, c, 2],
                                bezier[a, c, 3])
                value += (values[a + 1, c] - value) * w
            d = color_dst[i, c]
            if d >= 0:
                colors[d] = value
            d = dark_dst[i, c]
            if d >= 0:
                dark[d] = value
