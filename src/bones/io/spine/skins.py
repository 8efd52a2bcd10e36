"""Spine's ``slots`` and ``skins``: the slot layer and its attachments as bones data.

Skins come as a list of ``{name, attachments: {slot: {key: attachment}}}`` (3.8 and 4.x) or,
in older exports, as a map ``{skin: {slot: {key: attachment}}}``; both are read. Attachment
types: ``region`` (the default), ``mesh``, ``linkedmesh``, ``boundingbox``, ``point``,
``clipping`` and ``path``. A mesh becomes a :class:`bones.Skin` (appended to the asset's
skins) bound in the setup pose: a plain mesh's vertices are in its slot bone's frame (weight
1 to that bone), a weighted one's as :mod:`bones.io.spine.vertices` describes. A linked mesh
shares its parent's Skin. Angles become radians; colours 0..1.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.errors import FormatError
from bones.io.spine import vertices as vx
from bones.io.spine.bones_section import SpineBones
from bones.io.spine.document import Document
from bones.skin.skin import Skin
from bones.skin.slots import (
    DEFAULT_SKIN,
    BoundingBoxAttachment,
    ClippingAttachment,
    MeshAttachment,
    PathAttachment,
    PointAttachment,
    RegionAttachment,
    Slot,
    SlotLayer,
)

ATTACHMENT_TYPES = ("region", "mesh", "linkedmesh", "boundingbox", "point", "clipping", "path")
BLENDS = ("normal", "additive", "multiply", "screen")
_WHITE = "ffffffff"


@dataclass
class MeshBinding:
    """How a mesh's deform keys map onto its Skin: V vertices, and for a weighted mesh its
    influences and the setup world linear part of each influence's bone (N, 2, 2); for a
    plain one the slot bone's (2, 2)."""

    count: int
    influences: vx.Influences | None
    linear: NDArray[np.float64]


@dataclass
class SlotsAndSkins:
    """What the section gives the asset: the layer, the mesh Skins, each mesh's binding by
    (skin, slot index, key), and the skins' extra bones and constraints (kept as data)."""

    layer: SlotLayer
    meshes: list[Skin]
    bindings: dict[tuple[str, int, str], MeshBinding] = field(default_factory=dict)
    skin_extras: dict[str, dict[str, Any]] = field(default_factory=dict)


def read_slots(doc: Document, bones: SpineBones) -> tuple[list[Slot], dict[str, int]]:
    """The ``slots`` array as Slots in setup draw order, and Spine slot name -> index."""
    slots: list[Slot] = []
    index: dict[str, int] = {}
    for i, raw in enumerate(doc.field_arr(doc.root, "slots", "")):
        where = f"slots[{i}]"
        slot = doc.obj(raw, where)
        name = doc.name_of(slot, where)
        where = f"slots[{i}] ({name!r})"
        if name in index:
            raise doc.error(where, f"slot name {name!r} repeats slots[{index[name]}]")
        bone = doc.text(slot, "bone", None, where)
        if bone not in bones.index:
            raise doc.error(f"{where}.bone", f"bone {bone!r} is not a bone of the skeleton")
        dark = doc.color(slot, "dark", None, where, width=3)
        slots.append(Slot(name, bones.index[bone], tuple(doc.color(slot, "color", _WHITE,
                                                                   where)),
                          None if dark is None else tuple(dark),
                          doc.choice(slot, "blend", "normal", BLENDS, where),
                          doc.text(slot, "attachment", None, where)))
        index[name] = i
    return slots, index


