"""The checks `bones.load` makes on every reader's Asset before returning it.

Whatever the format, a value that would make forward kinematics non-finite is refused when the
file is read, with a FormatError naming the file and the bone, clip, track or skin: non-finite
rest transforms, limits that clamp to infinity or NaN, rest transforms whose world matrices
overflow (1e300 offsets down a chain), non-finite keys and non-finite skin data. The checks are
vectorised; a skeleton of up to :data:`NUMPY_FK_MAX_BONES` bones has its rest pose's world
matrices computed with NumPy one depth level at a time, so a small file never loads Numba.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from bones.errors import FormatError

if TYPE_CHECKING:
    from bones.anim import Clip
    from bones.io.asset import Asset
    from bones.skeleton.skeleton import Skeleton
    from bones.skin import Skin

#: Skeletons with more bones than this get their rest world matrices from :func:`bones.fk`'s
#: compiled kernel instead of the per-level NumPy evaluation.
NUMPY_FK_MAX_BONES = 2048

#: World entries below 10**this are far from overflowing (float64 reaches 1.8e308).
_SAFE_LOG10 = 300.0
_FINITE_SKELETON = ("rest_translation", "rest_rotation", "rest_scale", "rest_length",
                    "limit_axis", "limit_swing")
#: (lower, upper) limit pairs: a lower limit may be -inf (no limit) but not +inf or NaN, an
#: upper one +inf but not -inf or NaN.
_LIMITS = (("min_angle", "max_angle"), ("limit_min", "limit_max"))
#: Bézier controls are left out: the Track checks those its segments use, and the others
#: are never evaluated.
_TRACK_ARRAYS = ("times", "values", "in_tangents", "out_tangents")
_SKIN_FLOATS = ("positions", "weights", "inverse_bind", "normals", "uv", "colors")


def _first(mask: NDArray[np.bool_]) -> int:
    """The first index along axis 0 where `mask` (any shape) holds anywhere."""
    rows = mask.reshape(len(mask), -1).any(axis=1)
    return int(np.flatnonzero(rows)[0])


def check_asset(asset: Asset, path: str | os.PathLike | None,
                checked: frozenset[str] = frozenset()) -> None:
    """Raise a FormatError naming `path` and the place if anything in `asset` is not finite
    or makes the rest pose's forward kinematics non-finite. checked: the parts that the
    reader has already checked, left out here: ``"skeleton values"`` (finite rest
    transforms, lengths and limit axes and swings, and limits that clamp to finite values),
    ``"clips"`` (finite keys, tangents, event times and durations) and ``"skins"`` (finite
    skin values). The rest pose's world transforms are always checked."""
    check_skeleton(asset.skeleton, path, values_checked="skeleton values" in checked)
    if "clips" not in checked:
        for clip in asset.clips.values():
            check_clip(clip, path)
    if "skins" not in checked:
        for k, skin in enumerate(asset.skins):
            check_skin(skin, k, path)


def check_skeleton(skeleton: Skeleton, path: str | os.PathLike | None, *,
                   values_checked: bool = False) -> None:
    """Finite rest transforms and limits (unless `values_checked`: the reader has checked
    them), and a rest pose whose world matrices and bone tips are finite."""
    names = skeleton.names
    if not names:
        return
    if not values_checked and not _skeleton_values_sound(skeleton):
        for what in _FINITE_SKELETON:
            bad = ~np.isfinite(getattr(skeleton, what))
            if bad.any():
                raise FormatError(f"bone {names[_first(bad)]!r}: {what} is not finite", path)
        for low, high in _LIMITS:
            lo, hi = getattr(skeleton, low), getattr(skeleton, high)
            bad = np.isnan(lo) | np.isnan(hi) | (lo == np.inf) | (hi == -np.inf)
            if bad.any():
                i = _first(bad)
                raise FormatError(f"bone {names[i]!r}: limits [{lo[i]}, {hi[i]}] would clamp "
                                  f"its angle to a value that is not finite", path)
    if rest_stays_finite(skeleton):
        return
    world = rest_world(skeleton)
    dim = skeleton.dim
    with np.errstate(all="ignore"):
        tips = world[:, :dim, dim] + world[:, :dim, 0] * skeleton.rest_length[:, None]
    bad = ~(np.isfinite(world).all(axis=(1, 2)) & np.isfinite(tips).all(axis=1))
    if bad.any():
        raise FormatError(f"bone {names[_first(bad)]!r}: its rest pose's world transform "
                          "overflows (translations, scales or lengths too large to compose "
                          "along the chain)", path)


def _skeleton_values_sound(skeleton: Skeleton) -> bool:
    """Whether every field of :data:`_FINITE_SKELETON` is finite and every limit pair of
    :data:`_LIMITS` has a lower limit below +inf and an upper one above -inf (NaN fails
    both): the checks of :func:`check_skeleton` in a few array passes, for the common case
    where they all hold."""
    rows = len(skeleton.names)
    fields = np.concatenate([getattr(skeleton, what).reshape(rows, -1)
                             for what in _FINITE_SKELETON], axis=1)
    if not np.isfinite(fields).all():
        return False
    return all(bool((getattr(skeleton, low) < np.inf).all()
                    and (getattr(skeleton, high) > -np.inf).all()) for low, high in _LIMITS)


