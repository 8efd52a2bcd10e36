"""DragonBones' tweens (tweenEasing null / 0 / quadratic in / out / in-out, single and
chained Bézier curves) at and between keys, against the evaluator's own formulas."""

from __future__ import annotations

import json

import numpy as np
import pytest

import bones
from bones.io.dragonbones.curves import IN_OUT_ERROR
from dragonbones_reference import Armature, eased


def _asset(tmp_path, frame: dict, rate: int = 10):
    """One bone whose x goes from 0 to 100 over 10 frames with `frame`'s tween."""
    first = {"duration": 10, "x": 0, **frame}
    arm = {"name": "a", "frameRate": rate, "bone": [{"name": "root"}],
           "animation": [{"name": "go", "duration": 10, "bone": [
               {"name": "root", "translateFrame": [first, {"duration": 0, "x": 100}]}]}]}
    doc = {"version": "5.5", "armature": [arm]}
    path = tmp_path / "c_ske.json"
    path.write_text(json.dumps(doc))
    with pytest.warns(bones.FormatWarning, match="atlas"):
        asset = bones.load(path)
    return asset, Armature(arm)


TWEENS = [{}, {"tweenEasing": None}, {"tweenEasing": 0}, {"tweenEasing": -1},
          {"tweenEasing": -0.35}, {"tweenEasing": 0.6}, {"tweenEasing": 1},
          {"tweenEasing": 2}, {"curve": [0.25, 0.1, 0.25, 1]},
          {"curve": [0.5, -0.3, 0.6, 1.4]},
          {"curve": [0.1, 0.3, 0.2, 0.5, 0.4, 0.6, 0.5, 0.7, 0.7, 0.8]},
          {"curve": [0.2, 0.0, 0.3, 0.4, 0.35, 0.4, 0.4, 0.4, 0.5, 0.4, 0.6, 0.4, 0.9, 1.0,
                     0.95, 1.0]}]


@pytest.mark.parametrize("frame", TWEENS)
def test_tweens_at_and_between_keys(tmp_path, frame):
    asset, raw = _asset(tmp_path, frame)
    clip = asset.clips["go"]
    t = np.linspace(0.0, 1.0, 101)
    got = clip.sample(t).translation[:, 0, 0]
    want = np.array([raw.local("go", float(s))[0][0] for s in t])
    # by the formulas directly too: x = 100 * eased(u)
    direct = np.array([100.0 * eased(frame, u) for u in t[:-1]] + [100.0])
    np.testing.assert_allclose(want, direct, atol=1e-9)
    assert got[0] == 0.0 and got[-1] == pytest.approx(100.0)
    np.testing.assert_allclose(got, want, atol=1e-6)


@pytest.mark.parametrize("easing", [1.2, 1.5, 1.8])
def test_the_partial_in_out_blend_is_within_its_stated_error(tmp_path, easing):
    asset, raw = _asset(tmp_path, {"tweenEasing": easing})
    t = np.linspace(0.0, 1.0, 201)
    got = asset.clips["go"].sample(t).translation[:, 0, 0]
    want = np.array([raw.local("go", float(s))[0][0] for s in t])
    error = np.abs(got - want).max() / 100.0
    assert 0.0 < error <= IN_OUT_ERROR


def test_quadratic_easing_is_the_bezier_it_becomes():
    """The quadratic blends written as Béziers: the curve library's solver agrees with
    u + e (u^2 - u) and u + e (u - u^2) everywhere."""
    from bones.anim.curves import bezier_weights
    from bones.io.dragonbones.curves import quad_bezier

    u = np.linspace(0.0, 1.0, 57)
    for e in (0.2, 0.5, 1.0):
        np.testing.assert_allclose(bezier_weights(u, np.array(quad_bezier("quad_in", e))),
                                   u + e * (u * u - u), atol=1e-12)
        np.testing.assert_allclose(bezier_weights(u, np.array(quad_bezier("quad_out", e))),
                                   u + e * (u - u * u), atol=1e-12)


def test_rotation_turns_and_shortest_way(tmp_path):
    """Rotation keys 170 -> -170 degrees go the short way (+20 degrees); clockwise 1 turns
    the positive way (+20), clockwise 2 one whole turn more (+380), clockwise -1 the
    negative way (-340)."""
    for clockwise, turn in ((0, 20.0), (1, 20.0), (2, 380.0), (-1, -340.0)):
        arm = {"name": "a", "frameRate": 10, "bone": [{"name": "root"}],
               "animation": [{"name": "spin", "duration": 10, "bone": [
                   {"name": "root", "rotateFrame": [
                       {"duration": 10, "tweenEasing": 0, "rotate": 170,
                        "clockwise": clockwise}, {"duration": 0, "rotate": -170}]}]}]}
        path = tmp_path / "r_ske.json"
        path.write_text(json.dumps({"version": "5.5", "armature": [arm]}))
        with pytest.warns(bones.FormatWarning):
            asset = bones.load(path)
        clip = asset.clips["spin"]
        angles = -np.degrees(clip.sample(np.array([0.0, 1.0])).rotation[:, 0])
        raw = Armature(arm)
        want = [np.degrees(raw.local("spin", s)[0][2]) for s in (0.0, 1.0)]
        np.testing.assert_allclose(angles, want, atol=1e-9)
        assert angles[1] - angles[0] == pytest.approx(turn)
