"""`retarget`: a clip moved from one skeleton onto another, part by humanoid part.

The transfer, for every frame at once:

1. Both skeletons are put in a reference pose (their rest poses, both T-posed, or a frame of
   the clip against the target's rest pose) and their body frames found (left, up, forward:
   :func:`bones.retarget.reference.body_frame`); ``turn`` rotates the source's body frame
   onto the target's (a quarter turn between a Z-up and a Y-up rig, else the identity).
2. Each mapped target bone k (a humanoid part of both maps, a pair given in ``map``, or a
   bone outside the humanoid that both skeletons name alike) following source bone j gets
   the world rotation ``turn · S_j(t) · S_j(ref)⁻¹ · turn⁻¹ · T_k(ref)``: the source bone's
   world rotation away from its reference, carried over in the target's frame onto the
   target bone's reference.
   Bone rolls, axis conventions and A- against T-poses drop out, since only the change from
   the reference moves across. Unmapped target bones keep their reference local rotation.
3. The hips' world position moves across in the target's frame, scaled by the ratio of the
   leg lengths (``root="scale"``), as it is (``"keep"``) or with the horizontal travel taken
   out (``"in_place"``: the hips stay above their reference spot, up and down motion kept).
4. Optionally (``plant_feet``), feet that rest on the ground in the source are held still on
   the target with two-bone IK (:mod:`bones.retarget.planting`).

Local translations other than the hips', and scales and lengths, stay the target's.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from bones.anim.clip import Clip
from bones.anim.track import CHANNELS, Track
from bones.math import quaternion as quat
from bones.pose.fk import fk
from bones.pose.pose import Pose
from bones.retarget import planting
from bones.retarget.bonemap import BoneMap, map_bones
from bones.retarget.planting import CONTACT_HEIGHT, CONTACT_SPEED
from bones.retarget.profile import RETARGET_REQUIRED, ROOT_MODES
from bones.retarget.reference import (
    body_frame,
    leg_length,
    positions,
    tpose,
    world_rotations,
)
from bones.skeleton.skeleton import ABSOLUTE_ANGLE, Skeleton

#: The tutorial's 2D fighters have no feet: a 2D retarget needs the hips and the legs.
_REQUIRED_2D = ("hips", "leftUpperLeg", "leftLowerLeg", "rightUpperLeg", "rightLowerLeg")


def retarget(clip: Clip, source_skeleton: Skeleton, target_skeleton: Skeleton,
             map: Mapping[str, str | None] | None = None,
             reference: str | int | tuple[str | int, str] = "rest",
             root: str = "scale", *, plant_feet: bool = False, name: str | None = None,
             source_map: BoneMap | None = None, target_map: BoneMap | None = None,
             contact_height: float = CONTACT_HEIGHT, contact_speed: float = CONTACT_SPEED
             ) -> Clip:
    """The clip moved onto `target_skeleton` (see the module for the method): a new Clip
    keyed at the source clip's key times, with a rotation track for every target bone that
    moves and a translation track for the hips.

    clip: a clip of `source_skeleton` (same bone names). map: source bone name -> target
    bone name for pairs that the automatic bone maps (:func:`bones.retarget.map_bones`) get
    wrong or miss; None as a value drops the source bone. reference: ``"rest"`` (both rest
    poses), ``"tpose"`` (both T-posed first, for rigs whose rest poses differ: A-pose against
    T-pose), a frame number of the clip's key times (the source's pose there matched to the
    target's rest pose), or a pair (source's, target's) of those, e.g. ``("rest", "tpose")``
    to T-pose only the target. root: ``"scale"``, ``"keep"`` or ``"in_place"``. plant_feet: hold
    the feet still on the target while they rest on the ground in the source (3D): a foot
    rests where it is within `contact_height` leg lengths of the lowest foot height of the
    clip and slower than `contact_speed` leg lengths per second (see
    :mod:`bones.retarget.planting`). name: the new clip's name (the source's by default).
    source_map / target_map: bone maps to use instead of the automatic ones.

    ValueError naming the bone for a map naming a bone either skeleton lacks, a skeleton
    missing the hips or a leg, or a clip that does not belong to `source_skeleton`.
    """
    src, tgt = source_skeleton, target_skeleton
    if clip.skeleton.names != src.names:
        raise ValueError(f"retarget: clip {clip.name!r} animates a skeleton of "
                         f"{clip.skeleton.n_bones} bones that is not source_skeleton")
    if src.dim != tgt.dim:
        raise ValueError(f"retarget: the source is {src.dim}D, the target {tgt.dim}D")
    if root not in ROOT_MODES:
        raise ValueError(f"retarget: root must be one of {', '.join(ROOT_MODES)}, got {root!r}")
    if plant_feet and tgt.dim != 3:
        raise ValueError("retarget: foot planting is for 3D skeletons")
    smap = map_bones(src) if source_map is None else source_map
    tmap = map_bones(tgt) if target_map is None else target_map
    smap, tmap, pairs = _pairs(smap, tmap, map)
    for which, bmap in (("source", smap), ("target", tmap)):
        needed = RETARGET_REQUIRED if src.dim == 3 else _REQUIRED_2D
        for humanoid in needed:
            if humanoid not in bmap.bones:
                raise ValueError(f"retarget: the {which} skeleton has no bone for {humanoid!r} "
                                 f"(give it with map=...; unmapped: "
                                 f"{', '.join(bmap.unmapped) or 'none'})")
    times, shared = _key_times(clip)
    hips_path = _path_to(src, smap.id("hips"))
    poses = None if src.dim == 3 and shared and not plant_feet else clip.sample(times)
    ref_s, ref_t = _references(clip, src, tgt, smap, tmap, times, reference)
    source, target = _Reference(smap, ref_s), _Reference(tmap, ref_t)
    if src.dim == 3:
        frames = (_key_frames(clip, hips_path) if poses is None else
                  _Frames(poses.rotation, np.ascontiguousarray(poses.translation[:, hips_path]),
                          np.ascontiguousarray(poses.length[:, hips_path])))
        rotation, moves, hips = _transfer_3d(source, target, pairs, frames, hips_path)
    else:
        rotation, hips = _transfer_2d(source, target, pairs, poses)
        moves = np.any(rotation != tgt.rest_rotation[:, None], axis=1)
    hips_world = _root_path(hips, source, target, root)
    hips_id = tmap.id("hips")
    hips_local = _hips_local(tgt, rotation, hips_id, hips_world)
    if plant_feet:
        rotation = planting.plant_feet(
            source, target, poses, times, rotation, hips_local,
            contact_height=contact_height, contact_speed=contact_speed)
        moves = np.any(rotation != tgt.rest_rotation[:, None], axis=(1, 2))
    return _clip(name or clip.name, clip, tgt, times, rotation, moves, hips_id, hips_local)


class _Reference:
    """One side of a retarget in its reference pose: the bone map, the pose, its world
    heads (J, D), body frame (3, 3; 3D) and leg length."""

    def __init__(self, bone_map: BoneMap, pose: Pose) -> None:
        skeleton = bone_map.skeleton
        self.skeleton = skeleton
        self.map = bone_map
        self.pose = pose
        self.heads = positions(skeleton, pose)
        self.frame = body_frame(bone_map, self.heads) if skeleton.dim == 3 else np.eye(2)
        self.leg = leg_length(bone_map, self.heads, skeleton.rest_length)


# --------------------------------------------------------------------------- maps
def _pairs(smap: BoneMap, tmap: BoneMap, overrides: Mapping[str, str | None] | None
           ) -> tuple[BoneMap, BoneMap, dict[int, int]]:
    """The maps with the user's pairs worked in, and target bone id -> source bone id."""
    src, tgt = smap.skeleton, tmap.skeleton
    s_bones, t_bones = dict(smap.bones), dict(tmap.bones)
    direct: dict[str, str | None] = {}
    for s_name, t_name in (overrides or {}).items():
        if s_name not in src:
            raise ValueError(f"retarget map: source bone {s_name!r} is not in the source "
                             "skeleton")
        if t_name is not None and t_name not in tgt:
            raise ValueError(f"retarget map: target bone {t_name!r} (for source bone "
                             f"{s_name!r}) is not in the target skeleton")
        direct[s_name] = t_name
        role = next((h for h, b in s_bones.items() if b == s_name), None)
        if role is not None:
            if t_name is None:
                del s_bones[role]
            else:
                for h in [h for h, b in t_bones.items() if b == t_name]:
                    del t_bones[h]
                t_bones[role] = t_name
    smap = BoneMap(src, s_bones, smap.unmapped)
    tmap = BoneMap(tgt, t_bones, tmap.unmapped)
    pairs = {tgt.index(t_bones[h]): src.index(b) for h, b in s_bones.items() if h in t_bones}
    # bones outside the humanoid that both skeletons name alike follow each other
    paired = {src.names[j] for j in pairs.values()}
    taken = set(pairs)
    for s_name in src.names:
        k = tgt.find(s_name)
        if s_name not in paired and k is not None and k not in taken:
            pairs[k] = src.index(s_name)
    for s_name, t_name in direct.items():
        s_id = src.index(s_name)
        for k in [k for k, j in pairs.items() if j == s_id]:
            del pairs[k]
        if t_name is not None:
            pairs[tgt.index(t_name)] = s_id
    return smap, tmap, pairs


