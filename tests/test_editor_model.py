"""The editor's document, history, keyframes, timeline and files, without any display (the
skin overlay through a headless renderer)."""

from __future__ import annotations

import io
import math
import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bones
from bones.editor import keys as keyops
from bones.editor.document import Document
from bones.editor.files import (
    Autosaver,
    dump_frame,
    dumps_path,
    open_document,
    recovery_path,
    save_document,
)
from bones.editor.timeline import Timeline
from bones.io.tutorial import text as tutorial
from bones.samples import human_skeleton

from conftest import data_file

pytestmark = pytest.mark.usefixtures("user_cache")


def human_doc(tmp_path=None) -> Document:
    doc = Document(human_skeleton())
    if tmp_path is not None:
        doc.path = tmp_path / "human.txt"
    return doc


# --------------------------------------------------------------------------- selection
def test_next_and_previous_follow_tree_order_and_wrap():
    doc = human_doc()
    order = doc.skeleton.tree_order
    seen = [doc.selected]
    for _ in range(len(order)):
        doc.select_step(1)
        seen.append(doc.selected)
    assert tuple(seen[:-1]) == order and seen[-1] == order[0]
    doc.select_step(-1)
    assert doc.selected == order[-1]


def test_tree_order_differs_from_id_order_on_gpwiki_human():
    doc = open_document(data_file("gpwiki", "humanSkel.txt"))
    names = []
    for _ in range(4):
        names.append(doc.selected_name)
        doc.select_step(1)
    assert names == ["Root", "Head", "Back", "LLeg"]


# --------------------------------------------------------------------------- posing
def test_rotate_steps_and_clamps_at_limit():
    doc = human_doc()
    doc.select("Neck")
    doc.rotate_selected(0.1)
    assert doc.pose.rotation[doc.selected] == pytest.approx(0.1)
    for _ in range(20):
        doc.rotate_selected(0.1)
    assert doc.pose.rotation[doc.selected] == pytest.approx(math.radians(40))


def test_length_never_negative():
    doc = human_doc()
    doc.select("Neck")
    doc.change_length(0.1)
    assert doc.pose.length[doc.selected] == pytest.approx(12.1)
    doc.change_length(-100)
    assert doc.pose.length[doc.selected] == 0.0


def test_move_puppet_puts_root_head_at_point():
    doc = human_doc()
    doc.move_puppet((37.0, -12.5))
    np.testing.assert_allclose(doc.world()[0, :2, 2], [37.0, -12.5])


def test_swept_angle_about_the_selected_head():
    doc = human_doc()
    doc.select("LArm")
    head = doc.world()[doc.selected, :2, 2]
    east, north = tuple(head + np.array([10.0, 0.0])), tuple(head + np.array([0.0, 3.0]))
    assert doc.swept_angle(east, north) == pytest.approx(math.pi / 2)
    assert doc.swept_angle(north, east) == pytest.approx(-math.pi / 2)
    assert doc.swept_angle(tuple(head), north) == 0.0


def test_limits_edit_and_clamp():
    doc = human_doc()
    doc.select("LArm")
    doc.rotate_selected(0.3)
    here = float(doc.pose.rotation[doc.selected])
    doc.limit_here("max")
    assert doc.skeleton.max_angle[doc.selected] == here
    doc.rotate_selected(0.1)
    assert doc.pose.rotation[doc.selected] == here
    doc.set_limits(-1.0, -0.5)
    assert doc.pose.rotation[doc.selected] == -0.5
    doc.clear_limits()
    assert math.isinf(doc.skeleton.min_angle[doc.selected])
    with pytest.raises(ValueError, match="LArm"):
        doc.set_limits(1.0, 0.0)


# --------------------------------------------------------------------------- undo
def test_undo_returns_exactly_to_each_earlier_state_and_redo_replays():
    doc = human_doc()
    states = [doc.state]
    edits = [lambda: doc.rotate_selected(0.1), lambda: doc.select_step(1),
             lambda: doc.rotate_selected(0.1), lambda: doc.change_length(0.1),
             lambda: doc.move_puppet((5.0, 5.0)), lambda: doc.insert_key(True),
             lambda: doc.limit_here("min"), lambda: doc.change_length(-0.1)]
    for edit in edits:
        edit()
        if doc.state is not states[-1]:
            states.append(doc.state)
    assert len(states) == 8
    assert doc.dirty
    after = doc.state
    for earlier in reversed(states[:-1]):
        assert doc.undo() is not None
        assert doc.state.same_as(earlier)
        assert np.array_equal(doc.pose.rotation, earlier.pose().rotation)
    assert doc.undo() is None and not doc.dirty
    while doc.redo():
        pass
    assert doc.state.same_as(after)


