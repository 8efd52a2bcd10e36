"""bones' own format: versioned JSON holding everything bones knows, 2D or 3D, losslessly.

The schema is in ``docs/native-format.md``. In short: one JSON object with
``"format": "bones"`` and ``"version"``; the skeleton stores every array field of
:class:`bones.Skeleton` (every name of ``_ARRAY_FIELDS``, so fields added there survive
without a format change; the 2D ``rest_shear`` and ``inherit`` only where not at their
defaults), clips store their tracks with each segment's interpolation and
the Bézier controls and Hermite tangents where used, and their morph weight tracks
(``morph_tracks``), skins store every array, their morph targets (``morphs``, sparse as
:class:`bones.skin.Morphs` holds them) and their material (``material``, its texture images
once each in the document's ``images``: :mod:`bones.io.native.material`). Arrays are
``{"dtype", "shape", "data"}`` (JSON numbers, for small finite arrays) or
``{"dtype", "shape", "base64"}`` (little-endian bytes), so float64 values come back bit for
bit. A file of a newer version is refused with a clear error; an older one is migrated.
"""

from __future__ import annotations

import base64
import binascii
import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.anim import Clip, Track, WeightsTrack
from bones.errors import FormatError, excerpt
from bones.io.asset import Asset
from bones.io.files import json_loads, write_text_atomic
from bones.io.native import physics
from bones.io.native import slots as native_slots
from bones.io.native.material import ImageTable, material, material_json, read_images
from bones.skeleton import skeleton as skeleton_module
from bones.skeleton.skeleton import Skeleton
from bones.skin import Morphs, Skin

FORMAT = "bones"
VERSION = 2
#: Arrays up to this many elements, all finite, are written as JSON numbers.
INLINE_LIMIT = 64
_DTYPES = {"float64": "<f8", "float32": "<f4", "int64": "<i8", "int32": "<i4",
           "uint8": "|u1", "bool": "|b1"}
_SKIN_ARRAYS = ("positions", "bone_ids", "weights", "inverse_bind", "normals", "triangles",
                "uv", "colors", "texture")
#: The arrays of a skin's ``morphs`` object (the first four required) and their dtypes.
_MORPH_ARRAYS = {"offsets": "int64", "indices": "int64", "positions": "float64",
                 "weights": "float64", "normals": "float64", "tangents": "float64"}


# ------------------------------------------------------------------------------- arrays
def encode_array(a: Any) -> dict[str, Any]:
    """An array as JSON: small finite ones as numbers, others as base64 bytes."""
    arr = np.asarray(a)
    name = arr.dtype.name
    if name not in _DTYPES:
        raise ValueError(f"cannot store arrays of dtype {name}")
    out: dict[str, Any] = {"dtype": name, "shape": list(arr.shape)}
    if arr.size <= INLINE_LIMIT and (arr.dtype.kind != "f" or np.all(np.isfinite(arr))):
        out["data"] = arr.ravel().tolist()
    else:
        out["base64"] = base64.b64encode(
            np.ascontiguousarray(arr, dtype=_DTYPES[name]).tobytes()).decode("ascii")
    return out


#: The most axes an array may have (NumPy's own limit is 64; bones' arrays have up to 4).
MAX_AXES = 8


def _number(v: Any, whole: bool) -> bool:
    """Whether a JSON value is a number (an integral one where `whole`)."""
    if isinstance(v, int):
        return True
    return isinstance(v, float) and (not whole or (math.isfinite(v) and v.is_integer()))


def _base64_size(text: str) -> int | None:
    """The byte count that base64 `text` decodes to, or None if its length cannot be base64."""
    if len(text) % 4:
        return None
    return len(text) // 4 * 3 - (len(text) - len(text.rstrip("=")) if text else 0)


