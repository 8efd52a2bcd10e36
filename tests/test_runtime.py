"""bones.runtime.Character: events from update, attachment and skin switching seen in pixels,
the batched update and placement against hand-computed geometry, and every back-end drawing
the built-in textured puppet headless (pygame-ce here; arcade and pyglet in their own
processes, skipped with the reason where no context opens)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
pygame = pytest.importorskip("pygame")

import bones  # noqa: E402
from bones.anim.clip import local_time  # noqa: E402
from bones.render.slots import SlotFrame  # noqa: E402
from bones.runtime import Character, update_all  # noqa: E402
from bones.runtime.crowd import Placer  # noqa: E402
from bones.runtime.sample import BLINK, REGIONS, WAVE_DURATION, puppet  # noqa: E402
from render_support import assert_golden, difference  # noqa: E402

SRC = Path(__file__).resolve().parent.parent / "src"
SIZE = 400
LENGTH = 18.0          # the puppet's bone length


@pytest.fixture(scope="module")
def asset(tmp_path_factory):
    return puppet(tmp_path_factory.mktemp("puppet"))


def draw(characters, mode="surface"):
    """The characters drawn on a SIZE² Surface (dark background): (H, W, 3) uint8."""
    from bones.runtime.pygame import Renderer

    pygame.init()
    surface = pygame.Surface((SIZE, SIZE))
    if mode == "surface":
        from bones.render import NoContextError, headless_context
        try:
            headless_context()
        except NoContextError as e:
            pytest.skip(f"no OpenGL context: {e}")
    r = Renderer(surface, mode=mode)
    r.draw(characters, background=(0.1, 0.1, 0.12))
    r.release()
    return pygame.surfarray.array3d(surface).transpose(1, 0, 2).copy()


def screen_point(c, bone, local):
    """Where a point of a bone's frame lands on the character's screen (pixels, y down),
    from the world matrix and the placement, written out."""
    w = c.world[bone]
    x, y = w[:2, :2] @ local + w[:2, 2]
    p = c.placement(y_down=True)
    return p[:, :2] @ (x, y) + p[:, 2]


def colour_at(img, point):
    x, y = (round(float(v)) for v in point)
    return img[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3).mean(axis=0) / 255.0


def region_rgb(name):
    return np.array(REGIONS[name][1])


def closest_region(rgb):
    """The puppet region whose colour is nearest in hue (brightness varies with shading)."""
    unit = rgb / max(rgb.max(), 1e-9)
    return min(REGIONS, key=lambda n: np.abs(region_rgb(n) / region_rgb(n).max() - unit).sum())


def test_update_fires_the_clips_events_in_order_and_calls_listeners(asset):
    hero = Character(asset)
    heard = []
    hero.listeners.append(heard.append)
    hero.play("wave")
    fired = []
    for _ in range(150):                         # 2.5 s: both events, then the first again
        fired += hero.update(1.0 / 60.0)
    assert [(e.event.name, e.event.value) for e in fired] == [
        ("step", "left"), ("step", "right"), ("step", "left")]
    np.testing.assert_allclose([e.time for e in fired], [0.5, 1.5, 2.5])
    assert heard == fired


def test_attachment_and_skin_switching_show_in_pixels(asset):
    hero = Character(asset, x=200, y=200, scale=2)
    hero.update(0.0)
    centre0 = screen_point(hero, 1, (LENGTH / 2, 0.0))            # slot 0 on bone 1
    centre3 = screen_point(hero, 4, (LENGTH / 2, 0.0))            # slot 3 on bone 4
    img = draw([hero])
    assert closest_region(colour_at(img, centre0)) == "blue"
    assert closest_region(colour_at(img, centre3)) == "blue"
    hero.set_attachment("s0", "closed")
    img = draw([hero])
    assert closest_region(colour_at(img, centre0)) == "yellow"
    hero.clear_attachment(0)
    hero.set_skin("red")                          # every third slot shows the red region
    img = draw([hero])
    assert closest_region(colour_at(img, centre0)) == "red"
    assert closest_region(colour_at(img, centre3)) == "red"
    assert closest_region(colour_at(img, screen_point(hero, 2, (LENGTH / 2, 0.0)))) == "green"
    with pytest.raises(ValueError, match="no skin named"):
        hero.set_skin("blue")
    with pytest.raises(ValueError, match="no attachment"):
        hero.set_attachment("s1", "closed")


def test_clip_keys_attachments_and_a_set_attachment_holds_until_the_next_key(asset):
    hero = Character(asset, x=200, y=200, scale=2)
    hero.play("wave")
    hero.update(BLINK[0] + 0.05)
    assert hero.slot_state.attachments[0] == "closed"
    img = draw([hero])
    assert closest_region(colour_at(img, screen_point(hero, 1, (LENGTH / 2, 0.0)))) == "yellow"
    hero.update(BLINK[1] - BLINK[0])
    assert hero.slot_state.attachments[0] == "open"
    hero.set_attachment(0, "closed")
    hero.update(WAVE_DURATION - BLINK[1] - 0.1)   # no attachment key passes: it holds
    assert hero.slot_state.attachments[0] == "closed"
    shown = []
    for _ in range(round((BLINK[1] + 0.2) * 30)):   # into the next loop, past its blink
        hero.update(1.0 / 30.0)
        shown.append(hero.slot_state.attachments[0])
    # held through the loop's start (the clip keys "open" there, as it showed), then the
    # clip's own key to "closed" takes over, and its "open" after it
    assert shown[:30] == ["closed"] * 30 and shown[-1] == "open"


def test_update_all_matches_each_update_and_places_regions_where_their_bones_say(asset):
    clip = asset.clips["wave"].with_slots()      # bone tracks only: one shared slot state
    crowd = [Character(asset, x=40 * k, y=100 + k, scale=1.5, flip_x=bool(k % 2))
             for k in range(7)]
    alone = [Character(asset, x=40 * k, y=100 + k, scale=1.5, flip_x=bool(k % 2))
             for k in range(7)]
    for k, (a, b) in enumerate(zip(crowd, alone, strict=True)):
        a.play(clip, start=0.3 * k)
        b.play(clip, start=0.3 * k)
    alone[3].play("wave", start=0.9)              # one plays its slot timelines too
    crowd[3].play("wave", start=0.9)
    for _ in range(5):
        update_all(crowd, 0.07)
        for b in alone:
            b.update(0.07)
    for k, (a, b) in enumerate(zip(crowd, alone, strict=True)):
        np.testing.assert_allclose(a.world, b.world, atol=1e-12)
        t = local_time(0.3 * k + 0.35, WAVE_DURATION, "loop") if k != 3 else 0.9 + 0.35
        np.testing.assert_allclose(a.world, bones.fk(asset.skeleton, clip.sample(t)),
                                   atol=1e-9)
    shared = {id(c.slot_state) for k, c in enumerate(crowd) if k != 3}
    assert len(shared) == 1                       # placed as blocks
    frame = SlotFrame()
    Placer().add(frame, crowd)
    # each region's quad: the attachment's corners carried by its bone, then placed
    half_w, half_h = (LENGTH + 6) / 2, 0.35 * LENGTH
    corners = np.array([[-half_w, -half_h], [half_w, -half_h], [half_w, half_h],
                        [-half_w, half_h]]) + np.array([LENGTH / 2, 0.0])
    per = len(frame.vertices) // len(crowd)
    for k, c in enumerate(crowd):
        v = frame.vertices[k * per:(k + 1) * per, :2].reshape(-1, 4, 2)
        attached = [i for i, name in enumerate(c.slot_state.attachments) if name is not None
                    and c.slot_state.colors[i, 3] > 0]
        for q, slot in enumerate(attached[:5]):
            want = np.array([screen_point(c, slot + 1, p) for p in corners])
            if c.slot_state.attachments[slot] == "closed":
                continue
            np.testing.assert_allclose(v[q], want, atol=1e-3)
    reference = SlotFrame()
    for c in alone:
        c.add_to(reference)
    np.testing.assert_allclose(frame.vertices, reference.vertices, atol=1e-3)
    assert [r.count for r in frame.runs] == [r.count for r in reference.runs]


def test_flip_mirrors_the_picture(asset):
    hero = Character(asset, x=200, y=200, scale=2)
    hero.play("wave", start=0.4)
    hero.update(0.0)
    img = draw([hero]).astype(np.int16)
    hero.flip_x = True
    mirrored = draw([hero]).astype(np.int16)
    # x -> 400 - x about the character's origin at x = 200 (one pixel of rasterisation)
    mean, frac = difference(img[:, 1:].astype(np.uint8), mirrored[:, ::-1][:, :-1]
                            .astype(np.uint8))
    assert mean < 2.0 and frac < 0.05


def test_character_without_slots_draws_its_bones():
    builder = bones.SkeletonBuilder(2)
    builder.add_bone("a", length=50.0)
    builder.add_bone("b", "a", rotation=np.pi / 2, length=40.0)
    skeleton = builder.build()
    hero = Character(bones.Asset(skeleton), x=100, y=300, scale=2)
    hero.update(0.0)
    img = draw([hero]).astype(int)
    mid_a = screen_point(hero, 0, (12.0, 0.0))     # near the first bone's red head
    mid_b = screen_point(hero, 1, (30.0, 0.0))     # the second, near its green tail
    ra, rb = colour_at(img, mid_a), colour_at(img, mid_b)
    assert ra[0] > 0.5 > ra[1] and ra[2] < 0.2
    assert rb[1] > rb[0]


def test_software_path_draws_what_the_gl_path_draws(asset):
    heroes = [Character(asset, x=120 + 160 * k, y=200, scale=1.6, flip_x=bool(k))
              for k in range(2)]
    for k, h in enumerate(heroes):
        h.play("wave", start=0.5 * k)
        h.update(0.3)
    gl, soft = draw(heroes, "surface"), draw(heroes, "software")
    mean, frac = difference(gl, soft)     # nearest texels vs linear ones, edge pixels
    assert mean < 3.0 and frac < 0.05, (mean, frac)


def test_puppet_golden(asset):
    heroes = [Character(asset, x=130, y=200, scale=1.8),
              Character(asset, x=280, y=220, scale=1.4, flip_x=True, skin="red")]
    heroes[0].play("wave", start=0.7)
    heroes[1].play("wave", start=1.05)
    update_all(heroes, 0.0)
    img = draw(heroes)
    assert_golden(np.concatenate([img, np.full((*img.shape[:2], 1), 255, np.uint8)], -1),
                  "runtime_puppet")


BACKEND_SCRIPT = """
import os, sys, numpy as np
from PIL import Image
sys.path.insert(0, {src!r})
import bones
from bones.runtime import Character
from bones.runtime.sample import puppet
asset = puppet({folder!r})
hero = Character(asset, x=200, y=200, scale=2)
hero.play("wave", start=0.6)
hero.update(0.0)
{body}
Image.fromarray(img[..., :3]).save({out!r})
"""

ARCADE = """
os.environ["ARCADE_HEADLESS"] = "1"
import arcade
from bones.runtime.arcade import Renderer
window = arcade.Window(400, 400, visible=False)
window.clear(color=(26, 26, 31, 255))
Renderer(window.ctx).draw([hero])
img = np.asarray(arcade.get_image(0, 0, 400, 400).convert("RGBA"))
"""

PYGLET = """
import pyglet
pyglet.options["headless"] = True
from bones.runtime.pyglet import Renderer
config = pyglet.gl.Config(red_size=8, green_size=8, blue_size=8, alpha_size=8,
                          double_buffer=True)