# --------------------------------------------------------------------------- frames
def key_times(clip: Clip) -> NDArray[np.float64]:
    """The times (K,) seconds a clip is keyed at: its tracks' shared key times, or the union
    of them where they differ (the clip's start and end where it has no keys)."""
    return _key_times(clip)[0]


def _key_times(clip: Clip) -> tuple[NDArray[np.float64], bool]:
    """(:func:`key_times`, whether every track is keyed at exactly those times)."""
    tracks = clip.tracks
    if not tracks:
        return (np.array([0.0, clip.duration]) if clip.duration > 0 else np.zeros(1)), False
    first = tracks[0].times
    if all(t.times is first or (t.times.shape == first.shape and np.array_equal(t.times, first))
           for t in tracks[1:]):
        return np.array(first), True
    return np.unique(np.concatenate([t.times for t in tracks])), False


class _Frames(NamedTuple):
    """What the 3D transfer reads of the source's frames: local rotations (F, Js, 4), and
    the local translations (F, H, 3) and lengths (F, H) of the H bones from the root to the
    hips."""

    rotation: NDArray[np.float64]
    path_translation: NDArray[np.float64]
    path_length: NDArray[np.float64]


def _key_frames(clip: Clip, path: NDArray[np.int64]) -> _Frames:
    """The clip at its shared key times, read from the keys (what sampling there gives, as
    every curve passes through its keys)."""
    sk = clip.skeleton
    frames = len(clip.tracks[0].times)
    rotation = np.empty((frames, sk.n_bones, 4))
    rotation[:] = sk.rest_rotation
    translation = np.empty((frames, len(path), 3))
    translation[:] = sk.rest_translation[path]
    length = np.empty((frames, len(path)))
    length[:] = sk.rest_length[path]
    slot = {b: n for n, b in enumerate(path.tolist())}
    for bone, track in zip(clip.bone_ids.tolist(), clip.tracks, strict=True):
        field, first, _, width = CHANNELS[track.channel]
        if field == "rotation":
            rotation[:, bone] = track.eval_values
        elif field == "translation" and bone in slot:
            translation[:, slot[bone], first:first + width] = track.values
        elif field == "length" and bone in slot:
            length[:, slot[bone]] = track.values[:, 0]
    return _Frames(rotation, translation, length)


