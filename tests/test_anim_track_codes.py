"""The segment codes that linear tracks share: one long track must not keep its size alive
in the array every later track is a view of."""

from __future__ import annotations

import numpy as np

from bones.anim import curves, track
from bones.anim.track import Track


def _linear(keys: int) -> Track:
    times = np.arange(keys, dtype=np.float64)
    values = np.zeros((keys, 3))
    times.setflags(write=False)
    values.setflags(write=False)
    return Track.from_checked(0, "translation", times, values)


def test_a_long_track_gets_its_own_codes_and_the_shared_ones_stay_small():
    short = _linear(10)
    long = _linear(3_000_000)
    assert long.codes.shape == (2_999_999,) and np.all(long.codes == curves.LINEAR)
    assert not long.codes.flags.writeable
    assert track._LINEAR_CODES.nbytes < long.codes.nbytes // 10
    assert not np.shares_memory(long.codes, track._LINEAR_CODES)
    # Short tracks still share one array, whatever came before.
    again = _linear(10)
    assert np.shares_memory(again.codes, track._LINEAR_CODES)
    assert np.array_equal(short.codes, again.codes)
    assert np.all(again.codes == curves.LINEAR) and again.interpolation == ("linear",) * 9
