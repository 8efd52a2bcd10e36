"""A DragonBones ``*_ske.json`` document parsed into plain records, checked, in file units.

Everything here is as the file means it: y down, angles in radians turning clockwise on
screen (DragonBones' degrees times pi/180), times in frames at the armature's frame rate,
bone translations from the parent's origin, and timeline values as the offsets DragonBones
adds to the setup pose. :mod:`bones.io.dragonbones.build` turns these records into bones
data. The rules follow DragonBones' own parser (DragonBonesJS ``ObjectDataParser``, MIT):
missing numbers take its defaults, a rotation timeline unwraps its keys the way it does
(the short way, or whole ``clockwise`` / ``tweenRotate`` turns), and a frame's ``duration``
defaults to 1.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.io.dragonbones.fields import (
    Place,
    flag,
    integer,
    items,
    member,
    number,
    numbers,
    obj,
    text,
)

#: The versions of the ske format read (DragonBones 4.5 to 5.7).
OLDEST, NEWEST = (4, 5), (5, 7)
#: Degrees to radians.
DEG = math.pi / 180.0
#: Display types by the names and numbers DragonBones writes.
DISPLAY_TYPES = {"image": "image", "armature": "armature", "mesh": "mesh",
                 "boundingbox": "boundingBox", "path": "path", "0": "image", "1": "armature",
                 "2": "mesh", "3": "boundingBox", "4": "path"}
#: Blend mode numbers of DragonBones' ``BlendMode`` enumeration, by their names.
BLEND_MODES = ("normal", "add", "alpha", "darken", "difference", "erase", "hardlight",
               "invert", "layer", "lighten", "multiply", "overlay", "screen", "subtract")
#: The colour transform of a slot or colour frame that sets nothing: multipliers (alpha, red,
#: green, blue) 1 and offsets (alpha, red, green, blue) 0, in DragonBones' order.
NO_COLOR = (1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
_COLOR_KEYS = ("aM", "rM", "gM", "bM", "aO", "rO", "gO", "bO")


def normalize_radian(value: float) -> float:
    """An angle in (-pi, pi], as DragonBones' ``Transform.normalizeRadian`` makes it."""
    value = (value + math.pi) % (2.0 * math.pi)
    return value - math.pi if value > 0.0 else value + math.pi


@dataclass(frozen=True)
class Transform:
    """A DragonBones transform: x, y (y down), rotation and skew (radians, clockwise on
    screen; skew turns the y axis further than the x axis), scale_x, scale_y."""

    x: float = 0.0
    y: float = 0.0
    rotation: float = 0.0
    skew: float = 0.0
    scale_x: float = 1.0
    scale_y: float = 1.0


@dataclass(frozen=True)
class Bone:
    """A bone: its parent's index (-1 for a root), length, setup transform and inherit flags
    (translation, rotation, scale, reflection)."""

    name: str
    parent: int
    length: float
    transform: Transform
    inherit: tuple[bool, bool, bool, bool]


@dataclass(frozen=True)
class Slot:
    """A slot on bone `bone`: the display shown at setup (-1: none), the colour transform
    (:data:`NO_COLOR` order) and the blend mode's DragonBones name."""

    name: str
    bone: int
    display_index: int
    color: tuple[float, ...]
    blend: str


@dataclass(frozen=True)
class Mesh:
    """A mesh display's geometry: vertices (V, 2) in the slot's space (weighted meshes: in
    the space `slot_pose` maps to the armature's), uvs (V, 2), triangles (T, 3), hull edges
    (E, 2), and for weighted meshes per vertex the bone indices and weights (V, K) padded
    with -1 and 0, the slot pose (2, 3) and the bind pose of each bone (index -> (2, 3)).
    `share`: the mesh display (of the same slot) whose geometry this one takes, if any."""

    vertices: NDArray[np.float64]
    uvs: NDArray[np.float64]
    triangles: NDArray[np.int64]
    edges: NDArray[np.int64]
    width: float
    height: float
    bone_ids: NDArray[np.int64] | None = None
    weights: NDArray[np.float64] | None = None
    slot_pose: NDArray[np.float64] | None = None
    bone_pose: dict[int, NDArray[np.float64]] = field(default_factory=dict)
    share: str | None = None


