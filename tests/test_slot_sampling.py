"""Sampling slot timelines (attachments, colours, draw order) and mixing them, against
curves and crossfades computed independently here."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import bones
from bones.anim import DrawOrderTrack, Mixer, SlotTrack
from test_slots import character


def bezier_y(u: float, cx1: float, cy1: float, cx2: float, cy2: float) -> float:
    """The normalised cubic Bézier (0,0) (cx1,cy1) (cx2,cy2) (1,1): y where x = u, solved
    with SciPy's root finder."""
    def coord(s, a, b):
        return 3 * (1 - s) ** 2 * s * a + 3 * (1 - s) * s * s * b + s ** 3
    if u <= 0 or u >= 1:
        return float(u >= 1)
    s = brentq(lambda s: coord(s, cx1, cx2) - u, 0.0, 1.0, xtol=1e-15)
    return coord(s, cy1, cy2)


def clip_of(skeleton, **kwargs):
    return bones.Clip("c", skeleton, [], **kwargs)


@pytest.fixture(scope="module")
def rig():
    return character()


def test_linear_and_eased_colours_at_and_between_keys(rig):
    skeleton, layer, _, _ = rig
    times = [0.0, 1.0, 3.0]
    values = np.array([[1.0, 1.0, 1.0, 1.0], [0.2, 0.4, 0.6, 0.8], [0.0, 1.0, 0.5, 0.0]])
    clip = clip_of(skeleton, slot_tracks=[SlotTrack("arm", "rgba", times, values,
                                                    ["linear", "sine_in_out"])])
    for t in (0.0, 0.25, 0.5, 1.0, 1.7, 2.9, 3.0, 4.0):
        got = clip.sample_slots(t, layer).colors[1]
        if t <= 1.0:
            w, a, b = t, values[0], values[1]
        else:
            u = min((t - 1.0) / 2.0, 1.0)
            w, a, b = (1 - np.cos(np.pi * u)) / 2, values[1], values[2]
        np.testing.assert_allclose(got, a + (b - a) * w, rtol=0, atol=1e-12)
    # other slots keep their setup colours
    np.testing.assert_array_equal(clip.sample_slots(0.5, layer).colors[0], [1, 1, 1, 1])


def test_bezier_colours_one_curve_per_component(rig):
    skeleton, layer, _, _ = rig
    per = np.array([[[0.25, 0.1, 0.25, 1.0], [0.42, 0.0, 0.58, 1.0], [0.0, 0.0, 1.0, 1.0],
                     [0.9, -0.2, 0.1, 1.3]]])
    a, b = np.array([0.0, 0.2, 1.0, 0.1]), np.array([1.0, 0.8, 0.0, 0.9])
    clip = clip_of(skeleton, slot_tracks=[SlotTrack(0, "rgba", [0.5, 1.5], [a, b], "bezier",
                                                    bezier=per)])
    for t in (0.5, 0.6, 0.93, 1.2, 1.5):
        got = clip.sample_slots(t, layer).colors[0]
        want = [a[c] + (b[c] - a[c]) * bezier_y(t - 0.5, *per[0, c]) for c in range(4)]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)
    # one curve for every component
    one = clip_of(skeleton, slot_tracks=[SlotTrack(0, "rgb", [0, 2], [a[:3], b[:3]],
                                                   "bezier", bezier=per[0, 0])])
    got = one.sample_slots(0.7, layer).colors[0]
    w = bezier_y(0.35, *per[0, 0])
    np.testing.assert_allclose(got[:3], a[:3] + (b[:3] - a[:3]) * w, atol=1e-10)
    assert got[3] == 1.0


def test_stepped_alpha_rgb_and_dark_write_their_components(rig):
    skeleton, layer, _, _ = rig
    clip = clip_of(skeleton, slot_tracks=[
        SlotTrack("arm", "alpha", [0, 1], [0.9, 0.1], "step"),
        SlotTrack("arm", "rgb", [0, 1], [[0, 0, 0], [1, 1, 1]]),
        SlotTrack("sleeve", "dark", [0, 2], [[0, 0, 0], [1, 0.5, 0]]),
        SlotTrack("hand", "alpha", [0.5], [0.25])])
    s = clip.sample_slots(0.999, layer)
    np.testing.assert_allclose(s.colors[1], [0.999, 0.999, 0.999, 0.9])
    np.testing.assert_allclose(s.dark[2], [0.4995, 0.24975, 0.0])
    assert s.colors[3, 3] == 0.25 and s.colors[3, 0] == 1.0
    assert clip.sample_slots(1.0, layer).colors[1, 3] == 0.1
    assert clip.sample_slots(0.0, layer).colors[1, 3] == 0.9