class _Decoder:
    """Turns the JSON values of one document into arrays and checked fields, every error a
    FormatError naming the file and the value's JSON path."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def error(self, where: str, message: str) -> FormatError:
        return FormatError(f"{where}: {message}", self.path)

    def array(self, obj: Any, where: str, want: str | None = None) -> NDArray:
        """The array an array object stores; `want` (a dtype name) is the dtype the caller
        needs: integers must fit it exactly, and a float array cannot stand for integers."""
        if not isinstance(obj, dict) or not isinstance(obj.get("dtype"), str) \
                or obj["dtype"] not in _DTYPES:
            raise self.error(where, f"expected an array object with dtype one of "
                             f"{sorted(_DTYPES)}, got {excerpt(obj)}")
        shape = obj.get("shape")
        if not isinstance(shape, list) or len(shape) > MAX_AXES or not all(
                isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
            raise self.error(where, f"shape must be a list of at most {MAX_AXES} sizes, got "
                             f"{excerpt(shape)}")
        dtype = np.dtype(_DTYPES[obj["dtype"]])
        count = math.prod(shape)  # exact: a huge declared shape cannot wrap around
        if "base64" in obj:
            arr = self._base64(obj["base64"], shape, count, dtype, where)
        else:
            arr = self._numbers(obj.get("data"), shape, count, dtype, where)
        return arr if want is None else self._as(arr, want, where)

    def _base64(self, text: Any, shape: list[int], count: int, dtype: np.dtype, where: str
                ) -> NDArray:
        need = count * dtype.itemsize
        size = _base64_size(text) if isinstance(text, str) else None
        if size is None:
            raise self.error(where, "base64 must be a string of base64 text")
        if size != need:  # checked before decoding: a claimed shape allocates nothing
            raise self.error(where, f"shape {shape} needs {need} bytes, the data has {size}")
        try:
            raw = base64.b64decode(text, validate=True)
        except (binascii.Error, ValueError):
            raise self.error(where, "base64 data does not decode") from None
        if len(raw) != need:
            raise self.error(where, f"shape {shape} needs {need} bytes, the data has "
                             f"{len(raw)}")
        return np.frombuffer(raw, dtype=dtype).reshape(shape).astype(dtype.newbyteorder("="))

    def _numbers(self, data: Any, shape: list[int], count: int, dtype: np.dtype, where: str
                 ) -> NDArray:
        whole = dtype.kind in "iub"
        if not isinstance(data, list) or len(data) != count or not all(
                _number(v, whole) for v in data):
            what = "integers" if whole else "numbers"
            raise self.error(where, f"data must be {count} {what} for shape {shape}")
        try:
            if whole:
                ints = np.array(data, dtype=np.int64)
                return self._as(ints, dtype.name, where, stored=_name_of(dtype)).reshape(shape)
            return np.array(data, dtype=dtype).reshape(shape)
        except OverflowError:
            raise self.error(where, f"data holds a value out of the range of "
                             f"{_name_of(dtype)}") from None

    def _as(self, arr: NDArray, want: str, where: str, stored: str | None = None) -> NDArray:
        """`arr` as dtype `want`, refusing what would change: integers out of its range, or
        floats where it holds integers."""
        target = np.dtype(_DTYPES[want])
        if target.kind in "iub":
            if arr.dtype.kind not in "iub":
                raise self.error(where, f"expected integers ({want}), got {arr.dtype.name}")
            if arr.size and target.kind != "b":
                info = np.iinfo(target)
                low, high = int(arr.min()), int(arr.max())
                if low < info.min or high > info.max:
                    raise self.error(where, f"data holds a value out of the range of "
                                     f"{stored or want} ({low if low < info.min else high})")
            elif arr.size and not np.isin(arr, (0, 1)).all():
                raise self.error(where, "data holds a value out of the range of bool")
        elif arr.dtype.kind not in "iuf":
            raise self.error(where, f"expected numbers ({want}), got {arr.dtype.name}")
        return arr.astype(target.newbyteorder("="), copy=False)

    def field(self, obj: Any, key: str, kind: type | tuple[type, ...], where: str) -> Any:
        if not isinstance(obj, dict) or key not in obj:
            raise self.error(where, f"missing {key!r}")
        return self.typed(obj[key], key, kind, where)

    def optional(self, obj: dict[str, Any], key: str, kind: type | tuple[type, ...],
                 where: str, default: Any) -> Any:
        """`obj[key]` checked as `field` does, or `default` where it is missing or null."""
        value = obj.get(key)
        return default if value is None else self.typed(value, key, kind, where)

    def typed(self, value: Any, key: str, kind: type | tuple[type, ...], where: str) -> Any:
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            raise self.error(where, f"{key!r} has the wrong type ({type(value).__name__})")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.error(where, f"{key!r} must be a finite number, got {value}")
        return value

    def strings(self, obj: Any, key: str, where: str) -> list[str]:
        """The list of strings under `key` (required)."""
        value = self.field(obj, key, list, where)
        bad = next((i for i, v in enumerate(value) if not isinstance(v, str)), None)
        if bad is not None:
            raise self.error(f"{where}.{key}[{bad}]", f"expected a string, got "
                             f"{excerpt(value[bad])}")
        return value

    def items(self, obj: dict[str, Any], key: str, where: str) -> list[Any]:
        """The list under an optional `key` ([] when missing or null)."""
        value = obj.get(key)
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.error(where, f"{key!r} must be a list, got {type(value).__name__}")
        return value


def _name_of(dtype: np.dtype) -> str:
    return next(name for name, code in _DTYPES.items() if np.dtype(code) == dtype)


def _listed(value: Any) -> list[Any]:
    """`value` if it is a list, else [] (a migration leaves other values to the reader)."""
    return value if isinstance(value, list) else []


# ------------------------------------------------------------------------------- encode
def _skeleton_json(s: Skeleton) -> dict[str, Any]:
    """Every array field, and the 2D shear and inherit arrays where they are not at their
    defaults (so files without them, and their outputs, stay as they were)."""
    defaulted = skeleton_module.DEFAULTED_FIELDS
    fields = [*skeleton_module._ARRAY_FIELDS,
              *(f for f, default in defaulted.items() if np.any(getattr(s, f) != default))]
    return {"dim": s.dim, "names": list(s.names),
            "arrays": {f: encode_array(getattr(s, f)) for f in fields}}


def _track_json(clip: Clip, i: int, t: Track) -> dict[str, Any]:
    out: dict[str, Any] = {"bone": clip.skeleton.names[int(clip.bone_ids[i])],
                           "channel": t.channel, "times": encode_array(t.times),
                           "values": encode_array(t.values),
                           "interpolation": list(t.interpolation)}
    if "bezier" in t.interpolation:
        out["bezier"] = encode_array(t.bezier)
    if "hermite" in t.interpolation:
        out["in_tangents"] = encode_array(t.in_tangents)
        out["out_tangents"] = encode_array(t.out_tangents)
    if t.shortest:
        out["shortest"] = True
    if t.rotation != "slerp":
        out["rotation"] = t.rotation
    return out


def _weights_track_json(t: WeightsTrack) -> dict[str, Any]:
    out: dict[str, Any] = {"mesh": t.mesh, "times": encode_array(t.times),
                           "values": encode_array(t.values), "interpolation": t.interpolation}
    if t.in_tangents is not None:
        out["in_tangents"] = encode_array(t.in_tangents)
        out["out_tangents"] = encode_array(t.out_tangents)
    return out


def _clip_json(clip: Clip) -> dict[str, Any]:
    out = {"name": clip.name, "duration": clip.duration, "wrap": clip.wrap,
           "events": [{"time": e.time, "name": e.name, "value": e.value}
                      for e in clip.events],
           "tracks": [_track_json(clip, i, t) for i, t in enumerate(clip.tracks)]}
    if clip.morph_tracks:
        out["morph_tracks"] = [_weights_track_json(t) for t in clip.morph_tracks]
    return out


def _morphs_json(m: Morphs) -> dict[str, Any]:
    out: dict[str, Any] = {"names": list(m.names), "mesh": m.mesh}
    for f in _MORPH_ARRAYS:
        value = getattr(m, f)
        if value is not None:
            out[f] = encode_array(value)
    return out


def _skin_json(skin: Skin, images: ImageTable) -> dict[str, Any]:
    out: dict[str, Any] = {"name": skin.name}
    for f in _SKIN_ARRAYS:
        value = getattr(skin, f)
        if value is not None:
            out[f] = encode_array(value)
    if skin.morphs is not None:
        out["morphs"] = _morphs_json(skin.morphs)
    if skin.material is not None:
        out["material"] = material_json(skin.material, images)
    return out


def jsonable(value: Any) -> Any:
    """Extras as plain JSON: dataclasses as objects, arrays and tuples as lists."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def json_extras(extras: dict[str, Any], skip: tuple[str, ...] = ()
                ) -> tuple[dict[str, Any], list[str]]:
    """An asset's extras (but the keys in `skip`) as strict JSON (no NaN or infinity), and
    notes naming those that cannot be stored so."""
    out: dict[str, Any] = {}
    notes = []
    for key, value in extras.items():
        if key in skip:
            continue
        plain = jsonable(value)
        try:
            json.dumps(plain, allow_nan=False)
            out[str(key)] = plain
        except (TypeError, ValueError):
            notes.append(f"{key}-specific extras could not be stored as JSON; not kept")
    return out, notes


