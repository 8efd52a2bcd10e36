"""Writing a 2D Asset as Spine 4.2 JSON, as the public format documentation describes it.

The asset's atlas, where it has one, is written beside the file as ``NAME.atlas`` (4.0 line
format); page images are not copied. Bones are written parent first with offsets from the
parent's origin (bones' tip offset plus the parent's length), degrees, scale, shear and
inherit mode; then slots, skins (the list form) with region, mesh, linked mesh, bounding
box, point, clipping and path attachments, IK constraints and events; and per clip the bone
timelines (``rotate``, ``translate`` / ``translatex`` / ``translatey``, ``scale``...,
``shear``..., relative to the setup pose), slot timelines, deform keys (``attachments`` ..
``deform``), draw order and events, with 4.x curves (``"stepped"``, or four absolute handle
numbers per value).

A weighted mesh is written with each influence's point as the bone's inverse bind matrix
maps the bind position (so Spine deforms it as bones' linear blend skinning does); deform
offsets map into each influence's bone frame the same way. What Spine cannot hold is
reported in the returned notes: length keys (Spine bones have no length timeline: the
children's translations are keyed to follow the moving tip, and where the length keys or the
child's own keys are not linear or stepped the result is linear between their key times),
curves other than stepped, linear and Bézier (sampled at :data:`SAMPLE_FPS`), absolute
flags and inherit bit sets that are no Spine mode, wrap modes, morph weights, skins no
attachment uses.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.anim.clip import Clip
from bones.anim.curves import BEZIER, LINEAR, STEP
from bones.anim.track import Track
from bones.io.asset import Asset
from bones.io.files import write_text_atomic
from bones.io.json_numbers import json_number
from bones.io.notes import listed, morph_notes
from bones.io.spine.atlas import format_atlas
from bones.io.spine.document import color_hex
from bones.pose.fk import fk
from bones.skeleton.skeleton import SPINE_INHERIT, Skeleton
from bones.skin.slots import (
    BoundingBoxAttachment,
    ClippingAttachment,
    MeshAttachment,
    PathAttachment,
    PointAttachment,
    RegionAttachment,
)

#: The version written.
VERSION = "4.2.0"
#: Segments of curves Spine has no form for are sampled this many times a second.
SAMPLE_FPS = 60.0
_MODE_OF = {bits: name for name, bits in SPINE_INHERIT.items()}
_PLAIN_CODES = (STEP, LINEAR, BEZIER)
#: The skeleton section's fields a Spine asset's extras carry back (the rest are computed).
_SKELETON_KEPT = ("hash", "fps", "images", "audio", "referenceScale")
#: IK settings bones has no counterpart for, carried back from a Spine asset's extras.
_IK_KEPT = ("softness", "compress", "stretch", "uniform")


def write(asset: Asset, path: Path) -> list[str]:
    """Write `asset` (2D) as Spine 4.2 JSON at `path`; returns notes on what was lost."""
    if asset.skeleton.dim != 2:
        raise ValueError(f"Spine skeletons are 2D; this asset is {asset.skeleton.dim}D")
    writer = _Writer(asset)
    document = writer.document()
    write_text_atomic(path, json.dumps(document, indent=1, ensure_ascii=False) + "\n")
    if asset.atlas is not None:
        write_text_atomic(atlas_path(path), format_atlas(asset.atlas))
    return writer.notes


def atlas_path(path: Path) -> Path:
    """Where the atlas of a Spine JSON file at `path` is written: ``NAME.atlas`` beside it."""
    return path.with_name(path.name.removesuffix(".json") + ".atlas")


class _Writer:
    def __init__(self, asset: Asset) -> None:
        self.asset = asset
        self.skeleton: Skeleton = asset.skeleton
        self.notes: list[str] = []
        spine = asset.extras.get("spine", {})
        kept = spine.get("bone_names")
        self.names = list(kept) if isinstance(kept, list) and len(kept) == len(
            self.skeleton.names) else list(self.skeleton.names)
        self.world = fk(self.skeleton, self.skeleton.rest_pose())
        layer = asset.slots
        self.slot_names = [s.name for s in layer.slots] if layer is not None else []

    # ----------------------------------------------------------------- document
    def document(self) -> dict[str, Any]:
        asset = self.asset
        heads = self.world[:, :2, 2]
        lo, hi = heads.min(axis=0), heads.max(axis=0)
        skeleton = {"hash": "", "spine": VERSION, "x": json_number(lo[0]), "y": json_number(lo[1]),
                    "width": json_number(hi[0] - lo[0]), "height": json_number(hi[1] - lo[1])}
        kept = asset.extras.get("spine", {}).get("skeleton", {})
        skeleton.update({k: v for k, v in kept.items() if k in _SKELETON_KEPT})
        out: dict[str, Any] = {"skeleton": skeleton, "bones": self.bones()}
        if asset.slots is not None:
            out["slots"] = self.slots()
        ik = self.ik()
        if ik:
            out["ik"] = ik
        for kind in ("transform", "path", "physics"):
            kept = asset.extras.get("spine", {}).get(kind)
            if kept:
                out[kind] = kept
        if asset.slots is not None:
            out["skins"] = self.skins()
        used = {m.skin for table in (asset.slots.skins.values() if asset.slots else ())
                for m in table.values() if getattr(m, "skin", None) is not None}
        unused = [s.name or str(i) for i, s in enumerate(asset.skins) if i not in used]
        if unused:
            self.notes.append(f"Spine holds meshes only as slot attachments: the skin(s) "
                              f"{listed(unused)} were not written")
        # Every key carries its own values; only the audio file lives in the definition.
        events: dict[str, dict[str, Any]] = {}
        for c in asset.clips.values():
            for e in c.events:
                audio = e.value.get("audio") if isinstance(e.value, dict) else None
                events.setdefault(e.name, {}).update({"audio": audio} if audio else {})
        if events:
            out["events"] = events
        animations = {name: self.animation(clip) for name, clip in asset.clips.items()}
        if animations:
            out["animations"] = animations
        self.notes += morph_notes("Spine", list(asset.clips.values()))
        return out

    # ----------------------------------------------------------------- bones
    def bones(self) -> list[dict[str, Any]]:
        s = self.skeleton
        out = []
        lossy_modes: list[str] = []
        if np.any(s.flags):
            self.notes.append("Spine has no absolute position or angle flags: the bones "
                              f"{listed([self.names[j] for j in np.flatnonzero(s.flags)])} "
                              "were written relative to their parents")
        for j, name in enumerate(self.names):
            p = int(s.parents[j])
            bone: dict[str, Any] = {"name": name}
            x, y = s.rest_translation[j]
            if p >= 0:
                bone["parent"] = self.names[p]
                x += s.rest_length[p]
            fields = {"length": s.rest_length[j], "x": x, "y": y,
                      "rotation": np.degrees(s.rest_rotation[j]),
                      "scaleX": s.rest_scale[j, 0], "scaleY": s.rest_scale[j, 1],
                      "shearX": np.degrees(s.rest_shear[j, 0]),
                      "shearY": np.degrees(s.rest_shear[j, 1])}
            defaults = {"scaleX": 1.0, "scaleY": 1.0}
            for key, value in fields.items():
                if value != defaults.get(key, 0.0):
                    bone[key] = json_number(value)
            bits = int(s.inherit[j])
            mode = _MODE_OF.get(bits)
            if mode is None:
                mode = _MODE_OF[max((b for b in _MODE_OF if b & bits == b),
                                    key=lambda b: bin(b).count("1"))]
                lossy_modes.append(name)
            if mode != "normal":
                bone["inherit"] = mode
            out.append(bone)
        if lossy_modes:
            self.notes.append("Spine's inherit modes are five sets of inherit bits: the bones "
                              f"{listed(lossy_modes)} were written with the nearest mode "
                              "that inherits no more than they do")
        return out

    # ----------------------------------------------------------------- slots and skins
    def slots(self) -> list[dict[str, Any]]:
        out = []
        for slot in self.asset.slots.slots:
            item: dict[str, Any] = {"name": slot.name, "bone": self.names[slot.bone]}
            if tuple(slot.color) != (1.0, 1.0, 1.0, 1.0):
                item["color"] = color_hex(np.array(slot.color))
            if slot.dark is not None:
                item["dark"] = color_hex(np.array(slot.dark))
            if slot.attachment is not None:
                item["attachment"] = slot.attachment
            if slot.blend != "normal":
                item["blend"] = slot.blend
            out.append(item)
        return out

    def skins(self) -> list[dict[str, Any]]:
        layer = self.asset.slots
        out = []
        for skin_name, table in layer.skins.items():
            attachments: dict[str, dict[str, Any]] = {}
            for (slot, key), att in table.items():
                attachments.setdefault(self.slot_names[slot], {})[key] = \
                    self.attachment(skin_name, slot, att)
            out.append({"name": skin_name, "attachments": attachments})
        return out

    def attachment(self, skin_name: str, slot: int, att: Any) -> dict[str, Any]:
        tint = tuple(getattr(att, "color", (1.0, 1.0, 1.0, 1.0)))
        color = {} if tint == (1.0, 1.0, 1.0, 1.0) else {"color": color_hex(np.array(tint))}
        if isinstance(att, RegionAttachment):
            item: dict[str, Any] = {}
            if att.path and att.path != att.name:
                item["path"] = att.path
            for key, value, default in (("x", att.x, 0.0), ("y", att.y, 0.0),
                                        ("rotation", np.degrees(att.rotation), 0.0),
                                        ("scaleX", att.scale_x, 1.0),
                                        ("scaleY", att.scale_y, 1.0)):
                if value != default:
                    item[key] = json_number(value)
            item.update(width=json_number(att.width), height=json_number(att.height), **color)
            return item
        if isinstance(att, PointAttachment):
            return {"type": "point", "x": json_number(att.x), "y": json_number(att.y),
                    "rotation": json_number(np.degrees(att.rotation))}
        if isinstance(att, MeshAttachment):
            return self.mesh(skin_name, slot, att, color)
        if att.skin is not None:
            vertices, count = self.skin_vertices(slot, att.skin)
        else:
            vertices = [json_number(v) for v in np.asarray(att.vertices).ravel()]
            count = len(att.vertices)
        item = {"vertexCount": count, "vertices": vertices, **color}
        if isinstance(att, BoundingBoxAttachment):
            return {"type": "boundingbox", **item}
        if isinstance(att, ClippingAttachment):  # no end slot: clip to the last one
            end = self.slot_names[-1 if att.end_slot is None else att.end_slot]
            return {"type": "clipping", "end": end, **item}
        assert isinstance(att, PathAttachment)
        return {"type": "path", "closed": att.closed, "constantSpeed": att.constant_speed,
                "lengths": [json_number(v) for v in att.lengths], **item}

    def mesh(self, skin_name: str, slot: int, att: MeshAttachment, color: dict[str, Any]
             ) -> dict[str, Any]:
        path = {"path": att.path} if att.path and att.path != att.name else {}
        if att.parent is not None:
            source = next((name for name, table in self.asset.slots.skins.items()
                           if isinstance(table.get((slot, att.parent)), MeshAttachment)
                           and table[(slot, att.parent)].parent is None), "default")
            return {"type": "linkedmesh", **path, "parent": att.parent, "skin": source,
                    "timelines": att.deform_from_parent, **color}
        skin = self.asset.skins[att.skin]
        vertices, _ = self.skin_vertices(slot, att.skin)
        item: dict[str, Any] = {"type": "mesh", **path}
        uv = skin.uv if skin.uv is not None else np.zeros((len(skin.positions), 2))
        item["uvs"] = [json_number(v) for v in uv.ravel()]
        item["triangles"] = [int(v) for v in (skin.triangles if skin.triangles is not None
                                              else np.zeros((0, 3), int)).ravel()]
        item["vertices"] = vertices
        item["hull"] = int(att.hull)
        if att.edges is not None and len(att.edges):
            item["edges"] = [int(v) * 2 for v in att.edges.ravel()]
        item.update(color)
        return item

    def _rigid_bone(self, slot: int, skin_index: int) -> int | None:
        """The slot's bone where the skin is rigid to it (every vertex weight 1 to it)."""
        skin = self.asset.skins[skin_index]
        bone = self.asset.slots.slots[slot].bone
        w = skin.weights
        main = np.where(skin.bone_ids == bone, w, 0.0).sum(axis=1)
        return bone if np.allclose(main, w.sum(axis=1)) and np.allclose(main, 1.0) else None

    def skin_vertices(self, slot: int, skin_index: int) -> tuple[list[float | int], int]:
        """A Skin's vertices as Spine lists them: plain (x, y) in the slot bone's setup frame
        where the skin is rigid to it, else weighted influence lists."""
        skin = self.asset.skins[skin_index]
        count = len(skin.positions)
        bone = self._rigid_bone(slot, skin_index)
        points = np.concatenate([skin.positions, np.ones((count, 1))], axis=1)
        if bone is not None:
            local = points @ np.linalg.inv(self.world[bone]).T
            return [json_number(v) for v in local[:, :2].ravel()], count
        used = skin.weights > 0
        counts = used.sum(axis=1)
        vertex, k = np.nonzero(used)
        bones = skin.bone_ids[vertex, k]
        local = np.einsum("nij,nj->ni", skin.inverse_bind[bones], points[vertex])[:, :2]
        weights = skin.weights[vertex, k] / skin.weights.sum(axis=1)[vertex]
        rows = np.column_stack([bones, local, weights]).ravel()
        starts = np.cumsum(counts) - counts
        flat = np.insert(rows, 4 * starts, counts)
        return [json_number(x) for x in flat.tolist()], count

    # ----------------------------------------------------------------- constraints
    def ik(self) -> list[dict[str, Any]]:
        out = []
        dropped = []
        kept = {c.get("name"): c for c in self.asset.extras.get("spine", {}).get("ik", [])
                if isinstance(c, dict)}
        for order, c in enumerate(self.asset.constraints):
            s = self.skeleton
            root, tip = s.index(c.root), s.index(c.tip)
            chain = [root] if root == tip else [root, tip]
            ok = (c.target_bone is not None and c.mix_from is None
                  and (len(chain) == 1 or s.parents[tip] == root)
                  and c.method in (None, "aim", "two_bone"))
            if not ok:
                dropped.append(c.label())
                continue
            item: dict[str, Any] = {"name": c.name or f"ik{order}", "order": order,
                                    "bones": [self.names[j] for j in chain],
                                    "target": self.names[s.index(c.target_bone)]}
            if c.mix != 1.0:
                item["mix"] = json_number(c.mix)
            if len(chain) == 2 and c.bend is not None and c.bend < 0:
                item["bendPositive"] = False
            item.update({k: v for k, v in kept.get(item["name"], {}).items()
                         if k in _IK_KEPT})
            out.append(item)
        if dropped:
            self.notes.append("Spine's IK constraints aim one bone or bend two (parent and "
                              "child) toward a target bone: the constraints "
                              f"{listed(dropped)} were not written")
        return out

    # ----------------------------------------------------------------- animations
    def animation(self, clip: Clip) -> dict[str, Any]:
        out: dict[str, Any] = {}
        bones = self.bone_timelines(clip)
        if bones:
            out["bones"] = bones
        slots = self.slot_timelines(clip)
        if slots:
            out["slots"] = slots
        deform = self.deform_timelines(clip)
        if deform:
            out["attachments"] = deform
        if clip.draw_order is not None:
            out["drawOrder"] = self.draw_order(clip)
        if clip.events:
            out["events"] = [self.event(e) for e in clip.events]
        if clip.wrap != "clamp":
            self.notes.append(f"Spine has no wrap modes: clip {clip.name!r} plays "
                              f"{clip.wrap!r} in bones; the game loop decides in Spine")
        last = max([0.0, *(t.end for t in clip.tracks),
                    *(t.end for t in clip.slot_tracks),
                    *(t.end for t in clip.deform_tracks),
                    *((clip.draw_order.end,) if clip.draw_order is not None else ()),
                    *(e.time for e in clip.events)])
        if clip.duration > last + 1e-9:
            self.notes.append(f"clip {clip.name!r}: Spine ends an animation at its last key: "
                              f"its duration of {clip.duration:g} s became {last:g} s")
        return out

    def event(self, e: Any) -> dict[str, Any]:
        item: dict[str, Any] = {"time": json_number(e.time), "name": e.name}
        if isinstance(e.value, dict):
            for key in ("int", "float", "string", "volume", "balance"):
                if key in e.value:
                    item[key] = e.value[key]
        elif e.value is not None:
            item["string"] = str(e.value)
        return item

    def bone_timelines(self, clip: Clip) -> dict[str, dict[str, Any]]:
        s = self.skeleton
        out: dict[str, dict[str, Any]] = {}
        shifted = self._length_shifts(clip)
        for j, track in zip(clip.bone_ids.tolist(), clip.tracks, strict=True):
            if track.channel == "length":
                continue
            if j in shifted and track.channel in ("x", "translation"):
                continue
            name = self.names[j]
            kind, values = self._bone_values(j, track)
            out.setdefault(name, {})[kind] = self._keys(track.times, values, track, clip)
        for j, (times, x) in shifted.items():
            delta = x - (s.rest_translation[j, 0] + s.rest_length[s.parents[j]])
            track = clip.track(j, "translation")
            timeline = out.setdefault(self.names[j], {})
            if track is not None:
                y = clip.sample(times, wrap="clamp").translation[:, j, 1] \
                    - s.rest_translation[j, 1]
                timeline["translate"] = [_key(t, {"x": a, "y": b})
                                         for t, a, b in zip(times, delta, y, strict=True)]
            else:
                timeline["translatex"] = [_key(t, {"value": a})
                                          for t, a in zip(times, delta, strict=True)]
        return out

    def _length_shifts(self, clip: Clip) -> dict[int, tuple[NDArray, NDArray]]:
        """Children of bones with length keys: the key times (union of the parent's length
        keys and the child's own x keys) and the child's x from its parent's origin."""
        s = self.skeleton
        lengths = {j: t for j, t in zip(clip.bone_ids.tolist(), clip.tracks, strict=True)
                   if t.channel == "length"}
        if not lengths:
            return {}
        out = {}
        for child in range(len(s.names)):
            p = int(s.parents[child])
            if p not in lengths:
                continue
            own = clip.track(child, "x") or clip.track(child, "translation")
            times = np.union1d(lengths[p].times, own.times if own is not None else [])
            curved = [t for t in (lengths[p], own) if t is not None
                      and set(t.interpolation) - {"linear"}]
            if curved:
                self.notes.append(f"clip {clip.name!r}: the children of {self.names[p]!r} "
                                  "follow its length keys by translate keys, linear between "
                                  "them")
            pose = clip.sample(times, wrap="clamp")
            out[child] = (times, pose.translation[:, child, 0] + pose.length[:, p])
        self.notes.append(f"clip {clip.name!r}: Spine bones have no length timeline: the "
                          f"length keys of {listed([self.names[j] for j in lengths])} were "
                          "written as their children's translate keys")
        return out

    def _bone_values(self, j: int, track: Track) -> tuple[str, NDArray[np.float64]]:
        """The Spine timeline of a track and its key values (K, C) relative to the setup."""
        s = self.skeleton
        v = track.eval_values
        c = track.channel
        if c == "angle":
            return "rotate", np.degrees(v - s.rest_rotation[j])
        if c in ("translation", "x", "y"):
            cols = {"translation": [0, 1], "x": [0], "y": [1]}[c]
            return {"translation": "translate", "x": "translatex", "y": "translatey"}[c], \
                v - s.rest_translation[j, cols]
        if c in ("scale", "scale_x", "scale_y"):
            cols = {"scale": [0, 1], "scale_x": [0], "scale_y": [1]}[c]
            setup = s.rest_scale[j, cols]
            if np.any(setup == 0):
                raise ValueError(f"bone {self.names[j]!r}: a setup scale of 0 cannot be the "
                                 "base of Spine's relative scale keys")
            return {"scale": "scale", "scale_x": "scalex", "scale_y": "scaley"}[c], v / setup
        cols = {"shear": [0, 1], "shear_x": [0], "shear_y": [1]}[c]
        return {"shear": "shear", "shear_x": "shearx", "shear_y": "sheary"}[c], \
            np.degrees(v - s.rest_shear[j, cols])

    def _keys(self, times: NDArray[np.float64], values: NDArray[np.float64], track: Any,
              clip: Clip) -> list[dict[str, Any]]:
        """Keys of a timeline of values (K, C) with 4.x curves, from a track's curves."""
        codes = np.asarray(track.codes)
        bezier = track.bezier
        if not np.isin(codes, _PLAIN_CODES).all():
            return self._sampled(track, clip, values)
        width = values.shape[1]
        fields = ("value",) if width == 1 else ("x", "y")
        keys = []
        for k in range(len(times)):
            key = {f: values[k, c] for c, f in enumerate(fields)}
            keys.append(_key(times[k], key, _curve(k, codes, bezier, times, values)))
        return keys

    def _sampled(self, track: Track, clip: Clip, values: NDArray[np.float64]
                 ) -> list[dict[str, Any]]:
        """A bone track with curves Spine has no form for, sampled at SAMPLE_FPS (and at its
        keys), linear between samples."""
        self.notes.append(f"clip {clip.name!r}: Spine curves are stepped, linear or Bézier: "
                          f"the {', '.join(sorted(set(track.interpolation)))} segments of "
                          f"{track.bone} {track.channel} were sampled at {SAMPLE_FPS:g} fps")
        times = np.union1d(track.times, np.arange(track.times[0], track.end,
                                                  1.0 / SAMPLE_FPS))
        pose = clip.sample(times, wrap="clamp")
        j = clip.skeleton.index(track.bone)
        sampled = Track(track.bone, track.channel, times,
                        _channel_values(pose, j, track.channel), "linear")
        _, rel = self._bone_values(j, sampled)
        return self._keys(times, rel, sampled, clip)

    # ----------------------------------------------------------------- slot timelines
    def slot_timelines(self, clip: Clip) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        layer = self.asset.slots
        if layer is None:
            return out
        by_slot: dict[int, dict[str, Any]] = {}
        for t in clip.slot_tracks:
            slot = t.slot if isinstance(t.slot, int) else self.slot_names.index(t.slot)
            by_slot.setdefault(slot, {})[t.channel] = t
        for slot, tracks in by_slot.items():
            timelines: dict[str, Any] = {}
            if "attachment" in tracks:
                t = tracks["attachment"]
                timelines["attachment"] = [{"time": json_number(time), "name": name}
                                           for time, name in zip(t.times, t.values,
                                                                 strict=True)]
            dark = tracks.get("dark")
            light = tracks.get("rgba") or tracks.get("rgb")
            if dark is not None:
                if light is None:
                    setup = np.array(layer.slots[slot].color)
                    light_values = np.tile(setup, (dark.key_count, 1))
                    light_name = "rgba"
                elif np.array_equal(light.times, dark.times) and np.array_equal(
                        light.codes, dark.codes):
                    light_values = np.asarray(light.values)
                    light_name = light.channel
                else:
                    self.notes.append(f"clip {clip.name!r} slot "
                                      f"{self.slot_names[slot]!r}: Spine keys the dark colour "
                                      "with the light one: dark keys at other times were "
                                      "not written")
                    dark = None
            if dark is not None:
                name = "rgba2" if light_name == "rgba" else "rgb2"
                timelines[name] = self._color_keys(dark.times, [light_values, dark.values],
                                                   ["light", "dark"], dark, light)
            elif light is not None:
                timelines[light.channel] = self._color_keys(light.times, [light.values],
                                                            ["color"], light, None)
            if "alpha" in tracks:
                t = tracks["alpha"]
                timelines["alpha"] = self._color_keys(t.times, [t.values], ["value"], t, None)
            out[self.slot_names[slot]] = timelines
        return out

    def _color_keys(self, times: NDArray[np.float64], parts: list[NDArray[np.float64]],
                    fields: list[str], track: Any, other: Any) -> list[dict[str, Any]]:
        values = np.concatenate([np.asarray(p, dtype=np.float64).reshape(len(times), -1)
                                 for p in parts], axis=1)
        codes = np.asarray(track.codes)
        if other is not None and track.bezier is not None and other.bezier is not None:
            bezier = np.concatenate([other.bezier, track.bezier], axis=1)
        elif track.bezier is not None:
            bezier = track.bezier
            if other is None and len(parts) == 2:
                bezier = np.concatenate([np.tile([[[0.0, 0.0, 1.0, 1.0]]],
                                                 (len(codes), parts[0].shape[1], 1)),
                                         bezier], axis=1)
        else:
            bezier = None
        keys = []
        for k, t in enumerate(times):
            key: dict[str, Any] = {}
            start = 0
            for p, f in zip(parts, fields, strict=True):
                width = np.asarray(p).reshape(len(times), -1).shape[1]
                row = values[k, start:start + width]
                key[f] = json_number(row[0]) if f == "value" else color_hex(row)
                start += width
            keys.append(_key(t, key, _curve(k, codes, bezier, times, values)))
        return keys

    # ----------------------------------------------------------------- deform, draw order
    def deform_timelines(self, clip: Clip) -> dict[str, Any]:
        out: dict[str, Any] = {}
        layer = self.asset.slots
        for t in clip.deform_tracks:
            slot = t.slot if isinstance(t.slot, int) else self.slot_names.index(t.slot)
            att = layer.skins.get(t.skin, {}).get((slot, t.attachment))
            if not isinstance(att, MeshAttachment):
                continue
            skin = self.asset.skins[att.skin]
            bone = self._rigid_bone(slot, att.skin)
            offsets = np.asarray(t.offsets)
            if bone is not None:
                lin = np.linalg.inv(self.world[bone][:2, :2])
                local = offsets @ lin.T
            else:
                used = skin.weights > 0
                vertex, k = np.nonzero(used)
                bones = skin.bone_ids[vertex, k]
                lin = skin.inverse_bind[bones][:, :2, :2]
                local = np.einsum("nij,knj->kni", lin, offsets[:, vertex])
            flat = local.reshape(len(t.times), -1)
            keys = []
            for k, time in enumerate(t.times):
                key: dict[str, Any] = {"time": json_number(time)}
                nz = np.flatnonzero(flat[k])
                if nz.size:
                    key["offset"] = int(nz[0])
                    key["vertices"] = [json_number(v) for v in flat[k, nz[0]:nz[-1] + 1]]
                if k < len(t.codes):
                    if t.codes[k] == STEP:
                        key["curve"] = "stepped"
                    elif t.codes[k] == BEZIER:
                        b = np.asarray(t.bezier[k]).reshape(-1)
                        h = t.times[k + 1] - time
                        key["curve"] = [json_number(time + b[0] * h), json_number(b[1]),
                                        json_number(time + b[2] * h), json_number(b[3])]
                keys.append(key)
            out.setdefault(t.skin, {}).setdefault(self.slot_names[slot], {})[
                t.attachment] = {"deform": keys}
        return out

    def draw_order(self, clip: Clip) -> list[dict[str, Any]]:
        track = clip.draw_order
        keys = []
        for time, order in zip(track.times, np.asarray(track.orders), strict=True):
            place = np.empty_like(order)
            place[order] = np.arange(len(order))
            moved = np.flatnonzero(place != np.arange(len(order)))
            key: dict[str, Any] = {"time": json_number(time)}
            if moved.size:
                key["offsets"] = [{"slot": self.slot_names[i], "offset": int(place[i] - i)}
                                  for i in moved]
            keys.append(key)
        return keys


