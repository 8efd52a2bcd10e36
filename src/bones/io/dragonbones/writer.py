"""Writing a bones 2D asset as DragonBones JSON 5.5 (``*_ske.json``, and ``*_tex.json`` where
the asset has an atlas), as DragonBones' own parser (DragonBonesJS ``ObjectDataParser``)
reads it.

The mapping is :mod:`bones.io.dragonbones.build`'s, inverted: a bone's rotation and shear
become skY = -(r + shear_x) and skX = -(r + shear_y) in degrees (DragonBones' x axis turn and
y axis turn), translations gain the parent's length and flip y. Clips become animations at a
frame rate that puts every key on a whole frame (the file's own where it came from
DragonBones, else the first of 24, 25, 30, 60 that fits, else 60 with the keys moved to the
nearest frame). Each bone gets translate / rotate / scale timelines of offsets from the
setup pose; step, linear, Bézier and sine in-out segments are written as they are, others
as linear frames at every frame between their keys. Slots, skins of region / mesh /
bounding box attachments, attachment / colour / draw order / deform keys, IK constraints and
events are written; whatever DragonBones cannot hold is said in the notes returned.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.anim.clip import Clip
from bones.io.asset import Asset
from bones.io.dragonbones.build import FLIP
from bones.io.files import write_text_atomic
from bones.io.json_numbers import json_number
from bones.io.notes import listed
from bones.skeleton.skeleton import (
    ABSOLUTE_ANGLE,
    ABSOLUTE_POSITION,
    INHERIT_REFLECTION,
    INHERIT_ROTATION,
    INHERIT_SCALE,
    INHERIT_TRANSLATION,
    Skeleton,
)
from bones.skin.slots import BoundingBoxAttachment, MeshAttachment, RegionAttachment

VERSION = "5.5"
#: Frame rates tried, in order, for clips that did not come from DragonBones.
RATES = (24.0, 25.0, 30.0, 60.0)
#: How close (in frames) a key must lie to a whole frame to count as on it.
ON_FRAME = 1e-6
DEG = 180.0 / math.pi
_INHERIT_KEYS = ((INHERIT_TRANSLATION, "inheritTranslation"), (INHERIT_ROTATION,
                 "inheritRotation"), (INHERIT_SCALE, "inheritScale"),
                 (INHERIT_REFLECTION, "inheritReflection"))
_BLENDS = {"normal": None, "additive": "add", "multiply": "multiply", "screen": "screen"}
#: The bones channels each DragonBones bone timeline is made of.
_TIMELINES = {"translateFrame": ("translation", "x", "y"),
              "rotateFrame": ("angle", "shear", "shear_x", "shear_y"),
              "scaleFrame": ("scale", "scale_x", "scale_y")}


#: numbers rounded to 10 places past the point (DragonBones files carry no float noise)
_num = functools.partial(json_number, digits=10)


def frame_rate(asset: Asset) -> tuple[float, list[str]]:
    """The frame rate to write and a note where keys had to move to frames."""
    given = asset.extras.get("dragonbones", {}).get("frame_rate")
    times = [t.times for c in asset.clips.values() for t in (*c.tracks, *c.slot_tracks)]
    times += [np.array([e.time for e in c.events]) for c in asset.clips.values()]
    times += [np.array([c.duration]) for c in asset.clips.values()]
    flat = np.concatenate(times) if times else np.zeros(0)
    for rate in ([float(given)] if given else []) + list(RATES):
        frames = flat * rate
        if np.all(np.abs(frames - np.round(frames)) < ON_FRAME):
            return rate, []
    rate = float(given) if given else 60.0
    return rate, [f"DragonBones keys lie on whole frames: keys and events were moved to the "
                  f"nearest frame at {rate:g} fps"]


def write(asset: Asset, path: Path) -> list[str]:
    """Write `asset` (2D) as DragonBones JSON 5.5 to `path` (and its atlas beside as
    ``*_tex.json``); returns notes on what the format could not hold."""
    skeleton = asset.skeleton
    if skeleton.dim != 2:
        raise ValueError(f"DragonBones is 2D; the skeleton is {skeleton.dim}D")
    notes: list[str] = []
    if Path(path).suffix.lower() == ".dbbin":
        notes.append(f"bones writes DragonBones JSON, not the binary format: {Path(path).name} "
                     "holds JSON (name it *_ske.json for DragonBones)")
    rate, rate_notes = frame_rate(asset)
    notes += rate_notes
    name = asset.extras.get("dragonbones", {}).get("armature") or Path(path).name.split(
        "_ske")[0].split(".")[0] or "armature"
    armature: dict[str, Any] = {"type": "Armature", "frameRate": _num(rate), "name": name,
                                "bone": _bones(skeleton, notes)}
    writer = _SlotWriter(asset, notes)
    if asset.slots is not None:
        armature["slot"] = writer.slots()
        armature["skin"] = writer.skins()
    used = writer.used_skins
    unused = [k for k in range(len(asset.skins)) if k not in used]
    if unused:
        notes.append(f"DragonBones draws meshes only as slot attachments: {len(unused)} "
                     "skin(s) outside the slot layer were not written")
    ik = [_ik(skeleton, c, notes) for c in asset.constraints]
    if any(ik):
        armature["ik"] = [x for x in ik if x]
    armature["animation"] = [_animation(asset, clip, rate, writer, notes)
                             for clip in asset.clips.values()]
    if asset.clips:
        default = asset.extras.get("dragonbones", {}).get("default_animation")
        armature["defaultActions"] = [{"gotoAndPlay": default if default in asset.clips
                                       else next(iter(asset.clips))}]
    doc = {"frameRate": _num(rate), "name": name, "version": VERSION,
           "compatibleVersion": VERSION, "armature": [armature]}
    write_text_atomic(path, json.dumps(doc, ensure_ascii=False, separators=(",", ":")))
    if asset.atlas is not None:
        _write_atlas(asset, Path(path), notes)
    elif writer.sized:
        notes.append("DragonBones takes image sizes from the atlas, and the asset has none: "
                     f"the sizes of {listed(writer.sized)} were not written")
    return notes


def _bones(skeleton: Skeleton, notes: list[str]) -> list[dict[str, Any]]:
    out = []
    names = skeleton.names
    lengths = skeleton.rest_length
    for j, bone in enumerate(names):
        entry: dict[str, Any] = {"name": bone}
        p = int(skeleton.parents[j])
        if p >= 0:
            entry["parent"] = names[p]
        if lengths[j]:
            entry["length"] = _num(lengths[j])
        bits = int(skeleton.inherit[j])
        flags = int(skeleton.flags[j])
        if flags & ABSOLUTE_ANGLE:
            bits &= ~(INHERIT_ROTATION | INHERIT_SCALE)
        if flags & ABSOLUTE_POSITION:
            bits &= ~INHERIT_TRANSLATION
        for bit, key in _INHERIT_KEYS:
            if not bits & bit:
                entry[key] = False
        shift = lengths[p] if p >= 0 and not flags & ABSOLUTE_POSITION else 0.0
        entry["transform"] = _transform(skeleton.rest_translation[j] + [shift, 0.0],
                                        skeleton.rest_rotation[j], skeleton.rest_shear[j],
                                        skeleton.rest_scale[j])
        out.append(entry)
    if np.isfinite(skeleton.min_angle).any() or np.isfinite(skeleton.max_angle).any():
        notes.append("DragonBones has no joint limits: the angle limits were not written")
    return out


def _transform(xy: NDArray[np.float64], r: float, shear: NDArray[np.float64],
               scale: NDArray[np.float64]) -> dict[str, Any]:
    """A DragonBones transform object of a bones local transform (defaults left out)."""
    values = {"x": xy[0], "y": -xy[1], "skX": -(r + shear[1]) * DEG,
              "skY": -(r + shear[0]) * DEG, "scX": scale[0], "scY": scale[1]}
    defaults = {"scX": 1.0, "scY": 1.0}
    return {k: _num(v) for k, v in values.items() if _num(v) != defaults.get(k, 0.0)}


def _ik(skeleton: Skeleton, c: Any, notes: list[str]) -> dict[str, Any] | None:
    names = skeleton.names
    root, tip = names[skeleton.index(c.root)], names[skeleton.index(c.tip)]
    if c.target_bone is None or c.method not in ("aim", "two_bone", None):
        notes.append(f"DragonBones IK pulls one or two bones toward a bone: {c.label()} "
                     "was not written")
        return None
    tip_id = skeleton.index(tip)
    chain = 0 if root == tip else 1
    if chain and names[int(skeleton.parents[tip_id])] != root:
        notes.append(f"DragonBones IK chains hold at most two bones: {c.label()} was not "
                     "written")
        return None
    out: dict[str, Any] = {"name": c.name or f"{tip}_ik", "bone": tip,
                           "target": names[skeleton.index(c.target_bone)]}
    if chain:
        out["chain"] = 1
        out["bendPositive"] = bool(c.bend is not None and c.bend < 0)
    if c.mix != 1.0:
        out["weight"] = _num(c.mix)
    return out


class _SlotWriter:
    """The slot layer as DragonBones slots and skins, and the attachment indices and mesh
    spaces the slot timelines need."""

    def __init__(self, asset: Asset, notes: list[str]) -> None:
        self.asset = asset
        self.notes = notes
        self.used_skins: set[int] = set()
        #: region attachments whose size only an atlas could carry
        self.sized: list[str] = []
        layer = asset.slots
        #: per slot the attachment names in display order (the default skin's first)
        self.displays: list[list[str]] = []
        #: (skin, slot, attachment) -> the (2, 2) map of bones' deform offsets into
        #: DragonBones' slot space
        self.offset_space: dict[tuple[str, int, str], NDArray[np.float64]] = {}
        if layer is None:
            return
        for s in range(len(layer.slots)):
            names: list[str] = []
            for table in layer.skins.values():
                for (slot, att), _ in table.items():
                    if slot == s and att not in names:
                        names.append(att)
            self.displays.append(names)

    def slots(self) -> list[dict[str, Any]]:
        layer = self.asset.slots
        assert layer is not None
        out = []
        dark = []
        for s, slot in enumerate(layer.slots):
            entry: dict[str, Any] = {"name": slot.name,
                                     "parent": self.asset.skeleton.names[slot.bone]}
            index = self.index(s, slot.attachment)
            if index != 0:
                entry["displayIndex"] = index
            blend = _BLENDS[slot.blend]
            if blend:
                entry["blendMode"] = blend
            color = _color(slot.color)
            if color:
                entry["color"] = color
            if slot.dark is not None:
                dark.append(slot.name)
            out.append(entry)
        if dark:
            self.notes.append("DragonBones has no two-colour tint: the dark colour of "
                              f"{listed(dark)} was not written")
        return out

    def index(self, slot: int, name: str | None) -> int:
        """The display index of attachment `name` of a slot (-1 for None)."""
        return -1 if name is None else self.displays[slot].index(name)

    def skins(self) -> list[dict[str, Any]]:
        """Each skin's displays per slot, in one display order for every skin (DragonBones
        indexes a slot's displays in the active skin): a skin lacking an attachment the
        default skin has gets the default's (bones falls back to it), trailing ones it lacks
        are left off, and one it lacks before others it has is a bare image name."""
        layer = self.asset.slots
        assert layer is not None
        default = layer.skins["default"]
        out = []
        for skin_name, table in layer.skins.items():
            slots = []
            for s, names in enumerate(self.displays):
                if skin_name != "default" and not any((s, n) in table for n in names):
                    continue
                displays = [self._display(skin_name, s, n, table.get((s, n))
                                          or default.get((s, n))) for n in names]
                while displays and displays[-1] is None:
                    displays.pop()
                if displays:
                    slots.append({"name": layer.slots[s].name,
                                  "display": [d if d is not None else {"name": n}
                                              for d, n in zip(displays, names, strict=False)]})
            if slots or skin_name == "default":
                out.append({"name": "" if skin_name == "default" else skin_name,
                            "slot": slots})
        return out

    def _display(self, skin: str, slot: int, name: str, att: Any) -> dict[str, Any] | None:
        if att is None:
            return None
        if isinstance(att, RegionAttachment):
            d: dict[str, Any] = {"name": name}
            if att.path and att.path != name:
                d["path"] = att.path
            t = _transform(np.array([att.x, att.y]), att.rotation, np.zeros(2),
                           np.array([att.scale_x, att.scale_y]))
            if t:
                d["transform"] = t
            if self.asset.atlas is None and (att.width or att.height) \
                    and name not in self.sized:
                self.sized.append(name)
            if att.color != (1.0, 1.0, 1.0, 1.0):
                self.notes.append(f"DragonBones has no attachment colours: that of {name!r} "
                                  "was not written")
            return d
        if isinstance(att, MeshAttachment):
            return self._mesh(skin, slot, name, att)
        if isinstance(att, BoundingBoxAttachment) and att.vertices is not None:
            return {"type": "boundingBox", "subType": "polygon", "name": name,
                    "vertices": [_num(v) for v in (att.vertices * [1.0, -1.0]).ravel()]}
        self.notes.append(f"DragonBones has no {type(att).__name__}: {name!r} of slot "
                          f"{self.asset.slots.slots[slot].name!r} was not written")
        return None

    def _mesh(self, skin_name: str, slot: int, name: str, att: MeshAttachment
              ) -> dict[str, Any]:
        skin = self.asset.skins[att.skin]
        self.used_skins.add(att.skin)
        bone = self.asset.slots.slots[slot].bone
        d: dict[str, Any] = {"type": "mesh", "name": name}
        if att.path and att.path != name:
            d["path"] = att.path
        if att.parent is not None:
            # DragonBones finds a shared mesh in the same skin and slot; elsewhere the
            # linked mesh is written whole, from the geometry it shares
            source = self.asset.slots.skins[skin_name].get((slot, att.parent))
            if isinstance(source, MeshAttachment) and source.parent is None:
                d["share"] = att.parent
                return d
        ids, w = skin.bone_ids, skin.weights
        rigid = bool(np.all((ids[:, 0] == bone) & (w[:, 0] > 0)) and
                     np.all(w[:, 1:] == 0)) if ids.size else True
        p = np.column_stack([skin.positions, np.ones(len(skin.positions))])
        if rigid:
            local = (FLIP @ skin.inverse_bind[bone] @ p.T).T
            d["vertices"] = [_num(v) for v in local[:, :2].ravel()]
            self.offset_space[(skin_name, slot, name)] = np.linalg.inv(
                (FLIP @ skin.inverse_bind[bone])[:2, :2])
        else:
            d["vertices"] = [_num(v) for v in (p @ FLIP.T)[:, :2].ravel()]
            live = (w > 0) & (ids >= 0)
            used = np.unique(ids[live]).tolist()
            # per vertex: its count, then (bone, weight) pairs of the influences it has
            rows = np.concatenate([live.sum(axis=1, keepdims=True),
                                   np.stack([ids, w], axis=-1).reshape(len(ids), -1)], axis=1)
            keep = np.concatenate([np.ones((len(ids), 1), bool), np.repeat(live, 2, axis=1)],
                                  axis=1)
            d["weights"] = [_num(v) for v in rows[keep]]
            d["slotPose"] = [1, 0, 0, 1, 0, 0]
            poses: list[float | int] = []
            for b in used:
                m = FLIP @ np.linalg.inv(skin.inverse_bind[b]) @ FLIP
                poses += [b] + [_num(v) for v in (m[0, 0], m[1, 0], m[0, 1], m[1, 1], m[0, 2],
                                                  m[1, 2])]
            d["bonePose"] = poses
            self.offset_space[(skin_name, slot, name)] = FLIP[:2, :2]
        uv = skin.uv if skin.uv is not None else np.zeros((len(skin.positions), 2))
        d["uvs"] = [_num(v) for v in uv.ravel()]
        d["triangles"] = [int(v) for v in (skin.triangles if skin.triangles is not None
                                           else np.zeros((0, 3), int)).ravel()]
        if att.edges is not None and len(att.edges):
            d["edges"] = [int(v) for v in att.edges.ravel()]
        region = self.asset.atlas.region(att.image) if self.asset.atlas is not None else None
        if region is not None:
            d["width"], d["height"] = _num(region.original_width), _num(region.original_height)
        return d


def _color(rgba: Any) -> dict[str, Any]:
    """A colour as DragonBones' percent multipliers (full ones left out)."""
    r, g, b, a = (float(c) * 100.0 for c in rgba)
    values = {"aM": a, "rM": r, "gM": g, "bM": b}
    return {k: _num(v) for k, v in values.items() if abs(v - 100.0) > 1e-9}


