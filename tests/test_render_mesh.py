"""Meshes through OpenGL: base-colour textures, vertex colours, 3D lighting, 3D skeletons."""

from __future__ import annotations

import numpy as np

import bones
from bones.render import Camera2D, OrbitCamera, project
from bones.render.scene import Scene, View
from render_support import headless

from conftest import data_file


def quad_skin(**kw) -> bones.Skin:
    """A 2D square from (-100, -100) to (100, 100) bound rigidly to the root of a one-bone
    skeleton, uv (0, 0) at the top-left corner as glTF has it."""
    pos = np.array([[-100, 100], [100, 100], [100, -100], [-100, -100]], float)
    return bones.Skin(pos, np.zeros((4, 1), int), np.ones((4, 1)), np.eye(3)[None],
                      triangles=[[0, 1, 2], [0, 2, 3]], **kw)


def one_bone() -> tuple[bones.Skeleton, np.ndarray]:
    b = bones.SkeletonBuilder(dim=2)
    b.add_bone("Root", length=0.0)
    s = b.build()
    return s, bones.fk(s, s.rest_pose())


def test_base_colour_texture_lands_the_right_way_up():
    # 2x2 texels: top-left red, top-right green, bottom-left blue, bottom-right white.
    tex = np.array([[[255, 0, 0, 255], [0, 255, 0, 255]],
                    [[0, 0, 255, 255], [255, 255, 255, 255]]], np.uint8)
    tex = tex.repeat(8, axis=0).repeat(8, axis=1)          # 16x16, blocks of 8x8
    skin = quad_skin(uv=[[0, 0], [1, 0], [1, 1], [0, 1]], texture=tex)
    _, world = one_bone()
    r = headless((200, 200))
    r.begin(Camera2D(-100, 100, -100, 100))
    r.draw_skin(skin, world)
    image = r.read()[..., :3].astype(int)
    for (y, x), want in {(20, 20): (255, 0, 0), (20, 180): (0, 255, 0),
                         (180, 20): (0, 0, 255), (180, 180): (255, 255, 255)}.items():
        assert np.abs(image[y, x] - want).max() < 40, ((y, x), image[y, x])


def test_vertex_colours_interpolate_across_the_mesh():
    skin = quad_skin(colors=[[1, 0, 0], [1, 0, 0], [0, 0, 1], [0, 0, 1]])
    _, world = one_bone()
    r = headless((100, 100))
    r.begin(Camera2D(-100, 100, -100, 100))
    r.draw_skin(skin, world)
    image = r.read()[..., :3].astype(int)
    assert image[2, 50, 0] > 240 and image[97, 50, 2] > 240
    mid = image[50, 50]
    assert abs(mid[0] - 128) < 12 and abs(mid[2] - 128) < 12 and mid[1] < 5


def test_lighting_darkens_faces_turned_away_from_the_light():
    # Two square panels side by side in 3D, one facing the light, one edge-on to it.
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("Root")
    s = b.build()
    cam = OrbitCamera(target=(0, 0, 0), distance=6, yaw=0.0, pitch=0.0)
    light = np.array(bones.render.shading.light_direction(cam))
    side = np.cross(light, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    pos, nrm = [], []
    for centre, normal in (((-1.2, 0, 0), light), ((1.2, 0, 0), side)):
        c = np.array(centre)
        pos += list(c + np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]))
        nrm += [normal] * 4
    skin = bones.Skin(pos, np.zeros((8, 1), int), np.ones((8, 1)), np.eye(4)[None],
                      normals=nrm, triangles=[[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]],
                      colors=np.ones((8, 3)))
    r = headless((200, 100))
    r.begin(cam)
    r.draw_skin(skin, bones.fk(s, s.rest_pose()))
    image = r.read()[..., :3].astype(int)
    m = cam.matrix(2.0)
    (lx, ly), (dx, dy) = project(m, [[-1.2, 0, 0], [1.2, 0, 0]], (200, 100)).astype(int)
    facing, edge_on = image[ly, lx].mean(), image[dy, dx].mean()
    assert facing > 240 and abs(edge_on - 0.35 * 255) < 12, (facing, edge_on)


def test_3d_skeleton_from_bvh_framed_automatically_over_its_whole_clip():
    asset = bones.load(data_file("bvh", "01_01.bvh"))
    scene = Scene(asset, next(iter(asset.clips)))
    times = scene.times(5)
    cam = scene.auto_camera(times, 1.0)
    r = headless((160, 160))
    t = float(times[len(times) // 2])
    scene.draw(r, cam, t, View(grid=True))
    image = r.read()
    world, _ = scene.world([t])
    px = project(cam.matrix(1.0), world[0, :, :3, 3], (160, 160))
    assert (px > 0).all() and (px < 160).all()
    inside = np.floor(px).astype(int)
    assert (image[inside[:, 1], inside[:, 0], :3].min(-1) > 150).mean() > 0.8   # joint dots


def test_vertex_normals_of_a_closed_mesh_point_outwards():
    from bones.render.mesh import vertex_normals

    # A tetrahedron with counter-clockwise faces seen from outside, and a flat square.
    p = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    t = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    n = vertex_normals(p, t)
    assert np.allclose(n, p / np.sqrt(3))
    sq = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 5, 5]], float)
    n = vertex_normals(sq, [[0, 1, 2], [0, 2, 3]])
    assert np.allclose(n[:4], [0, 0, 1]) and np.allclose(n[4], 0)
