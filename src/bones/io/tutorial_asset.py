"""The tutorial's text formats as an Asset reader and writer for `bones.load` / `bones.save`."""

from __future__ import annotations

from pathlib import Path

from bones.io import tutorial
from bones.io.asset import Asset
from bones.io.atomic import write_text_atomic


def sniff(head: bytes) -> bool:
    """Whether a file starts like a tutorial skeleton or ``[FRAME]`` dump."""
    return tutorial.is_tutorial_text(head)


def read(path: Path, strict: bool) -> Asset:
    """A skeleton file, or a ``[FRAME]`` dump (whose first frame is the skeleton)."""
    text = tutorial.read_text(path)
    if text.lstrip().startswith(tutorial.FRAME_HEADER):
        frames = tutorial.parse_frames(text, path, strict)
        first = frames[0]
        return Asset(first.skeleton, warnings=[w for f in frames for w in f.warnings],
                     source=str(path), format="tutorial")
    doc = tutorial.parse_skeleton(text, path, strict)
    return Asset(doc.skeleton, warnings=doc.warnings, source=str(path), format="tutorial")


def write(asset: Asset, path: Path) -> list[str]:
    """The asset's skeleton in the tutorial's format."""
    notes = []
    if asset.skins:
        notes.append("the tutorial's skeleton format holds no skins; skins were not written")
    write_text_atomic(path, tutorial.format_skeleton(asset.skeleton))
    return notes
