"""The slot layer in bones JSON: slots, skins of attachments, the atlas, IK constraints,
and each clip's slot, draw-order and deform tracks.

Written beside the document's other parts (``docs/native-format.md``, "Slots"):

- ``"slots"``: ``{"slots": [slot...], "skins": [{"name", "attachments": [attachment...]}]}``,
  a slot ``{"name", "bone", "color", "dark", "blend", "attachment"}``, an attachment its
  dataclass fields plus ``"type"`` (``region``, ``mesh``, ``boundingbox``, ``point``,
  ``clipping``, ``path``) and ``"slot"`` (the slot index);
- ``"atlas"``: ``{"pages": [...], "regions": [...]}``, a region's ``"page"`` the page index;
- ``"constraints"``: IK constraints, their fields as JSON;
- in a clip object: ``"slot_tracks"``, ``"draw_order"`` and ``"deform_tracks"``.

Numbers are JSON numbers (float64 round trips exactly), arrays the document's array
objects. Reading checks everything and raises FormatError naming the file and the JSON
path; nothing is half-loaded.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bones.anim.deform import DeformTrack
from bones.anim.slot_tracks import DrawOrderTrack, SlotTrack
from bones.errors import FormatError, excerpt
from bones.io.files import resolve_reference
from bones.skin import atlas as atlas_module
from bones.skin import slots as slot_module

if TYPE_CHECKING:
    from bones.anim.clip import Clip
    from bones.ik.constraint import IKConstraint
    from bones.io.asset import Asset

#: Attachment types by their name in the file.
ATTACHMENT_TYPES: dict[str, type] = {
    "region": slot_module.RegionAttachment, "mesh": slot_module.MeshAttachment,
    "boundingbox": slot_module.BoundingBoxAttachment, "point": slot_module.PointAttachment,
    "clipping": slot_module.ClippingAttachment, "path": slot_module.PathAttachment}
_TYPE_NAMES = {cls: name for name, cls in ATTACHMENT_TYPES.items()}
#: JSON kinds of the fields of attachments, slots, pages, regions and constraints:
#: "num" a number, "int" an integer, "str", "bool", "list" a list of numbers, "points"
#: (V, 2) and "array" (any shape) array objects of float64, "edges" an array object of
#: int64, "key" a bone name or id, "any" JSON as it is; a trailing "?" allows null.
_FIELDS: dict[str, dict[str, str]] = {
    "RegionAttachment": {"name": "str", "path": "str", "x": "num", "y": "num",
                                   "rotation": "num", "scale_x": "num", "scale_y": "num",
                                   "width": "num", "height": "num", "color": "list"},
    "MeshAttachment": {"name": "str", "path": "str", "skin": "int", "hull": "int",
                                 "edges": "edges?", "color": "list", "parent": "str?",
                                 "deform_from_parent": "bool"},
    "BoundingBoxAttachment": {"name": "str", "vertices": "points?", "skin": "int?",
                                        "color": "list"},
    "PointAttachment": {"name": "str", "x": "num", "y": "num", "rotation": "num"},
    "ClippingAttachment": {"name": "str", "end_slot": "int?",
                                     "vertices": "points?", "skin": "int?", "color": "list"},
    "PathAttachment": {"name": "str", "vertices": "points?", "skin": "int?",
                                 "lengths": "list", "closed": "bool",
                                 "constant_speed": "bool", "color": "list"},
    "Slot": {"name": "str", "bone": "int", "color": "list", "dark": "list?",
                       "blend": "str", "attachment": "str?"},
    "AtlasPage": {"name": "str", "image_path": "str", "width": "num",
                             "height": "num", "filter": "str", "premultiplied": "bool"},
    "AtlasRegion": {"name": "str", "page": "int", "x": "num", "y": "num",
                               "width": "num", "height": "num", "rotated_degrees": "int",
                               "offset_x": "num", "offset_y": "num",
                               "original_width": "num", "original_height": "num"},
    "IKConstraint": {"root": "key", "tip": "key", "target": "array?", "target_bone": "key?",
                   "method": "str?", "mix": "num", "mix_from": "any", "bend": "num?",
                   "pole": "array?", "pole_bone": "key?", "options": "any", "name": "str"},
}
_PYTHON = {"num": (int, float), "int": int, "str": str, "bool": bool, "list": list,
           "key": (str, int), "any": object}


# ------------------------------------------------------------------------------- write
def _value(value: Any, kind: str) -> Any:
    from bones.io.native.document import encode_array

    if value is None:
        return None
    base = kind.rstrip("?")
    if base in ("points", "array", "edges"):
        return encode_array(np.asarray(value, dtype=np.int64 if base == "edges"
                                       else np.float64))
    if base == "list":
        return np.asarray(value, dtype=np.float64).reshape(-1).tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return list(value)
    return value


def _object(obj: Any, **extra: Any) -> dict[str, Any]:
    out = {f: _value(getattr(obj, f), kind) for f, kind in _FIELDS[type(obj).__name__].items()}
    out.update(extra)
    return out


def _layer_json(layer: slot_module.SlotLayer) -> dict[str, Any]:
    return {"slots": [_object(s) for s in layer.slots],
            "skins": [{"name": name, "attachments": [
                _object(att, type=_TYPE_NAMES[type(att)], slot=slot)
                for (slot, _), att in table.items()]} for name, table in layer.skins.items()]}


def _atlas_json(atlas: atlas_module.Atlas) -> dict[str, Any]:
    return {"pages": [_object(p) for p in atlas.pages],
            "regions": [{**_object(r), "page": atlas.page_index(r)} for r in atlas.regions]}


def _constraint_json(c: IKConstraint, notes: list[str]) -> dict[str, Any] | None:
    out = _object(c)
    out["mix_from"] = None if c.mix_from is None else list(c.mix_from)
    try:
        json.dumps(out, allow_nan=False)
    except (TypeError, ValueError):
        notes.append(f"IK constraint {c.label()!r}: its options cannot be stored as JSON; "
                     "not kept")
        return None
    return out


def _curves(track: Any, out: dict[str, Any]) -> dict[str, Any]:
    from bones.io.native.document import encode_array

    out["interpolation"] = list(track.interpolation)
    if track.bezier is not None:
        out["bezier"] = encode_array(track.bezier)
    return out


def _clip_json(clip: Clip) -> dict[str, Any]:
    from bones.io.native.document import encode_array

    out: dict[str, Any] = {}
    if clip.slot_tracks:
        out["slot_tracks"] = [_curves(t, {
            "slot": t.slot, "channel": t.channel, "times": encode_array(t.times),
            "values": list(t.values) if t.channel == "attachment" else encode_array(t.values)})
            for t in clip.slot_tracks]
    if clip.draw_order is not None:
        out["draw_order"] = {"times": encode_array(clip.draw_order.times),
                             "orders": encode_array(clip.draw_order.orders)}
    if clip.deform_tracks:
        out["deform_tracks"] = [_curves(t, {
            "slot": t.slot, "attachment": t.attachment, "skin": t.skin,
            "times": encode_array(t.times), "offsets": encode_array(t.offsets)})
            for t in clip.deform_tracks]
    return out


def write_into(doc: dict[str, Any], asset: Asset, notes: list[str]) -> None:
    """Add the asset's slot layer, atlas, constraints and its clips' slot tracks to the
    document `doc` (whose ``clips`` list follows ``asset.clips``), notes on what could not
    be kept appended to `notes`."""
    if asset.slots is not None:
        doc["slots"] = _layer_json(asset.slots)
    if asset.atlas is not None:
        doc["atlas"] = _atlas_json(asset.atlas)
    constraints = [_constraint_json(c, notes) for c in asset.constraints]
    if constraints:
        doc["constraints"] = [c for c in constraints if c is not None]
    for obj, clip in zip(doc.get("clips", []), asset.clips.values(), strict=True):
        obj.update(_clip_json(clip))


# ------------------------------------------------------------------------------- read
class _Reader:
    """Decodes the slot parts of one document with the document's decoder `d`."""

    def __init__(self, d: Any) -> None:
        self.d = d

    def fields(self, obj: Any, cls: type, where: str, skip: tuple[str, ...] = ()
               ) -> dict[str, Any]:
        """The keyword arguments of `cls` from a JSON object, each field's kind checked."""
        d = self.d
        if not isinstance(obj, dict):
            raise d.error(where, f"expected an object, got {excerpt(obj)}")
        out: dict[str, Any] = {}
        for name, kind in _FIELDS[cls.__name__].items():
            if name in skip:
                continue
            base, optional = kind.rstrip("?"), kind.endswith("?")
            if name not in obj:
                if optional:
                    continue
                raise d.error(where, f"missing {name!r}")
            value = obj[name]
            if value is None and (optional or base == "any"):
                out[name] = None
                continue
            if base in ("points", "array", "edges"):
                out[name] = d.array(value, f"{where}.{name}",
                                    "int64" if base == "edges" else "float64")
                continue
            value = d.typed(value, name, _PYTHON[base], f"{where}.{name}")
            if base == "list" and not all(isinstance(v, (int, float))
                                          and not isinstance(v, bool) for v in value):
                raise d.error(f"{where}.{name}", "expected a list of numbers, got "
                              f"{excerpt(value)}")
            out[name] = value
        return out

    def make(self, cls: type, kwargs: dict[str, Any], where: str) -> Any:
        try:
            return cls(**kwargs)
        except (ValueError, TypeError, OverflowError) as e:
            raise self.d.error(where, str(e)) from None

    def built(self, cls: type, obj: Any, where: str) -> Any:
        """A `cls` from the JSON object `obj` at `where`, fields checked."""
        return self.make(cls, self.fields(obj, cls, where), where)

    def section(self, obj: Any, where: str) -> dict[str, Any]:
        if not isinstance(obj, dict):
            raise self.d.error(where, f"expected an object, got {excerpt(obj)}")
        return obj

    def layer(self, obj: Any) -> slot_module.SlotLayer:
        d = self.d
        obj = self.section(obj, "slots")
        slots = [self.built(slot_module.Slot, s, f"slots.slots[{i}]")
                 for i, s in enumerate(d.field(obj, "slots", list, "slots"))]
        skins: dict[str, dict[tuple[int, str], Any]] = {}
        for k, skin in enumerate(d.items(obj, "skins", "slots")):
            where = f"slots.skins[{k}]"
            name = d.field(skin, "name", str, where)
            if name in skins:
                raise d.error(where, f"a second skin named {excerpt(name)}")
            table = skins[name] = {}
            for i, att in enumerate(d.items(skin, "attachments", where)):
                aw = f"{where}.attachments[{i}]"
                kind = d.field(att, "type", str, aw)
                cls = ATTACHMENT_TYPES.get(kind)
                if cls is None:
                    raise d.error(aw, f"unknown attachment type {excerpt(kind)}; known: "
                                  + ", ".join(ATTACHMENT_TYPES))
                slot = d.field(att, "slot", int, aw)
                made = self.built(cls, att, aw)
                if (slot, made.name) in table:
                    raise d.error(aw, f"a second attachment {excerpt(made.name)} of slot "
                                  f"{slot}")
                table[(slot, made.name)] = made
        return self.make(slot_module.SlotLayer, {"slots": slots, "skins": skins}, "slots")

    def check_image(self, image_path: str, where: str) -> None:
        """Refuse a page picture outside the file's folder: an absolute path, one climbing
        out, links leading out, or something not a regular file. A missing picture inside
        the folder is kept (the page renders untextured), as is "" (no picture)."""
        if not image_path:
            return
        folder = Path(self.d.path).parent
        try:
            resolve_reference(image_path, folder, (), self.d.path)
        except FormatError as e:
            lexical = os.path.normpath(os.path.join(folder, image_path))
            inside = (not os.path.isabs(image_path)
                      and not os.path.relpath(lexical, folder).startswith(".."))
            if not (inside and not os.path.lexists(lexical)):
                raise self.d.error(where, e.message) from None

    def atlas(self, obj: Any) -> atlas_module.Atlas:
        d = self.d
        obj = self.section(obj, "atlas")
        pages = [self.built(atlas_module.AtlasPage, p, f"atlas.pages[{i}]")
                 for i, p in enumerate(d.field(obj, "pages", list, "atlas"))]
        for i, page in enumerate(pages):
            self.check_image(page.image_path, f"atlas.pages[{i}].image_path")
        regions = []
        for i, r in enumerate(d.items(obj, "regions", "atlas")):
            where = f"atlas.regions[{i}]"
            kwargs = self.fields(r, atlas_module.AtlasRegion, where)
            if not 0 <= kwargs["page"] < len(pages):
                raise d.error(f"{where}.page", f"page {kwargs['page']} out of range "
                              f"({len(pages)} pages)")
            kwargs["page"] = pages[kwargs["page"]]
            regions.append(self.make(atlas_module.AtlasRegion, kwargs, where))
        return self.make(atlas_module.Atlas, {"pages": pages, "regions": regions}, "atlas")

    def constraint(self, obj: Any, where: str) -> IKConstraint:
        from bones.ik.constraint import IKConstraint

        kwargs = self.fields(obj, IKConstraint, where)
        mix_from = kwargs.get("mix_from")
        if mix_from is not None:
            if not (isinstance(mix_from, list) and len(mix_from) == 2
                    and isinstance(mix_from[0], (str, int)) and isinstance(mix_from[1], str)):
                raise self.d.error(f"{where}.mix_from", "expected [bone, channel], got "
                                   f"{excerpt(mix_from)}")
            kwargs["mix_from"] = tuple(mix_from)
        if not isinstance(kwargs.get("options"), dict):
            raise self.d.error(f"{where}.options", "expected an object")
        return self.make(IKConstraint, kwargs, where)

    def curves(self, t: dict[str, Any], where: str) -> dict[str, Any]:
        d = self.d
        out: dict[str, Any] = {"interpolation": d.strings(t, "interpolation", where) or "linear"}
        if t.get("bezier") is not None:
            out["bezier"] = d.array(t["bezier"], f"{where}.bezier", "float64")
        return out

    def times(self, t: Any, where: str) -> Any:
        return self.d.array(self.d.field(t, "times", dict, where), f"{where}.times",
                            "float64")

    def slot_track(self, t: Any, where: str) -> SlotTrack:
        d = self.d
        if not isinstance(t, dict):
            raise d.error(where, f"expected a slot track object, got {excerpt(t)}")
        slot = d.field(t, "slot", (str, int), where)
        channel = d.field(t, "channel", str, where)
        if channel == "attachment":
            values = d.field(t, "values", list, where)
            bad = next((i for i, v in enumerate(values)
                        if v is not None and not isinstance(v, str)), None)
            if bad is not None:
                raise d.error(f"{where}.values[{bad}]", "expected a name or null, got "
                              f"{excerpt(values[bad])}")
        else:
            values = d.array(d.field(t, "values", dict, where), f"{where}.values", "float64")
        return self.make(SlotTrack, {"slot": slot, "channel": channel,
                                     "times": self.times(t, where), "values": values,
                                     **self.curves(t, where)}, where)

    def deform_track(self, t: Any, where: str) -> DeformTrack:
        d = self.d
        if not isinstance(t, dict):
            raise d.error(where, f"expected a deform track object, got {excerpt(t)}")
        return self.make(DeformTrack, {
            "slot": d.field(t, "slot", (str, int), where),
            "attachment": d.field(t, "attachment", str, where),
            "skin": d.optional(t, "skin", str, where, slot_module.DEFAULT_SKIN),
            "times": self.times(t, where),
            "offsets": d.array(d.field(t, "offsets", dict, where), f"{where}.offsets",
                               "float64"),
            **self.curves(t, where)}, where)

    def clip(self, obj: dict[str, Any], clip: Clip, where: str) -> Clip:
        d = self.d
        slot_tracks = [self.slot_track(t, f"{where}.slot_tracks[{i}]")
                       for i, t in enumerate(d.items(obj, "slot_tracks", where))]
        deform = [self.deform_track(t, f"{where}.deform_tracks[{i}]")
                  for i, t in enumerate(d.items(obj, "deform_tracks", where))]
        order = obj.get("draw_order")
        draw_order = None
        if order is not None:
            ow = f"{where}.draw_order"
            draw_order = self.make(DrawOrderTrack, {
                "times": self.times(order, ow),
                "orders": d.array(d.field(order, "orders", dict, ow), f"{ow}.orders",
                                  "int64")}, ow)
        if not (slot_tracks or deform or draw_order):
            return clip
        return clip.with_slots(slot_tracks, draw_order, deform)