# ------------------------------------------------------------------------------ animations

def _frames_of(times: NDArray[np.float64], rate: float) -> NDArray[np.int64]:
    return np.round(np.asarray(times) * rate).astype(np.int64)


def _tween(name: str, bezier: NDArray[np.float64] | None) -> dict[str, Any] | None:
    """The tween keys of a segment's curve, or None where DragonBones has no such curve."""
    if name == "step":
        return {}
    if name == "linear":
        return {"tweenEasing": 0}
    if name == "sine_in_out":
        return {"tweenEasing": 2}
    if name == "bezier" and bezier is not None:
        return {"curve": [_num(c) for c in bezier]}
    return None


def _one_curve(bezier: NDArray | None, key: int) -> NDArray | None:
    """Segment `key`'s Bezier points (4,): a bone track's (K-1, 4) row, or a slot colour
    track's (K-1, C, 4) points where every component shares them; None where there are
    none or the components differ (DragonBones keys one curve for all of them)."""
    if bezier is None:
        return None
    points = np.asarray(bezier[key])
    if points.ndim == 1:
        return points
    return points[0] if np.allclose(points, points[0]) else None


def _segments(tracks: list[Any], frames: NDArray[np.int64], rate: float
              ) -> list[dict[str, Any] | None]:
    """Per segment between the frames, the tween the tracks share there, or None where they
    do not share one DragonBones can write (those segments are written frame by frame)."""
    out: list[dict[str, Any] | None] = []
    for k in range(len(frames) - 1):
        a, b = frames[k] / rate, frames[k + 1] / rate
        tween: dict[str, Any] | None = None
        for i, t in enumerate(tracks):
            keys = _frames_of(t.times, rate)
            ka = np.flatnonzero(keys == frames[k])
            kb = np.flatnonzero(keys == frames[k + 1])
            if len(ka) and len(kb) and kb[0] == ka[0] + 1:
                this = _tween(t.interpolation[ka[0]], _one_curve(t.bezier, ka[0]))
            elif len(t.times) == 1 or b <= t.times[0] or a >= t.times[-1]:
                this = {"tweenEasing": 0}  # the track holds its value here
            else:
                this = None
            if this is None or (i and this != tween):
                tween = None
                break
            tween = this
        out.append(tween)
    return out


