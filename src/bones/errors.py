"""The errors and warnings bones raises for bad input."""

from __future__ import annotations

import os
import reprlib
import warnings


class FormatError(ValueError):
    """A file (or text) that does not follow its format.

    The message names the file, the line (and column where it helps) and what was expected,
    as ``path:line:column: message``. The parts are kept as attributes too.
    """

    def __init__(self, message: str, path: str | os.PathLike | None = None,
                 line: int | None = None, column: int | None = None) -> None:
        self.message = message
        self.path = None if path is None else os.fspath(path)
        self.line = line
        self.column = column
        super().__init__(self._render())

    def _render(self) -> str:
        where = [self.path if self.path is not None else "<text>"]
        if self.line is not None:
            where.append(str(self.line))
            if self.column is not None:
                where.append(str(self.column))
        return ":".join(where) + ": " + self.message


def excerpt(value: object, limit: int = 60) -> str:
    """A short repr of `value` for quoting a file's content in a message: nested containers
    shown two levels deep and a few items long, strings and the whole cut near `limit`
    characters (a 5,000-digit number or a megabyte of JSON is not repeated whole)."""
    shorten = reprlib.Repr()
    shorten.maxlevel, shorten.maxlist, shorten.maxdict = 2, 6, 4
    shorten.maxstring = shorten.maxother = shorten.maxlong = limit
    try:
        text = shorten.repr(value)
    except ValueError:  # an integer beyond Python's digit limit for str()
        return "a number too long to show"
    return text if len(text) <= limit else text[: limit - 3] + "..."


class FormatWarning(UserWarning):
    """Input that a reader accepted the way the format's own tools do, but that looks wrong."""


class Diagnostics:
    """Collects a reader's warnings; with ``strict=True`` every warning is a FormatError.

    Each warning is also issued through Python's ``warnings`` module as a FormatWarning.
    """

    def __init__(self, path: str | os.PathLike | None, strict: bool = False) -> None:
        self.path = None if path is None else os.fspath(path)
        self.strict = strict
        self.messages: list[str] = []

    def error(self, message: str, line: int | None = None,
              column: int | None = None) -> FormatError:
        """A FormatError at this file and line, for the caller to raise."""
        return FormatError(message, self.path, line, column)

    def warn(self, message: str, line: int | None = None) -> None:
        """Record a warning, or raise it as a FormatError in strict mode."""
        err = self.error(message, line)
        if self.strict:
            raise err
        self.messages.append(str(err))
        warnings.warn(str(err), FormatWarning, stacklevel=3)
