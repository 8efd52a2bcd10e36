"""BVH as an Asset reader and writer for `bones.load` / `bones.save`.

Reading gives one clip named after the file (its stem), with a ``rotation`` track (unit
quaternions, slerp between frames) for every joint with rotation channels and a
``translation`` track for every joint with position channels, one key per frame.
``asset.extras["bvh"]`` keeps each joint's channel list, its name as the file spells it and
the frame time, so writing the asset back keeps every joint's channel order.

Writing samples one clip at its frame time (the file's, or the spacing of the clip's keys)
and turns each bone's rotation back into its own channel order. A skeleton from elsewhere
gets ``Xposition Yposition Zposition Zrotation Yrotation Xrotation`` on roots and on joints
whose translation moves, ``Zrotation Yrotation Xrotation`` on the others, and no channels
(an End Site) on leaves that never move. What BVH cannot hold is returned as notes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bones.anim import Clip, Track
from bones.io.asset import Asset
from bones.io.bvh import document as bvh
from bones.io.notes import clip_notes
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton


def document_clip(doc: bvh.BvhDocument, name: str) -> Clip:
    """The document's motion as a clip: one key per frame on every channel that moves."""
    translation, rotation = bvh.channels_to_arrays(doc.skeleton, doc.channels, doc.values)
    times = doc.times
    tracks = []
    for j, chans in enumerate(doc.channels):
        kinds = {c.lower()[1:] for c in chans}
        bone = doc.skeleton.names[j]
        if "rotation" in kinds:
            tracks.append(Track(bone, "rotation", times, rotation[:, j]))
        if "position" in kinds:
            tracks.append(Track(bone, "translation", times, translation[:, j]))
    return Clip(name, doc.skeleton, tracks, duration=float(times[-1]) if len(times) else 0.0)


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


def _default_channels(skeleton: Skeleton, pose: Pose) -> tuple[tuple[str, ...], ...]:
    moved_t = np.any(np.abs(pose.translation - skeleton.rest_translation) > 1e-12, axis=(0, 2))
    still_r = np.all(np.abs(np.abs(pose.rotation[..., 0]) - 1.0) < 1e-12, axis=0)
    out = []
    for j in range(skeleton.n_bones):
        if skeleton.parents[j] < 0 or moved_t[j]:
            out.append(bvh.DEFAULT_ROOT_CHANNELS)
        elif not skeleton.children(j) and still_r[j]:
            out.append(())
        else:
            out.append(bvh.DEFAULT_CHANNELS)
    return tuple(out)


def _folded(skeleton: Skeleton, pose: Pose) -> tuple[Skeleton, Pose]:
    """Bone lengths folded into the children's translations (BVH joints have no length)."""
    parents = skeleton.parents
    has = parents >= 0
    rest = skeleton.rest_translation.copy()
    rest[has, 0] += skeleton.rest_length[parents[has]]
    t = pose.translation.copy()
    t[..., has, 0] += pose.length[..., parents[has]]
    zero = np.zeros(skeleton.n_bones)
    return (skeleton.replace(rest_translation=rest, rest_length=zero),
            pose.replace(translation=t, length=np.zeros_like(pose.length)))


def _channel_list(value: Any) -> bool:
    """Whether `value` is a list of distinct BVH channel names."""
    return isinstance(value, (list, tuple)) and all(
        isinstance(c, str) and c.lower() in bvh.CHANNEL_NAMES for c in value) and len(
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


def asset_document(asset: Asset) -> tuple[bvh.BvhDocument, list[str]]:
    """The BVH document of an asset's skeleton and first clip, and notes on what is lost."""
    s = asset.skeleton
    bvh.check_skeleton(s)
    notes: list[str] = []
    clip = next(iter(asset.clips.values()), None)
    if len(asset.clips) > 1:
        notes.append(f"BVH holds one motion: clip {clip.name!r} written, "
                     + ", ".join(repr(c) for c in list(asset.clips)[1:]) + " not")
    extras = _bvh_extras(asset)
    frame_time, more = _frame_time(clip, extras.get("frame_time"))
    notes += more
    if clip is None:
        pose = s.rest_pose().broadcast_to((1,))
    else:
        notes += clip_notes("BVH", clip)
        count = int(np.floor(clip.duration / frame_time + 1e-3)) + 1
        pose = clip.sample(np.arange(count) * frame_time)
    if np.any(s.rest_length) or np.any(pose.length):
        notes.append("BVH joints have no length: bone lengths were folded into the "
                     "children's offsets")
        s, pose = _folded(s, pose)
    if np.any(np.abs(pose.scale - 1.0) > 1e-12):
        notes.append("BVH has no scale channels: bone scales were dropped")
    if np.any(s.flags):
        notes.append("BVH has no absolute-angle or absolute-position flags: they were dropped")
    if asset.skins:
        notes.append(f"BVH holds no meshes: {len(asset.skins)} skin(s) not written")
    if extras:
        channels = tuple(tuple(extras["channels"][n]) for n in s.names)
        names = tuple(extras.get("file_names", {}).get(n) or n for n in s.names)
        fixed = np.array([not any(c.lower().endswith("position") for c in ch)
                          for ch in channels])
        moved = np.any(np.abs(pose.translation - s.rest_translation) > 1e-9, axis=(0, 2))
        if np.any(fixed & moved):
            notes.append("joints without position channels cannot move: the translation "
                         "of " + ", ".join(s.names[j] for j in np.flatnonzero(fixed & moved))
                         + " was not written")
    else:
        channels = _default_channels(s, pose)
        names = s.names
    s = s.replace(rest_rotation=np.tile([1.0, 0, 0, 0], (s.n_bones, 1)),
                  rest_scale=np.ones((s.n_bones, 3)), flags=np.zeros(s.n_bones))
    values = bvh.pose_to_channels(channels, pose)
    return bvh.BvhDocument(s, channels, frame_time, values, names), notes


def write(asset: Asset, path: Path) -> list[str]:
    doc, notes = asset_document(asset)
    bvh.write_document(path, doc)
    return notes