def test_float_drift_does_not_survive_undo():
    doc = human_doc()
    doc.select("LArm")
    before = doc.pose.rotation.copy()
    doc.rotate_selected(0.1)
    doc.rotate_selected(-0.1)
    doc.undo()
    doc.undo()
    assert np.array_equal(doc.pose.rotation, before)


def test_a_drag_is_one_command():
    doc = human_doc()
    doc.begin_gesture("move puppet")
    for x in range(10):
        doc.move_puppet((float(x), 0.0))
    doc.end_gesture()
    assert doc.undo() == "move puppet"
    assert not doc.dirty
    assert doc.undo() is None


def test_no_op_edit_records_nothing():
    doc = human_doc()
    doc.select("Root")
    doc.change_length(-1.0)   # already 0
    assert not doc.history.can_undo


# --------------------------------------------------------------------------- keys
def test_key_operations():
    k = keyops.insert_key({}, "A", 200, 1.0, 2.0)
    k = keyops.insert_key(k, "A", 0, 0.0, 1.0)
    k = keyops.insert_key(k, "A", 200, 3.0, 2.0)
    np.testing.assert_array_equal(k["A"], [[0, 0, 1], [200, 3, 2]])
    k2 = keyops.move_key(k, "A", 200, 100)
    np.testing.assert_array_equal(k2["A"][:, 0], [0, 100])
    with pytest.raises(ValueError, match="already has a key"):
        keyops.move_key(k, "A", 200, 0)
    with pytest.raises(ValueError, match="no key"):
        keyops.move_key(k, "A", 50, 60)
    assert "A" not in keyops.delete_key(keyops.delete_key(k, "A", 0), "A", 200)
    np.testing.assert_array_equal(k["A"][:, 0], [0, 200])   # inputs untouched


def test_keys_given_to_a_document_are_checked_naming_the_bone():
    doc = Document(human_skeleton(), keys={"Neck": [[0, 0.1, 12.0], [200, 0.2, 12.0]]})
    np.testing.assert_array_equal(doc.keys["Neck"][:, 0], [0, 200])
    for keys, message in (({"Tail": [[0, 0.0, 1.0]]}, "unknown bone 'Tail'"),
                          ({"Neck": [0, 0.0, 1.0]}, "'Neck': keys must be \\(K, 3\\)"),
                          ({"Neck": [[5, 0.0, 1.0], [5, 0.1, 1.0]]}, "'Neck': key times")):
        with pytest.raises(ValueError, match=message):
            Document(human_skeleton(), keys=keys)


def test_sample_is_linear_between_keys_and_held_outside():
    skel = human_skeleton()
    k = {"Neck": np.array([[0, 0.0, 10.0], [400, 0.4, 20.0]])}
    base = skel.rest_pose()
    for t, a, n in ((-5, 0.0, 10.0), (100, 0.1, 12.5), (400, 0.4, 20.0), (900, 0.4, 20.0)):
        pose = keyops.sample(skel, base, k, t)
        b = skel.index("Neck")
        assert pose.rotation[b] == pytest.approx(a) and pose.length[b] == pytest.approx(n)
        others = np.arange(len(skel)) != b
        np.testing.assert_array_equal(pose.rotation[others], base.rotation[others])


def test_insert_key_then_play_reproduces_keyed_pose():
    doc = human_doc()
    doc.select("LArm")
    doc.insert_key(all_bones=True)
    keyed0 = doc.pose
    doc.timeline.scrub(0.4, 1.0)
    doc.rotate_selected(0.5)
    doc.change_length(3.0)
    doc.insert_key()
    keyed1 = doc.pose
    assert doc.duration == pytest.approx(0.4)
    doc.timeline.scrub(0.0, doc.duration)
    doc.timeline.toggle(doc.duration)
    doc.tick(0.0)
    assert doc.pose.allclose(keyed0)
    doc.tick(0.2)   # half way
    b = doc.selected
    assert doc.pose.rotation[b] == pytest.approx((keyed0.rotation[b] + keyed1.rotation[b]) / 2)
    doc.timeline.loop = False
    doc.tick(5.0)
    assert doc.pose.allclose(keyed1) and not doc.timeline.playing


