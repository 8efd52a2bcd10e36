"""The BVH reader's fast paths against the plain ones and against independent evaluations.

The Numba path writes each joint's rotation keys where its Track keeps them, normalises and
sign-aligns them in the same pass; NumPy converts with :mod:`bones.math.euler` and aligns
with ``unit_aligned``; SciPy's ``Rotation.from_euler`` is the independent reference. The
exact degree reduction of ``sincos_degrees`` is checked against ``math.sin`` of the angle
reduced modulo 360 degrees first (``math.fmod`` is exact).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from numba import njit
from scipy.spatial.transform import Rotation

import bones
from bones.anim import Clip, Track
from bones.anim.track import UNIT_SLACK
from bones.io.bvh import channels as bvh_channels
from bones.io.bvh import document as bvh
from bones.math import _scalar

from conftest import data_file

FILES = ["01_01.bvh", "Boxing_Toes.bvh", "test_mocapbank.bvh", "test_freebvh.bvh"]


def _document(name: str) -> bvh.BvhDocument:
    path = data_file("bvh", name)
    with warnings.catch_warnings():  # Boxing_Toes has a row more than it declares
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bvh.read_document(path)


def _loaded_clip(name: str) -> Clip:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return next(iter(bones.load(data_file("bvh", name)).clips.values()))


def _same_rotation(a: np.ndarray, b: np.ndarray, atol: float) -> None:
    """Quaternions (..., 4) equal up to sign, key by key."""
    off = np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))
    assert off.max(initial=0.0) <= atol, off.max()


@pytest.mark.parametrize("name", FILES)
def test_kernel_and_numpy_rotation_tracks_agree_on_every_real_file(name):
    doc = _document(name)
    joints, keys, aligned = bvh_channels.rotation_tracks(doc.channels, doc.values, kernel=True)
    joints_np, keys_np, aligned_np = bvh_channels.rotation_tracks(doc.channels, doc.values,
                                                                  kernel=False)
    np.testing.assert_array_equal(joints, joints_np)
    np.testing.assert_allclose(keys, keys_np, rtol=0, atol=1e-12)
    np.testing.assert_allclose(aligned, aligned_np, rtol=0, atol=1e-12)
    assert not keys.flags.writeable and not aligned.flags.writeable
    # Unit, and each aligned key within 90 degrees of the one before.
    assert np.abs(np.linalg.norm(keys, axis=-1) - 1.0).max() <= UNIT_SLACK
    assert (np.einsum("rfk,rfk->rf", aligned[:, 1:], aligned[:, :-1]) >= 0).all()


@pytest.mark.parametrize("name", FILES)
def test_kernel_rotations_match_scipy_on_every_real_file(name):
    doc = _document(name)
    joints, keys, _ = bvh_channels.rotation_tracks(doc.channels, doc.values, kernel=True)
    starts = np.cumsum([0, *(len(c) for c in doc.channels)])
    for r, j in enumerate(joints.tolist()):
        turns = [(starts[j] + k, c[0].upper()) for k, c in enumerate(doc.channels[j])
                 if c.lower().endswith("rotation")]
        order = "".join(axis for _, axis in turns)   # upper case: intrinsic, as BVH means
        angles = doc.values[:, [col for col, _ in turns]]
        expected = Rotation.from_euler(order, angles, degrees=True).as_quat(scalar_first=True)
        _same_rotation(keys[r], expected, 1e-12)


@pytest.mark.parametrize("name", FILES)
def test_loaded_clip_equals_the_clip_of_plain_tracks(name):
    """bones.load's clip (tracks from_checked, keys from the kernel) against a clip built
    through the Track constructor from the NumPy conversion of the same numbers."""
    doc = _document(name)
    clip = _loaded_clip(name)
    rot_joints, rotations = bvh_channels.rotation_keys(doc.channels, doc.values, kernel=False)
    pos_joints, positions = bvh_channels.translation_keys(doc.skeleton, doc.channels,
                                                          doc.values)
    names = doc.skeleton.names
    plain = [Track(names[j], "rotation", doc.times, rotations[:, r])
             for r, j in enumerate(rot_joints)]
    plain += [Track(names[j], "translation", doc.times, positions[r])
              for r, j in enumerate(pos_joints)]
    expected = {(t.bone, t.channel): t for t in Clip("plain", doc.skeleton, plain).tracks}
    assert len(clip.tracks) == len(expected)
    for track in clip.tracks:
        want = expected[(track.bone, track.channel)]
        np.testing.assert_array_equal(track.times, want.times)
        np.testing.assert_allclose(track.values, want.values, rtol=0, atol=1e-12)
        np.testing.assert_allclose(track.eval_values, want.eval_values, rtol=0, atol=1e-12)
        assert track.interpolation == want.interpolation
    times = np.linspace(0, clip.duration, 97)
    got, want = clip.sample(times), Clip("plain", doc.skeleton, plain).sample(times)
    np.testing.assert_allclose(got.translation, want.translation, rtol=0, atol=1e-9)
    _same_rotation(got.rotation, want.rotation, 1e-12)


@njit(cache=False)
def _sincos_many(degrees, exact):
    out = np.empty((degrees.shape[0], 2))
    for i in range(degrees.shape[0]):
        if exact:
            out[i, 0], out[i, 1] = _scalar.sincos_degrees_reduced(degrees[i])
        else:
            out[i, 0], out[i, 1] = _scalar.sincos_degrees(degrees[i])
    return out


def _reference(deg: float) -> tuple[float, float]:
    t = math.radians(math.fmod(deg, 360.0))
    return math.sin(t), math.cos(t)


def test_sincos_degrees_is_exact_on_quarter_turns_and_close_everywhere():
    quarters = np.arange(-40, 41) * 90.0
    out = _sincos_many(quarters, False)
    expected = np.array([[[0, 1], [1, 0], [0, -1], [-1, 0]][int(k) % 4] for k in
                         np.arange(-40, 41)], dtype=np.float64)
    np.testing.assert_array_equal(out, expected)
    rng = np.random.default_rng(7)
    degrees = np.concatenate([rng.uniform(-720, 720, 4000), rng.uniform(-1e6, 1e6, 1000),
                              rng.uniform(-1e14, 1e14, 1000), [44.99999999, 45.0, 45.000001,
                                                               -45.0, 135.0, 1e15, -3e17]])
    out = _sincos_many(degrees, False)
    reference = np.array([_reference(d) for d in degrees])
    np.testing.assert_allclose(out, reference, rtol=0, atol=2e-15)
    below = np.abs(degrees) < _scalar.SINCOS_DEGREES_MAX
    np.testing.assert_array_equal(_sincos_many(degrees[below], True), out[below])


@given(st.lists(st.floats(-1e5, 1e5), min_size=3, max_size=60),
       st.sampled_from(["ZXY", "XYZ", "YZX", "ZYX", "ZY", "X"]))
@example([180.0, 0.0, -1.4072874115745956e-266, 0.0], "ZY")
def test_kernel_and_numpy_agree_on_any_angles(angles, order):
    frames = len(angles) // len(order)
    if frames == 0:
        return
    values = np.array(angles[: frames * len(order)]).reshape(frames, len(order))
    channels = (tuple(f"{a}rotation" for a in order),)
    _, keys, aligned = bvh_channels.rotation_tracks(channels, values, kernel=True)
    _, keys_np, aligned_np = bvh_channels.rotation_tracks(channels, values, kernel=False)
    np.testing.assert_allclose(keys, keys_np, rtol=0, atol=1e-12)
    # Each aligned key is its key or its negation, within 90 degrees of the one before;
    # where two keys stand at 90 degrees to rounding (180 then 0 degrees about an axis),
    # either side may be taken, so the paths agree key for key only away from such edges.
    dots = np.einsum("rfk,rfk->rf", keys[:, 1:], keys[:, :-1])
    for a in (aligned, aligned_np):
        signs = np.einsum("rfk,rfk->rf", a, keys)
        np.testing.assert_allclose(np.abs(signs), 1.0, rtol=0, atol=1e-12)
        assert (np.einsum("rfk,rfk->rf", a[:, 1:], a[:, :-1]) >= -1e-12).all()
    if (np.abs(dots) > 1e-9).all():
        np.testing.assert_allclose(aligned, aligned_np, rtol=0, atol=1e-12)


def test_huge_angles_give_unit_quaternions_of_the_exactly_reduced_angle():
    values = np.array([[1e16 + 90.0 * 4, 3e20, -7.5e15], [720.0, 45.0, 1e300]])
    channels = (("Zrotation", "Xrotation", "Yrotation"),)
    _, keys, _ = bvh_channels.rotation_tracks(channels, values, kernel=True)
    expected = Rotation.from_euler(
        "ZXY", [[math.fmod(v, 720.0) for v in row] for row in values.tolist()],
        degrees=True).as_quat(scalar_first=True)
    _same_rotation(keys[0], expected, 1e-12)


def test_offsets_next_to_the_largest_double_survive_a_round_trip():
    text = ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 1.7976931345e+308\nCHANNELS 1 Xrotation\n}\n"
            "MOTION\nFrames: 1\nFrame Time: 0.1\n1.79769313e308\n")
    doc = bvh.parse(text.encode(), "big.bvh")
    again = bvh.parse(bvh.format_document(doc).encode(), "again.bvh")
    assert again.skeleton.rest_translation[0, 2] == 1.7976931345e308
    assert again.values[0, 0] == 1.79769313e308


@pytest.mark.parametrize("shape", [(3, 5), (40, 2752, 4), (0, 4), (300_000,)])
def test_prefaulted_buffers_are_plain_writable_arrays_of_their_own(shape):
    from bones.io.buffers import filled_soon

    a, b = filled_soon(shape), filled_soon(shape)
    assert a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous
    assert a.flags.writeable and not np.shares_memory(a, b)
    a[...] = 1.5
    b[...] = -2.0
    assert (a == 1.5).all() and (b == -2.0).all()
    view = a.reshape(-1)[1:]
    del a
    assert (view == 1.5).all()   # the memory lives as long as a view of it


def test_prefaulted_buffers_take_no_page_faults_when_written():
    """Where the platform maps a large buffer with its pages present (MAP_POPULATE), writing
    it takes no page faults (a plain fresh array of the same size takes one per page, per
    folio where the kernel maps several pages a fault, or at least one per 2 MiB huge page:
    32 for 64 MiB)."""
    resource = pytest.importorskip("resource")
    from bones.io import buffers

    if not buffers._POPULATE:
        pytest.skip("no MAP_POPULATE on this platform")

    def faults_writing(make) -> int:
        a = make(((64 << 20) // 8,))
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        a[::512] = 1.0   # one write per page
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

    plain = faults_writing(np.empty)
    assert plain >= 32   # the measurement sees faults where there are some
    assert faults_writing(buffers.filled_soon) <= plain // 16


def test_a_large_buffer_is_reused_only_once_no_view_of_it_lives(monkeypatch):
    from bones.io import buffers

    if not buffers._POPULATE:
        pytest.skip("no MAP_POPULATE on this platform")
    monkeypatch.setattr(buffers, "_pool", [])   # this test's own kept mappings
    size = buffers.PREFAULT_MIN_BYTES // 8 + 1000
    a, b = buffers.filled_soon((size,)), buffers.filled_soon((size,))
    first = a.ctypes.data
    view = a[5:].reshape(-1)
    del a
    c = buffers.filled_soon((size,))
    assert not np.shares_memory(c, view) and not np.shares_memory(c, b)
    view[...] = 3.0
    c[...] = -1.0
    assert (view == 3.0).all()
    del view
    d = buffers.filled_soon((size - 500,))   # about the size of a gone array: its memory
    assert d.ctypes.data == first
    assert not np.shares_memory(d, b) and not np.shares_memory(d, c)


def test_kept_buffers_stay_within_their_cap(monkeypatch):
    from bones.io import buffers

    if not buffers._POPULATE:
        pytest.skip("no MAP_POPULATE on this platform")
    monkeypatch.setattr(buffers, "_pool", [])
    quarter = buffers.POOL_MAX_BYTES // 4 // 8
    arrays = [buffers.filled_soon((quarter,)) for _ in range(6)]
    arrays += [buffers.filled_soon((quarter * 2,))]   # larger than a quarter: not kept
    assert sum(len(m) for m in buffers._pool) <= buffers.POOL_MAX_BYTES
    assert all(not np.shares_memory(x, y) for i, x in enumerate(arrays) for y in arrays[i + 1:])
    del arrays
    again = [buffers.filled_soon((quarter,)) for _ in range(4)]   # the kept ones, reused
    kept = {np.frombuffer(m, np.uint8).ctypes.data for m in buffers._pool}
    assert len(kept) == 4 and {x.ctypes.data for x in again} == kept
