"""``bones dump FILE``: the skeleton (and keyframes) in the tutorial's text format."""

from __future__ import annotations

import argparse
import sys

from bones.cli.common import add_file_argument, open_asset


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("dump", description="Print the file's skeleton in the tutorial's text "
                       "format ('#' × depth, x y angle length childCount flags name), as the "
                       "tutorial's boneDumpTree does, each bone followed by its keyframe "
                       "triples (time ms, angle, length) from the file's clip 'animation' "
                       "(or its first clip).")
    add_file_argument(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from bones.io.tutorial import text as tutorial
    from bones.io.tutorial.asset import asset_keys

    asset = open_asset(args)
    keys, notes = asset_keys(asset) if asset.skeleton.dim == 2 else ({}, [])
    sys.stdout.write(tutorial.format_skeleton(asset.skeleton, keys))
    for note in notes:
        print(f"bones: note: {note}", file=sys.stderr)
    return 0