def test_move_and_delete_keys_for_selected_or_all():
    doc = human_doc()
    doc.insert_key(all_bones=True)
    doc.timeline.scrub(0.2, 1.0)
    doc.insert_key(all_bones=True)
    doc.move_key(40, all_bones=False)
    assert doc.timeline.time_ms == 240
    times = {n: tuple(k[:, 0]) for n, k in doc.keys.items()}
    assert times[doc.selected_name] == (0, 240)
    assert all(t == (0, 200) for n, t in times.items() if n != doc.selected_name)
    doc.timeline.scrub(0.2, 1.0)
    doc.delete_key(all_bones=True)
    assert all(len(k) == 1 for n, k in doc.keys.items() if n != doc.selected_name)
    with pytest.raises(ValueError, match="no key"):
        doc.move_key(40)


def test_onion_poses_are_the_neighbouring_keys():
    doc = human_doc()
    doc.insert_key()
    doc.timeline.scrub(0.4, 1.0)
    doc.rotate_selected(0.3)
    doc.insert_key()
    doc.timeline.scrub(0.2, 1.0)
    doc.show_time()
    before, after = doc.onion_poses()
    assert before.rotation[doc.selected] == pytest.approx(0.0)
    assert after.rotation[doc.selected] == pytest.approx(0.3)


# --------------------------------------------------------------------------- timeline
def test_timeline_loop_speed_and_clamps():
    tl = Timeline()
    tl.toggle(1.0)
    tl.advance(0.75, 1.0)
    tl.advance(0.5, 1.0)
    assert tl.time == pytest.approx(0.25)
    tl.set_speed(10)
    assert tl.speed == 4.0
    tl.set_speed(0.0)
    assert tl.speed == 0.1
    tl.advance(1.0, 1.0)
    assert tl.time == pytest.approx(0.35)
    for _ in range(20):
        tl.faster()
    assert tl.speed == 4.0
    for _ in range(20):
        tl.slower()
    assert tl.speed == 0.1
    tl.loop = False
    tl.set_speed(1)
    tl.advance(3.0, 1.0)
    assert tl.time == 1.0 and not tl.playing
    tl.toggle(1.0)
    assert tl.time == 0.0 and tl.playing
    tl.playing = False
    tl.advance(1.0, 1.0)
    assert tl.time == 0.0
    tl.step_by(3, 1.0)
    assert tl.time_ms == 120
    tl.scrub(-4, 1.0)
    assert tl.time == 0.0


# --------------------------------------------------------------------------- files
def test_dump_writes_a_frame_that_loads_back_as_the_same_pose(tmp_path):
    doc = human_doc(tmp_path)
    doc.select("LArm")
    doc.rotate_selected(0.7)
    text, path = dump_frame(doc)
    doc.rotate_selected(-0.2)
    dump_frame(doc)
    assert path == dumps_path(doc) == tmp_path / "human.txt.dumps.txt"
    assert text.startswith("[FRAME]\n")
    frames = tutorial.read_frames(path)
    assert len(frames) == 2
    assert frames[1].skeleton.rest_pose().replace(scale=doc.pose.scale).allclose(
        doc.pose, atol=5e-5)
    assert frames[1].skeleton.names == doc.skeleton.names


def test_save_reopen_compare_tutorial(tmp_path):
    doc = human_doc(tmp_path)
    doc.select("RShin")
    doc.rotate_selected(-0.3)
    doc.insert_key(all_bones=True)
    doc.timeline.scrub(0.52, 1.0)
    doc.change_length(2.5)
    doc.insert_key()
    notes = save_document(doc)
    assert any("angle limits" in n for n in notes)
    assert not doc.dirty
    again = open_document(tmp_path / "human.txt")
    assert again.skeleton.names == doc.skeleton.names
    np.testing.assert_array_equal(again.skeleton.parents, doc.skeleton.parents)
    assert again.pose.replace(scale=doc.pose.scale).allclose(doc.pose, atol=5e-5)
    assert set(again.keys) == set(doc.keys)
    for name, rows in doc.keys.items():
        np.testing.assert_array_equal(again.keys[name][:, 0], rows[:, 0])
        np.testing.assert_allclose(again.keys[name][:, 1:], rows[:, 1:], atol=5e-5)
    assert bones.load(tmp_path / "human.txt").skeleton.names == doc.skeleton.names


