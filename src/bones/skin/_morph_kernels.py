"""Numba morph target kernels: sparse deltas added only where a target moves vertices,
parallel over (weight row, block of vertices), each compiled serial and parallel from one
source (:func:`bones._threads.kernel_pair`).

Targets come in CSR layout (:class:`bones.skin.morphs.Morphs`): target t's entries are
``offsets[t]:offsets[t+1]`` of ``indices`` (int32 vertex ids, increasing within a target)
and of ``deltas``. A block finds its part of each target by binary search, so a target costs
only the vertices it moves; targets of weight 0 cost nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.skin import _kernels

#: Vertices per parallel task: a block's part of a target (its entries and the rows they
#: move) stays in the L1 cache while it is added to each of the task's frames.
BLOCK = 512
#: Weight rows (frames) per parallel task: each entry's delta is read once per task.
FRAMES = 8
#: Weighted entries (rows × moved vertices) per thread below which a kernel runs serially.
MIN_ENTRIES_PER_THREAD = 1 << 18


@njit(cache=True, inline="always")
def _tile(task, n_blocks, n_rows, n_vertices):
    """Task -> (first row, end row, first vertex, end vertex) of its tile."""
    first = (task // n_blocks) * FRAMES
    start = (task % n_blocks) * BLOCK
    return first, min(first + FRAMES, n_rows), start, min(start + BLOCK, n_vertices)


@njit(cache=True, inline="always")
def _lower_bound(a, lo, hi, x):
    """The first index i in lo..hi with a[i] >= x (a increasing there), or hi. (A plain
    binary search: NumPy's searchsorted costs about a microsecond a call in Numba.)"""
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def _morph_tile(rows, first, end, offsets, indices, deltas, start, stop, o):
    """Add the weighted deltas of the vertices start..stop for weight rows first..end to
    o (end - first, stop - start, C) (o[k, 0] is row first + k's vertex `start`): per
    target, its entries in the block are found by binary search and added to each row
    that weighs the target."""
    width = deltas.shape[1]
    for t in range(offsets.shape[0] - 1):
        a, b = offsets[t], offsets[t + 1]
        if a == b:
            continue
        lo = _lower_bound(indices, a, b, start)
        hi = _lower_bound(indices, lo, b, stop)
        if lo == hi:
            continue
        for k in range(end - first):
            wt = rows[first + k, t]
            if wt == 0.0:
                continue
            ok = o[k]
            if width == 3:      # the common case, written out: about 1.7x the loop's speed
                for e in range(lo, hi):
                    v = indices[e] - start
                    ok[v, 0] += wt * deltas[e, 0]
                    ok[v, 1] += wt * deltas[e, 1]
                    ok[v, 2] += wt * deltas[e, 2]
            else:
                for e in range(lo, hi):
                    v = indices[e] - start
                    for c in range(width):
                        ok[v, c] += wt * deltas[e, c]


@kernel_pair(MIN_ENTRIES_PER_THREAD)
def _morph(rows, offsets, indices, deltas, base, out):
    """out[n] = base + Σ_t rows[n, t] · delta_t. rows (R, T) weights; offsets (T+1,),
    indices (N,), deltas (N, C); base (V, C); out (R, V, C)."""
    n_vertices = base.shape[0]
    n_rows = rows.shape[0]
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(((n_rows + FRAMES - 1) // FRAMES) * n_blocks):
        first, end, start, stop = _tile(task, n_blocks, n_rows, n_vertices)
        # a C-contiguous tile (a view of out has strides Numba cannot see are packed)
        scratch = np.empty((end - first, stop - start, base.shape[1]), out.dtype)
        for k in range(end - first):
            scratch[k] = base[start:stop]
        _morph_tile(rows, first, end, offsets, indices, deltas, start, stop, scratch)
        for k in range(end - first):
            out[first + k, start:stop] = scratch[k]


@kernel_pair(_kernels.MIN_LBS_INFLUENCES_PER_THREAD, fastmath=True)
def _morph_lbs(rows, offsets, indices, deltas, mats, influences, out):
    """Morph, then linear blend skinning, one tile of rows × vertices at a time: the
    block's points are morphed by each row into a scratch tile, which the LBS kernel's
    block step (:func:`bones.skin._kernels._lbs_block`) then skins by that row's matrices.

    rows (R, T) weights; offsets (T+1,), indices (N,), deltas (N, 3) (a 2D skin's with
    z = 0); mats (R, 16·J) as :func:`bones.skin._kernels._lbs` takes them; influences:
    :class:`bones.skin.skin.Influences` (ids, weights, unmorphed points (V, 3)); out
    (R, 3·V)."""
    ids, weights, points = influences
    n_vertices = ids.shape[0]
    n_rows = rows.shape[0]
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(((n_rows + FRAMES - 1) // FRAMES) * n_blocks):
        first, end, start, stop = _tile(task, n_blocks, n_rows, n_vertices)
        scratch = np.empty((end - first, stop - start, 3), points.dtype)
        for k in range(end - first):
            scratch[k] = points[start:stop]
        _morph_tile(rows, first, end, offsets, indices, deltas, start, stop, scratch)
        for k in range(end - first):
            _kernels._lbs_block(mats[first + k], ids[start:stop], weights[start:stop],
                                scratch[k], out[first + k, 3 * start:3 * stop])


for _pair in (_morph, _morph_lbs):
    _kernels.vectorized(_pair.serial)
    _kernels.vectorized(_pair.parallel)


def morph(rows, offsets, indices, deltas, base, out) -> None:
    """:func:`_morph` on the serial or parallel variant the work calls for."""
    _morph(rows.shape[0] * len(indices), rows, offsets, indices, deltas, base, out)


def morph_lbs(rows, offsets, indices, deltas, mats, influences, out) -> None:
    """:func:`_morph_lbs` on the serial or parallel variant the work calls for."""
    work = rows.shape[0] * (influences.ids.size + len(indices))
    _morph_lbs(work, rows, offsets, indices, deltas, mats, influences, out)
