"""BVH as an Asset reader and writer for `bones.load` / `bones.save`.

Reading gives one clip named after the file (its stem), with a ``rotation`` track (unit
quaternions, slerp between frames) for every joint with rotation channels and a
``translation`` track for every joint with position channels, one key per frame.
``asset.extras["bvh"]`` keeps each joint's channel list, its name as the file spells it and
the frame time, so writing the asset back keeps every joint's channel order. The file's own
Euler values are remembered beside the clip (not in the extras), so that writing it back
keeps each value whose rotation the clip still has: load, save, load, save gives the same
bytes on the second save.

Writing samples one clip at its frame time (the file's, or the spacing of the clip's keys)
and bakes the world motion into BVH joints (:mod:`bones.io.bvh.bake`): rest rotations,
lengths, flags and rest scales (a scaled armature root too) go into the offsets and the
motion, so every joint's world position is kept. A skeleton from elsewhere gets
``Xposition Yposition Zposition Zrotation Yrotation Xrotation`` on roots and on joints whose
offset moves, ``Zrotation Yrotation Xrotation`` on the others, and no channels on leaves
that never turn. What BVH cannot hold is returned as notes naming the bones.
"""

from __future__ import annotations

import weakref
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from bones.anim import Clip, Track
from bones.anim.track import checked_times
from bones.io.asset import Asset
from bones.io.bvh import channels as bvh_channels
from bones.io.bvh import document as bvh
from bones.io.notes import (
    bone_names,
    clip_notes,
    duration_notes,
    limit_notes,
    morph_notes,
    nlerp_notes,
    sampled_curve_notes,
)

if TYPE_CHECKING:
    from bones.io.bvh.bake import BakedMotion
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

#: The BVH document each clip read from a file came from: the writer keeps the file's Euler
#: values where the clip still has their rotations. Weak: it goes with the clip.
_SOURCES: weakref.WeakKeyDictionary[Clip, bvh.BvhDocument] = weakref.WeakKeyDictionary()
#: Rotations closer than this (|q1 - q2| of unit quaternions, about half the angle in
#: radians) are the same rotation for the writer.
SAME_ROTATION = 1e-9

#: A clip's duration may run this part of a frame past its last whole frame (float32 key
#: times read from glTF, say) and still end on that frame.
_FRAME_SLACK = 1e-3


def document_clip(doc: bvh.BvhDocument, name: str) -> Clip:
    """The document's motion as a clip: one key per frame on every channel that moves."""
    times = doc.times
    names = doc.skeleton.names
    pos_joints, positions = bvh_channels.translation_keys(doc.skeleton, doc.channels,
                                                          doc.values)
    if len(times) and np.isfinite(doc.values).all():
        # Known-good arrays: one checked times array for every track, each track's keys a
        # read-only view of one (tracks, frames, C) block, quaternions aligned in one pass.
        times = checked_times(times)
        rot_joints, quats, aligned = bvh_channels.rotation_tracks(doc.channels, doc.values)
        positions.setflags(write=False)
        tracks = [(int(j), 0, Track.from_checked(names[j], "rotation", times, quats[r],
                                                 aligned[r]))
                  for r, j in enumerate(rot_joints)]
        tracks += [(int(j), 1, Track.from_checked(names[j], "translation", times,
                                                  positions[r]))
                   for r, j in enumerate(pos_joints)]
    else:
        rot_joints, rotations = bvh_channels.rotation_keys(doc.channels, doc.values)
        tracks = [(int(j), 0, Track(names[j], "rotation", times, rotations[:, r]))
                  for r, j in enumerate(rot_joints)]
        tracks += [(int(j), 1, Track(names[j], "translation", times, positions[r]))
                   for r, j in enumerate(pos_joints)]
    tracks.sort(key=lambda t: t[:2])
    clip = Clip(name, doc.skeleton, [t for _, _, t in tracks],
                duration=float(times[-1]) if len(times) else 0.0)
    _SOURCES[clip] = doc
    return clip


def read(path: Path, strict: bool) -> Asset:
    doc = bvh.read_document(path, strict)
    clips = {}
    if doc.n_frames:
        clips[path.stem] = document_clip(doc, path.stem)
    names = doc.skeleton.names
    extras = {"bvh": {"channels": dict(zip(names, doc.channels, strict=True)),
                      "file_names": dict(zip(names, doc.file_names, strict=True)),
                      "frame_time": doc.frame_time}}
    return Asset(doc.skeleton, clips, warnings=doc.warnings, source=str(path), format="bvh",
                 extras=extras)


