"""The Numba kernel of 3D retargeting: source local rotations to target local rotations for
every frame of a clip, compiled serial and parallel over frames from one source
(:func:`bones._threads.kernel_pair`). Every array is C-contiguous; quaternions (w, x, y, z).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.math import _scalar as qv

#: Bone-frames (frames × (source + target bones)) per thread below which the kernel runs
#: serially.
MIN_BONES_PER_THREAD = 40_000
#: Frames a thread takes at a time from the parallel loop.
FRAMES_PER_CHUNK = 64


@njit(cache=True, inline="always")
def _get(a, i):
    """Row i of a (N, 4) array as a quaternion tuple."""
    return (a[i, 0], a[i, 1], a[i, 2], a[i, 3])


@njit(cache=True, inline="always")
def _put(a, i, q):
    """Write the quaternion tuple q into row i of a (N, 4) array."""
    a[i, 0] = q[0]
    a[i, 1] = q[1]
    a[i, 2] = q[2]
    a[i, 3] = q[3]


@kernel_pair(MIN_BONES_PER_THREAD, FRAMES_PER_CHUNK)
def transfer3d(src_rotation, path_translation, path_length, src_parents, src_absolute,
               hips_path, target_source, body_turn, post, target_reference, target_parents,
               target_absolute, target_rest, out_rotation, out_hips, out_moves):
    """Target local rotations and the source hips' world position of every frame.

    src_rotation (F, Js, 4): the source's local rotations; src_parents (Js,) int64,
    src_absolute (Js,) int64 (1 where a bone's angle is absolute). hips_path (H,): the
    source's bones from its root down to the hips, path_translation (F, H, 3) and
    path_length (F, H) their local translations and lengths.
    target_source (Jt,): the source bone each target bone follows, -1 for none. For a
    followed bone k its world rotation is ``body_turn ⊗ source world ⊗ post[k]``; any other
    keeps its local ``target_reference[k]`` under its parent. target_parents,
    target_absolute (Jt,) as for the source; target_rest (Jt, 4) the target's rest
    rotations.
    out_rotation (Jt, F, 4): the target's local rotations, bone-major (each bone's keys
    contiguous), each sign-aligned with the frame before (q and -q are one rotation: keys
    ready to interpolate the short way); out_hips (F, 3): the source hips' world origins
    (rotation and translation only, scale left out); out_moves (Jt,) int64: 1 where some
    frame's local rotation differs from target_rest.
    """
    frames = src_rotation.shape[0]
    n_src = src_rotation.shape[1]
    n_tgt = target_reference.shape[0]
    turn = (body_turn[0], body_turn[1], body_turn[2], body_turn[3])
    for f in prange(frames):
        ws = np.empty((n_src, 4))
        wt = np.empty((n_tgt, 4))
        source = src_rotation[f]
        for j in range(n_src):
            q = _get(source, j)
            p = src_parents[j]
            if p >= 0 and src_absolute[j] == 0:
                q = qv.mul(_get(ws, p), q)
            _put(ws, j, q)
        pos = (path_translation[f, 0, 0], path_translation[f, 0, 1], path_translation[f, 0, 2])
        for n in range(1, hips_path.shape[0]):
            par = hips_path[n - 1]
            local = (path_translation[f, n, 0] + path_length[f, n - 1], path_translation[f, n, 1],
                     path_translation[f, n, 2])
            pos = qv.add(pos, qv.rotate(_get(ws, par), local))
        out_hips[f, 0] = pos[0]
        out_hips[f, 1] = pos[1]
        out_hips[f, 2] = pos[2]
        for k in range(n_tgt):
            j = target_source[k]
            p = target_parents[k]
            if j >= 0:
                w = qv.mul(qv.mul(turn, _get(ws, j)), _get(post, k))
            else:
                w = _get(target_reference, k)
                if p >= 0 and target_absolute[k] == 0:
                    w = qv.mul(_get(wt, p), w)
            _put(wt, k, w)
            if p >= 0 and target_absolute[k] == 0:
                w = qv.mul(qv.conj(_get(wt, p)), w)
            _put(out_rotation[k], f, qv.normalized(w))
    for k in prange(n_tgt):
        ref = _get(target_rest, k)
        keys = out_rotation[k]
        moves = 0
        for f in range(frames):
            q = _get(keys, f)
            if f > 0 and qv.qdot(q, _get(keys, f - 1)) < 0.0:
                q = (-q[0], -q[1], -q[2], -q[3])
                _put(keys, f, q)
            if moves == 0 and (q[0] != ref[0] or q[1] != ref[1] or q[2] != ref[2]
                               or q[3] != ref[3]):
                moves = 1
        out_moves[k] = moves
