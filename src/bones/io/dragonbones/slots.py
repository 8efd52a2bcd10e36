"""A DragonBones armature's slots, skins and displays as a bones slot layer, with its mesh
skins, slot / draw-order / deform tracks.

Images become :class:`~bones.skin.slots.RegionAttachment` (centred where the pivot puts the
image's middle, sized by the atlas region's untrimmed frame), meshes
:class:`~bones.skin.slots.MeshAttachment` over a bones :class:`~bones.Skin`: weighted meshes
bind with ``slotPose`` (vertices to the armature) and ``bonePose`` (each bone's bind matrix,
inverted into the inverse bind matrices), others are rigid to the slot's bone at the setup
pose. Bounding boxes are kept; child armature displays are listed, not drawn. Everything is
flipped from y down to y up as :mod:`bones.io.dragonbones.build` says.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.anim.deform import DeformTrack
from bones.anim.slot_tracks import DrawOrderTrack, SlotTrack
from bones.errors import Diagnostics
from bones.io.dragonbones.build import FLIP
from bones.io.dragonbones.document import Animation, Armature, Display
from bones.io.dragonbones.fields import Place
from bones.io.dragonbones.keys import timeline_keys
from bones.skeleton.skeleton import Skeleton
from bones.skin.atlas import Atlas
from bones.skin.skin import Skin
from bones.skin.slots import (
    BoundingBoxAttachment,
    MeshAttachment,
    RegionAttachment,
    Slot,
    SlotLayer,
)

#: DragonBones blend modes bones draws; the others draw as ``normal`` (with a warning).
BLENDS = {"normal": "normal", "add": "additive", "multiply": "multiply", "screen": "screen"}


@dataclass
class SlotParts:
    """What :func:`slot_layer` makes: the layer, the mesh skins (in ``asset.skins`` order),
    each display's attachment name per (skin, slot, display index), the child armatures
    shown by slots, and the mesh space of each mesh ((skin, slot, name) -> (2, 2) that turns
    a DragonBones offset in the slot's space into one in the skin's bind space)."""

    layer: SlotLayer
    skins: list[Skin]
    names: dict[tuple[str, int], list[str | None]]
    child_armatures: list[dict[str, Any]] = field(default_factory=list)
    offset_space: dict[tuple[str, int, str], NDArray[np.float64]] = field(default_factory=dict)


def _color(color: tuple[float, ...]) -> tuple[float, float, float, float]:
    """A DragonBones colour transform's multipliers as RGBA in 0..1."""
    a, r, g, b = (min(max(c, 0.0), 1.0) for c in color[:4])
    return (r, g, b, a)


def slot_layer(armature: Armature, skeleton: Skeleton, rest_world: NDArray[np.float64],
               atlas: Atlas | None, place: Place, diag: Diagnostics) -> SlotParts:
    """The armature's slot layer. rest_world: bones' world matrices (J, 3, 3) of the setup
    pose (rigid meshes bind there). A display naming a region the atlas lacks is a
    FormatError."""
    skins: list[Skin] = []
    tables: dict[str, dict[tuple[int, str], Any]] = {}
    names: dict[tuple[str, int], list[str | None]] = {}
    parts = SlotParts(SlotLayer([]), skins, names)
    for skin_name, by_slot in armature.skins.items():
        table = tables.setdefault(skin_name, {})
        for s, displays in by_slot.items():
            slot = armature.slots[s]
            listed: list[str | None] = []
            for i, d in enumerate(displays):
                name = d.name if d.name not in listed else f"{d.name}#{i}"
                listed.append(name)
                where = Place(place.file, armature.name, d.where)
                att = _attachment(d, name, slot.bone, skeleton, rest_world, atlas, parts,
                                  (skin_name, s), where, diag)
                if att is not None:
                    table[(s, name)] = att
            for d, name in zip(displays, listed, strict=True):
                if d.mesh is not None and d.mesh.share is not None:
                    source = table[(s, d.mesh.share)]
                    table[(s, name)] = MeshAttachment(name, d.path, source.skin, source.hull,
                                                      source.edges, parent=source.name)
            names[(skin_name, s)] = listed
    slots = []
    for s, slot in enumerate(armature.slots):
        if any(slot.color[4:]):
            diag.warn(f"armature {armature.name!r}: slot {slot.name!r}: colour offsets "
                      "(aO, rO, gO, bO) are not kept; the multipliers are")
        blend = BLENDS.get(slot.blend)
        if blend is None:
            diag.warn(f"armature {armature.name!r}: slot {slot.name!r}: blend mode "
                      f"{slot.blend!r} draws as normal")
            blend = "normal"
        shown = display_name(parts, s, slot.display_index)
        if shown is not None and not any((s, shown) in t for t in tables.values()):
            shown = None
        slots.append(Slot(slot.name, slot.bone, _color(slot.color), None, blend, shown))
    parts.layer = SlotLayer(slots, tables)
    return parts


def display_name(parts: SlotParts, slot: int, index: int) -> str | None:
    """The attachment name of display `index` of a slot (in the default skin, else the first
    skin that has the slot), or None (index -1 or past the displays)."""
    listed = parts.names.get(("default", slot))
    if listed is None:
        listed = next((v for (_, s), v in parts.names.items() if s == slot), [])
    return listed[index] if 0 <= index < len(listed) else None


