"""Morph weight tracks in clips and the Mixer: sampling against hand-written STEP / LINEAR /
CUBICSPLINE rules, crossfades, layers and additive layers of weights against the blend
formulas written here."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones import Clip, Mixer, WeightsTrack

SKELETON = bones.Skeleton(["root"], [-1], dim=3)
TIMES = np.array([0.0, 0.5, 2.0])
VALUES = np.array([[0.0, 1.0], [1.0, 0.5], [0.25, 0.0]])


def hermite(t, times, values, a, b):
    """glTF CUBICSPLINE at one time t (clamped), by the spec's formula."""
    if t <= times[0]:
        return values[0]
    if t >= times[-1]:
        return values[-1]
    k = np.searchsorted(times, t, side="right") - 1
    h = times[k + 1] - times[k]
    u = (t - times[k]) / h
    return ((2 * u**3 - 3 * u**2 + 1) * values[k] + h * (u**3 - 2 * u**2 + u) * b[k]
            + (-2 * u**3 + 3 * u**2) * values[k + 1] + h * (u**3 - u**2) * a[k + 1])


def test_linear_weights_are_interpolated_per_target():
    track = WeightsTrack("face", TIMES, VALUES)
    t = np.array([-1.0, 0.0, 0.2, 0.5, 1.25, 2.0, 3.0])
    want = np.stack([np.interp(t, TIMES, VALUES[:, k]) for k in range(2)], axis=-1)
    np.testing.assert_allclose(track.sample(t), want, atol=1e-15)


def test_step_weights_hold_each_key_until_the_next():
    track = WeightsTrack("face", TIMES, VALUES, "step")
    got = track.sample([0.0, 0.49, 0.5, 1.99, 2.0, 5.0])
    np.testing.assert_array_equal(got, VALUES[[0, 0, 1, 1, 2, 2]])


def test_cubicspline_weights_follow_the_hermite_formula():
    a = np.array([[0.0, 0.0], [2.0, -1.0], [0.5, 0.5]])
    b = np.array([[3.0, 1.0], [-1.0, 0.0], [0.0, 0.0]])
    track = WeightsTrack("face", TIMES, VALUES, "cubicspline", in_tangents=a, out_tangents=b)
    t = np.linspace(-0.5, 2.5, 31)
    want = np.stack([hermite(x, TIMES, VALUES, a, b) for x in t])
    np.testing.assert_allclose(track.sample(t), want, atol=1e-13)


def test_a_single_key_holds_and_batched_times_keep_their_shape():
    track = WeightsTrack("face", [0.5], [[0.3, 0.7]])
    got = track.sample(np.zeros((2, 3)))
    assert got.shape == (2, 3, 2) and np.all(got == [0.3, 0.7])


@pytest.mark.parametrize("kwargs, message", [
    (dict(times=[0.0, 0.0], values=[[0.0], [1.0]]), "without duplicates"),
    (dict(times=[0.0, -1.0], values=[[0.0], [1.0]]), "key 1: time -1.0 must be"),
    (dict(times=["a"], values=[[0.0]]), "times must be numbers"),
    (dict(times=[0.0, 1.0], values=[[0.0], [np.nan]]), "finite"),
    (dict(times=[0.0, 1.0], values=[[0.0]]), "rows of values"),
    (dict(times=[0.0, 1.0], values=[[0.0], [1.0]], interpolation="cubic"), "interpolation"),
    (dict(times=[0.0, 1.0], values=[[0.0], [1.0]], interpolation="cubicspline"),
     "in_tangents"),
])
def test_bad_weight_tracks_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        WeightsTrack("face", **kwargs)


def test_a_clip_of_weights_only_lasts_to_its_last_key_and_samples_by_mesh():
    clip = Clip("smile", SKELETON, [], morph_tracks=[WeightsTrack("face", TIMES, VALUES)])
    assert clip.duration == 2.0
    got = clip.sample_morphs(np.array([[0.25, 3.0]]))
    assert set(got) == {"face"} and got["face"].shape == (1, 2, 2)
    np.testing.assert_allclose(got["face"][0, 0], [0.5, 0.75])
    np.testing.assert_allclose(got["face"][0, 1], VALUES[-1])     # clamped at the end
    looped = clip.sample_morphs(2.25, wrap="loop")["face"]
    np.testing.assert_allclose(looped, [0.5, 0.75])