def _key_frames(tracks: list[Any], rate: float, end: int, notes: list[str] | None = None,
                what: str = "") -> tuple[NDArray[np.int64], list[dict[str, Any]]]:
    """The frames to key and the tween keys of each (the last frame's: none), with the
    segments no DragonBones curve fits filled frame by frame (linear), which `notes` is
    told of (naming `what`)."""
    frames = np.unique(np.concatenate([[0], *[_frames_of(t.times, rate) for t in tracks]]))
    frames = frames[frames <= end]
    tweens = _segments(tracks, frames, rate)
    out_frames: list[int] = []
    out_tweens: list[dict[str, Any]] = []
    noted: set[str] = set()
    for k in range(len(frames) - 1):
        if tweens[k] is None:
            if notes is not None and what not in noted:
                noted.add(what)
                notes.append(f"{what}: DragonBones has no such curve (or the channels it "
                             "merges key differently): written as linear keys at every "
                             "frame there")
            for f in range(int(frames[k]), int(frames[k + 1])):
                out_frames.append(f)
                out_tweens.append({"tweenEasing": 0})
        else:
            out_frames.append(int(frames[k]))
            out_tweens.append(tweens[k])
    out_frames.append(int(frames[-1]))
    out_tweens.append({})
    return np.array(out_frames), out_tweens


