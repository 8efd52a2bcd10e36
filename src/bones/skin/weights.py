"""Per-vertex bone influences: padding, sorting, normalising and pruning weights.

Influences are stored padded: ``bone_ids`` (V, K) integer bone ids with -1 in unused slots and
``weights`` (V, K) with 0 there. Every function here is vectorised over vertices.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def pad_influences(vertex: ArrayLike, bone: ArrayLike, weight: ArrayLike, n_vertices: int
                   ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Sparse (vertex, bone, weight) triplets, shape (N,) each, as padded (V, K) arrays.

    K is the largest number of influences of any vertex; the triplets' order is kept within a
    vertex. A vertex without triplets gets a row of padding (which a Skin rejects).
    """
    vertex = np.asarray(vertex, dtype=np.int64).ravel()
    bone = np.asarray(bone, dtype=np.int64).ravel()
    weight = np.asarray(weight, dtype=np.float64).ravel()
    if not vertex.shape == bone.shape == weight.shape:
        raise ValueError(f"vertex, bone and weight must have one length, got {vertex.shape}, "
                         f"{bone.shape}, {weight.shape}")
    bad = np.flatnonzero((vertex < 0) | (vertex >= n_vertices))
    if bad.size:
        raise ValueError(f"influence {int(bad[0])} names vertex {int(vertex[bad[0]])}, but "
                         f"there are {n_vertices} vertices")
    order = np.argsort(vertex, kind="stable")
    vertex, bone, weight = vertex[order], bone[order], weight[order]
    counts = np.bincount(vertex, minlength=n_vertices)
    width = int(counts.max()) if counts.size else 0
    starts = np.cumsum(counts) - counts
    slot = np.arange(vertex.size) - starts[vertex]
    ids = np.full((n_vertices, width), -1, dtype=np.int64)
    weights = np.zeros((n_vertices, width))
    ids[vertex, slot] = bone
    weights[vertex, slot] = weight
    return ids, weights


def sort_influences(bone_ids: ArrayLike, weights: ArrayLike
                    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Each vertex's influences in order of falling weight (padding last), shapes (V, K)."""
    ids = np.asarray(bone_ids, dtype=np.int64)
    w = np.asarray(weights, dtype=np.float64)
    key = np.where(ids < 0, -np.inf, w)
    order = np.argsort(-key, axis=1, kind="stable")
    return np.take_along_axis(ids, order, 1), np.take_along_axis(w, order, 1)


def weight_sums(weights: ArrayLike) -> NDArray[np.float64]:
    """The sum of each vertex's weights, shape (V,)."""
    return np.asarray(weights, dtype=np.float64).sum(axis=-1)


def unnormalized_vertices(weights: ArrayLike, tolerance: float = 1e-4) -> NDArray[np.int64]:
    """Ids of the vertices whose weights do not sum to 1 within `tolerance`, shape (n,)."""
    return np.flatnonzero(np.abs(weight_sums(weights) - 1.0) > tolerance)


def normalize_weights(weights: ArrayLike) -> NDArray[np.float64]:
    """Weights (V, K) scaled so that each vertex's sum is 1; ValueError naming the first
    vertex whose weights sum to 0."""
    w = np.asarray(weights, dtype=np.float64)
    sums = weight_sums(w)
    zero = np.flatnonzero(~(sums > 0))
    if zero.size:
        raise ValueError(f"vertex {int(zero[0])}: weights sum to {sums[zero[0]]}, so they "
                         "cannot be normalised")
    return w / sums[:, None]


def prune_influences(bone_ids: ArrayLike, weights: ArrayLike, k: int
                     ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Keep each vertex's k heaviest influences and renormalise them to sum to 1.

    Returns (bone_ids, weights) of shape (V, min(k, K)), heaviest first, padded with -1 / 0.
    """
    if k < 1:
        raise ValueError(f"k must be at least 1, got {k}")
    ids, w = sort_influences(bone_ids, weights)
    ids, w = ids[:, :k].copy(), w[:, :k].copy()
    w[ids < 0] = 0.0
    return ids, normalize_weights(w)
