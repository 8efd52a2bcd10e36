"""``bones convert IN OUT``: between any two supported formats, saying what is lost."""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from bones.cli.common import add_read_options, load_file
from bones.errors import FormatWarning
from bones.io.registry import FORMATS, load, save


def register(sub: argparse._SubParsersAction) -> None:
    known = ", ".join(f"{f.name} ({' '.join(f.suffixes)})" for f in FORMATS if f.write)
    p = sub.add_parser("convert", help="between any two supported formats",
                       description="Read IN (any supported format) and write OUT in the "
                       "format its suffix names (the longest suffix that ends the name: "
                       "hero_ske.json is DragonBones, other .json names bones' native format), "
                       "printing a note for everything OUT's format cannot hold, then what OUT "
                       f"holds as read back. Formats: {known}. Spine JSON has no suffix of its "
                       "own: write it with --to spine.")
    p.add_argument("input", metavar="IN", help="the file to read")
    p.add_argument("output", metavar="OUT", help="the file to write (atomically; never the "
                   "input itself, by any name)")
    p.add_argument("--to", dest="format", help="the output format by name, whatever the "
                   "suffix says (needed for Spine JSON: --to spine)")
    add_read_options(p)
    p.set_defaults(run=run)


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether paths `a` and `b` name one file: the same path after following symlinks, or
    the same inode (a hard link, a bind mount)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return False


def run(args: argparse.Namespace) -> int:
    if same_file(args.input, args.output):
        raise ValueError(f"{args.output} is the input file {args.input}; convert writes to "
                         "another file (nothing was written)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormatWarning)  # printed below, once each
        asset = load_file(args.input, args)
    for w in asset.warnings:
        print(f"bones: warning: {w}", file=sys.stderr)
    notes = save(asset, args.output, format=args.format)
    for n in notes:
        print(f"bones: note: {args.output}: {n}", file=sys.stderr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormatWarning)
        written = load(args.output, format=args.format)
    s = written.skeleton
    print(f"wrote {args.output} ({written.format}): {s.n_bones} bones ({s.dim}D), "
          f"{len(written.clips)} clip(s), {len(written.skins)} skin(s)"
          + (f"; {len(notes)} note(s) on what was lost" if notes else "; nothing lost"))
    return 0
