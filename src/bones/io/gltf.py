"""glTF 2.0 as an Asset format: see :mod:`bones.io.gltf_read` and :mod:`bones.io.gltf_write`."""

from __future__ import annotations

import re

from bones.io.gltf_read import read
from bones.io.gltf_write import write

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


__all__ = ["read", "sniff", "write"]
