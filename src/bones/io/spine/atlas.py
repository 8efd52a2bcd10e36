"""Spine's texture atlas text files (``.atlas``): pages of packed images and their regions.

Both line formats of the public atlas format page are read:

- 4.0 and later: a page's image name, its fields (``size: w, h``, ``format``, ``filter: min,
  mag``, ``repeat``, ``pma: true``), then each region's name and fields (``bounds: x, y, w,
  h``, ``offsets: left, bottom, original w, original h``, ``rotate: false | true | 90 | 180 |
  270``, ``index``, ``split``, ``pad`` and custom ones, kept);
- before 4.0: the same page fields, and regions with ``rotate``, ``xy: x, y``, ``size: w,
  h``, ``orig: w, h``, ``offset: x, y``, ``index``.

A blank line ends a page. ``rotate: true`` means 90 degrees. Pixel values are kept as the
packer wrote them (x right, y down from the page's top-left corner).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from bones.errors import Diagnostics, FormatError, excerpt
from bones.io.files import read_regular, resolve_reference
from bones.skin.atlas import Atlas

#: The largest atlas file read, bytes.
MAX_ATLAS_BYTES = 64 << 20
_ROTATIONS = {"false": 0, "true": 90, "0": 0, "90": 90, "180": 180, "270": 270}
_INT_FIELDS = {"size": 2, "bounds": 4, "offsets": 4, "xy": 2, "orig": 2, "offset": 2,
               "index": 1, "split": 4, "pad": 4}


@dataclass
class ParsedRegion:
    """One region as the file gives it (pixels)."""

    name: str
    page: int
    line: int
    x: int = 0
    y: int = 0
    width: int = 0
    height: int = 0
    rotate: int = 0
    offset_x: int = 0
    offset_y: int = 0
    original_width: int | None = None
    original_height: int | None = None
    index: int = -1
    values: dict[str, list[int] | str] = field(default_factory=dict)


@dataclass
class ParsedPage:
    """One page: its image name, size, filters and whether its colours are premultiplied."""

    name: str
    line: int
    width: int = 0
    height: int = 0
    format: str = "RGBA8888"
    filter: tuple[str, str] = ("Nearest", "Nearest")
    repeat: str = "none"
    premultiplied: bool = False


@dataclass
class ParsedAtlas:
    """An atlas file's pages and regions, in file order."""

    path: Path
    pages: list[ParsedPage]
    regions: list[ParsedRegion]


def read_atlas_text(path: Path) -> str:
    """The atlas file's text (UTF-8, a byte-order mark skipped), at most MAX_ATLAS_BYTES."""
    size = os.stat(path).st_size
    if size > MAX_ATLAS_BYTES:
        raise FormatError(f"atlas of {size} bytes; bones reads atlases of up to "
                          f"{MAX_ATLAS_BYTES} bytes", path)
    data = read_regular(path, name=str(path), source=path, follow_links=True)
    try:
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as e:
        raise FormatError(f"not UTF-8 text (byte {e.start})", path) from None


def parse_atlas(text: str, path: Path) -> ParsedAtlas:
    """The pages and regions of atlas `text` (from `path`, named in errors with the line)."""
    pages: list[ParsedPage] = []
    regions: list[ParsedRegion] = []
    page: ParsedPage | None = None
    region: ParsedRegion | None = None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            page = region = None
            continue
        key, colon, value = line.partition(":")
        if not colon:
            if page is None:
                page = ParsedPage(line, number)
                pages.append(page)
            else:
                region = ParsedRegion(line, len(pages) - 1, number)
                regions.append(region)
            continue
        if page is None:
            raise FormatError(f"field {key.strip()!r} before any page name", path, number)
        _set_field(region if region is not None else page, key.strip(), value.strip(), path,
                   number)
    for r in regions:
        if r.original_width is None:
            r.original_width, r.original_height = r.width, r.height
    return ParsedAtlas(path, pages, regions)


