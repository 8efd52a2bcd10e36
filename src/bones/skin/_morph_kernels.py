"""Numba morph target kernels: sparse deltas added only where a target moves vertices,
parallel over (weight row, block of vertices), each compiled serial and parallel from one
source (:func:`bones._threads.kernel_pair`).

Targets come in CSR layout (:class:`bones.skin.morphs.Morphs`): target t's entries are
``offsets[t]:offsets[t+1]`` of ``indices`` (vertex ids, increasing within a target) and of
``deltas``. A block finds its part of each target by binary search, so a target costs
only the vertices it moves; targets of weight 0 cost nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.skin import _kernels

#: Vertices per parallel task.
BLOCK = _kernels.BLOCK
#: Weighted entries (rows × moved vertices) per thread below which a kernel runs serially.
MIN_ENTRIES_PER_THREAD = 1 << 18


@njit(cache=True, inline="always")
def _morph_block(w, offsets, indices, deltas, start, stop, o):
    """Add row w (T,)'s weighted deltas of the vertices start..stop to o (stop - start,
    C), o's row 0 being vertex `start`."""
    width = deltas.shape[1]
    for t in range(offsets.shape[0] - 1):
        wt = w[t]
        if wt == 0.0:
            continue
        a, b = offsets[t], offsets[t + 1]
        if a == b:
            continue
        moved = indices[a:b]
        lo = a + np.searchsorted(moved, start)
        hi = a + np.searchsorted(moved, stop)
        for e in range(lo, hi):
            v = indices[e] - start
            for c in range(width):
                o[v, c] += wt * deltas[e, c]


@kernel_pair(MIN_ENTRIES_PER_THREAD)
def _morph(rows, offsets, indices, deltas, base, out):
    """out[n] = base + Σ_t rows[n, t] · delta_t. rows (R, T) weights; offsets (T+1,),
    indices (N,), deltas (N, C); base (V, C); out (R, V, C)."""
    n_vertices = base.shape[0]
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(rows.shape[0] * n_blocks):
        n = task // n_blocks
        start = (task % n_blocks) * BLOCK
        stop = min(start + BLOCK, n_vertices)
        o = out[n, start:stop]
        o[:] = base[start:stop]
        _morph_block(rows[n], offsets, indices, deltas, start, stop, o)


@kernel_pair(_kernels.MIN_LBS_INFLUENCES_PER_THREAD, fastmath=True)
def _morph_lbs(rows, offsets, indices, deltas, mats, influences, out):
    """Morph, then linear blend skinning, in one pass per block of vertices: the block's
    points are morphed by weight row n into a scratch block, which the LBS kernel's block
    step (:func:`bones.skin._kernels._lbs_block`) skins by matrix set n.

    rows (R, T) weights; offsets (T+1,), indices (N,), deltas (N, 3) (a 2D skin's with
    z = 0); mats (R, 16·J) as :func:`bones.skin._kernels._lbs` takes them; influences:
    :class:`bones.skin.skin.Influences` (ids, weights, unmorphed points (V, 3)); out
    (R, 3·V)."""
    ids, weights, points = influences
    n_vertices = ids.shape[0]
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(rows.shape[0] * n_blocks):
        n = task // n_blocks
        start = (task % n_blocks) * BLOCK
        stop = min(start + BLOCK, n_vertices)
        scratch = points[start:stop].copy()
        _morph_block(rows[n], offsets, indices, deltas, start, stop, scratch)
        _kernels._lbs_block(mats[n], ids[start:stop], weights[start:stop], scratch,
                            out[n, 3 * start:3 * stop])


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
