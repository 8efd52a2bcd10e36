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
    b, c = 16 * np.intp(b), 16 * np.intp(c)
    low = lanes.muladd(lanes.splat(wb), lanes.load(m, b),
                       lanes.mul(lanes.splat(wc), lanes.load(m, c)))
    high = lanes.muladd(lanes.splat(wb), lanes.load(m, b + 8),
                        lanes.mul(lanes.splat(wc), lanes.load(m, c + 8)))
    return lanes.affine(low, high, x, y, z)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_blend_of_two_matrices_times_a_point(dtype):
    rng = np.random.default_rng(3)
    mats = rng.normal(size=(5, 4, 4))                     # any 4x4, last row included
    m = np.ascontiguousarray(np.swapaxes(mats, -1, -2).reshape(-1), dtype=dtype)
    point = rng.normal(size=3)
    for b, c, wb, wc in ((1, 3, 0.25, 0.75), (4, 0, -1.5, 2.0), (2, 2, 0.5, 0.5)):
        want = (wb * mats[b] + wc * mats[c]) @ np.append(point, 1.0)
        got = _blend_two(m, np.uint8(b), c, dtype(wb), dtype(wc), *point.astype(dtype))
        assert isinstance(got[0], (float, np.floating))
        tol = 1e-5 if dtype == np.float32 else 1e-12
        np.testing.assert_allclose(got, want, atol=tol * np.abs(want).max(), rtol=0)


def test_unpack_gives_the_lanes_loaded_from_any_start():
    @njit
    def lanes_from(a, start):
        return lanes.unpack(lanes.muladd(lanes.splat(a[0]), lanes.load(a, start),
                                         lanes.splat(a[1])))

    a = np.arange(20, dtype=np.float64) + 1.0
    assert lanes_from(a, 3) == tuple(1.0 * a[3:11] + 2.0)
    assert lanes_from(a.astype(np.float32), 12) == tuple(np.float32(a[12:20] + 2.0))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_unit_scale_stored_back_is_one_over_the_square_root_and_zero_for_zero(dtype):
    @njit
    def scale_in_place(a, start):
        lanes.store(a, start, lanes.unit_scale(lanes.load(a, start)))

    a = np.array([4.0, 0.0, 1e-6, 2.0, 9.0, 0.25, 1e6, 0.0, 16.0, 7.0], dtype=dtype)
    want = a.astype(np.float64)
    want[1:9] = np.where(want[1:9] > 0, 1.0 / np.sqrt(np.where(want[1:9] > 0, want[1:9], 1.0)),
                         0.0)
    scale_in_place(a, 1)
    tol = 1e-6 if dtype == np.float32 else 1e-14
    np.testing.assert_allclose(a, want, rtol=tol, atol=0)      # a[0] and a[9] untouched


def test_store_refuses_read_only_arrays_and_other_dtypes():
    @njit
    def put(a, b):
        lanes.store(a, 0, lanes.load(b, 0))

    b = np.ones(8, dtype=np.float64)
    with pytest.raises(TypingError, match=r"lanes\.store needs"):
        put(np.zeros(8, dtype=np.float32), b)
    read_only = np.zeros(8)
    read_only.setflags(write=False)
    with pytest.raises(TypingError, match=r"lanes\.store needs"):
        put(read_only, b)
    out = np.zeros(8)
    put(out, b + 1.5)
    assert np.all(out == 2.5)


def test_load_refuses_arrays_that_are_not_contiguous_1d_floats():
    @njit
    def first_lane(m):
        return lanes.affine(lanes.load(m, 0), lanes.load(m, 8), 1.0, 0.0, 0.0)[0]

    with pytest.raises(TypingError, match="C-contiguous 1D float array"):
        first_lane(np.zeros(32, dtype=np.float32)[::2])
    with pytest.raises(TypingError, match="C-contiguous 1D float array"):
        first_lane(np.zeros(16, dtype=np.int32))
    with pytest.raises(TypingError, match="C-contiguous 1D float array"):
        first_lane(np.zeros((2, 16), dtype=np.float32))
    assert first_lane(np.arange(16, dtype=np.float32)) == 0.0 + 12.0
