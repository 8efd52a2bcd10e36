"""glTF 2.0 (``.glb``, and ``.gltf`` with external or base64 buffers) as an Asset format.

This module is the format's entry in the registry and stays light to import: pygltflib and the
reader (:mod:`bones.io.gltf.reader`) and writer (:mod:`bones.io.gltf.writer`) load on first use.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bones.io.asset import Asset

NAME = "gltf"
SUFFIXES = (".glb", ".gltf")
#: The format's name as notes spell it.
TITLE = "glTF"
#: The load checks (:func:`bones.io.validate.check_asset`) that the reader makes itself, so
#: that ``bones.load`` need not make them again: the skeleton's rest transforms are checked
#: finite as they are read and its other fields keep their defaults, and every key time,
#: value and tangent of the clips and every skin value is finite (each comes from an
#: accessor that is checked finite when it is made, or from JSON numbers checked finite, or
#: is normalised from those).
CHECKED_AT_READ = frozenset({"skeleton values", "clips", "skins"})

#: The top-level properties of a glTF 2.0 document (the specification's glTF object).
_TOP_LEVEL = frozenset(b"accessors animations asset buffers bufferViews cameras extensions "
                       b"extensionsRequired extensionsUsed extras images materials meshes nodes "
                       b"samplers scene scenes skins textures".split())
_FIRST_KEY = re.compile(rb'\s*\{\s*"([A-Za-z]+)"\s*:')


def sniff(head: bytes) -> bool:
    """Whether a file starts like GLB, or like glTF JSON: an object whose first property is
    one of glTF's top-level ones (``"asset"`` itself may come last, after the buffers)."""
    if head[:4] == b"glTF":
        return True
    first = _FIRST_KEY.match(head.removeprefix(b"\xef\xbb\xbf"))
    return first is not None and first.group(1) in _TOP_LEVEL


def read(path: Path, strict: bool = False, **options: object) -> Asset:
    """The glTF file at `path` as an Asset: see :func:`bones.io.gltf.reader.read`.

    Options: ``allow_paths`` (folders besides the file's own that URIs may name),
    ``max_image_pixels`` (default 64 Mpx per image) and ``max_unbacked_bytes`` (accessor
    data no buffer backs, default 64 MiB)."""
    from bones.io.gltf import reader

    return reader.read(path, strict, **options)


def write(asset: Asset, path: Path) -> list[str]:
    """Write `asset` as glTF (GLB or embedded .gltf by suffix); returns notes on losses."""
    from bones.io.gltf import writer

    return writer.write(asset, path)
