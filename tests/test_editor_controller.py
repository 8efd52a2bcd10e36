"""The editor's controller: keys, mouse, prompts, status and help, without any display."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest

from bones.editor.controller import BINDINGS, Controller, help_lines
from bones.editor.document import Document
from bones.editor.files import open_document, recovery_path
from bones.editor.view import View
from bones.samples import human_skeleton

pytestmark = pytest.mark.usefixtures("user_cache")


@pytest.fixture
def ctl(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return Controller(Document(human_skeleton()), View(400, 400), out=io.StringIO())


def test_tutorial_keys(ctl):
    ctl.key("n")
    ctl.key("n")
    assert ctl.doc.selected_name == "Neck"
    ctl.key("left")
    assert ctl.doc.pose.rotation[ctl.doc.selected] == pytest.approx(0.1)
    ctl.key("right")
    ctl.key("right")
    assert ctl.doc.pose.rotation[ctl.doc.selected] == pytest.approx(-0.1)
    ctl.key("up")
    assert ctl.doc.pose.length[ctl.doc.selected] == pytest.approx(12.1)
    ctl.key("down", shift=True)
    assert ctl.doc.pose.length[ctl.doc.selected] == pytest.approx(11.6)
    ctl.key("p")
    assert ctl.doc.selected_name == "Back"
    ctl.key("a")
    assert ctl.doc.timeline.playing
    ctl.key("a")
    assert not ctl.doc.timeline.playing


def test_ctrl_z_undo_and_redo(ctl):
    before = ctl.doc.state
    ctl.key("left")
    after = ctl.doc.state
    ctl.key("z", ctrl=True)
    assert ctl.doc.state is before
    ctl.key("z", shift=True, ctrl=True)
    assert ctl.doc.state is after
    ctl.key("z", ctrl=True)
    ctl.key("y", ctrl=True)
    assert ctl.doc.state is after


def test_click_on_empty_space_moves_the_puppet(ctl):
    ctl.press(300, 100)
    ctl.release(300, 100)
    np.testing.assert_allclose(ctl.doc.world()[0, :2, 2], [100.0, 100.0])
    ctl.key("z", ctrl=True)
    np.testing.assert_allclose(ctl.doc.world()[0, :2, 2], [0.0, 0.0])


def test_drag_a_bone_selects_and_rotates_it(ctl):
    doc = ctl.doc
    b = doc.skeleton.index("LThigh")
    head, tip = doc.world()[b, :2, 2], doc.world()[b, :2, 2] + doc.world()[b, :2, 0] * 45
    mid = (head + tip) / 2
    sx, sy = ctl.view.to_screen(mid)
    ctl.press(sx, sy)
    assert doc.selected == b
    target = head + np.array([10.0, -30.0])
    tx, ty = ctl.view.to_screen(target)
    ctl.motion(tx, ty)
    ctl.release(tx, ty)
    x_axis = doc.world()[b, :2, 0]
    assert math.atan2(x_axis[1], x_axis[0]) == pytest.approx(math.atan2(-30, 10))
    assert doc.undo() == "rotate" and doc.undo() is None


def _drag_bone(ctl, bone, frac, points, shift=False):
    doc = ctl.doc
    b = doc.skeleton.index(bone)
    w = doc.world()[b]
    grab = w[:2, 2] + w[:2, 0] * doc.pose.length[b] * frac
    ctl.press(*ctl.view.to_screen(grab), shift=shift)
    for p in points:
        ctl.motion(*ctl.view.to_screen(np.asarray(p)), shift=shift)
    ctl.release(*ctl.view.to_screen(np.asarray(points[-1] if points else grab)), shift=shift)
    return b


def test_a_click_on_a_bone_selects_it_without_turning_it(ctl):
    before = ctl.doc.state
    b = _drag_bone(ctl, "LArm", 0.5, [])
    assert ctl.doc.selected == b and ctl.doc.state is before and not ctl.doc.history.can_undo


def test_dragging_off_axis_turns_by_the_swept_angle(ctl):
    doc = ctl.doc
    b = doc.skeleton.index("LArm")
    start = float(doc.pose.rotation[b])
    head = doc.world()[b, :2, 2]
    w = doc.world()[b]
    grab = head + w[:2, 0] * 20 + w[:2, 1] * 3              # beside the bone, 3 units off
    ctl.press(*ctl.view.to_screen(grab))
    turn = 0.4
    c, s = math.cos(turn), math.sin(turn)
    to = head + np.array([[c, -s], [s, c]]) @ (grab - head)
    ctl.motion(*ctl.view.to_screen(to))
    ctl.release(*ctl.view.to_screen(to))
    assert doc.pose.rotation[b] == pytest.approx(start + turn, abs=1e-9)


def test_shift_drag_snaps_to_15_degrees(ctl):
    doc = ctl.doc
    b = doc.skeleton.index("LArm")
    head = doc.world()[b, :2, 2]
    _drag_bone(ctl, "LArm", 0.5, [head + np.array([10.0, -3.0])], shift=True)
    ratio = doc.pose.rotation[b] / (math.pi / 12)
    assert ratio == pytest.approx(round(ratio)) and doc.pose.rotation[b] != pytest.approx(
        human_skeleton().rest_rotation[b])


def test_dragging_past_a_limit_and_back_finds_the_same_place(ctl):
    doc = ctl.doc
    b = doc.skeleton.index("LShoulder")
    start = float(doc.pose.rotation[b])
    head = doc.world()[b, :2, 2]
    w = doc.world()[b]
    grab = head + w[:2, 0] * 7                       # mid-bone: the tip is 7 away
    ring = [head + 7 * np.array([math.cos(a), math.sin(a)])
            for a in math.atan2(w[1, 0], w[0, 0]) + np.array([0.3, 0.6, 0.9, 0.6, 0.3, 0.0])]
    ctl.press(*ctl.view.to_screen(grab))
    for p in ring[:3]:
        ctl.motion(*ctl.view.to_screen(p))
    assert doc.pose.rotation[b] == pytest.approx(doc.skeleton.max_angle[b])   # held at 110°
    for p in ring[3:]:
        ctl.motion(*ctl.view.to_screen(p))
    ctl.release(*ctl.view.to_screen(ring[-1]))
    assert doc.pose.rotation[b] == pytest.approx(start, abs=1e-9)


def test_quit_with_unsaved_changes_asks_first(ctl, tmp_path):
    ctl.key("escape")
    assert not ctl.running      # nothing to lose
    ctl.running = True
    ctl.key("left")
    ctl.key("escape")
    assert ctl.running and ctl.confirm is not None and "Unsaved" in ctl.overlay_text()
    ctl.key("escape")
    assert ctl.running and ctl.confirm is None
    ctl.key("q", ctrl=True)
    ctl.key("y")                # save first: the built-in human needs a name
    assert ctl.prompt is not None and ctl.running
    ctl.prompt.text = str(tmp_path / "mine.txt")
    ctl.key("return")
    assert not ctl.running
    assert open_document(tmp_path / "mine.txt").pose.rotation[0] == pytest.approx(0.1)


def test_quit_without_saving(ctl):
    ctl.key("left")
    ctl.key("escape")
    ctl.key("n")
    assert not ctl.running


def test_open_a_broken_file_shows_the_error_and_keeps_running(ctl, tmp_path):
    bad = tmp_path / "broken.txt"
    bad.write_text("# 0 0 0 1 0 0 Root\n## 0 0 x 1 0 0 Arm\n")
    doc = ctl.doc
    ctl.key("o", ctrl=True)
    ctl.prompt.text = ""
    ctl.text(str(bad))
    ctl.key("return")
    assert ctl.running and ctl.doc is doc and ctl.error
    assert "broken.txt:2:" in ctl.message and "angle" in ctl.message
    assert "broken.txt:2:" in ctl.status_line()


def test_open_another_file(ctl, tmp_path):
    good = tmp_path / "two.txt"
    good.write_text("# 0 0 0 10 1 0 Root\n## 0 0 0.5 5 0 0 Tip 0 0.5 5 100 1.5 5\n")
    ctl.open_file(str(good))
    assert ctl.doc.skeleton.names == ("Root", "Tip") and not ctl.error
    assert ctl.doc.duration == pytest.approx(0.1)


def test_save_as_prompt_and_save(ctl, tmp_path):
    ctl.key("left")
    ctl.key("s", ctrl=True)
    assert ctl.prompt.label == "save as"
    ctl.prompt.text = str(tmp_path / "p.txt")
    ctl.key("return")
    assert not ctl.doc.dirty and (tmp_path / "p.txt").exists()
    ctl.key("left")
    ctl.key("s", ctrl=True)
    assert ctl.prompt is None and not ctl.doc.dirty


def test_save_error_is_shown(ctl, tmp_path):
    ctl.key("s", ctrl=True)
    ctl.prompt.text = str(tmp_path / "x.unknown")
    ctl.key("return")
    assert ctl.error and "x.unknown" not in str(ctl.doc.path)


def test_timeline_keys(ctl):
    ctl.key("k", shift=True)
    ctl.key(".", shift=True)
    assert ctl.doc.timeline.time_ms == 400
    ctl.key("left")
    ctl.key("k")
    ctl.key("home")
    assert ctl.doc.pose.rotation[0] == pytest.approx(0.0)
    ctl.key("end")
    assert ctl.doc.pose.rotation[0] == pytest.approx(0.1)
    ctl.key("page up")
    assert ctl.doc.timeline.time_ms == 360
    assert tuple(ctl.doc.keys["Root"][:, 0]) == (0, 360)
    ctl.key("x")
    assert tuple(ctl.doc.keys["Root"][:, 0]) == (0,)
    ctl.key("page up")          # no key here now: an error message, not an exception
    assert ctl.error
    ctl.key("=")
    assert ctl.doc.timeline.speed == 1.5
    ctl.key("l")
    assert not ctl.doc.timeline.loop


def test_timeline_strip_scrubs(ctl):
    ctl.key("k")
    ctl.press(200, 395)         # the middle of the strip along the bottom
    ctl.release(200, 395)
    assert ctl.doc.timeline.time == pytest.approx(0.5)   # duration 0 + 1 s of room


def test_limit_keys(ctl):
    ctl.doc.select("LArm")
    ctl.key("left")
    ctl.key("]")
    ctl.key("left")
    assert ctl.doc.pose.rotation[ctl.doc.selected] == pytest.approx(
        ctl.doc.skeleton.max_angle[ctl.doc.selected])
    ctl.key("\\")
    assert "limits [none, none]" in ctl.status_line()


def test_status_line_says_file_bone_angle_length_time(ctl):
    ctl.key("n")
    ctl.key("left")
    line = ctl.status_line()
    for part in ("<built-in human> *", "Back", "angle +1.6708", "length 60.0000", "t 0.000"):
        assert part in line


def test_help_lists_every_key():
    text = "\n".join(help_lines())
    for b in BINDINGS:
        for k in b.keys:
            shown = f"ctrl+{k}" if b.ctrl else k
            assert shown in text, shown


@pytest.fixture
def autosaved(tmp_path, monkeypatch):
    """A controller on the built-in human, one edit made and 30.5 s gone by on its clock."""
    monkeypatch.chdir(tmp_path)
    now = [0.0]
    ctl = Controller(Document(human_skeleton()), clock=lambda: now[0])
    ctl.key("left")
    now[0] = 30.5
    ctl.tick(0.016)
    return ctl


def test_tick_autosaves_after_30_seconds(autosaved):
    assert recovery_path(autosaved.doc).exists()
    autosaved.key("escape")
    autosaved.key("n")
    assert not recovery_path(autosaved.doc).exists()


def test_save_as_removes_the_recovery_file_written_under_the_old_name(autosaved, tmp_path,
                                                                    user_cache):
    written = user_cache / "human.recovery.json"
    assert written.exists()
    autosaved.key("s", ctrl=True)
    (tmp_path / "puppets").mkdir()
    autosaved.prompt.text = str(tmp_path / "puppets" / "mine.txt")
    autosaved.key("return")
    assert not autosaved.error and not autosaved.doc.dirty
    assert not written.exists() and not recovery_path(autosaved.doc).exists()


def test_frame_all_and_pan(ctl):
    ctl.doc.move_puppet((500.0, 300.0))
    ctl.key("f")
    world = ctl.doc.world()
    pts = ctl.view.to_screen(world[:, :2, 2])
    assert (pts[:, 0] > 0).all() and (pts[:, 0] < 400).all()
    assert (pts[:, 1] > 30).all() and (pts[:, 1] < 400 - 28).all()
    before = ctl.view.to_screen(np.array([500.0, 300.0]))
    ctl.pan(10, -5)
    after = ctl.view.to_screen(np.array([500.0, 300.0]))
    np.testing.assert_allclose(after, before + np.array([10.0, -5.0]))


def test_ik_chain_stops_below_the_root_and_at_three_bones():
    from bones.editor.adapters import ik_chain

    skel = human_skeleton()
    names = lambda ids: [skel.names[i] for i in ids]  # noqa: E731
    assert names(ik_chain(skel, skel.index("LForearm"))) == ["LShoulder", "LArm", "LForearm"]
    assert names(ik_chain(skel, skel.index("LShin"))) == ["LThigh", "LShin"]
    assert names(ik_chain(skel, skel.index("Back"))) == ["Back"]


def test_the_key_that_opens_a_prompt_is_not_typed_into_it(ctl, tmp_path):
    ctl.key("left")
    ctl.key("escape")
    ctl.key("y")                # save first: opens the save-as prompt
    ctl.text("y")               # the same key press, as SDL also sends it as text
    start = str(tmp_path / "human.txt")
    assert ctl.prompt.text == start
    ctl.text("y")               # typed on purpose
    assert ctl.prompt.text == start + "y"


def test_a_crash_with_nothing_unsaved_writes_no_recovery_file(ctl, tmp_path):
    from bones.editor.window import crash_guard

    with pytest.raises(RuntimeError), crash_guard(ctl):
        raise RuntimeError("crash before any edit")
    assert not recovery_path(ctl.doc).exists()


@pytest.mark.parametrize("name", ["SIGTERM", "SIGHUP", "SIGQUIT"])
def test_term_hangup_and_quit_signals_write_the_recovery_file_and_exit(ctl, tmp_path, name):
    import signal

    from bones.editor.window import crash_guard

    if not hasattr(signal, name):
        pytest.skip(f"no {name} here")
    sig = getattr(signal, name)

    def outside(signum, frame):
        raise AssertionError(f"{name} reached the handler crash_guard should replace")

    # a handler of our own, not the default: the signal cannot end pytest, and crash_guard
    # must put it back
    previous = signal.signal(sig, outside)
    try:
        ctl.key("left")
        edited = ctl.doc.pose.rotation[ctl.doc.selected]
        with pytest.raises(SystemExit) as exit_, crash_guard(ctl):
            signal.raise_signal(sig)
        assert exit_.value.code == 128 + sig
        assert signal.getsignal(sig) is outside
    finally:
        signal.signal(sig, previous)
    back = open_document(recovery_path(ctl.doc))
    assert back.pose.rotation[ctl.doc.selected] == pytest.approx(edited, abs=5e-5)


def test_a_signal_ignored_before_the_editor_started_stays_ignored(ctl):
    import signal

    from bones.editor.window import crash_guard

    if not hasattr(signal, "SIGHUP"):
        pytest.skip("no SIGHUP here")
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)      # as under nohup
    try:
        ctl.key("left")
        with crash_guard(ctl):
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
            signal.raise_signal(signal.SIGHUP)
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, previous)
    assert not recovery_path(ctl.doc).exists()


def test_no_window_is_a_one_line_error(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    src = Path(__file__).resolve().parent.parent / "src"
    env = {**os.environ, "SDL_VIDEODRIVER": "no-such-driver", "PYTHONPATH": str(src),
           "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
    done = subprocess.run([sys.executable, "-m", "bones", "edit"], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith(
        "bones: error: cannot open the editor's OpenGL window")
    assert not list(tmp_path.iterdir())


def test_ik_drag_out_of_reach_says_how_far_short(ctl):
    pytest.importorskip("bones.ik", reason="IK drags need bones.ik")
    doc = ctl.doc
    b = doc.skeleton.index("LForearm")
    w = doc.world()[b]
    tip = w[:2, 2] + w[:2, 0] * doc.pose.length[b]
    ctl.press(*ctl.view.to_screen(tip))
    near = tip + np.array([-3.0, 4.0])
    ctl.motion(*ctl.view.to_screen(near))
    w = doc.world()[b]
    np.testing.assert_allclose(w[:2, 2] + w[:2, 0] * doc.pose.length[b], near, atol=0.05)
    assert ctl.message == ""
    far = tip + np.array([-150.0, 0.0])                  # beyond the arm's 76 units
    ctl.motion(*ctl.view.to_screen(far))
    ctl.release(*ctl.view.to_screen(far))
    assert "short of the mouse" in ctl.message
    assert doc.undo() == "IK drag" and not doc.dirty
