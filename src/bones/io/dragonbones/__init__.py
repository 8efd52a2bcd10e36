"""DragonBones (``*_ske.json`` with its ``*_tex.json`` atlas, and the ``.dbbin`` binary):
versions 4.5 to 5.7 read, JSON 5.5 written.

This module is the format's entry in the registry and stays light to import. The document is
parsed by :mod:`bones.io.dragonbones.document` (and :mod:`~bones.io.dragonbones.binary` for
``.dbbin``), turned into bones data by :mod:`~bones.io.dragonbones.build` and
:mod:`~bones.io.dragonbones.slots`, read whole by :mod:`~bones.io.dragonbones.reader` and
written by :mod:`~bones.io.dragonbones.writer`. ``docs/dragonbones.md`` says what maps to
what.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bones.io.asset import Asset

NAME = "dragonbones"
SUFFIXES = (".dbbin", "_ske.json")
#: The writer keeps the 2D slot layer (slots, skins of attachments, atlas, IK constraints,
#: slot / draw order / deform tracks), so saving adds no note on it.
KEEPS_SLOT_LAYER = True


def sniff(head: bytes) -> bool:
    """Whether the first bytes look like a DragonBones document: the ``DBDT`` tag of a
    ``.dbbin``, or a JSON object with an ``armature`` list and a ``frameRate`` or
    ``version`` near its start."""
    if head.startswith(b"DBDT"):
        return True
    text = head.removeprefix(b"\xef\xbb\xbf").lstrip()
    return text.startswith(b"{") and b'"armature"' in head and (
        b'"frameRate"' in head or b'"version"' in head)


def read(path: Path, strict: bool = False, *, armature: str | None = None,
         atlas: str | os.PathLike | None = None,
         allow_paths: Iterable[str | os.PathLike] = ()) -> Asset:
    """The DragonBones file at `path` as an Asset: see :func:`bones.io.dragonbones.reader.read`
    (armature: the one to read, by name, else the first; atlas: the ``_tex.json`` to use
    instead of the one beside the file; allow_paths: further folders it may name)."""
    from bones.io.dragonbones import reader

    return reader.read(path, strict, armature=armature, atlas=atlas,
                       allow_paths=tuple(allow_paths))


def write(asset: Asset, path: Path) -> list[str]:
    """Write `asset` as DragonBones JSON 5.5; returns notes on what it cannot hold."""
    from bones.io.dragonbones import writer

    return writer.write(asset, path)
