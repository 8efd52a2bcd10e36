"""Rotations and transforms against SciPy's Rotation and hand-written matrices."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from bones.math import quaternion, rotation2d, transform


def wxyz(r: Rotation) -> np.ndarray:
    q = r.as_quat()
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


R = Rotation.random(200, random_state=1)
Q = wxyz(R)


def test_quaternion_matrices_match_scipy():
    np.testing.assert_allclose(quaternion.to_matrix(Q), R.as_matrix(), atol=1e-12)
    back = quaternion.from_matrix(R.as_matrix())
    np.testing.assert_allclose(np.abs(np.sum(back * Q, axis=-1)), 1.0, atol=1e-12)
    assert np.all(back[:, 0] >= 0)


def test_multiply_rotate_conjugate_match_scipy():
    a, b = Q[:100], Q[100:]
    np.testing.assert_allclose(quaternion.to_matrix(quaternion.multiply(a, b)),
                               (R[:100] * R[100:]).as_matrix(), atol=1e-12)
    v = np.random.default_rng(0).normal(size=(100, 3))
    np.testing.assert_allclose(quaternion.rotate_vectors(a, v), R[:100].apply(v), atol=1e-12)
    np.testing.assert_allclose(quaternion.to_matrix(quaternion.conjugate(a)),
                               R[:100].inv().as_matrix(), atol=1e-12)


def test_axis_angle_matches_scipy():
    axis = np.array([[1.0, 2.0, 3.0]])
    q = quaternion.from_axis_angle(axis, np.array([0.7]))
    expected = Rotation.from_rotvec(0.7 * axis / np.linalg.norm(axis))
    np.testing.assert_allclose(quaternion.to_matrix(q), expected.as_matrix(), atol=1e-12)
    with pytest.raises(ValueError, match="axis"):
        quaternion.from_axis_angle([0, 0, 0], 1.0)


def test_slerp_matches_scipy_and_takes_the_short_way():
    a, b = Q[0], Q[1]
    t = np.linspace(0, 1, 11)
    ours = quaternion.slerp(a, -b, t)  # the sign of b must not matter
    theirs = Slerp([0, 1], Rotation.from_quat(np.array([a[[1, 2, 3, 0]], b[[1, 2, 3, 0]]])))(t)
    np.testing.assert_allclose(quaternion.to_matrix(ours), theirs.as_matrix(), atol=1e-12)
    angles = np.linalg.norm((Rotation.from_quat(ours[:, [1, 2, 3, 0]])[1:]
                             * Rotation.from_quat(ours[:, [1, 2, 3, 0]])[:-1].inv()).as_rotvec(),
                            axis=-1)
    np.testing.assert_allclose(angles, angles[0], atol=1e-9)  # constant angular speed


def test_nlerp_is_unit_and_ends_at_the_keys():
    out = quaternion.nlerp(Q[:50], Q[50:100], np.linspace(0, 1, 50)[:, None][:, 0])
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0)
    np.testing.assert_allclose(quaternion.nlerp(Q[3], Q[4], 1.0),
                               quaternion.align_signs(Q[3], Q[4]), atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_compose_decompose_invert(dim):
    rng = np.random.default_rng(dim)
    t = rng.normal(size=(20, dim))
    rot = rng.uniform(-3, 3, 20) if dim == 2 else Q[:20]
    s = rng.uniform(0.2, 3, size=(20, dim))
    m = transform.compose(t, rot, s)
    t2, rot2, s2 = transform.decompose(m)
    np.testing.assert_allclose(t2, t)
    np.testing.assert_allclose(s2, s)
    np.testing.assert_allclose(transform.compose(t2, rot2, s2), m, atol=1e-12)
    np.testing.assert_allclose(transform.invert(m) @ m, np.broadcast_to(np.eye(dim + 1),
                                                                        m.shape), atol=1e-12)
    p = rng.normal(size=(20, dim))
    expected = np.einsum("nij,nj->ni", m[:, :dim, :dim], p) + t
    np.testing.assert_allclose(transform.transform_points(m, p), expected)


def test_angle_matrix_and_wrap():
    np.testing.assert_allclose(rotation2d.angle_matrix(np.pi / 2), [[0, -1], [1, 0]],
                               atol=1e-15)
    assert rotation2d.wrap_angle(3 * np.pi / 2) == pytest.approx(-np.pi / 2)
    assert rotation2d.angle_from_matrix(rotation2d.angle_matrix(2.5)) == pytest.approx(2.5)