@dataclass(frozen=True)
class Display:
    """One display of a slot in a skin: ``image``, ``mesh``, ``armature`` (a child armature,
    `path` naming it), ``boundingBox`` or ``path``; its transform in the slot's bone frame and
    pivot (0..1 of the image, 0.5 the centre); `where`: its JSON path, for messages."""

    kind: str
    name: str
    path: str
    transform: Transform
    pivot: tuple[float, float] = (0.5, 0.5)
    mesh: Mesh | None = None
    vertices: NDArray[np.float64] | None = None
    where: str = ""


@dataclass(frozen=True)
class IK:
    """An IK constraint: `bone` is the last bone of the chain (with its parent when chain is
    1), pulled toward the head of bone `target`."""

    name: str
    bone: int
    target: int
    chain: int
    bend_positive: bool
    weight: float


@dataclass(frozen=True)
class Timeline:
    """Key frames: `starts` (K,) frame numbers, `values` (K, C) and one tween per frame to
    the next: ``("step",)``, ``("linear",)``, ``("quad_in" | "quad_out" | "quad_in_out",
    easing)`` (DragonBones' tweenEasing blend, easing in 0..1) or ``("curve", (x2, y2, x3,
    y3, ...))`` (the frame's Bézier ``curve`` points) or ``("samples", (y1, ...))`` (a
    binary file's curve, sampled at (i + 1) / (n + 1) of the frame). `wraps`: the last
    frame tweens into the first at the animation's end (it starts before the end and has
    a tween)."""

    starts: NDArray[np.float64]
    values: NDArray[np.float64]
    tweens: tuple[tuple[Any, ...], ...]
    wraps: bool = False


@dataclass(frozen=True)
class Action:
    """An event, sound or play action at frame `frame`: `kind` is ``event``, ``sound`` or
    ``play``; `data` holds the bone, slot and the ints/floats/strings it carries."""

    frame: float
    kind: str
    name: str
    data: dict[str, Any]


@dataclass
class Animation:
    """An animation: `duration` in frames, `play_times` (0: loop for ever), timelines of
    bones (bone index -> kind -> Timeline; kinds ``translate`` (x, y), ``rotate`` (rotation,
    skew), ``scale`` (x, y) and the older combined ``all`` (x, y, rotation, skew, scale x,
    scale y)), of slots (slot index -> ``display`` (index) / ``color`` (8)), free-form
    deforms ((skin, slot, display name) -> Timeline of (2V) offsets in the slot's space),
    the draw order (``zorder``: per frame the slot drawn at each place) and actions."""

    name: str
    duration: int
    play_times: int
    fade_in: float
    bones: dict[int, dict[str, Timeline]] = field(default_factory=dict)
    slots: dict[int, dict[str, Timeline]] = field(default_factory=dict)
    deforms: dict[tuple[str, int, str], Timeline] = field(default_factory=dict)
    zorder: Timeline | None = None
    actions: list[Action] = field(default_factory=list)


@dataclass
class Armature:
    """One armature: bones (parent first), slots in setup draw order, skins (name -> slot
    index -> displays), IK constraints, animations, the default animation and frame rate."""

    name: str
    frame_rate: float
    kind: str
    bones: list[Bone]
    slots: list[Slot]
    skins: dict[str, dict[int, list[Display]]]
    ik: list[IK]
    animations: list[Animation]
    default_animation: str | None


@dataclass
class Document:
    """A whole ske document: version, name, frame rate and armatures."""

    version: str
    name: str
    frame_rate: float
    armatures: list[Armature]


def parse_version(raw: dict[str, Any], place: Place) -> str:
    """The document's ``version``, refused unless within :data:`OLDEST` .. :data:`NEWEST`."""
    version = raw.get("version")
    if not isinstance(version, str):
        raise place.error(f"no DragonBones version (expected \"version\": \"5.5\" or another "
                          f"of {OLDEST[0]}.{OLDEST[1]} to {NEWEST[0]}.{NEWEST[1]})")
    try:
        parts = tuple(int(p) for p in version.strip().split(".")[:2])
    except ValueError:
        parts = ()
    if len(parts) != 2 or not OLDEST <= parts <= NEWEST:
        raise place.at("version").error(
            f"DragonBones version {version[:40]!r} is not read: bones reads versions "
            f"{OLDEST[0]}.{OLDEST[1]} to {NEWEST[0]}.{NEWEST[1]}")
    return version