def test_attachments_switch_stepwise_at_keys(rig):
    skeleton, layer, _, _ = rig
    clip = clip_of(skeleton, slot_tracks=[
        SlotTrack("arm", "attachment", [0.2, 0.5, 1.0], ["arm", "arm_alt", None]),
        SlotTrack("body", "attachment", [0.0, 0.8], [None, "body"])])
    expect = {0.0: ("arm", None), 0.49: ("arm", None), 0.5: ("arm_alt", None),
              0.79: ("arm_alt", None), 0.8: ("arm_alt", "body"), 0.999: ("arm_alt", "body"),
              1.0: (None, "body"), 5.0: (None, "body")}
    for t, (arm, body) in expect.items():
        s = clip.sample_slots(t, layer)
        assert (s.attachments[1], s.attachments[0]) == (arm, body), t
        assert s.attachments[3] == "hand"
    looped = clip.sample_slots(1.6, layer, wrap="loop")   # 0.6 s into the loop
    assert looped.attachments[1] == "arm_alt"
    backwards = clip.sample_slots(0.4, layer, reverse=True)   # 0.6 s from the start
    assert backwards.attachments[1] == "arm_alt"


def test_draw_order_steps(rig):
    skeleton, layer, _, _ = rig
    orders = [[0, 1, 2, 3, 4], [4, 3, 2, 1, 0], [1, 0, 2, 4, 3]]
    clip = clip_of(skeleton, draw_order=DrawOrderTrack([0.5, 1.0, 2.0], orders))
    for t, k in ((0.0, 0), (0.5, 0), (0.99, 1), (1.0, 1), (1.99, 1), (2.0, 2), (9.0, 2)):
        k = 0 if t < 1.0 else k
        np.testing.assert_array_equal(clip.sample_slots(t, layer).order, orders[k])
    np.testing.assert_array_equal(clip_of(skeleton).sample_slots(0.3, layer).order,
                                  np.arange(5))


def test_mixer_crossfades_colours_and_switches_attachments_at_the_threshold(rig):
    skeleton, layer, _, _ = rig
    walk = bones.Clip("walk", skeleton, [], slot_tracks=[
        SlotTrack("arm", "rgba", [0, 4], [[0.2, 0.2, 0.2, 0.2], [0.2, 0.2, 0.2, 0.2]])],
        draw_order=DrawOrderTrack([0], [[4, 3, 2, 1, 0]]))
    run = bones.Clip("run", skeleton, [], slot_tracks=[
        SlotTrack("arm", "rgba", [0, 4], [[1.0, 0.6, 0.0, 1.0], [1.0, 0.6, 0.0, 1.0]]),
        SlotTrack("arm", "attachment", [0], ["arm_alt"])])
    mixer = Mixer(skeleton, [walk, run])
    mixer.play("walk")
    mixer.update(0.5)
    s = mixer.slots(layer)
    np.testing.assert_allclose(s.colors[1], [0.2] * 4)
    np.testing.assert_array_equal(s.order, [4, 3, 2, 1, 0])
    mixer.play("run", mix=1.0, curve="linear")
    for step, alpha in ((0.25, 0.25), (0.2, 0.45), (0.1, 0.55), (0.5, 1.0)):
        mixer.update(step)
        s = mixer.slots(layer)
        want = np.array([0.2] * 4) + (np.array([1.0, 0.6, 0.0, 1.0]) - 0.2) * alpha
        np.testing.assert_allclose(s.colors[1], want, atol=1e-12)
        assert s.attachments[1] == ("arm_alt" if alpha >= 0.5 else "arm")
        # run keys no draw order: walk's order while walk dominates, then the setup's
        np.testing.assert_array_equal(s.order, [4, 3, 2, 1, 0] if alpha < 0.5 else range(5))
        assert s.attachments[0] == "body"
    # a smooth crossfade: alpha = 3a² - 2a³ of the elapsed share
    mixer.play("walk", mix=2.0)
    mixer.update(0.5)
    a = 0.25
    alpha = a * a * (3 - 2 * a)
    want = np.array([1.0, 0.6, 0.0, 1.0]) + (0.2 - np.array([1.0, 0.6, 0.0, 1.0])) * alpha
    np.testing.assert_allclose(mixer.slots(layer).colors[1], want, atol=1e-12)


def test_mixer_layers_override_and_weigh(rig):
    skeleton, layer, _, _ = rig
    base = bones.Clip("base", skeleton, [], slot_tracks=[
        SlotTrack("body", "rgb", [0], [[0.0, 0.0, 0.0]]),
        SlotTrack("hand", "alpha", [0], [0.5])])
    tint = bones.Clip("tint", skeleton, [], slot_tracks=[
        SlotTrack("body", "rgb", [0], [[1.0, 0.5, 0.0]]),
        SlotTrack("body", "attachment", [0], [None])])
    mixer = Mixer(skeleton, [base, tint])
    mixer.play("base")
    mixer.play("tint", layer=1)
    mixer.set_layer(1, weight=0.3)
    s = mixer.slots(layer)
    np.testing.assert_allclose(s.colors[0, :3], [0.3, 0.15, 0.0])
    assert s.colors[3, 3] == 0.5           # layer 1 keys nothing of the hand
    assert s.attachments[0] == "body"       # a layer under the threshold does not switch
    mixer.set_layer(1, weight=1.0)
    s = mixer.slots(layer, skin="armored")
    np.testing.assert_allclose(s.colors[0, :3], [1.0, 0.5, 0.0])
    assert s.attachments[0] is None and s.skin == "armored"
    mixer.set_layer(1, additive=True)
    assert mixer.slots(layer).attachments[0] == "body"
