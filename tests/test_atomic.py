"""Atomic writes: nothing half-written, permissions kept or usual, read-only and special
targets refused, symlinks written through, temporaries named for their target and never
left behind."""

from __future__ import annotations

import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bones.io.files import (
    STALE_AFTER,
    TEMP_MARK,
    sweep_stale_temps,
    write_bytes_atomic,
    write_text_atomic,
)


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


# --------------------------------------------------------------------------- refusals
def _only(folder, *names):
    assert sorted(p.name for p in folder.iterdir()) == sorted(names)


#: The user that read-only checks run as where the tests run as root (root may write any
#: file, so a read-only file means nothing to it).
NOBODY = 65534


def _as_a_user(call, *owned: Path) -> str:
    """``call()`` in a forked child, as the user 'nobody' owning `owned` where this process
    is root: "ok", or the exception it raised as "Name: message"."""
    if os.geteuid() == 0:
        for p in owned:
            os.chown(p, NOBODY, NOBODY, follow_symlinks=False)
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report, and never return into pytest
        try:
            os.close(read)
            if os.geteuid() == 0:
                os.setgid(NOBODY)
                os.setuid(NOBODY)
            try:
                call()
                message = "ok"
            except BaseException as e:
                message = f"{type(e).__name__}: {e}"
            os.write(write, message.encode())
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read, "rb") as f:
        message = f.read().decode()
    os.waitpid(pid, 0)
    return message


@pytest.fixture
def user_folder():
    """A folder the unprivileged user of :func:`_as_a_user` can reach (pytest's own tmp_path
    lies under root's private folder)."""
    import shutil
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="bones-atomic-"))
    folder.chmod(0o755)
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def test_a_read_only_file_is_refused_before_writing(user_folder):
    target = user_folder / "locked.txt"
    target.write_text("mine")
    target.chmod(0o444)
    outcome = _as_a_user(lambda: write_text_atomic(target, "new"), user_folder, target)
    assert outcome == f"PermissionError: [Errno 13] cannot save: the file is read-only: " \
                      f"'{target}'"
    assert target.read_text() == "mine" and stat.S_IMODE(target.stat().st_mode) == 0o444
    _only(user_folder, "locked.txt")
    target.chmod(0o644)
    assert _as_a_user(lambda: write_text_atomic(target, "new"), user_folder, target) == "ok"
    assert target.read_text() == "new"


def test_a_read_only_folder_is_refused_before_writing(user_folder):
    folder = user_folder / "ro"
    folder.mkdir()
    (folder / "old.txt").write_text("old")
    folder.chmod(0o555)
    for name in ("old.txt", "new.txt"):
        outcome = _as_a_user(lambda n=name: write_text_atomic(folder / n, "x"), folder,
                             folder / "old.txt")
        assert outcome.startswith("PermissionError: [Errno 13] cannot save: the folder is "
                                  "read-only"), outcome
    folder.chmod(0o755)
    _only(folder, "old.txt")
    assert (folder / "old.txt").read_text() == "old"


def test_a_missing_folder_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="folder does not exist"):
        write_text_atomic(tmp_path / "nowhere" / "x.txt", "x")


