"""What the viewer plays: an asset as GLB bytes and the figure facts glTF does not keep."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bones.io.asset import Asset


@dataclass(frozen=True)
class Payload:
    """An asset ready for the viewer.

    glb: bones' glTF export (binary glTF) of the asset; its nodes 0..J-1 are the bones in
    skeleton order. meta: ``{"dim", "names", "parents", "lengths", "clips": [[name,
    duration_s]...] (the clips written, in the file's order), "notes", "source"}``: the
    skeleton's dimension (2 is shown orthographic), bone lengths (glTF has none; the overlay
    draws tips with them) and the writer's notes on what glTF could not keep.
    """

    glb: bytes
    meta: dict[str, Any] = field(default_factory=dict)


def payload_of(asset_or_path: Asset | str | os.PathLike, **load_options: Any) -> Payload:
    """The :class:`Payload` of an asset, or of the file at a path (read with
    :func:`bones.load` and `load_options`; a file that does not load raises its
    :class:`bones.FormatError`)."""
    from bones.io import load
    from bones.io.gltf.container import glb_bytes
    from bones.io.gltf.writer import build

    asset = asset_or_path if isinstance(asset_or_path, Asset) else load(asset_or_path,
                                                                           **load_options)
    doc, blob, notes = build(asset)
    s = asset.skeleton
    source = asset.source if isinstance(asset_or_path, Asset) else Path(asset_or_path).name
    meta = {"dim": s.dim, "names": list(s.names), "parents": [int(p) for p in s.parents],
            "lengths": [float(v) for v in s.rest_length],
            "clips": [[a.name, float(asset.clips[a.name].duration)] for a in doc.animations],
            "notes": list(notes), "source": str(source or "")}
    return Payload(glb_bytes(doc.to_json(), blob), meta)
