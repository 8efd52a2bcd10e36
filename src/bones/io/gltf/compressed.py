"""Compressed glTF geometry: ``KHR_draco_mesh_compression`` primitives through DracoPy, and
``EXT_meshopt_compression`` / ``KHR_meshopt_compression`` buffer views through the
``meshopt`` package, each imported only when a file needs it.

:class:`bones.io.gltf.data.BinaryData` calls in here from two places: a buffer view with a
meshopt extension is decoded when the view is first read (:func:`meshopt_view`), and an
accessor without a bufferView that a Draco primitive names is taken from that primitive's
decoded mesh (:func:`draco_accessor`; the primitive is decoded once for all its accessors).
Where the decoder is not installed, a view or accessor that also has uncompressed fallback
data is read from that; otherwise a FormatError names the extension and
``pip install "bones[compressed]"``.

The file is untrusted: the sizes the file declares (accessor counts, the meshopt ``count`` ×
``byteStride``) are checked against the reader's memory budget before anything is decoded,
meshopt decodes exactly the declared size, and a Draco mesh whose decoded counts or widths
differ from its accessors' is refused. Every failure is a FormatError naming the file, the
mesh and primitive (or the accessor and buffer view) and what was expected.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from bones.io.gltf.data import BinaryData

DRACO = "KHR_draco_mesh_compression"
#: The meshopt extensions: the vendor one and its Khronos successor (same bitstream, also
#: version 1 of the attribute codec and the COLOR filter).
MESHOPT = ("EXT_meshopt_compression", "KHR_meshopt_compression")
#: The decoder package of each extension, as ``import`` names it.
PACKAGES = {DRACO: "DracoPy", MESHOPT[0]: "meshopt", MESHOPT[1]: "meshopt"}
INSTALL = 'pip install "bones[compressed]"'

_MODES = ("ATTRIBUTES", "TRIANGLES", "INDICES")
_FILTERS = {MESHOPT[0]: ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL"),
            MESHOPT[1]: ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL", "COLOR")}


def decoder(extension: str, data: BinaryData, where: str) -> Any:
    """The decoder module of `extension`, imported now; a FormatError naming the extension,
    the place and the install command where it is missing."""
    package = PACKAGES[extension]
    try:
        return importlib.import_module(package)
    except ImportError:
        raise data.error(f"{where}: the file compresses its data with {extension}, which "
                         f"needs the {package} package: {INSTALL}") from None


def _available(extension: str) -> bool:
    try:
        importlib.import_module(PACKAGES[extension])
    except ImportError:
        return False
    return True


def _extension(obj: Any, names: tuple[str, ...]) -> tuple[str, Any] | None:
    """(name, object) of the first of the extensions `names` on a glTF object, or None."""
    found = obj.extensions
    if found is None:
        return None
    from bones.io.gltf.container import JsonView, fields

    if not isinstance(found, JsonView):
        return None
    present = fields(found)
    for name in names:
        if name in present:
            return name, present[name]
    return None


def _required(data: BinaryData, extension: str) -> bool:
    required = data.gltf.extensionsRequired
    return isinstance(required, list) and extension in required


# ------------------------------------------------------------------------------ meshopt
def meshopt_view(data: BinaryData, i: int, view: Any, where: str) -> bytes | None:
    """Buffer view `i`'s bytes decoded from its meshopt extension (`view.byteLength` of
    them), or None where it has none (or where the decoder is missing and the view has
    uncompressed data to fall back on: the extension is not required and its buffer is
    not marked as a fallback)."""
    found = _extension(view, MESHOPT)
    if found is None:
        return None
    name, ext = found
    here = f"{where}: bufferView {i} {name}"
    from bones.io.gltf.container import JsonView

    if not isinstance(ext, JsonView):
        raise data.error(f"{here} must be an object")
    if not _available(name) and not _required(data, name) and not _is_fallback(data, view):
        return None
    count, stride, mode, filt = ext.count, ext.byteStride, ext.mode, ext.filter or "NONE"
    for field, value in (("count", count), ("byteStride", stride)):
        if type(value) is not int or value < 1:
            raise data.error(f"{here}: {field} must be an integer >= 1, got {value!r}"[:300])
    if mode not in _MODES:
        raise data.error(f"{here}: mode must be one of {', '.join(_MODES)}, got "
                         f"{mode!r}"[:300])
    if filt not in _FILTERS[name]:
        raise data.error(f"{here}: filter must be one of {', '.join(_FILTERS[name])}, got "
                         f"{filt!r}"[:300])
    if mode == "ATTRIBUTES" and (stride % 4 or stride > 256):
        raise data.error(f"{here}: byteStride of ATTRIBUTES must be a multiple of 4 up to "
                         f"256, got {stride}")
    if mode != "ATTRIBUTES" and (stride not in (2, 4) or filt != "NONE"):
        raise data.error(f"{here}: {mode} needs byteStride 2 or 4 and no filter, got "
                         f"{stride} and {filt}")
    if mode == "TRIANGLES" and count % 3:
        raise data.error(f"{here}: TRIANGLES count {count} is not a multiple of 3")
    if view.byteStride is not None and view.byteStride != stride:
        raise data.error(f"{here}: byteStride {stride} differs from the bufferView's "
                         f"{view.byteStride!r}"[:300])
    size = count * stride
    if view.byteLength != size:
        raise data.error(f"{here}: count {count} × byteStride {stride} = {size} bytes, but "
                         f"the bufferView's byteLength is {view.byteLength!r}"[:300])
    data.affordable(size, here)
    source = _compressed_bytes(data, ext, here)
    module = decoder(name, data, here)
    try:
        out = module.decode_gltf_buffer(bytes(source), count, stride, mode,
                                        None if filt == "NONE" else filt)
    except (ValueError, RuntimeError) as e:
        raise data.error(f"{here}: the compressed data does not decode ({e})"[:300]) from None
    out = np.ascontiguousarray(out)
    if out.nbytes != size:
        raise data.error(f"{here}: decoded {out.nbytes} bytes, expected {size}")
    return out.tobytes()


def _is_fallback(data: BinaryData, view: Any) -> bool:
    """Whether the view's own buffer is a placeholder: marked as a meshopt fallback, or
    without a URI outside the GLB binary chunk (nothing to read uncompressed)."""
    buffers = data.gltf.buffers or []
    b = view.buffer
    if type(b) is not int or not 0 <= b < len(buffers):
        return False
    buffer = buffers[b]
    marked = _extension(buffer, MESHOPT)
    if marked is not None and getattr(marked[1], "fallback", None) is True:
        return True
    return buffer.uri is None and (b != 0 or data.blob is None)


def _compressed_bytes(data: BinaryData, ext: Any, here: str) -> memoryview:
    """The extension's byte range of its buffer, checked against the buffer's length."""
    buffer = data.buffer(ext.buffer, here)
    offset, length = ext.byteOffset or 0, ext.byteLength
    if type(offset) is not int or offset < 0 or type(length) is not int or length < 0:
        raise data.error(f"{here}: byteOffset and byteLength must be integers >= 0")
    if offset + length > len(buffer):
        raise data.error(f"{here}: bytes {offset}..{offset + length} run past the end of "
                         f"buffer {ext.buffer} ({len(buffer)} bytes)")
    return buffer[offset: offset + length]


# ------------------------------------------------------------------------------ Draco
class DracoPrimitives:
    """The Draco primitives of one file, each decoded once, on the first read of one of the
    accessors it names (attributes and indices)."""

    def __init__(self, data: BinaryData) -> None:
        from bones.io.gltf.container import JsonView, fields

        self.data = data
        self.sources: dict[int, tuple[int, int]] = {}   # accessor -> (mesh, primitive)
        self.decoded: dict[tuple[int, int], dict[int, NDArray]] = {}
        for m, mesh in enumerate(data.gltf.meshes or []):
            for p, prim in enumerate(mesh.primitives or []):
                if not isinstance(prim, JsonView) or _extension(prim, (DRACO,)) is None:
                    continue
                attrs = fields(prim.attributes) if isinstance(prim.attributes, JsonView) \
                    else {}
                for k in (*attrs.values(), prim.indices):
                    if type(k) is int:
                        self.sources.setdefault(k, (m, p))

    def accessor(self, i: int, where: str) -> NDArray | None:
        """Accessor `i` (one without a bufferView) from its Draco primitive's decoded mesh,
        as (count, width) of its componentType; None where no Draco primitive names it, or
        where the decoder is missing and the extension is not required (the accessor is
        then zero-filled, as one without a bufferView is)."""
        source = self.sources.get(i)
        data = self.data
        if source is None or (not _available(DRACO) and not _required(data, DRACO)):
            return None
        if source not in self.decoded:
            self.decoded[source] = _decode_primitive(data, *source)
        decoded = self.decoded[source]
        if i not in decoded:
            m, p = source
            raise data.error(f"accessor {i} ({where}): mesh {m} primitive {p} names it, but "
                             f"not among its {DRACO} attributes")
        return decoded[i]


def _decode_primitive(data: BinaryData, m: int, p: int) -> dict[int, NDArray]:
    """Every accessor of mesh m's primitive p decoded from its Draco data, by accessor."""
    from bones.io.gltf.container import JsonView, fields
    from bones.io.gltf.data import COMPONENTS, WIDTHS

    where = f"mesh {m} primitive {p}"
    prim = data.gltf.meshes[m].primitives[p]
    ext = _extension(prim, (DRACO,))[1]
    here = f"{where} {DRACO}"
    if not isinstance(ext, JsonView) or not isinstance(ext.attributes, JsonView):
        raise data.error(f"{here}: needs a bufferView and an attributes object")
    ids = fields(ext.attributes)
    attrs = fields(prim.attributes) if isinstance(prim.attributes, JsonView) else {}
    wanted: list[tuple[str, int, Any]] = []   # (attribute, accessor, its JSON)
    for name, k in (*attrs.items(), ("indices", prim.indices)):
        if k is None or (name != "indices" and name not in ids):
            continue
        data.index(k, data.gltf.accessors, "accessor", f"{where} {name}")
        a = data.gltf.accessors[k]
        if a.componentType not in COMPONENTS or a.type not in WIDTHS or type(a.count) is not int \
                or a.count < 0:
            raise data.error(f"accessor {k} ({where} {name}): needs an integer count, a "
                             "componentType and a type")
        wanted.append((name, k, a))
    data.affordable(sum(a.count * WIDTHS[a.type] * COMPONENTS[a.componentType][0].itemsize
                        for _, _, a in wanted), here)
    raw = data.view(ext.bufferView, here)[0]
    module = decoder(DRACO, data, here)
    try:
        mesh = module.decode(bytes(raw))
    except Exception as e:   # the decoder's own exception types
        raise data.error(f"{here}: the Draco data of bufferView {ext.bufferView} does not "
                         f"decode ({type(e).__name__}: {e})"[:300]) from None
    out: dict[int, NDArray] = {}
    for name, k, a in wanted:
        dtype = COMPONENTS[a.componentType][0]
        width = WIDTHS[a.type]
        if name == "indices":
            faces = getattr(mesh, "faces", None)
            if faces is None:
                raise data.error(f"{here}: the Draco data is a point cloud, but the "
                                 "primitive has indices")
            values = np.asarray(faces).reshape(-1, 1)
        else:
            uid = ids[name]
            attribute = mesh.get_attribute_by_unique_id(uid) if type(uid) is int else None
            if attribute is None:
                raise data.error(f"{here}: {name} is Draco attribute {uid!r}, which the "
                                 "Draco data does not hold"[:300])
            values = np.asarray(attribute["data"])
            values = values.reshape(len(values), -1)
        if values.shape != (a.count, width):
            raise data.error(f"{here}: {name} decodes to {values.shape[0]} × "
                             f"{values.shape[1]} values, but accessor {k} declares "
                             f"{a.count} × {width}")
        out[k] = _as_component(data, values, dtype, f"{here} {name}")
    return out


def _as_component(data: BinaryData, values: NDArray, dtype: np.dtype, here: str) -> NDArray:
    """Decoded values in the accessor's component dtype; integers must fit it."""
    if dtype.kind == "f":
        return np.ascontiguousarray(values, dtype=dtype)
    if values.dtype.kind == "f":
        raise data.error(f"{here}: decodes to floats, but the accessor holds integers")
    if values.size:
        info = np.iinfo(dtype)
        low, high = int(values.min()), int(values.max())
        if low < info.min or high > info.max:
            raise data.error(f"{here}: decoded values {low}..{high} do not fit the accessor's "
                             f"{dtype.name}")
    return np.ascontiguousarray(values, dtype=dtype)
