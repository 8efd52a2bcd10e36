"""Clip sampling: wrap modes, reverse play, batches, time-based sampling and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bones
from bones.anim import Clip, Event, Track, local_time
from bones.samples import human_skeleton


@pytest.fixture(scope="module")
def skel() -> bones.Skeleton:
    return human_skeleton()


def ramp(skel, wrap="clamp", **kw) -> Clip:
    # LArm angle 0 -> 2 rad over 2 s, then holds; the clip lasts 2 s.
    return Clip("ramp", skel, [Track("LArm", "angle", [0.0, 2.0], [0.0, 2.0])], wrap=wrap, **kw)


def arm(pose) -> np.ndarray:
    return pose.rotation[..., 5]


def test_sampled_poses_own_writable_c_contiguous_arrays(skel):
    clip = ramp(skel)
    a, b = clip.sample([0.5, 1.0]), clip.sample([0.5, 1.0])
    for field in ("translation", "rotation", "scale", "length"):
        arr = getattr(a, field)
        assert arr.flags.c_contiguous and arr.flags.writeable and arr.dtype == np.float64
    a.rotation[:] = 9.0
    a.translation[:] = 9.0
    assert arm(b).tolist() == [0.5, 1.0] and np.all(a.length == skel.rest_length)
    assert a.copy().allclose(a, atol=0)


def test_tutorial_example_turns_1_5_degrees_per_frame_at_12_fps(skel):
    # The seed's worked example: 0° at t=0 to 180° at t=10 s, drawn at 12 fps.
    clip = Clip("ex", skel, [Track("LArm", "angle", [0, 10], [0.0, math.pi])])
    frames = np.arange(121) / 12.0
    deg = np.degrees(arm(clip.sample(frames)))
    np.testing.assert_allclose(np.diff(deg), 1.5, atol=1e-9)
    assert deg[0] == 0.0 and deg[-1] == pytest.approx(180.0, abs=1e-12)


def test_50_and_100_fps_agree_exactly_where_they_share_times(skel):
    clip = Clip("c", skel, [Track("LArm", "angle", [0, .3, 1.1, 2], [0, 1, -.5, .2], "smooth"),
                            Track("Root", "translation", [0, 2], [[0, 0], [5, 1]], "sine_in")])
    at50 = clip.sample(np.arange(101) / 50.0)
    at100 = clip.sample(np.arange(201) / 100.0)
    np.testing.assert_array_equal(at50.rotation, at100.rotation[::2])
    np.testing.assert_array_equal(at50.translation, at100.translation[::2])


def test_batched_times_give_batched_poses_equal_to_single_samples(skel):
    clip = ramp(skel)
    times = np.array([[0.1, 0.7, 1.9], [2.5, 0.0, 1.0]])
    p = clip.sample(times)
    assert p.shape == (2, 3) and p.rotation.shape == (2, 3, skel.n_bones)
    for idx in np.ndindex(times.shape):
        assert clip.sample(float(times[idx])).allclose(p[idx], atol=0)
    assert clip.sample(0.5).shape == ()


@pytest.mark.parametrize("t, clamp, loop, ping", [
    (-0.5, 0.0, 1.5, 0.5),
    (0.0, 0.0, 0.0, 0.0),
    (1.999, 1.999, 1.999, 1.999),
    (2.0, 2.0, 0.0, 2.0),
    (2.5, 2.0, 0.5, 1.5),
    (4.0, 2.0, 0.0, 0.0),
    (5.25, 2.0, 1.25, 1.25),
    (7.0, 2.0, 1.0, 1.0),
])
def test_wrap_modes_at_and_across_the_boundaries(skel, t, clamp, loop, ping):
    clip = ramp(skel)
    for mode, want in (("clamp", clamp), ("loop", loop), ("pingpong", ping)):
        assert arm(clip.sample(t, wrap=mode)) == pytest.approx(want, abs=1e-12), mode
        assert float(local_time(t, 2.0, mode)) == pytest.approx(want, abs=1e-12)


def test_loop_is_continuous_across_the_seam_for_a_closed_cycle(skel):
    clip = Clip("cyc", skel, [Track("LArm", "angle", [0, 1, 2], [0.0, 1.0, 0.0])], wrap="loop")
    eps = 1e-7
    before, after = arm(clip.sample([2.0 - eps, 2.0 + eps]))
    assert abs(before - after) < 3 * eps


def test_reverse_plays_backwards(skel):
    clip = ramp(skel)
    times = np.linspace(0, 2, 9)
    np.testing.assert_allclose(arm(clip.sample(times, reverse=True)), 2.0 - times, atol=1e-12)
    assert arm(clip.sample(0.5, wrap="loop", reverse=True)) == pytest.approx(1.5)


def test_default_wrap_is_the_clips_and_duration_can_extend_past_keys(skel):
    clip = ramp(skel, wrap="loop", duration=4.0)
    assert clip.duration == 4.0
    assert arm(clip.sample(3.0)) == pytest.approx(2.0)   # holds after the last key
    assert arm(clip.sample(4.5)) == pytest.approx(0.5)   # loops over 4 s
    assert clip.key_count == 2 and clip.animated_bones == ("LArm",)


def test_single_key_tracks_are_constant_and_the_clip_has_zero_duration(skel):
    clip = Clip("pose", skel, [Track("Head", "angle", [0.0], [0.3])])
    assert clip.duration == 0.0
    for mode in ("clamp", "loop", "pingpong"):
        assert clip.sample(5.0, wrap=mode).rotation[3] == 0.3


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, words", [
    (dict(times=[0, 2, 1], values=[0, 1, 2]), ["LArm", "angle", "key 2", "time order"]),
    (dict(times=[0, 1, 1], values=[0, 1, 2]), ["LArm", "angle", "key 2", "duplicates"]),
    (dict(times=[0, 1], values=[0, np.nan]), ["LArm", "angle", "key 1", "not finite"]),
    (dict(times=[0, np.nan], values=[0, 1]), ["LArm", "angle", "key 1", "finite"]),
    (dict(times=[-1, 0], values=[0, 1]), ["key 0", ">= 0"]),
    (dict(times=[0, 1], values=[0, 1], interpolation="wobble"), ["LArm", "angle", "wobble",
                                                                  "linear"]),
    (dict(times=[0, 1, 2], values=[0, 1, 2], interpolation=["linear", "zigzag"]),
     ["key 1", "zigzag"]),
    (dict(times=[0, 1], values=[0, 1], interpolation="bezier"), ["key 0", "control points"]),
    (dict(times=[0, 1], values=[0, 1], interpolation="bezier", bezier=[1.5, 0, 0.5, 1]),
     ["key 0", "cx1"]),
    (dict(times=[0, 1], values=[0, 1], interpolation="hermite"), ["key 0", "tangents"]),
    (dict(times=[0, 1], values=[0, 1, 2]), ["shape (2, C)"]),
])
def test_bad_tracks_name_bone_channel_and_key(kwargs, words):
    with pytest.raises(ValueError) as err:
        Track("LArm", "angle", **kwargs)
    for w in words:
        assert w in str(err.value)


def test_bad_tracks_in_a_clip(skel):
    with pytest.raises(ValueError, match=r"'Tail'.*'angle'.*no such bone"):
        Clip("c", skel, [Track("Tail", "angle", [0, 1], [0, 1])])
    with pytest.raises(ValueError, match="channel 'wiggle'"):
        Track("LArm", "wiggle", [0], [0])
    with pytest.raises(ValueError, match=r"'rotation'.*does not exist in 2D"):
        Clip("c", skel, [Track("LArm", "rotation", [0], [[1, 0, 0, 0]])])
    with pytest.raises(ValueError, match=r"'translation'.*2 component"):
        Clip("c", skel, [Track("LArm", "translation", [0], [[1, 2, 3]])])
    with pytest.raises(ValueError, match="same component"):
        Clip("c", skel, [Track("LArm", "x", [0], [1]), Track("LArm", "translation", [0],
                                                             [[1, 2]])])
    with pytest.raises(ValueError, match="zero quaternion"):
        Track("a", "rotation", [0, 1], [[1, 0, 0, 0], [0, 0, 0, 0]])
    with pytest.raises(ValueError, match="duration"):
        ramp(skel, duration=1.0)
    with pytest.raises(ValueError, match="wrap mode 'bounce'"):
        ramp(skel).sample(1.0, wrap="bounce")
    with pytest.raises(ValueError, match="finite"):
        ramp(skel).sample([0.0, np.inf])


def test_events_must_be_in_time_order_within_the_clip(skel):
    with pytest.raises(ValueError, match=r"event 1 \('b'\).*comes before"):
        ramp(skel, events=[(1.0, "a"), (0.5, "b")])
    with pytest.raises(ValueError, match=r"event 0 \('late'\).*\[0, 2.0\]"):
        ramp(skel, events=[Event(3.0, "late")])
    assert ramp(skel, events=[(0.5, "a", 7)]).events == (Event(0.5, "a", 7),)
    with pytest.raises(ValueError, match=r"event 1: an Event or a \(time, name"):
        ramp(skel, events=[(0.5, "a"), (1.0,)])


def test_track_arrays_are_read_only_and_nothing_is_reordered(skel):
    t = Track("LArm", "angle", [0.0, 1.0], [0.0, 1.0])
    with pytest.raises(ValueError):
        t.times[0] = 5.0
    assert t.interpolation == ("linear",)


# ----------------------------------------------------------------------------- properties
EASES = ["step", "linear", "sine_in", "sine_out", "sine_in_out", "expo_in", "expo_out",
         "expo_in_out", "smooth"]


@settings(max_examples=40)
@given(st.lists(st.floats(0.01, 2.0), min_size=1, max_size=8),
       st.lists(st.floats(-10, 10), min_size=9, max_size=9),
       st.lists(st.sampled_from(EASES), min_size=8, max_size=8))
def test_keys_are_hit_exactly_and_eases_stay_within_their_segment(gaps, values, names):
    skel = bones.Skeleton(["a"], [-1])
    times = np.concatenate([[0.0], np.cumsum(gaps)])
    vals = np.array(values[: len(times)])
    track = Track("a", "x", times, vals, names[: len(times) - 1])
    clip = Clip("c", skel, [track])
    np.testing.assert_allclose(clip.sample(times).translation[:, 0, 0], vals, atol=1e-9)
    for k, name in enumerate(track.interpolation):
        if name == "smooth":
            continue
        inner = times[k] + (times[k + 1] - times[k]) * np.linspace(0, 1, 9)[1:-1]
        got = clip.sample(inner).translation[:, 0, 0]
        lo, hi = sorted(vals[k: k + 2])
        assert np.all((got >= lo - 1e-12) & (got <= hi + 1e-12))
