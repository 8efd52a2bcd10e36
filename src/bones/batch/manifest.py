"""The resume manifest: OUT/manifest.jsonl, one JSON line per finished file, keyed by the
SHA-256 of the input's bytes and the job's fingerprint (job, options, bones version). A re-run
skips every input whose key is there and whose outputs still exist, so an interrupted batch
resumes where it stopped and a finished one costs only the hashing.

Lines are appended (and flushed) as results arrive; a line cut short by a crash is ignored.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import IO, Any

#: The manifest's file name inside the output folder.
NAME = "manifest.jsonl"
_CHUNK = 1 << 20


def file_hash(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, as hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def file_hashes(paths: Iterable[str | os.PathLike], threads: int = 8) -> list[str | None]:
    """:func:`file_hash` of each path, read by `threads` threads; None for a file that
    cannot be read (its task reports why)."""
    def safe(path: str | os.PathLike) -> str | None:
        try:
            return file_hash(path)
        except OSError:
            return None

    with ThreadPoolExecutor(threads) as pool:
        return list(pool.map(safe, paths))


def task_key(content_hash: str, fingerprint: str) -> str:
    """The manifest key of one input under one job."""
    return hashlib.sha256(f"{content_hash}\n{fingerprint}".encode()).hexdigest()


class Manifest:
    """The finished work of every batch written to one output folder."""

    def __init__(self, out_dir: str | os.PathLike) -> None:
        self.path = Path(out_dir) / NAME
        self._file: IO[str] | None = None

    def finished(self) -> dict[str, dict[str, Any]]:
        """key -> the report row of every file recorded as done (the last record wins)."""
        done: dict[str, dict[str, Any]] = {}
        with contextlib.suppress(FileNotFoundError), open(self.path, encoding="utf-8") as f:
            for line in f:
                try:
                    entry = json.loads(line)
                    done[entry["key"]] = entry["row"]
                except (json.JSONDecodeError, KeyError, TypeError):
                    continue               # a line cut short by a crash
        return done

    def record(self, key: str, row: dict[str, Any]) -> None:
        """Append one finished file."""
        if self._file is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 (closed in close)
        self._file.write(json.dumps({"key": key, "row": row}, default=str) + "\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            with contextlib.suppress(OSError):
                os.fsync(self._file.fileno())
            self._file.close()
            self._file = None