def rest_stays_finite(skeleton: Skeleton) -> bool:
    """Whether the rest pose's world matrices and bone tips are finite for certain, from a
    bound instead of FK: going down a level multiplies the linear part by at most the largest
    |scale| (times the largest |q|² of the rest quaternions, in case they are not unit) and
    adds at most the largest |translation| (1-norm) plus |length| times that, so every entry
    is within depth × step × factor**depth. False means "could overflow" (FK decides).
    Takes finite rest values (checked before)."""
    depth = int(skeleton.depths.max(initial=0)) + 1
    factor = max(1.0, float(np.abs(skeleton.rest_scale).max(initial=0.0)))
    if skeleton.dim == 3:
        squares = np.einsum("ij,ij->i", skeleton.rest_rotation, skeleton.rest_rotation)
        factor *= max(1.0, float(squares.max(initial=0.0)))
    step = float(np.abs(skeleton.rest_translation).sum(axis=-1).max(initial=0.0)) \
        + float(np.abs(skeleton.rest_length).max(initial=0.0))
    return depth * math.log10(factor) + math.log10(4.0 * depth * step + 1.0) < _SAFE_LOG10


def rest_world(skeleton: Skeleton) -> NDArray[np.float64]:
    """World matrices of the rest pose, shape (J, D+1, D+1), float64; entries may be inf or
    NaN where the composition overflows (no warning is issued). Up to
    :data:`NUMPY_FK_MAX_BONES` bones by :func:`bones.pose.fk.fk_numpy`, more by the kernel."""
    from bones.pose.fk import fk, fk_numpy

    evaluate = fk_numpy if skeleton.n_bones <= NUMPY_FK_MAX_BONES else fk
    with np.errstate(all="ignore"):
        return evaluate(skeleton, skeleton.rest_pose())


def check_clip(clip: Clip, path: str | os.PathLike | None) -> None:
    """Finite key times, values and tangents (given or derived for smooth segments), event
    times and duration."""
    if not np.isfinite(clip.duration):
        raise FormatError(f"clip {clip.name!r}: duration {clip.duration} is not finite", path)
    if not _tracks_finite(clip):
        _raise_first_bad_key(clip, path)
    for k, event in enumerate(clip.events):
        if not np.isfinite(event.time):
            raise FormatError(f"clip {clip.name!r} event {k}: time is not finite", path)


def _track_arrays(clip: Clip) -> list[NDArray]:
    """The arrays of every track :func:`check_clip` checks, non-empty ones only."""
    out = []
    for track in clip.tracks:
        for what in _TRACK_ARRAYS:
            arr = getattr(track, what, None)
            if arr is not None and np.asarray(arr).size:
                out.append(np.asarray(arr))
    return out


def _block(arr: NDArray) -> NDArray:
    """The float array that `arr` is a view of, else `arr` itself."""
    base = arr.base
    return base if isinstance(base, np.ndarray) and base.dtype.kind == "f" else arr


def _tracks_finite(clip: Clip) -> bool:
    """Whether every key time, value and tangent of the clip is finite, looking at each
    array once however many tracks share it, and with one pass over a float block whose
    views the tracks are (readers build a clip's keys as one block) where those views make
    up at least half of it. False may also mean that the part of such a block outside the
    tracks is not finite (the caller then looks track by track)."""
    members: dict[int, dict[int, NDArray]] = {}
    blocks: dict[int, NDArray] = {}
    for arr in _track_arrays(clip):
        whole = _block(arr)
        blocks[id(whole)] = whole
        members.setdefault(id(whole), {})[id(arr)] = arr
    for key, views in members.items():
        whole = blocks[key]
        if 2 * sum(a.size for a in views.values()) >= whole.size:
            if not np.isfinite(whole).all():
                return False
        elif not all(np.isfinite(a).all() for a in views.values()):
            return False
    return True


def _raise_first_bad_key(clip: Clip, path: str | os.PathLike | None) -> None:
    """The FormatError naming the first track and key whose time, value or tangent is not
    finite, if any."""
    names = clip.skeleton.names
    for i, track in enumerate(clip.tracks):
        for what in _TRACK_ARRAYS:
            arr = getattr(track, what, None)
            if arr is None or np.asarray(arr).size == 0:
                continue
            bad = ~np.isfinite(np.asarray(arr, dtype=np.float64))
            if bad.any():
                raise FormatError(f"clip {clip.name!r} bone {names[int(clip.bone_ids[i])]!r} "
                                  f"{track.channel} track: {what} of key {_first(bad)} is not "
                                  "finite", path)


def check_skin(skin: Skin, k: int, path: str | os.PathLike | None) -> None:
    """Finite positions, weights, bind matrices, normals, UVs and colours."""
    for what in _SKIN_FLOATS:
        arr = getattr(skin, what)
        if arr is None or arr.size == 0:
            continue
        bad = ~np.isfinite(arr)
        if bad.any():
            item = "bone" if what == "inverse_bind" else "vertex"
            raise FormatError(f"skin {k} ({skin.name!r}): {what} of {item} {_first(bad)} is "
                              "not finite", path)
