"""Editor playback: the clip is built from the keys once and again only after the keys (or the
skeleton) change; every frame in between samples it, and sees an edit on the next frame."""

from __future__ import annotations

import io

import numpy as np
import pytest

from bones.editor import keys as keyops
from bones.editor.controller import Controller
from bones.editor.document import Document
from bones.editor.view import View
from bones.samples import human_skeleton

pytestmark = pytest.mark.usefixtures("user_cache")

#: LArm's keys (ms, angle, length) and RShin's, for the documents below.
ARM = np.array([[0.0, 0.2, 32.0], [400.0, 1.4, 30.0], [1000.0, -0.6, 36.0]])
SHIN = np.array([[100.0, -0.3, 40.0], [900.0, 0.5, 44.0]])


@pytest.fixture
def builds(monkeypatch) -> list[int]:
    """Every clip the editor builds from keys, counted (one entry per build)."""
    count: list[int] = []
    real = keyops.clip_from_keys

    def counting(*args, **kwargs):
        count.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(keyops, "clip_from_keys", counting)
    return count


def keyed_doc() -> Document:
    return Document(human_skeleton(), keys={"LArm": ARM, "RShin": SHIN})


def expected(keys: np.ndarray, t_ms: float) -> tuple[float, float]:
    """The tutorial's linear interpolation, held outside the keys (np.interp's rule)."""
    return (float(np.interp(t_ms, keys[:, 0], keys[:, 1])),
            float(np.interp(t_ms, keys[:, 0], keys[:, 2])))


def bone_state(doc: Document, name: str) -> tuple[float, float]:
    b = doc.skeleton.index(name)
    return float(doc.state.rotation[b]), float(doc.state.length[b])


def test_playing_many_frames_builds_the_clip_once(builds):
    ctl = Controller(keyed_doc(), View(400, 400), out=io.StringIO())
    ctl.onion = True
    ctl.key("space")
    assert ctl.doc.timeline.playing
    for _ in range(300):                       # five seconds at 60 fps, looping
        ctl.tick(1 / 60)
        ctl.status_lines()
        ctl.doc.onion_poses()
        ctl.timeline_end()
    assert len(builds) == 1
    t = ctl.doc.timeline.time * 1000.0
    assert bone_state(ctl.doc, "LArm") == pytest.approx(expected(ARM, t), abs=1e-9)
    assert bone_state(ctl.doc, "RShin") == pytest.approx(expected(SHIN, t), abs=1e-9)


def test_every_frame_is_the_keys_linear_interpolation(builds):
    doc = keyed_doc()
    doc.timeline.toggle(doc.duration)
    doc.timeline.loop = False
    for _ in range(70):
        doc.tick(1 / 60)
        t = doc.timeline.time * 1000.0
        assert bone_state(doc, "LArm") == pytest.approx(expected(ARM, t), abs=1e-9)
        assert bone_state(doc, "RShin") == pytest.approx(expected(SHIN, t), abs=1e-9)
    assert len(builds) == 1


def test_a_key_edit_while_playing_is_seen_by_the_next_frame(builds):
    doc = keyed_doc()
    doc.timeline.toggle(doc.duration)
    for _ in range(10):
        doc.tick(1 / 60)
    assert len(builds) == 1
    revision = doc.keys_revision
    changed = {"LArm": np.array([[0.0, -1.0, 20.0], [1000.0, 1.0, 40.0]]), "RShin": SHIN}
    assert doc.apply("new keys", keys=changed)
    assert doc.keys_revision == revision + 1
    doc.tick(1 / 60)
    t = doc.timeline.time * 1000.0
    assert bone_state(doc, "LArm") == pytest.approx(expected(changed["LArm"], t), abs=1e-9)
    assert len(builds) == 2
    for _ in range(10):
        doc.tick(1 / 60)
    assert len(builds) == 2
    assert doc.undo() == "new keys"                # undo is an edit of the keys too
    doc.tick(1 / 60)
    t = doc.timeline.time * 1000.0
    assert bone_state(doc, "LArm") == pytest.approx(expected(ARM, t), abs=1e-9)
    assert len(builds) == 3


def test_inserting_a_key_at_the_play_head_is_played_next_frame(builds):
    doc = keyed_doc()
    doc.select("LArm")
    doc.timeline.scrub(0.7, doc.duration)
    doc.set_angle(2.5)
    doc.insert_key()
    keys = doc.keys["LArm"]
    assert 700.0 in keys[:, 0]
    doc.timeline.toggle(doc.duration)
    doc.tick(0.0)                          # the frame right after: at the new key itself
    assert bone_state(doc, "LArm")[0] == pytest.approx(2.5, abs=1e-12)
    doc.tick(0.05)
    assert bone_state(doc, "LArm") == pytest.approx(expected(keys, 750.0), abs=1e-9)


def test_pose_edits_and_the_clock_build_nothing(builds):
    doc = keyed_doc()
    assert doc.duration == 1.0
    assert len(builds) == 1
    revision = doc.keys_revision
    doc.select("Head")                       # an unkeyed bone
    doc.rotate_selected(0.3)
    doc.change_length(2.0)
    doc.move_puppet((10.0, -5.0))
    doc.timeline.scrub(0.5, doc.duration)
    doc.show_time()
    assert doc.keys_revision == revision
    assert len(builds) == 1
    assert bone_state(doc, "Head")[0] == pytest.approx(
        human_skeleton().rest_rotation[doc.skeleton.index("Head")] + 0.3, abs=1e-12)


def test_a_skeleton_edit_builds_the_clip_on_the_new_skeleton(builds):
    doc = keyed_doc()
    doc.playback()
    doc.select("LArm")
    doc.set_limits(-0.5, 0.5)
    playback = doc.playback()
    assert len(builds) == 2
    assert playback.clip.skeleton is doc.skeleton
    assert doc.playback() is playback


def test_playback_times_and_duration_follow_the_keys():
    doc = keyed_doc()
    np.testing.assert_array_equal(doc.playback().times, [0.0, 100.0, 400.0, 900.0, 1000.0])
    assert doc.duration == 1.0
    doc.select("LArm")
    doc.timeline.scrub(1.5, 2.0)
    doc.insert_key()
    assert doc.duration == 1.5
    np.testing.assert_array_equal(doc.playback().times[-1], 1500.0)
