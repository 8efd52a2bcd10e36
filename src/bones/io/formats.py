"""The registry of file formats, and `load` / `save` that pick one by suffix and content."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from bones.errors import FormatError
from bones.io import bvh_asset as bvh_format
from bones.io import gltf as gltf_format
from bones.io import native as native_format
from bones.io import tutorial_asset
from bones.io.asset import Asset

Reader = Callable[[Path, bool], Asset]
Writer = Callable[[Asset, Path], list[str]]


@dataclass(frozen=True)
class Format:
    """One file format: its name, suffixes, a content test on the first bytes, and its reader
    and writer. A writer returns notes on what the format could not hold (empty if nothing
    was lost)."""

    name: str
    suffixes: tuple[str, ...]
    sniff: Callable[[bytes], bool]
    read: Reader | None
    write: Writer | None


FORMATS: list[Format] = [
    Format("tutorial", (".txt", ".skel", ".bones"), tutorial_asset.sniff, tutorial_asset.read,
           tutorial_asset.write),
    Format("bvh", (".bvh",), bvh_format.sniff, bvh_format.read, bvh_format.write),
    Format("gltf", (".glb", ".gltf"), gltf_format.sniff, gltf_format.read, gltf_format.write),
    Format("native", (".json",), native_format.sniff, native_format.read,
           native_format.write),
]

_SNIFF_BYTES = 4096


def format_named(name: str) -> Format:
    """The registered format called `name`."""
    for f in FORMATS:
        if f.name == name:
            return f
    raise ValueError(f"unknown format {name!r}; known: {', '.join(f.name for f in FORMATS)}")


def _by_suffix(path: Path) -> Format | None:
    suffix = path.suffix.lower()
    return next((f for f in FORMATS if suffix in f.suffixes), None)


def detect(path: str | os.PathLike) -> Format:
    """The format of an existing file: by its suffix, unless its content says another."""
    p = Path(path)
    with open(p, "rb") as fh:
        head = fh.read(_SNIFF_BYTES)
    guess = _by_suffix(p)
    if guess is not None and guess.sniff(head):
        return guess
    sniffed = next((f for f in FORMATS if f.read is not None and f.sniff(head)), None)
    if sniffed is not None:
        return sniffed
    if guess is not None:
        return guess
    raise FormatError(f"unknown file format (suffix {p.suffix!r}); known: "
                      + ", ".join(f"{f.name} ({' '.join(f.suffixes)})" for f in FORMATS), p)


def load(path: str | os.PathLike, *, strict: bool = False, format: str | None = None) -> Asset:
    """Read any supported file into an Asset (skeleton, clips, skins, warnings).

    The format comes from the suffix, or from the content where the suffix lies; `format`
    forces one by name. strict=True turns the reader's warnings into FormatErrors.
    """
    fmt = format_named(format) if format else detect(path)
    if fmt.read is None:
        raise ValueError(f"bones can write {fmt.name} files but not read them")
    return fmt.read(Path(path), strict)


def save(asset: Asset, path: str | os.PathLike, *, format: str | None = None) -> list[str]:
    """Write an Asset; the format comes from the suffix unless `format` names one.

    The file is written to a temporary file and renamed, so an error loses nothing. Returns
    notes on whatever the target format could not hold.
    """
    p = Path(path)
    fmt = format_named(format) if format else _by_suffix(p)
    if fmt is None:
        raise ValueError(f"cannot tell the format from suffix {p.suffix!r}; known: "
                         + ", ".join(f"{f.name} ({' '.join(f.suffixes)})" for f in FORMATS
                                     if f.write))
    if fmt.write is None:
        raise ValueError(f"bones can read {fmt.name} files but not write them")
    return fmt.write(asset, p)
