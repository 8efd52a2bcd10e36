"""Pieces the sub-commands share: opening a file and choosing the pose to show.

Light to import (argparse only): the readers, NumPy and the kernels load when a command runs.
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bones.io.asset import Asset
    from bones.pose.pose import Pose

#: The skinning methods of ``--method`` (:data:`bones.skin.skin.METHODS`, named here so that
#: reading the command line does not load the skinning kernels).
SKINNING_METHODS = ("lbs", "dqs")


def add_read_options(parser: argparse.ArgumentParser) -> None:
    """The options of every command that reads a file: --strict and --allow-path."""
    parser.add_argument("--strict", action="store_true",
                        help="treat the reader's warnings as errors")
    parser.add_argument("--allow-path", dest="allow_paths", action="append", metavar="DIR",
                        help="a folder outside the file's own that the files it names (glTF "
                        "buffers and images) may be read from; repeatable")


def read_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword options for :func:`bones.load` that :func:`add_read_options` gathered
    (``allow_paths`` only where --allow-path was given)."""
    options: dict[str, Any] = {"strict": args.strict}
    if args.allow_paths:
        options["allow_paths"] = list(args.allow_paths)
    return options


def load_file(path: str, args: argparse.Namespace) -> Asset:
    """The file at `path` read with the options of :func:`add_read_options`."""
    from bones.io.registry import load

    return load(path, **read_options(args))


def add_file_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="a skeleton or animation file (any supported format)")
    add_read_options(parser)


def open_asset(args: argparse.Namespace) -> Asset:
    return load_file(args.file, args)


def add_clip_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--clip", help="the clip to sample (default: the first clip when "
                        "--time is given)")
    parser.add_argument("--time", type=finite_float,
                        help="the time in seconds to sample the clip at")


def finite_float(text: str) -> float:
    """An argparse type: a finite number (``--time -1`` is a value; ``nan`` and ``inf``
    are refused)."""
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(text)
    return value


finite_float.__name__ = "finite number"     # argparse's "invalid finite number value: 'x'"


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
