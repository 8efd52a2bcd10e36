"""Dual-quaternion skinning: the candy wrapper, the antipodal sign fix, stretch."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.math import quaternion


def _twisted_cylinder(twist):
    """A cylinder of radius 1 along x from -2 to 2, bound to two joints (at x = -2 and
    x = 0); weights ramp from the first to the second over x in [-1, 1]. The second joint
    is twisted by `twist` radians about the x axis."""
    sk = bones.Skeleton(["a", "b"], [-1, 0], dim=3,
                        rest_translation=[[-2.0, 0, 0], [2.0, 0, 0]])
    x = np.linspace(-2, 2, 41)
    phi = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    xx, pp = np.meshgrid(x, phi, indexing="ij")
    positions = np.stack([xx.ravel(), np.cos(pp).ravel(), np.sin(pp).ravel()], axis=1)
    t = np.clip((positions[:, 0] + 1) / 2, 0, 1)
    skin = bones.Skin.from_rest(sk, positions, np.tile([0, 1], (len(t), 1)),
                                np.stack([1 - t, t], axis=1))
    pose = sk.rest_pose().replace(
        rotation=np.array([[1.0, 0, 0, 0], quaternion.from_axis_angle([1.0, 0, 0], twist)]))
    return skin, bones.fk(sk, pose)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_candy_wrapper_collapses_under_lbs_and_keeps_its_radius_under_dqs(backend):
    skin, world = _twisted_cylinder(np.pi)
    middle = np.abs(skin.positions[:, 0]) < 1e-9
    lbs = skin.deform(world, "lbs", backend=backend)
    dqs = skin.deform(world, "dqs", backend=backend)
    radius_lbs = np.hypot(lbs[:, 1], lbs[:, 2])
    radius_dqs = np.hypot(dqs[:, 1], dqs[:, 2])
    assert radius_lbs[middle].max() < 0.05          # collapsed onto the axis
    assert np.all(np.abs(radius_dqs - 1.0) < 0.1)   # every ring keeps its radius
    # both keep each ring where it was along the axis
    np.testing.assert_allclose(dqs[:, 0], skin.positions[:, 0], atol=1e-9)


def test_antipodal_sign_fix_takes_the_short_way_round():
    # two joints turned +170° and -170° about z: a half-and-half vertex must turn 180°, the
    # short way between them; without the sign fix the blend cancels to no turn at all
    sk = bones.Skeleton(["a", "b"], [-1, -1], dim=3)
    q = quaternion.from_axis_angle([[0, 0, 1.0], [0, 0, 1.0]], np.deg2rad([170.0, -170.0]))
    assert np.dot(q[0], q[1]) < 0
    skin = bones.Skin.from_rest(sk, [[1.0, 0.0, 0.0]], [[0, 1]], [[0.5, 0.5]])
    world = bones.fk(sk, sk.rest_pose().replace(rotation=q))
    for backend in ("numba", "numpy"):
        np.testing.assert_allclose(skin.deform(world, "dqs", backend=backend),
                                   [[-1.0, 0.0, 0.0]], atol=1e-9)


def test_dqs_with_one_influence_is_the_bone_matrix_even_when_scaled():
    rng = np.random.default_rng(7)
    sk = bones.Skeleton(["a", "b"], [-1, 0], dim=3, rest_translation=[[0, 0, 0], [1.0, 2, 0]],
                        rest_length=[1.5, 0.0])
    positions = rng.normal(size=(50, 3))
    skin = bones.Skin.from_rest(sk, positions, rng.integers(0, 2, (50, 1)), np.ones((50, 1)))
    pose = sk.rest_pose().replace(rotation=quaternion.normalize(rng.normal(size=(2, 4))),
                                  scale=[[2.0, 0.5, 1.0], [1.0, 3.0, 1.5]],
                                  translation=[[0.3, -1, 2], [1, 2, 0]])
    world = bones.fk(sk, pose)
    for backend in ("numba", "numpy"):
        np.testing.assert_allclose(skin.deform(world, "dqs", backend=backend),
                                   skin.deform(world, "lbs"), atol=1e-9)


def test_a_small_twist_is_almost_the_same_under_both_methods():
    skin, world = _twisted_cylinder(np.deg2rad(5.0))
    diff = np.abs(skin.deform(world, "dqs") - skin.deform(world, "lbs")).max()
    assert diff < 2e-3


def test_dual_quaternions_of_rigid_and_stretched_matrices():
    from bones.skin.dualquat import dual_quaternions

    rng = np.random.default_rng(8)
    q = quaternion.normalize(rng.normal(size=(500, 4)))
    q[:4] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]   # every Shepperd branch
    m = np.tile(np.eye(4), (500, 1, 1))
    m[:, :3, :3] = quaternion.to_matrix(q)
    m[:, :3, 3] = rng.normal(size=(500, 3))
    real, dual, stretch = dual_quaternions(m)
    assert stretch is None
    np.testing.assert_allclose(real, quaternion.from_matrix(m[:, :3, :3]), atol=1e-12)
    # the dual part gives back the translation: t = 2 dual ⊗ conj(real)
    t = 2 * quaternion.multiply(dual, quaternion.conjugate(real))
    np.testing.assert_allclose(t[:, 1:], m[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(t[:, 0], 0, atol=1e-12)
    m[:, :3, :3] *= np.array([1.0, 2.0, 0.5])
    real2, _, stretch = dual_quaternions(m)
    np.testing.assert_allclose(m[:, :3, :3], quaternion.to_matrix(real2) @ stretch, atol=1e-12)