def test_a_target_that_is_not_a_regular_file_is_refused(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(PermissionError, match="not a regular file"):
        write_text_atomic(fifo, "x")
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    (tmp_path / "dir").mkdir()
    with pytest.raises(PermissionError, match="not a regular file"):
        write_text_atomic(tmp_path / "dir", "x")
    _only(tmp_path, "pipe", "dir")


# --------------------------------------------------------------------------- links
def test_a_symlinked_target_is_written_through(tmp_path):
    real = tmp_path / "data" / "real.txt"
    real.parent.mkdir()
    real.write_text("old")
    real.chmod(0o640)
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    chain = tmp_path / "chain.txt"
    chain.symlink_to(link)
    write_text_atomic(chain, "new")
    assert chain.is_symlink() and link.is_symlink() and os.readlink(link) == str(real)
    assert real.read_text() == "new" and stat.S_IMODE(real.stat().st_mode) == 0o640
    _only(real.parent, "real.txt")  # the temporary went beside the real file and is gone
    dangling = tmp_path / "dangling.txt"
    dangling.symlink_to(tmp_path / "data" / "fresh.txt")
    write_text_atomic(dangling, "fresh")
    assert dangling.is_symlink() and (tmp_path / "data" / "fresh.txt").read_text() == "fresh"


def test_a_symlink_loop_is_refused(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(OSError, match="symlink loop"):
        write_text_atomic(a, "x")
    assert a.is_symlink() and b.is_symlink()


# --------------------------------------------------------------------------- the writing
def test_the_temporary_is_named_for_its_target_and_the_folder_is_synced(tmp_path,
                                                                         monkeypatch):
    replaced, synced = [], []
    real_replace, real_fsync = os.replace, os.fsync

    def replace(src, dst):
        replaced.append(Path(src))
        real_replace(src, dst)

    def fsync(fd):
        synced.append(stat.S_ISDIR(os.fstat(fd).st_mode))
        real_fsync(fd)

    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(os, "fsync", fsync)
    write_bytes_atomic(tmp_path / "walk.json", b"{}")
    (tmp,) = replaced
    assert tmp.parent == tmp_path
    assert re.fullmatch(rf"\.walk\.json{re.escape(TEMP_MARK)}{os.getpid()}-[0-9a-f]+", tmp.name)
    assert synced == [False, True]  # the file's data, then the folder after the rename


@pytest.mark.parametrize("failure", ["write", "chmod", "replace", "interrupt"])
def test_every_error_removes_the_temporary_and_keeps_the_old_file(tmp_path, monkeypatch,
                                                                  failure):
    target = tmp_path / "keep.txt"
    target.write_text("precious")
    data: object = b"new"
    if failure == "write":
        data = object()
    elif failure == "chmod":
        monkeypatch.setattr(os, "chmod", _raiser(OSError("disk gone")))
    elif failure == "replace":
        monkeypatch.setattr(os, "replace", _raiser(OSError("cross-device")))
    else:
        monkeypatch.setattr(os, "fsync", _raiser(KeyboardInterrupt()))
    with pytest.raises((TypeError, OSError, KeyboardInterrupt)):
        write_bytes_atomic(target, data)
    assert target.read_text() == "precious"
    _only(tmp_path, "keep.txt")


def _raiser(error):
    def fail(*args, **kwargs):
        raise error
    return fail


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_stale_temporaries_are_swept_on_the_next_save(tmp_path):
    dead = tmp_path / f".a.json{TEMP_MARK}{_dead_pid()}-0badc0de"
    old = tmp_path / f".b.txt{TEMP_MARK}{os.getpid()}-00000001"
    live = tmp_path / f".c.txt{TEMP_MARK}{os.getpid()}-00000002"
    unrelated = tmp_path / ".a.json.tmp"
    for p in (dead, old, live, unrelated):
        p.write_text("partial")
    os.utime(old, (time.time() - STALE_AFTER - 60,) * 2)
    write_text_atomic(tmp_path / "other.txt", "x")
    _only(tmp_path, "other.txt", live.name, unrelated.name)
    assert sweep_stale_temps(tmp_path) == []


_SAVER = """
import sys
import numpy as np
import bones
from bones.io.files import write_text_atomic
target, count = sys.argv[1], int(sys.argv[2])
skeleton = bones.Skeleton(["root", "arm"], [-1, 0], dim=3)
rng = np.random.default_rng(0)
positions = rng.normal(size=(count, 3))
ids = np.zeros((count, 1), dtype=np.int64)
weights = np.ones((count, 1))
skin = bones.Skin(positions, ids, weights, np.tile(np.eye(4), (2, 1, 1)), name="big")
asset = bones.Asset(skeleton, skins=[skin])
print("ready", flush=True)
while True:
    bones.save(asset, target)
"""


def test_kill_9_while_saving_leaves_the_old_or_the_new_file_and_no_temporary(tmp_path):
    import bones

    target = tmp_path / "asset.json"
    small = bones.Asset(bones.Skeleton(["only"], [-1], dim=3))
    bones.save(small, target)
    old_text = target.read_text()
    child = subprocess.Popen([sys.executable, "-c", _SAVER, str(target), "400000"],
                             stdout=subprocess.PIPE, text=True, env=_env())
    try:
        assert child.stdout.readline().strip() == "ready"
        deadline = time.monotonic() + 120
        while not any(TEMP_MARK in p.name for p in tmp_path.iterdir()):
            assert time.monotonic() < deadline, "the saving child never wrote a temporary"
            assert child.poll() is None, "the saving child died"
            time.sleep(0.001)
        child.send_signal(signal.SIGKILL)
        child.wait()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert any(TEMP_MARK in p.name for p in tmp_path.iterdir())  # killed mid-write
    back = bones.load(target)
    if target.read_text() == old_text:
        assert back.skeleton.names == ("only",)
    else:
        assert back.skeleton.names == ("root", "arm") and len(back.skins[0].positions) == 400000
    bones.save(small, tmp_path / "next.json")
    _only(tmp_path, "asset.json", "next.json")


def _env():
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parent.parent / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    return env
