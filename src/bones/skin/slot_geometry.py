"""The geometry of a 2D character's slots at one pose: what a renderer draws, in order.

:func:`draw_list` turns a :class:`bones.skin.SlotLayer`, the asset's skins, the bones' world
matrices and a sampled :class:`bones.anim.SlotState` into one :class:`DrawList`: every
visible slot's attachment as vertices (region attachments as textured quads, meshes as
their skinned triangles), texture coordinates on the atlas pages, per-vertex colours, and
batches where the page or blend mode changes.

Placement: a region attachment's quad covers its `width` x `height` (the unstripped
image) centred at its (x, y), turned by its rotation and scaled, in its slot bone's frame;
a packed region whose whitespace was stripped covers only its part of that rectangle (its
offsets scaled by width / original_width). The bone's world matrix then places it. Mesh
attachments deform through their :class:`bones.Skin` (linear blend skinning by the world
matrices), their deform offsets added to the bind positions first; their uv (0..1 over
the unstripped image) are mapped into the region's place on its page.

Colours: slot colour (as sampled) x attachment colour, straight (not premultiplied) RGBA;
dark: the slot's sampled dark colour (0 where a slot has none: plain tinting), for the
two-colour tint rule ``rgb = (1 - tex.rgb) * dark + tex.rgb * light.rgb`` (alpha from
``tex.a * light.a``) that Spine documents.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from bones.skin import reference
from bones.skin.dualquat import embed_2d
from bones.skin.skin import kernel_inputs
from bones.skin.slots import DEFAULT_SKIN, MeshAttachment, RegionAttachment

if TYPE_CHECKING:
    from collections.abc import Sequence

    from bones.anim.slot_tracks import SlotState
    from bones.skin.atlas import Atlas, AtlasRegion
    from bones.skin.skin import Skin
    from bones.skin.slots import SlotLayer

#: Texture coordinates of an untextured quad's corners (bottom-left, bottom-right,
#: top-right, top-left; v down).
_UNIT_UV = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
#: The two triangles of a quad, counter-clockwise.
_QUAD = np.array([0, 1, 2, 2, 3, 0], dtype=np.int64)
#: Layouts (the visible attachments in order) kept per table, most recent last.
_LAYOUTS_KEPT = 16


@dataclass(frozen=True)
class Batch:
    """A run of the draw list's indices drawn with one texture and blend mode: indices
    ``first_index : first_index + count``; page: the index into ``atlas.pages`` (-1: no
    texture); blend: one of :data:`bones.skin.BLEND_MODES`."""

    first_index: int
    count: int
    page: int
    blend: str


@dataclass(frozen=True)
class DrawList:
    """What to draw for one pose of a character's slots.

    positions (N, 2) float32 world coordinates; uv (N, 2) float32 page texture
    coordinates (u right, v down); colors (N, 4) float32 RGBA 0..1, straight; dark (N, 3)
    float32 the two-colour tint's dark RGB; indices (M,) uint32, three per triangle, in
    draw order (first drawn first); batches: :class:`Batch` runs covering the indices in
    order.
    """

    positions: NDArray[np.float32]
    uv: NDArray[np.float32]
    colors: NDArray[np.float32]
    dark: NDArray[np.float32]
    indices: NDArray[np.uint32]
    batches: tuple[Batch, ...]

    @property
    def vertex_count(self) -> int:
        """N."""
        return len(self.positions)


class _Region:
    """A region attachment ready to place: quad corners (4, 2) in the bone's frame."""

    __slots__ = ("color", "corners", "page", "uv")
    kind = "region"
    nv = 4
    triangles = _QUAD

    def __init__(self, att: RegionAttachment, region: AtlasRegion | None, page: int) -> None:
        if region is None:
            left, bottom = -0.5 * att.width, -0.5 * att.height
            right, top = -left, -bottom
            self.uv = _UNIT_UV
        else:
            sx = att.width / region.original_width if region.original_width else 0.0
            sy = att.height / region.original_height if region.original_height else 0.0
            packed_w, packed_h = region.packed_size
            left = -0.5 * att.width + region.offset_x * sx
            bottom = -0.5 * att.height + region.offset_y * sy
            right, top = left + packed_w * sx, bottom + packed_h * sy
            self.uv = region.uv
        quad = np.array([[left, bottom], [right, bottom], [right, top], [left, top]])
        quad *= (att.scale_x, att.scale_y)
        c, s = np.cos(att.rotation), np.sin(att.rotation)
        self.corners = quad @ np.array([[c, s], [-s, c]]) + (att.x, att.y)
        self.color = np.array(att.color)
        self.page = page


