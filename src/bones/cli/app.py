"""The ``bones`` command: one sub-command per module, errors as one line and exit status 2."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

from bones.cli import convert, demo, dump, edit, info, pose, render, skin
from bones.errors import FormatError, FormatWarning

#: Modules that each add one sub-command with ``register(subparsers)``, in --help order.
COMMANDS = [info, dump, pose, skin, convert, render, edit, demo]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bones", description="Skeletal animation: inspect, convert, pose, skin, render "
        "and edit bone files.")
    from bones import __version__

    parser.add_argument("--version", action="version", version=f"bones {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 success, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", FormatWarning)
            warnings.showwarning = _show_warning
            return int(args.run(args) or 0)
    except (FormatError, ValueError, KeyError, OSError) as e:
        message = e.args[0] if isinstance(e, KeyError) and e.args else e
        if isinstance(e, OSError) and e.filename:
            message = f"{e.filename}: {e.strerror}"
        print(f"bones: error: {message}", file=sys.stderr)
        return 2


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A FormatWarning as one line (it names the file and line it is about); other
    warnings as Python prints them."""
    if issubclass(category, FormatWarning):
        print(f"bones: warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


if __name__ == "__main__":
    sys.exit(main())
