"""The editor's weighted-mesh skin shows morph targets at the weights the clip gives at the
time shown, drawn headless and read back."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.anim import Clip, WeightsTrack
from bones.editor.skin_overlay import MESH, SkinOverlay
from bones.skin import Morphs

render = pytest.importorskip("bones.render")

SIZE = 64
#: A 16 x 16 square of world units left of the centre; its target moves it 32 to the right.
SQUARE = np.array([[-24.0, -8.0], [-8.0, -8.0], [-8.0, 8.0], [-24.0, 8.0]])
SHIFT = np.array([32.0, 0.0])


def scene():
    b = bones.SkeletonBuilder(dim=2)
    b.add_bone("Root", length=10.0)
    skeleton = b.build()
    world = bones.fk(skeleton, skeleton.rest_pose())
    morphs = Morphs.from_dense(np.broadcast_to(SHIFT, (1, 4, 2)), names=["slide"],
                               mesh="square")
    skin = bones.Skin(SQUARE, np.zeros((4, 1), int), np.ones((4, 1)), np.linalg.inv(world),
                      triangles=[[0, 1, 2], [0, 2, 3]], colors=[[1.0, 0.0, 0.0, 1.0]] * 4,
                      name="square", morphs=morphs)
    clip = Clip("slide", skeleton, [], duration=1.0, morph_tracks=[
        WeightsTrack("square", [0.0, 1.0], [[0.0], [1.0]], "linear")])
    return skeleton, world, skin, clip


def shot(weights):
    skeleton, world, skin, _ = scene()
    try:
        r = render.Renderer.headless((SIZE, SIZE))
    except render.NoContextError as e:
        pytest.skip(str(e))
    r.begin(render.Camera2D(-SIZE / 2, SIZE / 2, -SIZE / 2, SIZE / 2),
            background=(0.0, 0.0, 0.0, 1.0))
    SkinOverlay().draw(r, MESH, skeleton, skeleton.rest_pose(), world, [skin],
                       morph_weights=weights)
    return r.read()


def red_at(image, point):
    """Whether the pixel under world point (x, y) is the skin's red (row 0 at the top)."""
    col, row = int(SIZE / 2 + point[0]), int(SIZE / 2 - point[1])
    return image[row, col, 0] > 200 and image[row, col, 2] < 50


def centre(square):
    return square.mean(axis=0)


def test_a_weight_of_one_shows_the_target_shape():
    _, _, _, clip = scene()
    weights = clip.sample_morphs(1.0)
    assert weights["square"].tolist() == [1.0]
    image = shot(weights)
    # by hand: every vertex moved by SHIFT
    assert red_at(image, centre(SQUARE + SHIFT))
    assert not red_at(image, centre(SQUARE))


def test_default_and_zero_weights_show_the_base_shape():
    _, _, _, clip = scene()
    for weights in (None, {}, clip.sample_morphs(0.0)):
        image = shot(weights)
        assert red_at(image, centre(SQUARE))
        assert not red_at(image, centre(SQUARE + SHIFT))


def test_half_weight_moves_half_way():
    _, _, _, clip = scene()
    image = shot(clip.sample_morphs(0.5))
    # by hand: SQUARE + SHIFT / 2 spans x -8..8, so red at +-6 and not at +-12
    assert red_at(image, (6.0, 0.0)) and red_at(image, (-6.0, 0.0))
    assert not red_at(image, (-12.0, 0.0)) and not red_at(image, (12.0, 0.0))
