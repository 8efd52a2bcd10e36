"""``bones demo``: the main job on the built-in sample."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from bones.cli.info import describe
from bones.cli.pose import pose_document


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", description="Show the built-in human: its bone tree and the world "
                       "head and tail of every bone in its setup pose; then render its "
                       "walk cycle, skinned, to a GIF and an MP4.")
    p.add_argument("--output-dir", default=str(Path(tempfile.gettempdir()) / "bones-demo"),
                   help="where to write walk.gif and walk.mp4 (default: %(default)s)")
    p.add_argument("--size", default="320x320", help="WIDTHxHEIGHT of the videos")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from bones.cli.render import parse_size
    from bones.samples import animated_human, human

    size = parse_size(args.size)
    asset = human()
    print(describe(asset))
    print("setup pose (world head -> tail):")
    for bone in pose_document(asset, None, None)["bones"]:
        head = ", ".join(f"{v:8.3f}" for v in bone["head"])
        tail = ", ".join(f"{v:8.3f}" for v in bone["tail"])
        print(f"  {bone['name']:<10} ({head}) -> ({tail})")

    from bones.render.frames import export_animation
    from bones.render.scene import View

    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    walker = animated_human()
    view = View(grid=True)
    for name in ("walk.gif", "walk.mp4"):
        result = export_animation(walker, out / name, fps=30, size=size, view=view,
                                  progress=True)
        print(f"rendered the walk cycle ({result.frames} frames, {size[0]}x{size[1]}): "
              f"{result.paths[0].resolve()}")
    return 0
