"""Spine ``animations`` as bones clips: bone, slot, deform, draw order and event timelines.

Bone values are relative to the setup pose as Spine defines them: a ``rotate`` key's value
adds to the setup rotation (degrees), ``translate`` adds to the setup position, ``scale``
multiplies the setup scale and ``shear`` adds to the setup shear (degrees). bones' tracks
hold the resulting local values (radians; x measured from the parent's tip). A timeline of
two values (``translate``, ``scale``, ``shear``) becomes one track where both values share
their curves, else an ``x`` and a ``y`` track (Spine curves each value on its own).

Slot colours are absolute (``rgba``, ``rgb``, ``alpha``, ``rgba2`` / ``rgb2`` light and
dark; 3.8's ``color`` and ``twoColor``). Deform keys hold offsets from the setup vertices
(per influence, in each bone's frame, for a weighted mesh), converted to per-vertex offsets
in the mesh's bind coordinates: for a weighted mesh, the weighted mean of its influences'
offsets turned into the setup pose's world frame (exact in the setup pose; where a vertex's
influences move it by different amounts, the reader warns). Draw order keys move listed
slots by their offsets, the others keep their setup order. Events carry their values
(``int``, ``float``, ``string``, ``audio``, ``volume``, ``balance``) over the defaults of
the skeleton's ``events``.

IK, transform, path and physics constraint timelines and 4.2's ``inherit`` timelines are
kept as data (``asset.extras["spine"]``), with a warning.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.anim.clip import Clip, Event
from bones.anim.curves import BEZIER, LINEAR, STEP
from bones.anim.deform import DeformTrack
from bones.anim.slot_tracks import SLOT_CHANNELS, DrawOrderTrack, SlotTrack
from bones.anim.track import Track
from bones.errors import FormatError
from bones.io.spine.bones_section import SpineBones
from bones.io.spine.curves import Curves, key_curves, normalised
from bones.io.spine.document import Document
from bones.io.spine.skins import MeshBinding, SlotsAndSkins
from bones.io.spine.vertices import DISAGREEMENT
from bones.skeleton.skeleton import Skeleton

#: Bone timelines: name -> (key fields, default value, bones channels of each field, kind).
_BONE_TIMELINES: dict[str, tuple[tuple[str, ...], float, tuple[str, ...], str]] = {
    "rotate": (("value",), 0.0, ("angle",), "rotate"),
    "translate": (("x", "y"), 0.0, ("x", "y"), "translate"),
    "translatex": (("value",), 0.0, ("x",), "translate"),
    "translatey": (("value",), 0.0, ("y",), "translate"),
    "scale": (("x", "y"), 1.0, ("scale_x", "scale_y"), "scale"),
    "scalex": (("value",), 1.0, ("scale_x",), "scale"),
    "scaley": (("value",), 1.0, ("scale_y",), "scale"),
    "shear": (("x", "y"), 0.0, ("shear_x", "shear_y"), "shear"),
    "shearx": (("value",), 0.0, ("shear_x",), "shear"),
    "sheary": (("value",), 0.0, ("shear_y",), "shear"),
}
#: The two-value channels that one track holds when both values share their curves.
_JOINED = {("x", "y"): "translation", ("scale_x", "scale_y"): "scale",
           ("shear_x", "shear_y"): "shear"}
_KEPT_TIMELINES = ("ik", "transform", "path", "physics")


class ClipReader:
    """Reads the ``animations`` of a document onto `skeleton`, its slots and meshes."""

    def __init__(self, doc: Document, bones: SpineBones, skeleton: Skeleton,
                 layer: SlotsAndSkins, slot_index: dict[str, int]) -> None:
        self.doc, self.bones, self.skeleton = doc, bones, skeleton
        self.layer, self.slot_index = layer, slot_index
        self.events = self._event_defaults()
        self.kept: dict[str, dict[str, Any]] = {}

    def clips(self) -> dict[str, Clip]:
        """Every animation as a Clip, by name."""
        out = {}
        for name, raw in self.doc.field_obj(self.doc.root, "animations", "").items():
            out[name] = self._clip(name, self.doc.obj(raw, f"animations.{name}"),
                                   f"animations.{name}")
        return out

    def _event_defaults(self) -> dict[str, dict[str, Any]]:
        doc = self.doc
        out = {}
        for name, raw in doc.field_obj(doc.root, "events", "").items():
            where = f"events.{name}"
            e = doc.obj(raw, where)
            values = {"int": doc.int_(e, "int", 0, where),
                      "float": doc.num(e, "float", 0.0, where),
                      "string": doc.text(e, "string", "", where)}
            if "audio" in e:
                values.update(audio=doc.text(e, "audio", "", where),
                              volume=doc.num(e, "volume", 1.0, where),
                              balance=doc.num(e, "balance", 0.0, where))
            out[name] = values
        return out

    # ----------------------------------------------------------------- one clip
    def _clip(self, name: str, anim: dict[str, Any], where: str) -> Clip:
        doc = self.doc
        ends = [0.0]
        tracks = self._bone_tracks(doc.field_obj(anim, "bones", where), f"{where}.bones", ends)
        slot_tracks = self._slot_tracks(doc.field_obj(anim, "slots", where),
                                        f"{where}.slots", ends)
        deform = self._deform_tracks(anim, where, ends)
        order_key = "drawOrder" if "drawOrder" in anim else "draworder"
        draw_order = self._draw_order(doc.field_arr(anim, order_key, where),
                                      f"{where}.{order_key}", ends)
        events = self._clip_events(doc.field_arr(anim, "events", where), f"{where}.events",
                                   ends)
        kept = {k: anim[k] for k in _KEPT_TIMELINES if anim.get(k)}
        if kept:
            self.kept[name] = kept
            doc.warn(where, f"the {', '.join(kept)} constraint timelines are kept as data, "
                     "not played")
        try:
            return Clip(name, self.skeleton, tracks, duration=max(ends), events=events,
                        slot_tracks=slot_tracks, draw_order=draw_order, deform_tracks=deform)
        except ValueError as e:
            raise doc.error(where, str(e)) from None

    def _keys(self, raw: object, where: str, ends: list[float], strict: bool = True
              ) -> tuple[list[dict[str, Any]], NDArray[np.float64]]:
        """A timeline's key objects and their times, >= 0 and increasing (strictly, unless
        not `strict`: events may share a time)."""
        doc = self.doc
        keys = [doc.obj(k, f"{where}[{i}]") for i, k in enumerate(doc.arr(raw, where))]
        if not keys:
            raise doc.error(where, "a timeline needs at least one key")
        times = np.array([doc.num(k, "time", 0.0, f"{where}[{i}]")
                          for i, k in enumerate(keys)])
        steps = np.diff(times)
        bad = np.flatnonzero(steps <= 0 if strict else steps < 0)
        if bad.size or times[0] < 0:
            i = int(bad[0]) + 1 if bad.size else 0
            raise doc.error(f"{where}[{i}].time", f"time {times[i]:g} s: key times must be "
                            ">= 0 and increase from key to key")
        ends.append(float(times[-1]))
        return keys, times

    def _values(self, keys: list[dict[str, Any]], fields: tuple[str, ...], default: float,
                where: str) -> NDArray[np.float64]:
        doc = self.doc
        return np.array([[doc.num(k, f, default, f"{where}[{i}]") for f in fields]
                         for i, k in enumerate(keys)]).reshape(len(keys), len(fields))

    def _curves(self, keys: list[dict[str, Any]], times: NDArray[np.float64],
                values: NDArray[np.float64], where: str, split: bool,
                setup: NDArray[np.float64]) -> list[Curves]:
        """Each value's curves; a timeline whose first key comes after 0 shows the setup
        value (`setup`, (C,) in the file's units) until then, as Spine plays it."""
        codes, handles, absolute = key_curves(self.doc, keys, where, values.shape[1])
        if times[0] > 0:
            times, values = np.insert(times, 0, 0.0), np.vstack([setup, values])
            codes = np.insert(codes, 0, STEP)
            handles = np.insert(handles, 0, 0.0, axis=0)
        return [normalised(self.doc, times, values[:, c], codes, handles[:, c], absolute,
                           where, split) for c in range(values.shape[1])]

    # ----------------------------------------------------------------- bones
    def _bone_tracks(self, timelines: dict[str, Any], where: str, ends: list[float]
                     ) -> list[Track]:
        doc, bones = self.doc, self.bones
        tracks = []
        rest_t = self.skeleton.rest_translation
        for bone_name, raw in timelines.items():
            at = f"{where}.{bone_name}"
            if bone_name not in bones.index:
                raise doc.error(at, f"bone {bone_name!r} is not a bone of the skeleton")
            j = bones.index[bone_name]
            name = self.skeleton.names[j]
            for kind, keys_raw in doc.obj(raw, at).items():
                tl = f"{at}.{kind}"
                if kind == "inherit":
                    self._keys(keys_raw, tl, ends)
                    self.kept.setdefault("inherit", {})[tl] = keys_raw
                    doc.warn(tl, "inherit timelines are kept as data; the bone keeps its "
                             "setup inherit mode")
                    continue
                if kind not in _BONE_TIMELINES:
                    raise doc.error(tl, f"unknown bone timeline {kind!r}; known: "
                                    + ", ".join(_BONE_TIMELINES) + ", inherit")
                fields, default, channels, role = _BONE_TIMELINES[kind]
                if kind == "rotate" and not doc.v4:
                    fields = ("angle",)
                keys, times = self._keys(keys_raw, tl, ends)
                values = self._values(keys, fields, default, tl)
                curves = self._curves(keys, times, values, tl, split=True,
                                      setup=np.full(len(fields), default))
                setup = {"rotate": [bones.rotation[j]], "translate": rest_t[j],
                         "scale": bones.scale[j], "shear": bones.shear[j]}[role]
                picks = {"x": 0, "y": 1, "scale_x": 0, "scale_y": 1, "shear_x": 0,
                         "shear_y": 1, "angle": 0}
                mapped = []
                for channel, curve in zip(channels, curves, strict=True):
                    base = float(setup[picks[channel]])
                    v = curve.values
                    if role == "rotate" or role == "shear":
                        v = base + np.radians(v)
                    elif role == "translate":
                        v = base + v
                    else:
                        v = base * v
                    mapped.append((channel, curve, v))
                tracks += self._joined(name, mapped, tl)
        return tracks

    def _joined(self, bone: str, mapped: list[tuple[str, Curves, NDArray[np.float64]]],
                where: str) -> list[Track]:
        """One track for two values that share their curves, else one per value."""
        try:
            if len(mapped) == 2 and mapped[0][1].same_curves(mapped[1][1]):
                channel = _JOINED[(mapped[0][0], mapped[1][0])]
                curve = mapped[0][1]
                return [_track(bone, channel, curve, np.stack([mapped[0][2], mapped[1][2]],
                                                              axis=-1))]
            return [_track(bone, channel, curve, v) for channel, curve, v in mapped]
        except ValueError as e:
            raise self.doc.error(where, str(e)) from None

    # ----------------------------------------------------------------- slots
    def _slot_tracks(self, timelines: dict[str, Any], where: str, ends: list[float]
                     ) -> list[SlotTrack]:
        doc = self.doc
        out = []
        for slot_name, raw in timelines.items():
            at = f"{where}.{slot_name}"
            if slot_name not in self.slot_index:
                raise doc.error(at, f"slot {slot_name!r} is not a slot of the skeleton")
            slot = self.slot_index[slot_name]
            tracks: list[SlotTrack] = []
            for kind, keys_raw in doc.obj(raw, at).items():
                tl = f"{at}.{kind}"
                keys, times = self._keys(keys_raw, tl, ends)
                try:
                    made = self._slot_timeline(slot, kind, keys, times, tl)
                except FormatError:
                    raise
                except ValueError as e:
                    raise doc.error(tl, str(e)) from None
                keyed = {c for t in made for c in SLOT_CHANNELS[t.channel]}
                kept = [t for t in tracks if not keyed & set(SLOT_CHANNELS[t.channel])]
                if len(kept) < len(tracks):
                    doc.warn(tl, "keys colour channels an earlier timeline of the slot keys; "
                             "the later one applies, as it would in Spine")
                tracks = kept + made
            out += tracks
        return out

    def _slot_timeline(self, slot: int, kind: str, keys: list[dict[str, Any]],
                       times: NDArray[np.float64], where: str) -> list[SlotTrack]:
        doc = self.doc
        if kind == "attachment":
            names = [doc.text(k, "name", None, f"{where}[{i}]") for i, k in enumerate(keys)]
            if times[0] > 0:  # the setup attachment shows until the first key
                times = np.insert(times, 0, 0.0)
                names.insert(0, self.layer.layer.slots[slot].attachment)
            return [SlotTrack(slot, "attachment", times, names, "step")]
        layout = {"rgba": (("color", 4),), "color": (("color", 4),), "rgb": (("color", 3),),
                  "alpha": (("value", 1),), "rgba2": (("light", 4), ("dark", 3)),
                  "twoColor": (("light", 4), ("dark", 3)),
                  "rgb2": (("light", 3), ("dark", 3))}
        if kind not in layout or (kind in ("color", "twoColor")) == doc.v4:
            known = "attachment, rgba, rgb, alpha, rgba2, rgb2" if doc.v4 else \
                "attachment, color, twoColor"
            raise doc.error(where, f"unknown slot timeline {kind!r}; known: {known}")
        columns = []
        for field, width in layout[kind]:
            if field == "value":
                columns.append(self._values(keys, ("value",), 1.0, where))
            else:
                columns.append(np.stack([doc.color(k, field, None, f"{where}[{i}]", width)
                                         if field in k else _missing(doc, where, i, field)
                                         for i, k in enumerate(keys)]))
        values = np.concatenate(columns, axis=1)
        setup_slot = self.layer.layer.slots[slot]
        setup = np.array([*setup_slot.color, *(setup_slot.dark or (0.0, 0.0, 0.0))])
        setup = {"rgba": setup[:4], "color": setup[:4], "rgb": setup[:3], "alpha": setup[3:4],
                 "rgba2": setup[:7], "twoColor": setup[:7],
                 "rgb2": np.concatenate([setup[:3], setup[4:]])}[kind]
        curves = self._curves(keys, times, values, where, split=False, setup=setup)
        times, values = curves[0].times, np.stack([c.values for c in curves], axis=1)
        codes = curves[0].codes if curves else np.zeros(0, np.int8)
        bez = np.stack([c.bezier for c in curves], axis=1)  # (K-1, C, 4)
        # Stepped and linear segments are one code for every value; a Bézier segment whose
        # handles lie on the line between its keys in one value and not in another keeps
        # the Bézier code (with the straight (0, 0, 1, 1) curve) for the straight one.
        codes = np.max(np.stack([c.codes for c in curves]), axis=0) if curves else codes
        straight = (codes == BEZIER)[:, None] & (np.stack([c.codes for c in curves], axis=1)
                                                 == LINEAR)
        bez = np.where(straight[..., None], np.array([0.0, 0.0, 1.0, 1.0]), bez)
        names = ["bezier" if c == BEZIER else "step" if c == STEP else "linear"
                 for c in codes.tolist()] or "linear"
        out = []
        start = 0
        channel_of = {("color", 4): "rgba", ("color", 3): "rgb", ("value", 1): "alpha",
                      ("light", 4): "rgba", ("light", 3): "rgb", ("dark", 3): "dark"}
        for field, width in layout[kind]:
            part = slice(start, start + width)
            out.append(SlotTrack(slot, channel_of[(field, width)], times, values[:, part],
                                 names, bezier=bez[:, part] if (codes == BEZIER).any()
                                 else None))
            start += width
        return out

    # ----------------------------------------------------------------- deform
    def _deform_tracks(self, anim: dict[str, Any], where: str, ends: list[float]
                       ) -> list[DeformTrack]:
        doc = self.doc
        found = []
        if "deform" in anim:
            for skin, slots in doc.field_obj(anim, "deform", where).items():
                for slot, atts in doc.obj(slots, f"{where}.deform.{skin}").items():
                    for att, keys in doc.obj(atts, f"{where}.deform.{skin}.{slot}").items():
                        found.append((skin, slot, att, keys,
                                      f"{where}.deform.{skin}.{slot}.{att}"))
        for skin, slots in doc.field_obj(anim, "attachments", where).items():
            for slot, atts in doc.obj(slots, f"{where}.attachments.{skin}").items():
                for att, timelines in doc.obj(atts, f"{where}.attachments.{skin}.{slot}"
                                              ).items():
                    at = f"{where}.attachments.{skin}.{slot}.{att}"
                    for kind, keys in doc.obj(timelines, at).items():
                        if kind == "deform":
                            found.append((skin, slot, att, keys, f"{at}.deform"))
                        else:
                            doc.warn(f"{at}.{kind}", f"{kind} timelines are not read")
        return [self._deform(*item, ends) for item in found]

    def _deform(self, skin: str, slot_name: str, att: str, keys_raw: object, where: str,
                ends: list[float]) -> DeformTrack:
        doc = self.doc
        slot = self.slot_index.get(slot_name)
        binding: MeshBinding | None = self.layer.bindings.get((skin, slot, att)) \
            if slot is not None else None
        if binding is None:
            raise doc.error(where, f"deform keys for {att!r} in slot {slot_name!r} of skin "
                            f"{skin!r}, which is no mesh of the skeleton")
        keys, times = self._keys(keys_raw, where, ends)
        inf = binding.influences
        length = 2 * (binding.count if inf is None else len(inf.vertex))
        doc.spend(len(keys) * length, where)
        flat = np.zeros((len(keys), length))
        for i, k in enumerate(keys):
            at = f"{where}[{i}]"
            if "vertices" not in k:
                continue
            v = doc.numbers(k["vertices"], f"{at}.vertices")
            offset = doc.int_(k, "offset", 0, at)
            if offset < 0 or offset + len(v) > length:
                raise doc.error(at, f"offset {offset} and {len(v)} values run past the "
                                f"mesh's {length} deform values")
            flat[i, offset:offset + len(v)] = v
        local = flat.reshape(len(keys), -1, 2)
        if inf is None:
            offsets = local @ binding.linear.T
        else:
            moved = np.einsum("nij,knj->kni", binding.linear, local)
            total = np.bincount(inf.vertex, inf.weight, minlength=binding.count)
            offsets = np.zeros((len(keys), binding.count, 2))
            np.add.at(offsets, (slice(None), inf.vertex), moved * inf.weight[:, None])
            offsets /= total[:, None]
            spread = np.linalg.norm(moved - offsets[:, inf.vertex], axis=-1)
            if spread.size and spread.max() > DISAGREEMENT:
                doc.warn(where, f"the influences of a weighted vertex move it by amounts up "
                         f"to {spread.max():.6g} units apart; bones keeps their weighted "
                         "mean")
        codes, handles, absolute = key_curves(doc, keys, where, 1)
        if times[0] > 0:  # the setup vertices until the first key
            times = np.insert(times, 0, 0.0)
            offsets = np.concatenate([np.zeros((1, *offsets.shape[1:])), offsets])
            codes = np.insert(codes, 0, STEP)
            handles = np.insert(handles, 0, 0.0, axis=0)
        # Deform curves run over the fraction 0..1 between two keys' offsets.
        curve = normalised(doc, times, np.arange(len(times), dtype=np.float64), codes,
                           _percent(handles[:, 0], absolute), absolute, where, split=False)
        names = curve.interpolation or "linear"
        try:
            return DeformTrack(slot, att, times, offsets, names, skin=skin,
                               bezier=curve.bezier if (curve.codes == BEZIER).any() else None)
        except ValueError as e:
            raise doc.error(where, str(e)) from None

    # ----------------------------------------------------------------- draw order, events
    def _draw_order(self, keys_raw: list[Any], where: str, ends: list[float]
                    ) -> DrawOrderTrack | None:
        if not keys_raw:
            return None
        doc = self.doc
        keys, times = self._keys(keys_raw, where, ends)
        count = len(self.layer.layer.slots)
        doc.spend(len(keys) * count, where)
        orders = np.empty((len(keys), count), dtype=np.int64)
        for i, k in enumerate(keys):
            orders[i] = self._order(doc.field_arr(k, "offsets", f"{where}[{i}]"), count,
                                    f"{where}[{i}].offsets")
        if times[0] > 0:  # the setup order until the first key
            times = np.insert(times, 0, 0.0)
            orders = np.vstack([np.arange(count), orders])
        return DrawOrderTrack(times, orders)

    def _order(self, offsets: list[Any], count: int, where: str) -> NDArray[np.int64]:
        """The slot drawn at each place: each listed slot moved by its offset from its setup
        place, the others filling the free places in setup order."""
        doc = self.doc
        order = np.full(count, -1, dtype=np.int64)
        moved = np.zeros(count, dtype=bool)
        for i, raw in enumerate(offsets):
            at = f"{where}[{i}]"
            entry = doc.obj(raw, at)
            name = doc.text(entry, "slot", None, at)
            if name not in self.slot_index:
                raise doc.error(f"{at}.slot", f"slot {name!r} is not a slot of the skeleton")
            slot = self.slot_index[name]
            place = slot + doc.int_(entry, "offset", 0, at)
            if moved[slot] or not 0 <= place < count or order[place] >= 0:
                raise doc.error(at, f"slot {name!r} moved to place {place}, which is taken, "
                                f"outside 0..{count - 1}, or the slot is listed twice")
            order[place] = slot
            moved[slot] = True
        order[order < 0] = np.flatnonzero(~moved)
        return order

    def _clip_events(self, keys_raw: list[Any], where: str, ends: list[float]
                     ) -> list[Event]:
        if not keys_raw:
            return []
        doc = self.doc
        keys, times = self._keys(keys_raw, where, ends, strict=False)
        out = []
        for i, (k, t) in enumerate(zip(keys, times.tolist(), strict=True)):
            at = f"{where}[{i}]"
            name = doc.text(k, "name", None, at)
            if name not in self.events:
                raise doc.error(f"{at}.name", f"event {name!r} is not one of the skeleton's "
                                "events")
            value = dict(self.events[name])
            for field, default in value.items():
                if field in k:
                    getter = {int: doc.int_, float: doc.num, str: doc.text}[type(default)]
                    value[field] = getter(k, field, default, at)
            out.append(Event(t, name, value))
        return out


def _percent(handles: NDArray[np.float64], absolute: bool) -> NDArray[np.float64]:
    """Deform handles: (cx, cy) with cy a fraction 0..1 of the way between two keys; as
    handles over the key index values (k to k + 1) that :func:`normalised` takes."""
    if not absolute:
        return handles
    out = handles.copy()
    k = np.arange(len(handles), dtype=np.float64)
    out[:, 1] += k
    out[:, 3] += k
    return out


def _missing(doc: Document, where: str, i: int, field: str) -> NDArray[np.float64]:
    raise doc.error(f"{where}[{i}]", f"the key has no {field!r} colour")


def _track(bone: str, channel: str, curve: Curves, values: NDArray[np.float64]) -> Track:
    if (curve.codes == BEZIER).any():
        return Track(bone, channel, curve.times, values, curve.interpolation,
                     bezier=curve.bezier)
    if len(curve.codes) and (curve.codes == curve.codes[0]).all():
        return Track(bone, channel, curve.times, values,
                     "step" if curve.codes[0] == STEP else "linear")
    return Track(bone, channel, curve.times, values, curve.interpolation or "linear")