@pytest.mark.filterwarnings("ignore::bones.FormatWarning")
def test_save_is_byte_stable_for_a_gpwiki_file(tmp_path):
    src = data_file("gpwiki", "human18Skel.txt")
    copy = tmp_path / "h.txt"
    shutil.copyfile(src, copy)
    doc = open_document(copy)
    save_document(doc)
    first = copy.read_bytes()
    save_document(open_document(copy))
    assert copy.read_bytes() == first


def test_save_without_path_or_unknown_suffix_is_a_clear_error(tmp_path):
    doc = human_doc()
    with pytest.raises(ValueError, match="no file"):
        save_document(doc)
    with pytest.raises(ValueError, match=r"\.xyz"):
        save_document(doc, tmp_path / "a.xyz")


def test_broken_file_raises_format_error(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("# 0 0 zero 1 0 0 Root\n")
    with pytest.raises(bones.FormatError, match=r"bad\.txt:1"):
        open_document(bad)


def test_autosave_every_30_seconds_only_when_dirty(tmp_path):
    doc = human_doc(tmp_path)
    now = [0.0]
    saver = Autosaver(lambda: doc, clock=lambda: now[0])
    now[0] = 31.0
    assert saver.tick() is None          # clean: nothing written
    doc.rotate_selected(0.1)
    now[0] = 40.0
    assert saver.tick() is None          # under 30 s since the last check
    now[0] = 62.0
    path = saver.tick()
    assert path == recovery_path(doc) == tmp_path / "human.txt.recovery.json"
    assert open_document(path).pose.allclose(doc.pose, atol=0.0)
    saver.discard()
    assert not path.exists()


def test_dump_prints_to_out(user_cache):
    from bones.editor.controller import Controller

    out = io.StringIO()
    c = Controller(Document(human_skeleton()), out=out)
    c.key("d")
    assert out.getvalue().startswith("[FRAME]\n# ")
    assert (user_cache / "human.dumps.txt").read_text() == out.getvalue()


def test_a_dumps_file_opens_as_an_animation_of_its_frames(tmp_path):
    doc = human_doc(tmp_path)
    doc.select("LArm")
    dump_frame(doc)
    doc.rotate_selected(0.5)
    dump_frame(doc)
    anim = open_document(dumps_path(doc))
    assert set(anim.keys) == {"LArm"}
    rows = anim.keys["LArm"]
    np.testing.assert_array_equal(rows[:, 0], [0, 83])        # 12 frames a second
    b = doc.selected
    np.testing.assert_allclose(rows[:, 1], [doc.pose.rotation[b] - 0.5, doc.pose.rotation[b]],
                               atol=5e-5)
    anim.timeline.scrub(anim.duration, anim.duration)
    anim.show_time()
    assert anim.pose.rotation[b] == pytest.approx(doc.pose.rotation[b], abs=5e-5)


def test_a_3d_skeleton_is_a_clear_error():
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("Hips")
    with pytest.raises(ValueError, match="edits 2D skeletons; this one is 3D"):
        Document(b.build())


def test_an_overflowing_number_is_a_format_error_not_a_value_error(tmp_path):
    bad = tmp_path / "huge.txt"
    bad.write_text("# 0 0 0 10 1 0 Root\n## 0 0 1e999 5 0 0 Arm\n")
    with pytest.raises(bones.FormatError, match=r"huge\.txt:2:8: .*overflows"):
        open_document(bad)


def test_save_reopen_native_keeps_everything_exactly(tmp_path):
    doc = human_doc()
    doc.select("LForearm")
    doc.rotate_selected(0.123456789)
    doc.limit_here("max")
    doc.insert_key(all_bones=True)
    doc.timeline.scrub(0.36, 1.0)
    doc.change_length(1.5)
    doc.insert_key()
    notes = save_document(doc, tmp_path / "puppet.json")
    assert notes == [] and doc.format == "native" and not doc.dirty
    again = open_document(tmp_path / "puppet.json")
    assert again.skeleton.with_rest(again.pose) == doc.skeleton.with_rest(doc.pose)
    assert again.skeleton.max_angle[doc.selected] == doc.skeleton.max_angle[doc.selected]
    assert set(again.keys) == set(doc.keys)
    for name, rows in doc.keys.items():
        np.testing.assert_array_equal(again.keys[name], rows)


EDITS = st.one_of(
    st.tuples(st.just("rotate"), st.floats(-1.0, 1.0)),
    st.tuples(st.just("length"), st.floats(-20.0, 20.0)),
    st.tuples(st.just("select"), st.integers(-3, 3)),
    st.tuples(st.just("move"), st.floats(-100.0, 100.0)),
    st.tuples(st.just("key"), st.booleans()),
    st.tuples(st.just("unkey"), st.booleans()),
    st.tuples(st.just("time"), st.integers(0, 20)),
    st.tuples(st.just("limit"), st.sampled_from(["min", "max"])),
    st.tuples(st.just("aim"), st.floats(-150.0, 150.0)),
)


@settings(max_examples=30, deadline=None)
@given(st.lists(EDITS, max_size=25), st.integers(0, 25))
def test_any_edits_undo_exactly_and_redo_to_the_end(edits, undo_some):
    doc = human_doc()
    start = doc.state
    for kind, value in edits:
        if kind == "rotate":
            doc.rotate_selected(value)
        elif kind == "length":
            doc.change_length(value)
        elif kind == "select":
            doc.select_step(value)
        elif kind == "move":
            doc.move_puppet((value, -value / 2))
        elif kind == "key":
            doc.insert_key(all_bones=value)
        elif kind == "unkey":
            doc.delete_key(all_bones=value)
        elif kind == "time":                    # posing by the clock: not an edit
            doc.timeline.scrub(value * 0.04, 1.0)
            doc.show_time()
        elif kind == "limit":
            doc.limit_here(value)
        else:
            doc.set_angle(value / 50)
    undone = [doc.undo() for _ in range(undo_some)]
    for label in undone:
        if label is not None:
            doc.redo()
    if any(undone):                             # redo ends on the last command's state
        last = doc.history.undo()
        doc.history.redo()
        assert last is not None and doc.state.same_as(last.after)
    while doc.undo():
        pass
    assert doc.state.same_as(start) and not doc.dirty


# --------------------------------------------------------------------------- skin overlay
def test_rigid_quads_are_drawn_in_their_own_colours_faded_to_quad_alpha():
    from bones.editor.skin_overlay import QUAD_ALPHA, QUADS, SkinOverlay
    from bones.render import Camera2D, project
    from render_support import headless

    skel = human_skeleton()
    pose = skel.rest_pose()
    world = bones.fk(skel, pose)
    r = headless((200, 200))
    cam = Camera2D(-100, 100, -100, 100)
    r.begin(cam)
    overlay = SkinOverlay()
    overlay.draw(r, QUADS, skel, pose, world, [])
    image = r.read()[..., :3].astype(int)
    rigid = overlay.rigid(skel, pose)
    placed = rigid.place(world)
    poly = next(k for k, p in enumerate(rigid.polygons) if skel.names[p.bone] == "Back")
    a = rigid.offsets[poly]
    # a point inside the quad's triangle (0, 2, 3): its vertex colours mixed by barycentric
    # weights, over the black background at QUAD_ALPHA
    bary = np.array([0.45, 0.15, 0.4])
    spot = bary @ placed[a:a + 4][[0, 2, 3]]
    x, y = np.floor(project(cam.matrix(1.0), [spot], (200, 200))[0]).astype(int)
    want = 255 * QUAD_ALPHA * (bary @ rigid.colors[a:a + 4][[0, 2, 3], :3])
    assert np.abs(image[y, x] - want).max() < 12, (image[y, x], want)


def test_playing_a_saved_document_leaves_it_saved_and_an_edited_one_edited():
    skel = human_skeleton()
    knee = skel.index("LShin")
    keys = {"LShin": np.array([[0.0, -0.1, 42.0], [1000.0, -1.5, 42.0]])}
    doc = Document(skel, keys=keys)
    assert not doc.dirty
    doc.timeline.scrub(0.5, doc.duration)
    doc.show_time()
    assert doc.pose.rotation[knee] == pytest.approx(-0.8)  # the keyed pose is shown ...
    assert not doc.dirty                                    # ... without unsaved changes
    doc.apply("edit", pose=bones.rotate(skel, doc.pose, "Head", 0.1))
    doc.timeline.scrub(0.25, doc.duration)
    doc.show_time()
    assert doc.dirty                                        # a real edit stays unsaved
