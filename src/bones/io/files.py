"""Safe file access for every reader and writer: atomic writes that never truncate what the
user had, and bounded parsing of untrusted input."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import stat
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: Temporary files of a save are named ``.NAME.bones-tmp-PID-RANDOM`` beside their target.
TEMP_MARK = ".bones-tmp-"
#: A temporary file older than this (seconds) is stale even if its PID is alive (reused).
STALE_AFTER = 24 * 3600.0
_TEMP_NAME = re.compile(r"\..*\.bones-tmp-(\d+)-[0-9a-f]+\Z", re.DOTALL)
#: At most this many characters of the target's name go into its temporary file's name, so
#: the temporary name stays within the usual 255-byte limit.
_NAME_IN_TEMP = 160


def _new_file_mode() -> int:
    """The permission bits an ordinary new file gets here: 0o666 less the umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _refuse(target: Path, why: str, code: int = errno.EACCES) -> OSError:
    """The error of a save refused before writing (OSError picks the subclass of `code`:
    PermissionError for EACCES)."""
    return OSError(code, f"cannot save: {why}", os.fspath(target))


def _writable(path: Path) -> bool:
    """Whether this process may write `path` (a read-only file system counts as not)."""
    return os.access(path, os.W_OK)


def resolve_target(path: str | os.PathLike) -> Path:
    """The file a save to `path` writes: symlinks followed to the file they name (a link stays
    a link and its target gets the new content). OSError where the save must not happen: a
    symlink loop, a target that is not a regular file (a device, FIFO, folder), a read-only
    file, or a folder that does not exist or is read-only."""
    given = Path(path)
    target = Path(os.path.realpath(given))
    if target.is_symlink():
        raise _refuse(given, "a symlink loop", errno.ELOOP)
    directory = target.parent
    try:
        dir_stat = directory.stat()
    except FileNotFoundError:
        raise FileNotFoundError(errno.ENOENT, "cannot save: the folder does not exist",
                                os.fspath(directory)) from None
    try:
        st = target.stat()
    except FileNotFoundError:
        st = None
    if st is not None:
        if not stat.S_ISREG(st.st_mode):
            raise _refuse(given, "not a regular file (a folder, device or pipe)")
        if not _writable(target):
            raise _refuse(given, "the file is read-only")
    if not stat.S_ISDIR(dir_stat.st_mode) or not _writable(directory) \
            or not os.access(directory, os.X_OK):
        raise _refuse(directory, "the folder is read-only")
    return target


