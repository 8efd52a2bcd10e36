"""Reading Spine JSON (4.0-4.2, 3.8) and its ``.atlas`` into an Asset.

The jobs, one module each: :mod:`~bones.io.spine.document` (the JSON, its version and typed
fields), :mod:`~bones.io.spine.bones_section` (the skeleton),
:mod:`~bones.io.spine.skins` (slots, skins and attachments, with
:mod:`~bones.io.spine.vertices` for weighted vertices), :mod:`~bones.io.spine.atlas` (the
atlas text), :mod:`~bones.io.spine.constraints` and :mod:`~bones.io.spine.animations` (with
:mod:`~bones.io.spine.curves`).

The atlas is the file named by the ``atlas`` option, else ``NAME.atlas`` (or
``NAME.atlas.txt``) beside ``NAME.json``; without one the asset has no atlas (a warning) and
attachments' regions are not checked. Everything the file holds beyond bones' model (the
skeleton section, skin bones and constraints, transform/path/physics constraints and their
timelines, IK settings) is kept in ``asset.extras["spine"]``.

The file is untrusted: it is read at most once, whole, through :mod:`bones.io.files`; the
arrays it expands to are bounded by its size; every failure is a :class:`bones.FormatError`
naming the file, the skeleton and the JSON path.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from bones.errors import FormatError
from bones.io.asset import Asset
from bones.io.files import json_loads, read_regular, resolve_reference
from bones.io.spine import atlas as atlas_text
from bones.io.spine.animations import ClipReader
from bones.io.spine.bones_section import read_bones
from bones.io.spine.constraints import kept_constraints, read_ik
from bones.io.spine.document import Document
from bones.io.spine.skins import SkinReader, read_slots
from bones.pose.fk import fk
from bones.skin.atlas import Atlas, AtlasPage, AtlasRegion

#: The largest Spine JSON file read, bytes.
MAX_FILE_BYTES = 256 << 20


def read(path: Path, strict: bool = False, *, atlas: str | os.PathLike | None = None,
         allow_paths: list[str | os.PathLike] | tuple[str | os.PathLike, ...] = ()) -> Asset:
    """A Spine JSON file as an Asset: the skeleton (shear and inherit modes), clips (bone,
    slot, deform, draw order tracks and events), mesh Skins, the slot layer, the atlas and
    IK constraints. strict: warnings become FormatErrors. atlas: the ``.atlas`` file to use.
    allow_paths: folders besides the file's own that the atlas and its pages may lie in."""
    path = path if isinstance(path, Path) else Path(path)
    if isinstance(allow_paths, (str, os.PathLike)):
        allow_paths = (allow_paths,)
    try:
        return _read(path, strict, atlas, tuple(allow_paths))
    except (TypeError, AttributeError, OverflowError, KeyError, IndexError) as e:
        raise FormatError(f"malformed Spine JSON ({type(e).__name__}: {e})"[:300],
                          path) from None
    except (RecursionError, MemoryError) as e:
        raise FormatError(f"the file needs more than bones allows ({type(e).__name__})",
                          path) from None


def _read(path: Path, strict: bool, atlas: str | os.PathLike | None,
          allow_paths: tuple[str | os.PathLike, ...]) -> Asset:
    size = os.stat(path).st_size
    if size > MAX_FILE_BYTES:
        raise FormatError(f"a file of {size} bytes; bones reads Spine JSON of up to "
                          f"{MAX_FILE_BYTES} bytes", path)
    data = read_regular(path, name=str(path), source=path, follow_links=True)
    doc = Document(path, json_loads(data, path), len(data), strict)
    bones = read_bones(doc)
    try:
        skeleton = bones.skeleton()
    except ValueError as e:
        raise doc.error("bones", str(e)) from None
    world = fk(skeleton, skeleton.rest_pose())
    if not np.isfinite(world).all():
        raise doc.error("bones", "the setup pose's world transforms overflow")
    parsed = _atlas(doc, path, atlas, allow_paths)
    slots, slot_index = read_slots(doc, bones)
    regions = None if parsed is None else {r.name: (float(r.original_width),
                                                    float(r.original_height))
                                           for r in parsed.regions}
    layer = SkinReader(doc, bones, slots, slot_index, world, regions).read()
    constraints = read_ik(doc, bones, skeleton)
    kept = kept_constraints(doc, bones, slot_index)
    clips_reader = ClipReader(doc, bones, skeleton, layer, slot_index)
    clips = clips_reader.clips()
    extras: dict[str, Any] = {
        "skeleton": dict(doc.skeleton_info), "bone_names": list(bones.names),
        "ik": [dict(c) for c in doc.field_arr(doc.root, "ik", "")], **kept}
    if layer.skin_extras:
        extras["skins"] = layer.skin_extras
    if clips_reader.kept:
        extras["timelines"] = clips_reader.kept
    atlas_data = None if parsed is None else _bones_atlas(doc, parsed, allow_paths)
    return Asset(skeleton, clips, layer.meshes, warnings=list(doc.diag.messages),
                 source=str(path), format="spine", extras={"spine": extras},
                 slots=layer.layer, atlas=atlas_data, constraints=constraints)


def _atlas(doc: Document, path: Path, given: str | os.PathLike | None,
           allow_paths: tuple[str | os.PathLike, ...]) -> atlas_text.ParsedAtlas | None:
    """The parsed atlas: the one given, else the one beside the file, else None (warned)."""
    if given is not None:
        file = Path(given)
    else:
        stem = path.name.removesuffix(".json")
        candidates = [path.with_name(stem + ".atlas"), path.with_name(stem + ".atlas.txt")]
        file = None
        for c in (c for c in candidates if c.is_file()):
            try:
                file = resolve_reference(c.name, path.parent, allow_paths, path)
                break
            except FormatError as e:
                doc.warn("skins", f"atlas {c.name!r} beside the file: {e.message}; it is "
                         "not read")
        if file is None:
            if doc.root.get("skins"):
                doc.warn("skins", f"no atlas {candidates[0].name!r} beside the file; "
                         "attachments render untextured and their regions are not checked")
            return None
    return atlas_text.parse_atlas(atlas_text.read_atlas_text(file), file)


def _bones_atlas(doc: Document, parsed: atlas_text.ParsedAtlas,
                 allow_paths: tuple[str | os.PathLike, ...]) -> Atlas:
    """The parsed atlas as bones' Atlas. Spine gives a region's size upright (as the image
    is); a region turned by 90 or 270 degrees occupies it swapped in the page. A value
    bones' atlas classes refuse is a FormatError naming the page's or region's line."""
    pages = []
    for p in parsed.pages:
        image = atlas_text.page_image(parsed, p, allow_paths, doc.diag)
        try:
            pages.append(AtlasPage(p.name, image, p.width, p.height,
                                   "nearest" if p.filter[1].lower() == "nearest" else "linear",
                                   p.premultiplied))
        except ValueError as e:
            raise FormatError(f"atlas: {e}", parsed.path, p.line) from None
    regions = []
    for r in parsed.regions:
        turned = r.rotate in (90, 270)
        try:
            regions.append(AtlasRegion(r.name, pages[r.page], r.x, r.y,
                                       r.height if turned else r.width,
                                       r.width if turned else r.height, r.rotate,
                                       r.offset_x, r.offset_y, r.original_width,
                                       r.original_height))
        except ValueError as e:
            raise FormatError(f"atlas: {e}", parsed.path, r.line) from None
    try:
        return Atlas(pages, regions)
    except ValueError as e:
        raise FormatError(f"atlas: {e}", parsed.path) from None