def document(asset: Asset) -> tuple[dict[str, Any], list[str]]:
    """The JSON document of an asset, and notes on what it could not hold."""
    extras, notes = json_extras(asset.extras)
    for clip in asset.clips.values():
        for e in clip.events:
            try:
                json.dumps(e.value, allow_nan=False)
            except (TypeError, ValueError) as err:
                raise ValueError(f"clip {clip.name!r} event {e.name!r}: its value cannot be "
                                 f"stored as JSON ({err})") from None
    images = ImageTable()
    doc = {"format": FORMAT, "version": VERSION, "skeleton": _skeleton_json(asset.skeleton),
           "clips": [_clip_json(c) for c in asset.clips.values()],
           "skins": [_skin_json(s, images) for s in asset.skins], "extras": extras}
    if images.images:
        doc["images"] = [encode_array(a) for a in images.images]
    native_slots.write_into(doc, asset, notes)
    return doc, notes


def write(asset: Asset, path: Path) -> list[str]:
    doc, notes = document(asset)
    write_text_atomic(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return notes


# ------------------------------------------------------------------------------- migrate
def _typed(d: _Decoder, value: Any, dtype: str, where: str, null: float = np.nan
           ) -> dict[str, Any]:
    """A version 1 plain (nested) JSON list as a version 2 array object of `dtype`, ``null``
    standing for `null`; its numbers are checked when the array object is decoded."""
    try:
        arr = np.array(value, dtype=object)
    except (TypeError, ValueError):  # ragged, or nested beyond NumPy's axes
        raise d.error(where, f"expected a list of numbers of dtype {dtype}") from None
    if arr.ndim > MAX_AXES or any(isinstance(v, (list, dict)) for v in arr.flat):
        raise d.error(where, f"expected a list of numbers of dtype {dtype}")
    data = [null if v is None else v for v in arr.ravel().tolist()]
    return {"dtype": dtype, "shape": list(arr.shape), "data": data}


_SKELETON_DTYPES = {"parents": "int64", "flags": "uint8", "limit_kind": "uint8",
                    "inherit": "uint8"}
_SKIN_DTYPES = {"bone_ids": "int64", "triangles": "int64", "texture": "uint8"}


def _migrate_1(doc: dict[str, Any], d: _Decoder) -> dict[str, Any]:
    """Version 1 kept arrays as plain nested JSON lists (``null`` for an unlimited angle)
    directly in the skeleton, track and skin objects; version 2 wraps them in typed array
    objects and gathers the skeleton's under ``"arrays"``."""
    s = doc.get("skeleton")
    if isinstance(s, dict):
        nulls = {"min_angle": -np.inf, "max_angle": np.inf}
        s["arrays"] = {f: _typed(d, s.pop(f), _SKELETON_DTYPES.get(f, "float64"),
                                 f"skeleton.{f}", nulls.get(f, np.nan))
                       for f in skeleton_module._ARRAY_FIELDS if f in s}
    for k, clip in enumerate(_listed(doc.get("clips"))):
        tracks = clip.get("tracks") if isinstance(clip, dict) else None
        for i, t in enumerate(_listed(tracks)):
            for f in ("times", "values", "bezier", "in_tangents", "out_tangents"):
                if isinstance(t, dict) and f in t:
                    t[f] = _typed(d, t[f], "float64", f"clips[{k}].tracks[{i}].{f}")
    for k, skin in enumerate(_listed(doc.get("skins"))):
        for f in _SKIN_ARRAYS:
            if isinstance(skin, dict) and skin.get(f) is not None:
                skin[f] = _typed(d, skin[f], _SKIN_DTYPES.get(f, "float64"), f"skins[{k}].{f}")
    doc["version"] = 2
    return doc


#: version -> the function that turns a document of that version into the next one.
MIGRATIONS: dict[int, Callable[[dict[str, Any], _Decoder], dict[str, Any]]] = {1: _migrate_1}


# ------------------------------------------------------------------------------- decode
def _skeleton(d: _Decoder, obj: Any) -> Skeleton:
    where = "skeleton"
    dim = d.field(obj, "dim", int, where)
    names = d.strings(obj, "names", where)
    arrays = d.field(obj, "arrays", dict, where)
    known = {*skeleton_module._ARRAY_FIELDS, *skeleton_module.DEFAULTED_FIELDS}
    unknown = set(arrays) - known
    if unknown:
        raise d.error(where, f"unknown skeleton array(s) {excerpt(sorted(unknown))}; this "
                      f"bones knows {sorted(known)}")
    fields = {k: d.array(v, f"skeleton.arrays.{k}", _SKELETON_DTYPES.get(k, "float64"))
              for k, v in arrays.items()}
    if "parents" not in fields:
        raise d.error(where, "missing arrays.parents")
    parents = fields.pop("parents")
    try:
        return Skeleton(names, parents, dim=dim, **fields)
    except (ValueError, TypeError) as e:
        raise d.error(where, str(e)) from None


def _track(d: _Decoder, t: Any, tw: str) -> Track:
    if not isinstance(t, dict):
        raise d.error(tw, f"expected a track object, got {excerpt(t)}")
    kwargs: dict[str, Any] = {f: d.array(t[f], f"{tw}.{f}", "float64")
                              for f in ("bezier", "in_tangents", "out_tangents") if f in t}
    interp = d.strings(t, "interpolation", tw)
    bone, channel = d.field(t, "bone", str, tw), d.field(t, "channel", str, tw)
    times = d.array(d.field(t, "times", dict, tw), f"{tw}.times", "float64")
    values = d.array(d.field(t, "values", dict, tw), f"{tw}.values", "float64")
    shortest = d.optional(t, "shortest", bool, tw, False)
    rotation = d.optional(t, "rotation", str, tw, "slerp")
    try:
        return Track(bone, channel, times, values, interp if interp else "linear",
                     shortest=shortest, rotation=rotation, **kwargs)
    except (ValueError, TypeError) as e:
        raise d.error(tw, str(e)) from None


def _weights_track(d: _Decoder, t: Any, tw: str) -> WeightsTrack:
    if not isinstance(t, dict):
        raise d.error(tw, f"expected a weights track object, got {excerpt(t)}")
    arrays = {f: d.array(d.field(t, f, dict, tw), f"{tw}.{f}", "float64")
              for f in ("times", "values")}
    tangents = {f: d.array(t[f], f"{tw}.{f}", "float64")
                for f in ("in_tangents", "out_tangents") if t.get(f) is not None}
    try:
        return WeightsTrack(d.field(t, "mesh", str, tw), arrays["times"], arrays["values"],
                            d.field(t, "interpolation", str, tw), **tangents)
    except (ValueError, TypeError) as e:
        raise d.error(tw, str(e)) from None


def _clip(d: _Decoder, obj: Any, k: int, skeleton: Skeleton) -> Clip:
    where = f"clips[{k}]"
    name = d.field(obj, "name", str, where)
    morph_tracks = [_weights_track(d, t, f"{where}.morph_tracks[{i}]")
                    for i, t in enumerate(d.items(obj, "morph_tracks", where))]
    tracks = [_track(d, t, f"{where}.tracks[{i}]")
              for i, t in enumerate(d.field(obj, "tracks", list, where))]
    events = [(d.field(e, "time", (int, float), f"{where}.events[{j}]"),
               d.field(e, "name", str, f"{where}.events[{j}]"), e.get("value"))
              for j, e in enumerate(d.items(obj, "events", where))]
    duration = d.field(obj, "duration", (int, float), where)
    wrap = d.optional(obj, "wrap", str, where, "clamp")
    try:
        return Clip(name, skeleton, tracks, duration=duration, events=events, wrap=wrap,
                    morph_tracks=morph_tracks)
    except (ValueError, TypeError, OverflowError) as e:
        raise d.error(where, str(e)) from None


def _skin(d: _Decoder, obj: Any, k: int, images: list[NDArray[np.uint8]]) -> Skin:
    where = f"skins[{k}]"
    if not isinstance(obj, dict):
        raise d.error(where, "expected an object")
    arrays = {f: d.array(obj[f], f"{where}.{f}", _SKIN_DTYPES.get(f, "float64"))
              for f in _SKIN_ARRAYS if obj.get(f) is not None}
    missing = [f for f in _SKIN_ARRAYS[:4] if f not in arrays]
    if missing:
        raise d.error(where, f"missing {missing[0]!r}")
    name = d.optional(obj, "name", str, where, "")
    if obj.get("morphs") is not None:
        if arrays["positions"].ndim != 2:
            raise d.error(f"{where}.positions", "expected an array of shape (V, D), got "
                          f"shape {list(arrays['positions'].shape)}")
        arrays["morphs"] = _morphs(d, obj["morphs"], f"{where}.morphs",
                               len(arrays["positions"]))
    if obj.get("material") is not None:
        arrays["material"] = material(d, obj["material"], f"{where}.material", images)
    try:
        return Skin(arrays.pop("positions"), arrays.pop("bone_ids"), arrays.pop("weights"),
                    arrays.pop("inverse_bind"), name=name, **arrays)
    except (ValueError, TypeError) as e:
        raise d.error(where, str(e)) from None


def _morphs(d: _Decoder, obj: Any, where: str, vertex_count: int) -> Morphs:
    if not isinstance(obj, dict):
        raise d.error(where, "expected an object")
    arrays = {f: d.array(obj[f], f"{where}.{f}", dtype) for f, dtype in _MORPH_ARRAYS.items()
              if obj.get(f) is not None}
    missing = [f for f in tuple(_MORPH_ARRAYS)[:4] if f not in arrays]
    if missing:
        raise d.error(where, f"missing {missing[0]!r}")
    names = d.strings(obj, "names", where)
    mesh = d.optional(obj, "mesh", str, where, "")
    try:
        return Morphs(vertex_count, arrays.pop("offsets"), arrays.pop("indices"),
                      arrays.pop("positions"), names=names, mesh=mesh, **arrays)
    except (ValueError, TypeError) as e:
        raise d.error(where, str(e)) from None


def read(path: Path, strict: bool) -> Asset:
    """A bones JSON file as an Asset (migrating an older version). Anything that does not
    follow the schema is a FormatError naming the file and the value's JSON path."""
    d = _Decoder(path)
    try:
        doc = json_loads(path.read_bytes(), path)
    except FormatError as e:
        raise FormatError(f"not bones JSON ({e.message})", path, e.line, e.column) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise FormatError(f"not a bones file: expected \"format\": \"{FORMAT}\"", path)
    version = doc.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise FormatError(f"version must be an integer >= 1, got {excerpt(version)}", path)
    if version > VERSION:
        raise FormatError(f"written by a newer bones (format version {excerpt(version)}); "
                          f"this one reads versions up to {VERSION}: upgrade bones to read it",
                          path)
    while version < VERSION:
        doc = MIGRATIONS[version](doc, d)
        version = doc["version"]
    skeleton = _skeleton(d, doc.get("skeleton"))
    clips: dict[str, Clip] = {}
    for k, c in enumerate(d.items(doc, "clips", "document")):
        clip = _clip(d, c, k, skeleton)
        if clip.name in clips:
            raise d.error(f"clips[{k}]", f"a second clip named {excerpt(clip.name)}")
        clips[clip.name] = clip
    images = read_images(d, doc)
    skins = [_skin(d, s, k, images) for k, s in enumerate(d.items(doc, "skins", "document"))]
    extras = doc.get("extras") or {}
    if not isinstance(extras, dict):
        raise d.error("extras", "expected an object")
    physics.check_extras(extras, path)
    return native_slots.attach(d, doc, Asset(skeleton, clips, skins, source=str(path),
                                             format="native", extras=extras))
