"""``bones pose FILE [--clip C] [--time T] --json``: world head and tail of every bone."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

from bones.cli.common import add_clip_arguments, add_file_argument, chosen_pose, open_asset

if TYPE_CHECKING:
    from bones.io.asset import Asset


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pose", description="Print the world head (origin) and tail (tip) of "
                       "every bone, for the setup pose or a clip sampled at a time.")
    add_file_argument(p)
    add_clip_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON (the only output format)")
    p.set_defaults(run=run)


def pose_document(asset: Asset, clip: str | None, time: float | None) -> dict:
    """The JSON document of `bones pose`: dim, clip, time, and per bone name/parent/head/tail.
    ValueError naming the first bone whose head or tail is not a finite number (JSON has no
    NaN or infinity)."""
    import numpy as np

    from bones.pose.fk import fk, heads, tails

    s = asset.skeleton
    pose, clip_name, t = chosen_pose(asset, clip, time)
    with np.errstate(over="ignore", invalid="ignore"):    # refused below, not warned about
        world = fk(s, pose)
        head, tail = heads(world), tails(world, pose.length)
    bad = ~(np.isfinite(head).all(axis=-1) & np.isfinite(tail).all(axis=-1))
    if bad.any():
        i = int(np.argmax(bad))
        when = "setup pose" if clip_name is None else f"clip {clip_name!r} at {t:g} s"
        raise ValueError(f"{asset.source}: bone {s.names[i]!r} has no finite world position "
                         f"in the {when} (head {head[i].tolist()}, tail {tail[i].tolist()}); "
                         f"{int(bad.sum())} of {s.n_bones} bones are affected")
    return {
        "dim": s.dim, "clip": clip_name, "time": t,
        "bones": [{"name": s.names[i],
                   "parent": None if s.parents[i] < 0 else s.names[s.parents[i]],
                   "head": head[i].tolist(), "tail": tail[i].tolist()}
                  for i in range(s.n_bones)],
    }


def run(args: argparse.Namespace) -> int:
    document = pose_document(open_asset(args), args.clip, args.time)
    print(json.dumps(document, indent=1, allow_nan=False))
    return 0