def _references(clip: Clip, src: Skeleton, tgt: Skeleton, smap: BoneMap, tmap: BoneMap,
                times: NDArray[np.float64], reference: Any) -> tuple[Pose, Pose]:
    """(source reference pose, target reference pose), unbatched, for `reference`: "rest",
    "tpose", a frame number (against the target's rest pose) or a pair (source's, target's)
    of "rest" / "tpose" (the source's may also be a frame number)."""
    if isinstance(reference, tuple | list) and len(reference) == 2:
        source, target = reference
        if target not in ("rest", "tpose"):
            raise ValueError(f"retarget: the target's reference must be 'rest' or 'tpose', got "
                             f"{target!r}")
    elif reference in ("rest", "tpose"):
        source = target = reference
    else:
        source, target = reference, "rest"
    return (_reference(clip, src, smap, times, source),
            tgt.rest_pose() if target == "rest" else tpose(tgt, tmap))


def _reference(clip: Clip, skeleton: Skeleton, bone_map: BoneMap, times: NDArray[np.float64],
               reference: Any) -> Pose:
    """The source's reference pose: its rest pose, its T-pose or the clip at a key."""
    if isinstance(reference, str) and reference in ("rest", "tpose"):
        return skeleton.rest_pose() if reference == "rest" else tpose(skeleton, bone_map)
    if isinstance(reference, bool) or not isinstance(reference, int | np.integer):
        raise ValueError(f"retarget: reference must be 'rest', 'tpose', a frame number or a "
                         f"(source, target) pair of them, got {reference!r}")
    frames = len(times)
    if not -frames <= int(reference) < frames:
        raise ValueError(f"retarget: reference frame {reference} is outside the clip's "
                         f"{frames} frames")
    return clip.sample(float(times[int(reference)]))