window = pyglet.window.Window(400, 400, visible=False, config=config)
window.switch_to()
pyglet.gl.glClearColor(26 / 255, 26 / 255, 31 / 255, 1.0)
window.clear()
Renderer().draw([hero])
data = pyglet.image.get_buffer_manager().get_color_buffer().get_image_data()
img = np.frombuffer(data.get_data("RGBA", 400 * 4), np.uint8).reshape(400, 400, 4)[::-1]
"""


@pytest.mark.parametrize("backend", ["arcade", "pyglet"])
def test_backend_draws_the_puppet_like_pygame(asset, tmp_path, backend):
    pytest.importorskip(backend)
    out = tmp_path / f"{backend}.png"
    script = BACKEND_SCRIPT.format(src=str(SRC), folder=str(tmp_path), out=str(out),
                                   body=textwrap.dedent({"arcade": ARCADE,
                                                         "pyglet": PYGLET}[backend]))
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300, env={**os.environ, "PYTHONPATH": str(SRC)})
    if run.returncode != 0:
        last = (run.stderr.strip().splitlines() or ["?"])[-1]
        if any(w in run.stderr for w in ("EGL", "context", "NoSuchDisplay", "GLException")):
            pytest.skip(f"{backend} opens no headless GL context here: {last}")
        pytest.fail(run.stderr)
    from PIL import Image

    theirs = np.asarray(Image.open(out))
    hero = Character(asset, x=200, y=200, scale=2)
    hero.play("wave", start=0.6)
    hero.update(0.0)
    ours = draw([hero])
    assert theirs.shape == ours.shape
    mean, frac = difference(theirs, ours)
    assert mean < 1.5 and frac < 0.03, (mean, frac)
    ink = np.abs(theirs.astype(int) - theirs[0, 0]).max(-1) > 40
    assert ink.sum() > 3000                    # it drew the puppet, not just the clear