def attach(d: Any, doc: dict[str, Any], asset: Asset) -> Asset:
    """`asset` (just read from `doc` by the document's decoder `d`) with the slot layer,
    atlas, constraints and clip slot tracks the document holds; FormatError naming the
    file and the JSON path for anything that does not fit."""
    r = _Reader(d)
    clips = dict(asset.clips)
    clip_objs = [c for c in d.items(doc, "clips", "document")]
    for k, (obj, clip) in enumerate(zip(clip_objs, list(clips.values()), strict=True)):
        clips[clip.name] = r.clip(obj, clip, f"clips[{k}]")
    layer = r.layer(doc["slots"]) if doc.get("slots") is not None else None
    atlas = r.atlas(doc["atlas"]) if doc.get("atlas") is not None else None
    constraints = [r.constraint(c, f"constraints[{i}]")
                   for i, c in enumerate(d.items(doc, "constraints", "document"))]
    if layer is not None:
        try:
            layer.check(asset.skeleton.n_bones, asset.skins)
        except ValueError as e:
            raise d.error("slots", str(e)) from None
        for k, clip in enumerate(clips.values()):
            try:
                layer.check(asset.skeleton.n_bones, asset.skins, [clip])
            except ValueError as e:
                raise d.error(f"clips[{k}]", str(e)) from None
    elif any(c.slot_tracks or c.deform_tracks or c.draw_order for c in clips.values()):
        k = next(i for i, c in enumerate(clips.values())
                 if c.slot_tracks or c.deform_tracks or c.draw_order)
        raise d.error(f"clips[{k}]", "slot tracks, but the document has no slots")
    for i, c in enumerate(constraints):
        for what in ("root", "tip", "target_bone", "pole_bone"):
            key = getattr(c, what)
            if key is not None and not _bone_exists(asset, key):
                raise d.error(f"constraints[{i}].{what}", f"no bone {excerpt(key)}")
    return dataclasses.replace(asset, clips=clips, slots=layer, atlas=atlas,
                               constraints=constraints)


def _bone_exists(asset: Asset, key: str | int) -> bool:
    try:
        asset.skeleton.index(key)
    except (KeyError, IndexError, ValueError, TypeError):
        return False
    return True
