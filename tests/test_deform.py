"""Deform (free-form) keys: offsets per mesh vertex in bind coordinates, interpolated with
their curves, picked by the active skin, mixed, and added before skinning (checked against
Skin.deform of a mesh moved by hand)."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.anim import DeformTrack, Mixer
from bones.skin import MeshAttachment, SlotLayer, draw_list
from test_slot_geometry import posed
from test_slot_sampling import bezier_y, clip_of
from test_slots import character


@pytest.fixture(scope="module")
def rig():
    return character()


def test_deform_offsets_interpolate_with_their_curves(rig):
    skeleton, layer, _, _ = rig
    rng = np.random.default_rng(3)
    offsets = rng.normal(size=(3, 4, 2))
    track = DeformTrack("sleeve", "sleeve", [0, 1, 2], offsets, ["bezier", "step"],
                        bezier=[[0.3, 0.0, 0.7, 1.0], [0, 0, 1, 1]])
    clip = clip_of(skeleton, deform_tracks=[track])
    for t in (0.0, 0.4, 1.0, 1.5, 2.0, 3.0):
        got = clip.sample_slots(t, layer).deform[(2, "sleeve")]
        if t < 1.0:
            want = offsets[0] + (offsets[1] - offsets[0]) * bezier_y(t, 0.3, 0.0, 0.7, 1.0)
        else:
            want = offsets[1] if t < 2.0 else offsets[2]
        np.testing.assert_allclose(got, want, atol=1e-10)
    assert clip_of(skeleton).sample_slots(0.5, layer).deform == {}


def test_deform_tracks_of_the_active_skin(rig):
    skeleton, layer, _, _ = rig
    table = {(2, "sleeve"): MeshAttachment("sleeve", skin=0)}
    two = SlotLayer(layer.slots, {**layer.skins, "alt": table})
    a, b = np.full((1, 4, 2), 1.0), np.full((1, 4, 2), 2.0)
    clip = clip_of(skeleton, deform_tracks=[DeformTrack(2, "sleeve", [0], a),
                                            DeformTrack(2, "sleeve", [0], b, skin="alt")])
    np.testing.assert_array_equal(clip.sample_slots(0, two).deform[(2, "sleeve")], a[0])
    np.testing.assert_array_equal(clip.sample_slots(0, two, skin="alt").deform[(2, "sleeve")],
                                  b[0])
    # a skin without its own sleeve takes the default skin's keys
    s = clip.sample_slots(0, two, skin="armored")
    np.testing.assert_array_equal(s.deform[(2, "sleeve")], a[0])
    assert s.skin == "armored"


def test_mixer_deform_offsets_blend(rig):
    skeleton, layer, _, _ = rig
    a = bones.Clip("a", skeleton, [], deform_tracks=[
        DeformTrack(2, "sleeve", [0], np.ones((1, 4, 2)))])
    b = bones.Clip("b", skeleton, [])
    mixer = Mixer(skeleton, [a, b])
    mixer.play("a")
    mixer.update(0.1)
    np.testing.assert_array_equal(mixer.slots(layer).deform[(2, "sleeve")], np.ones((4, 2)))
    mixer.play("b", mix=1.0, curve="linear")
    mixer.update(0.25)
    np.testing.assert_allclose(mixer.slots(layer).deform[(2, "sleeve")],
                               np.full((4, 2), 0.75))


def test_deform_offsets_apply_before_skinning(rig):
    skeleton, layer, skins, atlas = rig
    world = posed(skeleton)
    offsets = np.array([[1.0, 0.5], [-2.0, 0.0], [0.0, 3.0], [0.25, -0.25]])
    clip = bones.Clip("d", skeleton, [], deform_tracks=[
        DeformTrack("sleeve", "sleeve", [0, 1], [np.zeros((4, 2)), 2 * offsets])])
    state = clip.sample_slots(0.5, layer)
    dl = draw_list(layer, skins, world, state, atlas)
    moved = skins[0].replace(positions=skins[0].positions + offsets)
    np.testing.assert_allclose(dl.positions[8:12], moved.deform(world), atol=1e-4)
    state.deform[(2, "sleeve")] = np.zeros((5, 2))
    with pytest.raises(ValueError, match="slot 'sleeve' attachment 'sleeve': deform offsets "
                       "of shape"):
        draw_list(layer, skins, world, state, atlas)


def test_held_before_the_first_and_after_the_last_key():
    off = np.arange(16, dtype=float).reshape(2, 4, 2)
    track = DeformTrack(0, "m", [0.5, 1.5], off, "sine_in")
    np.testing.assert_array_equal(track.sample(0.0), off[0])
    np.testing.assert_array_equal(track.sample(9.0), off[1])
    u = 0.3
    np.testing.assert_allclose(track.sample(0.8), off[0] + (off[1] - off[0])
                               * (1 - np.cos(u * np.pi / 2)), atol=1e-12)
    assert track.n_vertices == 4 and track.key_count == 2
    one = DeformTrack(0, "m", [0.25], off[:1])
    np.testing.assert_array_equal(one.sample(3.0), off[0])