def _channel_values(pose: Any, j: int, channel: str) -> NDArray[np.float64]:
    """A channel's values (K, C) of bone j from a batched pose."""
    return {"angle": lambda: pose.rotation[:, j, None],
            "translation": lambda: pose.translation[:, j],
            "x": lambda: pose.translation[:, j, :1], "y": lambda: pose.translation[:, j, 1:],
            "scale": lambda: pose.scale[:, j], "scale_x": lambda: pose.scale[:, j, :1],
            "scale_y": lambda: pose.scale[:, j, 1:], "shear": lambda: pose.shear[:, j],
            "shear_x": lambda: pose.shear[:, j, :1],
            "shear_y": lambda: pose.shear[:, j, 1:]}[channel]()


def _curve(k: int, codes: NDArray[np.int8], bezier: NDArray[np.float64] | None,
           times: NDArray[np.float64], values: NDArray[np.float64]) -> Any:
    """Key k's 4.x curve: None (linear, or the last key), ``"stepped"``, or the absolute
    handles (cx1, cy1, cx2, cy2) of each of the C values (values (K, C)) of bones'
    normalised control points (bezier (K-1, 4) or (K-1, C, 4))."""
    if k >= len(codes) or codes[k] == LINEAR:
        return None
    if codes[k] == STEP:
        return "stepped"
    width = values.shape[1]
    b = np.broadcast_to(np.asarray(bezier[k]).reshape(-1, 4), (width, 4))
    t0, span = times[k], times[k + 1] - times[k]
    v0, rise = values[k], values[k + 1] - values[k]
    handles = np.column_stack([t0 + b[:, 0] * span, v0 + b[:, 1] * rise,
                               t0 + b[:, 2] * span, v0 + b[:, 3] * rise])
    return handles.ravel().tolist()


def _key(time: float, fields: dict[str, Any], curve: Any = None) -> dict[str, Any]:
    """One key: time (omitted at 0), its fields (numbers shortest), its curve."""
    key: dict[str, Any] = {} if time == 0 else {"time": json_number(time)}
    key.update({k: json_number(v) if isinstance(v, (float, int, np.floating)) else v
                for k, v in fields.items()})
    if curve is not None:
        key["curve"] = curve if isinstance(curve, str) else [json_number(c) for c in curve]
    return key