def _attachment(d: Display, name: str, bone: int, skeleton: Skeleton,
                rest_world: NDArray[np.float64], atlas: Atlas | None, parts: SlotParts,
                key: tuple[str, int], where: Place, diag: Diagnostics) -> Any:
    t = d.transform
    if d.kind == "image":
        region = atlas.region(d.path) if atlas is not None else None
        if atlas is not None and region is None:
            raise where.error(f"display {d.name!r}: the atlas has no region {d.path!r}")
        w = region.original_width if region is not None else 0.0
        h = region.original_height if region is not None else 0.0
        if abs(t.skew) > 1e-9:
            diag.warn(f"armature {where.armature!r}: {where.path}: display {d.name!r} is "
                      "skewed; bones' region attachments hold no skew, it draws unskewed")
        off = np.array([(0.5 - d.pivot[0]) * w * t.scale_x, (0.5 - d.pivot[1]) * h * t.scale_y])
        c, s = np.cos(t.rotation), np.sin(t.rotation)
        cx = t.x + c * off[0] - s * off[1]
        cy = t.y + s * off[0] + c * off[1]
        return RegionAttachment(name, d.path, cx, -cy, -t.rotation, t.scale_x, t.scale_y,
                                w, h)
    if d.kind == "mesh":
        mesh = d.mesh
        assert mesh is not None
        if mesh.share is not None:
            return None  # linked in a second pass, once its source exists
        skin, space = _mesh_skin(mesh, bone, skeleton, rest_world, name)
        parts.skins.append(skin)
        parts.offset_space[(key[0], key[1], name)] = space
        return MeshAttachment(name, d.path, len(parts.skins) - 1, len(mesh.edges),
                              mesh.edges if len(mesh.edges) else None)
    if d.kind == "boundingBox" and d.vertices is not None and len(d.vertices) >= 3:
        return BoundingBoxAttachment(name, d.vertices * [1.0, -1.0])
    if d.kind == "armature":
        parts.child_armatures.append({"skin": key[0], "slot": key[1], "display": name,
                                      "armature": d.path})
        diag.warn(f"armature {where.armature!r}: {where.path}: display {d.name!r} shows the "
                  f"child armature {d.path!r}; bones lists it (extras) but does not draw "
                  "nested armatures")
        return None
    diag.warn(f"armature {where.armature!r}: {where.path}: display {d.name!r} of type "
              f"{d.kind!r} is not kept")
    return None


def _mesh_skin(mesh: Any, bone: int, skeleton: Skeleton, rest_world: NDArray[np.float64],
               name: str) -> tuple[Skin, NDArray[np.float64]]:
    """The bones Skin of a mesh display, and the (2, 2) map of deform offsets (slot space, y
    down) into its bind space."""
    joints = len(skeleton.names)
    inverse = np.tile(np.eye(3), (joints, 1, 1))
    uv = mesh.uvs
    if mesh.bone_ids is None:
        world = rest_world[bone]
        positions = (world[:2, :2] @ (mesh.vertices * [1.0, -1.0]).T).T + world[:2, 2]
        inverse[bone] = np.linalg.inv(world)
        ids = np.full((len(positions), 1), bone, dtype=np.int64)
        weights = np.ones((len(positions), 1))
        space = world[:2, :2] @ FLIP[:2, :2]
    else:
        sp = np.vstack([mesh.slot_pose, [0.0, 0.0, 1.0]])
        bind = FLIP @ sp
        positions = (bind[:2, :2] @ mesh.vertices.T).T + bind[:2, 2]
        for b, pose in mesh.bone_pose.items():
            inverse[b] = np.linalg.inv(FLIP @ np.vstack([pose, [0.0, 0.0, 1.0]]) @ FLIP)
        ids, weights = mesh.bone_ids, mesh.weights
        space = bind[:2, :2]
    skin = Skin(positions, ids, weights, inverse, triangles=mesh.triangles, uv=uv, name=name)
    return skin, space


def slot_tracks(armature: Armature, anim: Animation, parts: SlotParts
                ) -> tuple[list[SlotTrack], DrawOrderTrack | None, list[DeformTrack]]:
    """One animation's slot tracks (attachment and rgba), draw order and deforms."""
    rate, duration = armature.frame_rate, anim.duration
    tracks: list[SlotTrack] = []
    for s, timelines in anim.slots.items():
        if "display" in timelines:
            keys = timeline_keys(timelines["display"], rate, duration)
            shown = [display_name(parts, s, int(i)) for i in keys.values[:, 0]]
            shown = [n if n is not None and parts.layer.has_attachment(s, n) else None
                     for n in shown]  # a child armature or path shows nothing here
            tracks.append(SlotTrack(s, "attachment", keys.times, shown))
        if "color" in timelines:
            keys = timeline_keys(timelines["color"], rate, duration)
            rgba = np.clip(keys.values[:, [1, 2, 3, 0]], 0.0, 1.0)
            tracks.append(SlotTrack(s, "rgba", keys.times, rgba, keys.interpolation,
                                    bezier=keys.bezier if keys.curved else None))
    order = None
    if anim.zorder is not None:
        keys = timeline_keys(anim.zorder, rate, duration)
        order = DrawOrderTrack(keys.times, keys.values.astype(np.int64))
    deforms = []
    for (skin, s, display), tl in anim.deforms.items():
        keys = timeline_keys(tl, rate, duration)
        space = parts.offset_space.get((skin, s, display))
        if space is None:
            continue
        offsets = keys.values.reshape(len(keys.times), -1, 2) @ space.T
        deforms.append(DeformTrack(s, display, keys.times, offsets, keys.interpolation,
                                   skin=skin, bezier=keys.bezier if keys.curved else None))
    return tracks, order, deforms
