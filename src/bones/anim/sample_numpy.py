"""The sampling kernel's rule in NumPy, for small work: a command that samples a small clip a
few times runs this and never imports Numba (see :data:`bones.anim.packed.NUMPY_SAMPLES`).

It reads the arrays of :class:`bones.anim.packed.PackedClips` and computes what
:func:`bones.anim._kernels.sample` computes, operation for operation where it matters, so
the two agree to rounding (a test holds them to 1e-12).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from bones.anim.curves import LINEAR, SMOOTH, STEP, ease_weights

if TYPE_CHECKING:
    from bones.anim.packed import PackedClips


def fill_rows(rest: NDArray[np.float64], fill: NDArray[np.int64], out: NDArray[np.float64],
              n: int) -> None:
    """The setup pose rest (F,) into the runs `fill` (R, 5) of every pose of the 1D buffer out
    of n poses: the kernels' fill rule (see :func:`bones.anim._kernels.sample`)."""
    for block, stride, column, first, count in fill.tolist():
        rows = out[block * n: block * n + n * stride].reshape(n, stride)
        rows[:, column: column + count] = rest[first: first + count]


def sample_rows(pk: PackedClips, clip_ids: NDArray[np.int64], times: NDArray[np.float64],
                tbase: NDArray[np.int64], tstride: NDArray[np.int64],
                out: NDArray[np.float64]) -> None:
    """Write every track of clip clip_ids[n] at clip-local time times[n] (N,) into the 1D
    buffer out at out[tbase[tr] + n tstride[tr] + c] (the kernel's contract). Vectorised
    over the times and the tracks of each time group."""
    for clip in np.unique(clip_ids).tolist():
        rows = np.flatnonzero(clip_ids == clip)
        t = times[rows]
        for g in range(pk.clip_group0[clip], pk.clip_group0[clip + 1]):
            tracks = np.arange(pk.group_track0[g], pk.group_track0[g + 1])
            values, comp_track, comp_c = _group(pk, g, t, tracks)
            index = (tbase[tracks][comp_track] + rows[:, None] * tstride[tracks][comp_track]
                     + comp_c)
            out[index] = values


def _group(pk: PackedClips, g: int, t: NDArray[np.float64], tracks: NDArray[np.int64]
           ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """The values (N, Q) of the Q components of the group's tracks at times t (N,), with
    each component's track (index into `tracks`) and component number."""
    from bones.anim.packed import SLERP, VECTOR
    key_t = pk.key_t[pk.key0[g]: pk.key0[g + 1]]
    count = len(key_t)
    width = pk.width[tracks]
    comp_track = np.repeat(np.arange(len(tracks)), width)
    comp_c = np.arange(int(width.sum())) - np.repeat(np.cumsum(width) - width, width)
    comp_w = width[comp_track]
    base = pk.val0[tracks][comp_track] + comp_c
    hold = np.where(t <= key_t[0], 0, np.where(t >= key_t[-1], count - 1, -1))
    if count == 1:
        hold[:] = 0
    i = np.clip(np.searchsorted(key_t, t, side="right") - 1, 0, max(count - 2, 0))
    t0 = key_t[i]
    h = key_t[np.minimum(i + 1, count - 1)] - t0
    u = (t - t0) / np.where(h > 0, h, 1.0)
    a_idx = base + i[:, None] * comp_w
    a = pk.vals[a_idx]
    b = pk.vals[np.minimum(a_idx + comp_w, len(pk.vals) - 1)]
    seg = pk.seg0[tracks][None, :] + i[:, None]
    codes = pk.seg_code[seg]
    # the easing weight of every (time, track)
    f = np.where(codes == LINEAR, u[:, None], 0.0)
    other = (codes != LINEAR) & (codes != STEP) & (codes < SMOOTH)
    if other.any():
        f[other] = ease_weights(codes[other], np.broadcast_to(u[:, None], codes.shape)[other],
                                pk.seg_bez[seg[other]])
    fc = f[:, comp_track]
    res = a + (b - a) * fc
    cubic = codes >= SMOOTH
    if cubic.any():
        uc, hc = u[:, None], h[:, None]
        u2 = uc * uc
        u3 = u2 * uc
        b_idx = np.minimum(a_idx + comp_w, len(pk.vals) - 1)
        v = ((2.0 * u3 - 3.0 * u2 + 1.0) * a + ((u3 - 2.0 * u2 + uc) * hc) * pk.tan_out[a_idx]
             + (-2.0 * u3 + 3.0 * u2) * b + ((u3 - u2) * hc) * pk.tan_in[b_idx])
        res = np.where(cubic[:, comp_track], v, res)
    quat = np.flatnonzero(pk.kind[tracks] != VECTOR)
    if quat.size:
        cols = (np.searchsorted(comp_track, quat)[:, None] + np.arange(4)).ravel()
        n = len(t)
        qa, qb = a[:, cols].reshape(n, -1, 4), b[:, cols].reshape(n, -1, 4)
        fq = f[:, quat]
        dot = qa[..., 0] * qb[..., 0] + qa[..., 1] * qb[..., 1] + qa[..., 2] * qb[..., 2] \
            + qa[..., 3] * qb[..., 3]
        sign = np.where(dot < 0.0, -1.0, 1.0)
        theta, isin = pk.seg_theta[seg[:, quat]], pk.seg_isin[seg[:, quat]]
        slerp = (pk.kind[tracks][quat] == SLERP)[None, :] & (isin != 0.0)
        wa = np.where(slerp, np.sin((1.0 - fq) * theta) * isin, 1.0 - fq)
        wb = np.where(slerp, np.sin(fq * theta) * isin, fq) * sign
        q = np.where(cubic[:, quat, None], res[:, cols].reshape(n, -1, 4),
                     wa[..., None] * qa + wb[..., None] * qb)
        norm = q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] \
            + q[..., 3] * q[..., 3]
        res[:, cols] = (q * (1.0 / np.sqrt(norm))[..., None]).reshape(n, -1)
    held = hold >= 0
    if held.any():
        res[held] = pk.vals[base + hold[held][:, None] * comp_w]
    return res, comp_track, comp_c
