"""``bones info FILE``: what is in a file."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from bones.cli.common import add_file_argument, open_asset

if TYPE_CHECKING:
    from bones.io.asset import Asset


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", description="Print what a file holds: its bones as a tree, "
                       "its clips with durations and key counts, its skins, and the "
                       "reader's warnings.")
    add_file_argument(p)
    p.set_defaults(run=run)


def describe(asset: Asset) -> str:
    """A human-readable summary of an asset."""
    s = asset.skeleton
    lines = [f"file: {asset.source}", f"format: {asset.format}", f"dimension: {s.dim}D",
             f"bones: {s.n_bones} (roots: {', '.join(s.root_names) or 'none'}; "
             f"{len(s.levels)} levels)"]
    for i in s.tree_order:
        limits = ""
        if s.dim == 2 and (s.min_angle[i] > -float("inf") or s.max_angle[i] < float("inf")):
            limits = f" limits [{s.min_angle[i]:.4f}, {s.max_angle[i]:.4f}]"
        flags = f" flags {int(s.flags[i])}" if s.flags[i] else ""
        lines.append(f"  {'  ' * s.depth(i)}{s.names[i]} (id {i}, length "
                     f"{s.rest_length[i]:.4g}{flags}{limits})")
    lines.append(f"clips: {len(asset.clips)}")
    for name, clip in asset.clips.items():
        lines.append(f"  {name}: {clip.duration:.4f} s, {clip.key_count} keys")
        for track in clip.morph_tracks:
            lines.append(f"    weights of {track.mesh!r}: {track.key_count} keys of "
                         f"{track.n_targets} targets, {track.interpolation}, "
                         f"{track.times[0]:.4f}..{track.end:.4f} s")
    lines.append(f"skins: {len(asset.skins)}")
    for k, skin in enumerate(asset.skins):
        lines.append(f"  {k}: {skin.describe()}")
        if skin.morphs is not None:
            lines.append(f"    morph targets of {skin.morph_key!r}: "
                         f"{skin.morphs.n_targets}")
            lines.extend(f"      {line}" for line in skin.morphs.describe())
    lines.extend(describe_slots(asset))
    lines.append(f"warnings: {len(asset.warnings)}")
    lines.extend(f"  {w}" for w in asset.warnings)
    return "\n".join(lines)


def _attachment(att: Any) -> str:
    """One attachment in a few words: its kind and what it shows."""
    kind = type(att).__name__.removesuffix("Attachment").lower()
    if kind == "region":
        return f"region {att.image!r} {att.width:g}x{att.height:g}"
    if kind == "mesh":
        linked = f", linked to {att.parent!r}" if att.parent is not None else ""
        return f"mesh {att.image!r} (skin {att.skin}{linked})"
    if kind == "boundingbox":
        return "bounding box"
    return kind


def describe_slots(asset: Asset) -> list[str]:
    """Lines on an asset's slots (draw order, bone, blend, setup attachment), its skins of
    attachments, its atlas pages and its IK constraints; none where it has none."""
    lines: list[str] = []
    layer = asset.slots
    if layer is not None:
        s = asset.skeleton
        lines.append(f"slots: {layer.n_slots} (in setup draw order)")
        for i, slot in enumerate(layer.slots):
            extra = "" if slot.blend == "normal" else f", {slot.blend}"
            extra += "" if slot.dark is None else ", two-colour tint"
            lines.append(f"  {i}: {slot.name} on {s.names[slot.bone]}{extra}, shows "
                         f"{slot.attachment!r}")
        lines.append(f"slot skins: {', '.join(layer.skins)}")
        for name, table in layer.skins.items():
            lines.append(f"  {name}: {len(table)} attachments")
            for (i, att_name), att in sorted(table.items(), key=lambda kv: kv[0]):
                lines.append(f"    {layer.slots[i].name}/{att_name}: {_attachment(att)}")
    atlas = asset.atlas
    if atlas is not None:
        lines.append(f"atlas: {len(atlas.pages)} pages, {len(atlas.regions)} regions")
        for page in atlas.pages:
            pm = ", premultiplied" if page.premultiplied else ""
            lines.append(f"  {page.name}: {page.width:g}x{page.height:g} {page.image_path!r}"
                         f"{pm}")
    if asset.constraints:
        lines.append(f"IK constraints: {len(asset.constraints)}")
        for c in asset.constraints:
            target = c.target_bone if c.target_bone is not None else "a point"
            lines.append(f"  {c.label()}: {c.root} .. {c.tip} toward {target}, "
                         f"{c.method or 'default'}, mix {c.mix:g}")
    return lines


def run(args: argparse.Namespace) -> int:
    print(describe(open_asset(args)))
    return 0
