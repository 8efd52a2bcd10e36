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


def _dlb_by_hand(rotations, translations, ids, weights, points):
    """Dual-quaternion linear blending written out with scipy's rotations: each bone's unit
    quaternion r and dual part ½ (0, t) r, each sign turned to agree with the vertex's
    heaviest influence, blended, divided by |blended r|, then p' = R p + t with R the
    blended rotation and t = 2 (d r*)'s vector part. rotations (J, 3, 3), translations
    (J, 3), ids and weights (V, K), points (V, 3)."""
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(rotations).as_quat()
    real = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)              # (w, x, y, z)
    dual = 0.5 * quaternion.multiply(np.concatenate([np.zeros((len(real), 1)), translations],
                                                    axis=1), real)
    heaviest = np.take_along_axis(ids, np.argmax(weights, axis=1)[:, None], 1)[:, 0]
    sign = np.sign(np.einsum("vkc,vc->vk", real[ids], real[heaviest]))
    w = weights * np.where(sign == 0, 1.0, sign)
    r = np.einsum("vk,vkc->vc", w, real[ids])
    d = np.einsum("vk,vkc->vc", w, dual[ids])
    size = np.linalg.norm(r, axis=1, keepdims=True)
    r, d = r / size, d / size
    turn = Rotation.from_quat(np.concatenate([r[:, 1:], r[:, :1]], axis=1))
    shift = 2 * quaternion.multiply(d, quaternion.conjugate(r))[:, 1:]
    return turn.apply(points) + shift


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_dqs_kernel_is_dual_quaternion_blending_written_out_with_scipy(dtype):
    rng = np.random.default_rng(21)
    n_bones, n_vertices = 7, 500
    q = quaternion.normalize(rng.normal(size=(n_bones, 4)))
    world = np.tile(np.eye(4), (n_bones, 1, 1))
    world[:, :3, :3] = quaternion.to_matrix(q)
    world[:, :3, 3] = rng.normal(size=(n_bones, 3)) * 3
    ids = np.stack([rng.choice(n_bones, 4, replace=False) for _ in range(n_vertices)])
    weights = rng.uniform(0.05, 1.0, (n_vertices, 4))
    weights /= weights.sum(axis=1, keepdims=True)
    points = rng.normal(size=(n_vertices, 3)) * 2
    skin = bones.Skin(points, ids, weights, np.tile(np.eye(4), (n_bones, 1, 1)))
    want = _dlb_by_hand(world[:, :3, :3], world[:, :3, 3], ids, weights, points)
    got = skin.deform(world.astype(dtype), "dqs", dtype=dtype)
    tol = 2e-5 if dtype == np.float32 else 1e-10
    np.testing.assert_allclose(got, want, atol=tol * np.abs(want).max(), rtol=0)
