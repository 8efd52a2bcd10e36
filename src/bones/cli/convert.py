"""``bones convert IN OUT``: between any two supported formats, saying what is lost."""

from __future__ import annotations

import argparse
import sys
import warnings

from bones.errors import FormatWarning
from bones.io.registry import FORMATS, load, save


def register(sub: argparse._SubParsersAction) -> None:
    known = ", ".join(f"{f.name} ({' '.join(f.suffixes)})" for f in FORMATS if f.write)
    p = sub.add_parser("convert", help="between any two supported formats",
                       description="Read IN (any supported format) and write OUT in the "
                       "format its suffix names, printing a note for everything OUT's format "
                       f"cannot hold. Formats: {known}.")
    p.add_argument("input", metavar="IN", help="the file to read")
    p.add_argument("output", metavar="OUT", help="the file to write (atomically)")
    p.add_argument("--to", dest="format", help="the output format by name, whatever the "
                   "suffix says")
    p.add_argument("--strict", action="store_true",
                   help="treat the reader's warnings as errors")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormatWarning)  # printed below, once each
        asset = load(args.input, strict=args.strict)
    notes = save(asset, args.output, format=args.format)
    for w in asset.warnings:
        print(f"warning: {w}", file=sys.stderr)
    for n in notes:
        print(f"note: {args.output}: {n}", file=sys.stderr)
    s = asset.skeleton
    print(f"wrote {args.output}: {s.n_bones} bones ({s.dim}D), {len(asset.clips)} clip(s), "
          f"{len(asset.skins)} skin(s)" + (f"; {len(notes)} note(s) on what was lost"
                                           if notes else "; nothing lost"))
    return 0
