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
    """A mesh attachment ready to skin: its skin, its influences (heaviest first, padding
    weighing 0) and its page uv."""

    __slots__ = ("color", "deform_keys", "ids", "nv", "page", "skin", "triangles", "uv",
                 "weights")
    kind = "mesh"

    def __init__(self, att: MeshAttachment, skin: Skin, region: AtlasRegion | None,
                 page: int, slot: int) -> None:
        self.skin = skin
        inputs = kernel_inputs(skin, np.dtype(np.float64), False)
        self.ids, self.weights = inputs.ids.astype(np.int64), inputs.weights
        self.nv = skin.n_vertices
        self.triangles = skin.triangles.reshape(-1)
        self.uv = skin.uv if region is None else region.image_uv(skin.uv)
        self.color = np.array(att.color)
        self.page = page
        keys = [(slot, att.name)]
        if att.parent is not None and att.deform_from_parent:
            keys.append((slot, att.parent))
        self.deform_keys = tuple(keys)


class _Layout:
    """The visible attachments of one frame in draw order, and everything about them that
    does not move, per vertex in draw order: its points (a region's corners in its bone's
    frame, a mesh's bind positions), influences, mesh, item, uv; the indices and batches."""

    def __init__(self, items: list[Any], slots: list[int], blends: list[str],
                 bones: NDArray[np.int64]) -> None:
        self.slots = np.array(slots, dtype=np.int64)
        nv = np.array([e.nv for e in items], dtype=np.int64)
        start = np.cumsum(nv) - nv
        self.count = int(nv.sum())
        meshes = [i for i, e in enumerate(items) if e.kind == "mesh"]
        self.n_bones = {items[i].skin.n_bones for i in meshes}
        j = max(self.n_bones, default=0)
        self.inverse_bind = np.array([items[i].skin.inverse_bind for i in meshes]
                                     ).reshape(len(meshes), j, 3, 3)
        k = max((items[i].ids.shape[1] for i in meshes), default=1)
        points, bone, weight, mesh = [], [], [], []
        for i, e in enumerate(items):
            if e.kind == "mesh":
                pad = ((0, 0), (0, k - e.ids.shape[1]))
                points.append(e.skin.positions)
                bone.append(np.pad(e.ids, pad))
                weight.append(np.pad(e.weights, pad))
                mesh.append(np.full(e.nv, meshes.index(i)))
            else:
                points.append(e.corners)
                bone.append(np.pad(np.full((4, 1), bones[slots[i]]), ((0, 0), (0, k - 1))))
                weight.append(np.pad(np.ones((4, 1)), ((0, 0), (0, k - 1))))
                mesh.append(np.full(4, -1))
        self.points = np.concatenate(points) if items else np.zeros((0, 2))
        #: the points with deform offsets, rewritten each frame that has some
        self.scratch = np.empty_like(self.points)
        self.bone = np.concatenate(bone) if items else np.zeros((0, 1), np.int64)
        self.weight = np.concatenate(weight) if items else np.zeros((0, 1))
        self.mesh = (np.concatenate(mesh) if items else np.zeros(0)).astype(np.int64)
        self.item = np.repeat(np.arange(len(items)), nv)
        #: (item, first vertex, its mesh) of each mesh, for deform offsets
        self.deformable = [(items[i], int(start[i]), slots[i]) for i in meshes]
        self.uv = (np.concatenate([e.uv for e in items]).astype(np.float32) if items
                   else np.zeros((0, 2), np.float32))
        tri = [e.triangles for e in items]
        ni = np.array([len(t) for t in tri], dtype=np.int64)
        self.indices = ((np.concatenate(tri) + np.repeat(start, ni)).astype(np.uint32)
                        if items else np.zeros(0, np.uint32))
        self.item_color = np.array([e.color for e in items]).reshape(-1, 4)
        self.batches = _batches(ni, [e.page for e in items], blends)

    def deformed_points(self, deform: dict[tuple[int, str], NDArray], names: list[str]
                        ) -> NDArray[np.float64]:
        """The points with each mesh's deform offsets added (the points themselves where
        no mesh is deformed)."""
        points = self.points
        for e, first, slot in self.deformable:
            key = e.deform_keys[0] if e.deform_keys[0] in deform else (
                e.deform_keys[-1] if e.deform_keys[-1] in deform else None)
            if key is None:
                continue
            offsets = deform[key]
            if np.shape(offsets) != (e.nv, 2):
                raise ValueError(f"slot {names[slot]!r} attachment {e.deform_keys[0][1]!r}: "
                                 f"deform offsets of shape {np.shape(offsets)} for a mesh of "
                                 f"{e.nv} vertices (want ({e.nv}, 2))")
            if points is self.points:
                points = self.scratch
                np.copyto(points, self.points)
            points[first: first + e.nv] += offsets
        return points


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
        self.min_bones = int(self.bones.max(initial=-1)) + 1
        self.names = [s.name for s in layer.slots]
        self.layouts: dict[tuple[Any, ...], _Layout] = {}

    def _region(self, image: str) -> tuple[AtlasRegion | None, int]:
        if self.atlas is None:
            return None, -1
        region = self.atlas.region(image)
        return (None, -1) if region is None else (region, self.atlas.page_index(region))

    def layout(self, state: SlotState) -> _Layout:
        """The layout of the visible attachments of `state` (kept for the next frames, by
        what decides it: the draw order, the attachments and which slots are visible)."""
        visible = state.colors[:, 3] > 0.0
        key = (state.order.tobytes(), tuple(state.attachments), visible.tobytes())
        found = self.layouts.get(key)
        if found is None:
            atts, shown = state.attachments, visible.tolist()
            keys = [(slot, atts[slot]) for slot in state.order.tolist()
                    if shown[slot] and (slot, atts[slot]) in self.entries]
            found = _Layout([self.entries[k] for k in keys], [k[0] for k in keys],
                            [self.blends[k[0]] for k in keys], self.bones)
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
    if w.ndim != 3 or w.shape[1:] != (3, 3) or len(w) < table.min_bones:
        raise ValueError(f"world must have shape (J, 3, 3) with J above every slot's bone "
                         f"({table.min_bones}), got {w.shape}")
    if state.colors.shape != (len(table.bones), 4) or len(state.attachments) != len(table.bones):
        raise ValueError(f"state is of {len(state.attachments)} slots, the layer has "
                         f"{len(table.bones)}")
    lay = table.layout(state)
    if lay.n_bones and lay.n_bones != {len(w)}:
        raise ValueError(f"world has {len(w)} bones, the mesh skins "
                         f"{', '.join(map(str, sorted(lay.n_bones)))}")
    points = lay.deformed_points(state.deform, table.names) if state.deform else lay.points
    positions = np.empty((lay.count, 2), dtype=np.float32)
    colors = np.empty((lay.count, 4), dtype=np.float32)
    dark = np.empty((lay.count, 3), dtype=np.float32)
    from bones.skin._slot_kernels import place

    place(w, lay.inverse_bind, lay.mesh, lay.bone, lay.weight, points, lay.item, lay.slots,
          lay.item_color, np.ascontiguousarray(state.colors, dtype=np.float64),
          np.ascontiguousarray(state.dark, dtype=np.float64), positions, colors, dark)
    return DrawList(positions, lay.uv, colors, dark, lay.indices, lay.batches)