# ------------------------------------------------------------------------------- writing
def _frame_time(clip: Clip | None, known: float | None) -> tuple[float, list[str]]:
    """The frame time: the file's, else the key spacing of the clip (keys read from float32
    files are on their grid to 1e-3 of a frame), else 1/30 s."""
    if known:
        return known, []
    times = [t.times for t in clip.tracks if t.key_count > 1] if clip else []
    if not times:
        return 1.0 / 30.0, []
    step = max(min(float(np.min(np.diff(t))) for t in times), 1e-4)
    end = max(float(t[-1]) for t in times)
    step = end / max(round(end / step), 1)
    off_grid = any(np.any(np.abs(t / step - np.round(t / step)) > 1e-3) for t in times)
    notes = [f"clip {clip.name!r}: keys are not evenly spaced; sampled every {step:.6g} s"] \
        if off_grid else []
    return step, notes


def _channel_list(value: Any) -> bool:
    """Whether `value` is a list of distinct BVH channel names."""
    return isinstance(value, (list, tuple)) and all(
        isinstance(c, str) and c.lower() in bvh_channels.CHANNEL_NAMES for c in value) and len(
        {c.lower() for c in value}) == len(value)


def _joint_name(value: Any) -> bool:
    """Whether `value` can stand after JOINT on one line of a BVH file."""
    return isinstance(value, str) and bool(value.strip()) and not any(
        c in value for c in "\r\n{}")


def _bvh_extras(asset: Asset) -> dict[str, Any]:
    """The asset's BVH extras if they fit its skeleton (a missing entry is a leaf without
    channels: JSON writers drop empty lists), else {}. Extras come from files (a native
    file, a glTF document's extras), so what does not fit is dropped, never trusted."""
    extras = asset.extras.get("bvh")
    if not isinstance(extras, dict) or not isinstance(extras.get("channels"), dict):
        return {}
    channels = extras["channels"]
    s = asset.skeleton
    missing = set(s.names) - set(channels)
    if not channels or set(channels) - set(s.names) or any(s.children(n) for n in missing) \
            or not all(_channel_list(c) for c in channels.values()):
        return {}
    frame_time = extras.get("frame_time")
    if isinstance(frame_time, bool) or not isinstance(frame_time, (int, float)) \
            or not 0 < frame_time < np.inf:
        frame_time = None
    names = extras.get("file_names")
    if not isinstance(names, dict) or not all(v is None or _joint_name(v)
                                              for v in names.values()):
        names = {}
    return {"channels": {n: tuple(channels.get(n, ())) for n in s.names},
            "file_names": names, "frame_time": frame_time}


def source_channels(asset: Asset) -> dict[str, tuple[str, ...]]:
    """Each joint's BVH channels where the asset came from BVH: its BVH extras if they fit
    the skeleton, else the file its first clip was read from if that has the skeleton's
    joints; {} otherwise."""
    extras = _bvh_extras(asset)
    if extras:
        return extras["channels"]
    clip = next(iter(asset.clips.values()), None)
    source = _SOURCES.get(clip) if clip is not None else None
    if source is None or source.skeleton.names != asset.skeleton.names:
        return {}
    return dict(zip(source.skeleton.names, source.channels, strict=True))


#: Scales that stay within this (relative) over a clip are constant: float32 files wobble.
SCALE_TOLERANCE = 1e-6


def _held_scale(skeleton: Skeleton, pose: Pose) -> tuple[Pose, list[str]]:
    """The pose with every bone's scale held at one value, and notes: BVH has no scale
    channels. A scale that changes over the frames (beyond :data:`SCALE_TOLERANCE`) is
    animated and set back to the rest scale; one that does not is held at its first frame's
    value, and baked into the offsets like a rest scale."""
    scale = pose.scale
    first = scale[:1]
    animated = np.any(np.abs(scale - first) > SCALE_TOLERANCE * np.maximum(1.0, np.abs(first)),
                      axis=(0, 2))
    held = np.broadcast_to(np.where(animated[:, None], skeleton.rest_scale, first[0]),
                           scale.shape)
    notes = []
    if np.any(animated):
        notes.append("BVH has no scale channels: the animated scale of "
                     f"{bone_names(skeleton, animated)} was dropped (the rest scale is kept)")
    scaled = np.any(np.abs(held[0] - 1.0) > SCALE_TOLERANCE, axis=-1)
    if np.any(scaled):
        notes.append("BVH has no scale: the scale of " + bone_names(skeleton, scaled)
                     + " is baked into the joints' offsets and positions")
    return pose.replace(scale=np.ascontiguousarray(held)), notes


