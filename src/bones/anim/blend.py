"""Blending poses: crossfades, weighted blends, additive layers and per-bone masks.

The functions work on flat pose rows (..., F) in the layout of :mod:`bones.anim.packed`
(one pass over all bones and characters at once); :func:`blend` and :func:`add` are the same
operations on :class:`bones.Pose` values. Weights are per column (..., F) or broadcast to it;
:func:`column_weights` turns a per-bone mask (J,) into columns.

Rules: translation, scale, length and 2D shear interpolate linearly; 2D angles the short way round;
3D quaternions by nlerp on the short arc. Weight 0 gives the first pose exactly, weight 1 the
second exactly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.packed import field_offsets, flatten, unflatten
from bones.math import quaternion
from bones.pose.pose import Pose
from bones.skeleton.skeleton import BoneKey, Skeleton

Flat = NDArray[np.float64]


def bone_mask(skeleton: Skeleton, bones: BoneKey | Sequence[BoneKey], *, subtree: bool = True,
              weight: float = 1.0) -> NDArray[np.float64]:
    """A per-bone mask (J,): `weight` on the named bones (one name or id, or several; and
    everything below them when `subtree`), 0 elsewhere. E.g. ``bone_mask(s, ["LShoulder",
    "RShoulder"])`` for the arms."""
    mask = np.zeros(skeleton.n_bones)
    for b in [bones] if isinstance(bones, str | int | np.integer) else bones:
        ids = skeleton.subtree(b) if subtree else (skeleton.index(b),)
        mask[list(ids)] = weight
    return mask


def column_weights(skeleton: Skeleton, mask: ArrayLike) -> NDArray[np.float64]:
    """A per-bone mask (..., J) spread over the flat pose columns, shape (..., F)."""
    m = np.asarray(mask, dtype=np.float64)
    j, d = skeleton.n_bones, skeleton.dim
    if m.shape[-1:] != (j,):
        raise ValueError(f"a bone mask needs shape (..., {j}), got {m.shape}")
    if np.any(~np.isfinite(m)) or np.any((m < 0) | (m > 1)):
        raise ValueError("bone mask weights must lie in [0, 1]")
    r = 1 if d == 2 else 4
    sh = m.shape[:-1]
    shear = [np.repeat(m, 2, axis=-1)] if d == 2 else []
    return np.concatenate([np.repeat(m, d, axis=-1), np.repeat(m, r, axis=-1),
                           np.repeat(m, d, axis=-1), m, *shear], axis=-1).reshape(*sh, -1)


def _rows(x: ArrayLike, shape: tuple[int, ...], columns_may_broadcast: bool) -> Flat:
    """x as 2D rows for the kernel: (N, F), or 1 row / 1 column where x broadcasts there,
    without copying where a view will do."""
    x = np.asarray(x, dtype=np.float64)
    x = x.reshape((1,) * (len(shape) - x.ndim) + x.shape)
    cols = x.shape[-1] if columns_may_broadcast and x.shape[-1] == 1 else shape[-1]
    if x.shape[:-1] == shape[:-1] and x.shape[-1] == cols:
        return x.reshape(-1, cols)
    if all(d == 1 for d in x.shape[:-1]) and x.shape[-1] == cols:
        return x.reshape(1, cols)
    return np.broadcast_to(x, (*shape[:-1], cols)).reshape(-1, cols)


def blend_flat(skeleton: Skeleton, a: Flat, b: Flat, w: ArrayLike) -> Flat:
    """Rows a + (b - a) w with rotations the short way; a, b (..., F), w broadcast to (..., F)
    (a quaternion's four columns take the weight of its first). One Numba pass."""
    off = field_offsets(skeleton)
    shape = np.broadcast_shapes(np.shape(a), np.shape(b), np.shape(w))
    out = np.empty((int(np.prod(shape[:-1], dtype=np.int64)), shape[-1]))
    from bones.anim import _blend_kernels
    _blend_kernels.lerp_rows(_rows(a, shape, False), _rows(b, shape, False),
                             _rows(w, shape, True), off["rotation"], off["scale"],
                             skeleton.dim == 3, out)
    return out.reshape(shape)


def add_flat(skeleton: Skeleton, base: Flat, layer: Flat, reference: Flat, w: ArrayLike) -> Flat:
    """An additive layer: base plus w times (layer - reference).

    Translation, scale, length, 2D shear and 2D angles add their differences (angles
    literally, so an additive spin of 2 pi stays one); 3D rotations compose
    base ⊗ nlerp(1, reference⁻¹ ⊗ layer, w) (the delta in the bone's local frame, on its
    short arc). base, layer, reference
    (..., F) flat rows, w broadcast to (..., F).
    """
    off = field_offsets(skeleton)
    w = np.broadcast_to(np.asarray(w, dtype=np.float64),
                        np.broadcast_shapes(base.shape, layer.shape))
    out = base + (layer - reference) * w
    if skeleton.dim == 3:
        r0, r1 = off["rotation"], off["scale"]
        sh = out.shape[:-1]
        qb = np.broadcast_to(base[..., r0:r1], (*sh, r1 - r0)).reshape(*sh, -1, 4)
        ql = np.broadcast_to(layer[..., r0:r1], (*sh, r1 - r0)).reshape(*sh, -1, 4)
        qr = np.broadcast_to(reference[..., r0:r1], (*sh, r1 - r0)).reshape(*sh, -1, 4)
        delta = quaternion.multiply(quaternion.conjugate(qr), ql)
        ident = quaternion.identity(delta.shape[:-1])
        delta = quaternion.align_signs(ident, delta)
        rw = w[..., r0:r1].reshape(*sh, -1, 4)
        dq = ident + (delta - ident) * rw
        dq = dq / np.linalg.norm(dq, axis=-1, keepdims=True)
        rot = quaternion.multiply(qb, dq).reshape(*sh, -1)
        out[..., r0:r1] = np.where(w[..., r0:r1] == 0.0, base[..., r0:r1], rot)
    return np.where(w == 0.0, base, out)


def blend_many_flat(skeleton: Skeleton, rows: Flat, weights: ArrayLike) -> Flat:
    """The normalised weighted blend of L poses: rows (..., L, F), weights >= 0 of shape
    (..., L) (one per pose, a positive sum per (...)) or (..., L, F) (per column, e.g. with
    bone masks; a column whose weights are all 0 keeps the first pose's value). Blended one
    pose at a time (running weights), so two poses are exactly :func:`blend_flat` with
    w = w1 / (w0 + w1)."""
    w = np.asarray(weights, dtype=np.float64)
    per_column = w.shape == rows.shape
    if w.shape != rows.shape[:-1] and not per_column:
        raise ValueError(f"weights must have shape {rows.shape[:-1]} or {rows.shape}, got "
                         f"{w.shape}")
    if np.any(~np.isfinite(w)) or np.any(w < 0):
        raise ValueError("blend weights must be finite and >= 0")
    if not per_column:
        w = w[..., None]
    total = np.cumsum(w, axis=-2)
    if not per_column and np.any(total[..., -1, :] <= 0):
        raise ValueError("blend weights must not all be 0 for a character")
    acc = rows[..., 0, :]
    for k in range(1, rows.shape[-2]):
        frac = np.divide(w[..., k, :], total[..., k, :], out=np.zeros_like(total[..., k, :]),
                         where=total[..., k, :] > 0)
        acc = blend_flat(skeleton, acc, rows[..., k, :], frac)
    return acc


def _mask_columns(skeleton: Skeleton, weight: ArrayLike, mask: ArrayLike | None) -> Flat:
    w = np.asarray(weight, dtype=np.float64)[..., None]
    return w if mask is None else w * column_weights(skeleton, mask)


def blend(skeleton: Skeleton, a: Pose, b: Pose, weight: ArrayLike,
          mask: ArrayLike | None = None) -> Pose:
    """The pose a blended toward b by `weight` (batch shape (...) or a float), optionally
    times a per-bone `mask` (J,) (0 leaves a bone exactly as in a)."""
    return unflatten(skeleton, blend_flat(skeleton, flatten(a), flatten(b),
                                          _mask_columns(skeleton, weight, mask)))


def add(skeleton: Skeleton, base: Pose, layer: Pose, reference: Pose | None = None,
        weight: ArrayLike = 1.0, mask: ArrayLike | None = None) -> Pose:
    """base plus `weight` times the difference of `layer` from `reference` (default: the
    setup pose), optionally per-bone `mask` (J,); see :func:`add_flat`."""
    ref = skeleton.rest_pose() if reference is None else reference
    return unflatten(skeleton, add_flat(skeleton, flatten(base), flatten(layer), flatten(ref),
                                        _mask_columns(skeleton, weight, mask)))