def _with_durations(frames: NDArray[np.int64], tweens: list[dict[str, Any]],
                    values: list[dict[str, Any]], end: int) -> list[dict[str, Any]]:
    out = []
    for k, f in enumerate(frames):
        nxt = frames[k + 1] if k + 1 < len(frames) else end
        entry: dict[str, Any] = {"duration": int(nxt - f)}
        entry.update(tweens[k] if k + 1 < len(frames) else {})
        entry.update(values[k])
        out.append(entry)
    return out


def _animation(asset: Asset, clip: Clip, rate: float, slots: _SlotWriter, notes: list[str]
               ) -> dict[str, Any]:
    skeleton = asset.skeleton
    end = round(clip.duration * rate)
    play = asset.extras.get("dragonbones", {}).get("play_times", {}).get(clip.name)
    if clip.wrap == "loop":
        play_times = 0
    else:
        play_times = play if isinstance(play, int) and play > 0 else 1
        if clip.wrap == "pingpong":
            notes.append(f"clip {clip.name!r}: DragonBones has no ping-pong play; it plays "
                         "forward once")
    anim: dict[str, Any] = {"duration": max(end, 1), "playTimes": play_times,
                            "name": clip.name}
    fade = asset.extras.get("dragonbones", {}).get("fade_in", {}).get(clip.name)
    if fade:
        anim["fadeInTime"] = _num(fade)
    bones_out = []
    lengths = [t for t in clip.tracks if t.channel == "length"]
    if lengths:
        notes.append(f"clip {clip.name!r}: DragonBones does not animate bone lengths: the "
                     f"length keys of {listed([str(t.bone) for t in lengths])} were not "
                     "written")
    for j in range(len(skeleton.names)):
        entry: dict[str, Any] = {}
        for key, channels in _TIMELINES.items():
            tracks = [t for t in clip.tracks if t.channel in channels
                      and skeleton.index(t.bone) == j]
            if tracks:
                entry[key] = _bone_timeline(skeleton, clip, j, key, tracks, rate, end, notes)
        if entry:
            bones_out.append({"name": skeleton.names[j], **entry})
    if bones_out:
        anim["bone"] = bones_out
    _slot_timelines(asset, clip, rate, end, slots, anim)
    if clip.events:
        anim["frame"] = _event_frames(clip, rate, end)
    if clip.morph_tracks:
        notes.append(f"clip {clip.name!r}: DragonBones has no morph weights: they were not "
                     "written")
    return anim


