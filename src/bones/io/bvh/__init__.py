"""Biovision Hierarchy (BVH): motion capture skeletons with one clip of per-frame channels.

This module is the format's entry in the registry and stays light to import: the parser
(:mod:`bones.io.bvh.document`, with its Numba number scanner) loads on the first read or write.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bones.io.asset import Asset

NAME = "bvh"
SUFFIXES = (".bvh",)
#: The format's name as notes spell it.
TITLE = "BVH"


def sniff(head: bytes) -> bool:
    """Whether a file starts like BVH (a byte-order mark and white space may come first)."""
    return head.removeprefix(b"\xef\xbb\xbf").lstrip().startswith(b"HIERARCHY")


def read(path: Path, strict: bool = False, *, allow_paths: Iterable[str | os.PathLike] = ()
         ) -> Asset:
    """The BVH file at `path` as an Asset: see :func:`bones.io.bvh.asset.read`. A BVH file names
    no other files, so `allow_paths` (the folders other files may be read from) widens nothing."""
    from bones.io.bvh import asset

    return asset.read(path, strict)


def write(asset: Asset, path: Path) -> list[str]:
    """Write `asset` as BVH; returns notes on what BVH cannot hold."""
    from bones.io.bvh import asset as bvh_asset

    return bvh_asset.write(asset, path)
