"""``bones pose FILE [--clip C] [--time T] --json``: world head and tail of every bone."""

from __future__ import annotations

import argparse
import json

from bones.cli.common import add_clip_arguments, add_file_argument, chosen_pose, open_asset
from bones.io.asset import Asset
from bones.pose.fk import fk, heads, tails


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pose", help="world head and tail of every bone",
                       description="Print the world head (origin) and tail (tip) of every "
                       "bone, for the setup pose or a clip sampled at a time.")
    add_file_argument(p)
    add_clip_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON (the only output format)")
    p.set_defaults(run=run)


def pose_document(asset: Asset, clip: str | None, time: float | None) -> dict:
    """The JSON document of `bones pose`: dim, clip, time, and per bone name/parent/head/tail."""
    s = asset.skeleton
    pose, clip_name, t = chosen_pose(asset, clip, time)
    world = fk(s, pose)
    head, tail = heads(world), tails(world, pose.length)
    return {
        "dim": s.dim, "clip": clip_name, "time": t,
        "bones": [{"name": s.names[i],
                   "parent": None if s.parents[i] < 0 else s.names[s.parents[i]],
                   "head": [float(v) for v in head[i]], "tail": [float(v) for v in tail[i]]}
                  for i in range(s.n_bones)],
    }


def run(args: argparse.Namespace) -> int:
    print(json.dumps(pose_document(open_asset(args), args.clip, args.time), indent=1))
    return 0
