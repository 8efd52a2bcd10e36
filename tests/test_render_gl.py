"""Drawing through a real OpenGL context (EGL, Mesa's llvmpipe): goldens and pixel checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bones
from bones.render import Camera2D, project
from bones.render.scene import Scene, View
from bones.samples import animated_human
from render_support import assert_golden, headless

from conftest import data_file

RED, GREEN = np.array([255, 0, 0]), np.array([0, 255, 0])


def tutorial_image(name: str, **kw) -> tuple[np.ndarray, bones.Skeleton, np.ndarray]:
    skel = bones.load(data_file("gpwiki", name)).skeleton
    pose = skel.rest_pose()
    world = bones.fk(skel, pose)
    r = headless()
    r.begin(Camera2D())
    r.draw_bones(skel, world, pose.length, **kw)
    return r.read(), skel, world


def pixel(image, xy) -> np.ndarray:
    x, y = np.floor(np.asarray(xy)).astype(int)
    return image[y, x, :3].astype(int)


@pytest.mark.parametrize("name", ["starSkel.txt", "snakeSkel.txt", "humanSkel.txt"])
def test_tutorial_skeletons_match_their_goldens(name):
    image, _, _ = tutorial_image(name)
    assert_golden(image, name.removesuffix(".txt"))


def test_star_arm_runs_red_at_the_head_to_green_at_the_tail_where_glortho_puts_it():
    image, skel, world = tutorial_image("starSkel.txt", joints=False)
    one = skel.index("One")
    head, tail = world[one, :2, 2], bones.tails(world, skel.rest_length)[one]
    m = Camera2D().matrix(1.0)
    # glOrtho(-200, 200, -200, 200) in a 400x400 viewport: world (x, y) -> pixel (200+x, 200-y)
    assert np.allclose(project(m, [tail], (400, 400))[0], [200 + tail[0], 200 - tail[1]])
    near_head = project(m, [head + 0.1 * (tail - head)], (400, 400))[0]
    near_tail = project(m, [head + 0.9 * (tail - head)], (400, 400))[0]
    ph, pt = pixel(image, near_head), pixel(image, near_tail)
    assert ph[0] > 180 and ph[1] < 80 and ph[2] < 30, ph
    assert pt[1] > 180 and pt[0] < 80 and pt[2] < 30, pt
    assert (image[..., :3].sum(-1) == 0).mean() > 0.95     # black elsewhere


def test_selected_bone_is_blue_to_yellow():
    image, skel, world = tutorial_image("snakeSkel.txt", selected="Two", joints=False)
    i = skel.index("Two")
    head, tail = world[i, :2, 2], bones.tails(world, skel.rest_length)[i]
    m = Camera2D().matrix(1.0)
    ph = pixel(image, project(m, [head + 0.1 * (tail - head)], (400, 400))[0])
    pt = pixel(image, project(m, [head + 0.9 * (tail - head)], (400, 400))[0])
    assert ph[2] > 180 and ph[0] < 80, ph
    assert pt[0] > 180 and pt[1] > 180 and pt[2] < 80, pt


def test_an_unknown_selected_bone_is_refused_naming_it():
    skel = bones.load(data_file("gpwiki", "snakeSkel.txt")).skeleton
    world = bones.fk(skel, skel.rest_pose())
    r = headless((16, 16))
    r.begin(Camera2D())
    for bad, message in ((99, "no bone with id 99"), ("Tail", "no bone named 'Tail'")):
        with pytest.raises(KeyError, match=message):
            r.draw_bones(skel, world, selected=bad)


def test_joints_and_names_add_pixels_at_the_heads():
    plain, skel, world = tutorial_image("snakeSkel.txt", joints=False)
    dotted, _, _ = tutorial_image("snakeSkel.txt", joints=True)
    named, _, _ = tutorial_image("snakeSkel.txt", joints=False, names=True)
    heads = project(Camera2D().matrix(1.0), world[:, :2, 2], (400, 400))
    for h in heads:
        assert pixel(dotted, h).min() > 200          # a white dot on each joint
    white = lambda im: (im[..., :3].min(-1) > 200).sum()  # noqa: E731
    assert white(named) > white(plain) + 20 * skel.n_bones


def test_rigid_skinned_walker_matches_its_golden_and_shows_its_body_colours():
    asset = animated_human()
    scene = Scene(asset, "walk")
    r = headless((240, 240), samples=4)
    cam = scene.auto_camera(scene.times(30), 1.0)
    scene.draw(r, cam, 0.25, View(joints=False))
    image = r.read()
    assert_golden(image, "walker")
    # Centre of the back's rigid rectangle carries the shirt colour (0.25, 0.45, 0.8).
    world, length = scene.world([0.25])
    s = asset.skeleton
    back = s.index("Back")
    mid = world[0, back, :2, 2] + world[0, back, :2, 0] * length[0, back] * 0.5
    px = pixel(image, project(cam.matrix(1.0), [mid + world[0, back, :2, 1] * 6], (240, 240))[0])
    assert np.allclose(px, [64, 115, 204], atol=12), px


def test_auto_camera_keeps_the_whole_walk_inside_the_picture():
    scene = Scene(animated_human(), "walk")
    times = scene.times(30)
    cam = scene.auto_camera(times, 1.5)
    px = project(cam.matrix(1.5), scene.points(times), (300, 200))
    assert px.min() >= 0 and px[:, 0].max() <= 300 and px[:, 1].max() <= 200


def test_onion_skin_ghosts_add_faded_poses():
    scene = Scene(animated_human(), "walk")
    r = headless((200, 200))
    cam = scene.auto_camera(scene.times(30), 1.0)
    scene.draw(r, cam, 0.5, View(meshes=False))
    alone = r.read()
    scene.draw(r, cam, 0.5, View(meshes=False, onion=3, onion_step=0.05))
    ghosts = r.read()
    lit = lambda im: (im[..., :3].max(-1) > 10).sum()  # noqa: E731
    assert lit(ghosts) > 1.3 * lit(alone)
    faint = (ghosts[..., :3].max(-1) > 10) & (ghosts[..., :3].max(-1) < 160)
    assert faint.sum() > 100                          # ghosts are dimmer than the pose


def test_grid_draws_axes_through_the_origin():
    r = headless((200, 200))
    r.begin(Camera2D())
    r.draw_grid()
    image = r.read()
    assert image[100, 150, 0] > image[100, 150, 1] + 50   # x axis: red, along y = 0
    assert image[50, 100, 1] > image[50, 100, 0] + 50     # y axis: green, along x = 0
    assert image[25, 25, :3].max() < 10                   # between grid lines: background


def test_transparent_background_leaves_alpha_zero_around_the_figure():
    scene = Scene(animated_human(), "walk")
    r = headless((120, 120))
    scene.draw(r, scene.auto_camera([0.0]), 0.0, View(background=(0, 0, 0, 0)))
    image = r.read()
    assert image[0, 0, 3] == 0 and image[..., 3].max() == 255


WINDOW_SCRIPT = """
import sys
import numpy as np, pygame, moderngl, bones
from bones.render import Camera2D, Renderer, project
from bones.samples import human_skeleton
pygame.display.init()
try:
    pygame.display.set_mode((160, 120), pygame.OPENGL | pygame.DOUBLEBUF)
    ctx = moderngl.create_context()