class SkinReader:
    """Reads every skin's attachments; `world` (J, 3, 3) is the setup pose's world matrices,
    `regions` the atlas's regions' original (width, height) by name (None: no atlas, nothing
    to check against); a region attachment without a size takes its region's."""

    def __init__(self, doc: Document, bones: SpineBones, slots: list[Slot],
                 slot_index: dict[str, int], world: NDArray[np.float64],
                 regions: dict[str, tuple[float, float]] | None) -> None:
        self.doc, self.bones, self.slots = doc, bones, slots
        self.slot_index, self.world, self.regions = slot_index, world, regions
        self.sizes = regions or {}
        self.meshes: list[Skin] = []
        self.bindings: dict[tuple[str, int, str], MeshBinding] = {}
        self.linked: list[tuple[str, int, str, dict[str, Any], str]] = []

    def read(self) -> SlotsAndSkins:
        """The slot layer with every skin read (linked meshes resolved last)."""
        doc = self.doc
        raw = doc.root.get("skins", [])
        entries: list[tuple[str, dict[str, Any], str, dict[str, Any]]] = []
        if isinstance(raw, dict):  # the map form of older exports
            for name, slots in raw.items():
                entries.append((name, doc.obj(slots, f"skins.{name}"), f"skins.{name}", {}))
        else:
            for i, item in enumerate(doc.arr(raw, "skins")):
                where = f"skins[{i}]"
                skin = doc.obj(item, where)
                name = doc.name_of(skin, where)
                entries.append((name, doc.field_obj(skin, "attachments", where),
                                f"{where}.attachments",
                                {k: v for k, v in skin.items()
                                 if k in ("bones", "ik", "transform", "path", "physics")}))
        tables: dict[str, dict[tuple[int, str], Any]] = {DEFAULT_SKIN: {}}
        extras: dict[str, dict[str, Any]] = {}
        seen: set[str] = set()
        for name, slots, where, more in entries:
            if name in seen:
                raise doc.error(where, f"a second skin named {name!r}")
            seen.add(name)
            tables[name] = self._skin(name, slots, where)
            if more:
                extras[name] = more
                doc.warn(where, f"skin {name!r} has its own bones or constraints; bones keeps "
                         "them as data (extras) and shows every bone in every skin")
        for skin, slot, key, att, at in self.linked:
            tables[skin][(slot, key)] = self._built(self._linked, tables, skin, slot, key,
                                                    att, at)
        try:
            layer = SlotLayer(self.slots, tables)
        except ValueError as e:
            raise doc.error("slots", str(e)) from None
        return SlotsAndSkins(layer, self.meshes, self.bindings, extras)

    def _skin(self, skin: str, slots: dict[str, Any], where: str
              ) -> dict[tuple[int, str], Any]:
        doc = self.doc
        table: dict[tuple[int, str], Any] = {}
        for slot_name, atts in slots.items():
            at = f"{where}.{slot_name}"
            if slot_name not in self.slot_index:
                raise doc.error(at, f"slot {slot_name!r} is not a slot of the skeleton")
            slot = self.slot_index[slot_name]
            for key, raw in doc.obj(atts, at).items():
                att_where = f"{at}.{key}"
                att = doc.obj(raw, att_where)
                kind = doc.choice(att, "type", "region", ATTACHMENT_TYPES, att_where)
                if kind == "linkedmesh":
                    self.linked.append((skin, slot, key, att, att_where))
                    continue
                table[(slot, key)] = self._built(self._attachment, kind, skin, slot, key,
                                                 att, att_where)
        return table

    # ----------------------------------------------------------------- one attachment
    def _built(self, make: Any, *args: Any) -> Any:
        """`make(*args)` (the last argument the JSON path), a value bones' classes refuse
        (a negative size, a non-finite position) a FormatError naming that path."""
        try:
            return make(*args)
        except FormatError:
            raise
        except ValueError as e:
            raise self.doc.error(args[-1], str(e)) from None

    def _path(self, key: str, att: dict[str, Any], where: str) -> str:
        """The atlas region an attachment shows (``path``, else ``name``, else its key),
        checked against the atlas."""
        doc = self.doc
        path = doc.text(att, "path", None, where) or doc.text(att, "name", None, where) or key
        if "sequence" in att:
            doc.warn(f"{where}.sequence", "image sequences are not read; the attachment shows "
                     f"region {path!r}")
        if self.regions is not None and path not in self.regions:
            raise doc.error(where, f"the atlas has no region {path!r}")
        return path

    def _attachment(self, kind: str, skin: str, slot: int, key: str, att: dict[str, Any],
                    where: str) -> Any:
        doc = self.doc
        color = tuple(doc.color(att, "color", _WHITE, where))
        if kind == "region":
            path = self._path(key, att, where)
            width, height = self.sizes.get(path, (0.0, 0.0))
            return RegionAttachment(key, path,
                                    doc.num(att, "x", 0.0, where), doc.num(att, "y", 0.0, where),
                                    np.radians(doc.num(att, "rotation", 0.0, where)),
                                    doc.num(att, "scaleX", 1.0, where),
                                    doc.num(att, "scaleY", 1.0, where),
                                    doc.num(att, "width", width, where),
                                    doc.num(att, "height", height, where), color)
        if kind == "point":
            return PointAttachment(key, doc.num(att, "x", 0.0, where),
                                   doc.num(att, "y", 0.0, where),
                                   np.radians(doc.num(att, "rotation", 0.0, where)))
        if kind == "mesh":
            return self._mesh(skin, slot, key, att, where, color)
        count = doc.int_(att, "vertexCount", 0, where)
        if count < 0:
            raise doc.error(f"{where}.vertexCount", "must be >= 0")
        points, weighted = self._shape(skin, slot, key, att, count, where)
        shape = {"vertices": None, "skin": weighted} if weighted is not None else \
            {"vertices": points, "skin": None}
        if kind == "boundingbox":
            return BoundingBoxAttachment(key, color=color, **shape)
        if kind == "clipping":
            end = doc.text(att, "end", None, where)
            if end is not None and end not in self.slot_index:
                raise doc.error(f"{where}.end", f"slot {end!r} is not a slot of the skeleton")
            return ClippingAttachment(key, None if end is None else self.slot_index[end],
                                      color=color, **shape)
        lengths = doc.numbers(att.get("lengths", []), f"{where}.lengths")
        return PathAttachment(key, lengths=tuple(lengths.tolist()),
                              closed=doc.flag(att, "closed", False, where),
                              constant_speed=doc.flag(att, "constantSpeed", True, where),
                              color=color, **shape)

    def _shape(self, skin: str, slot: int, key: str, att: dict[str, Any], count: int,
               where: str) -> tuple[NDArray[np.float64] | None, int | None]:
        """A shape's points (V, 2) in the slot bone's frame, or the index of its weighted
        Skin."""
        values = self.doc.numbers(att.get("vertices", []), f"{where}.vertices")
        if not vx.is_weighted(values, count):
            return values.reshape(count, 2), None
        return None, self._bind(skin, slot, key, values, count, f"{where}.vertices", {})

    def _mesh(self, skin: str, slot: int, key: str, att: dict[str, Any], where: str,
              color: tuple[float, ...]) -> MeshAttachment:
        doc = self.doc
        uvs = doc.numbers(att.get("uvs"), f"{where}.uvs")
        if len(uvs) % 2:
            raise doc.error(f"{where}.uvs", f"an odd count of numbers ({len(uvs)})")
        count = len(uvs) // 2
        values = doc.numbers(att.get("vertices"), f"{where}.vertices")
        triangles = doc.numbers(att.get("triangles", []), f"{where}.triangles")
        if len(triangles) % 3 or ((triangles != np.floor(triangles)) | (triangles < 0)
                                  | (triangles >= count)).any():
            raise doc.error(f"{where}.triangles", f"expected triples of vertex indices "
                            f"0..{count - 1}")
        edges = doc.numbers(att.get("edges", []), f"{where}.edges")
        if len(edges) % 2 or (edges != np.floor(edges)).any() or (edges < 0).any() \
                or (edges >= 2 * count).any():
            raise doc.error(f"{where}.edges", "expected pairs of vertex indices times 2 "
                            f"(0..{2 * count - 2})")
        hull = doc.int_(att, "hull", 0, where)
        if not 0 <= hull <= count:
            raise doc.error(f"{where}.hull", f"expected 0..{count} hull vertices, got {hull}")
        extra = {"triangles": triangles.astype(np.int64).reshape(-1, 3),
                 "uv": uvs.reshape(count, 2)}
        path = self._path(key, att, where)
        index = self._bind(skin, slot, key, values, count, f"{where}.vertices", extra)
        # Spine writes edges as doubled vertex indices (an index into the vertex list).
        return MeshAttachment(key, path, index, hull, (edges.astype(np.int64) // 2
                                                       ).reshape(-1, 2), color)

    def _bind(self, skin: str, slot: int, key: str, values: NDArray[np.float64], count: int,
              where: str, extra: dict[str, Any]) -> int:
        """Append the Skin of `count` vertices `values` (plain or weighted) and return its
        index; the binding is kept for deform keys."""
        doc = self.doc
        world = self.world
        bone_count = len(self.bones.names)
        if vx.is_weighted(values, count):
            inf = vx.influences(doc, values, count, bone_count, where)
            bind, _ = vx.bind_points(doc, inf, world, count, where)
            ids, weights = vx.padded(inf, count)
            used = np.unique(inf.bone)
            linear = world[inf.bone, :2, :2]
        else:
            inf = None
            bone = self.slots[slot].bone
            w = world[bone]
            bind = values.reshape(count, 2) @ w[:2, :2].T + w[:2, 2]
            ids = np.full((count, 1), bone, dtype=np.int64)
            weights = np.ones((count, 1))
            used = np.array([bone])
            linear = w[:2, :2]
        inverse = np.tile(np.eye(3), (bone_count, 1, 1))
        det = np.linalg.det(world[used, :2, :2])
        if (np.abs(det) < 1e-12).any():
            b = self.bones.names[int(used[np.argmax(np.abs(det) < 1e-12)])]
            raise doc.error(where, f"bone {b!r} has no area in the setup pose (a scale of 0), "
                            "so a mesh cannot be bound to it")
        inverse[used] = np.linalg.inv(world[used])
        self.meshes.append(Skin(bind, ids, weights, inverse, name=f"{skin}/"
                                f"{self.slots[slot].name}/{key}", **extra))
        self.bindings[(skin, slot, key)] = MeshBinding(count, inf, linear)
        return len(self.meshes) - 1

    def _linked(self, tables: dict[str, dict[tuple[int, str], Any]], skin: str, slot: int,
                key: str, att: dict[str, Any], where: str) -> MeshAttachment:
        doc = self.doc
        parent = doc.text(att, "parent", None, where)
        source = doc.text(att, "skin", DEFAULT_SKIN, where)
        found = tables.get(source, {}).get((slot, parent))
        if not isinstance(found, MeshAttachment) or found.parent is not None:
            raise doc.error(f"{where}.parent", f"linked mesh: skin {source!r} has no mesh "
                            f"{parent!r} in slot {self.slots[slot].name!r} (a linked mesh's "
                            "parent is a mesh, not another linked mesh)")
        timelines = doc.flag(att, "timelines" if "timelines" in att else "deform", True, where)
        binding = self.bindings[(source, slot, parent)]
        self.bindings[(skin, slot, key)] = binding
        return MeshAttachment(key, self._path(key, att, where), found.skin, found.hull,
                              found.edges, tuple(doc.color(att, "color", _WHITE, where)),
                              parent, timelines)
