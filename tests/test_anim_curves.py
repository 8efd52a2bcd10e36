"""Every interpolation mode against its formula, computed here independently of the kernel."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import bones
from bones.anim import Clip, Track
from bones.math import quaternion as quat

T0, T1, V0, V1 = 0.5, 2.5, -1.0, 3.0
U = np.linspace(0.0, 1.0, 41)[:-1]


def line_skeleton(dim: int = 2) -> bones.Skeleton:
    return bones.Skeleton(["root", "arm", "hand"], [-1, 0, 1], dim=dim,
                          rest_length=[10.0, 5.0, 2.0])


def sample_curve(name: str, **kw) -> np.ndarray:
    s = line_skeleton()
    clip = Clip("c", s, [Track("arm", "length", [T0, T1], [V0, V1], name, **kw)])
    return clip.sample(T0 + U * (T1 - T0)).length[:, 1]


def expo_in(u):
    return (2.0 ** (10 * u) - 1) / 1023.0


FORMULAS = {
    "step": lambda u: np.zeros_like(u),
    "linear": lambda u: u,
    "sine_in": lambda u: 1 - np.cos(u * np.pi / 2),
    "sine_out": lambda u: np.sin(u * np.pi / 2),
    "sine_in_out": lambda u: (1 - np.cos(np.pi * u)) / 2,
    "expo_in": expo_in,
    "expo_out": lambda u: 1 - expo_in(1 - u),
    "expo_in_out": lambda u: np.where(u < 0.5, expo_in(2 * u) / 2, 1 - expo_in(2 - 2 * u) / 2),
}


@pytest.mark.parametrize("name", sorted(FORMULAS))
def test_easing_matches_its_formula(name):
    expected = V0 + (V1 - V0) * FORMULAS[name](U)
    np.testing.assert_allclose(sample_curve(name), expected, atol=1e-12)


@pytest.mark.parametrize("ctrl", [(0.25, 0.1, 0.25, 1.0), (0.42, 0.0, 0.58, 1.0),
                                  (0.0, 0.0, 1.0, 1.0), (0.3, -0.4, 0.7, 1.5)])
def test_bezier_matches_a_root_found_curve(ctrl):
    cx1, cy1, cx2, cy2 = ctrl

    def bez(p1, p2, s):
        return 3 * (1 - s) ** 2 * s * p1 + 3 * (1 - s) * s * s * p2 + s ** 3

    expected = []
    for u in U:
        s = 0.0 if u == 0 else brentq(lambda s, u=u: bez(cx1, cx2, s) - u, 0.0, 1.0,
                                      xtol=1e-15)
        expected.append(V0 + (V1 - V0) * bez(cy1, cy2, s))
    np.testing.assert_allclose(sample_curve("bezier", bezier=ctrl), expected, atol=1e-10)


def hermite(p0, m0, p1, m1, h, u):
    return ((2 * u**3 - 3 * u**2 + 1) * p0 + (u**3 - 2 * u**2 + u) * h * m0
            + (-2 * u**3 + 3 * u**2) * p1 + (u**3 - u**2) * h * m1)


def test_hermite_uses_the_given_tangents_per_second():
    m_out, m_in = 4.0, -2.0
    got = sample_curve("hermite", in_tangents=[0.0, m_in], out_tangents=[m_out, 0.0])
    np.testing.assert_allclose(got, hermite(V0, m_out, V1, m_in, T1 - T0, U), atol=1e-12)


def test_smooth_is_catmull_rom_with_uneven_spacing():
    t = np.array([0.0, 1.0, 3.0, 3.5])
    v = np.array([0.0, 2.0, -1.0, 4.0])
    s = line_skeleton()
    clip = Clip("c", s, [Track("arm", "length", t, v + 10, "smooth")])
    m = [(v[1] - v[0]) / (t[1] - t[0]), (v[2] - v[0]) / (t[2] - t[0]),
         (v[3] - v[1]) / (t[3] - t[1]), (v[3] - v[2]) / (t[3] - t[2])]
    for k in range(3):
        h = t[k + 1] - t[k]
        got = clip.sample(t[k] + U * h).length[:, 1] - 10
        np.testing.assert_allclose(got, hermite(v[k], m[k], v[k + 1], m[k + 1], h, U),
                                   atol=1e-12)


def test_per_segment_curves_and_key_values_are_exact():
    s = line_skeleton()
    track = Track("arm", "angle", [0, 1, 2, 3], [0.0, 1.0, -1.0, 0.5],
                  ["step", "sine_out", "linear"])
    clip = Clip("c", s, [track])
    p = clip.sample([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 9.0])
    expected = [0.0, 0.0, 1.0, 1 - 2 * math.sin(math.pi / 4), -1.0, -0.25, 0.5, 0.5]
    np.testing.assert_allclose(p.rotation[:, 1], expected, atol=1e-12)


def test_untracked_bones_and_channels_keep_the_setup_pose():
    s = line_skeleton().replace(rest_rotation=[0.1, 0.2, 0.3])
    clip = Clip("c", s, [Track("arm", "angle", [0, 1], [1.0, 2.0])])
    p = clip.sample(np.linspace(0, 1, 7))
    np.testing.assert_array_equal(p.rotation[:, [0, 2]], np.broadcast_to([0.1, 0.3], (7, 2)))
    np.testing.assert_array_equal(p.length, np.broadcast_to(s.rest_length, (7, 3)))


def test_angles_literal_by_default_and_the_short_way_when_asked():
    s = line_skeleton()
    a0, a1 = math.radians(350), math.radians(10)
    literal = Clip("c", s, [Track("arm", "angle", [0, 1], [a0, a1])]).sample(0.5)
    short = Clip("c", s, [Track("arm", "angle", [0, 1], [a0, a1], shortest=True)])
    assert literal.rotation[1] == pytest.approx(math.radians(180))
    assert short.sample(0.5).rotation[1] == pytest.approx(math.radians(360))
    assert math.cos(short.sample(1.0).rotation[1] - a1) == pytest.approx(1.0)


def slerp_reference(a, b, f):
    if np.dot(a, b) < 0:
        b = -b
    theta = math.acos(min(1.0, float(np.dot(a, b))))
    return (math.sin((1 - f) * theta) * a + math.sin(f * theta) * b) / math.sin(theta)


@pytest.mark.parametrize("mode", ["slerp", "nlerp"])
def test_quaternion_tracks_take_the_short_way(mode):
    s = line_skeleton(3)
    q0 = quat.from_axis_angle([0, 1, 0], 0.3)
    q1 = -quat.from_axis_angle([1, 1, 0], 1.4)          # the far sign of the same rotation
    clip = Clip("c", s, [Track("arm", "rotation", [0, 2], [q0, q1], rotation=mode)])
    for f in (0.1, 0.37, 0.5, 0.9):
        got = clip.sample(2 * f).rotation[1]
        if mode == "slerp":
            want = slerp_reference(q0, q1, f)
        else:
            b = -q1
            want = (q0 + (b - q0) * f) / np.linalg.norm(q0 + (b - q0) * f)
        assert abs(np.dot(got, want)) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(got, want, atol=1e-12)
    angle = 2 * math.acos(min(1, abs(np.dot(clip.sample(1.0).rotation[1], q0))))
    assert angle < math.pi / 2                      # halfway is less than half a turn away


def test_quaternion_hermite_is_normalised_componentwise_cubic():
    s = line_skeleton(3)
    q0, q1 = quat.from_axis_angle([0, 0, 1], 0.0), quat.from_axis_angle([0, 0, 1], 1.0)
    a = np.array([[0, 0, 0, 0], [0.1, 0, 0.2, 0.3]])
    b = np.array([[0.0, 0.3, 0, 0.5], [0, 0, 0, 0]])
    clip = Clip("c", s, [Track("hand", "rotation", [0, 1.5], [q0, q1], "hermite",
                               in_tangents=a, out_tangents=b)])
    for u in (0.2, 0.6):
        raw = hermite(q0, b[0], q1, a[1], 1.5, u)
        np.testing.assert_allclose(clip.sample(1.5 * u).rotation[2], raw / np.linalg.norm(raw),
                                   atol=1e-12)


def test_a_hermite_segment_after_a_sign_flipped_key_keeps_its_curve():
    # Keys 1 and 2 come with the opposite sign; the linear segment 0 -> 1 flips key 1 (and,
    # through the hermite segment, key 2): the hermite curve must still be the one its
    # tangents describe, as a rotation (q and -q alike).
    s = line_skeleton(3)
    q0, q1, q2 = (quat.from_axis_angle([0, 0, 1], a) for a in (0.0, 0.4, 0.8))
    m = np.array([[0, 0, 0, 0], [0.3, 0.1, 0, -0.2], [0.1, 0, 0.2, -0.4]])
    clip = Clip("c", s, [Track("hand", "rotation", [0, 1, 2], [q0, -q1, -q2],
                               ["linear", "hermite"], in_tangents=m, out_tangents=m)])
    for u in (0.25, 0.7):
        raw = hermite(-q1, m[1], -q2, m[2], 1.0, u)
        got = clip.sample(1.0 + u).rotation[2]
        assert abs(np.dot(got, raw / np.linalg.norm(raw))) == pytest.approx(1.0, abs=1e-12)


def test_vector_tracks_in_3d():
    s = line_skeleton(3)
    clip = Clip("c", s, [Track("root", "translation", [0, 1], [[0, 0, 0], [1, 2, 3]]),
                         Track("hand", "scale", [0, 1], [[1, 1, 1], [2, 3, 4]], "step")])
    p = clip.sample(0.25)
    np.testing.assert_allclose(p.translation[0], [0.25, 0.5, 0.75])
    np.testing.assert_allclose(p.scale[2], [1, 1, 1])
    assert clip.duration == 1.0 and clip.key_count == 4
