"""Joint positions to animation: the local rotations (and root translations) of a skeleton
fitted to positions from a pose estimator or a motion model.

Each bone's rotation is solved analytically from the directions to its children's observed
heads (see :mod:`bones.retarget.fit_kernels`): one child fixes the bone's direction and the
twist about it comes from the reference rotation (the previous frame's by default, so the
twist changes as little as it can; the rest rotation; or a world up vector), several
children (hips, chest) fix the whole rotation by a best fit of all their directions. Roots
(and bones whose position is absolute) take the observed head as their translation; every
other bone keeps its rest translation and length, so the fitted figure has the skeleton's
proportions and reproduces the positions exactly where they have them too.

Joint limits are kept by the IK layer's projection (3D) or angle clamp (2D), applied bone by
bone down the tree so that children make up for what a limit held back. Quaternions keep
their sign from frame to frame (no flips for an interpolator to take the long way round).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.clip import Clip
from bones.anim.track import Track
from bones.pose.pose import Pose
from bones.skeleton.skeleton import ABSOLUTE_ANGLE, ABSOLUTE_POSITION, LIMIT_NONE, Skeleton

#: Twist modes of :func:`fit_pose` (their kernel codes).
TWIST_MODES = {"rest": 0, "previous": 1, "up": 2}
#: A child offset (or an observed bone) shorter than this fraction of the skeleton's longest
#: offset gives no direction.
ZERO_FRACTION = 1e-9


@dataclass(frozen=True)
class FitPlan:
    """What fitting needs of a skeleton, as kernel-ready arrays.

    parents (J,) int64; absolute_angle (J,) int64 (1 where the bone's rotation is its world
    one); placed (P,) ids of the bones whose translation is their observed head (roots and
    absolute-position bones); child_start (J + 1,), child_ids (K,), child_parent (K,) and
    child_offsets (K, D): bone j's constraint children are child_ids[child_start[j]:
    child_start[j + 1]], each with its rest offset from j's head as a unit vector in j's
    frame (child_parent repeats j); offset_length (K,) those offsets' lengths;
    max_children: the most constraint children of one bone.
    """

    parents: NDArray[np.int64]
    absolute_angle: NDArray[np.int64]
    placed: NDArray[np.int64]
    child_start: NDArray[np.int64]
    child_ids: NDArray[np.int64]
    child_parent: NDArray[np.int64]
    child_offsets: NDArray[np.float64]
    offset_length: NDArray[np.float64]
    max_children: int


#: Plans of the skeletons fitted last (a few; cleared when it grows past 32).
_PLANS: dict[tuple[int, bytes], tuple[Skeleton, FitPlan]] = {}


def fit_plan(skeleton: Skeleton, observed: NDArray[np.bool_] | None = None) -> FitPlan:
    """The :class:`FitPlan` of a skeleton (kept for the last few skeletons fitted), for
    positions of every bone or, given `observed` (J,) bool, of those bones only (the others
    then point nowhere: they and their parents' directions to them are left out).

    ValueError, naming the bone, where a bone with a non-uniform or negative rest scale has
    bones below it whose rotations are fitted (its world frame would shear or mirror their
    directions).
    """
    key = (id(skeleton), b"" if observed is None else observed.tobytes())
    cached = _PLANS.get(key)
    if cached is not None and cached[0] is skeleton:
        return cached[1]
    plan = _build_plan(skeleton, observed)
    if len(_PLANS) > 32:
        _PLANS.clear()
    _PLANS[key] = (skeleton, plan)
    return plan


def _build_plan(skeleton: Skeleton, observed: NDArray[np.bool_] | None) -> FitPlan:
    count = skeleton.n_bones
    parents = np.ascontiguousarray(skeleton.parents, dtype=np.int64)
    flags = skeleton.flags
    ids = np.arange(count)
    has_parent = parents >= 0
    safe = np.where(has_parent, parents, 0)
    offsets = skeleton.rest_translation.copy()
    offsets[:, 0] += np.where(has_parent, skeleton.rest_length[safe], 0.0)
    offsets *= skeleton.rest_scale[safe]
    length = np.linalg.norm(offsets, axis=-1)
    size = max(float(length.max(initial=0.0)), 1e-300)
    is_constraint = (has_parent & ~(flags & ABSOLUTE_POSITION).astype(bool)
                     & (length > ZERO_FRACTION * size))
    if observed is not None:
        is_constraint &= observed
    children = ids[is_constraint]
    order = np.argsort(parents[children], kind="stable")
    children = children[order]
    owner = parents[children]
    counts = np.bincount(owner, minlength=count)
    child_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    _check_scales(skeleton, counts)
    placed = ids[~has_parent | (flags & ABSOLUTE_POSITION).astype(bool)]
    return FitPlan(parents=parents,
                   absolute_angle=((flags & ABSOLUTE_ANGLE) != 0).astype(np.int64),
                   placed=placed.astype(np.int64), child_start=child_start,
                   child_ids=np.ascontiguousarray(children, dtype=np.int64),
                   child_parent=np.ascontiguousarray(owner, dtype=np.int64),
                   child_offsets=np.ascontiguousarray(offsets[children]
                                                      / length[children, None]),
                   offset_length=length[children],
                   max_children=int(counts.max(initial=0)))


def _check_scales(skeleton: Skeleton, counts: NDArray[np.int64]) -> None:
    """ValueError where a bone whose rest scale is not uniform and positive (a stretch or a
    mirror) has a fitted bone below it."""
    scale = skeleton.rest_scale
    uneven = (~np.all(np.isclose(scale, scale[:, :1], rtol=1e-12, atol=0.0), axis=-1)
              | np.any(scale <= 0, axis=-1))
    if not uneven.any():
        return
    solved_below = np.zeros(skeleton.n_bones, dtype=bool)  # a descendant has children to fit
    for j in range(skeleton.n_bones - 1, -1, -1):            # bones, not frames
        p = skeleton.parents[j]
        if p >= 0 and (solved_below[j] or counts[j] > 0):
            solved_below[p] = True
    bad = np.flatnonzero(uneven & solved_below)
    if bad.size:
        b = int(bad[0])
        raise ValueError(f"bone {skeleton.names[b]!r}: rest scale {scale[b].tolist()} is not "
                         "uniform and positive; fitting positions needs such scales above fitted "
                         "bones")


def _check_shape(skeleton: Skeleton, p: NDArray[np.float64]) -> None:
    dim, count = skeleton.dim, skeleton.n_bones
    if p.ndim != 3 or p.shape[0] < 1:
        raise ValueError(f"positions must have shape (frames, {count}, {dim}), got {p.shape}")
    if p.shape[2] != dim:
        raise ValueError(f"positions are {p.shape[2]}D (shape {p.shape}) but the skeleton "
                         f"is {dim}D")
    if p.shape[1] != count:
        raise ValueError(f"positions have {p.shape[1]} joints per frame but the skeleton has "
                         f"{count} bones ({', '.join(skeleton.names[:4])}"
                         f"{', ...' if count > 4 else ''})")


def check_positions(skeleton: Skeleton, positions: ArrayLike, plan: FitPlan | None = None
                    ) -> NDArray[np.float64]:
    """Positions (T, J, D) as C-contiguous float64, checked against the skeleton: D its
    dimension, J its bone count, every value finite and no bone of non-zero rest offset with
    its head on its parent's. ValueError naming the bone and the frame otherwise."""
    plan = fit_plan(skeleton) if plan is None else plan
    p = np.ascontiguousarray(positions, dtype=np.float64)
    _check_shape(skeleton, p)
    count = skeleton.n_bones
    finite = np.isfinite(p).all(axis=-1)
    if not finite.all():
        t, j = divmod(int(np.flatnonzero(~finite.ravel())[0]), count)
        raise ValueError(f"positions: bone {skeleton.names[j]!r} frame {t} is not finite "
                         f"({p[t, j].tolist()})")
    if plan.child_ids.size:
        bone = p[:, plan.child_ids] - p[:, plan.child_parent]
        observed = np.sqrt(np.einsum("tkd,tkd->tk", bone, bone))
        short = observed <= ZERO_FRACTION * plan.offset_length
        if short.any():
            t, k = divmod(int(np.flatnonzero(short.ravel())[0]), plan.child_ids.size)
            c, parent = int(plan.child_ids[k]), int(plan.child_parent[k])
            raise ValueError(f"positions: bone {skeleton.names[c]!r} frame {t} has zero "
                             f"length: its head lies on its parent {skeleton.names[parent]!r}'s "
                             f"(the rest offset is {plan.offset_length[k]:.6g}), so it gives "
                             "no direction")
    return p


def smooth_positions(positions: ArrayLike, sigma: float) -> NDArray[np.float64]:
    """Positions (T, ...) smoothed over frames by a Gaussian of `sigma` frames (truncated at
    3 sigma, the ends held), shape unchanged; sigma 0 returns a copy."""
    p = np.asarray(positions, dtype=np.float64)
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"smoothing must be a finite number >= 0, got {sigma}")
    radius = int(np.ceil(3.0 * sigma))
    if radius == 0 or p.shape[0] < 2:
        return p.copy()
    taps = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    taps /= taps.sum()
    padded = np.concatenate([np.repeat(p[:1], radius, axis=0), p,
                             np.repeat(p[-1:], radius, axis=0)])
    out = np.zeros_like(p)
    frames = p.shape[0]
    for k, w in enumerate(taps):            # taps of the filter, not frames
        out += w * padded[k:k + frames]
    return out


