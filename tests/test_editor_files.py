"""The editor's side files (recovery and dumps): their names, folders and permission bits, and
dumps from several processes appended to one file without losing any."""

from __future__ import annotations

import fcntl
import os
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import bones
from bones.editor import files
from bones.editor.document import Document
from bones.editor.files import (
    append_locked,
    dump_frame,
    dumps_path,
    open_document,
    recovery_path,
    write_recovery,
)
from bones.io.tutorial import text as tutorial
from bones.samples import human_skeleton

SRC = Path(__file__).resolve().parent.parent / "src"

pytestmark = [pytest.mark.usefixtures("user_cache"),
              pytest.mark.skipif(sys.platform == "win32", reason="POSIX permissions and flock")]


def saved_human(path: Path, mode: int | None = None) -> Document:
    """The built-in human saved at `path` (with permission bits `mode`), opened again."""
    tutorial.write_skeleton(path, human_skeleton())
    if mode is not None:
        os.chmod(path, mode)
    return open_document(path)


def bits(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture
def umask():
    """Set the process umask for a test and put the old one back after it."""
    old = os.umask(0o022)
    yield os.umask
    os.umask(old)


# --------------------------------------------------------------------------- names
def test_files_of_the_same_name_with_other_suffixes_have_their_own_side_files(tmp_path):
    txt = saved_human(tmp_path / "walk.txt")
    bones.save(files.as_asset(txt), tmp_path / "walk.json")
    js = open_document(tmp_path / "walk.json")
    assert recovery_path(txt) == tmp_path / "walk.txt.recovery.json"
    assert recovery_path(js) == tmp_path / "walk.json.recovery.json"
    assert dumps_path(txt) == tmp_path / "walk.txt.dumps.txt"
    assert dumps_path(js) == tmp_path / "walk.json.dumps.txt"
    txt.select("LArm")
    txt.rotate_selected(0.4)
    js.select("RShin")
    js.rotate_selected(-0.25)
    write_recovery(txt)
    write_recovery(js)
    back_txt = open_document(recovery_path(txt))
    back_js = open_document(recovery_path(js))
    assert back_txt.pose.allclose(txt.pose, atol=0.0)
    assert back_js.pose.allclose(js.pose, atol=0.0)
    assert not back_txt.pose.allclose(back_js.pose, atol=0.1)     # neither took the other's
    dump_frame(txt)
    dump_frame(js)
    dump_frame(js)
    assert len(tutorial.read_frames(dumps_path(txt))) == 1
    assert len(tutorial.read_frames(dumps_path(js))) == 2


def test_a_recovery_file_opens_back_as_its_files_format(tmp_path):
    # the side files' own suffixes still pick their formats from the registry
    doc = saved_human(tmp_path / "walk.txt")
    doc.rotate_selected(0.3)
    back = open_document(write_recovery(doc))
    assert back.format == "native"
    dump_frame(doc)
    assert open_document(dumps_path(doc)).format == "tutorial"


def test_the_built_in_human_keeps_its_side_files_in_the_user_cache(user_cache, tmp_path,
                                                                    monkeypatch):
    monkeypatch.chdir(tmp_path)
    doc = Document(human_skeleton())
    doc.rotate_selected(0.2)
    assert not user_cache.exists()
    assert write_recovery(doc) == user_cache / "human.recovery.json"
    assert dump_frame(doc)[1] == user_cache / "human.dumps.txt"
    assert bits(user_cache) == 0o700                           # made private
    assert open_document(user_cache / "human.recovery.json").pose.allclose(doc.pose, atol=0.0)
    assert list(tmp_path.iterdir()) == [tmp_path / "cache"]    # nothing in the working folder


def test_a_relative_or_empty_xdg_cache_home_falls_back_to_dot_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    for value in ("relative/cache", ""):
        monkeypatch.setenv("XDG_CACHE_HOME", value)
        assert files.cache_dir() == tmp_path / "home" / ".cache" / "bones"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert files.cache_dir() == tmp_path / "home" / ".cache" / "bones"


# --------------------------------------------------------------------------- permissions
@pytest.mark.parametrize("source,expected", [(0o600, 0o600), (0o640, 0o640), (0o644, 0o644),
                                             (0o400, 0o600), (0o755, 0o644)])
def test_side_files_get_the_source_files_read_and_write_bits(tmp_path, umask, source,
                                                              expected):
    umask(0)                # a file made the ordinary way would be 0666 here
    doc = saved_human(tmp_path / "walk.txt", source)
    doc.rotate_selected(0.1)
    assert bits(write_recovery(doc)) == expected
    assert bits(dump_frame(doc)[1]) == expected
    assert bits(write_recovery(doc)) == expected                 # and again, over the first


def test_an_existing_side_file_is_narrowed_to_a_private_source(tmp_path, umask):
    doc = saved_human(tmp_path / "walk.txt")
    doc.rotate_selected(0.1)
    assert bits(write_recovery(doc)) == 0o644                    # umask 022
    dump_frame(doc)
    os.chmod(doc.path, 0o600)
    assert bits(write_recovery(doc)) == 0o600
    assert bits(dump_frame(doc)[1]) == 0o600


def test_a_failed_recovery_write_leaves_no_file(tmp_path, monkeypatch):
    doc = saved_human(tmp_path / "walk.txt", 0o600)

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(files, "save", broken)
    with pytest.raises(OSError, match="disk full"):
        write_recovery(doc)
    assert not recovery_path(doc).exists()


# --------------------------------------------------------------------------- appending
def test_the_dumps_file_is_locked_while_a_dump_is_appended(tmp_path):
    target = tmp_path / "walk.txt.dumps.txt"
    with append_locked(target) as (existing, append):
        assert existing == b""
        append("one\n")
        with open(target, "rb") as other, pytest.raises(BlockingIOError):
            fcntl.flock(other.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    with open(target, "rb") as other:
        fcntl.flock(other.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)       # free again
    with append_locked(target) as (existing, append):
        assert existing == b"one\n"
        append("two\n")
    assert target.read_text() == "one\ntwo\n"


def test_a_dump_after_a_last_line_without_newline_starts_on_its_own_line(tmp_path):
    doc = saved_human(tmp_path / "walk.txt")
    dump_frame(doc)
    path = dumps_path(doc)
    path.write_bytes(path.read_bytes().rstrip(b"\n"))
    doc.rotate_selected(0.3)
    dump_frame(doc)
    frames = tutorial.read_frames(path)
    assert len(frames) == 2
    b = doc.selected
    assert frames[1].skeleton.rest_rotation[b] == pytest.approx(doc.pose.rotation[b], abs=5e-5)


def test_two_editors_in_one_process_dumping_to_one_file(tmp_path):
    a = saved_human(tmp_path / "walk.txt")
    b = open_document(tmp_path / "walk.txt")
    for i in range(10):
        (a if i % 2 else b).change_length(1.0)
        dump_frame(a if i % 2 else b)
    assert len(tutorial.read_frames(dumps_path(a))) == 10


DUMPER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from bones.editor.files import dump_frame, open_document
    source, angle, count, ready, go = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), \\
        Path(sys.argv[4]), Path(sys.argv[5])
    doc = open_document(source)
    doc.select("LArm")
    ready.touch()
    while not go.exists():
        time.sleep(0.001)
    for i in range(count):
        doc.set_angle(angle)
        doc.change_length(i - float(doc.state.length[doc.selected]))  # length i: dump i
        dump_frame(doc)
""")


def test_two_processes_dumping_many_frames_to_one_file_lose_none(tmp_path):
    doc = saved_human(tmp_path / "walk.txt")
    count = 150
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    go = tmp_path / "go"
    children = []
    for k, angle in enumerate((1.0, 2.0)):
        ready = tmp_path / f"ready{k}"
        children.append((ready, subprocess.Popen(
            [sys.executable, "-c", DUMPER, str(doc.path), str(angle), str(count), str(ready),
             str(go)], env=env, stderr=subprocess.PIPE, text=True)))
    try:
        while not all(r.exists() for r, _ in children):
            for _, child in children:
                assert child.poll() is None, child.stderr.read()
        go.touch()                                       # both start dumping at once
        for _, child in children:
            assert child.wait(timeout=300) == 0, child.stderr.read()
    finally:
        for _, child in children:
            if child.poll() is None:
                child.kill()
    text = dumps_path(doc).read_text()
    assert text.count(tutorial.FRAME_HEADER) == 2 * count
    frames = tutorial.read_frames(dumps_path(doc))        # every frame whole, none mixed
    b = doc.skeleton.index("LArm")
    angles = np.array([f.skeleton.rest_rotation[b] for f in frames])
    lengths = np.array([f.skeleton.rest_length[b] for f in frames])
    for angle in (1.0, 2.0):
        mine = np.isclose(angles, angle, atol=5e-5)
        assert sorted(np.round(lengths[mine]).astype(int).tolist()) == list(range(count))
    assert np.isclose(angles, 1.0, atol=5e-5).sum() + np.isclose(angles, 2.0, atol=5e-5).sum() \
        == 2 * count


@pytest.mark.parametrize("suffix", [".json", ".dbbin"])
def test_saving_a_dragonbones_file_from_the_editor_keeps_slots_atlas_and_ik(tmp_path, suffix):
    from bones.io.registry import load

    from conftest import data_file

    source = data_file("dragonbones", "mecha_1406_ske.json")
    before = load(source)
    doc = files.open_document(source)
    out = tmp_path / f"mecha{suffix}"
    files.save_document(doc, out)
    after = load(out)
    assert before.slots is not None and after.slots is not None
    assert [(s.name, s.bone, s.attachment) for s in after.slots.slots] == \
        [(s.name, s.bone, s.attachment) for s in before.slots.slots]
    assert set(after.slots.skins) == set(before.slots.skins)
    for name, skin in before.slots.skins.items():
        assert set(after.slots.skins[name]) == set(skin)
    assert [(c.root, c.tip, c.target_bone, c.method) for c in after.constraints] == \
        [(c.root, c.tip, c.target_bone, c.method) for c in before.constraints]
    if suffix == ".json":   # the native file keeps the atlas (a .dbbin leaves it beside)
        assert before.atlas is not None and after.atlas is not None
        assert {r.name for r in after.atlas.regions} == {r.name for r in before.atlas.regions}