def _default_channels(skeleton: Skeleton, moved: NDArray[np.bool_],
                      turns: NDArray[np.bool_]) -> list[tuple[str, ...]]:
    """Position and rotation channels on roots and joints that move, rotation channels on
    the others, none on leaves that never turn."""
    out: list[tuple[str, ...]] = []
    for j in range(skeleton.n_bones):
        if skeleton.parents[j] < 0 or moved[j]:
            out.append(bvh.DEFAULT_ROOT_CHANNELS)
        elif not skeleton.children(j) and not turns[j]:
            out.append(())
        else:
            out.append(bvh.DEFAULT_CHANNELS)
    return out


def _positions_added(channels: list[tuple[str, ...]], moved: NDArray[np.bool_]
                     ) -> NDArray[np.bool_]:
    """Give position channels to the joints that move but lack one (in place); which did."""
    added = np.zeros(len(channels), dtype=bool)
    for j in np.flatnonzero(moved):
        have = {c.lower() for c in channels[j]}
        if not {"xposition", "yposition", "zposition"} <= have:
            turns = tuple(c for c in channels[j] if c.lower().endswith("rotation"))
            channels[j] = ("Xposition", "Yposition", "Zposition", *turns)
            added[j] = True
    return added


def _rotations_widened(skeleton: Skeleton, channels: list[tuple[str, ...]],
                       rotation: NDArray[np.float64], values: NDArray[np.float64]
                       ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Give three rotation channels (in place) to the joints whose rotation their channels
    cannot spell (fewer than three axes): those with children or with a rotation channel.
    Returns (widened, unturned): which did, and the leaves without rotation channels whose
    turn is therefore not written (it moves no joint)."""
    joints, spelt = bvh_channels.rotation_keys(tuple(channels), values)
    have = np.zeros((skeleton.n_bones, rotation.shape[0], 4))
    have[..., 0] = 1.0
    have[joints] = np.swapaxes(spelt, 0, 1)
    want = np.swapaxes(rotation, 0, 1)
    off = np.minimum(np.linalg.norm(have - want, axis=-1),
                     np.linalg.norm(have + want, axis=-1)).max(axis=-1, initial=0.0)
    keeps = np.zeros(skeleton.n_bones, dtype=bool)
    keeps[skeleton.parents[skeleton.parents >= 0]] = True
    keeps[joints] = True
    mismatch = off > SAME_ROTATION
    widened = mismatch & keeps
    for j in np.flatnonzero(widened):
        channels[j] = tuple(c for c in channels[j] if c.lower().endswith("position")) \
            + bvh.DEFAULT_CHANNELS
    return widened, mismatch & ~keeps


def _keep_source_values(clip: Clip | None, skeleton: Skeleton, channels: tuple[tuple[str, ...],
                        ...], frame_time: float, values: NDArray[np.float64],
                        rotation: NDArray[np.float64], size: float) -> None:
    """Put the file's own values back into `values` (F, C) where the clip came from a BVH
    file with the same joints, channels and frames and still has the value's rotation (or
    position, to 1e-9 of the figure's size): keeps angles such as 350 degrees or the file's
    choice at gimbal lock."""
    source = _SOURCES.get(clip) if clip is not None else None
    if source is None or source.values.shape != values.shape \
            or source.skeleton.names != skeleton.names or source.channels != channels \
            or source.frame_time != frame_time:
        return
    joints, have = bvh_channels.rotation_keys(channels, source.values)
    want = rotation[:, joints]  # (F, R, 4)
    same = np.minimum(np.linalg.norm(have - want, axis=-1),
                      np.linalg.norm(have + want, axis=-1)) <= SAME_ROTATION  # (F, R)
    row = np.full(skeleton.n_bones, -1, dtype=np.int64)
    row[joints] = np.arange(len(joints))
    cols = bvh_channels.layout(channels)
    col_joint = np.array([j for _, j, _, _ in cols], dtype=np.int64)
    turns = np.array([kind == "rotation" for _, _, kind, _ in cols], dtype=bool)
    kept_turn = same[:, np.maximum(row[col_joint], 0)] if len(joints) else False
    keep = np.where(turns, kept_turn, np.abs(source.values - values) <= 1e-9 * size)
    values[keep] = source.values[keep]


def _sampled_pose(asset: Asset, clip: Clip | None, frame_time: float) -> tuple[Pose, list[str]]:
    """The first clip sampled every frame (the setup pose as one frame without a clip), with
    every bone's scale held (:func:`_held_scale`), and notes on what that and the rest of the
    asset lose."""
    s = asset.skeleton
    notes = limit_notes("BVH", s)
    if clip is None:
        pose = s.rest_pose().broadcast_to((1,))
    else:
        count = int(np.floor(clip.duration / frame_time + _FRAME_SLACK)) + 1
        times = np.arange(count) * frame_time
        notes += clip_notes("BVH", clip)
        notes += duration_notes("BVH", clip, float(times[-1]), "frame",
                                slack=_FRAME_SLACK * frame_time)
        notes += sampled_curve_notes("BVH", clip, ("linear",), 1.0 / frame_time)
        notes += nlerp_notes("BVH", clip, "frames")
        pose = clip.sample(times)
    if np.any(s.rest_length) or np.any(pose.length):
        notes.append("BVH joints have no length: bone lengths were folded into the "
                     "children's offsets")
    pose, more = _held_scale(s, pose)
    notes += more
    if np.any(s.flags):
        notes.append("BVH has no absolute-angle or absolute-position flags: those of "
                     + bone_names(s, s.flags != 0) + " are baked into the motion")
    if asset.skins:
        notes.append(f"BVH holds no meshes: {len(asset.skins)} skin(s) not written")
    return pose, notes


def _channels_for(skeleton: Skeleton, extras: dict[str, Any], motion: BakedMotion
                  ) -> tuple[list[tuple[str, ...]], tuple[str, ...], NDArray[np.float64],
                             list[str]]:
    """Each joint's channels (the extras' where they fit, else defaults, widened where they
    cannot hold the motion), its name in the file, the channel values and notes."""
    s = skeleton
    notes = []
    moved = np.any(np.abs(motion.translation - motion.offset) > 1e-9 * motion.size,
                   axis=(0, 2))
    if extras:
        channels = [tuple(extras["channels"][n]) for n in s.names]
        names = tuple(extras.get("file_names", {}).get(n) or n for n in s.names)
        added = _positions_added(channels, moved)
        if np.any(added):
            notes.append("joints without position channels cannot move: position channels "
                         f"were added to {bone_names(s, added)}")
    else:
        turns = np.any(np.abs(np.abs(motion.rotation[..., 0]) - 1.0) > 1e-12, axis=0)
        channels = _default_channels(s, moved, turns)
        names = s.names
    values = bvh_channels.pose_to_channels(tuple(channels), motion.translation, motion.rotation)
    widened, unturned = _rotations_widened(s, channels, motion.rotation, values)
    if np.any(unturned):
        notes.append("BVH End Sites do not turn: the rotation of " + bone_names(s, unturned)
                     + " was not written")
    if np.any(widened):
        notes.append("joints whose rotation channels cannot hold their turn got three: "
                     + bone_names(s, widened))
        values = bvh_channels.pose_to_channels(tuple(channels), motion.translation,
                                               motion.rotation)
    return channels, names, values, notes


def asset_document(asset: Asset) -> tuple[bvh.BvhDocument, list[str]]:
    """The BVH document of an asset's skeleton and first clip, and notes on what is lost."""
    from bones.io.bvh.bake import bake  # FK and its kernels: for writing only

    s = asset.skeleton
    bvh.check_skeleton(s)
    notes: list[str] = []
    clip = next(iter(asset.clips.values()), None)
    if len(asset.clips) > 1:
        notes.append(f"BVH holds one motion: clip {clip.name!r} written, "
                     + ", ".join(repr(c) for c in list(asset.clips)[1:]) + " not")
    extras = _bvh_extras(asset)
    frame_time, more = _frame_time(clip, extras.get("frame_time"))
    pose, lost = _sampled_pose(asset, clip, frame_time)
    motion = bake(s, pose)
    channels, names, values, widened = _channels_for(s, extras, motion)
    notes += more + lost + widened
    notes += morph_notes("BVH", [clip] if clip is not None else [])
    _keep_source_values(clip, s, tuple(channels), frame_time, values, motion.rotation,
                        motion.size)
    out = Skeleton(s.names, s.parents, dim=3, rest_translation=motion.offset)
    return bvh.BvhDocument(out, tuple(channels), frame_time, values, names), notes


def write(asset: Asset, path: Path) -> list[str]:
    doc, notes = asset_document(asset)
    bvh.write_document(path, doc)
    return notes
