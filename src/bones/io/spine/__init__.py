"""Spine skeleton JSON (4.0-4.2, and 3.8's curve encoding) with its ``.atlas`` text files.

This module is the format's entry in the registry and stays light to import: the reader
(:mod:`bones.io.spine.reader`) and writer (:mod:`bones.io.spine.writer`) load on first use.
Spine JSON shares the ``.json`` suffix with bones' own format, which keeps it for saving:
write Spine JSON with ``bones.save(asset, path, format="spine")`` (``--to spine``); reading
tells the two apart by content (:func:`sniff`).

The reader and writer follow Spine's public format documentation (the JSON export format and
the texture atlas format pages) and nothing else.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bones.io.asset import Asset

NAME = "spine"
SUFFIXES = (".json",)
#: The writer keeps the 2D slot layer (slots, skins of attachments, atlas, IK constraints,
#: slot / draw order / deform tracks), so saving adds no note on it.
KEEPS_SLOT_LAYER = True

#: ``"skeleton": { ... "spine": "4.2.11"`` within the first bytes (the skeleton section comes
#: first in Spine's exports; its ``spine`` field holds the version that wrote the file).
_SKELETON_VERSION = re.compile(rb'"skeleton"\s*:\s*\{[^{}]*?"spine"\s*:\s*"', re.DOTALL)


def sniff(head: bytes) -> bool:
    """Whether a file starts like Spine JSON: a ``skeleton`` object with a ``spine`` version
    string."""
    return _SKELETON_VERSION.search(head) is not None


def read(path: Path, strict: bool = False, **options: object) -> Asset:
    """The Spine JSON file at `path` as an Asset: see :func:`bones.io.spine.reader.read`.

    Options: ``atlas`` (the ``.atlas`` file to use instead of the one beside the JSON),
    ``allow_paths`` (folders besides the file's own that the atlas may be read from)."""
    from bones.io.spine import reader

    return reader.read(path, strict, **options)


def write(asset: Asset, path: Path) -> list[str]:
    """Write a 2D `asset` as Spine 4.2 JSON; returns notes on what Spine cannot hold."""
    from bones.io.spine import writer

    return writer.write(asset, path)