except Exception as e:
    print("SKIP", e)
    sys.exit(0)
skel = human_skeleton()
world = bones.fk(skel, skel.rest_pose())
r = Renderer(ctx)
r.begin(Camera2D(), size=(160, 120))
r.draw_bones(skel, world, selected="Head")
image = r.read()
pygame.display.flip()
x, y = project(Camera2D().matrix(160 / 120), world[skel.index("Head"), :2, 2][None],
               (160, 120))[0].astype(int)
print("OK", image.shape, int(image[y, x, :3].min()))
"""


def test_drawing_into_a_window_context_with_pygame():
    """The editor's way: a pygame-ce OpenGL window, its context, the renderer drawing into
    ctx.screen. In a child process: a window context must be the process's first one."""
    import os
    import subprocess
    import sys

    pytest.importorskip("pygame")
    src = str(Path(bones.__file__).resolve().parent.parent)
    env = dict(os.environ, SDL_VIDEODRIVER="offscreen", SDL_AUDIODRIVER="dummy",
               PYTHONPATH=os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))
    run = subprocess.run([sys.executable, "-c", WINDOW_SCRIPT], capture_output=True,
                         text=True, env=env, timeout=120)
    out = run.stdout.strip().splitlines()[-1] if run.stdout.strip() else ""
    assert run.returncode == 0, run.stderr
    if out.startswith("SKIP"):
        pytest.skip(f"no OpenGL window here: {out[5:]}")
    assert out == "OK (120, 160, 4) 255", out      # the white joint dot at the head


def test_tutorial_human_with_rigid_quads_and_joint_fills_matches_its_golden():
    from bones.skin import fill_joints, gen_quads

    skel = bones.load(data_file("gpwiki", "humanSkel.txt")).skeleton
    pose = skel.rest_pose()
    pose.rotation[skel.index("LLeg2")] += 0.6            # bend joints to open gaps to fill
    pose.rotation[skel.index("RArm")] -= 0.5
    world = bones.fk(skel, pose)
    rigid = gen_quads(skel, 12.0, seed=3)
    r = headless((200, 200))
    cam = Camera2D.framing(rigid.place(world))
    r.begin(cam)
    r.draw_rigid(rigid, world)
    r.draw_bones(skel, world, pose.length, joints=False, width=1.0)
    image = r.read()
    assert_golden(image, "human_rigid")
    m = cam.matrix(1.0)
    placed = rigid.place(world)
    for poly, (a, b) in zip(rigid.polygons, zip(rigid.offsets[:-1], rigid.offsets[1:],
                                                strict=True), strict=True):
        # a point inside the quad's triangle (0, 2, 3), off the bone line, has the vertex
        # colours mixed by its barycentric weights
        bary = np.array([0.45, 0.15, 0.4])
        spot = bary @ placed[a:b][[0, 2, 3]]
        got = pixel(image, project(m, [spot], (200, 200))[0])
        mixed = 255 * (bary @ poly.colors[[0, 2, 3]])
        assert np.abs(got - mixed).max() < 40, (skel.names[poly.bone], got, mixed)
    # the joint fills add blue, as the tutorial draws them, in the gaps the bends open
    r.begin(cam)
    r.draw_rigid(rigid, world, joints=False)
    r.draw_bones(skel, world, pose.length, joints=False, width=1.0)
    added = np.abs(image.astype(int) - r.read()).max(-1) > 0
    px = image[added, :3].astype(int)
    assert added.sum() > 15 and (px[:, 2] > 200).mean() > 0.9 and (px[:, 0] < 60).mean() > 0.9
    assert len(fill_joints(rigid, world).bones) == 5
