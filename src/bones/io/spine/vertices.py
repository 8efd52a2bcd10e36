"""Spine attachment vertices: plain (x, y) pairs in the slot bone's frame, or weighted.

A weighted vertex list holds, for every vertex, ``count`` then ``count`` influences of
``bone, x, y, weight``: (x, y) is the vertex in that bone's setup frame. bones binds a mesh
once, so each vertex gets one bind position: the weighted sum of its influences' setup world
points, which is where Spine shows it in the setup pose. Where a vertex's influences put it in
different places (they disagree), Spine moves each influence's own point, bones moves the
one bind point: the two agree in the setup pose and whenever the influencing bones move
rigidly together, and the reader warns with the largest disagreement.

The influence lists are walked without a Python loop over vertices: each count's position
follows from the one before (``next = p + 1 + 4 count``), and the positions of all V counts
come from that map by repeated squaring (log2 V vectorised steps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bones.io.spine.document import Document

#: Influences whose setup world points lie further apart than this (skeleton units) are
#: reported as disagreeing.
DISAGREEMENT = 1e-3


@dataclass(frozen=True)
class Influences:
    """The weighted form of V vertices: per influence (N = the sum of the counts) its vertex
    (N,), bone (N,), local point (N, 2) and weight (N,); counts (V,)."""

    vertex: NDArray[np.int64]
    bone: NDArray[np.int64]
    local: NDArray[np.float64]
    weight: NDArray[np.float64]
    counts: NDArray[np.int64]


def is_weighted(values: NDArray[np.float64], count: int) -> bool:
    """Whether a vertex list of `count` vertices is weighted (it is not 2 * count long)."""
    return len(values) != 2 * count


def influences(doc: Document, values: NDArray[np.float64], count: int, bones: int, where: str
               ) -> Influences:
    """The influences of `count` weighted vertices in `values`; FormatError for a count
    that is not a positive integer, a bone index that names no bone of the `bones`, or a
    list that does not end where its last vertex does."""
    n = len(values)
    if count == 0:
        if n:
            raise doc.error(where, f"{n} numbers for 0 vertices")
        return Influences(*(np.zeros(0, np.int64),) * 2, np.zeros((0, 2)), np.zeros(0),
                          np.zeros(0, np.int64))
    whole = (values == np.floor(values)) & (values >= 1) & (values <= n)
    step = np.where(whole, 1 + 4 * np.where(whole, values, 0), n + 1).astype(np.int64)
    # The map p -> next count's position, with n (the end) and n + 1 (past it) fixed.
    jump = np.minimum(np.arange(n, dtype=np.int64) + step, n + 1)
    jump = np.concatenate([jump, [n, n + 1]])
    jump[n] = n + 1  # a vertex counted at the end is one too many
    positions = np.zeros(count, dtype=np.int64)
    index = np.arange(count)
    power = jump
    bit = 0
    while (1 << bit) < count + 1:
        take = (index >> bit) & 1 == 1
        positions[take] = power[positions[take]]
        bit += 1
        if (1 << bit) < count + 1:
            power = power[power]
    end = positions[-1]
    if (positions >= n).any() or not whole[np.minimum(positions, n - 1)].all():
        v = int(np.flatnonzero((positions >= n) | ~whole[np.minimum(positions, n - 1)])[0])
        raise doc.error(where, f"weighted vertex {v}: expected an influence count >= 1 "
                        "where the list has none or another number")
    last = end + 1 + 4 * int(values[end])
    if last != n:
        raise doc.error(where, f"weighted vertices end at number {last}, the list has {n} "
                        f"(expected {count} vertices of count, then bone, x, y, weight)")
    counts = values[positions].astype(np.int64)
    total = int(counts.sum())
    vertex = np.repeat(np.arange(count), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    at = np.repeat(positions + 1, counts) + 4 * (np.arange(total) - first)
    bone = values[at]
    bad = (bone != np.floor(bone)) | (bone < 0) | (bone >= bones)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise doc.error(f"{where}[{int(at[i])}]", f"weighted vertex {int(vertex[i])} names "
                        f"bone index {values[at[i]]:g}; the skeleton has bones 0..{bones - 1}")
    weight = values[at + 3]
    if (weight < 0).any():
        i = int(np.flatnonzero(weight < 0)[0])
        raise doc.error(f"{where}[{int(at[i]) + 3}]", f"weighted vertex {int(vertex[i])} has "
                        f"weight {weight[i]:g}; weights must be >= 0")
    return Influences(vertex, bone.astype(np.int64),
                      np.stack([values[at + 1], values[at + 2]], axis=-1), values[at + 3],
                      counts)


def bind_points(doc: Document, inf: Influences, world: NDArray[np.float64], count: int,
                where: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each vertex's bind position (V, 2) from its influences' setup world points, with the
    points themselves (N, 2); warns where influences disagree or weights do not sum to 1."""
    w = world[inf.bone]
    points = np.einsum("nij,nj->ni", w[:, :2, :2], inf.local) + w[:, :2, 2]
    total = np.bincount(inf.vertex, inf.weight, minlength=count)
    if (np.abs(total) < 1e-12).any():
        v = int(np.flatnonzero(np.abs(total) < 1e-12)[0])
        raise doc.error(where, f"weighted vertex {v}: its weights sum to 0")
    sums = np.stack([np.bincount(inf.vertex, inf.weight * points[:, c], minlength=count)
                     for c in (0, 1)], axis=-1)
    bind = sums / total[:, None]
    if (np.abs(total - 1.0) > 1e-3).any():
        v = int(np.flatnonzero(np.abs(total - 1.0) > 1e-3)[0])
        doc.warn(where, f"weighted vertex {v}: weights sum to {total[v]:.6g}, not 1; bones "
                 "normalises them")
    spread = np.linalg.norm(points - bind[inf.vertex], axis=-1)
    if len(spread) and spread.max() > DISAGREEMENT:
        i = int(np.argmax(spread))
        doc.warn(where, f"the influences of weighted vertex {int(inf.vertex[i])} place it up "
                 f"to {spread[i]:.6g} units apart in the setup pose; bones binds the weighted "
                 "mean, so that vertex moves differently from Spine once its bones move "
                 "apart")
    return bind, points


def padded(inf: Influences, count: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Bone ids and weights (V, K) padded with -1 and 0, K the largest count."""
    k = int(inf.counts.max(initial=1))
    slot = np.arange(len(inf.vertex)) - np.repeat(np.cumsum(inf.counts) - inf.counts,
                                                  inf.counts)
    ids = np.full((count, k), -1, dtype=np.int64)
    weights = np.zeros((count, k))
    ids[inf.vertex, slot] = inf.bone
    weights[inf.vertex, slot] = inf.weight
    return ids, weights
