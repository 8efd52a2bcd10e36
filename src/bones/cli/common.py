"""Pieces the sub-commands share: opening a file and choosing the pose to show."""

from __future__ import annotations

import argparse

from bones.io.asset import Asset
from bones.io.registry import load
from bones.pose.pose import Pose


def add_file_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="a skeleton or animation file (any supported format)")
    parser.add_argument("--strict", action="store_true",
                        help="treat the reader's warnings as errors")


def open_asset(args: argparse.Namespace) -> Asset:
    return load(args.file, strict=args.strict)


def add_clip_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--clip", help="the clip to sample (default: the first clip when "
                        "--time is given)")
    parser.add_argument("--time", type=float, help="the time in seconds to sample the clip at")


def chosen_pose(asset: Asset, clip: str | None, time: float | None
                ) -> tuple[Pose, str | None, float | None]:
    """The pose to show: the named clip (or the first one, when only a time is given) at
    `time` seconds (0 by default), or the setup pose when neither is given."""
    if clip is None and time is None:
        return asset.skeleton.rest_pose(), None, None
    if not asset.clips:
        raise ValueError(f"{asset.source}: the file has no clips to sample")
    if clip is None:
        clip = next(iter(asset.clips))
    if clip not in asset.clips:
        raise ValueError(f"{asset.source}: no clip named {clip!r}; clips: "
                         + ", ".join(asset.clips))
    t = 0.0 if time is None else time
    return asset.clips[clip].sample(t), clip, t