def parse_document(raw: Any, file: str | os.PathLike | None) -> Document:
    """The ske JSON `raw` (already parsed) as a :class:`Document`; FormatError on bad input."""
    root = Place(file, None, "")
    raw = obj(raw, root)
    version = parse_version(raw, root)
    if flag(raw, "isGlobal", root, False):
        raise root.at("isGlobal").error("global bone transforms (isGlobal) are not read; "
                                        "export the file with local transforms")
    rate = number(raw, "frameRate", root, 24.0)
    armatures = [parse_armature(a, p, rate)
                 for p, a in items(member(raw, "armature", root), root.at("armature"))]
    if not armatures:
        raise root.at("armature").error("no armatures")
    return Document(version, text(raw, "name", root, ""), rate, armatures)


def parse_transform(raw: Any, place: Place, normalize: bool = True) -> Transform:
    """A ``transform`` object: x, y, and skX/skY (or rotate/skew) degrees, scX, scY."""
    raw = obj(raw, place)
    if "rotate" in raw or "skew" in raw:
        rotation = number(raw, "rotate", place) * DEG
        skew = number(raw, "skew", place) * DEG
        if normalize:
            rotation, skew = normalize_radian(rotation), normalize_radian(skew)
    else:
        rotation = number(raw, "skY", place) * DEG
        skew_x = number(raw, "skX", place) * DEG
        if normalize:
            rotation, skew_x = normalize_radian(rotation), normalize_radian(skew_x)
        skew = skew_x - rotation
    return Transform(number(raw, "x", place), number(raw, "y", place), rotation, skew,
                     number(raw, "scX", place, 1.0), number(raw, "scY", place, 1.0))


def parse_color(raw: Any, place: Place) -> tuple[float, ...]:
    """A colour transform object (aM..bM percent multipliers, aO..bO offsets) in
    :data:`NO_COLOR` order, multipliers as fractions."""
    raw = obj(raw, place)
    values = [number(raw, k, place, 100.0 if k.endswith("M") else 0.0) for k in _COLOR_KEYS]
    return tuple(v / 100.0 for v in values[:4]) + tuple(values[4:])


def parse_armature(raw: Any, place: Place, document_rate: float) -> Armature:
    """One entry of ``armature``."""
    raw = obj(raw, place)
    name = text(raw, "name", place, "")
    place = place.within(name)
    rate = number(raw, "frameRate", place, document_rate) or 24.0
    if rate <= 0.0:
        raise place.at("frameRate").error(f"expected a positive frame rate, got {rate:g}")
    kind = text(raw, "type", place, "Armature") if not isinstance(raw.get("type"), int) \
        else str(raw["type"])
    bones = _parse_bones(raw.get("bone", []), place.at("bone"))
    index = {b.name: i for i, b in enumerate(bones)}
    slots = _parse_slots(raw.get("slot", []), place.at("slot"), index)
    slot_index = {s.name: i for i, s in enumerate(slots)}
    skins = _parse_skins(raw.get("skin", []), place.at("skin"), slot_index, len(bones))
    ik = [_parse_ik(r, p, index) for p, r in items(raw.get("ik", []), place.at("ik"))]
    animations = []
    for p, r in items(raw.get("animation", []), place.at("animation")):
        animations.append(_parse_animation(r, p, index, slot_index, skins, len(slots)))
    default = None
    for p, r in items(raw.get("defaultActions", []), place.at("defaultActions")):
        r = obj(r, p)
        if "gotoAndPlay" in r:
            default = text(r, "gotoAndPlay", p)
    return Armature(name, rate, kind, bones, slots, skins, ik, animations, default)


def _parse_bones(raw: Any, place: Place) -> list[Bone]:
    bones: list[Bone] = []
    index: dict[str, int] = {}
    later = {obj(r, p).get("name") for p, r in items(raw, place)}
    for p, r in items(raw, place):
        r = obj(r, p)
        name = text(r, "name", p)
        if name in index:
            raise p.at("name").error(f"a second bone named {name!r}")
        parent = -1
        if r.get("parent") not in (None, ""):
            parent_name = text(r, "parent", p)
            if parent_name not in index:
                why = ("is listed after it (parents must come before their children)"
                       if parent_name in later else "does not exist")
                raise p.at("parent").error(f"bone {name!r}: parent {parent_name!r} {why}")
            parent = index[parent_name]
        inherit = tuple(flag(r, k, p, True) for k in ("inheritTranslation", "inheritRotation",
                                                      "inheritScale", "inheritReflection"))
        transform = parse_transform(r.get("transform", {}), p.at("transform"))
        index[name] = len(bones)
        bones.append(Bone(name, parent, number(r, "length", p), transform, inherit))
    return bones


