"""DragonBones' binary export (``*_ske.dbbin``) parsed into the records of
:mod:`bones.io.dragonbones.document`.

The file is the tag ``DBDT``, four version bytes, a little-endian uint32 length and that many
bytes of UTF-8 JSON, then the arrays DragonBones' runtime keeps its data in (the layout of
DragonBonesJS ``BinaryDataParser`` and ``ObjectDataParser``, MIT). The JSON holds the
armatures as the ske JSON does, except that each animation's timelines are offsets into the
arrays; the top-level ``offset`` gives each array's byte offset and length after the JSON:
int16 ints, float32 floats, int16 frame ints, float32 frame floats, int16 frames and uint16
timelines. A timeline is (scale, offset, key frame count, value count, value offset, then
each key frame's offset into the frames); a frame is (start frame, tween type, easing x 100
or curve sample count, curve samples x 10000); its values follow in the frame floats (bone
timelines) or frame ints (slot colours, as offsets of 8 ints in the ints).

Bone translate / rotate / scale and combined timelines, slot display and colour timelines are
read; a binary mesh display, deform, draw order or action timeline is refused with a
FormatError saying so.
"""

from __future__ import annotations

import os
import struct
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.errors import FormatError
from bones.io.dragonbones.document import (
    Animation,
    Armature,
    Document,
    Timeline,
    parse_armature,
    parse_version,
)
from bones.io.dragonbones.fields import Place, integer, items, member, number, obj, text
from bones.io.files import json_loads

#: Timeline types of DragonBones' ``TimelineType`` enumeration, by what this reader makes of
#: them (kind, values per key frame).
BONE_TIMELINES = {10: ("all", 6), 11: ("translate", 2), 12: ("rotate", 2), 13: ("scale", 2)}
SLOT_TIMELINES = {20: "display", 21: "color"}
#: Tween types of DragonBones' ``TweenType`` enumeration.
_TWEENS = {0: "step", 1: "linear", 2: "samples", 3: "quad_in", 4: "quad_out",
           5: "quad_in_out"}
_ARRAYS = (("ints", "<i2"), ("floats", "<f4"), ("frame_ints", "<i2"),
           ("frame_floats", "<f4"), ("frames", "<i2"), ("timelines", "<u2"))


def parse_binary(data: bytes, file: str | os.PathLike | None) -> Document:
    """A ``.dbbin`` file's bytes as a Document; FormatError on anything malformed."""
    root = Place(file, None, "")
    if len(data) < 12 or data[:4] != b"DBDT":
        raise FormatError("not a DragonBones binary file (no DBDT tag)", file)
    (length,) = struct.unpack_from("<I", data, 8)
    if 12 + length > len(data):
        raise FormatError(f"the JSON block of {length} bytes runs past the file's "
                          f"{len(data)} bytes", file)
    header = obj(json_loads(data[12:12 + length], file), root)
    version = parse_version(header, root)
    arrays = _arrays(data, 12 + length, header, root)
    rate = number(header, "frameRate", root, 24.0)
    armatures = []
    for p, raw in items(member(header, "armature", root), root.at("armature")):
        raw = dict(obj(raw, p))
        _refuse_binary_meshes(raw, p)
        animations = raw.pop("animation", [])
        armature = parse_armature(raw, p, rate)
        for ap, anim in items(animations, p.within(armature.name).at("animation")):
            armature.animations.append(_animation(obj(anim, ap), ap, armature, arrays))
        armatures.append(armature)
    if not armatures:
        raise root.at("armature").error("no armatures")
    return Document(version, text(header, "name", root, ""), rate, armatures)


def _refuse_binary_meshes(raw: dict[str, Any], place: Place) -> None:
    """A FormatError for a mesh display whose geometry lies in the binary arrays."""
    for sp, skin in items(raw.get("skin", []), place.at("skin")):
        for tp, slot in items(obj(skin, sp).get("slot", []), sp.at("slot")):
            for dp, display in items(obj(slot, tp).get("display", []), tp.at("display")):
                if isinstance(display, dict) and "offset" in display:
                    raise dp.error("a display whose geometry lies in the binary arrays "
                                   "(a mesh) is not read from .dbbin files; export the file "
                                   "as JSON")