def _up_arrays(skeleton: Skeleton, up: ArrayLike | None, up_axis: ArrayLike | None,
               frames: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The kernel's up (U, V, 3) and up_axis (J, 3) for twist mode "up"."""
    count = skeleton.n_bones
    u = np.asarray((0.0, 1.0, 0.0) if up is None else up, dtype=np.float64)
    if u.shape == (3,):
        u = u[None, None]
    elif u.shape == (frames, 3):
        u = u[:, None]
    elif u.shape != (frames, count, 3):
        raise ValueError(f"up must have shape (3,), ({frames}, 3) or ({frames}, {count}, 3), "
                         f"got {u.shape}")
    norms = np.linalg.norm(u, axis=-1)
    if not np.all(np.isfinite(u)) or np.any(norms == 0):
        raise ValueError("up vectors must be finite and non-zero")
    u = np.ascontiguousarray(u / norms[..., None])
    if up_axis is None:
        from bones.pose.fk import fk

        rest = fk(skeleton, skeleton.rest_pose())[:, :3, :3]
        first = np.broadcast_to(u[0], (count, 3))
        axis = np.einsum("jik,ji->jk", rest, first)     # rest frame⁻¹ · up (a similarity)
    else:
        axis = np.broadcast_to(np.asarray(up_axis, dtype=np.float64), (count, 3))
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    if not np.all(np.isfinite(axis)) or np.any(n == 0):
        raise ValueError("up_axis must be finite, non-zero 3-vectors, (3,) or (J, 3)")
    return u, np.ascontiguousarray(axis / n)


def _limit_arrays(skeleton: Skeleton, limits: bool) -> tuple[NDArray, NDArray]:
    """Packed 3D limits (J, 11) and the (J,) int64 mask of limited bones."""
    from bones.ik._bundles import pack_limits

    rest = skeleton.rest_rotation / np.linalg.norm(skeleton.rest_rotation, axis=-1,
                                                   keepdims=True)
    packed = pack_limits(skeleton.limit_kind, skeleton.limit_axis, skeleton.limit_min,
                         skeleton.limit_max, skeleton.limit_swing, rest)
    limited = (skeleton.limit_kind != LIMIT_NONE) & limits
    return packed, np.ascontiguousarray(limited, dtype=np.int64)


def bone_columns(skeleton: Skeleton, positions: ArrayLike, names: Sequence[str] | None
                 ) -> tuple[NDArray[np.float64], NDArray[np.bool_] | None]:
    """Positions (T, K, D) whose columns are the bones `names` (K of them) spread to the
    skeleton's (T, J, D), zeros for the bones without a column, and the (J,) mask of those
    with one; the positions as float64 and None when `names` is None.

    ValueError for a name the skeleton lacks or given twice, a column count other than K,
    a root without a column, or a bone with a column under one without (its direction
    would start from an unknown head).
    """
    p = np.ascontiguousarray(positions, dtype=np.float64)
    if names is None:
        return p, None
    names = list(names)
    ids: list[int] = []
    seen: dict[str, int] = {}
    for k, name in enumerate(names):
        if name not in skeleton:
            raise ValueError(f"names[{k}]: no bone {name!r} in the skeleton")
        if name in seen:
            raise ValueError(f"names[{k}]: bone {name!r} is given twice (also names"
                             f"[{seen[name]}])")
        seen[name] = k
        ids.append(skeleton.index(name))
    if p.ndim != 3 or p.shape[1] != len(ids):
        raise ValueError(f"positions must have shape (frames, {len(ids)}, {skeleton.dim}) "
                         f"for {len(ids)} names, got {p.shape}")
    observed = np.zeros(skeleton.n_bones, dtype=bool)
    observed[ids] = True
    parents = skeleton.parents
    for j in np.flatnonzero(~observed & (parents < 0)).tolist():
        raise ValueError(f"bone {skeleton.names[j]!r}: a root needs positions (add it to "
                         "names)")
    orphan = np.flatnonzero(observed & (parents >= 0) & ~observed[np.maximum(parents, 0)])
    if orphan.size:
        j = int(orphan[0])
        raise ValueError(f"bone {skeleton.names[j]!r} has positions but its parent "
                         f"{skeleton.names[parents[j]]!r} has none")
    full = np.zeros((p.shape[0], skeleton.n_bones, p.shape[2]))
    full[:, ids] = p
    return full, observed


def _fit(skeleton: Skeleton, positions: ArrayLike, twist: str, up: ArrayLike | None,
         up_axis: ArrayLike | None, limits: bool, names: Sequence[str] | None = None
         ) -> tuple[FitPlan, NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """(plan, positions (T, J, D) as float64, rotations bone-major (J, T, 4) or angles
    (J, T), moved (J,): 1 where a bone leaves its rest rotation); see :func:`fit_pose`."""
    if twist not in TWIST_MODES:
        raise ValueError(f"unknown twist mode {twist!r}; known: {', '.join(TWIST_MODES)}")
    p, observed = bone_columns(skeleton, positions, names)
    plan = fit_plan(skeleton, observed)
    _check_shape(skeleton, p)
    frames, count, dim = p.shape
    mode = TWIST_MODES[twist]
    from bones.retarget import fit_kernels as kernels

    moved = np.zeros(count, dtype=np.int64)
    status = np.zeros(3, dtype=np.int64)
    common = (p, plan.parents, plan.absolute_angle, plan.child_start, plan.child_ids,
              plan.child_offsets, plan.offset_length)
    if dim == 2:
        if twist == "up":
            raise ValueError("twist='up' is for 3D skeletons; a 2D bone has no twist")
        rotation = np.empty((count, frames))
        lo = skeleton.min_angle if limits else np.full(count, -np.inf)
        hi = skeleton.max_angle if limits else np.full(count, np.inf)
        kernels.fit2d(*common, np.ascontiguousarray(skeleton.rest_rotation), mode,
                      np.ascontiguousarray(lo), np.ascontiguousarray(hi), rotation, moved,
                      status)
    else:
        if twist == "up":
            u, axis = _up_arrays(skeleton, up, up_axis, frames)
        else:
            u, axis = np.zeros((1, 1, 3)), np.zeros((count, 3))
        packed, limited = _limit_arrays(skeleton, limits)
        rest = np.ascontiguousarray(packed[:, 7:11])
        rotation = np.empty((count, frames, 4))
        args = (*common, rest, mode, u, axis, packed, limited, plan.max_children, rotation,
                moved, status)
        if mode == TWIST_MODES["previous"]:
            kernels.fit3d.serial(*args)            # each frame starts from the last
        else:
            kernels.fit3d(frames * count, *args)
    if status[0] != kernels.OK:
        check_positions(skeleton, p, plan)         # names the first bad bone and frame
        raise AssertionError(f"fit kernel status {status.tolist()} without a bad position")
    return plan, p, rotation, moved


def _translations(skeleton: Skeleton, plan: FitPlan, p: NDArray[np.float64]
                  ) -> NDArray[np.float64]:
    """Local translations (T, J, D): the observed heads of the placed bones, rest others."""
    translation = np.empty(p.shape)
    translation[:] = skeleton.rest_translation
    translation[:, plan.placed] = p[:, plan.placed]
    return translation


def fit_pose(skeleton: Skeleton, positions: ArrayLike, *, twist: str = "previous",
             up: ArrayLike | None = None, up_axis: ArrayLike | None = None,
             limits: bool = True, names: Sequence[str] | None = None) -> Pose:
    """The pose (batch shape (T,)) of `skeleton` fitted to joint positions (T, J, D), world
    units, D the skeleton's dimension, joints in the skeleton's bone order.

    twist (3D): how a bone with one child (whose direction leaves its twist open) turns
    about its direction: ``"previous"`` the least turn from the last frame (frame 0 from
    rest), ``"rest"`` the least turn from the rest rotation, ``"up"`` the twist that makes
    the bone's `up_axis` (its local axis, (3,) or (J, 3); by default the axis that points
    along `up` in the rest pose) lean toward `up` (world, (3,), (T, 3) or (T, J, 3),
    default +y). 2D bones have no twist: an angle is taken nearest the last frame's
    (``"previous"``) or the rest angle. limits: keep the skeleton's joint limits.
    names: the bone of each column of `positions` when they are not the skeleton's bones
    in order (T, K, D) for K names, e.g. the 22 body joints of HumanML3D on the 24-joint
    SMPL skeleton; bones without a column keep their rest rotation and are no target of
    their parents (a root needs a column, and so does the parent of a bone with one).

    Bones without children to point at keep their rest rotation; roots (and bones with the
    absolute-position flag) get their observed head as translation; everything else keeps
    the setup pose. Quaternions are sign-continuous over frames. ValueError naming the bone
    and frame for non-finite positions or a bone of zero observed length, and for a wrong
    shape.
    """
    plan, p, rotation, _ = _fit(skeleton, positions, twist, up, up_axis, limits, names)
    frames, count, dim = p.shape
    return Pose(_translations(skeleton, plan, p), np.swapaxes(rotation, 0, 1),
                np.broadcast_to(skeleton.rest_scale, (frames, count, dim)),
                np.broadcast_to(skeleton.rest_length, (frames, count)))


def from_positions(skeleton: Skeleton, positions: ArrayLike, fps: float, *,
                   name: str = "positions", twist: str = "previous",
                   up: ArrayLike | None = None, up_axis: ArrayLike | None = None,
                   smooth: float = 0.0, limits: bool = True,
                   names: Sequence[str] | None = None) -> Clip:
    """A clip of `skeleton` fitted to joint positions (T, J, 3), or (T, J, 2) for a 2D
    skeleton: frame f keyed at f / fps seconds, linear keys (slerp for rotations).

    positions: world units, joints in the skeleton's bone order (J = its bone count), or in
    the order of `names`.
    smooth: the standard deviation in seconds of a Gaussian run over the positions before
    the fit (0: none), to calm a pose estimator's jitter. twist, up, up_axis, limits: as
    :func:`fit_pose`, names too. Only the channels that move get tracks: the rotations that leave
    rest, and the translations of the roots (and absolute-position bones). ValueError
    naming the bone and frame for NaN positions, a wrong joint count or a bone of zero
    observed length.
    """
    fps = float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps}")
    if not (np.isfinite(smooth) and smooth >= 0):
        raise ValueError(f"smooth must be a finite number of seconds >= 0, got {smooth}")
    if smooth > 0:
        full, observed = bone_columns(skeleton, positions, names)
        positions = smooth_positions(check_positions(skeleton, full,
                                                     fit_plan(skeleton, observed)),
                                     smooth * fps)
        if observed is not None:
            positions = positions[:, [skeleton.index(n) for n in names]]
    plan, p, rotation, moved = _fit(skeleton, positions, twist, up, up_axis, limits, names)
    frames = p.shape[0]
    times = np.arange(frames) / fps
    times.setflags(write=False)
    rotation.setflags(write=False)
    channel = "angle" if skeleton.dim == 2 else "rotation"
    tracks = []
    for j in np.flatnonzero(moved).tolist():            # bones, not frames
        values = rotation[j] if skeleton.dim == 3 else rotation[j][:, None]
        tracks.append(Track.from_checked(skeleton.names[j], channel, times, values))
    for j in plan.placed.tolist():
        values = np.ascontiguousarray(p[:, j])
        if np.any(values != skeleton.rest_translation[j]):
            values.setflags(write=False)
            tracks.append(Track.from_checked(skeleton.names[j], "translation", times, values))
    order = {n: i for i, n in enumerate(skeleton.names)}
    tracks.sort(key=lambda track: order[track.bone])
    return Clip(name, skeleton, tracks, duration=float(times[-1]))
