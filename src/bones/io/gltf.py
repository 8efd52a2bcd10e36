"""glTF 2.0 as an Asset format: see :mod:`bones.io.gltf_read` and :mod:`bones.io.gltf_write`."""

from __future__ import annotations

from bones.io.gltf_read import read
from bones.io.gltf_write import write


def sniff(head: bytes) -> bool:
    """Whether a file starts like GLB, or like glTF JSON (an object with an "asset")."""
    if head[:4] == b"glTF":
        return True
    text = head.lstrip()
    return text.startswith(b"{") and b'"asset"' in head


__all__ = ["read", "sniff", "write"]