# --------------------------------------------------------------------------- 3D
def _transfer_3d(source: _Reference, target: _Reference, pairs: dict[int, int],
                 frames: _Frames, hips_path: NDArray[np.int64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """Target local rotations (Jt, F, 4), which target bones move (Jt,), and the source hips'
    world positions (F, 3)."""
    from bones.retarget._kernels import transfer3d

    src, tgt = source.skeleton, target.skeleton
    turn = body_turn(source, target)
    gs = world_rotations(src, source.pose.rotation)
    gt = world_rotations(tgt, target.pose.rotation)
    target_source = np.full(tgt.n_bones, -1, dtype=np.int64)
    post = np.zeros((tgt.n_bones, 4))
    post[:, 0] = 1.0
    if pairs:
        ks = np.fromiter(pairs, dtype=np.int64)
        js = np.array([pairs[k] for k in ks.tolist()], dtype=np.int64)
        target_source[ks] = js
        post[ks] = quat.multiply(quat.multiply(quat.conjugate(gs[js]), quat.conjugate(turn)),
                                 gt[ks])
    count = frames.rotation.shape[0]
    out = np.empty((tgt.n_bones, count, 4))
    hips = np.empty((count, 3))
    moves = np.empty(tgt.n_bones, dtype=np.int64)
    transfer3d(count * (src.n_bones + tgt.n_bones),
               frames.rotation, frames.path_translation, frames.path_length,
               np.ascontiguousarray(src.parents), _absolute(src), hips_path,
               target_source, np.ascontiguousarray(turn), post,
               np.ascontiguousarray(target.pose.rotation), np.ascontiguousarray(tgt.parents),
               _absolute(tgt), np.ascontiguousarray(tgt.rest_rotation), out, hips, moves)
    return out, moves.astype(bool), hips


def body_turn(source: _Reference, target: _Reference) -> NDArray[np.float64]:
    """The rotation (4,) taking the source's body frame in its reference pose onto the
    target's."""
    return quat.from_matrix(target.frame @ source.frame.T)


def _absolute(skeleton: Skeleton) -> NDArray[np.int64]:
    return ((skeleton.flags & ABSOLUTE_ANGLE) != 0).astype(np.int64)


def _path_to(skeleton: Skeleton, bone: int) -> NDArray[np.int64]:
    """Bone ids from the root down to `bone`, (H,)."""
    return np.array([*reversed(skeleton.ancestors(bone)), bone], dtype=np.int64)


# --------------------------------------------------------------------------- 2D
def _transfer_2d(source: _Reference, target: _Reference, pairs: dict[int, int], poses: Pose
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """2D: target local angles (Jt, F) and source hips world positions (F, 2). A mapped bone's
    world angle is its reference one plus the source bone's turn from its reference."""
    src, tgt = source.skeleton, target.skeleton
    ref_s, ref_t = source.pose, target.pose
    ws = _world_angles(src, poses.rotation)
    ws_ref = _world_angles(src, ref_s.rotation)
    wt_ref = _world_angles(tgt, ref_t.rotation)
    frames = poses.shape[0]
    world = np.empty((frames, tgt.n_bones))
    local = np.empty((frames, tgt.n_bones))
    absolute = _absolute(tgt).astype(bool)
    for k in range(tgt.n_bones):        # bones in parent-first order, frames vectorised
        p = int(tgt.parents[k])
        follows = p >= 0 and not absolute[k]
        j = pairs.get(k)
        if j is None:
            world[:, k] = ref_t.rotation[k] + (world[:, p] if follows else 0.0)
        else:
            world[:, k] = ws[:, j] - ws_ref[j] + wt_ref[k]
        local[:, k] = world[:, k] - (world[:, p] if follows else 0.0)
    hips = positions(src, poses)[:, source.map.id("hips")]
    return local.T.copy(), hips


def _world_angles(skeleton: Skeleton, angle: NDArray[np.float64]) -> NDArray[np.float64]:
    world = np.array(angle, dtype=np.float64)
    absolute = _absolute(skeleton).astype(bool)
    for level in skeleton.levels:
        parents = skeleton.parents[level]
        follow = (parents >= 0) & ~absolute[level]
        world[..., level[follow]] += world[..., parents[follow]]
    return world


# --------------------------------------------------------------------------- root motion
def _root_path(hips: NDArray[np.float64], source: _Reference, target: _Reference, root: str
               ) -> NDArray[np.float64]:
    """The target hips' world positions (F, D) from the source's (F, D)."""
    if source.skeleton.dim == 3:
        moved = hips @ quat.to_matrix(body_turn(source, target)).T
        up = target.frame[:, 1]
    else:
        moved = hips.copy()
        up = np.array([0.0, 1.0])
    if root == "keep":
        return moved
    moved = moved * (target.leg / source.leg)
    if root == "in_place":
        spot = target.heads[target.map.id("hips")]
        moved = spot - up * (spot @ up) + np.outer(moved @ up, up)
    return moved


def _hips_local(tgt: Skeleton, rotation: NDArray[np.float64], hips: int,
                world: NDArray[np.float64]) -> NDArray[np.float64]:
    """Local translations (F, D) putting the target hips at world positions (F, D) under
    their ancestors as the retargeted `rotation` (Jt, F, 4) or angles (Jt, F) turn them,
    with the target's rest translations, scales and lengths."""
    path = _path_to(tgt, hips)[:-1]
    if path.size == 0:
        return world
    dim = tgt.dim
    turns = rotation[path]
    if np.all(turns == turns[:, :1]):
        turns = turns[:, :1]            # still ancestors: one frame serves every frame
    sub = Skeleton.from_checked(tuple(tgt.names[b] for b in path.tolist()),
                                np.arange(-1, path.size - 1, dtype=np.int64), dim=dim,
                                rest_translation=np.array(tgt.rest_translation[path]),
                                rest_rotation=np.array(tgt.rest_rotation[path]),
                                rest_scale=np.array(tgt.rest_scale[path]))
    sub = sub.replace(rest_length=tgt.rest_length[path], flags=tgt.flags[path])
    pose = Pose(tgt.rest_translation[path], np.moveaxis(turns, 0, 1), tgt.rest_scale[path],
                tgt.rest_length[path])
    last = fk(sub, pose)[:, -1]
    origin = last[:, :dim, dim] + last[:, :dim, 0] * tgt.rest_length[path[-1]]
    inv = np.linalg.inv(last[:, :dim, :dim])
    return np.einsum("fij,fj->fi", inv, world - origin) if len(inv) > 1 else (
        (world - origin) @ inv[0].T)


# --------------------------------------------------------------------------- the clip
def _clip(name: str, clip: Clip, tgt: Skeleton, times: NDArray[np.float64],
          rotation: NDArray[np.float64], moves: NDArray[np.bool_], hips: int,
          hips_local: NDArray[np.float64]) -> Clip:
    """The new clip: a rotation (angle) track per bone that `moves` (Jt,) from its rest
    value, and the hips' translation. 3D rotations (Jt, F, 4) come unit and sign-aligned
    along F."""
    keys = np.array(times, dtype=np.float64)
    keys.setflags(write=False)
    tracks = []
    if tgt.dim == 3:
        for k in np.flatnonzero(moves).tolist():
            values = rotation[k]
            values.setflags(write=False)
            tracks.append(Track.from_checked(tgt.names[k], "rotation", keys, values))
    else:
        for k in np.flatnonzero(moves).tolist():
            values = np.ascontiguousarray(rotation[k][:, None])
            values.setflags(write=False)
            tracks.append(Track.from_checked(tgt.names[k], "angle", keys, values))
    translation = np.ascontiguousarray(hips_local)
    translation.setflags(write=False)
    tracks.append(Track.from_checked(tgt.names[hips], "translation", keys, translation))
    events = [e for e in clip.events if e.time <= clip.duration]
    return Clip(name, tgt, tracks, duration=max(clip.duration, float(keys[-1])),
                events=events, wrap=clip.wrap, morph_tracks=clip.morph_tracks)
