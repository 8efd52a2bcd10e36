"""DragonBones texture atlases (``*_tex.json`` beside ``*_ske.json``) as a bones Atlas.

A ``_tex.json`` names one page image (``imagePath``, with ``width`` and ``height``) and its
``SubTexture`` regions: ``x``, ``y``, ``width``, ``height`` in the page, the trimmed frame
(``frameX``, ``frameY`` <= 0, ``frameWidth``, ``frameHeight``) and ``rotated`` (packed
turned a quarter clockwise). The page image is looked for at ``imagePath``, then beside the
atlas under the atlas's own name with ``.png``; where neither exists the atlas keeps the page
(its image path as named, its size from the JSON) and the regions, and the reader warns (the
renderer draws the page untextured).
"""

from __future__ import annotations

import os
from pathlib import Path

from bones.errors import Diagnostics, FormatError
from bones.io.dragonbones.fields import Place, flag, items, member, number, obj, text
from bones.io.files import json_loads, read_regular, resolve_reference
from bones.skin.atlas import Atlas, AtlasPage, AtlasRegion

#: The largest atlas JSON read, bytes.
MAX_ATLAS_BYTES = 64 << 20


def atlas_beside(ske: Path) -> Path | None:
    """The ``_tex.json`` that belongs to a ``*_ske.json`` / ``*_ske.dbbin`` (or ``X.json`` ->
    ``X_tex.json``), if it exists."""
    stem = ske.name
    for suffix in (".json", ".dbbin"):
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
    base = stem[:-4] if stem.endswith("_ske") else stem
    candidate = ske.with_name(base + "_tex.json")
    return candidate if candidate.is_file() else None


def read_atlas(path: Path, diag: Diagnostics,
               allow_paths: tuple[str | os.PathLike, ...] = ()) -> Atlas:
    """The atlas of the ``_tex.json`` at `path`. Where its page image is missing, the page
    keeps the image path as named (relative to the atlas) and the JSON's size (else the
    regions' extent), and the reader warns: the regions keep their sizes, the page draws
    untextured. FormatError where the JSON is bad."""
    size = os.stat(path).st_size
    if size > MAX_ATLAS_BYTES:
        raise FormatError(f"atlas of {size} bytes, more than bones reads "
                          f"({MAX_ATLAS_BYTES})", path)
    raw = obj(json_loads(read_regular(path), path), Place(path, None, ""))
    place = Place(path, None, "")
    image = text(raw, "imagePath", place, "")
    found = _page_image(image, path, allow_paths)
    rects = _region_rects(raw, place)
    width, height = number(raw, "width", place), number(raw, "height", place)
    if found is None:
        diag.warn(f"atlas {path.name}: page image {image or path.stem + '.png'!r} is missing; "
                  "the slots draw untextured")
        image_path = image or path.stem + ".png"
        if width <= 0 or height <= 0:
            width = max((r[2] + r[4] for r in rects), default=1.0) or 1.0
            height = max((r[3] + r[5] for r in rects), default=1.0) or 1.0
    else:
        image_path = os.path.relpath(found, path.parent)
        if width <= 0 or height <= 0:
            width, height = _png_size(found, path)
    try:
        page = AtlasPage(text(raw, "name", place, path.stem), image_path, width, height)
    except ValueError as e:
        raise place.error(str(e)) from None
    regions = []
    for p, *rect in rects:
        try:
            regions.append(AtlasRegion(rect[0], page, *rect[1:]))
        except ValueError as e:
            raise p.error(str(e)) from None
    return Atlas([page], regions)


def _region_rects(raw: dict, place: Place) -> list[tuple]:
    """The ``SubTexture`` entries as (place, name, x, y, width, height, rotated_degrees,
    offset_x, offset_y, original_width, original_height): :class:`AtlasRegion`'s fields
    after its page, in pixels as packed, offsets from the trimmed frame's lower left."""
    rects = []
    seen: set[str] = set()
    for p, r in items(member(raw, "SubTexture", place), place.at("SubTexture")):
        r = obj(r, p)
        name = text(r, "name", p)
        if name in seen:
            raise p.at("name").error(f"a second region named {name!r}")
        seen.add(name)
        w, h = number(r, "width", p), number(r, "height", p)
        rotated = flag(r, "rotated", p, False)
        fx, fy = -number(r, "frameX", p), -number(r, "frameY", p)
        fw, fh = number(r, "frameWidth", p, w), number(r, "frameHeight", p, h)
        rects.append((p, name, number(r, "x", p), number(r, "y", p), h if rotated else w,
                      w if rotated else h, 270 if rotated else 0, fx, fh - h - fy, fw, fh))
    return rects


def _page_image(image: str, atlas: Path, allow_paths: tuple[str | os.PathLike, ...]
                ) -> Path | None:
    """The page image's path: `image` relative to the atlas, else ``<atlas stem>.png``."""
    for ref in ([image] if image else []) + [atlas.stem + ".png"]:
        try:
            return resolve_reference(ref, atlas.parent, allow_paths, atlas)
        except FormatError:
            continue
    return None


def _png_size(image: Path, atlas: Path) -> tuple[float, float]:
    """Width and height from a PNG's header, for an atlas that gives no page size."""
    head = read_regular(image, 24, source=atlas) if image.stat().st_size >= 24 else b""
    if head[:8] != b"\x89PNG\r\n\x1a\n":
        raise FormatError(f"atlas gives no page size and {image.name!r} is not a PNG", atlas)
    return float(int.from_bytes(head[16:20], "big")), float(int.from_bytes(head[20:24], "big"))
