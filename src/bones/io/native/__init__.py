"""bones' own versioned JSON format (``docs/native-format.md``): everything bones holds.

This module is the format's entry in the registry and stays light to import; the schema's
reader and writer are :mod:`bones.io.native.document`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bones.io.asset import Asset

NAME = "native"
SUFFIXES = (".json",)
#: The writer keeps the 2D slot layer (slots, skins of attachments, atlas, IK constraints,
#: slot / draw order / deform tracks), so saving adds no note on it.
KEEPS_SLOT_LAYER = True


def sniff(head: bytes) -> bool:
    """Whether a file starts like a bones JSON document."""
    text = head.removeprefix(b"\xef\xbb\xbf").lstrip()
    return text.startswith(b"{") and b'"format"' in head and b'"bones"' in head


def read(path: Path, strict: bool = False, *, allow_paths: Iterable[str | os.PathLike] = ()
         ) -> Asset:
    """The bones JSON file at `path` as an Asset: see :func:`bones.io.native.document.read`. A
    bones JSON file names no other files, so `allow_paths` (the folders other files may be read
    from) widens nothing."""
    from bones.io.native import document

    return document.read(path, strict)


def write(asset: Asset, path: Path) -> list[str]:
    """Write `asset` as bones JSON; nothing is lost."""
    from bones.io.native import document

    return document.write(asset, path)
