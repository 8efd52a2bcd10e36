"""The registry of file formats, and `load` / `save` that pick one by suffix and content.

Every format is a package ``bones.io.<name>`` with the same shape: ``NAME``, ``SUFFIXES``,
``sniff(head)``, ``read(path, strict, **options)`` and ``write(asset, path)``. Those packages
are light to import; each loads its parser and writer (and their libraries) on first use.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

from bones.errors import FormatError
from bones.io import bvh, dragonbones, gltf, native, spine, tutorial

if TYPE_CHECKING:
    from bones.io.asset import Asset

Reader = Callable[..., "Asset"]
Writer = Callable[["Asset", Path], list[str]]


@dataclass(frozen=True)
class Format:
    """One file format: its name, suffixes, a content test on the first bytes, and its reader
    and writer. A writer returns notes on what the format could not hold (empty if nothing
    was lost). checked_at_read: the parts of the load checks that the reader makes itself
    (see :func:`bones.io.validate.check_asset`), from the package's ``CHECKED_AT_READ``.
    title: the format's name as notes spell it (``TITLE``, else the name). keeps_slot_layer:
    whether the writer keeps the 2D slot layer (slots, skins of attachments, the atlas, IK
    constraints, slot / draw order / deform tracks; ``KEEPS_SLOT_LAYER``); for a format that
    does not, :func:`save` notes what of it the asset loses."""

    name: str
    suffixes: tuple[str, ...]
    sniff: Callable[[bytes], bool]
    read: Reader | None
    write: Writer | None
    checked_at_read: frozenset[str] = frozenset()
    title: str = ""
    keeps_slot_layer: bool = False

    @classmethod
    def of(cls, module: ModuleType) -> Format:
        """The format that a ``bones.io.<name>`` package describes."""
        return cls(module.NAME, module.SUFFIXES, module.sniff, getattr(module, "read", None),
                   getattr(module, "write", None),
                   frozenset(getattr(module, "CHECKED_AT_READ", ())),
                   getattr(module, "TITLE", module.NAME),
                   getattr(module, "KEEPS_SLOT_LAYER", False))


FORMATS: list[Format] = [Format.of(m) for m in (tutorial, bvh, gltf, native, dragonbones, spine)]

_SNIFF_BYTES = 4096


def format_named(name: str) -> Format:
    """The registered format called `name`."""
    for f in FORMATS:
        if f.name == name:
            return f
    raise ValueError(f"unknown format {name!r}; known: {', '.join(f.name for f in FORMATS)}")


def format_for_suffix(path: str | os.PathLike) -> Format | None:
    """The registered format with the longest suffix that ends `path`'s file name
    (case-insensitive), or None: ``hero_ske.json`` is DragonBones' ``_ske.json`` rather than
    the native ``.json``. Between formats declaring the same suffix, the first registered wins
    (``.json`` is the native format's; Spine JSON is saved by naming ``format="spine"``)."""
    name = (path if isinstance(path, Path) else Path(path)).name.lower()
    best: Format | None = None
    best_length = 0
    for f in FORMATS:
        for suffix in f.suffixes:
            if best_length < len(suffix) < len(name) and name.endswith(suffix):
                best, best_length = f, len(suffix)
    return best


def detect(path: str | os.PathLike) -> Format:
    """The format of an existing file: by its suffix, unless its content says another."""
    p = path if isinstance(path, Path) else Path(path)
    fd = os.open(p, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    try:
        head = os.read(fd, _SNIFF_BYTES)
    finally:
        os.close(fd)
    guess = format_for_suffix(p)
    if guess is not None and guess.sniff(head):
        return guess
    sniffed = next((f for f in FORMATS if f.read is not None and f.sniff(head)), None)
    if sniffed is not None:
        return sniffed
    if guess is not None:
        return guess
    raise FormatError(f"unknown file format (suffix {p.suffix!r}); known: "
                      + ", ".join(f"{f.name} ({' '.join(f.suffixes)})" for f in FORMATS), p)


def load(path: str | os.PathLike, *, strict: bool = False, format: str | None = None,
         **options: Any) -> Asset:
    """Read any supported file into an Asset (skeleton, clips, skins, warnings).

    The format comes from the suffix, or from the content where the suffix lies; `format`
    forces one by name. strict=True turns the reader's warnings into FormatErrors. Further
    keyword options go to the format's reader. Whatever the format, values that would make
    forward kinematics non-finite are a FormatError naming the file and the bone, clip or
    skin (:func:`bones.io.validate.check_asset`).
    """
    import numpy as np

    from bones.io.validate import check_asset

    file = path if isinstance(path, Path) else Path(path)
    fmt = format_named(format) if format else detect(file)
    if fmt.read is None:
        raise FormatError(f"bones can write {fmt.name} files but not read them", path)
    with np.errstate(all="ignore"):  # what overflows is refused below, not warned about
        asset = fmt.read(file, strict, **options)
        check_asset(asset, path, checked=fmt.checked_at_read)
    return asset


def save(asset: Asset, path: str | os.PathLike, *, format: str | None = None) -> list[str]:
    """Write an Asset; the format comes from the suffix unless `format` names one.

    The file is written to a temporary file and renamed, so an error loses nothing. Returns
    notes on whatever the target format could not hold (the writer's, then what of the slot
    layer a format without one drops).
    """
    p = Path(path)
    fmt = format_named(format) if format else format_for_suffix(p)
    if fmt is None:
        raise ValueError(f"cannot tell the format from suffix {p.suffix!r}; known: "
                         + ", ".join(f"{f.name} ({' '.join(f.suffixes)})" for f in FORMATS
                                     if f.write))
    if fmt.write is None:
        raise ValueError(f"bones can read {fmt.name} files but not write them")
    notes = fmt.write(asset, p)
    if not fmt.keeps_slot_layer:
        from bones.io.notes import slot_layer_notes

        notes = [*notes, *slot_layer_notes(fmt.title, asset)]
    return notes