def _ints(value: str, count: int, key: str, path: Path, line: int) -> list[int]:
    parts = [p.strip() for p in value.split(",")]
    try:
        numbers = [int(p) for p in parts]
    except ValueError:
        raise FormatError(f"{key}: expected {count} integer(s), got {excerpt(value)}", path,
                          line) from None
    if len(numbers) != count:
        raise FormatError(f"{key}: expected {count} integer(s), got {len(numbers)}", path,
                          line)
    return numbers


def _set_field(item: ParsedPage | ParsedRegion, key: str, value: str, path: Path,
               line: int) -> None:
    if isinstance(item, ParsedPage):
        if key == "size":
            item.width, item.height = _ints(value, 2, key, path, line)
        elif key == "format":
            item.format = value
        elif key == "filter":
            parts = [p.strip() for p in value.split(",")]
            if len(parts) != 2:
                raise FormatError(f"filter: expected min, mag, got {excerpt(value)}", path,
                                  line)
            item.filter = (parts[0], parts[1])
        elif key == "repeat":
            item.repeat = value
        elif key == "pma":
            item.premultiplied = _boolean(value, key, path, line)
        return  # other page fields (scale) carry nothing bones uses
    if key == "rotate":
        if value not in _ROTATIONS:
            raise FormatError(f"rotate: expected true, false, 90, 180 or 270, got "
                              f"{excerpt(value)}", path, line)
        item.rotate = _ROTATIONS[value]
    elif key in ("bounds", "xy", "size", "offsets", "orig", "offset", "index"):
        numbers = _ints(value, _INT_FIELDS[key], key, path, line)
        if key == "bounds":
            item.x, item.y, item.width, item.height = numbers
        elif key == "xy":
            item.x, item.y = numbers
        elif key == "size":
            item.width, item.height = numbers
        elif key == "offsets":
            item.offset_x, item.offset_y, item.original_width, item.original_height = numbers
        elif key == "orig":
            item.original_width, item.original_height = numbers
        elif key == "offset":
            item.offset_x, item.offset_y = numbers
        else:
            item.index = numbers[0]
    else:
        item.values[key] = value


def _boolean(value: str, key: str, path: Path, line: int) -> bool:
    if value not in ("true", "false"):
        raise FormatError(f"{key}: expected true or false, got {excerpt(value)}", path, line)
    return value == "true"


def page_image(parsed: ParsedAtlas, page: ParsedPage, allow_paths: tuple, diag: Diagnostics
               ) -> str:
    """The path of a page's image, relative to the atlas's folder where it lies inside it
    (absolute where `allow_paths` let it lie elsewhere); "" (no image), with a warning that
    the page renders untextured, where the name is refused or missing."""
    folder = parsed.path.parent
    try:
        found = resolve_reference(page.name, folder, allow_paths, parsed.path)
    except FormatError as e:
        diag.warn(f"atlas {parsed.path.name!r} line {page.line}, page {page.name!r}: "
                  f"{e.message}; the page renders untextured")
        return ""
    relative = os.path.relpath(found, os.path.realpath(folder))
    return os.fspath(found) if relative.startswith("..") else relative


def format_atlas(atlas: Atlas) -> str:
    """`atlas` in the 4.0 line format (regions' sizes upright, as Spine gives them)."""
    lines: list[str] = []
    for page in atlas.pages:
        if lines:
            lines.append("")
        lines += [page.name, f"\tsize: {page.width:g}, {page.height:g}",
                  f"\tfilter: {page.filter.capitalize()}, {page.filter.capitalize()}"]
        if page.premultiplied:
            lines.append("\tpma: true")
        for r in atlas.regions:
            if r.page is not page:
                continue
            w, h = (r.height, r.width) if r.rotated_degrees in (90, 270) else (r.width,
                                                                                r.height)
            lines += [r.name, f"\tbounds: {r.x:g}, {r.y:g}, {w:g}, {h:g}"]
            if (r.offset_x, r.offset_y, r.original_width, r.original_height) != (0, 0, w, h):
                lines.append(f"\toffsets: {r.offset_x:g}, {r.offset_y:g}, "
                             f"{r.original_width:g}, {r.original_height:g}")
            if r.rotated_degrees:
                lines.append(f"\trotate: {r.rotated_degrees}")
    return "\n".join(lines) + "\n"
