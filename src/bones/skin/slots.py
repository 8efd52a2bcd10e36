"""Slots and attachments: what a 2D character draws on its bones, and in which order.

A slot hangs on one bone and shows at most one attachment at a time, tinted by its colour
(RGBA 0..1, and a dark colour for two-colour tint) and drawn with its blend mode; the slots'
order in :attr:`SlotLayer.slots` is the setup draw order (first drawn first, so last on
top). Attachments live in skins: ``skins[name][(slot, attachment_name)]``; the ``default``
skin holds what every skin shares, and :meth:`SlotLayer.attachment` falls back to it.

Angles are radians, positions in the skeleton's units with +y up, in the frame of the slot's
bone (its world matrix from :func:`bones.fk` places them). Mesh attachments are
:class:`bones.Skin` objects (indices into ``asset.skins``): their bind positions, bone ids
and weights (a rigid mesh: weight 1 to the slot's bone), triangles and uv (0..1 over the
attachment's unstripped image, u right, v down) deform through the skin like any mesh.

Everything here is frozen data; bad input raises ValueError naming the slot and the
attachment.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Blend modes of a slot.
BLEND_MODES = ("normal", "additive", "multiply", "screen")
#: The skin every other skin falls back to.
DEFAULT_SKIN = "default"


def color_tuple(value: Any, n: int, where: str) -> tuple[float, ...]:
    """`value` as n floats in 0..1; ValueError naming `where` otherwise."""
    try:
        items = tuple(float(x) for x in np.asarray(value, dtype=np.float64).reshape(-1))
    except (TypeError, ValueError):
        items = ()
    if len(items) != n or np.ndim(value) != 1:
        raise ValueError(f"{where}: a colour is {n} numbers in 0..1, got {value!r}")
    if not all(math.isfinite(x) and 0.0 <= x <= 1.0 for x in items):
        raise ValueError(f"{where}: colour {list(items)} must lie in 0..1")
    return items


def _number(obj: Any, attr: str, where: str) -> None:
    value = getattr(obj, attr)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {attr} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{where}: {attr} must be finite, got {value!r}")
    object.__setattr__(obj, attr, x)


def _points(value: ArrayLike | None, where: str, what: str = "vertices"
            ) -> NDArray[np.float64] | None:
    if value is None:
        return None
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {what} must be numbers (V, 2)") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{where}: {what} must have shape (V, 2), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{where}: {what} {int(np.argwhere(~np.isfinite(arr))[0, 0])} is "
                         "not finite")
    arr.setflags(write=False)
    return arr


def _skin_index(obj: Any, where: str, required: bool) -> None:
    value = obj.skin
    if value is None and not required:
        return
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
        raise ValueError(f"{where}: skin must be an index into the asset's skins (int >= 0), "
                         f"got {value!r}")
    object.__setattr__(obj, "skin", int(value))


def _shape_source(obj: Any, where: str) -> None:
    """A shape attachment's vertices (V, 2) in its bone's frame, or a weighted skin."""
    object.__setattr__(obj, "vertices", _points(obj.vertices, where))
    _skin_index(obj, where, required=False)
    if (obj.vertices is None) == (obj.skin is None):
        raise ValueError(f"{where}: give vertices (in the slot bone's frame) or a skin "
                         "(weighted), exactly one")


# ------------------------------------------------------------------------- attachments
@dataclass(frozen=True, eq=False)
class RegionAttachment:
    """A textured rectangle: the atlas region (or image) `path` (the name where empty),
    centred at (x, y) in the slot bone's frame, turned by `rotation` radians, scaled by
    (scale_x, scale_y), `width` x `height` units (the unstripped image's size), tinted by
    `color` RGBA 0..1."""

    name: str
    path: str = ""
    x: float = 0.0
    y: float = 0.0
    rotation: float = 0.0
    scale_x: float = 1.0
    scale_y: float = 1.0
    width: float = 0.0
    height: float = 0.0
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        where = f"region attachment {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "path", str(self.path))
        for attr in ("x", "y", "rotation", "scale_x", "scale_y", "width", "height"):
            _number(self, attr, where)
        if self.width < 0 or self.height < 0:
            raise ValueError(f"{where}: width and height must be >= 0, got {self.width} x "
                             f"{self.height}")
        object.__setattr__(self, "color", color_tuple(self.color, 4, where))

    @property
    def image(self) -> str:
        """The atlas region the attachment shows: its path, or its name."""
        return self.path or self.name


@dataclass(frozen=True, eq=False)
class MeshAttachment:
    """Textured triangles: the :class:`bones.Skin` at index `skin` of the asset's skins
    (bind positions, bone ids and weights, triangles, uv over the unstripped image `path`).
    hull: the number of hull vertices (the first ones); edges (E, 2) vertex pairs (editor
    data); color RGBA 0..1; parent: the name of the mesh this linked mesh shares vertices
    with (None: not linked); deform_from_parent: a linked mesh takes its parent's deform
    keys."""

    name: str
    path: str = ""
    skin: int = 0
    hull: int = 0
    edges: NDArray[np.int64] | None = None
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    parent: str | None = None
    deform_from_parent: bool = True

    def __post_init__(self) -> None:
        where = f"mesh attachment {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "path", str(self.path))
        _skin_index(self, where, required=True)
        if not isinstance(self.hull, (int, np.integer)) or self.hull < 0:
            raise ValueError(f"{where}: hull must be a vertex count >= 0, got {self.hull!r}")
        object.__setattr__(self, "hull", int(self.hull))
        if self.edges is not None:
            e = np.array(self.edges, dtype=np.int64)
            if e.ndim != 2 or e.shape[1] != 2 or (e < 0).any():
                raise ValueError(f"{where}: edges must be (E, 2) vertex ids >= 0, got shape "
                                 f"{e.shape}")
            e.setflags(write=False)
            object.__setattr__(self, "edges", e)
        object.__setattr__(self, "color", color_tuple(self.color, 4, where))
        if self.parent is not None:
            object.__setattr__(self, "parent", str(self.parent))
        object.__setattr__(self, "deform_from_parent", bool(self.deform_from_parent))

    @property
    def image(self) -> str:
        """The atlas region the mesh samples: its path, or its name."""
        return self.path or self.name


@dataclass(frozen=True, eq=False)
class BoundingBoxAttachment:
    """A polygon for hit tests, not drawn: vertices (V, 2) in the slot bone's frame, or a
    weighted one given as `skin` (an index into the asset's skins, whose bind positions
    deform with the bones)."""

    name: str
    vertices: NDArray[np.float64] | None = None
    skin: int | None = None
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        where = f"bounding box attachment {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        _shape_source(self, where)
        object.__setattr__(self, "color", color_tuple(self.color, 4, where))


@dataclass(frozen=True, eq=False)
class PointAttachment:
    """A point and a direction on the slot's bone (x, y in its frame, rotation radians):
    where a game spawns bullets or particles. Not drawn."""

    name: str
    x: float = 0.0
    y: float = 0.0
    rotation: float = 0.0

    def __post_init__(self) -> None:
        where = f"point attachment {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        for attr in ("x", "y", "rotation"):
            _number(self, attr, where)


@dataclass(frozen=True, eq=False)
class ClippingAttachment:
    """A clipping polygon: slots from this one up to `end_slot` (an index, or None for the
    last slot) are drawn clipped by it. vertices (V, 2) in the bone's frame, or `skin` when
    weighted. Kept as data: :func:`bones.skin.slot_geometry.draw_list` does not clip."""

    name: str
    end_slot: int | None = None
    vertices: NDArray[np.float64] | None = None
    skin: int | None = None
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        where = f"clipping attachment {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        if self.end_slot is not None:
            if not isinstance(self.end_slot, (int, np.integer)) or self.end_slot < 0:
                raise ValueError(f"{where}: end_slot must be a slot index >= 0, got "
                                 f"{self.end_slot!r}")
            object.__setattr__(self, "end_slot", int(self.end_slot))
        _shape_source(self, where)
        object.__setattr__(self, "color", color_tuple(self.color, 4, where))


@dataclass(frozen=True, eq=False)
class PathAttachment:
    """A curve of cubic Bézier segments for path constraints, kept as data: vertices
    (V, 2) (or a weighted `skin`), lengths (C,) of its curves, closed, constant_speed."""

    name: str
    vertices: NDArray[np.float64] | None = None
    skin: int | None = None
    lengths: tuple[float, ...] = ()
    closed: bool = False
    constant_speed: bool = True
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        where = f"path attachment {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        _shape_source(self, where)
        try:
            lengths = tuple(float(x) for x in self.lengths)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: lengths must be numbers") from None
        if not all(math.isfinite(x) and x >= 0 for x in lengths):
            raise ValueError(f"{where}: lengths must be finite and >= 0")
        object.__setattr__(self, "lengths", lengths)
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "constant_speed", bool(self.constant_speed))
        object.__setattr__(self, "color", color_tuple(self.color, 4, where))


Attachment = (RegionAttachment | MeshAttachment | BoundingBoxAttachment | PointAttachment
              | ClippingAttachment | PathAttachment)
ATTACHMENT_TYPES = (RegionAttachment, MeshAttachment, BoundingBoxAttachment, PointAttachment,
                    ClippingAttachment, PathAttachment)


# ------------------------------------------------------------------------- slots
@dataclass(frozen=True, eq=False)
class Slot:
    """A place in the draw order on bone `bone` (its id): colour RGBA 0..1, dark (RGB 0..1,
    the two-colour tint's dark colour) or None, blend one of :data:`BLEND_MODES`, and the
    attachment shown in the setup pose (its name, or None for nothing)."""

    name: str
    bone: int
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    dark: tuple[float, float, float] | None = None
    blend: str = "normal"
    attachment: str | None = None

    def __post_init__(self) -> None:
        where = f"slot {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        if not isinstance(self.bone, (int, np.integer)) or isinstance(self.bone, bool) \
                or self.bone < 0:
            raise ValueError(f"{where}: bone must be a bone id >= 0, got {self.bone!r}")
        object.__setattr__(self, "bone", int(self.bone))
        object.__setattr__(self, "color", color_tuple(self.color, 4, where))
        if self.dark is not None:
            object.__setattr__(self, "dark", color_tuple(self.dark, 3, f"{where} dark"))
        if self.blend not in BLEND_MODES:
            raise ValueError(f"{where}: unknown blend mode {self.blend!r}; known: "
                             + ", ".join(BLEND_MODES))
        if self.attachment is not None:
            object.__setattr__(self, "attachment", str(self.attachment))


SkinTable = dict[tuple[int, str], Attachment]


@dataclass(frozen=True, eq=False)
class SlotLayer:
    """The slots of a skeleton (in setup draw order) and the skins of their attachments.

    skins: {skin name: {(slot index, attachment name): attachment}}, the ``default`` skin
    first (made empty when not given). Slot names are unique; every key's slot is in range
    and each attachment's key name is its own name; each slot's setup attachment is in some
    skin. :meth:`check` further checks bones and mesh skins against an asset.
    """

    slots: tuple[Slot, ...]
    skins: dict[str, SkinTable] = field(default_factory=dict)

    def __init__(self, slots: Iterable[Slot], skins: Mapping[str, Mapping[tuple[int, str],
                                                                          Attachment]]
                 | None = None) -> None:
        object.__setattr__(self, "slots", tuple(slots))
        given = dict(skins or {})
        ordered: dict[str, SkinTable] = {DEFAULT_SKIN: dict(given.pop(DEFAULT_SKIN, {}))}
        ordered.update({str(k): dict(v) for k, v in given.items()})
        object.__setattr__(self, "skins", ordered)
        self._validate()

    def _validate(self) -> None:
        names: dict[str, int] = {}
        for i, s in enumerate(self.slots):
            if not isinstance(s, Slot):
                raise ValueError(f"slot {i} is a {type(s).__name__}, not a Slot")
            if s.name in names:
                raise ValueError(f"slot {i}: a second slot named {s.name!r}")
            names[s.name] = i
        object.__setattr__(self, "_index", names)
        n = len(self.slots)
        known: set[tuple[int, str]] = set()
        for skin, table in self.skins.items():
            for key, att in table.items():
                if (not isinstance(key, tuple) or len(key) != 2
                        or not isinstance(key[0], (int, np.integer)) or isinstance(key[0], bool)
                        or not isinstance(key[1], str)):
                    raise ValueError(f"skin {skin!r}: key {key!r} must be (slot index, "
                                     "attachment name)")
                slot, name = key
                if not 0 <= slot < n:
                    raise ValueError(f"skin {skin!r} attachment {name!r}: slot {slot} out of "
                                     f"range ({n} slots)")
                if not isinstance(att, ATTACHMENT_TYPES):
                    raise ValueError(f"skin {skin!r} slot {self.slots[slot].name!r} "
                                     f"attachment {name!r}: a {type(att).__name__} is not an "
                                     "attachment")
                if att.name != name:
                    raise ValueError(f"skin {skin!r} slot {self.slots[slot].name!r}: key "
                                     f"{name!r} holds attachment {att.name!r}")
                known.add((int(slot), name))
        for i, s in enumerate(self.slots):
            if s.attachment is not None and (i, s.attachment) not in known:
                raise ValueError(f"slot {s.name!r}: setup attachment {s.attachment!r} is in "
                                 "no skin")
        object.__setattr__(self, "_known", known)

    # ----------------------------------------------------------------- look-up
    @property
    def n_slots(self) -> int:
        """S, the number of slots."""
        return len(self.slots)

    def slot_index(self, slot: str | int) -> int:
        """The index of a slot given by name or index; ValueError if there is none."""
        if isinstance(slot, (int, np.integer)) and not isinstance(slot, bool):
            if 0 <= slot < len(self.slots):
                return int(slot)
            raise ValueError(f"slot {slot} out of range ({len(self.slots)} slots)")
        try:
            return self._index[slot]  # type: ignore[attr-defined]
        except (KeyError, TypeError):
            raise ValueError(f"no slot named {slot!r}") from None

    def has_attachment(self, slot: int, name: str) -> bool:
        """Whether some skin has an attachment `name` for slot index `slot`."""
        return (slot, name) in self._known  # type: ignore[attr-defined]

    def attachment(self, slot: str | int, name: str | None, skin: str | None = None
                   ) -> Attachment | None:
        """The attachment called `name` of a slot in skin `skin` (None: the default skin),
        falling back to the default skin; None where neither has it (or name is None)."""
        if name is None:
            return None
        key = (self.slot_index(slot), name)
        if skin is not None and skin != DEFAULT_SKIN:
            table = self.skins.get(skin)
            if table is None:
                raise ValueError(f"no skin named {skin!r}; skins: {', '.join(self.skins)}")
            found = table.get(key)
            if found is not None:
                return found
        return self.skins[DEFAULT_SKIN].get(key)

    def skin_of(self, slot: int, name: str, skin: str | None) -> str:
        """The skin the attachment `name` of slot index `slot` resolves to under `skin`:
        that skin where it has the attachment, else the default skin."""
        if skin is not None and (slot, name) in self.skins.get(skin, {}):
            return skin
        return DEFAULT_SKIN

    def check(self, n_bones: int, skins: Sequence[Any] = (), clips: Iterable[Any] = ()
              ) -> None:
        """Check the layer against an asset: every slot's bone below `n_bones`, every mesh
        (and weighted shape) attachment's skin index within `skins` (a list of
        :class:`bones.Skin`), 2D, with uv and triangles for meshes; and each of `clips`'
        slot tracks against the layer (slots, attachment names, draw order width, deform
        tracks' meshes and vertex counts). ValueError naming the slot, the attachment and
        the key."""
        for s in self.slots:
            if s.bone >= n_bones:
                raise ValueError(f"slot {s.name!r}: bone {s.bone} out of range ({n_bones} "
                                 "bones)")
        for skin, table in self.skins.items():
            for (slot, name), att in table.items():
                index = getattr(att, "skin", None)
                if index is None:
                    continue
                where = f"skin {skin!r} slot {self.slots[slot].name!r} attachment {name!r}"
                if index >= len(skins):
                    raise ValueError(f"{where}: mesh skin {index} out of range "
                                     f"({len(skins)} skins)")
                mesh = skins[index]
                if mesh.dim != 2:
                    raise ValueError(f"{where}: its mesh skin is {mesh.dim}D, not 2D")
                if isinstance(att, MeshAttachment) and (mesh.triangles is None
                                                        or mesh.uv is None):
                    raise ValueError(f"{where}: its mesh skin needs triangles and uv")
        for clip in clips:
            plan = clip.slot_timelines.plan(self)
            for (slot, name), tracks in plan.deform_tracks.items():
                for skin, track in tracks.items():
                    mesh = skins[self.skins[skin][(slot, name)].skin]
                    if track.n_vertices != mesh.n_vertices:
                        raise ValueError(
                            f"clip {clip.name!r} deform of slot {self.slots[slot].name!r} "
                            f"attachment {name!r} skin {skin!r}: offsets of "
                            f"{track.n_vertices} vertices for a mesh of {mesh.n_vertices}")

    def __repr__(self) -> str:
        count = sum(len(t) for t in self.skins.values())
        return (f"SlotLayer({len(self.slots)} slots, {len(self.skins)} skins, {count} "
                "attachments)")