class _Mesh:
    """A mesh attachment ready to skin: its skin, the kernels' influences and uv."""

    __slots__ = ("color", "deform_keys", "inputs", "nv", "page", "skin", "triangles", "uv")
    kind = "mesh"

    def __init__(self, att: MeshAttachment, skin: Skin, region: AtlasRegion | None,
                 page: int, slot: int) -> None:
        self.skin = skin
        self.inputs = kernel_inputs(skin, np.dtype(np.float64), False)
        self.nv = skin.n_vertices
        self.triangles = skin.triangles.reshape(-1)
        self.uv = skin.uv if region is None else region.image_uv(skin.uv)
        self.color = np.array(att.color)
        self.page = page
        keys = [(slot, att.name)]
        if att.parent is not None and att.deform_from_parent:
            keys.append((slot, att.parent))
        self.deform_keys = tuple(keys)

    def points(self, world: NDArray[np.float64], deform: dict[tuple[int, str], NDArray],
               where: str) -> NDArray[np.float64]:
        """Skinned positions (V, 2) by world matrices (J, 3, 3), deform offsets first."""
        points = self.inputs.points
        offsets = next((deform[k] for k in self.deform_keys if k in deform), None)
        if offsets is not None:
            if np.shape(offsets) != (self.nv, 2):
                raise ValueError(f"{where}: deform offsets of shape {np.shape(offsets)} for a "
                                 f"mesh of {self.nv} vertices (want ({self.nv}, 2))")
            points = points.copy()
            points[:, :2] += offsets
        mats = embed_2d(self.skin.skinning_matrices(world))[None, :, :3, :]
        return reference.lbs(mats, self.inputs.ids, self.inputs.weights, points)[0, :, :2]


class _Layout:
    """The visible attachments of one frame in draw order, and everything about them that
    does not move: rows of each item's vertices, uv, indices, batches."""

    def __init__(self, items: list[Any], slots: list[int], blends: list[str]) -> None:
        self.items = items
        self.slots = np.array(slots, dtype=np.int64)
        nv = np.array([e.nv for e in items], dtype=np.int64)
        self.nv = nv
        start = np.cumsum(nv) - nv
        self.start = start
        self.count = int(nv.sum())
        self.regions = [i for i, e in enumerate(items) if e.kind == "region"]
        self.meshes = [i for i, e in enumerate(items) if e.kind == "mesh"]
        self.region_rows = (start[self.regions][:, None] + np.arange(4)).reshape(-1)
        self.corners = (np.array([items[i].corners for i in self.regions]).reshape(-1, 4, 2)
                        if self.regions else np.zeros((0, 4, 2)))
        self.uv = (np.concatenate([e.uv for e in items]).astype(np.float32) if items
                   else np.zeros((0, 2), np.float32))
        tri = [e.triangles for e in items]
        ni = np.array([len(t) for t in tri], dtype=np.int64)
        self.indices = ((np.concatenate(tri) + np.repeat(start, ni)).astype(np.uint32)
                        if items else np.zeros(0, np.uint32))
        self.att_colors = np.array([e.color for e in items]).reshape(-1, 4)
        self.batches = _batches(ni, [e.page for e in items], blends)


def _batches(ni: NDArray[np.int64], pages: list[int], blends: list[str]) -> tuple[Batch, ...]:
    """Runs of equal (page, blend) over items with ni indices each."""
    out: list[Batch] = []
    first = 0
    for n, page, blend in zip(ni.tolist(), pages, blends, strict=True):
        if out and out[-1].page == page and out[-1].blend == blend:
            last = out[-1]
            out[-1] = Batch(last.first_index, last.count + n, page, blend)
        elif n:
            out.append(Batch(first, n, page, blend))
        first += n
    return tuple(out)


class _Table:
    """A layer's drawable attachments under one active skin and atlas, ready to place."""

    def __init__(self, layer: SlotLayer, skins: Sequence[Skin], atlas: Atlas | None,
                 skin: str | None) -> None:
        self.atlas = atlas
        self.skins = skins
        self.entries: dict[tuple[int, str], Any] = {}
        names = {key for table in (layer.skins[DEFAULT_SKIN], layer.skins.get(skin or "", {}))
                 for key in table}
        for slot, name in sorted(names):
            att = layer.attachment(slot, name, skin)
            where = f"slot {layer.slots[slot].name!r} attachment {name!r}"
            if isinstance(att, RegionAttachment):
                region, page = self._region(att.image)
                self.entries[(slot, name)] = _Region(att, region, page)
            elif isinstance(att, MeshAttachment):
                if att.skin >= len(skins):
                    raise ValueError(f"{where}: mesh skin {att.skin} out of range "
                                     f"({len(skins)} skins)")
                mesh = skins[att.skin]
                if mesh.dim != 2 or mesh.triangles is None or mesh.uv is None:
                    raise ValueError(f"{where}: its mesh skin must be 2D with triangles and uv")
                region, page = self._region(att.image)
                self.entries[(slot, name)] = _Mesh(att, mesh, region, page, slot)
        self.blends = [s.blend for s in layer.slots]
        self.bones = np.array([s.bone for s in layer.slots], dtype=np.int64)
        self.names = [s.name for s in layer.slots]
        self.layouts: dict[tuple[Any, ...], _Layout] = {}

    def _region(self, image: str) -> tuple[AtlasRegion | None, int]:
        if self.atlas is None:
            return None, -1
        region = self.atlas.region(image)
        return (None, -1) if region is None else (region, self.atlas.page_index(region))

    def layout(self, state: SlotState) -> _Layout:
        """The layout of the visible attachments of `state` (kept for the next frames)."""
        visible = (state.colors[:, 3] > 0.0).tolist()
        atts = state.attachments
        keys: list[tuple[int, str]] = []
        for slot in state.order.tolist():
            name = atts[slot]
            if name is not None and visible[slot] and (slot, name) in self.entries:
                keys.append((slot, name))
        key = tuple(keys)
        found = self.layouts.pop(key, None)
        if found is None:
            found = _Layout([self.entries[k] for k in keys], [k[0] for k in keys],
                            [self.blends[k[0]] for k in keys])
            if len(self.layouts) >= _LAYOUTS_KEPT:
                self.layouts.pop(next(iter(self.layouts)))
        self.layouts[key] = found
        return found


