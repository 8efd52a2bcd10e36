"""Crowds: N characters with their own clips, times and weights, sampled and blended at once;
and the pose-level blend/add functions against formulas written here."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.anim import Clip, ClipBank, Track, add, blend, bone_mask
from bones.math import quaternion as quat
from bones.samples import human_skeleton


@pytest.fixture(scope="module")
def skel():
    return human_skeleton()


@pytest.fixture(scope="module")
def bank(skel):
    walk = Clip("walk", skel, [Track("LArm", "angle", [0, 1], [0.0, 1.0]),
                               Track("Root", "translation", [0, 1], [[0, 0], [4, 0]])])
    run = Clip("run", skel, [Track("LArm", "angle", [0, 0.5], [2.0, 3.0]),
                             Track("RArm", "angle", [0, 0.5], [-1.0, 1.0], "sine_in_out")])
    return ClipBank({"walk": walk, "run": run})


def test_each_character_samples_its_own_clip_at_its_own_time(bank):
    rng = np.random.default_rng(0)
    ids = rng.integers(0, 2, 200)
    times = rng.uniform(0, 3, 200)
    p = bank.sample(ids, times)
    assert p.shape == (200,)
    for n in range(0, 200, 17):
        one = bank.clips[ids[n]].sample(times[n], wrap="loop")
        assert one.allclose(p[n], atol=0)
    by_name = bank.sample(np.array(["walk", "run"]), [0.25, 0.25])
    assert by_name[1].allclose(bank.clips[1].sample(0.25), atol=0)


def test_crowd_crossfade_in_one_call_matches_the_formula(bank, skel):
    n = 64
    rng = np.random.default_rng(1)
    t = rng.uniform(0, 0.5, (n, 2))
    a = rng.uniform(0, 1, n)
    p = bank.blend(np.array([[0, 1]]), t, np.stack([1 - a, a], axis=1))
    walk_arm = t[:, 0]                              # walk: LArm = t (t < 1)
    run_arm = 2.0 + 2 * t[:, 1]                     # run: LArm = 2 + 2t (t < 0.5)
    np.testing.assert_allclose(p.rotation[:, 5], walk_arm + (run_arm - walk_arm) * a,
                               atol=1e-12)
    np.testing.assert_allclose(p.translation[:, 0, 0], 4 * t[:, 0] * (1 - a), atol=1e-12)
    rest_r = skel.rest_rotation[8]
    run_r = -1 + 2 * (1 - np.cos(np.pi * t[:, 1] / 0.5)) / 2
    np.testing.assert_allclose(p.rotation[:, 8], rest_r + (run_r - rest_r) * a, atol=1e-12)


def test_three_way_blend_is_the_normalised_weighted_mean_for_linear_channels(bank):
    w = np.array([[2.0, 1.0, 1.0]])
    p = bank.blend(np.array([[0, 1, 0]]), np.array([[0.5, 0.25, 0.0]]), w)
    want = (2 * 0.5 + 1 * 2.5 + 1 * 0.0) / 4
    assert p.rotation[0, 5] == pytest.approx(want)
    with pytest.raises(ValueError, match="not all be 0"):
        bank.blend([[0, 1]], [[0, 0]], [[0.0, 0.0]])
    with pytest.raises(ValueError, match="no clip named 'fly'"):
        bank.sample(np.array(["fly"]), [0.0])
    with pytest.raises(ValueError, match="out of range"):
        bank.sample([5], [0.0])
    with pytest.raises(ValueError, match="indices or names"):
        bank.sample([0.5], [0.0])
    assert bank.sample(np.array([1.0]), [0.25]).allclose(bank.sample([1], [0.25]), atol=0)


def test_crowd_masks_take_each_bone_from_its_clip(bank, skel):
    arms = bone_mask(skel, ["LShoulder"])
    masks = np.stack([1 - arms, arms])                  # walk everywhere but the left arm
    t = np.array([[0.3, 0.2], [0.6, 0.1]])
    p = bank.blend(np.array([[0, 1]]), t, [[1.0, 1.0]], masks=masks)
    walk, run = bank.clips[0].sample(t[:, 0]), bank.clips[1].sample(t[:, 1])
    inside = list(skel.subtree("LShoulder"))
    outside = [i for i in range(skel.n_bones) if i not in inside]
    np.testing.assert_allclose(p.rotation[:, inside], run.rotation[:, inside], atol=1e-12)
    np.testing.assert_allclose(p.rotation[:, outside], walk.rotation[:, outside], atol=1e-12)
    np.testing.assert_allclose(p.translation, walk.translation, atol=1e-12)


def test_blend_and_mask_at_pose_level(skel):
    a = skel.rest_pose()
    b = a.replace(rotation=a.rotation + 0.5, translation=a.translation + 1.0)
    mask = bone_mask(skel, ["LShoulder"])
    assert np.array_equal(bone_mask(skel, "LShoulder"), mask)
    p = blend(skel, a, b, 0.5, mask=mask)
    inside = list(skel.subtree("LShoulder"))
    out = [i for i in range(skel.n_bones) if i not in inside]
    np.testing.assert_array_equal(p.rotation[out], a.rotation[out])
    np.testing.assert_allclose(p.rotation[inside], a.rotation[inside] + 0.25)
    # angles blend the short way round
    c = a.replace(rotation=np.full(skel.n_bones, np.radians(170)))
    d = a.replace(rotation=np.full(skel.n_bones, np.radians(-170)))
    assert np.cos(blend(skel, c, d, 0.5).rotation[0]) == pytest.approx(-1.0)


def test_3d_blend_is_nlerp_on_the_short_arc_and_add_composes():
    s = bones.Skeleton(["a"], [-1], dim=3)
    qa = quat.from_axis_angle([0, 1, 0], 0.2)
    qb = -quat.from_axis_angle([0, 1, 0], 1.0)
    pa = s.rest_pose().replace(rotation=qa[None])
    pb = s.rest_pose().replace(rotation=qb[None])
    got = blend(s, pa, pb, 0.5).rotation[0]
    assert abs(np.dot(got, quat.from_axis_angle([0, 1, 0], 0.6))) == pytest.approx(1.0)
    r = add(s, pa, pb).rotation[0]
    assert abs(np.dot(r, quat.multiply(qa, qb))) == pytest.approx(1.0)


def test_crowd_fk_batch(bank, skel):
    p = bank.blend(np.array([[0, 1]]), np.full((10, 2), 0.2), np.full((10, 2), 0.5))
    world = bones.fk(skel, p)
    assert world.shape == (10, skel.n_bones, 3, 3)
    np.testing.assert_allclose(world[0], world[9])