def _bone(raw: dict[str, Any], key: str, place: Place, index: dict[str, int]) -> int:
    name = text(raw, key, place)
    if name not in index:
        raise place.at(key).error(f"no bone named {name!r}")
    return index[name]


def _parse_slots(raw: Any, place: Place, bones: dict[str, int]) -> list[Slot]:
    slots: list[Slot] = []
    seen: set[str] = set()
    for p, r in items(raw, place):
        r = obj(r, p)
        name = text(r, "name", p)
        if name in seen:
            raise p.at("name").error(f"a second slot named {name!r}")
        seen.add(name)
        color = parse_color(r["color"], p.at("color")) if "color" in r else NO_COLOR
        blend = r.get("blendMode", "normal")
        if isinstance(blend, (int, float)) and not isinstance(blend, bool) \
                and blend in range(len(BLEND_MODES)):
            blend = BLEND_MODES[int(blend)]
        if not isinstance(blend, str) or blend.lower() not in BLEND_MODES:
            raise p.at("blendMode").error(f"unknown blend mode {blend!r}; known: "
                                          + ", ".join(BLEND_MODES))
        slots.append(Slot(name, _bone(r, "parent", p, bones),
                          integer(r, "displayIndex", p, 0, low=-1), color, blend.lower()))
    return slots


def _parse_skins(raw: Any, place: Place, slots: dict[str, int], bone_count: int
                 ) -> dict[str, dict[int, list[Display]]]:
    skins: dict[str, dict[int, list[Display]]] = {}
    for p, r in items(raw, place):
        r = obj(r, p)
        name = text(r, "name", p, "") or "default"
        skin = skins.setdefault(name, {})
        for sp, s in items(r.get("slot", []), p.at("slot")):
            s = obj(s, sp)
            slot_name = text(s, "name", sp)
            if slot_name not in slots:
                raise sp.at("name").error(f"skin {name!r} names no slot {slot_name!r}")
            skin[slots[slot_name]] = [_parse_display(d, dp, bone_count)
                                      for dp, d in items(s.get("display", []),
                                                         sp.at("display"))]
        for displays in skin.values():
            for d in displays:
                if d.mesh is not None and d.mesh.share is not None and not any(
                        o.name == d.mesh.share and o.mesh is not None and o.mesh.share is None
                        for o in displays):
                    raise p.error(f"skin {name!r}: mesh {d.name!r} shares mesh "
                                  f"{d.mesh.share!r}, which its slot does not have")
    return skins


def _parse_display(raw: Any, place: Place, bone_count: int) -> Display:
    raw = obj(raw, place)
    name = text(raw, "name", place, "")
    path = text(raw, "path", place, "") or name
    kind_raw = raw.get("type", "image")
    kind = DISPLAY_TYPES.get(str(kind_raw).lower()) if not isinstance(kind_raw, bool) else None
    if kind is None:
        raise place.at("type").error(f"unknown display type {kind_raw!r}; known: image, "
                                     "armature, mesh, boundingBox, path")
    transform = parse_transform(raw.get("transform", {}), place.at("transform"))
    pivot = (0.5, 0.5)
    if "pivot" in raw:
        pv = obj(raw["pivot"], place.at("pivot"))
        pivot = (number(pv, "x", place.at("pivot")), number(pv, "y", place.at("pivot")))
    mesh = _parse_mesh(raw, place, bone_count) if kind == "mesh" else None
    vertices = None
    if kind == "boundingBox":
        flat = numbers(raw, "vertices", place, 2, required=False)
        vertices = np.asarray(flat or [], dtype=np.float64).reshape(-1, 2)
    return Display(kind, name, path, transform, pivot, mesh, vertices, place.path)


