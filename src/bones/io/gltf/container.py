"""The glTF container: GLB chunks, the JSON document and the shape of its objects.

The JSON is parsed by hand (:func:`bones.io.files.json_loads`: depth-bounded, a byte-order
mark skipped) rather than through pygltflib's dataclasses, which cost milliseconds on a small
file and seconds on one with thousands of objects, and accept values of any type, which the
reader checks itself. Every list and nested object the reader walks is checked to be a list
or an object here, before anything reads it.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

from bones.errors import FormatError
from bones.io.files import json_loads

#: GLB chunk types: the JSON document and the binary buffer.
GLB_JSON, GLB_BIN = 0x4E4F534A, 0x004E4942

#: Required extensions that change how geometry is stored and that bones cannot read.
#: Compressed geometry (Draco, meshopt) is read by :mod:`bones.io.gltf.compressed`; other
#: required extensions (materials, lights...) do not touch what bones reads.
GEOMETRY_EXTENSIONS = ("KHR_mesh_quantization",)

#: The top-level lists of objects bones reads.
_LISTS = ("nodes", "scenes", "skins", "meshes", "accessors", "bufferViews", "buffers",
          "animations", "materials", "textures", "images")

#: (top-level list, field, "object" | "objects" | "list") of the nested values bones reads.
_NESTED = (("nodes", "children", "list"), ("nodes", "weights", "list"),
           ("scenes", "nodes", "list"), ("skins", "joints", "list"),
           ("meshes", "primitives", "objects"), ("meshes", "weights", "list"),
           ("animations", "samplers", "objects"), ("animations", "channels", "objects"),
           ("materials", "pbrMetallicRoughness", "object"), ("accessors", "sparse", "object"))
#: The same one level deeper: (field above, field, kind).
_DEEPER = (("primitives", "attributes", "object"), ("primitives", "targets", "list"),
           ("channels", "target", "object"),
           ("pbrMetallicRoughness", "baseColorTexture", "object"),
           ("sparse", "indices", "object"), ("sparse", "values", "object"))
_WHAT = {"object": "an object", "objects": "a list of objects", "list": "a list"}


class JsonView:
    """Attribute access to a glTF JSON object by its keys (pygltflib's field names); a
    missing key reads as None. Made by the JSON parser itself for every object of the
    document (:func:`view`), innermost first, so nested objects are views too, in lists as
    well; the keys and values are :func:`fields`."""

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return None


#: The glTF properties the reader reads: None at class level, so that one missing from an
#: object reads as None without a call of ``__getattr__``.
_READ = ("accessors", "animations", "asset", "attributes", "baseColorTexture", "buffer",
         "bufferView", "bufferViews", "buffers", "byteLength", "byteOffset", "byteStride",
         "channels", "children", "componentType", "count", "extensions", "extensionsRequired",
         "extras", "images", "index", "indices", "input", "interpolation",
         "inverseBindMatrices", "joints", "material", "materials", "matrix", "mesh", "meshes",
         "mimeType", "mode", "name", "node", "nodes", "normalized", "output", "path",
         "pbrMetallicRoughness", "primitives", "rotation", "sampler", "samplers", "scale",
         "scene", "scenes", "skeleton", "skin", "skins", "source", "sparse", "target",
         "targets", "textures", "translation", "type", "uri", "values", "version", "weights")
for _name in _READ:
    setattr(JsonView, _name, None)
del _name


def view(d: dict) -> JsonView:
    """The JSON object `d` (whose own objects are views already) as a view of the same
    dict: the parser's object hook."""
    out = JsonView()
    out.__dict__ = d
    return out


def fields(view: JsonView) -> dict[str, Any]:
    """A JSON object's keys and values (nested objects as views)."""
    return vars(view)


def plain(v: Any) -> Any:
    """JSON views back to plain dicts and lists."""
    if isinstance(v, JsonView):
        return {k: plain(x) for k, x in fields(v).items()}
    if isinstance(v, list):
        return [plain(x) for x in v]
    return v


def glb_chunks(path: Path, data: bytes) -> tuple[memoryview, memoryview | None]:
    """The JSON and BIN chunks of a GLB file (views, no copies), checked against the header's
    lengths. A GLB without binary data has no BIN chunk (None)."""
    if len(data) < 20:
        raise FormatError(f"GLB header needs 20 bytes, the file has {len(data)}", path)
    version, length = struct.unpack_from("<II", data, 4)
    if version != 2:
        raise FormatError(f"GLB version must be 2, got {version}", path)
    if length > len(data):
        raise FormatError(f"GLB header says {length} bytes, the file has {len(data)} "
                          "(truncated?)", path)
    whole = memoryview(data)
    chunks: list[tuple[int, memoryview]] = []
    pos = 12
    while pos + 8 <= length:
        size, kind = struct.unpack_from("<II", data, pos)
        if pos + 8 + size > length:
            raise FormatError(f"GLB chunk {len(chunks)} at byte {pos} says {size} bytes, "
                              f"only {length - pos - 8} remain", path)
        chunks.append((kind, whole[pos + 8: pos + 8 + size]))
        pos += 8 + size
    if not chunks or chunks[0][0] != GLB_JSON:
        raise FormatError("GLB: the first chunk must be JSON", path)
    blob = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == GLB_BIN else None
    return chunks[0][1], blob


def glb_bytes(text: str, blob: bytes) -> bytes:
    """A GLB file of a JSON document and its binary buffer: each chunk padded to 4 bytes
    (the JSON with spaces, the buffer with zeros), and no BIN chunk when `blob` is empty."""
    chunks = []
    for kind, data, pad in ((GLB_JSON, text.encode("utf-8"), b" "), (GLB_BIN, blob, b"\0")):
        if data:
            data += pad * (-len(data) % 4)
            chunks.append(struct.pack("<II", len(data), kind) + data)
    body = b"".join(chunks)
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def load_container(path: Path, data: bytes) -> tuple[JsonView, memoryview | None]:
    """The glTF JSON (as a :class:`JsonView`) and the GLB binary chunk (None for .gltf),
    with the document's version, lists, nesting and required extensions checked."""
    text, blob = glb_chunks(path, data) if data[:4] == b"glTF" else (data, None)
    gltf = json_loads(bytes(text), path, object_hook=view)
    if not isinstance(gltf, JsonView):
        raise FormatError("the glTF JSON must be an object", path)
    asset = gltf.asset
    version = asset.version if isinstance(asset, JsonView) else None
    if not isinstance(version, str) or not version.startswith("2."):
        raise FormatError(f"asset.version must be '2.x', got {version!r}"[:200], path)
    for name in _LISTS:
        items = getattr(gltf, name)
        if items is not None and (not isinstance(items, list)
                                  or not all(isinstance(x, JsonView) for x in items)):
            raise FormatError(f"{name} must be a list of objects", path)
    _check_nesting(gltf, path)
    required = gltf.extensionsRequired or []
    if not isinstance(required, list):
        raise FormatError("extensionsRequired must be a list", path)
    geometry = sorted(str(e) for e in required if e in GEOMETRY_EXTENSIONS)
    if geometry:
        raise FormatError(f"the file requires {', '.join(geometry)}, which bones cannot "
                          "decode (its meshes are quantised)", path)
    return gltf, blob


def _kind_ok(value: Any, kind: str) -> bool:
    if value is None:
        return True
    if kind == "object":
        return isinstance(value, JsonView)
    if kind == "objects":
        return isinstance(value, list) and all(isinstance(v, JsonView) for v in value)
    return isinstance(value, list)


#: The fields of :data:`_DEEPER` by the field above them.
_DEEPER_UNDER: dict[str, list[tuple[str, str]]] = {}
for _above, _key, _kind in _DEEPER:
    _DEEPER_UNDER.setdefault(_above, []).append((_key, _kind))
del _above, _key, _kind


def _check_nesting(gltf: JsonView, path: Path) -> None:
    """Objects where objects belong and lists where lists do, before anything reads them:
    every field of :data:`_NESTED`, then every field of :data:`_DEEPER`."""
    # vars(...).get: the keys as getattr reads them, without the class-level defaults
    # (load_container checked that these lists hold objects).
    above: list[tuple[str, int, str, Any]] = []   # (list, index, field, value) with fields below
    top_level = vars(gltf)
    for top, key, kind in _NESTED:
        for i, item in enumerate(top_level.get(top) or ()):
            value = vars(item).get(key)
            if value is None:
                continue
            if not _kind_ok(value, kind):
                raise FormatError(f"{top[:-1]} {i}: {key} must be {_WHAT[kind]}", path)
            if key in _DEEPER_UNDER:
                above.append((top, i, key, value))
    for top, i, key, value in above:
        for item in value if isinstance(value, list) else (value,):
            if isinstance(item, JsonView):
                for field, kind in _DEEPER_UNDER[key]:
                    if not _kind_ok(vars(item).get(field), kind):
                        raise FormatError(f"{top[:-1]} {i} {key}: {field} must be "
                                          f"{_WHAT[kind]}", path)