def temp_name(target: Path) -> Path:
    """A fresh temporary file name beside `target`, named for it and for this process."""
    return target.with_name(f".{target.name[:_NAME_IN_TEMP]}{TEMP_MARK}{os.getpid()}-"
                            f"{os.urandom(4).hex()}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def sweep_stale_temps(directory: str | os.PathLike, now: float | None = None) -> list[Path]:
    """Remove the temporary files a killed save left in `directory`: those named as
    :func:`temp_name` names them whose process is gone, or older than :data:`STALE_AFTER`.
    Returns what was removed."""
    now = time.time() if now is None else now
    removed = []
    with contextlib.suppress(OSError), os.scandir(directory) as entries:
        for entry in entries:
            m = _TEMP_NAME.match(entry.name)
            if m is None or not entry.is_file(follow_symlinks=False):
                continue
            with contextlib.suppress(OSError):
                age = now - entry.stat(follow_symlinks=False).st_mtime
                if not _alive(int(m.group(1))) or age > STALE_AFTER:
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


def _fsync_folder(directory: Path) -> None:
    """Flush a folder's entries (a rename into it) to disk, where the system allows it."""
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):  # some file systems cannot sync a folder
            os.fsync(fd)
    finally:
        os.close(fd)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` so that a crash at any moment leaves the old file or the new one.

    The bytes go to a temporary file beside the target (see :func:`temp_name`), are flushed to
    disk, and the temporary file is renamed over the target; then the folder is flushed. A
    symlink is written through to the file it names. An existing file keeps its permission
    bits (and owner, where allowed); a new one gets the usual ones. A read-only target, or
    one that is not a regular file, is refused before anything is written (see
    :func:`resolve_target`). The temporary file is removed on every error, and those of
    earlier saves that were killed are swept from the folder first.
    """
    target = resolve_target(path)
    directory = target.parent
    sweep_stale_temps(directory)
    tmp = temp_name(target)
    try:
        old = target.stat()
    except FileNotFoundError:
        old = None
    mode = _new_file_mode() if old is None else stat.S_IMODE(old.st_mode)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0),
                 0o600)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if old is not None:
            with contextlib.suppress(OSError):
                os.chown(tmp, old.st_uid, old.st_gid)
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_folder(directory)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """UTF-8 text written as :func:`write_bytes_atomic` does."""
    write_bytes_atomic(path, text.encode("utf-8"))


#: The deepest nesting of arrays and objects a JSON document bones reads may have. Real files
#: nest about ten deep; Python's json module would raise RecursionError near a thousand.
JSON_MAX_DEPTH = 200


#: Python's json module refuses integers with more digits than this (``sys.int_info``).
_MAX_DIGITS = 4300
_LONG_NUMBER = re.compile(rf"\d{{{_MAX_DIGITS + 1},}}")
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
               max_depth: int = JSON_MAX_DEPTH, *,
               object_hook: Callable[[dict], Any] | None = None) -> object:
    """Parse JSON from an untrusted file: a UTF-8 byte-order mark is skipped; text that is not
    UTF-8, not JSON, or nested deeper than `max_depth` is a FormatError naming `path` (and the
    line and column where the JSON parser stopped). `object_hook` makes what every JSON
    object becomes, innermost first (as :func:`json.loads` takes it)."""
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
        return json.loads(data, object_hook=object_hook)
    except json.JSONDecodeError as e:
        raise FormatError(f"not valid JSON: {e.msg}", path, e.lineno, e.colno) from None
    except ValueError as e:  # an integer beyond Python's limit on digits
        long = _LONG_NUMBER.search(data)
        if long is None:
            raise FormatError(f"not valid JSON: {e}", path) from None
        line = data.count("\n", 0, long.start()) + 1
        raise FormatError(f"a number of {long.end() - long.start()} digits (bones reads "
                          f"numbers of up to {_MAX_DIGITS} digits)", path, line,
                          long.start() - data.rfind("\n", 0, long.start())) from None
    except RecursionError as e:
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
                 name: str | None = None, source: str | os.PathLike | None = None, *,
                 follow_links: bool = False) -> bytes:
    """The first `size` bytes of the regular file at `path` (all of it when `size` is None),
    read without ever holding more than that: a file that grows while it is read, or that is
    not a regular file (opened without blocking and, unless `follow_links`, without
    following a final symbolic link), is never read past `size` or its size when opened. A
    file shorter than `size` is a FormatError naming `name` (the reference, default `path`)
    in `source` (default `path`)."""
    import stat

    from bones.errors import FormatError

    label = os.fspath(path) if name is None else name
    where = source if source is not None else path
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    if not follow_links:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except OSError as e:
        raise FormatError(f"cannot read {label!r} ({e.strerror})", where) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = _IRREGULAR.get(stat.S_IFMT(info.st_mode), "no regular file")
            raise FormatError(f"{label!r} is {kind}, not a regular file", where)
        want = info.st_size if size is None else size
        if info.st_size < want:
            raise FormatError(f"{label!r} has {info.st_size} bytes, {want} are declared", where)
        chunks: list[bytes] = []
        got = 0
        while got < want:
            chunk = os.read(fd, want - got)
            if not chunk:
                raise FormatError(f"{label!r} ended after {got} bytes, {want} are declared",
                                  where)
            chunks.append(chunk)
            got += len(chunk)
    finally:
        os.close(fd)
    return chunks[0] if len(chunks) == 1 else b"".join(chunks)
