"""The ``bones`` command: one sub-command per module, errors as one line and exit status 2.

A command's module is imported only when that command runs (or shows its ``--help``), so
``bones info`` pays for the tutorial reader and NumPy, never for the renderer or the editor.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import warnings
from collections.abc import Collection, Sequence
from typing import NoReturn

from bones.errors import FormatError, FormatWarning

#: Every sub-command: its name -> (the module that registers it, its one-line summary), in
#: ``--help`` order. Each module has ``register(subparsers)`` and is light to import: it loads
#: its heavy modules inside its ``run``.
COMMANDS: dict[str, tuple[str, str]] = {
    "info": ("bones.cli.info", "what is in a file: bones, clips, skins, warnings"),
    "dump": ("bones.cli.dump", "the skeleton (and keyframes) in the tutorial's text format"),
    "pose": ("bones.cli.pose", "world head and tail of every bone"),
    "skin": ("bones.cli.skin", "deformed vertex positions of a skin, saved as .npy"),
    "convert": ("bones.cli.convert", "between any two supported formats"),
    "render": ("bones.cli.render", "render to .png, .gif, .mp4 or a sprite sheet"),
    "edit": ("bones.cli.edit", "the puppet editor"),
    "demo": ("bones.cli.demo", "the main job on built-in sample data"),
    "batch": ("bones.cli.batch", "many files at once on Dask: convert, features, render, ..."),
    "retarget": ("bones.cli.retarget", "a clip moved onto another skeleton"),
    "import-positions": ("bones.cli.import_positions",
                         "joint positions or SMPL parameters to an animation file"),
    "view": ("bones.cli.view", "the file live in a browser"),
}

#: A negative number as argparse should read it: a value, not an option (``--time -1``,
#: ``--time -2.5e-3``, ``--time -inf``); argparse itself knows only ``-1`` and ``-.5``.
_NEGATIVE_NUMBER = re.compile(r"^-(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$|^-(?:inf|infinity|nan)$",
                              re.IGNORECASE)


class UsageError(ValueError):
    """A command line argparse cannot read; `prog` is the (sub-)command it belongs to."""

    def __init__(self, prog: str, message: str) -> None:
        super().__init__(message)
        self.prog = prog


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors raise :class:`UsageError` (printed as one line with
    exit status 2 by :func:`main`, not a usage dump) and which reads negative numbers as
    values."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        raise UsageError(self.prog, message)


class _Subcommands:
    """The sub-parsers as a command's ``register`` sees them: the parser it adds gets its
    one-line summary in ``bones --help`` from :data:`COMMANDS`."""

    def __init__(self, action: argparse._SubParsersAction, summary: str) -> None:
        self._action, self._summary = action, summary

    def add_parser(self, name: str, **kwargs) -> argparse.ArgumentParser:
        kwargs["help"] = self._summary
        return self._action.add_parser(name, **kwargs)


def chosen_command(argv: Sequence[str]) -> str | None:
    """The sub-command `argv` names: its first word that is not an option (``bones`` itself
    takes no option with a value), or None."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(full: Collection[str] = tuple(COMMANDS)) -> Parser:
    """The ``bones`` parser with the sub-commands named in `full` registered in full (every
    one by default) and the others as their one-line entries in ``bones --help``."""
    from bones import __version__

    parser = Parser(prog="bones", description="Skeletal animation: inspect, convert, pose, "
                    "skin, render and edit bone files.")
    parser.add_argument("--version", action="version", version=f"bones {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module, summary) in COMMANDS.items():
        if name in full:
            importlib.import_module(module).register(_Subcommands(sub, summary))
        else:
            sub.add_parser(name, help=summary, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 success, 2 bad input)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    command = chosen_command(argv)
    try:
        parser = build_parser([command] if command in COMMANDS else [])
        args = parser.parse_args(argv)
        if not getattr(args, "json", False):
            from bones.cli.compile_notice import install_on_terminal

            install_on_terminal(sys.stderr)
        with warnings.catch_warnings():
            warnings.simplefilter("always", FormatWarning)
            warnings.showwarning = _show_warning
            return int(args.run(args) or 0)
    except (FormatError, ValueError, KeyError, OSError) as e:
        print(error_line(e), file=sys.stderr)
        return 2


def error_line(e: BaseException) -> str:
    """The one line the command prints for an error: ``bones: error: MESSAGE``, with a
    KeyError's message unquoted and an OSError as 'file: reason'; a command line argparse
    cannot read as ``bones COMMAND: error: MESSAGE (see bones COMMAND --help)``."""
    if isinstance(e, UsageError):
        return f"{e.prog}: error: {e.args[0]} (see {e.prog} --help)"
    if isinstance(e, KeyError) and e.args:
        message = str(e.args[0])
    elif isinstance(e, OSError) and e.filename:
        message = f"{e.filename}: {e.strerror}"
    else:
        message = str(e)
    return "bones: error: " + " ".join(message.splitlines())


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A FormatWarning as one line (it names the file and line it is about); other
    warnings as Python prints them."""
    if issubclass(category, FormatWarning):
        print(f"bones: warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


if __name__ == "__main__":
    sys.exit(main())
