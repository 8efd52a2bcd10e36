"""``bones retarget SRC TARGET -o OUT [--map M.json]``: a clip moved onto another skeleton."""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Any

from bones.cli.common import add_read_options, load_file
from bones.errors import FormatWarning
from bones.retarget.profile import ROOT_MODES


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "retarget", help="a clip moved onto another skeleton",
        description="Move a clip of SRC onto the skeleton of TARGET and write TARGET's "
        "skeleton (with its meshes) and the new clip to OUT, in the format its suffix names. "
        "Bones are matched through the humanoid profile (Mixamo, CMU, Unreal, Rigify, SMPL, "
        "glTF sample rigs and side variants are recognised; --show-map prints the matches).")
    p.add_argument("source", metavar="SRC", help="the file with the clip")
    p.add_argument("target", metavar="TARGET", help="the file with the skeleton to move it to")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="the file to write")
    p.add_argument("--clip", help="the clip of SRC to move (default: every clip)")
    p.add_argument("--map", metavar="M.json", help="a JSON object of SRC bone name -> TARGET "
                   "bone name (null drops a bone) for pairs the automatic maps miss")
    p.add_argument("--reference", default="tpose",
                   help="the poses matched between the skeletons: tpose (default: both put "
                   "in a T-pose, for rigs whose rest poses differ), rest, a frame number "
                   "of the clip, or SOURCE,TARGET (e.g. rest,tpose)")
    p.add_argument("--root", default="scale", choices=ROOT_MODES,
                   help="hips motion: scaled by the leg lengths (default), kept, or in place")
    p.add_argument("--plant-feet", action="store_true",
                   help="hold the feet still where they rest on the ground in SRC")
    p.add_argument("--show-map", action="store_true",
                   help="print both bone maps before writing")
    add_read_options(p)
    p.set_defaults(run=run)


def read_map(path: str) -> dict[str, str | None]:
    """A bone map file: a JSON object of source bone name -> target bone name or null.
    ValueError naming the file and the entry otherwise."""
    from bones.io.files import json_loads

    with open(path, "rb") as f:
        data = json_loads(f.read(), path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a bone map is a JSON object of source bone -> target bone")
    for key, value in data.items():
        if value is not None and not isinstance(value, str):
            raise ValueError(f"{path}: entry {key!r}: expected a target bone name or null, "
                             f"got {value!r}")
    return data


def parse_reference(text: str) -> str | int | tuple[str | int, str]:
    """``--reference``: rest, tpose, a frame number, or SOURCE,TARGET (e.g. ``rest,tpose``)."""
    if "," in text:
        source, target = text.split(",", 1)
        return parse_reference(source), target.strip()
    text = text.strip()
    if text in ("rest", "tpose"):
        return text
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"--reference: expected rest, tpose, a frame number or SOURCE,TARGET, "
                         f"got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    import bones
    from bones.io.asset import Asset
    from bones.io.registry import save
    from bones.retarget import map_bones

    reference = parse_reference(args.reference)
    bone_map = read_map(args.map) if args.map else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormatWarning)
        source = load_file(args.source, args)
        target = load_file(args.target, args)
    for w in source.warnings + target.warnings:
        print(f"bones: warning: {w}", file=sys.stderr)
    if not source.clips:
        raise ValueError(f"{args.source}: no clip to retarget")
    names = [args.clip] if args.clip else list(source.clips)
    for name in names:
        if name not in source.clips:
            raise ValueError(f"{args.source}: no clip {name!r} (clips: "
                             f"{', '.join(source.clips)})")
    smap, tmap = map_bones(source.skeleton), map_bones(target.skeleton)
    if args.show_map:
        print(f"{args.source}:\n{smap.report()}\n\n{args.target}:\n{tmap.report()}\n")
    options: dict[str, Any] = {"map": bone_map, "reference": reference, "root": args.root,
                               "plant_feet": args.plant_feet}
    clips = {name: bones.retarget(source.clips[name], source.skeleton, target.skeleton,
                                  source_map=smap, target_map=tmap, **options)
             for name in names}
    out = Asset(target.skeleton, clips, list(target.skins), extras=dict(target.extras))
    notes = save(out, args.output)
    for n in notes:
        print(f"bones: note: {args.output}: {n}", file=sys.stderr)
    print(f"wrote {args.output}: {len(clips)} clip(s) on {target.skeleton.n_bones} bones of "
          f"{args.target}")
    return 0
