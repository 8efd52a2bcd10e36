"""Fox.glb (glTF, textured, skinned) rendered at a chosen time, against a golden image, a
silhouette rasterised here from the CPU kernel's vertices, and the CPU kernel's projection."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageDraw

import bones
from bones.render import project
from bones.render.scene import Scene, View
from render_support import assert_golden, headless

from conftest import data_file

SIZE = (200, 200)
TIME = 0.5


@pytest.fixture(scope="module")
def fox():
    try:
        asset = bones.load(data_file("gltf", "Fox.glb"))
    except bones.FormatError as e:
        pytest.skip(f"Fox.glb does not load here: {e}")
    return asset, Scene(asset, "Walk")


def draw(fox, **view):
    _, scene = fox
    r = headless(SIZE)
    cam = scene.auto_camera(scene.times(30), 1.0)
    scene.draw(r, cam, TIME, View(bones=False, **view))
    world, _ = scene.world([TIME])
    return r, r.read(), cam, world[0]


def test_fox_walking_matches_its_golden(fox):
    _, image, _, _ = draw(fox)
    assert_golden(image, "fox_walk_0.5s")


def test_fox_silhouette_is_where_the_cpu_kernel_puts_its_triangles(fox):
    asset, _ = fox
    _, image, cam, world = draw(fox)
    skin = asset.skins[0]
    px = project(cam.matrix(1.0), skin.deform(world), SIZE)
    mask = Image.new("L", SIZE, 0)
    d = ImageDraw.Draw(mask)
    for tri in px[skin.triangles]:
        d.polygon([tuple(p) for p in tri], fill=255)
    want = np.asarray(mask) > 0
    got = image[..., :3].max(-1) > 0
    iou = (want & got).sum() / (want | got).sum()
    assert want.sum() > 2000 and iou > 0.93, iou


def test_fox_wears_its_texture(fox):
    _, image, _, _ = draw(fox)
    covered = image[..., :3].max(-1) > 0
    mean = image[covered, :3].astype(float).mean(0)
    assert mean[0] > mean[1] + 40 > mean[2] + 60, mean     # orange fur, not the grey default
    assert len(np.unique(image[covered, :3] // 16, axis=0)) > 8    # more than one flat colour


def test_fox_gpu_vertices_match_the_cpu_kernel(fox):
    asset, scene = fox
    skin = asset.skins[0]
    r = headless(SIZE)
    cam = scene.auto_camera(scene.times(30), 1.0)
    r.begin(cam)
    world, _ = scene.world(np.array([0.0, 0.25, 0.5]))
    for w in world:
        want = project(cam.matrix(1.0), skin.deform(w), SIZE)
        assert np.abs(r.gpu_vertices(skin, w) - want).max() < 0.02
