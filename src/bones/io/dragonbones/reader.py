"""Reading a DragonBones ``*_ske.json`` or ``*_ske.dbbin`` (with its ``_tex.json`` atlas)
into an Asset.

One armature becomes the asset: the first, or the one named by ``armature=``; the others
are listed in ``asset.extras["dragonbones"]["armatures"]``. The file is untrusted: it is read
once, at most :data:`MAX_FILE_BYTES`, the JSON depth-bounded; the atlas and its image only
from the file's folder (and `allow_paths`). Every failure is a :class:`bones.FormatError`
naming the file, the armature and the JSON path.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from bones.errors import Diagnostics, FormatError
from bones.ik.constraint import IKConstraint
from bones.io.asset import Asset
from bones.io.dragonbones.atlas import atlas_beside, read_atlas
from bones.io.dragonbones.build import clip_of, skeleton_of
from bones.io.dragonbones.document import Armature, Document, parse_document
from bones.io.dragonbones.fields import Place
from bones.io.dragonbones.slots import slot_layer, slot_tracks
from bones.io.files import json_loads, read_regular, resolve_reference
from bones.pose.fk import fk

#: The largest ske file read, bytes.
MAX_FILE_BYTES = 256 << 20


def read(path: Path, strict: bool = False, *, armature: str | None = None,
         atlas: str | os.PathLike | None = None,
         allow_paths: tuple[str | os.PathLike, ...] = ()) -> Asset:
    """The DragonBones file at `path` as an Asset (skeleton, clips, mesh skins, slots, atlas,
    IK constraints). strict: warnings become FormatErrors."""
    path = Path(path)
    try:
        return _read(path, strict, armature, atlas, allow_paths)
    except (TypeError, AttributeError, KeyError, IndexError, OverflowError,
            RecursionError) as e:
        raise FormatError(f"malformed DragonBones file ({type(e).__name__}: {e})"[:300],
                          path) from None


def load_document(path: Path) -> Document:
    """The parsed document of a ske JSON or dbbin file."""
    size = os.stat(path).st_size
    if size > MAX_FILE_BYTES:
        raise FormatError(f"a file of {size} bytes, more than bones reads ({MAX_FILE_BYTES})",
                          path)
    data = read_regular(path)
    if data.startswith(b"DBDT"):
        from bones.io.dragonbones.binary import parse_binary

        return parse_binary(data, path)
    return parse_document(json_loads(data, path), path)


def _read(path: Path, strict: bool, name: str | None, atlas: str | os.PathLike | None,
          allow_paths: tuple[str | os.PathLike, ...]) -> Asset:
    diag = Diagnostics(path, strict)
    doc = load_document(path)
    chosen = _choose(doc, name, path)
    place = Place(path, chosen.name, f"armature[{doc.armatures.index(chosen)}]")
    try:
        skeleton = skeleton_of(chosen)
    except ValueError as e:
        raise place.error(str(e)) from None
    atlas_path = _atlas_path(path, atlas, allow_paths)
    page_atlas = read_atlas(atlas_path, diag, allow_paths) if atlas_path is not None else None
    if atlas_path is None:
        diag.warn("no _tex.json atlas beside the file; the slots draw untextured")
    rest_world = fk(skeleton, skeleton.rest_pose())
    parts = slot_layer(chosen, skeleton, rest_world, page_atlas, place, diag)
    clips = {}
    for k, anim in enumerate(chosen.animations):
        where = place.at("animation").at(k)
        try:
            tracks, order, deforms = slot_tracks(chosen, anim, parts)
            clips[anim.name] = clip_of(chosen, skeleton, anim, slot_tracks=tracks,
                                       draw_order=order, deform_tracks=deforms)
        except ValueError as e:
            raise where.error(f"animation {anim.name!r}: {e}") from None
    extras = _extras(doc, chosen, parts.child_armatures)
    return Asset(skeleton, clips=clips, skins=parts.skins, warnings=diag.messages,
                 source=str(path), format="dragonbones", extras={"dragonbones": extras},
                 slots=parts.layer, atlas=page_atlas,
                 constraints=[_constraint(chosen, ik) for ik in chosen.ik])


def _choose(doc: Document, name: str | None, path: Path) -> Armature:
    if name is None:
        return doc.armatures[0]
    for a in doc.armatures:
        if a.name == name:
            return a
    raise FormatError(f"no armature named {name!r}; the file has "
                      + ", ".join(repr(a.name) for a in doc.armatures), path)


def _atlas_path(path: Path, atlas: str | os.PathLike | None,
                allow_paths: tuple[str | os.PathLike, ...]) -> Path | None:
    if atlas is None:
        return atlas_beside(path)
    given = Path(atlas)
    if given.is_absolute():
        return resolve_reference(given.name, given.parent, allow_paths, path)
    return resolve_reference(os.fspath(given), path.parent, allow_paths, path)


def _constraint(armature: Armature, ik: Any) -> IKConstraint:
    """A DragonBones IK constraint as bones': chain 0 aims the bone, chain 1 is a two-bone
    chain from the bone's parent whose bend side bendPositive gives (clockwise on DragonBones'
    y-down screen is clockwise, bend -1, in bones' y-up)."""
    bones_ = armature.bones
    tip = bones_[ik.bone].name
    target = bones_[ik.target].name
    mix = float(min(max(ik.weight, 0.0), 1.0))
    if ik.chain == 1 and bones_[ik.bone].parent >= 0:
        root = bones_[bones_[ik.bone].parent].name
        return IKConstraint(root, tip, target_bone=target, method="two_bone", mix=mix,
                            bend=-1.0 if ik.bend_positive else 1.0, name=ik.name)
    return IKConstraint(tip, tip, target_bone=target, method="aim", mix=mix, name=ik.name)


def _extras(doc: Document, chosen: Armature, children: list[dict[str, Any]]) -> dict[str, Any]:
    """What DragonBones knows beyond bones' model, for the writer and the curious: the
    version, the frame rate, the other armatures, per clip its playTimes and fadeInTime,
    the default animation, and the child armatures that slots show."""
    return {
        "version": doc.version,
        "name": doc.name,
        "frame_rate": chosen.frame_rate,
        "armature": chosen.name,
        "armatures": [a.name for a in doc.armatures if a is not chosen],
        "default_animation": chosen.default_animation,
        "play_times": {a.name: a.play_times for a in chosen.animations},
        "fade_in": {a.name: a.fade_in for a in chosen.animations},
        "child_armatures": children,
    }