_TABLES: weakref.WeakKeyDictionary[Any, dict[tuple[Any, ...], _Table]] = \
    weakref.WeakKeyDictionary()


def _table(layer: SlotLayer, skins: Sequence[Skin], atlas: Atlas | None, skin: str | None
           ) -> _Table:
    if skin is not None and skin not in layer.skins:
        raise ValueError(f"no skin named {skin!r}; skins: {', '.join(layer.skins)}")
    tables = _TABLES.setdefault(layer, {})
    key = (skin, id(atlas), id(skins))
    table = tables.get(key)
    if table is None or table.atlas is not atlas or table.skins is not skins:
        table = tables[key] = _Table(layer, skins, atlas, skin)
    return table


def draw_list(layer: SlotLayer, skins: Sequence[Skin], world: NDArray[np.float64],
              state: SlotState, atlas: Atlas | None = None, *, skin: str | None = None
              ) -> DrawList:
    """The draw list of `layer`'s slots in the pose given by world matrices.

    layer: the asset's :class:`bones.skin.SlotLayer`; skins: the asset's skins (mesh
    attachments index them); world: (J, 3, 3) from :func:`bones.fk`; state: the sampled
    slots (:meth:`bones.Clip.sample_slots`, :meth:`bones.anim.Mixer.slots`, or
    ``SlotState.setup(layer)``); atlas: where region and mesh images are found by name
    (None, or an image it does not hold: untextured, page -1, uv over the unit square or
    the mesh's own); skin: the active skin (default: ``state.skin``; attachments it lacks
    come from the default skin).

    Slots are drawn in ``state.order``; a slot is left out when it shows no attachment,
    its sampled alpha is 0, or its attachment is not drawn (bounding boxes, points,
    clipping and path attachments). The layer's tables (attachments placed in their bones'
    frames, uv on the pages) are made on the first call and kept; so is the layout of each
    set of visible attachments, so a frame costs the matrix products, the meshes'
    skinning and the colours.
    """
    w = np.asarray(world, dtype=np.float64)
    table = _table(layer, skins, atlas, state.skin if skin is None else skin)
    if w.ndim != 3 or w.shape[1:] != (3, 3) or (len(table.bones)
                                                and len(w) <= table.bones.max()):
        raise ValueError(f"world must have shape (J, 3, 3) with J above every slot's bone "
                         f"({int(table.bones.max(initial=-1)) + 1}), got {w.shape}")
    if state.colors.shape != (len(table.bones), 4) or len(state.attachments) != len(table.bones):
        raise ValueError(f"state is of {len(state.attachments)} slots, the layer has "
                         f"{len(table.bones)}")
    lay = table.layout(state)
    positions = np.empty((lay.count, 2), dtype=np.float32)
    if lay.regions:
        m = w[table.bones[lay.slots[lay.regions]]]
        placed = np.einsum("nij,nkj->nki", m[:, :2, :2], lay.corners) + m[:, None, :2, 2]
        positions[lay.region_rows] = placed.reshape(-1, 2)
    for i in lay.meshes:
        item, start = lay.items[i], lay.start[i]
        slot = int(lay.slots[i])
        where = f"slot {table.names[slot]!r} attachment {state.attachments[slot]!r}"
        positions[start: start + item.nv] = item.points(w, state.deform, where)
    colors = np.repeat((state.colors[lay.slots] * lay.att_colors).astype(np.float32),
                       lay.nv, axis=0)
    dark = np.repeat(state.dark[lay.slots].astype(np.float32), lay.nv, axis=0)
    return DrawList(positions, lay.uv, colors, dark, lay.indices, lay.batches)