def _arrays(data: bytes, start: int, header: dict[str, Any], root: Place
            ) -> dict[str, NDArray[Any]]:
    """The binary arrays after the JSON block, as read-only NumPy views."""
    place = root.at("offset")
    raw = member(header, "offset", root)
    if not isinstance(raw, list) or len(raw) < 12 or not all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in raw):
        raise place.error("expected at least 12 whole numbers >= 0 (offset and length of "
                          "each binary array)")
    out = {}
    for i, (name, dtype) in enumerate(_ARRAYS):
        offset, size = raw[2 * i], raw[2 * i + 1]
        item = np.dtype(dtype).itemsize
        if size % item or start + offset + size > len(data):
            raise place.at(2 * i).error(f"the {name} array ({size} bytes at {offset}) does "
                                        f"not fit the file's {len(data) - start} bytes of "
                                        "arrays")
        out[name] = np.frombuffer(data, dtype, size // item, start + offset)
    return out


def _get(array: NDArray[Any], index: int, place: Place, what: str) -> Any:
    if not 0 <= index < len(array):
        raise place.error(f"{what} at {index} lies outside its array of {len(array)}")
    return array[index]


def _animation(raw: dict[str, Any], place: Place, armature: Armature,
               arrays: dict[str, NDArray[Any]]) -> Animation:
    name = text(raw, "name", place, "") or "default"
    duration = max(integer(raw, "duration", place, 1), 1)
    anim = Animation(name, duration, integer(raw, "playTimes", place, 1),
                     number(raw, "fadeInTime", place))
    offsets = raw.get("offset")
    if not isinstance(offsets, list) or len(offsets) != 3 or not all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in offsets):
        raise place.at("offset").error("expected 3 whole numbers >= 0 (frame int, frame "
                                       "float and frame offsets)")
    for key in ("action", "zOrder", "timeline", "constraint"):
        if key in raw:
            raise place.at(key).error(f"binary {key} timelines are not read; export the "
                                      "file as JSON")
    bones = {b.name: i for i, b in enumerate(armature.bones)}
    slots = {s.name: i for i, s in enumerate(armature.slots)}
    for group, index, kinds in (("bone", bones, BONE_TIMELINES), ("slot", slots,
                                                                   SLOT_TIMELINES)):
        gp = place.at(group)
        for owner, pairs in obj(raw.get(group, {}), gp).items():
            op = gp.at(owner)
            if owner not in index:
                raise op.error(f"no {group} named {owner!r}")
            if not isinstance(pairs, list) or len(pairs) % 2 or not all(
                    isinstance(v, int) and not isinstance(v, bool) for v in pairs):
                raise op.error("expected (timeline type, offset) pairs of whole numbers")
            target = (anim.bones if group == "bone" else anim.slots).setdefault(
                index[owner], {})
            for i in range(0, len(pairs), 2):
                kind = kinds.get(pairs[i])
                if kind is None:
                    raise op.at(i).error(f"{group} timeline type {pairs[i]} is not read "
                                         "from binary files; export the file as JSON")
                kind, width = kind if isinstance(kind, tuple) else (kind, 0)
                target[kind] = _timeline(pairs[i + 1], kind, width, offsets, anim, arrays,
                                         op.at(i + 1))
    return anim


def _timeline(offset: int, kind: str, width: int, anim_offsets: list[int], anim: Animation,
              arrays: dict[str, NDArray[Any]], place: Place) -> Timeline:
    """One binary timeline as a Timeline of DragonBones' units (radians, frames)."""
    timelines, frames = arrays["timelines"], arrays["frames"]
    count = int(_get(timelines, offset + 2, place, "the key frame count"))
    value_offset = int(_get(timelines, offset + 4, place, "the value offset"))
    if count < 1:
        raise place.error("a timeline of no key frames")
    starts = np.zeros(count)
    tweens = []
    rows = []
    int_offset, float_offset, frame_offset = anim_offsets
    for k in range(count):
        fo = frame_offset + int(_get(timelines, offset + 5 + k, place, "a key frame offset"))
        starts[k] = _get(frames, fo, place, "a frame")
        if kind == "display":
            rows.append([float(_get(frames, fo + 1, place, "a display index"))])
            tweens.append(("step",))
            continue
        tween = _TWEENS.get(int(_get(frames, fo + 1, place, "a tween type")))
        if tween is None:
            raise place.error(f"frame {k}: unknown tween type {int(frames[fo + 1])}")
        if tween in ("step", "linear"):
            tweens.append((tween,))
        elif tween == "samples":
            n = int(_get(frames, fo + 2, place, "a curve sample count"))
            samples = [float(_get(frames, fo + 3 + i, place, "a curve sample")) / 10000.0
                       for i in range(n)]
            tweens.append(("samples", tuple(samples)))
        else:
            tweens.append((tween, float(_get(frames, fo + 2, place, "an easing")) / 100.0))
        if kind == "color":
            at = int(_get(arrays["frame_ints"], int_offset + value_offset + k, place,
                          "a colour offset"))
            c = [float(_get(arrays["ints"], at + i, place, "a colour")) for i in range(8)]
            rows.append([v / 100.0 for v in c[:4]] + c[4:])
        else:
            base = float_offset + value_offset + k * width
            rows.append([float(_get(arrays["frame_floats"], base + i, place, "a value"))
                         for i in range(width)])
    values = np.array(rows, dtype=np.float64)
    if not np.isfinite(values).all():
        raise place.error("a value that is not finite")
    if np.any(np.diff(starts) < 0) or starts[-1] > anim.duration:
        raise place.error(f"key frames out of order or past the animation's "
                          f"{anim.duration} frames")
    last = count - 1
    wraps = (tweens[last][0] != "step" and starts[last] < anim.duration and count > 1
             and anim.play_times == 0)
    if not wraps:
        tweens[last] = ("step",)
    if kind == "display":
        values = values.reshape(-1, 1)
    return Timeline(starts, values, tuple(tweens), wraps)
