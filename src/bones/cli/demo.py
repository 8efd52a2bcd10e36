"""``bones demo``: the main job on the built-in sample."""

from __future__ import annotations

import argparse

from bones.cli.info import describe
from bones.cli.pose import pose_document
from bones.samples import human


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job on built-in sample data",
                       description="Show the built-in human: its bone tree and the world "
                       "head and tail of every bone in its setup pose.")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    asset = human()
    print(describe(asset))
    print("setup pose (world head -> tail):")
    for bone in pose_document(asset, None, None)["bones"]:
        head = ", ".join(f"{v:8.3f}" for v in bone["head"])
        tail = ", ".join(f"{v:8.3f}" for v in bone["tail"])
        print(f"  {bone['name']:<10} ({head}) -> ({tail})")
    return 0
