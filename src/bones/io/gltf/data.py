"""glTF 2.0 binary data: buffers, buffer views and accessors, validated before any copy.

Every index, offset, length and count is checked against what is really there before an
array is made, so a file that declares a huge count or a buffer shorter than its views
raises :class:`bones.FormatError` naming the accessor (or view, or buffer) and what was
expected, without allocating for what it merely declares.

Memory: a buffer is read once, at most its declared ``byteLength`` bytes, from a data URI or
from a regular file inside the glTF file's folder (:mod:`bones.io.files`' sandbox). Each
accessor becomes an array once, however often it is used. The arrays of all accessors
together may take at most :data:`EXPANSION` times the bytes of the buffers read so far, plus
``max_unbacked_bytes`` (:data:`MAX_UNBACKED_BYTES` by default) for what no buffer backs:
accessors without a bufferView (zero-filled) and sparse ones.
"""

from __future__ import annotations

import base64
import binascii
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.errors import FormatError
from bones.io.files import read_regular, resolve_reference
from bones.io.gltf.container import JsonView

#: componentType -> (NumPy dtype, normalised divisor or None for floats).
COMPONENTS: dict[int, tuple[np.dtype, float | None]] = {
    5120: (np.dtype("<i1"), 127.0), 5121: (np.dtype("<u1"), 255.0),
    5122: (np.dtype("<i2"), 32767.0), 5123: (np.dtype("<u2"), 65535.0),
    5125: (np.dtype("<u4"), None), 5126: (np.dtype("<f4"), None),
}
#: accessor type -> number of components.
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
#: Accessor arrays may take this many times the bytes of the buffers they come from (float64
#: from normalised bytes is 8 times, and accessors may share a view).
EXPANSION = 16
#: Bytes of accessor arrays that no buffer backs (zero-filled or sparse accessors), by default.
MAX_UNBACKED_BYTES = 64 << 20
_DATA_URI = "data:"


def is_int(value: Any) -> bool:
    """A JSON integer (bool is not one)."""
    return type(value) is int