def _bone_timeline(skeleton: Skeleton, clip: Clip, j: int, key: str, tracks: list[Any],
                   rate: float, end: int, notes: list[str]) -> list[dict[str, Any]]:
    frames, tweens = _key_frames(tracks, rate, end, notes,
                                 f"clip {clip.name!r} bone {skeleton.names[j]!r} {key}")
    pose = clip.sample(frames / rate, wrap="clamp")
    values: list[dict[str, Any]] = []
    if key == "translateFrame":
        rest = skeleton.rest_translation[j]
        for xy in pose.translation[:, j]:
            values.append(_nonzero({"x": xy[0] - rest[0], "y": -(xy[1] - rest[1])}))
    elif key == "rotateFrame":
        rest_r = -(skeleton.rest_rotation[j] + skeleton.rest_shear[j, 0])
        rest_k = -(skeleton.rest_shear[j, 1] - skeleton.rest_shear[j, 0])
        rot = -(pose.rotation[:, j] + pose.shear[:, j, 0]) - rest_r
        skew = -(pose.shear[:, j, 1] - pose.shear[:, j, 0]) - rest_k
        for k in range(len(frames)):
            entry = _nonzero({"rotate": rot[k] * DEG, "skew": skew[k] * DEG})
            if k + 1 < len(frames) and abs(rot[k + 1] - rot[k]) >= math.pi:
                entry["clockwise"] = 1 if rot[k + 1] > rot[k] else -1
            values.append(entry)
    else:
        rest = skeleton.rest_scale[j]
        safe = np.where(rest != 0.0, rest, 1.0)
        for s in pose.scale[:, j]:
            values.append(_nonzero({"x": s[0] / safe[0], "y": s[1] / safe[1]}, default=1.0))
    return _with_durations(frames, tweens, values, end)


