"""Atomic writes: nothing half-written, permissions kept or usual."""

from __future__ import annotations

import os
import stat

import pytest

from bones.io.files import write_bytes_atomic, write_text_atomic


def test_new_files_get_the_usual_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "new.txt", "hello")
    finally:
        os.umask(mask)
    assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o644
    assert (tmp_path / "new.txt").read_text() == "hello"


def test_existing_files_keep_their_permissions(tmp_path):
    target = tmp_path / "mine.txt"
    target.write_text("old")
    target.chmod(0o600)
    write_bytes_atomic(target, b"new")
    assert stat.S_IMODE(target.stat().st_mode) == 0o600 and target.read_bytes() == b"new"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "keep.txt"
    target.write_text("precious")

    with pytest.raises(TypeError):
        write_bytes_atomic(target, object())  # not bytes: fails while writing
    assert target.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]
