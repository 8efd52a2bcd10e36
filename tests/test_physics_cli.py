"""Physics where the user is: ``bones render --physics``, the demo's kick scene (the foot stops
at the wall, the hair swings, the body falls onto the floor), ``bones demo``'s kick video and
the editor's physics toggle."""

from __future__ import annotations

import json

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

import bones
from bones.cli import main
from bones.pose.edit import clamp_angle
from bones.pose.fk import fk, tails
from bones.samples import animated_human
from render_support import headless

pytest.importorskip("pymunk", reason='the ragdoll needs pymunk: pip install "bones[physics]"')

from bones.cli.demo import FLOOR_Y, RAGDOLL_START, WALL_X, kick_scene

FPS = 30.0


@pytest.fixture(scope="module")
def kick():
    """The kick scene stepped at 30 fps: (skeleton, the clip's poses, the physics' poses,
    frame times, the contacts' capsule radii by bone)."""
    asset, settings, _ = kick_scene()
    s = asset.skeleton
    clip = asset.clips["kick"]
    run = settings.build(s)
    frames = round((clip.duration + run.after) * FPS) + 1
    times = np.arange(frames) / FPS
    animated = [clip.sample(min(t, clip.duration)) for t in times]
    simulated = [run.step(p, float(t), 1 / FPS) for p, t in zip(animated, times, strict=True)]
    radius = dict(zip(s.names, run.ragdoll.shapes.radius, strict=True))
    return s, animated, simulated, times, radius


def test_the_kick_passes_through_the_wall_without_physics(kick):
    s, animated, _, _, _ = kick
    foot = s.index("RFoot")
    reach = max(tails(fk(s, p), p.length)[foot, 0] for p in animated)
    assert reach > WALL_X + 20


def test_the_wall_stops_the_foot(kick):
    s, _, simulated, times, radius = kick
    leg = ("RThigh", "RShin", "RFoot")
    length = sum(s.rest_length[s.index(b)] for b in leg)
    before = [p for p, t in zip(simulated, times, strict=True) if t < RAGDOLL_START]
    for pose in before:
        world = fk(s, pose)
        ends = np.concatenate([world[:, :2, 2], tails(world, pose.length)])
        for b in leg:
            i = s.index(b)
            for point in (ends[i], ends[s.n_bones + i]):
                # Every point of the leg's capsules stays on the near side of the wall, but
                # for the engine's collision slop (a thousandth of the body's size).
                assert point[0] + radius[b] <= WALL_X + 2e-3 * length
    # The kick reached the wall: the foot touched it.
    foot = s.index("RFoot")
    closest = max(tails(fk(s, p), p.length)[foot, 0] for p in before)
    assert closest + radius["RFoot"] > WALL_X - 0.5


def test_the_rest_of_the_body_tracks_its_animation_during_the_kick(kick):
    s, animated, simulated, times, _ = kick
    leg = [s.index(b) for b in ("RThigh", "RShin", "RFoot")]
    hair = [s.index(b) for b in ("Hair1", "Hair2", "Hair3")]
    others = [i for i in range(s.n_bones) if i not in leg + hair]
    errors = [np.abs(p.rotation[others] - clamp_angle(a.rotation, s.min_angle,
                                                      s.max_angle)[others])
              for a, p, t in zip(animated, simulated, times, strict=True)
              if t < RAGDOLL_START]
    # The powered ragdoll's stated tracking: every other joint within 0.2 rad of the clip
    # (the hit of the foot on the wall shakes the body), half the time within 0.02 rad.
    assert np.max(errors) < 0.2
    assert np.median(errors) < 0.02


def test_the_hair_swings(kick):
    s, animated, simulated, times, _ = kick
    hair = s.index("Hair2")
    lag = [abs(p.rotation[hair] - a.rotation[hair])
           for a, p, t in zip(animated, simulated, times, strict=True) if t < RAGDOLL_START]
    assert max(lag) > 0.05


