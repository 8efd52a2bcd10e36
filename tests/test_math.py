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


# --- the scalar kernel module and the array API compute the same maths ----------------------

def _scalar_rows(fn, *columns):
    """fn (a bones.math._scalar function on tuples) applied row by row to arrays (n, ...)."""
    def arg(c, i):
        row = c[i]
        return tuple(row.tolist()) if np.ndim(row) else float(row)
    out = [fn(*(arg(c, i) for c in columns)) for i in range(len(columns[0]))]
    return np.array(out, dtype=np.float64)


RNG = np.random.default_rng(42)
QA = quaternion.normalize(RNG.normal(size=(100, 4)))
QB = quaternion.normalize(RNG.normal(size=(100, 4)))
VEC = RNG.normal(size=(100, 3)) * 5.0
FRACTION = RNG.uniform(0, 1, 100)


def test_scalar_quaternion_kernels_agree_with_the_array_api():
    from bones.math import _scalar

    tol = {"atol": 1e-12, "rtol": 0}
    np.testing.assert_allclose(_scalar_rows(_scalar.mul, QA, QB), quaternion.multiply(QA, QB),
                               **tol)
    np.testing.assert_allclose(_scalar_rows(_scalar.conj, QA), quaternion.conjugate(QA), **tol)
    raw = RNG.normal(size=(100, 4)) * 3.0
    np.testing.assert_allclose(_scalar_rows(_scalar.normalized, raw), quaternion.normalize(raw),
                               **tol)
    np.testing.assert_allclose(_scalar_rows(_scalar.rotate, QA, VEC),
                               quaternion.rotate_vectors(QA, VEC), **tol)
    axes = VEC / np.linalg.norm(VEC, axis=1, keepdims=True)
    angles = RNG.uniform(-7, 7, 100)
    np.testing.assert_allclose(_scalar_rows(_scalar.axis_angle, axes, angles),
                               quaternion.from_axis_angle(axes, angles), **tol)
    np.testing.assert_allclose(_scalar_rows(_scalar.nlerp, QA, QB, FRACTION),
                               quaternion.nlerp(QA, QB, FRACTION), **tol)
    np.testing.assert_allclose(_scalar_rows(_scalar.slerp, QA, QB, FRACTION),
                               quaternion.slerp(QA, QB, FRACTION), atol=1e-12, rtol=0)
    np.testing.assert_allclose(_scalar_rows(_scalar.qdot, QA, QB), np.sum(QA * QB, axis=1),
                               **tol)


def test_scalar_matrix_kernels_agree_with_the_array_api():
    from bones.math import _scalar

    mats = _scalar_rows(_scalar.to_matrix, QA)
    np.testing.assert_allclose(mats, quaternion.to_matrix(QA), atol=1e-12, rtol=0)
    # every branch of the largest-diagonal choice: half turns about each axis too
    half_turns = np.array([[0.0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0.6, 0.8, 0]])
    qs = np.concatenate([QA, half_turns])
    rot = quaternion.to_matrix(qs)
    got = np.array([_scalar.from_matrix(tuple(tuple(r) for r in m.tolist())) for m in rot])
    np.testing.assert_allclose(got, quaternion.from_matrix(rot), atol=1e-12, rtol=0)
    np.testing.assert_allclose(np.abs(np.sum(got * qs, axis=1)), 1.0, atol=1e-12)
    b = quaternion.to_matrix(QB)
    prod = np.array([_scalar.mat_mul(tuple(map(tuple, x.tolist())), tuple(map(tuple, y.tolist())))
                     for x, y in zip(rot[:100], b, strict=True)])
    np.testing.assert_allclose(prod, rot[:100] @ b, atol=1e-12, rtol=0)


