"""The editor in its window, headless: pygame events posted, the screen read back.

Runs with ``SDL_VIDEODRIVER=offscreen SDL_AUDIODRIVER=dummy`` (set here before pygame
starts) on Mesa's software OpenGL; skips, saying why, where no GL context opens.

A window's GL context must be the first one its process opens (after a headless EGL context
moderngl no longer finds it), so these cases run in a process of their own:
``test_editor_window.py`` runs this file in a child pytest and reports each case.
"""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import math

import numpy as np
import pytest

pygame = pytest.importorskip("pygame")

from bones.editor.controller import Controller  # noqa: E402
from bones.editor.document import Document  # noqa: E402
from bones.editor.files import open_document, recovery_path  # noqa: E402
from bones.editor.view import View  # noqa: E402
from bones.io.tutorial import text as tutorial  # noqa: E402
from bones.samples import human_skeleton  # noqa: E402

SIZE = 400


@pytest.fixture(scope="module")
def window():
    from bones.editor.window import EditorWindow

    try:
        win = EditorWindow(Controller(Document(human_skeleton()), View(SIZE, SIZE)),
                           (SIZE, SIZE))
    except Exception as e:  # pygame.error, moderngl.Error: no display or no GL here
        pytest.skip(f"no OpenGL window opens here ({type(e).__name__}: {e})")
    yield win
    win.close()


@pytest.fixture
def win(window, tmp_path, monkeypatch, user_cache):
    """The window on a fresh built-in human saved beside tmp_path/human.txt."""
    monkeypatch.chdir(tmp_path)
    doc = Document(human_skeleton(), path=tmp_path / "human.txt")
    window.controller = Controller(doc, View(SIZE, SIZE))
    pygame.event.clear()
    return window


def key(k, mod=0):
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=k, mod=mod))


def shot(win, dt=0.0):
    """Handle the posted events, draw, and read the frame back (H, W, 4)."""
    win.frame(dt, flip=False)
    return win.read()


def pixel(image, point, radius=1):
    """The brightest-in-blue and the mean colour around the window pixel of world `point`."""
    sx, sy = win_view().to_screen(np.asarray(point, dtype=float))
    x, y = int(sx), int(sy)
    patch = image[y - radius: y + radius + 1, x - radius: x + radius + 1, :3].astype(int)
    return patch.reshape(-1, 3)


_VIEW = View(SIZE, SIZE)


def win_view():
    return _VIEW


def along(doc, bone, frac):
    """The world point `frac` of the way from bone's head to its tip."""
    w = doc.world()[doc.skeleton.index(bone)]
    return w[:2, 2] + w[:2, 0] * doc.pose.length[doc.skeleton.index(bone)] * frac


def test_n_twice_selects_the_third_bone_in_selected_colours(win):
    doc = win.controller.doc
    spot = along(doc, "Neck", 0.5)
    before = pixel(shot(win), spot)
    assert before[:, 0].max() > 100 and before[:, 2].max() < 40     # red-green: unselected
    key(pygame.K_n)
    key(pygame.K_n)
    after = pixel(shot(win), spot)
    third = doc.skeleton.tree_order[2]
    assert win.controller.doc.selected == third and doc.skeleton.names[third] == "Neck"
    # the tutorial's selected colours: blue at the head, yellow at the tip
    px = after[np.argmax(after[:, 2])]
    assert px[2] > 120 and px[2] > px[0], px


def test_left_arrow_turns_the_bone_by_0_1_and_moves_its_drawing(win):
    ctl = win.controller
    ctl.doc.select("LArm")
    b = ctl.doc.selected
    old_angle = float(ctl.doc.pose.rotation[b])
    old_spot = along(ctl.doc, "LArm", 0.6)
    image = shot(win)
    assert pixel(image, old_spot)[:, 2].max() > 100
    key(pygame.K_LEFT)
    image = shot(win)
    assert float(ctl.doc.pose.rotation[b]) == pytest.approx(old_angle + 0.1, abs=1e-12)
    # where the rotated bone should now be drawn: turned 0.1 rad counter-clockwise about its
    # head, computed here from the old drawing's geometry
    head = along(ctl.doc, "LArm", 0.0)
    c, s = math.cos(0.1), math.sin(0.1)
    expected = head + np.array([[c, -s], [s, c]]) @ (old_spot - head)
    assert pixel(image, expected)[:, 2].max() > 100
    assert pixel(image, old_spot, radius=0).max() < 30        # the old place is dark now


def test_insert_key_then_play_reproduces_the_keyed_pose(win):
    ctl = win.controller
    key(pygame.K_k, pygame.KMOD_SHIFT)                  # all bones at 0 s
    for _ in range(10):
        key(pygame.K_PERIOD)                            # 10 frames: 0.4 s
    key(pygame.K_n)
    for _ in range(4):
        key(pygame.K_LEFT)
    key(pygame.K_UP, pygame.KMOD_SHIFT)
    key(pygame.K_k)
    keyed_image = shot(win)
    keyed_pose = ctl.doc.pose
    assert ctl.doc.timeline.time_ms == 400
    key(pygame.K_HOME)
    start_image = shot(win)
    assert not np.array_equal(start_image[40:360], keyed_image[40:360])
    key(pygame.K_l)                                     # loop off: stop at the end
    key(pygame.K_a)
    shot(win, 0.0)
    assert ctl.doc.timeline.playing
    played = shot(win, 1.0)
    assert not ctl.doc.timeline.playing and ctl.doc.timeline.time == pytest.approx(0.4)
    assert ctl.doc.pose.allclose(keyed_pose)
    # the drawing between the status lines and the timeline strip is the keyed one
    assert np.array_equal(played[40:360], keyed_image[40:360])


