"""The GPWiki tutorial's text formats: skeletons with keyframes, ``[FRAME]`` dumps and meshes.

This module is the format's entry in the registry and stays light to import. The text itself
is parsed and written by :mod:`bones.io.tutorial.text`; :mod:`bones.io.tutorial.asset` turns
it into an Asset (the keyframes become the clip ``"animation"``).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bones.io.asset import Asset

NAME = "tutorial"
SUFFIXES = (".txt", ".skel", ".bones")
#: The format's name as notes spell it.
TITLE = "the tutorial's format"


def sniff(head: bytes) -> bool:
    """Whether the first bytes look like a tutorial skeleton (``#`` depth marks) or a
    ``[FRAME]`` dump."""
    stripped = head.removeprefix(b"\xef\xbb\xbf").lstrip()
    return stripped.startswith(b"#") or stripped.startswith(b"[FRAME]")


def read(path: Path, strict: bool = False, *, allow_paths: Iterable[str | os.PathLike] = ()
         ) -> Asset:
    """The tutorial file at `path` as an Asset: see :func:`bones.io.tutorial.asset.read`. A
    tutorial file names no other files, so `allow_paths` (the folders other files may be read
    from) widens nothing."""
    from bones.io.tutorial import asset

    return asset.read(path, strict)


def write(asset: Asset, path: Path) -> list[str]:
    """Write `asset` in the tutorial's skeleton format; returns notes on what it cannot hold."""
    from bones.io.tutorial import asset as tutorial_asset

    return tutorial_asset.write(asset, path)