def _nonzero(values: dict[str, float], default: float = 0.0) -> dict[str, Any]:
    return {k: _num(v) for k, v in values.items() if _num(v) != default}


def _slot_timelines(asset: Asset, clip: Clip, rate: float, end: int, slots: _SlotWriter,
                    anim: dict[str, Any]) -> None:
    layer = asset.slots
    if layer is None:
        return
    out: dict[int, dict[str, Any]] = {}
    for t in clip.slot_tracks:
        s = layer.slot_index(t.slot)
        entry = out.setdefault(s, {"name": layer.slots[s].name})
        if t.channel == "attachment":
            frames = _frames_of(t.times, rate)
            values = [{"value": slots.index(s, n)} for n in t.values]
            if frames[0] != 0:  # what bones shows before the first key
                frames = np.append(0, frames)
                shown = clip.sample_slots(0.0, layer, wrap="clamp").attachments[s]
                values.insert(0, {"value": slots.index(s, shown)})
            entry["displayFrame"] = _with_durations(frames, [{}] * len(frames), values, end)
            continue
        frames, tweens = _key_frames([t], rate, end)
        state = [clip.sample_slots(f / rate, layer, wrap="clamp").colors[s] for f in frames]
        entry["colorFrame"] = _with_durations(frames, tweens,
                                              [{"value": _color(c)} for c in state], end)
    if out:
        anim["slot"] = list(out.values())
    if clip.draw_order is not None:
        frames = _frames_of(clip.draw_order.times, rate)
        rows = [list(r) for r in clip.draw_order.orders]
        if frames[0] != 0:
            frames = np.append(0, frames)
            rows.insert(0, list(clip.sample_slots(0.0, layer, wrap="clamp").order))
        values = [{"zOrder": [v for s, p in sorted((int(s), p) for p, s in enumerate(r)
                                                     if s != p) for v in (s, p - s)]}
                  for r in rows]
        anim["zOrder"] = {"frame": _with_durations(frames, [{}] * len(frames), values, end)}
    ffd = []
    for t in clip.deform_tracks:
        s = layer.slot_index(t.slot)
        space = slots.offset_space.get((t.skin, s, t.attachment))
        if space is None:
            continue
        frames, tweens = _key_frames([t], rate, end)
        local = np.linalg.inv(space)
        values = []
        for f in frames:
            off = clip.sample_slots(f / rate, layer, wrap="clamp", skin=t.skin).deform.get(
                (s, t.attachment))
            flat = (off @ local.T).ravel() if off is not None else np.zeros(0)
            values.append({"vertices": [_num(v) for v in flat]} if np.any(flat) else {})
        ffd.append({"name": t.attachment, "slot": layer.slots[s].name,
                    "skin": "" if t.skin == "default" else t.skin,
                    "frame": _with_durations(frames, tweens, values, end)})
    if ffd:
        anim["ffd"] = ffd