def test_then_the_body_falls_onto_the_floor(kick):
    s, _, simulated, _, _ = kick
    last = fk(s, simulated[-1])
    hips_drop = fk(s, simulated[0])[s.index("Root"), 1, 2] - last[s.index("Root"), 1, 2]
    assert hips_drop > 40
    points = np.concatenate([last[:, :2, 2], tails(last, simulated[-1].length)])
    body = [i for i, n in enumerate(s.names) if n != "Wall"]
    lowest = points[body + [s.n_bones + i for i in body], 1].min()
    assert lowest > FLOOR_Y - 1.0   # lying on it, not through it
    assert lowest < FLOOR_Y + 10.0


@pytest.fixture
def walker_file(tmp_path):
    path = tmp_path / "walker.json"
    bones.save(animated_human(), path)
    return path


def test_render_takes_a_physics_file(tmp_path, walker_file, capsys):
    headless((8, 8))
    settings = tmp_path / "physics.json"
    settings.write_text(json.dumps({
        "colliders": [{"type": "plane", "point": [0, -95], "normal": [0, 1]}],
        "ragdoll": {"start": 0.5, "after": 0.5, "gravity": [0, -981]}}))
    out = tmp_path / "fall.gif"
    assert main(["render", str(walker_file), "--physics", str(settings), "--size", "64x64",
                 "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.n_frames == 45   # the 1 s walk and 0.5 s of falling at 30 fps


def test_render_refuses_a_bad_physics_file_naming_the_place(tmp_path, walker_file, capsys):
    settings = tmp_path / "physics.json"
    settings.write_text(json.dumps({"colliders": [{"type": "sphere", "center": [0, 0],
                                                   "radius": -3}]}))
    out = tmp_path / "out.gif"
    assert main(["render", str(walker_file), "--physics", str(settings), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "physics.json" in err and "colliders[0]" in err and "radius" in err
    settings.write_text(json.dumps({"contacts": {"bones": ["Tail"]}}))
    assert main(["render", str(walker_file), "--physics", str(settings), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "contacts" in err and "Tail" in err
    assert not out.exists()


def test_demo_renders_the_kick(tmp_path, capsys):
    headless((8, 8))
    assert main(["demo", "--output-dir", str(tmp_path), "--size", "64x64"]) == 0
    out = capsys.readouterr().out
    assert str((tmp_path / "kick.gif").resolve()) in out
    with Image.open(tmp_path / "kick.gif") as im:
        assert im.n_frames > 60    # GIF merges the still frames at the end
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "kick.mp4"))
    assert next(reader)["size"] == (64, 64)
    assert sum(1 for _ in reader) == round((RAGDOLL_START + 0.2 + 1.5) * FPS)  # 2.7 s


# ------------------------------------------------------------------- the editor's toggle

def editor_on_the_human():
    from bones.editor.controller import Controller
    from bones.editor.document import Document
    from bones.editor.view import View
    from bones.samples import human_skeleton

    return Controller(Document(human_skeleton()), View(400, 400))


def test_the_editor_toggle_stops_the_bones_at_a_wall_the_user_drags():
    ctl = editor_on_the_human()
    assert ctl.shown_pose().allclose(ctl.doc.pose, atol=0.0)
    ctl.key("g")
    assert ctl.physics_on() and "physics on" in ctl.status_line()
    s = ctl.doc.skeleton
    # The wall starts clear of the puppet: nothing moves, nothing touches.
    assert ctl.shown_pose().allclose(ctl.doc.pose)
    assert len(ctl.physics.touches) == 0
    # Drag the wall's line into the right arm and leg.
    start = ctl.view.to_screen(np.array([ctl.physics.wall_x, 0.0]))
    end = ctl.view.to_screen(np.array([15.0, 0.0]))
    ctl.press(*start)
    ctl.motion(*end)
    ctl.release(*end)
    assert ctl.physics.wall_x == pytest.approx(15.0)
    assert not ctl.doc.dirty                     # moving the wall edits nothing
    shown = ctl.shown_pose()
    world = fk(s, shown)
    radius = dict(zip(ctl.physics.contacts.bone_names, ctl.physics.contacts.radius,
                      strict=True))
    for b, r in radius.items():
        i = s.index(b)
        tip = tails(world, shown.length)[i]
        assert max(world[i, 0, 2], tip[0]) + r <= 15.0 + 1e-6 * s.rest_length.sum()
    touches = ctl.physics.touches
    assert len(touches) >= 2 and np.allclose(touches[:, 0], 15.0)
    # The document's own pose is untouched; off again shows it as it is.
    original = fk(s, ctl.doc.pose)
    assert tails(original, ctl.doc.pose.length)[:, 0].max() > 20.0
    ctl.key("g")
    assert not ctl.physics_on() and ctl.shown_pose().allclose(ctl.doc.pose, atol=0.0)


def test_the_editor_keeps_a_files_physics_settings(tmp_path):
    from bones.editor.files import open_document, save_document
    from bones.io.native import physics as native_physics
    from bones.physics.settings import PhysicsSettings

    asset = animated_human()
    settings = {"colliders": [{"type": "plane", "point": [0, -60], "normal": [0, 1]}]}
    native_physics.attach(asset, PhysicsSettings.from_json(settings))
    path = tmp_path / "human.json"
    bones.save(asset, path)
    doc = open_document(path)
    assert doc.physics_settings.to_json() == settings
    save_document(doc, tmp_path / "again.json")
    assert native_physics.settings_of(bones.load(tmp_path / "again.json")).to_json() == settings


WINDOW_SCRIPT = r'''
import json, os, sys
os.environ["SDL_VIDEODRIVER"] = "offscreen"
os.environ["SDL_AUDIODRIVER"] = "dummy"
import numpy as np
import pygame
from bones.editor.controller import Controller
from bones.editor.document import Document
from bones.editor.draw import TOUCH_COLOR, WALL_COLOR
from bones.editor.view import View
from bones.editor.window import EditorWindow
from bones.samples import human_skeleton

try:
    win = EditorWindow(Controller(Document(human_skeleton()), View(400, 400)), (400, 400))
except Exception as e:
    print(json.dumps({"skip": f"{type(e).__name__}: {e}"}))
    sys.exit(0)

def shot():
    win.frame(0.0, flip=False)
    return win.read()[..., :3].astype(int)

def near(img, color, tol=40):
    want = np.array(color[:3]) * 255
    return np.all(np.abs(img - want) < tol, axis=-1)

def wall_columns(img):
    return np.flatnonzero(near(img, WALL_COLOR).sum(axis=0) > 100).tolist()

out = {"before": wall_columns(shot())}
pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_g, mod=0))
out["on"] = wall_columns(shot())
ctl = win.controller
view = ctl.view
out["on_x"] = float(view.to_screen(np.array([ctl.physics.wall_x, 0.0]))[0])
start = tuple(int(v) for v in view.to_screen(np.array([ctl.physics.wall_x, 0.0])))
end = tuple(int(v) for v in view.to_screen(np.array([15.0, 0.0])))
pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=start, button=1))
pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=end, rel=(end[0] - start[0], 0),
                                     buttons=(1, 0, 0)))
pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, pos=end, button=1))
image = shot()
out["moved"] = wall_columns(image)
out["moved_x"] = float(view.to_screen(np.array([ctl.physics.wall_x, 0.0]))[0])
out["wall_x"] = ctl.physics.wall_x
out["touch_pixels"] = int(near(image, TOUCH_COLOR).sum())
out["touches"] = len(ctl.physics.touches)
win.close()
print(json.dumps(out))
'''


def test_the_editor_window_shows_the_wall_and_the_touches_headless(tmp_path):
    import os
    import subprocess
    import sys

    from conftest import REPO

    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "PYGAME_HIDE_SUPPORT_PROMPT": "1",
           "XDG_CACHE_HOME": str(tmp_path)}
    run = subprocess.run([sys.executable, "-c", WINDOW_SCRIPT], capture_output=True,
                         text=True, env=env, cwd=tmp_path, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    if "skip" in out:
        pytest.skip(f"no OpenGL window opens here ({out['skip']})")
    assert out["before"] == []                          # no wall while physics is off
    assert out["on"] and abs(np.mean(out["on"]) - out["on_x"]) < 3
    assert out["wall_x"] == pytest.approx(15.0, abs=0.5)  # dragged with the mouse
    assert out["moved"] and abs(np.mean(out["moved"]) - out["moved_x"]) < 3
    assert out["touches"] >= 2 and out["touch_pixels"] > 20  # the touches are marked