class BinaryData:
    """The buffers of one glTF file and typed access to its accessors.

    path: the file (for messages, and the folder relative URIs are read from); gltf: the
    document (:class:`bones.io.gltf.container.JsonView`); blob: the GLB binary chunk, if any;
    allow_paths: more folders URIs may name; max_unbacked_bytes: see the module docstring.
    """

    def __init__(self, path: str | os.PathLike | None, gltf: Any, blob: bytes | memoryview | None,
                 *, allow_paths: tuple[str | os.PathLike, ...] = (),
                 max_unbacked_bytes: int = MAX_UNBACKED_BYTES) -> None:
        self.path = None if path is None else path if isinstance(path, Path) else Path(path)
        self.gltf = gltf
        self.blob = blob
        self.allow_paths = allow_paths
        self.max_unbacked_bytes = max_unbacked_bytes
        self._buffers: dict[int, memoryview] = {}
        self._views: dict[int, tuple[memoryview, int | None]] = {}
        self._accessors: dict[int, NDArray] = {}
        self._read = 0    # bytes of buffers read
        self._made = 0    # bytes of accessor arrays made
        self._draco: Any = None   # compressed.DracoPrimitives, made when first needed
        #: Whether each compression extension's decoder package imports, once tried.
        self.decoders: dict[str, bool] = {}

    def error(self, message: str) -> FormatError:
        return FormatError(message, self.path)

    def index(self, value: Any, items: list | None, what: str, where: str) -> int:
        """`value` checked as an index into `items` (the file's list of `what`)."""
        count = len(items or [])
        if not is_int(value) or not 0 <= value < count:
            raise self.error(f"{where}: {what} index {value!r} is out of range (the file has "
                             f"{count} {what}{'' if count == 1 else 's'})"[:300])
        return value

    # ---------------------------------------------------------------------- buffers
    def uri_bytes(self, uri: Any, where: str, size: int | None = None) -> bytes:
        """The bytes behind a base64 data URI, or behind a path relative to the file's
        folder (through the sandbox of :func:`bones.io.files.resolve_reference`, at most
        `size` bytes of it when given)."""
        if isinstance(uri, str) and uri.startswith(_DATA_URI):
            head, sep, payload = uri.partition(",")
            if not sep or not head.endswith(";base64"):
                raise self.error(f"{where}: expected a base64 data URI "
                                 "('data:<type>;base64,...')")
            try:
                return base64.b64decode(payload, validate=True)
            except (binascii.Error, ValueError):
                raise self.error(f"{where}: the data URI is not valid base64") from None
        base = self.path.parent if self.path is not None else Path(".")
        try:
            target = resolve_reference(uri, base, self.allow_paths, self.path)
            return read_regular(target, size, name=uri, source=self.path)
        except FormatError as e:
            raise self.error(f"{where}: {e.message}") from None

    def buffer(self, i: Any, where: str) -> memoryview:
        """Buffer `i`'s bytes (its declared byteLength of them), read once."""
        if type(i) is int and i in self._buffers:
            return self._buffers[i]
        i = self.index(i, self.gltf.buffers, "buffer", where)
        if i not in self._buffers:
            b = self.gltf.buffers[i]
            here = f"buffer {i}"
            length = b.byteLength
            if not is_int(length) or length < 0:
                raise self.error(f"{here}: byteLength must be an integer >= 0, got "
                                 f"{length!r}"[:200])
            if b.uri is None:
                if i != 0 or self.blob is None:
                    raise self.error(f"{here}: no uri, and it is not the GLB binary chunk")
                data = self.blob
            else:
                data = self.uri_bytes(b.uri, here, length)
            if len(data) < length:
                raise self.error(f"{here}: byteLength is {length} but only {len(data)} "
                                 "bytes are there")
            self._buffers[i] = memoryview(data)[:length]
            self._read += length
        return self._buffers[i]

    def view(self, i: Any, where: str) -> tuple[memoryview, int | None]:
        """A buffer view's bytes and its byteStride (None when packed), checked once."""
        found = self._views.get(i) if type(i) is int else None
        if found is not None:
            return found
        views = self.gltf.bufferViews
        if type(i) is not int or not 0 <= i < len(views or ()):
            self.index(i, views, "bufferView", where)   # raises, naming the range
        v = views[i]
        here = f"bufferView {i}"
        stride = v.byteStride
        if stride is not None and (type(stride) is not int or not 4 <= stride <= 252
                                   or stride % 4):
            raise self.error(f"{here}: byteStride must be a multiple of 4 in 4..252, got "
                             f"{stride!r}"[:200])
        if v.extensions is not None:
            from bones.io.gltf.compressed import meshopt_view

            decoded = meshopt_view(self, i, v, where)
            if decoded is not None:
                found = self._views[i] = decoded, stride
                return found
        data = self.buffer(v.buffer, here)
        offset = v.byteOffset or 0
        length = v.byteLength
        if type(offset) is not int or offset < 0 or type(length) is not int or length < 0:
            raise self.error(f"{here}: byteOffset and byteLength must be integers >= 0")
        if offset + length > len(data):
            raise self.error(f"{here}: bytes {offset}..{offset + length} run past the end of "
                             f"buffer {v.buffer} ({len(data)} bytes)")
        found = self._views[i] = data[offset: offset + length], stride
        return found

    # ---------------------------------------------------------------------- accessors
    def spend(self, nbytes: int, here: str) -> None:
        """Count `nbytes` of accessor arrays against the budget (module docstring)."""
        self.affordable(nbytes, here)
        self._made += nbytes

    def affordable(self, nbytes: int, here: str) -> None:
        """Raise unless `nbytes` more of accessor or decoded data fit the budget (module
        docstring); nothing is counted."""
        allowed = EXPANSION * self._read + self.max_unbacked_bytes
        if self._made + nbytes > allowed:
            raise self.error(f"{here}: {nbytes} more bytes of accessor data would pass the "
                             f"reader's budget ({allowed} bytes: {EXPANSION} × the "
                             f"{self._read} bytes of buffers read, plus max_unbacked_bytes "
                             f"{self.max_unbacked_bytes})")

    def accessor(self, i: Any, where: str, *, types: tuple[str, ...],
                 components: tuple[int, ...] | None = None) -> NDArray:
        """Accessor `i` as a read-only array (count, width) (width 1 for SCALAR, 16 for
        MAT4...), made once however often it is asked for.

        types: the accessor types allowed here; components: the componentTypes allowed
        (any by default). Normalised integers become float64 in [0, 1] or [-1, 1]; floats
        become float64; other integers keep an integer dtype.
        """
        accessors = self.gltf.accessors
        if type(i) is not int or not 0 <= i < len(accessors or ()):
            self.index(i, accessors, "accessor", where)   # raises, naming the range
        a = accessors[i]
        kind, component = a.type, a.componentType
        if type(kind) is not str or kind not in types:
            raise self.error(f"accessor {i} ({where}): type must be {' or '.join(types)}, "
                             f"got {kind!r}"[:300])
        if type(component) is not int or component not in COMPONENTS or (
                components and component not in components):
            allowed = components or tuple(COMPONENTS)
            raise self.error(f"accessor {i} ({where}): componentType must be one of "
                             f"{list(allowed)}, got {component!r}"[:300])
        out = self._accessors.get(i)
        if out is None:
            out = self._make(i, a, f"accessor {i} ({where})")
            out.setflags(write=False)
            self._accessors[i] = out
        return out

    def _make(self, i: int, a: Any, here: str) -> NDArray:
        count = a.count
        if type(count) is not int or count < 0:
            raise self.error(f"{here}: count must be an integer >= 0, got {count!r}"[:300])
        dtype, divisor = COMPONENTS[a.componentType]
        width = WIDTHS[a.type]
        floating = divisor is None and dtype.kind == "f"
        scale = divisor if divisor is not None and a.normalized else None
        wide = 8 if floating or scale is not None else dtype.itemsize
        fresh = False   # whether `out` is a new zero array, for sparse values to go into
        if a.bufferView is None:
            self.spend(count * width * wide, here)
            out = self._unbacked(i, here)
            if out is None:
                out, fresh = np.zeros((count, width), dtype=dtype), True
        else:
            out = self._backed(a, here, count, width, dtype)
            self.spend(count * width * wide, here)
        if a.sparse is not None:
            if not fresh:   # the file's bytes or a decoded mesh, both kept as they are
                self.spend(out.nbytes, here)
                out = out.copy()
            out = self._sparse(out, a.sparse, here, count)
        if floating:
            out = out.astype(np.float64)
            # A sum of float32 values in float64 is finite exactly where they all are.
            if not math.isfinite(np.add.reduce(out, axis=None)):
                row = int(np.argwhere(~np.isfinite(out))[0, 0])
                raise self.error(f"{here}: element {row} is not finite")
        elif scale is not None:
            out = out / scale   # float64
            if dtype.kind == "i":   # the most negative integer reads as -1 as well
                out = np.maximum(out, -1.0)
        return out

    def _unbacked(self, i: int, here: str) -> NDArray | None:
        """Accessor `i`, which has no bufferView, decoded from the Draco primitive that names
        it (:mod:`bones.io.gltf.compressed`), or None where none does (zero-filled)."""
        if not self.gltf.meshes:
            return None
        if self._draco is None:
            from bones.io.gltf.compressed import DracoPrimitives

            self._draco = DracoPrimitives(self)
        return self._draco.accessor(i, here)

    def _backed(self, a: Any, here: str, count: int, width: int, dtype: np.dtype) -> NDArray:
        data, stride = self.view(a.bufferView, here)
        offset = a.byteOffset or 0
        if type(offset) is not int or offset < 0:
            raise self.error(f"{here}: byteOffset must be an integer >= 0")
        item = dtype.itemsize
        size = width * item
        step = stride or size
        if step < size:
            raise self.error(f"{here}: byteStride {step} of bufferView {a.bufferView} is "
                             f"smaller than one element ({size} bytes)")
        if offset % item:
            raise self.error(f"{here}: byteOffset {offset} is not a multiple of the "
                             f"component size {item}")
        if not count:
            return np.zeros((0, width), dtype=dtype)
        need = offset + step * (count - 1) + size
        if need > len(data):
            raise self.error(f"{here}: {count} element(s) of {size} bytes need {need} "
                             f"bytes of bufferView {a.bufferView}, which has {len(data)}")
        if step == size:
            return np.ndarray((count, width), dtype=dtype, buffer=data, offset=offset)
        # Interleaved rows `step` bytes apart are gathered into a packed copy.
        return np.ascontiguousarray(np.ndarray((count, width), dtype=dtype, buffer=data,
                                               offset=offset, strides=(step, item)))

    def _sparse(self, out: NDArray, sparse: Any, here: str, count: int) -> NDArray:
        idx, vals = self.sparse_parts(sparse, here, count, out.dtype, out.shape[1])
        out[idx] = vals
        return out

    def sparse_parts(self, sparse: Any, here: str, count: int, dtype: np.dtype, width: int
                     ) -> tuple[NDArray[np.int64], NDArray]:
        """An accessor's `sparse` object read as its indices (n,) int64, each < count, and
        values (n, width) of dtype, both views of the file's bytes where they can be;
        FormatError naming `here` for a bad count, component type or range."""
        n = sparse.count
        if not is_int(n) or not 0 < n <= count:
            raise self.error(f"{here}: sparse count must be 1..{count}, got {n!r}"[:300])
        idx_info, val_info = sparse.indices, sparse.values
        if not isinstance(idx_info, JsonView) or not isinstance(val_info, JsonView):
            raise self.error(f"{here}: sparse needs indices and values objects")
        comp = idx_info.componentType
        if not is_int(comp) or comp not in (5121, 5123, 5125):
            raise self.error(f"{here}: sparse indices componentType must be 5121, 5123 or "
                             f"5125, got {comp!r}"[:300])
        idx = self._packed(idx_info.bufferView, idx_info.byteOffset, n, COMPONENTS[comp][0],
                           1, f"{here} sparse indices")[:, 0].astype(np.int64)
        if np.any(idx >= count):
            raise self.error(f"{here}: sparse index {int(idx.max())} >= count {count}")
        vals = self._packed(val_info.bufferView, val_info.byteOffset, n, dtype, width,
                            f"{here} sparse values")
        return idx, vals

    def _packed(self, view: Any, offset: Any, count: int, dtype: np.dtype, width: int,
                where: str) -> NDArray:
        data, _ = self.view(view, where)
        offset = offset or 0
        if not is_int(offset) or offset < 0:
            raise self.error(f"{where}: byteOffset must be an integer >= 0, got "
                             f"{offset!r}"[:300])
        need = offset + count * width * dtype.itemsize
        if need > len(data):
            raise self.error(f"{where}: needs {need} bytes, bufferView has {len(data)}")
        return np.frombuffer(data, dtype=dtype, count=count * width,
                             offset=offset).reshape(count, width)
