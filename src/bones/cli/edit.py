"""``bones edit [FILE]``: the puppet editor."""

from __future__ import annotations

import argparse

from bones.editor.controller import help_lines


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("edit", help="the puppet editor",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Open a window on a 2D skeleton (the built-in human when "
                       "no file is given) to pose it, key it and play it back.\n\nkeys:\n  "
                       + "\n  ".join(help_lines()))
    p.add_argument("file", nargs="?", help="a skeleton file (any supported 2D format)")
    p.add_argument("--mesh", help="a weighted mesh in the tutorial's mesh format, shown as "
                   "the skin")
    p.add_argument("--size", default="800x600",
                   help="window size WIDTHxHEIGHT in pixels (default 800x600)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from bones.cli.render import parse_size
    from bones.editor.display import check_session

    size = parse_size(args.size)
    check_session()         # before pygame and OpenGL load: no display is a quick one line
    from bones.editor.window import run as run_editor

    try:
        return run_editor(args.file, size, args.mesh)
    except KeyboardInterrupt:
        return 130
