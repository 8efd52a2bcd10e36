"""Numba kernels that sample packed key tracks (see :mod:`bones.anim.packed`).

Every array is C-contiguous; times are clip-local seconds already wrapped into the clip.
"""

from __future__ import annotations

import math

from numba import njit, prange

from bones.anim.curves import LINEAR, SMOOTH, STEP, ease_weight

VECTOR, SLERP, NLERP = 0, 1, 2
_BLOCK = 64  # rows per thread task


@njit(cache=True)
def _rows(lo, hi, clip_ids, times, clip_group0, key0, key_t, inv_step, group_track0, seg0,
          seg_code, seg_bez, val0, width, kind, tbase, tstride, vals, tan_in, tan_out, out):
    """Rows lo..hi-1 of :func:`sample` (one function body: calls with many arrays cost more
    than the work)."""
    for n in range(lo, hi):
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
                # Evenly spaced keys (inv_step > 0, even to 1e-6 of a spacing): by division,
                # which rounding can put one segment off, corrected by one step; other keys
                # by bisection.
                step = inv_step[g]
                if step > 0.0:
                    i = min(max(int((t - key_t[k0]) * step), 0), count - 2)
                    if key_t[k0 + i] > t:
                        i = max(i - 1, 0)
                    elif key_t[k0 + i + 1] <= t:
                        i = min(i + 1, count - 2)
                else:
                    top = count - 1
                    while top - i > 1:
                        mid = (i + top) >> 1
                        if key_t[k0 + mid] <= t:
                            i = mid
                        else:
                            top = mid
                t0 = key_t[k0 + i]
                h = key_t[k0 + i + 1] - t0
                u = (t - t0) / h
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
                code = seg_code[seg0[tr] + i]
                mode = kind[tr]
                if code >= SMOOTH:  # SMOOTH and HERMITE: cubic Hermite with tangents
                    u2 = u * u
                    u3 = u2 * u
                    h00 = 2.0 * u3 - 3.0 * u2 + 1.0
                    h10 = (u3 - 2.0 * u2 + u) * h
                    h01 = -2.0 * u3 + 3.0 * u2
                    h11 = (u3 - u2) * h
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
                    s0 = seg0[tr] + i
                    f = ease_weight(code, u, seg_bez[s0, 0], seg_bez[s0, 1], seg_bez[s0, 2],
                                    seg_bez[s0, 3])
                if mode == VECTOR:
                    for c in range(w):
                        out[tgt + c] = vals[a + c] + (vals[b + c] - vals[a + c]) * f
                    continue
                dot = 0.0
                for c in range(4):
                    dot += vals[a + c] * vals[b + c]
                sign = 1.0
                if dot < 0.0:
                    sign = -1.0
                    dot = -dot
                wa = 1.0 - f
                wb = f * sign
                if mode == SLERP and dot < 0.9999999:
                    theta = math.acos(min(dot, 1.0))
                    s = 1.0 / math.sin(theta)
                    wa = math.sin((1.0 - f) * theta) * s
                    wb = math.sin(f * theta) * s * sign
                norm = 0.0
                for c in range(4):
                    v = wa * vals[a + c] + wb * vals[b + c]
                    out[tgt + c] = v
                    norm += v * v
                inv = 1.0 / math.sqrt(norm)
                for c in range(4):
                    out[tgt + c] *= inv


@njit(cache=True)
def sample(clip_ids, times, clip_group0, key0, key_t, inv_step, group_track0, seg0, seg_code,
           seg_bez, val0, width, kind, tbase, tstride, vals, tan_in, tan_out, out):
    """Write every track of clip clip_ids[n] at clip-local time times[n] into out.

    clip_ids/times (N,); the packed arrays as described in
    :class:`bones.anim.packed.PackedClips`; out is a 1D buffer holding the setup pose's
    values, component c of track tr at time n lives at out[tbase[tr] + n tstride[tr] + c]
    (so one kernel writes row-major flat poses or field-major Pose arrays).
    """
    _rows(0, times.shape[0], clip_ids, times, clip_group0, key0, key_t, inv_step,
          group_track0, seg0, seg_code, seg_bez, val0, width, kind, tbase, tstride, vals,
          tan_in, tan_out, out)


@njit(cache=True, parallel=True)
def sample_parallel(clip_ids, times, clip_group0, key0, key_t, inv_step, group_track0, seg0,
                    seg_code, seg_bez, val0, width, kind, tbase, tstride, vals, tan_in, tan_out,
                    out):
    """:func:`sample` with blocks of rows spread over Numba's threads."""
    n = times.shape[0]
    blocks = (n + _BLOCK - 1) // _BLOCK
    for k in prange(blocks):
        _rows(k * _BLOCK, min(n, (k + 1) * _BLOCK), clip_ids, times, clip_group0, key0,
              key_t, inv_step, group_track0, seg0, seg_code, seg_bez, val0, width, kind,
              tbase, tstride, vals, tan_in, tan_out, out)
