"""Draw lists: region quads placed by hand-computed matrices, meshes against Skin.deform,
texture coordinates, colours, draw order and batches."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.anim import DeformTrack, SlotState, SlotTrack
from bones.skin import MeshAttachment, RegionAttachment, Skin, Slot, SlotLayer, draw_list
from test_slots import character


def trs(x: float, y: float, angle: float, sx: float = 1.0, sy: float = 1.0) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c * sx, -s * sy, x], [s * sx, c * sy, y], [0, 0, 1]])


def apply(m: np.ndarray, points: np.ndarray) -> np.ndarray:
    return np.array([(m @ [px, py, 1.0])[:2] for px, py in points])


@pytest.fixture(scope="module")
def rig():
    return character()


def posed(skeleton):
    pose = skeleton.rest_pose()
    rotation = np.array(pose.rotation)
    rotation[..., 1] += 0.4
    rotation[..., 2] -= 0.2
    return bones.fk(skeleton, pose.replace(rotation=rotation))


def test_region_quads_are_the_bone_matrix_times_the_corners(rig):
    skeleton, layer, skins, atlas = rig
    world = posed(skeleton)
    dl = draw_list(layer, skins, world, SlotState.setup(layer), atlas)
    # body: 32 x 16 centred on the root, the whole region (no whitespace)
    body = np.array([[-16, -8], [16, -8], [16, 8], [-16, 8]])
    np.testing.assert_allclose(dl.positions[0:4], apply(world[0], body), atol=1e-5)
    # arm: 28 x 10 unstripped; the packed 24 x 8 image starts 2 right and 1 up of the
    # image's corner; scaled (1, 1.5), turned 0.1, at (10, 1) on the arm bone
    arm = np.array([[-12, -4], [12, -4], [12, 4], [-12, 4]])
    m = world[1] @ trs(10, 1, 0.1, 1.0, 1.5)
    np.testing.assert_allclose(dl.positions[4:8], apply(m, arm), atol=1e-5)
    # uv of the turned region: the atlas region's corners
    np.testing.assert_allclose(dl.uv[4:8], atlas.region("arm").uv, atol=1e-7)
    np.testing.assert_allclose(dl.uv[0:4], [[0, 0.25], [0.25, 0.25], [0.25, 0], [0, 0]])
    assert dl.positions.dtype == np.float32 and dl.indices.dtype == np.uint32


def test_meshes_deform_through_their_skin(rig):
    skeleton, layer, skins, atlas = rig
    world = posed(skeleton)
    dl = draw_list(layer, skins, world, SlotState.setup(layer), atlas)
    want = skins[0].deform(world)
    np.testing.assert_allclose(dl.positions[8:12], want, atol=1e-4)
    # the mesh's uv (0..1 over the image) land on the sleeve region of the page
    np.testing.assert_allclose(dl.uv[8:12], [[80 / 128, 20 / 64], [1.0 - 8 / 128, 20 / 64],
                                             [1.0 - 8 / 128, 0.0], [80 / 128, 0.0]])
    np.testing.assert_array_equal(dl.indices[12:18], [8, 9, 10, 10, 11, 8])


def test_colours_are_slot_times_attachment(rig):
    skeleton, layer, skins, atlas = rig
    clip = bones.Clip("c", skeleton, [], slot_tracks=[
        SlotTrack("arm", "rgba", [0], [[0.5, 0.5, 1.0, 0.5]]),
        SlotTrack("sleeve", "dark", [0], [[0.9, 0.8, 0.7]])])
    dl = draw_list(layer, skins, posed(skeleton), clip.sample_slots(0, layer), atlas)
    # the arm attachment's colour is (0.5, 1, 1, 1)
    np.testing.assert_allclose(dl.colors[4:8], [[0.25, 0.5, 1.0, 0.5]] * 4)
    np.testing.assert_allclose(dl.colors[0:4], [[1, 1, 1, 1]] * 4)
    np.testing.assert_allclose(dl.dark[8:12], [[0.9, 0.8, 0.7]] * 4, atol=1e-7)
    np.testing.assert_allclose(dl.dark[0:4], 0.0)


def test_draw_order_visibility_and_batches(rig):
    skeleton, layer, skins, atlas = rig
    world = posed(skeleton)
    state = SlotState.setup(layer)
    dl = draw_list(layer, skins, world, state, atlas)
    # body, arm, sleeve normal on page 0; hand additive; the gun's point is not drawn
    assert dl.vertex_count == 16
    assert [(b.first_index, b.count, b.page, b.blend) for b in dl.batches] == [
        (0, 18, 0, "normal"), (18, 6, 0, "additive")]
    # the armored body is on page 1: a batch of its own
    dl = draw_list(layer, skins, world, state, atlas, skin="armored")
    assert [(b.first_index, b.count, b.page, b.blend) for b in dl.batches] == [
        (0, 6, 1, "normal"), (6, 12, 0, "normal"), (18, 6, 0, "additive")]
    np.testing.assert_allclose(dl.positions[0:4], apply(world[0], [[-10, -10], [10, -10],
                                                                   [10, 10], [-10, 10]]),
                               atol=1e-5)
    # reversed order, the arm hidden by alpha 0 and the body showing nothing
    state.order = np.array([4, 3, 2, 1, 0])
    state.colors[1, 3] = 0.0
    state.attachments[0] = None
    dl = draw_list(layer, skins, world, state, atlas)
    assert dl.vertex_count == 8
    np.testing.assert_array_equal(dl.indices, [0, 1, 2, 2, 3, 0, 4, 5, 6, 6, 7, 4])
    assert [(b.page, b.blend) for b in dl.batches] == [(0, "additive"), (0, "normal")]
    hand = np.array([[-6, -8], [6, -8], [6, 8], [-6, 8]])
    np.testing.assert_allclose(dl.positions[0:4], apply(world[2], hand), atol=1e-5)
    # the same frame twice gives the same list (the kept layout)
    again = draw_list(layer, skins, world, state, atlas)
    np.testing.assert_array_equal(again.positions, dl.positions)


def test_untextured_without_an_atlas(rig):
    skeleton, layer, skins, _ = rig
    dl = draw_list(layer, skins, posed(skeleton), SlotState.setup(layer))
    assert {b.page for b in dl.batches} == {-1}
    np.testing.assert_array_equal(dl.uv[0:4], [[0, 1], [1, 1], [1, 0], [0, 0]])
    np.testing.assert_array_equal(dl.uv[8:12], skins[0].uv)


def test_rigid_and_linked_meshes(rig):
    skeleton, _, _, _ = rig
    world = posed(skeleton)
    # a rigid mesh: its vertices in the hand's frame, weight 1 to the hand
    local = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0]])
    rigid = Skin(local, [[2]] * 3, [[1.0]] * 3, np.tile(np.eye(3), (3, 1, 1)),
                 triangles=[[0, 1, 2]], uv=[[0, 0], [1, 0], [1, 1]])
    layer = SlotLayer([Slot("a", 2, attachment="m"), Slot("b", 2, attachment="linked")],
                      {"default": {(0, "m"): MeshAttachment("m", skin=0),
                                   (1, "m"): MeshAttachment("m", skin=0),
                                   (1, "linked"): MeshAttachment("linked", skin=0,
                                                                 parent="m")}})
    clip = bones.Clip("d", skeleton, [], deform_tracks=[
        DeformTrack("b", "m", [0], [[[1.0, 0], [0, 0], [0, 0]]])])
    dl = draw_list(layer, [rigid], world, clip.sample_slots(0, layer))
    np.testing.assert_allclose(dl.positions[0:3], apply(world[2], local), atol=1e-5)
    # the linked mesh takes its parent's deform keys
    moved = local + np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(dl.positions[3:6], apply(world[2], moved), atol=1e-5)


def test_bad_draw_list_input(rig):
    skeleton, layer, skins, atlas = rig
    state = SlotState.setup(layer)
    with pytest.raises(ValueError, match=r"world must have shape \(J, 3, 3\) with J above "
                       r"every slot's bone \(3\)"):
        draw_list(layer, skins, np.zeros((2, 3, 3)), state, atlas)
    with pytest.raises(ValueError, match="no skin named 'gold'"):
        draw_list(layer, skins, posed(skeleton), state, atlas, skin="gold")
    small = SlotLayer([Slot("a", 0, attachment="r")],
                      {"default": {(0, "r"): RegionAttachment("r", width=1, height=1)}})
    with pytest.raises(ValueError, match="state is of 5 slots, the layer has 1"):
        draw_list(small, skins, posed(skeleton), state, atlas)