def _event_frames(clip: Clip, rate: float, end: int) -> list[dict[str, Any]]:
    """The clip's events as an action frame list (events, sounds and play actions)."""
    by_frame: dict[int, dict[str, Any]] = {}
    for e in clip.events:
        f = min(round(e.time * rate), end)
        entry = by_frame.setdefault(f, {})
        value = e.value if isinstance(e.value, dict) else {}
        kind = value.get("kind", "event")
        if kind == "sound":
            entry["sound"] = e.name
        elif kind == "play":
            entry.setdefault("actions", []).append({"gotoAndPlay": e.name})
        else:
            event: dict[str, Any] = {"name": e.name}
            for k in ("bone", "slot", "ints", "floats", "strings"):
                if k in value:
                    event[k] = value[k]
            if e.value is not None and not isinstance(e.value, dict):
                event["strings"] = [str(e.value)]
            entry.setdefault("events", []).append(event)
    frames = np.array(sorted(by_frame))
    if frames[0] != 0:
        frames = np.append(0, frames)
        by_frame[0] = {}
    return _with_durations(frames, [{}] * len(frames), [by_frame[int(f)] for f in frames], end)


def _write_atlas(asset: Asset, path: Path, notes: list[str]) -> None:
    atlas = asset.atlas
    assert atlas is not None
    if len(atlas.pages) != 1:
        notes.append(f"a DragonBones _tex.json holds one page: the atlas of "
                     f"{len(atlas.pages)} pages was not written")
        return
    page = atlas.pages[0]
    sub = []
    for r in atlas.regions:
        w, h = r.packed_size
        entry: dict[str, Any] = {"name": r.name, "x": _num(r.x), "y": _num(r.y),
                                 "width": _num(w), "height": _num(h)}
        if r.rotated_degrees:
            entry["rotated"] = True
        top = r.original_height - h - r.offset_y
        if r.offset_x or top or r.original_width != w or r.original_height != h:
            entry.update({"frameX": _num(-r.offset_x), "frameY": _num(-top),
                          "frameWidth": _num(r.original_width),
                          "frameHeight": _num(r.original_height)})
        sub.append(entry)
    base = path.name[:-len("_ske.json")] if path.name.endswith("_ske.json") else path.stem
    doc = {"name": page.name, "imagePath": page.image_path, "width": _num(page.width),
           "height": _num(page.height), "SubTexture": sub}
    write_text_atomic(path.with_name(base + "_tex.json"),
                      json.dumps(doc, ensure_ascii=False, separators=(",", ":")))