def test_scalar_angle_kernels_agree_with_the_array_api_and_keep_one_clamp_rule():
    from bones.math import _scalar

    angles = RNG.uniform(-20, 20, 300)
    np.testing.assert_allclose(_scalar_rows(_scalar.wrap, angles), rotation2d.wrap_angle(angles),
                               atol=1e-12, rtol=0)
    lo = RNG.uniform(-3, 1, 300)
    hi = lo + RNG.uniform(0, 7, 300)       # some spans of a full turn or more
    np.testing.assert_allclose(_scalar_rows(_scalar.clamp_angle, angles, lo, hi),
                               rotation2d.clamp_angle(angles, lo, hi), atol=1e-12, rtol=0)
    # the case: 2π + 0.1 with limits ±0.5 is the allowed 0.1, not the limit 0.5
    assert rotation2d.clamp_angle(2 * np.pi + 0.1, -0.5, 0.5) == pytest.approx(0.1)
    assert _scalar.clamp_angle(2 * np.pi + 0.1, -0.5, 0.5) == pytest.approx(0.1)
    # outside the range, the nearer limit modulo a turn: 3.0 is 2.5 past 0.5 and 2.78
    # short of -0.5 (as 3.0 - 2π), so it goes to 0.5
    assert rotation2d.clamp_angle(3.0, -0.5, 0.5) == pytest.approx(0.5)
    assert rotation2d.clamp_angle(-3.0, -0.5, 0.5) == pytest.approx(-0.5)
    assert rotation2d.clamp_angle(9.0, -4.0, 4.0) == 9.0      # a full turn allowed


def test_quaternion_matrix_of_a_non_unit_quaternion_uses_the_kernel_form():
    q = np.array([2.0, 0.0, 0.0, 0.0])   # not unit: 1 - 2(y² + z²) keeps the diagonal at 1
    np.testing.assert_allclose(quaternion.to_matrix(q), np.eye(3), atol=1e-15)


def test_decompose_against_scipy_with_reflections_zero_scales_and_batch_shapes():
    """3D decompose: translation as given, |scale| as the columns' lengths with the sign of
    the determinant on the last factor, the rotation (w >= 0) as SciPy's of the columns
    scaled to unit length; a zero scale leaves its column as it is; batch shapes kept."""
    rng = np.random.default_rng(5)
    s = rng.uniform(0.2, 3.0, (200, 3)) * rng.choice([-1.0, 1.0], (200, 3))
    m = transform.compose(rng.normal(size=(200, 3)), Q, s)
    t2, q2, s2 = transform.decompose(m)
    np.testing.assert_allclose(t2, m[:, :3, 3], rtol=0, atol=0)
    lengths = np.linalg.norm(m[:, :3, :3], axis=1)
    flip = np.linalg.det(m[:, :3, :3]) < 0
    np.testing.assert_allclose(np.abs(s2), lengths, rtol=1e-15)
    assert np.array_equal(s2[:, 2] < 0, flip) and (s2[:, :2] > 0).all()
    expected = wxyz(Rotation.from_matrix(m[:, :3, :3] / s2[:, None, :]))
    expected *= np.where(expected[:, :1] < 0, -1.0, 1.0)
    np.testing.assert_allclose(q2, expected, atol=1e-12)
    assert (q2[:, 0] >= 0).all()
    flat = np.diag([2.0, 0.0, 1.0, 1.0])           # a zero scale: no NaN, nothing divided
    t3, q3, s3 = transform.decompose(flat)
    assert s3.tolist() == [2.0, 0.0, 1.0] and np.isfinite(q3).all() and t3.shape == (3,)
    grid = transform.decompose(m[:12].reshape(3, 4, 4, 4))
    assert [a.shape for a in grid] == [(3, 4, 3), (3, 4, 4), (3, 4, 3)]
    np.testing.assert_array_equal(grid[1].reshape(12, 4), q2[:12])


def test_from_matrix_turns_every_quaternion_to_w_at_least_zero():
    """Half turns (w = 0 up to rounding, where every branch but w's is taken) and random
    rotations: SciPy's quaternion up to sign, with w >= 0, for batches and single ones."""
    axes = np.random.default_rng(8).normal(size=(60, 3))
    half = Rotation.from_rotvec(np.pi * axes / np.linalg.norm(axes, axis=1)[:, None])
    for rot in (half, R):
        q = quaternion.from_matrix(rot.as_matrix())
        assert (q[:, 0] >= 0).all()
        np.testing.assert_allclose(np.abs(np.sum(q * wxyz(rot), axis=1)), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    one = quaternion.from_matrix(R[0].as_matrix())
    assert one.shape == (4,) and np.array_equal(one, quaternion.from_matrix(
        R.as_matrix())[0])