def test_d_writes_a_dump_that_loads_back_as_the_same_pose(win, tmp_path):
    ctl = win.controller
    ctl.doc.select("RArm")
    key(pygame.K_RIGHT)
    key(pygame.K_DOWN)
    key(pygame.K_d)
    shot(win)
    frames = tutorial.read_frames(tmp_path / "human.txt.dumps.txt")
    assert len(frames) == 1
    pose = ctl.doc.pose
    assert frames[0].skeleton.rest_pose().replace(scale=pose.scale).allclose(pose, atol=5e-5)


def test_save_reopen_compare(win, tmp_path):
    ctl = win.controller
    key(pygame.K_n)
    key(pygame.K_LEFT, pygame.KMOD_SHIFT)
    key(pygame.K_BACKSLASH)         # the tutorial's format holds no limits: clear the shown ones
    key(pygame.K_k, pygame.KMOD_SHIFT)
    key(pygame.K_s, pygame.KMOD_CTRL)
    before = shot(win)
    assert not ctl.doc.dirty and (tmp_path / "human.txt").exists()
    saved_pose, saved_keys, selected = ctl.doc.pose, ctl.doc.keys, ctl.doc.selected
    key(pygame.K_o, pygame.KMOD_CTRL)                   # prompt starts at the document's path
    key(pygame.K_RETURN)
    shot(win)
    ctl.doc.select(selected)
    after = shot(win)
    assert ctl.doc is not None and ctl.doc.path == tmp_path / "human.txt" and not ctl.error
    assert ctl.doc.pose.replace(scale=saved_pose.scale).allclose(saved_pose, atol=5e-5)
    assert set(ctl.doc.keys) == set(saved_keys)
    # the file keeps 4 decimals, which may move an edge pixel's coverage, no more
    diff = np.abs(after[40:360].astype(int) - before[40:360].astype(int)).max(axis=-1)
    assert np.count_nonzero(diff > 64) <= 10 and np.count_nonzero(diff) < 200


def test_undo_returns_exactly_to_the_earlier_state(win):
    ctl = win.controller
    start_state = ctl.doc.state
    start_image = shot(win)
    for k in (pygame.K_n, pygame.K_LEFT, pygame.K_UP, pygame.K_n, pygame.K_RIGHT,
              pygame.K_LEFTBRACKET, pygame.K_k):
        key(k)
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=(250, 150), button=1))
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, pos=(250, 150), button=1))
    shot(win)
    assert ctl.doc.dirty
    for _ in range(7):                                  # 6 edits (n is not one) + the click
        key(pygame.K_z, pygame.KMOD_CTRL)
    shot(win)
    assert ctl.doc.state.same_as(start_state) and not ctl.doc.dirty
    ctl.doc.select(0)
    assert np.array_equal(shot(win)[40:360], start_image[40:360])


def test_click_moves_the_puppet(win):
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=(300, 120), button=1))
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, pos=(300, 120), button=1))
    shot(win)
    np.testing.assert_allclose(win.controller.doc.world()[0, :2, 2], [100.0, 80.0])


def test_a_crash_leaves_a_loadable_recovery_file(win, tmp_path, monkeypatch):
    from bones.editor.window import crash_guard

    ctl = win.controller
    key(pygame.K_n)
    key(pygame.K_LEFT)
    key(pygame.K_k)
    shot(win)
    edited = ctl.doc.pose

    def broken(dt):
        raise RuntimeError("simulated crash in the frame loop")

    monkeypatch.setattr(ctl, "tick", broken)
    with pytest.raises(RuntimeError, match="simulated"), crash_guard(ctl):
        win.frame(0.016, flip=False)
    path = recovery_path(ctl.doc)
    assert path == tmp_path / "human.txt.recovery.json"
    back = open_document(path)
    # the native format keeps every bit: the recovered document is the edited one
    assert back.skeleton.with_rest(back.pose) == ctl.doc.skeleton.with_rest(edited)
    assert set(back.keys) == {"Back"}


def test_uncaught_exception_hook_writes_recovery(win, tmp_path, capsys):
    import sys

    from bones.editor.window import crash_guard

    ctl = win.controller
    key(pygame.K_UP)
    shot(win)
    with crash_guard(ctl):
        try:
            raise ValueError("uncaught elsewhere")
        except ValueError as e:
            sys.excepthook(type(e), e, e.__traceback__)
    assert open_document(recovery_path(ctl.doc)).pose.length[0] == pytest.approx(0.1)
    assert "uncaught elsewhere" in capsys.readouterr().err


