"""glTF 2.0 binary data: buffers, buffer views and accessors, validated before any copy.

Every index, offset, length and count is checked against what is really there before an
array is made, so a file that declares a huge count or a buffer shorter than its views
raises :class:`bones.FormatError` naming the accessor (or view, or buffer) and what was
expected, without allocating for what it merely declares.
"""

from __future__ import annotations

import base64
import binascii
import os
import urllib.parse
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.errors import FormatError

#: componentType -> (NumPy dtype, normalised divisor or None for floats).
COMPONENTS: dict[int, tuple[str, float | None]] = {
    5120: ("<i1", 127.0), 5121: ("<u1", 255.0), 5122: ("<i2", 32767.0),
    5123: ("<u2", 65535.0), 5125: ("<u4", None), 5126: ("<f4", None),
}
#: accessor type -> number of components.
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_DATA_URI = "data:"


def is_int(value: Any) -> bool:
    """A JSON integer (bool is not one)."""
    return isinstance(value, int) and not isinstance(value, bool)


class BinaryData:
    """The buffers of one glTF file and typed access to its accessors.

    path: the file (for messages and relative URIs); gltf: a pygltflib GLTF2; blob: the GLB
    binary chunk, if any.
    """

    def __init__(self, path: str | os.PathLike | None, gltf: Any, blob: bytes | None) -> None:
        self.path = None if path is None else Path(path)
        self.gltf = gltf
        self.blob = blob
        self._buffers: dict[int, bytes] = {}

    def error(self, message: str) -> FormatError:
        return FormatError(message, self.path)

    def index(self, value: Any, items: list | None, what: str, where: str) -> int:
        """`value` checked as an index into `items` (the file's list of `what`)."""
        count = len(items or [])
        if not is_int(value) or not 0 <= value < count:
            raise self.error(f"{where}: {what} index {value!r} is out of range (the file has "
                             f"{count} {what}{'' if count == 1 else 's'})")
        return value

    # ---------------------------------------------------------------------- buffers
    def uri_bytes(self, uri: Any, where: str) -> bytes:
        """The bytes behind a data URI or a path relative to the file."""
        if not isinstance(uri, str):
            raise self.error(f"{where}: uri must be a string, got {uri!r}")
        if uri.startswith(_DATA_URI):
            head, sep, payload = uri.partition(",")
            if not sep or not head.endswith(";base64"):
                raise self.error(f"{where}: expected a base64 data URI "
                                 "('data:<type>;base64,...')")
            try:
                return base64.b64decode(payload, validate=True)
            except (binascii.Error, ValueError):
                raise self.error(f"{where}: the data URI is not valid base64") from None
        base = self.path.parent if self.path is not None else Path(".")
        target = base / urllib.parse.unquote(uri)
        try:
            return target.read_bytes()
        except OSError as e:
            raise self.error(f"{where}: cannot read {uri!r} ({e.strerror})") from None

    def buffer(self, i: Any, where: str) -> bytes:
        i = self.index(i, self.gltf.buffers, "buffer", where)
        if i not in self._buffers:
            b = self.gltf.buffers[i]
            here = f"buffer {i}"
            length = b.byteLength
            if not is_int(length) or length < 0:
                raise self.error(f"{here}: byteLength must be an integer >= 0, got {length!r}")
            if b.uri is None:
                if i != 0 or self.blob is None:
                    raise self.error(f"{here}: no uri, and it is not the GLB binary chunk")
                data = self.blob
            else:
                data = self.uri_bytes(b.uri, here)
            if len(data) < length:
                raise self.error(f"{here}: byteLength is {length} but only {len(data)} "
                                 "bytes are there")
            self._buffers[i] = data[:length]
        return self._buffers[i]

    def view(self, i: Any, where: str) -> tuple[memoryview, int | None]:
        """A buffer view's bytes and its byteStride (None when packed)."""
        i = self.index(i, self.gltf.bufferViews, "bufferView", where)
        v = self.gltf.bufferViews[i]
        here = f"bufferView {i}"
        data = self.buffer(v.buffer, here)
        offset = v.byteOffset or 0
        length = v.byteLength
        if not is_int(offset) or offset < 0 or not is_int(length) or length < 0:
            raise self.error(f"{here}: byteOffset and byteLength must be integers >= 0")
        if offset + length > len(data):
            raise self.error(f"{here}: bytes {offset}..{offset + length} run past the end of "
                             f"buffer {v.buffer} ({len(data)} bytes)")
        stride = v.byteStride
        if stride is not None and (not is_int(stride) or not 4 <= stride <= 252
                                   or stride % 4):
            raise self.error(f"{here}: byteStride must be a multiple of 4 in 4..252, got "
                             f"{stride!r}")
        return memoryview(data)[offset: offset + length], stride

    # ---------------------------------------------------------------------- accessors
    def accessor(self, i: Any, where: str, *, types: tuple[str, ...],
                 components: tuple[int, ...] | None = None, normalize: bool = True
                 ) -> NDArray:
        """Accessor `i` as an array (count, width) (width 1 for SCALAR, 16 for MAT4...).

        types: the accessor types allowed here; components: the componentTypes allowed
        (any by default). Normalised integers become float64 in [0, 1] or [-1, 1] when
        `normalize`; floats become float64; other integers keep an integer dtype.
        """
        i = self.index(i, self.gltf.accessors, "accessor", where)
        a = self.gltf.accessors[i]
        here = f"accessor {i} ({where})"
        if not isinstance(a.type, str) or a.type not in types:
            raise self.error(f"{here}: type must be {' or '.join(types)}, got {a.type!r}")
        if not is_int(a.componentType) or a.componentType not in COMPONENTS or (
                components and a.componentType not in components):
            allowed = components or tuple(COMPONENTS)
            raise self.error(f"{here}: componentType must be one of {list(allowed)}, got "
                             f"{a.componentType!r}")
        count = a.count
        if not is_int(count) or count < 0:
            raise self.error(f"{here}: count must be an integer >= 0, got {count!r}")
        dtype, divisor = COMPONENTS[a.componentType]
        width = WIDTHS[a.type]
        item = np.dtype(dtype).itemsize
        if a.bufferView is None:
            if count > 1 << 24:
                raise self.error(f"{here}: count {count} without a bufferView is too large")
            out = np.zeros((count, width), dtype=dtype)
        else:
            data, stride = self.view(a.bufferView, here)
            offset = a.byteOffset or 0
            if not is_int(offset) or offset < 0:
                raise self.error(f"{here}: byteOffset must be an integer >= 0")
            size = width * item
            step = stride or size
            if step < size:
                raise self.error(f"{here}: byteStride {step} of bufferView {a.bufferView} is "
                                 f"smaller than one element ({size} bytes)")
            if offset % item:
                raise self.error(f"{here}: byteOffset {offset} is not a multiple of the "
                                 f"component size {item}")
            need = offset + step * (count - 1) + size if count else 0
            if need > len(data):
                raise self.error(f"{here}: {count} element(s) of {size} bytes need {need} "
                                 f"bytes of bufferView {a.bufferView}, which has "
                                 f"{len(data)}")
            raw = np.frombuffer(data, dtype=np.uint8, count=max(need - offset, 0),
                                offset=offset if count else 0)
            rows = np.lib.stride_tricks.as_strided(raw, (count, size), (step, 1))
            out = np.ascontiguousarray(rows).view(dtype).reshape(count, width)
        if a.sparse is not None:
            out = self._sparse(out.copy(), a.sparse, here, count)
        if np.issubdtype(out.dtype, np.floating):
            out = out.astype(np.float64)
            if not np.all(np.isfinite(out)):
                row = int(np.argwhere(~np.isfinite(out))[0, 0])
                raise self.error(f"{here}: element {row} is not finite")
        elif a.normalized and normalize and divisor is not None:
            out = np.maximum(out.astype(np.float64) / divisor, -1.0)
        return out

    def _sparse(self, out: NDArray, sparse: Any, here: str, count: int) -> NDArray:
        n = sparse.count
        if not is_int(n) or not 0 < n <= count:
            raise self.error(f"{here}: sparse count must be 1..{count}, got {n!r}")
        idx_info, val_info = sparse.indices, sparse.values
        if idx_info is None or val_info is None:
            raise self.error(f"{here}: sparse needs indices and values")
        comp = idx_info.componentType
        if not is_int(comp) or comp not in (5121, 5123, 5125):
            raise self.error(f"{here}: sparse indices componentType must be unsigned, got "
                             f"{comp!r}")
        idx = self._packed(idx_info.bufferView, idx_info.byteOffset, n, np.dtype(
            COMPONENTS[comp][0]), 1, f"{here} sparse indices")[:, 0].astype(np.int64)
        if np.any(idx >= count):
            raise self.error(f"{here}: sparse index {int(idx.max())} >= count {count}")
        vals = self._packed(val_info.bufferView, val_info.byteOffset, n, out.dtype,
                            out.shape[1], f"{here} sparse values")
        out[idx] = vals
        return out

    def _packed(self, view: Any, offset: Any, count: int, dtype: np.dtype, width: int,
                where: str) -> NDArray:
        data, _ = self.view(view, where)
        offset = offset or 0
        if not is_int(offset) or offset < 0:
            raise self.error(f"{where}: byteOffset must be an integer >= 0, got {offset!r}")
        need = offset + count * width * dtype.itemsize
        if need > len(data):
            raise self.error(f"{where}: needs {need} bytes, bufferView has {len(data)}")
        return np.frombuffer(data, dtype=dtype, count=count * width,
                             offset=offset).reshape(count, width)
