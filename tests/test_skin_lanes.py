"""The 8-lane vector intrinsics of the LBS kernel (bones.skin._lanes) against NumPy: a
blend of two bones' transposed matrices applied to a point, in float32 and float64, and
the layouts they refuse."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from bones.skin import _lanes as lanes


@njit
def _blend_two(m, b, c, wb, wc, x, y, z):
    low = lanes.muladd(lanes.splat(wb), lanes.load(m, b, 0),
                       lanes.mul(lanes.splat(wc), lanes.load(m, c, 0)))
    high = lanes.muladd(lanes.splat(wb), lanes.load(m, b, 1),
                        lanes.mul(lanes.splat(wc), lanes.load(m, c, 1)))
    return lanes.affine(low, high, x, y, z)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_blend_of_two_matrices_times_a_point(dtype):
    rng = np.random.default_rng(3)
    mats = rng.normal(size=(5, 4, 4))                     # any 4x4, last row included
    m = np.ascontiguousarray(np.swapaxes(mats, -1, -2).reshape(5, 16), dtype=dtype)
    point = rng.normal(size=3)
    for b, c, wb, wc in ((1, 3, 0.25, 0.75), (4, 0, -1.5, 2.0), (2, 2, 0.5, 0.5)):
        want = (wb * mats[b] + wc * mats[c]) @ np.append(point, 1.0)
        got = _blend_two(m, np.uint8(b), c, dtype(wb), dtype(wc), *point.astype(dtype))
        assert isinstance(got[0], (float, np.floating))
        tol = 1e-5 if dtype == np.float32 else 1e-12
        np.testing.assert_allclose(got, want, atol=tol * np.abs(want).max(), rtol=0)


def test_load_refuses_arrays_whose_rows_are_not_contiguous():
    @njit
    def first_lane(m):
        return lanes.affine(lanes.load(m, 0, 0), lanes.load(m, 0, 1), 1.0, 0.0, 0.0)[0]

    strided = np.zeros((4, 32), dtype=np.float32)[:, ::2]
    with pytest.raises(TypingError, match="C-contiguous 2D float array"):
        first_lane(strided)
    with pytest.raises(TypingError, match="C-contiguous 2D float array"):
        first_lane(np.zeros((4, 16), dtype=np.int32))
    assert first_lane(np.arange(32, dtype=np.float32).reshape(2, 16)) == 0.0 + 12.0