def test_quit_with_unsaved_changes_asks_in_the_window(win):
    ctl = win.controller
    key(pygame.K_LEFT)
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    image = shot(win)
    assert ctl.running and ctl.confirm is not None
    assert image[SIZE // 2 - 10: SIZE // 2 + 10, 20:380, :3].max() > 200   # the question
    key(pygame.K_ESCAPE)
    shot(win)
    assert ctl.running and ctl.confirm is None


def test_a_broken_file_shows_its_error_in_the_window(win, tmp_path):
    from bones.editor.window import start

    bad = tmp_path / "broken.txt"
    bad.write_text("# 0 0 0 10 0 0 Root\n## 0 0 0 -4 0 0 Arm\n")
    ctl = start(bad)
    ctl.view = View(SIZE, SIZE)
    win.controller = ctl
    image = shot(win)
    assert ctl.running and ctl.error and "broken.txt:2:" in ctl.message
    band = image[32:48, :, :3].astype(int)           # the error line under the status lines
    assert ((band[..., 0] > 150) & (band[..., 1] < 140)).any()  # drawn in red


def test_skin_key_steps_through_quads_and_joint_fill(win):
    doc = win.controller.doc
    b = doc.skeleton.index("LThigh")
    w = doc.world()[b]
    beside = along(doc, "LThigh", 0.5) + w[:2, 1] * 3.5     # inside the 10-wide quad
    assert pixel(shot(win), beside).max() < 10
    key(pygame.K_s)
    image = shot(win)
    assert win.controller.skin_mode == "rigid quads"
    assert pixel(image, beside).max() > 40
    key(pygame.K_s)
    shot(win)
    assert win.controller.skin_mode == "joint fill"
    key(pygame.K_s)
    image = shot(win)
    assert win.controller.skin_mode == "off"
    assert pixel(image, beside).max() < 10


def test_weighted_mesh_follows_the_bones(win, tmp_path):
    from bones.editor.window import start

    mesh = tmp_path / "dot.mesh"
    mesh.write_text("2\n10.0 30.0 Back 1.0\n-10.0 30.0 Back 0.5 Root 0.5\n")
    ctl = start(None, mesh)
    ctl.view = View(SIZE, SIZE)
    win.controller = ctl
    assert not ctl.error and len(ctl.doc.skins) == 1
    for _ in range(3):
        key(pygame.K_s)
    ctl.doc.select("Back")
    key(pygame.K_LEFT)
    image = shot(win)
    assert ctl.skin_mode == "weighted mesh"
    # expected here by hand: the Back turns 0.1 rad about its head at the origin; a vertex
    # half on the Root (which stays) moves half as far (linear blend)
    c, s = math.cos(0.1), math.sin(0.1)
    rotated = np.array([[c, -s], [s, c]])
    first = rotated @ [10.0, 30.0]
    second = 0.5 * (rotated @ [-10.0, 30.0]) + 0.5 * np.array([-10.0, 30.0])
    for p in (first, second):
        assert np.median(pixel(image, p)[:, 0]) > 150, p
    assert pixel(image, (10.0, 30.0), radius=0).max() < 60


def test_dragging_a_tip_moves_it_to_the_cursor_within_a_pixel(win):
    pytest.importorskip("bones.ik", reason="IK drags need bones.ik")
    ctl = win.controller
    doc = ctl.doc
    b = doc.skeleton.index("LForearm")
    tip = ctl.view.to_screen(along(doc, "LForearm", 1.0))
    cursor = tip + np.array([-9.0, -12.0])
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=tuple(tip), button=1))
    for f in (0.25, 0.5, 0.75, 1.0):
        pos = tuple(tip + f * (cursor - tip))
        pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=pos, buttons=(1, 0, 0),
                                             rel=(0, 0)))
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, pos=tuple(cursor), button=1))
    image = shot(win)
    assert doc.selected == b
    moved = ctl.view.to_screen(along(doc, "LForearm", 1.0))
    assert np.linalg.norm(moved - cursor) <= 1.0, (moved, cursor)
    # the forearm is drawn up to the cursor: its tip colour (green) right beside it
    near = along(doc, "LForearm", 0.9)
    assert pixel(image, near)[:, 1].max() > 120
    assert ctl.doc.undo() == "IK drag" and not ctl.doc.dirty


def test_onion_skins_show_the_neighbouring_keys_faintly(win):
    ctl = win.controller
    ctl.doc.select("LArm")
    key(pygame.K_k)                                     # key at 0 s
    for _ in range(10):
        key(pygame.K_PERIOD)
    for _ in range(8):
        key(pygame.K_LEFT)                              # 0.8 rad further at 0.4 s
    key(pygame.K_k)
    shot(win)
    ghost_spot = along(ctl.doc, "LArm", 0.6)            # where the arm is at the 0.4 s key
    for _ in range(5):
        key(pygame.K_COMMA)                             # back to 0.2 s: half way
    plain = shot(win)
    key(pygame.K_o)
    onion = shot(win)
    assert pixel(plain, ghost_spot).max() < 10
    ghost = pixel(onion, ghost_spot)
    assert 20 < ghost.max() < 160                       # there, and faint (alpha 0.3)