def _parse_mesh(raw: dict[str, Any], place: Place, bone_count: int) -> Mesh:
    share = raw.get("share")
    width, height = number(raw, "width", place), number(raw, "height", place)
    empty = np.zeros((0, 2))
    if share not in (None, ""):
        return Mesh(empty, empty, np.zeros((0, 3), np.int64), np.zeros((0, 2), np.int64),
                    width, height, share=text(raw, "share", place))
    vertices = np.asarray(numbers(raw, "vertices", place, 2), dtype=np.float64).reshape(-1, 2)
    count = len(vertices)
    uvs = np.asarray(numbers(raw, "uvs", place, 2), dtype=np.float64).reshape(-1, 2)
    if len(uvs) != count:
        raise place.at("uvs").error(f"{len(uvs)} uv pairs for {count} vertices")
    triangles = _indices(raw, "triangles", place, 3, count)
    edges = _indices(raw, "edges", place, 2, count, required=False)
    if "weights" not in raw:
        return Mesh(vertices, uvs, triangles, edges, width, height)
    slot_pose = np.asarray(numbers(raw, "slotPose", place, 6), dtype=np.float64)
    if len(slot_pose) != 6:
        raise place.at("slotPose").error(f"expected 6 numbers (a, b, c, d, tx, ty), got "
                                         f"{len(slot_pose)}")
    poses = np.asarray(numbers(raw, "bonePose", place, 7), dtype=np.float64).reshape(-1, 7)
    bone_pose = {}
    for row, pose in enumerate(poses):
        b = pose[0]
        if b != int(b) or not 0 <= b < bone_count:
            raise place.at("bonePose").at(row * 7).error(
                f"bone index {b:g} names no bone (the armature has {bone_count})")
        bone_pose[int(b)] = _matrix(pose[1:])
    ids, weights = _weights(numbers(raw, "weights", place), place.at("weights"), count,
                            bone_pose)
    return Mesh(vertices, uvs, triangles, edges, width, height, ids, weights,
                _matrix(slot_pose), bone_pose)


def _matrix(six: NDArray[np.float64]) -> NDArray[np.float64]:
    """DragonBones' (a, b, c, d, tx, ty) as the (2, 3) matrix [[a, c, tx], [b, d, ty]]."""
    a, b, c, d, tx, ty = six
    return np.array([[a, c, tx], [b, d, ty]])


def _indices(raw: dict[str, Any], key: str, place: Place, width: int, count: int,
             required: bool = True) -> NDArray[np.int64]:
    flat = numbers(raw, key, place, width, required=required) or []
    out = np.asarray(flat, dtype=np.float64).reshape(-1, width)
    bad = (out != np.floor(out)) | (out < 0) | (out >= count)
    if bad.any():
        k = int(np.flatnonzero(bad.ravel())[0])
        raise place.at(key).at(k).error(f"expected a vertex index below {count}, got "
                                        f"{flat[k]!r}")
    return out.astype(np.int64)


