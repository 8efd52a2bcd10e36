"""Euler angles in all six orders, intrinsic and extrinsic, checked against SciPy's Rotation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from bones.math import euler, quaternion


def _same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-12) -> bool:
    return bool(np.allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=atol))


@pytest.fixture(scope="module")
def angles() -> np.ndarray:
    rng = np.random.default_rng(7)
    a = rng.uniform(-np.pi, np.pi, (4, 50, 3))
    a[..., 1] *= 0.49  # middle angle inside (-pi/2, pi/2): the canonical range
    return a


@pytest.mark.parametrize("order", euler.ORDERS)
@pytest.mark.parametrize("intrinsic", [True, False])
def test_from_euler_matches_scipy(order, intrinsic, angles):
    spelled = order if intrinsic else order.lower()
    ref = Rotation.from_euler(spelled, angles.reshape(-1, 3)).as_quat(scalar_first=True)
    q = euler.from_euler(angles, order, intrinsic=intrinsic)
    assert q.shape == (4, 50, 4)
    assert _same_rotation(q.reshape(-1, 4), ref)


@pytest.mark.parametrize("order", euler.ORDERS)
@pytest.mark.parametrize("intrinsic", [True, False])
def test_to_euler_matches_scipy_and_inverts(order, intrinsic, angles):
    spelled = order if intrinsic else order.lower()
    q = Rotation.from_euler(spelled, angles.reshape(-1, 3)).as_quat(scalar_first=True)
    back = euler.to_euler(q, order, intrinsic=intrinsic)
    np.testing.assert_allclose(back, angles.reshape(-1, 3), atol=1e-10)
    ref = Rotation.from_quat(q, scalar_first=True).as_euler(spelled)
    np.testing.assert_allclose(back, ref, atol=1e-10)


def test_intrinsic_order_is_the_matrix_product_written_out():
    a, b, c = 0.3, -0.7, 1.1
    def rx(t): return np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    def ry(t): return np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
    def rz(t): return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
    m = quaternion.to_matrix(euler.from_euler([a, b, c], "ZYX"))
    np.testing.assert_allclose(m, rz(a) @ ry(b) @ rx(c), atol=1e-14)
    m = quaternion.to_matrix(euler.from_euler([a, b, c], "ZYX", intrinsic=False))
    np.testing.assert_allclose(m, rx(c) @ ry(b) @ rz(a), atol=1e-14)
    m = quaternion.to_matrix(euler.from_euler(np.rad2deg([a, b, c]), "YXZ", degrees=True))
    np.testing.assert_allclose(m, ry(a) @ rx(b) @ rz(c), atol=1e-14)


@pytest.mark.parametrize("order", euler.ORDERS)
def test_gimbal_lock_still_gives_the_same_rotation(order):
    a = np.array([[0.3, np.pi / 2, 0.2], [-1.0, -np.pi / 2, 0.4]])
    q = euler.from_euler(a, order)
    back = euler.to_euler(q, order)
    assert np.all(back[:, 2] == 0.0)
    assert _same_rotation(euler.from_euler(back, order), q)


def test_axis_sequence_of_any_length():
    q = euler.from_axis_sequence([2, 0, 2], [0.1, 0.2, 0.3])
    ref = Rotation.from_euler("ZXZ", [0.1, 0.2, 0.3]).as_quat(scalar_first=True)
    assert _same_rotation(q, ref)


def test_bad_arguments_say_what_is_wrong():
    with pytest.raises(ValueError, match="order"):
        euler.from_euler([0, 0, 0], "XXY")
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        euler.from_euler([0, 0], "XYZ")
    with pytest.raises(ValueError, match="axis"):
        euler.from_axis_sequence([3], [0.0])


@given(arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(lambda q: np.linalg.norm(q) > 0.1),
       st.sampled_from(euler.ORDERS), st.booleans())
def test_round_trip_of_any_rotation(q, order, intrinsic):
    q = q / np.linalg.norm(q)
    back = euler.from_euler(euler.to_euler(q, order, intrinsic=intrinsic), order,
                            intrinsic=intrinsic)
    assert _same_rotation(back, q, atol=1e-9)
