"""One glTF file being read: its document, binary data, diagnostics and the extras found."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bones.errors import Diagnostics, FormatError
from bones.io.gltf.container import JsonView
from bones.io.gltf.data import BinaryData


@dataclass
class GltfExtras:
    """What bones keeps from a glTF file beyond skeleton, clips and skins.

    scenes: (name, root bone names) per scene; default_scene: its index or None.
    """

    scenes: list[tuple[str, tuple[str, ...]]] = field(default_factory=list)
    default_scene: int | None = None


@dataclass
class Document:
    """The parts of a glTF file that the node, mesh and animation readers share.

    gltf: the JSON document; data: its buffers and accessors; diag: warnings (strict mode
    makes them errors); extras: what is kept beyond skeleton, clips and skins;
    max_image_pixels: the pixel budget per image.
    """

    path: Path
    gltf: JsonView
    data: BinaryData
    diag: Diagnostics
    max_image_pixels: int
    extras: GltfExtras = field(default_factory=GltfExtras)

    @property
    def nodes(self) -> list[Any]:
        """The file's nodes (an empty list where it has none)."""
        return self.gltf.nodes or []

    def error(self, message: str) -> FormatError:
        """A FormatError naming this file, for the caller to raise."""
        return FormatError(message, self.path)