def _weights(flat: list[float], place: Place, count: int,
             bone_pose: dict[int, NDArray[np.float64]]
             ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """``weights``: per vertex a bone count n then n (bone index, weight) pairs, as
    (V, K) bone indices and weights padded with -1 and 0."""
    rows: list[tuple[list[int], list[float]]] = []
    i = 0
    for v in range(count):
        if i >= len(flat):
            raise place.error(f"ends at vertex {v} of {count}")
        n = flat[i]
        if n != int(n) or n < 1 or i + 1 + 2 * int(n) > len(flat):
            raise place.at(i).error(f"vertex {v}: expected a bone count with that many "
                                    f"(bone, weight) pairs after it, got {n!r}")
        pairs = flat[i + 1: i + 1 + 2 * int(n)]
        ids = pairs[0::2]
        for k, b in enumerate(ids):
            if b not in bone_pose:
                raise place.at(i + 1 + 2 * k).error(
                    f"vertex {v}: bone index {b!r} has no bonePose (a bone the mesh is not "
                    "bound to, or none at all)")
        w = pairs[1::2]
        if any(x < 0 for x in w) or sum(w) <= 0:
            raise place.at(i).error(f"vertex {v}: weights must be >= 0 with a positive sum")
        rows.append(([int(b) for b in ids], list(w)))
        i += 1 + 2 * int(n)
    if i != len(flat):
        raise place.error(f"{len(flat) - i} numbers left after the {count} vertices")
    width = max((len(r[0]) for r in rows), default=1)
    ids_out = np.full((count, width), -1, dtype=np.int64)
    w_out = np.zeros((count, width))
    for v, (b, w) in enumerate(rows):
        ids_out[v, :len(b)] = b
        w_out[v, :len(w)] = w
    return ids_out, w_out


def _parse_ik(raw: Any, place: Place, bones: dict[str, int]) -> IK:
    raw = obj(raw, place)
    weight = number(raw, "weight", place, 1.0)
    return IK(text(raw, "name", place, ""), _bone(raw, "bone", place, bones),
              _bone(raw, "target", place, bones), integer(raw, "chain", place, 0, high=1),
              flag(raw, "bendPositive", place, True), weight)


# ------------------------------------------------------------------------------ animations

def _parse_animation(raw: Any, place: Place, bones: dict[str, int], slots: dict[str, int],
                     skins: dict[str, dict[int, list[Display]]], slot_count: int) -> Animation:
    raw = obj(raw, place)
    name = text(raw, "name", place, "") or "default"
    duration = max(integer(raw, "duration", place, 1), 1)
    anim = Animation(name, duration, integer(raw, "playTimes", place, 1),
                     number(raw, "fadeInTime", place))
    if "frame" in raw:
        anim.actions += _actions(raw["frame"], place.at("frame"), duration, {})
    for p, r in items(raw.get("bone", []), place.at("bone")):
        r = obj(r, p)
        b = _bone(r, "name", p, bones)
        timelines = anim.bones.setdefault(b, {})
        for key, kind in (("translateFrame", "translate"), ("rotateFrame", "rotate"),
                          ("scaleFrame", "scale"), ("frame", "all")):
            if key in r:
                tl = _timeline(r[key], p.at(key), duration, anim.play_times, kind)
                if tl is not None:
                    timelines[kind] = tl
                if kind == "all":
                    anim.actions += _actions(r[key], p.at(key), duration, {"bone": r["name"]})
    for p, r in items(raw.get("slot", []), place.at("slot")):
        r = obj(r, p)
        s_name = text(r, "name", p)
        if s_name not in slots:
            raise p.at("name").error(f"no slot named {s_name!r}")
        timelines = anim.slots.setdefault(slots[s_name], {})
        for kind, keys in (("display", ("displayFrame", "frame")),
                           ("color", ("colorFrame", "frame"))):
            key = next((k for k in keys if k in r), None)
            if key is None or (key == "frame" and not _has_any(r[key], kind)):
                continue
            tl = _timeline(r[key], p.at(key), duration, anim.play_times, kind)
            if tl is not None:
                timelines[kind] = tl
            if kind == "display":
                anim.actions += _actions(r[key], p.at(key), duration, {"slot": s_name})
    for p, r in items(raw.get("ffd", []), place.at("ffd")):
        key, vertex_count = _deform_target(obj(r, p), p, slots, skins)
        tl = _timeline(r.get("frame", []), p.at("frame"), duration, anim.play_times,
                       "deform", vertex_count)
        if tl is not None:
            anim.deforms[key] = tl
    if "zOrder" in raw:
        zp = place.at("zOrder")
        tl = _timeline(obj(raw["zOrder"], zp).get("frame", []), zp.at("frame"), duration,
                       anim.play_times, "zorder", slot_count)
        anim.zorder = tl
    return anim


def _has_any(frames: Any, kind: str) -> bool:
    """Whether the older combined slot ``frame`` list keys `kind` (display or color)."""
    keys = ("displayIndex", "value") if kind == "display" else ("color", "value")
    return isinstance(frames, list) and any(isinstance(f, dict) and any(k in f for k in keys)
                                            for f in frames)


def _deform_target(raw: dict[str, Any], place: Place, slots: dict[str, int],
                   skins: dict[str, dict[int, list[Display]]]) -> tuple[tuple[str, int, str],
                                                                        int]:
    skin = text(raw, "skin", place, "") or "default"
    slot_name = text(raw, "slot", place)
    display = text(raw, "name", place)
    if skin not in skins:
        raise place.at("skin").error(f"no skin named {skin!r}")
    if slot_name not in slots:
        raise place.at("slot").error(f"no slot named {slot_name!r}")
    slot = slots[slot_name]
    mesh = next((d.mesh for d in skins[skin].get(slot, []) if d.name == display
                 and d.mesh is not None), None)
    if mesh is None:
        raise place.at("name").error(f"slot {slot_name!r} of skin {skin!r} has no mesh "
                                     f"display {display!r}")
    if mesh.share is not None:
        mesh = next(d.mesh for d in skins[skin][slot] if d.name == mesh.share)
    assert mesh is not None
    return (skin, slot, display), len(mesh.vertices)


def _frame_starts(frames: list[tuple[Place, dict[str, Any]]], place: Place,
                  duration: int) -> NDArray[np.float64]:
    """Each frame's first frame number, from the durations before it; refused where the
    frames run past the animation's `duration` frames."""
    lengths = np.array([number(r, "duration", p, 1.0) for p, r in frames])
    bad = (lengths < 0) | (lengths != np.floor(lengths))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise frames[k][0].at("duration").error(
            f"expected a whole number of frames >= 0, got {lengths[k]:g}")
    starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    total = float(lengths.sum())
    if total > duration:
        raise place.error(f"frame durations add up to {total:g} frames, more than the "
                          f"animation's duration of {duration} frames")
    return starts


def _tween(raw: dict[str, Any], place: Place) -> tuple[Any, ...]:
    """A frame's tween to the next frame (see :class:`Timeline`)."""
    if "curve" in raw:
        curve = numbers(raw, "curve", place)
        if len(curve) % 6 != 4:
            raise place.at("curve").error(
                f"a curve holds 4 + 6n numbers (x2, y2, x3, y3, then x4, y4, x2, y2, x3, y3 "
                f"for each further segment), got {len(curve)}")
        knots = [0.0, *curve[4::6], 1.0]
        for i in range(len(knots) - 1):
            lo, hi = knots[i], knots[i + 1]
            if hi < lo or not lo <= curve[6 * i] <= hi or not lo <= curve[6 * i + 2] <= hi:
                raise place.at("curve").error(
                    f"segment {i}: the joints' x must rise within 0..1 and each segment's "
                    f"control points' x lie between its joints ({lo:g} to {hi:g})")
        return ("curve", tuple(float(c) for c in curve))
    easing = raw.get("tweenEasing")
    if easing is None:
        return ("step",)
    value = number(raw, "tweenEasing", place)
    if value == 0.0:
        return ("linear",)
    if value < 0.0:
        return ("quad_in", min(-value, 1.0))
    if value <= 1.0:
        return ("quad_out", value)
    return ("quad_in_out", min(value - 1.0, 1.0))


def _timeline(raw: Any, place: Place, duration: int, play_times: int, kind: str,
              count: int = 0) -> Timeline | None:
    """A timeline of `kind` (translate, rotate, scale, all, display, color, deform, zorder)
    from its frame list; None for an empty list. `count`: the vertex count of a deform,
    the slot count of a zorder."""
    frames = [(p, obj(r, p)) for p, r in items(raw, place)]
    if not frames:
        return None
    starts = _frame_starts(frames, place, duration)
    tweens = []
    for k, (p, r) in enumerate(frames):
        holds = kind in ("display", "zorder") or (k == len(frames) - 1 and
                                                  starts[k] >= duration)
        tweens.append(("step",) if holds else _tween(r, p))
    values = _values(frames, kind, count)
    wraps = (tweens[-1][0] != "step" and starts[-1] < duration and len(frames) > 1
             and play_times == 0)
    if not wraps:
        tweens[-1] = ("step",)
    return Timeline(starts, values, tuple(tweens), wraps)


def _values(frames: list[tuple[Place, dict[str, Any]]], kind: str, count: int
            ) -> NDArray[np.float64]:
    if kind == "translate":
        return np.array([[number(r, "x", p), number(r, "y", p)] for p, r in frames])
    if kind == "scale":
        return np.array([[number(r, "x", p, 1.0), number(r, "y", p, 1.0)] for p, r in frames])
    if kind in ("rotate", "all"):
        return _unwrapped(frames, kind)
    if kind == "display":
        return np.array([[integer(r, "value" if "value" in r else "displayIndex", p, 0,
                                  low=-1)] for p, r in frames], dtype=np.float64)
    if kind == "color":
        rows = []
        for p, r in frames:
            key = "value" if "value" in r else "color"
            rows.append(parse_color(r[key], p.at(key)) if key in r else NO_COLOR)
        return np.array(rows)
    if kind == "deform":
        return np.stack([_deform_offsets(r, p, count) for p, r in frames])
    return np.stack([_zorder(r, p, count) for p, r in frames])


def _unwrapped(frames: list[tuple[Place, dict[str, Any]]], kind: str) -> NDArray[np.float64]:
    """Rotation keys unwrapped as DragonBones' parser does: each key after the first goes the
    short way from the one before, or, after a frame with ``clockwise`` (``tweenRotate`` in
    the older ``frame`` timelines) n, n whole turns on (counting the turn to the key)."""
    turns_key = "clockwise" if kind == "rotate" else "tweenRotate"
    rows = []
    previous, turns = 0.0, 0.0
    for k, (p, r) in enumerate(frames):
        if kind == "rotate":
            rotation = number(r, "rotate", p) * DEG
            rest: list[float] = [number(r, "skew", p) * DEG]
        else:
            t = parse_transform(r.get("transform", {}), p.at("transform"))
            rotation = t.rotation
            rest = [t.skew, t.scale_x, t.scale_y]
            head = [t.x, t.y]
        if k > 0:
            if turns == 0:
                rotation = previous + normalize_radian(rotation - previous)
            else:
                if (rotation >= previous) if turns > 0 else (rotation <= previous):
                    turns = turns - 1 if turns > 0 else turns + 1
                rotation = rotation + 2.0 * math.pi * turns
        turns = number(r, turns_key, p)
        previous = rotation
        rows.append([rotation, *rest] if kind == "rotate" else [*head, rotation, *rest])
    return np.array(rows)


def _deform_offsets(raw: dict[str, Any], place: Place, count: int) -> NDArray[np.float64]:
    """A deform frame's offsets (2V,): ``vertices`` from index ``offset``, zeros elsewhere."""
    out = np.zeros(2 * count)
    values = numbers(raw, "vertices", place, required=False) or []
    start = integer(raw, "offset", place, 0)
    if start + len(values) > 2 * count:
        raise place.at("vertices").error(
            f"{len(values)} numbers from offset {start} run past the mesh's {count} vertices")
    out[start:start + len(values)] = values
    return out


def _zorder(raw: dict[str, Any], place: Place, count: int) -> NDArray[np.float64]:
    """A draw order frame's order (S,): the slot drawn at each place, from its ``zOrder``
    pairs (slot index, places moved), as DragonBones' parser builds it."""
    pairs = numbers(raw, "zOrder", place, 2, required=False) or []
    if not pairs:
        return np.arange(count, dtype=np.float64)
    orders = [-1] * count
    unchanged: list[int] = []
    original = 0
    where = place.at("zOrder")
    for i in range(0, len(pairs), 2):
        slot, move = pairs[i], pairs[i + 1]
        if slot != int(slot) or not original <= slot < count:
            raise where.at(i).error(f"expected a slot index in rising order below {count}, "
                                    f"got {slot:g}")
        while original != slot:
            unchanged.append(original)
            original += 1
        target = original + move
        if target != int(target) or not 0 <= target < count or orders[int(target)] != -1:
            raise where.at(i + 1).error(f"slot {int(slot)} moved by {move:g} leaves the "
                                        f"{count} places or lands on a taken one")
        orders[int(target)] = original
        original += 1
    unchanged += range(original, count)
    fill = iter(unchanged)
    return np.array([o if o != -1 else next(fill) for o in orders], dtype=np.float64)


def _actions(raw: Any, place: Place, duration: int, owner: dict[str, str]) -> list[Action]:
    """The events, sounds and play actions of an action frame list (or of the older
    bone/slot frames that carry them)."""
    frames = [(p, obj(r, p)) for p, r in items(raw, place)]
    if not frames:
        return []
    starts = _frame_starts(frames, place, duration)
    out = []
    for start, (p, r) in zip(starts, frames, strict=True):
        for key, kind in (("event", "event"), ("sound", "sound"), ("action", "play")):
            if key in r:
                out.append(Action(float(start), kind, text(r, key, p), dict(owner)))
        for key, kind in (("events", "event"), ("actions", "play")):
            for ap, a in items(r.get(key, []), p.at(key)):
                a = obj(a, ap)
                if "gotoAndPlay" in a:
                    out.append(Action(float(start), "play", text(a, "gotoAndPlay", ap),
                                      dict(owner)))
                    continue
                data = dict(owner)
                for k in ("bone", "slot"):
                    if k in a:
                        data[k] = text(a, k, ap)
                for k in ("ints", "floats"):
                    if k in a:
                        data[k] = numbers(a, k, ap)
                if "strings" in a:
                    data["strings"] = [text({"s": s}, "s", ap.at("strings").at(i))
                                       for i, s in enumerate(a["strings"])
                                       if isinstance(a["strings"], list)]
                type_ = a.get("type", kind)
                kind_a = {0: "play", 10: "event", 11: "sound", "play": "play",
                          "frame": "event", "sound": "sound"}.get(type_, kind) \
                    if not isinstance(type_, (list, dict)) else kind
                out.append(Action(float(start), kind_a, text(a, "name", ap, ""), data))
    return out
