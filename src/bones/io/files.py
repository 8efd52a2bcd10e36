"""Safe file access for every reader and writer: atomic writes that never truncate what the
user had, and bounded parsing of untrusted input."""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
from pathlib import Path


def _new_file_mode() -> int:
    """The permission bits an ordinary new file gets here: 0o666 less the umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to a temporary file beside `path`, flush it to disk, then rename it over
    `path`. An existing file keeps its permission bits; a new one gets the usual ones."""
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        try:
            mode = target.stat().st_mode & 0o7777
        except FileNotFoundError:
            mode = _new_file_mode()
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """UTF-8 text written as :func:`write_bytes_atomic` does."""
    write_bytes_atomic(path, text.encode("utf-8"))


#: The deepest nesting of arrays and objects a JSON document bones reads may have. Real files
#: nest about ten deep; Python's json module would raise RecursionError near a thousand.
JSON_MAX_DEPTH = 200


_JSON_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)


def json_depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in JSON text (brackets inside strings do not
    count). Linear in the text's length, vectorised and never recursive."""
    import numpy as np

    code = np.frombuffer(_JSON_STRING.sub('""', text).encode("utf-8", "replace"), np.uint8)
    step = ((code == ord("[")) | (code == ord("{"))).astype(np.int64)
    step -= (code == ord("]")) | (code == ord("}"))
    return int(np.cumsum(step).max(initial=0))


def json_loads(data: bytes | str, path: str | os.PathLike | None,
               max_depth: int = JSON_MAX_DEPTH) -> object:
    """Parse JSON from an untrusted file: a UTF-8 byte-order mark is skipped; text that is not
    UTF-8, not JSON, or nested deeper than `max_depth` is a FormatError naming `path` (and the
    line and column where the JSON parser stopped)."""
    from bones.errors import FormatError

    if isinstance(data, bytes):
        try:
            data = data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise FormatError(f"not UTF-8 text (byte {e.start})", path) from None
    data = data.removeprefix("\ufeff")
    if data.count("[") + data.count("{") > max_depth and json_depth(data) > max_depth:
        raise FormatError(f"JSON nested deeper than {max_depth} levels", path)
    try:
        return json.loads(data)
    except json.JSONDecodeError as e:
        raise FormatError(f"not valid JSON: {e.msg}", path, e.lineno, e.colno) from None
    except (RecursionError, ValueError) as e:
        raise FormatError(f"not valid JSON: {e}", path) from None


# ------------------------------------------------------------------ files that files name
# The sandbox for files a file names (a glTF buffer or image, an atlas page): a reader
# resolves the reference with resolve_reference (which opens nothing) and reads the target
# with read_regular (at most the declared size, regular files only).

_SCHEME = re.compile(r"[A-Za-z][A-Za-z0-9+.\-]*:")

#: What a file that is not a regular file is, by the type bits of its mode.
_IRREGULAR = {0o020000: "a character device", 0o060000: "a block device", 0o010000: "a FIFO",
              0o140000: "a socket", 0o040000: "a directory"}


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)


def resolve_reference(ref: object, base: str | os.PathLike,
                      allowed: list[str | os.PathLike] | tuple[str | os.PathLike, ...] = (),
                      source: str | os.PathLike | None = None) -> Path:
    """The file that `ref`, a relative reference in URI syntax (``%20`` for a space) found in
    the file `source`, names from the folder `base`; nothing is opened.

    Refused with a FormatError that names `ref` (and `source` as the file): a reference that is
    not a string or holds NUL; one with a scheme (``http:``, ``file:``, ``C:``); an absolute
    path, or one that climbs out of `base` (``../x``, ``%2E%2E%2F``, ``..\\x``: a backslash
    counts as a separator), unless it lands in one of the `allowed` folders; a target that
    symbolic links take outside `base` and `allowed`; and one that is missing or is not a
    regular file (a device, FIFO, socket or directory). Returns the target's real path.
    """
    import stat
    import urllib.parse

    from bones.errors import FormatError

    def refuse(why: str) -> FormatError:
        return FormatError(f"uri {str(ref)[:200]!r} {why}", source)

    if not isinstance(ref, str):
        raise FormatError(f"uri must be a string, got {ref!r}"[:200], source)
    if _SCHEME.match(ref):
        raise refuse("has a scheme: only data: URIs and paths relative to the file are read")
    try:
        name = urllib.parse.unquote(ref, errors="strict").replace("\\", "/")
    except UnicodeDecodeError:
        raise refuse("is not UTF-8 once percent-decoded") from None
    if "\0" in ref or "\0" in name:
        raise refuse("holds a NUL character")
    if not name:
        raise refuse("is empty")
    folder = os.path.realpath(base)
    roots = [folder, *(os.path.realpath(a) for a in allowed)]
    target = os.path.realpath(os.path.join(folder, name))
    if not any(_inside(target, root) for root in roots):
        lexical = os.path.normpath(os.path.join(folder, name))
        if name.startswith("/"):
            raise refuse("is an absolute path (only paths inside the file's folder are read)")
        if not _inside(lexical, folder):
            raise refuse("climbs out of the file's folder")
        raise refuse("leads (through a symbolic link) outside the file's folder")
    try:
        mode = os.stat(target).st_mode
    except OSError as e:
        raise FormatError(f"cannot read {ref[:200]!r} ({e.strerror})", source) from None
    if not stat.S_ISREG(mode):
        raise refuse(f"names {_IRREGULAR.get(stat.S_IFMT(mode), 'no regular file')}, not a "
                     "regular file")
    return Path(target)


def read_regular(path: str | os.PathLike, size: int | None = None,
                 name: str | None = None, source: str | os.PathLike | None = None) -> bytes:
    """The first `size` bytes of the regular file at `path` (all of it when `size` is None),
    read without ever holding more than that: a file that grows while it is read, or that is
    not a regular file (opened without blocking and without following a final symbolic link),
    is never read past `size` or its size when opened. A file shorter than `size` is a
    FormatError naming `name` (the reference, default `path`) in `source` (default `path`)."""
    import stat

    from bones.errors import FormatError

    label = os.fspath(path) if name is None else name
    where = source if source is not None else path
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0) | getattr(
        os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as e:
        raise FormatError(f"cannot read {label!r} ({e.strerror})", where) from None
    with os.fdopen(fd, "rb", buffering=0) as f:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = _IRREGULAR.get(stat.S_IFMT(info.st_mode), "no regular file")
            raise FormatError(f"{label!r} is {kind}, not a regular file", where)
        want = info.st_size if size is None else size
        if info.st_size < want:
            raise FormatError(f"{label!r} has {info.st_size} bytes, {want} are declared", where)
        out = bytearray(want)
        view = memoryview(out)
        got = 0
        while got < want:
            n = f.readinto(view[got:])
            if not n:
                raise FormatError(f"{label!r} ended after {got} bytes, {want} are declared",
                                  where)
            got += n
    return bytes(out)