def test_two_weight_tracks_of_one_mesh_are_refused():
    with pytest.raises(ValueError, match="two weight tracks"):
        Clip("x", SKELETON, [], morph_tracks=[WeightsTrack("face", [0], [[0]]),
                                              WeightsTrack("face", [0], [[1]])])


# ------------------------------------------------------------------ the mixer
def _clips():
    a = Clip("a", SKELETON, [], morph_tracks=[
        WeightsTrack("face", [0.0, 4.0], [[0.0, 0.0], [1.0, 2.0]]),
        WeightsTrack("brow", [0.0], [[0.9]])])
    b = Clip("b", SKELETON, [], morph_tracks=[WeightsTrack("face", [0.0, 4.0],
                                                           [[1.0, 1.0], [1.0, 1.0]])])
    return a, b


def test_a_crossfade_blends_weights_by_the_fade_curve():
    a, b = _clips()
    defaults = {"face": [0.1, 0.2], "brow": [0.3]}
    mixer = Mixer(SKELETON, [a, b], morph_defaults=defaults)
    np.testing.assert_allclose(mixer.morphs()["face"], [0.1, 0.2])   # nothing plays
    mixer.play("a")
    mixer.update(1.0)
    np.testing.assert_allclose(mixer.morphs()["face"], [0.25, 0.5])
    mixer.play("b", mix=2.0)          # smooth fade: alpha = 3s² - 2s³
    mixer.update(0.5)
    s = 0.25
    alpha = 3 * s * s - 2 * s**3
    a_now = np.array([1.5, 3.0]) / 4.0
    got = mixer.morphs()
    np.testing.assert_allclose(got["face"], (1 - alpha) * a_now + alpha * np.ones(2))
    # "b" does not animate the brow: it fades from a's 0.9 to the default 0.3
    np.testing.assert_allclose(got["brow"], (1 - alpha) * 0.9 + alpha * 0.3)
    mixer.update(2.0)
    got = mixer.morphs()
    np.testing.assert_allclose(got["face"], [1.0, 1.0])
    np.testing.assert_allclose(got["brow"], [0.3])


def test_a_layer_blends_its_weights_over_the_layers_below_by_its_weight():
    a, b = _clips()
    mixer = Mixer(SKELETON, [a, b])
    mixer.play("a")
    mixer.play("b", layer=1)
    mixer.set_layer(1, weight=0.25)
    mixer.update(2.0)
    got = mixer.morphs()
    np.testing.assert_allclose(got["face"], 0.75 * np.array([0.5, 1.0]) + 0.25 * 1.0)
    np.testing.assert_allclose(got["brow"], [0.9])     # layer 1 leaves it alone


def test_an_additive_layer_adds_its_difference_from_the_defaults():
    a, b = _clips()
    mixer = Mixer(SKELETON, [a, b], morph_defaults={"face": [0.5, 0.5]})
    mixer.play("a")
    mixer.play("b", layer=1)
    mixer.set_layer(1, additive=True, weight=0.5)
    mixer.update(2.0)
    np.testing.assert_allclose(mixer.morphs()["face"],
                               np.array([0.5, 1.0]) + 0.5 * (np.ones(2) - 0.5))


def test_stopping_a_layer_fades_its_weights_back_to_what_lies_below():
    a, b = _clips()
    mixer = Mixer(SKELETON, [a, b], morph_defaults={"face": [0.0, 0.0]})
    mixer.play("b")
    mixer.update(1.0)
    mixer.stop(mix=1.0)
    mixer.update(0.5)
    alpha = 3 * 0.25 - 2 * 0.125
    np.testing.assert_allclose(mixer.morphs()["face"], (1 - alpha) * np.ones(2))


def test_a_weights_only_clip_counts_its_keys_and_bytes():
    track = WeightsTrack("face", TIMES, VALUES, "cubicspline", in_tangents=VALUES,
                         out_tangents=VALUES)
    clip = Clip("smile", SKELETON, [], morph_tracks=[track])
    assert clip.key_count == len(TIMES)
    # times (K,) and values, in and out tangents (K, T), all float64
    assert clip.nbytes == 8 * len(TIMES) * (1 + 3 * VALUES.shape[1]) == track.nbytes


def test_info_counts_the_keys_of_a_weights_only_clip(tmp_path, capsys):
    from bones.cli import main
    from test_morph_roundtrip import morphed_asset

    bones.save(morphed_asset(), tmp_path / "face.json")
    assert main(["info", str(tmp_path / "face.json")]) == 0
    assert "  cubic: 2.0000 s, 2 keys" in capsys.readouterr().out
