"""Which files a batch reads: files, folders (searched recursively by suffix), glob patterns
and manifests (``@LIST``: a text file naming one input per line), each with the relative path
its outputs take under the output folder."""

from __future__ import annotations

import glob
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

#: The prefix that makes an input a manifest: ``@library.txt``.
MANIFEST_PREFIX = "@"
_GLOB_CHARS = frozenset("*?[")


@dataclass(frozen=True)
class Input:
    """One file of a batch: `path` to read, `rel` the relative path (POSIX, with the input's
    suffix) that names its outputs under the output folder."""

    path: Path
    rel: PurePosixPath


def readable_suffixes() -> tuple[str, ...]:
    """The suffixes of every format bones reads (lower case, with the dot)."""
    from bones.io.registry import FORMATS

    return tuple(s for f in FORMATS if f.read is not None for s in f.suffixes)


def discover(inputs: Sequence[str | os.PathLike], *, suffixes: Iterable[str] | None = None,
             exclude: str | os.PathLike | None = None) -> list[Input]:
    """Every file the inputs name, in a stable order, each once.

    A file is taken whatever its suffix; a folder gives the files below it whose suffix is
    one of `suffixes` (default: every format bones reads), named relative to the folder; a
    glob pattern (``*``, ``?``, ``[``; ``**`` recurses) gives the files it matches, named by
    their file name; ``@LIST`` reads LIST, one input per line (blank lines and ``#``
    comments skipped; relative paths are relative to LIST's folder). `exclude`: a folder
    whose files are never taken (the batch's output folder). FileNotFoundError for an input
    that names nothing.
    """
    wanted = tuple(s.lower() if s.startswith(".") else "." + s.lower()
                   for s in (suffixes or readable_suffixes()))
    skip = Path(exclude).resolve() if exclude is not None else None
    found: dict[Path, Input] = {}
    for given in inputs:
        for item in _expand(os.fspath(given), wanted, base=None):
            real = item.path.resolve()
            if skip is not None and real.is_relative_to(skip):
                continue
            found.setdefault(real, item)
    return sorted(found.values(), key=lambda i: (str(i.rel), str(i.path)))


def _expand(text: str, suffixes: tuple[str, ...], base: Path | None) -> list[Input]:
    """The files one input names (see :func:`discover`); `base` resolves relative paths
    read from a manifest."""
    if text.startswith(MANIFEST_PREFIX):
        return _read_manifest(_resolve(text[len(MANIFEST_PREFIX):], base), suffixes)
    path = _resolve(text, base)
    if _GLOB_CHARS & set(text):
        matches = [Path(m) for m in sorted(glob.glob(os.fspath(path), recursive=True))]
        files = [m for m in matches if m.is_file()]
        if not files:
            raise FileNotFoundError(2, "no file matches the pattern", text)
        return [Input(m, PurePosixPath(m.name)) for m in files]
    if path.is_dir():
        files = sorted(p for p in path.rglob("*")
                       if p.suffix.lower() in suffixes and p.is_file()
                       and not p.name.startswith("."))
        return [Input(p, PurePosixPath(p.relative_to(path).as_posix())) for p in files]
    if path.is_file():
        return [Input(path, PurePosixPath(path.name))]
    raise FileNotFoundError(2, "no such file or folder", text)


def _resolve(text: str, base: Path | None) -> Path:
    path = Path(text).expanduser()
    return path if base is None or path.is_absolute() else base / path


def _read_manifest(path: Path, suffixes: tuple[str, ...]) -> list[Input]:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: a manifest is a UTF-8 text file, one input per line"
                         ) from None
    items: list[Input] = []
    for line in text.splitlines():
        entry = line.strip()
        if entry and not entry.startswith("#"):
            items.extend(_expand(entry, suffixes, base=path.parent))
    return items

