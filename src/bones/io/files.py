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
    if json_depth(data) > max_depth:
        raise FormatError(f"JSON nested deeper than {max_depth} levels", path)
    try:
        return json.loads(data)
    except json.JSONDecodeError as e:
        raise FormatError(f"not valid JSON: {e.msg}", path, e.lineno, e.colno) from None
    except (RecursionError, ValueError) as e:
        raise FormatError(f"not valid JSON: {e}", path) from None
