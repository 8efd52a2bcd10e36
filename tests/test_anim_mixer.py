"""The mixer: no drift, crossfades without pops, masks, additive layers, time scales,
pause/seek, queues and events fired once per crossing."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bones
from bones.anim import Clip, Event, Mixer, Track, bone_mask
from bones.math import quaternion as quat
from bones.samples import human_skeleton

FPS = 60.0


@pytest.fixture(scope="module")
def skel() -> bones.Skeleton:
    return human_skeleton()


def cycle(skel, name, period, amp, bones_=("LThigh", "RThigh", "LShin", "RShin", "LArm",
                                            "RArm"), events=()):
    """A looping clip swinging each bone around its setup angle."""
    tracks = []
    times = np.linspace(0, period, 5)
    for k, b in enumerate(bones_):
        rest = skel.rest_rotation[skel.index(b)]
        phase = k * 0.7
        vals = rest + amp * np.sin(2 * np.pi * times / period + phase)
        vals[-1] = vals[0]
        tracks.append(Track(b, "angle", times, vals, "smooth"))
    return Clip(name, skel, tracks, wrap="loop", events=events)


def head_positions(skel, pose):
    return bones.heads(bones.fk(skel, pose))


def test_ten_thousand_small_steps_land_on_sample(skel):
    clip = cycle(skel, "walk", 1.1, 0.5)
    mixer = Mixer(skel, [clip])
    mixer.play("walk")
    for _ in range(10_000):
        mixer.update(0.001)
    entry = mixer.layer(0).current
    assert abs(entry.time - 10.0) < 1e-12
    want = clip.sample(10.0, wrap="loop")
    got = mixer.pose()
    np.testing.assert_allclose(got.rotation, want.rotation, atol=1e-9, rtol=0)


def test_tutorial_style_offsets_drift_but_the_mixer_does_not(skel):
    # The tutorial's boneAnimate adds (Δangle/Δtime) once per frame in float32.
    clip = Clip("ex", skel, [Track("LArm", "angle", [0, 10], [0.0, math.pi])])
    offset, angle = np.float32(math.pi / 12000), np.float32(0.0)
    mixer = Mixer(skel, [clip])
    mixer.play("ex", loop=False)
    for _ in range(12000):
        angle = np.float32(angle + offset)
        mixer.update(1 / 1200)
    assert abs(float(angle) - math.pi) > 1e-5
    assert mixer.pose().rotation[5] == pytest.approx(math.pi, abs=1e-9)


def steps(skel, poses):
    h = np.array([head_positions(skel, p) for p in poses])
    return np.linalg.norm(np.diff(h, axis=0), axis=-1).max(axis=-1)   # per frame, max joint


@pytest.mark.parametrize("curve", ["smooth", "linear"])
def test_crossfade_has_no_pop_at_the_switch(skel, curve):
    walk, run = cycle(skel, "walk", 1.2, 0.4), cycle(skel, "run", 0.7, 0.9)
    switch = 1.0
    frames = np.arange(0, 40) / FPS

    def play(mix):
        m = Mixer(skel, [walk, run])
        m.play("walk")
        m.update(switch)
        out = [m.pose()]
        m.play("run", mix=mix, curve=curve)
        for _ in frames[1:]:
            m.update(1 / FPS)
            out.append(m.pose())
        return out

    mixed, cut = steps(skel, play(0.3)), steps(skel, play(0.0))
    alone_walk = steps(skel, walk.sample(switch + frames, wrap="loop"))
    alone_run = steps(skel, run.sample(frames, wrap="loop"))
    own = np.maximum(alone_walk, alone_run)
    # At the switch no joint moves further in one frame than the clips move it...
    assert mixed[0] <= own[0] * (1.0 if curve == "smooth" else 1.5)
    # ...while a hard cut pops.
    assert cut[0] > 5 * own[0]
    # Over the whole fade the motion per frame stays within the clips' own plus the fade.
    gap = np.abs(head_positions(skel, walk.sample(switch + frames, wrap="loop"))
                 - head_positions(skel, run.sample(frames, wrap="loop"))).max()
    assert np.all(mixed <= own + gap * (1.5 if curve == "smooth" else 1.0) / (0.3 * FPS) + 1e-9)


def test_a_channel_keyed_only_by_the_clip_fading_out_returns_to_setup_without_a_dip(skel):
    a = Clip("a", skel, [Track("LArm", "angle", [0, 1], [2.0, 2.0])], wrap="loop")
    b = Clip("b", skel, [Track("RArm", "angle", [0, 1], [0.0, 0.0])], wrap="loop")
    rest = skel.rest_rotation[5]
    m = Mixer(skel, [a, b])
    m.play("a")
    m.update(0.5)
    m.play("b", mix=0.3, curve="linear")
    values = []
    for _ in range(30):
        m.update(0.02)
        values.append(m.pose().rotation[5])
    alpha = np.minimum(1.0, 0.02 * np.arange(1, 31) / 0.3)
    np.testing.assert_allclose(values, 2.0 + (rest - 2.0) * alpha, atol=1e-12)
    assert np.all(np.diff(values) <= 1e-15)          # monotone: no dip, no overshoot
    assert values[-1] == rest


def test_stopping_a_layer_fades_to_the_layer_below_not_the_setup_pose(skel):
    base = Clip("base", skel, [Track("LArm", "angle", [0, 1], [1.0, 1.0])], wrap="loop")
    wave = Clip("wave", skel, [Track("LArm", "angle", [0, 1], [-1.0, -1.0])], wrap="loop")
    m = Mixer(skel, [base, wave])
    m.play("base")
    m.play("wave", layer=1)
    m.update(0.1)
    assert m.pose().rotation[5] == -1.0
    m.stop(1, mix=0.2)
    got = []
    for _ in range(10):
        m.update(0.02)
        got.append(m.pose().rotation[5])
    assert np.all(np.diff(got) > 0) and got[-1] == 1.0
    assert min(got) >= -1.0


def test_playing_with_a_mix_on_an_idle_layer_fades_in_from_the_layers_below(skel):
    base = Clip("base", skel, [Track("LArm", "angle", [0], [1.0])])
    wave = Clip("wave", skel, [Track("LArm", "angle", [0], [-1.0])])
    m = Mixer(skel, [base, wave])
    m.play("base")
    m.play("wave", layer=1, mix=0.2, curve="linear")
    assert m.pose().rotation[5] == 1.0
    m.update(0.1)
    assert m.pose().rotation[5] == pytest.approx(0.0)
    m.update(0.1)
    assert m.pose().rotation[5] == -1.0


def test_masks_leave_masked_out_bones_untouched(skel):
    walk = cycle(skel, "walk", 1.0, 0.5)
    wave = cycle(skel, "wave", 0.6, 1.2, bones_=("LArm", "LForearm", "LThigh", "Neck"))
    m = Mixer(skel, [walk, wave])
    m.play("walk")
    m.play("wave", layer=1)
    m.set_layer(1, mask=bone_mask(skel, ["LShoulder"]))
    for t in (0.13, 0.5, 0.91):
        m.update(t)
        got = m.pose()
        w, v = walk.sample(m.layer(0).current.time, wrap="loop"), \
            wave.sample(m.layer(1).current.time, wrap="loop")
        inside = list(skel.subtree("LShoulder"))
        outside = [i for i in range(skel.n_bones) if i not in inside]
        np.testing.assert_array_equal(got.rotation[outside], w.rotation[outside])
        np.testing.assert_array_equal(got.rotation[inside], v.rotation[inside])
        np.testing.assert_array_equal(got.translation, w.translation)


def test_layer_weight_and_partial_mask(skel):
    a = Clip("a", skel, [Track("LArm", "angle", [0], [1.0]), Track("Head", "angle", [0], [1.0])])
    m = Mixer(skel, [a])
    m.play(a, layer=2)
    m.set_layer(2, weight=0.5, mask=bone_mask(skel, ["LArm"], subtree=False, weight=0.5))
    p = m.pose()
    rest = skel.rest_rotation
    assert p.rotation[5] == pytest.approx(rest[5] + (1.0 - rest[5]) * 0.25)
    assert p.rotation[3] == rest[3]


def test_additive_layer_adds_its_difference_from_the_setup_pose(skel):
    walk = cycle(skel, "walk", 1.0, 0.5)
    rest_head = skel.rest_rotation[3]
    nod = Clip("nod", skel, [Track("Head", "angle", [0, 1], [rest_head, rest_head + 0.4])])
    m = Mixer(skel, [walk, nod])
    m.play("walk")
    m.play("nod", layer=1, loop=False)
    m.set_layer(1, additive=True, weight=0.5)
    m.update(0.5)
    p, w = m.pose(), walk.sample(0.5, wrap="loop")
    assert p.rotation[3] == pytest.approx(w.rotation[3] + 0.5 * 0.2)
    np.testing.assert_array_equal(np.delete(p.rotation, 3), np.delete(w.rotation, 3))


def test_additive_quaternion_layer_in_3d():
    s = bones.Skeleton(["a", "b"], [-1, 0], dim=3, rest_length=[1.0, 1.0])
    base_q = quat.from_axis_angle([0, 0, 1], 0.5)
    add_q = quat.from_axis_angle([1, 0, 0], 0.8)
    base = Clip("base", s, [Track("b", "rotation", [0], [base_q])])
    nod = Clip("nod", s, [Track("b", "rotation", [0], [add_q])])
    m = Mixer(s, [base, nod])
    m.play("base")
    m.play("nod", layer=1)
    m.set_layer(1, additive=True)
    got = m.pose().rotation[1]
    want = quat.multiply(base_q, add_q)
    assert abs(np.dot(got, want)) == pytest.approx(1.0, abs=1e-12)
    m.set_layer(1, weight=0.5)
    half = quat.multiply(base_q, quat.from_axis_angle([1, 0, 0], 0.4))
    assert abs(np.dot(m.pose().rotation[1], half)) == pytest.approx(1.0, abs=1e-3)


def test_bullet_time_is_smooth_and_time_based(skel):
    clip = cycle(skel, "walk", 1.0, 0.5)
    m = Mixer(skel, [clip])
    m.play("walk")
    m.time_scale = 0.1
    poses = []
    for _ in range(60):
        m.update(1 / FPS)
        poses.append(m.pose())
    np.testing.assert_allclose(poses[-1].rotation, clip.sample(0.1, wrap="loop").rotation,
                               atol=1e-12)
    slow = steps(skel, poses)
    normal = steps(skel, clip.sample(np.arange(61) / FPS, wrap="loop"))
    assert slow.max() < 0.15 * normal.max()
    m.layer(0).time_scale = 2.0
    m.update(0.5)
    assert m.layer(0).current.time == pytest.approx(0.2)


def test_pause_seek_speed_and_reverse(skel):
    clip = cycle(skel, "walk", 1.0, 0.5)
    m = Mixer(skel, [clip])
    entry = m.play("walk")
    m.update(0.25)
    m.pause()
    before = m.pose()
    m.update(10.0)
    assert m.pose().allclose(before, atol=0)
    m.pause(paused=False)
    m.pause(0)
    m.update(1.0)
    assert entry.time == pytest.approx(0.25)
    m.pause(0, paused=False)
    m.seek(0, 0.8)
    assert m.pose().allclose(clip.sample(0.8), atol=1e-12)
    entry.speed = -2.0
    m.update(0.1)
    assert entry.time == pytest.approx(0.6)
    r = m.play("walk", reverse=True)
    m.update(0.3)
    assert r.local == pytest.approx(0.7)


def test_queue_starts_after_the_current_loop_even_within_one_large_step(skel):
    a, b = cycle(skel, "a", 1.0, 0.5), cycle(skel, "b", 0.5, 0.3)
    m = Mixer(skel, [a, b])
    m.play("a")
    m.update(0.4)
    queued = m.queue("b")
    assert queued.delay == pytest.approx(1.0)
    m.update(1.5)                                  # crosses the start at 1.0
    assert m.layer(0).current is queued
    assert queued.time == pytest.approx(0.9)
    assert m.pose().allclose(b.sample(0.9, wrap="loop"), atol=1e-12)
    third = m.queue("a", delay=0.2, mix=0.1)
    m.update(0.0)
    assert m.layer(0).current is third and third.previous is queued


def test_events_fire_once_per_crossing_across_loops_and_large_steps(skel):
    events = [Event(0.0, "start"), Event(0.25, "foot"), Event(1.0, "end", 3)]
    clip = cycle(skel, "walk", 1.0, 0.5, events=events)

    def run(dts):
        m = Mixer(skel, [clip])
        m.play("walk")
        fired = []
        for dt in dts:
            fired.extend(m.update(dt))
        return fired

    big = run([3.6])
    names = [e.event.name for e in big]
    assert names.count("foot") == 4 and names.count("end") == 3 and names.count("start") == 4
    assert [e.time for e in big] == sorted(e.time for e in big)
    rng = np.random.default_rng(3)
    small = rng.uniform(0, 0.05, 400)
    small *= 3.6 / small.sum()
    fine = run(list(small))
    assert sorted((e.event.name, round(e.time, 9)) for e in fine) == \
        sorted((e.event.name, round(e.time, 9)) for e in big)
    on_key = run([0.25] * 8)                       # steps landing exactly on event times
    assert [e.event.name for e in on_key].count("foot") == 2
    assert [e.event.name for e in on_key].count("end") == 2


def test_events_backwards_pingpong_and_listeners(skel):
    clip = cycle(skel, "w", 1.0, 0.5, events=[Event(0.25, "foot")])
    m = Mixer(skel, [clip])
    heard = []
    m.listeners.append(heard.append)
    m.play("w", wrap="pingpong")
    fired = m.update(2.0)                          # forward 0.25, backward 1.75
    assert [e.time for e in fired] == [0.25, 1.75] and heard == fired
    entry = m.play("w", start=2.0, speed=-1.0)
    fired = m.update(1.9)                          # 2.0 -> 0.1 crosses 1.25 and 0.25
    assert [e.time for e in fired] == pytest.approx([1.25, 0.25])
    assert entry.time == pytest.approx(0.1)


def test_the_flat_pose_of_an_idle_mixer_is_a_copy_of_the_setup_pose(skel):
    m = Mixer(skel)
    flat = m.pose_flat()
    flat[:] = 7.0
    assert m.pose().allclose(skel.rest_pose(), atol=0)


def test_mixer_bad_input(skel):
    clip = cycle(skel, "w", 1.0, 0.5)
    m = Mixer(skel, [clip])
    with pytest.raises(ValueError, match="no clip named 'run'"):
        m.play("run")
    with pytest.raises(ValueError, match="mix duration"):
        m.play("w", mix=-1)
    with pytest.raises(ValueError, match="dt"):
        m.update(-0.1)
    with pytest.raises(ValueError, match="weight"):
        m.set_layer(0, weight=2.0)
    with pytest.raises(ValueError, match="mask"):
        m.set_layer(0, mask=np.ones(3))
    with pytest.raises(ValueError, match="seek"):
        m.seek(4, 1.0)
    with pytest.raises(ValueError, match=r"layer 1: the reference.*batch \(3,\)"):
        m.set_layer(1, reference=skel.rest_pose().broadcast_to((3,)))
    other = bones.Skeleton(["x"], [-1])
    with pytest.raises(ValueError, match=r"layer 1: the reference.*1 bones in 2D"):
        m.set_layer(1, reference=other.rest_pose())
    with pytest.raises(ValueError, match="another skeleton"):
        Mixer(other, [clip])


def arm_clip(skel, wrap):
    """LArm's angle goes 0 -> 1 over one second; the clip's own wrap mode as given."""
    return Clip(f"arm-{wrap}", skel, [Track("LArm", "angle", [0, 1], [0.0, 1.0])], wrap=wrap)


def larm(skel, pose):
    return pose.rotation[skel.index("LArm")]


def test_play_honours_the_clips_own_wrap(skel):
    clamp, loop, pingpong = (arm_clip(skel, w) for w in ("clamp", "loop", "pingpong"))
    m = Mixer(skel, [clamp, loop, pingpong])
    assert m.play(clamp).wrap == "clamp"
    m.update(1.25)
    assert larm(skel, m.pose()) == 1.0                 # held at its end, not looped to 0.25
    assert m.play(loop).wrap == "loop"
    m.update(1.25)
    assert larm(skel, m.pose()) == pytest.approx(0.25, abs=1e-12)
    assert m.play(pingpong).wrap == "pingpong"
    m.update(1.25)
    assert larm(skel, m.pose()) == pytest.approx(0.75, abs=1e-12)   # on its way back
    m.update(1.0)
    assert larm(skel, m.pose()) == pytest.approx(0.25, abs=1e-12)   # forward again


def test_play_overrides_the_clips_wrap_when_asked(skel):
    clamp, loop = arm_clip(skel, "clamp"), arm_clip(skel, "loop")
    m = Mixer(skel)
    assert m.play(clamp, loop=True).wrap == "loop"
    m.update(1.25)
    assert larm(skel, m.pose()) == pytest.approx(0.25, abs=1e-12)
    assert m.play(loop, loop=False).wrap == "clamp"
    m.update(3.0)
    assert larm(skel, m.pose()) == 1.0
    assert m.play(clamp, wrap="pingpong", loop=False).wrap == "pingpong"   # wrap wins
    assert m.queue(loop).wrap == "loop"


def test_mixer_pose_equals_clip_sample_through_a_crossfade(skel):
    walk, run = cycle(skel, "walk", 1.1, 0.5), cycle(skel, "run", 0.7, 0.9)
    m = Mixer(skel, [walk, run])
    m.play("walk")
    m.update(0.3)
    m.play("run", mix=0.5, curve="linear")
    m.update(0.2)
    a = 0.2 / 0.5
    want = bones.anim.blend(skel, walk.sample(0.5), run.sample(0.2), a)
    assert m.pose().allclose(want, atol=1e-12)


def full_clip(skel, name, period):
    """A looping clip keying every channel of every bone (no column comes from below)."""
    times = np.linspace(0, period, 6)
    rng = np.random.default_rng(len(name))
    tracks = []
    for b in skel.names:
        for ch in ("angle", "length", "x", "y", "scale_x", "scale_y"):
            vals = rng.uniform(0.5, 1.5, 6)
            vals[-1] = vals[0]
            tracks.append(Track(b, ch, times, vals, "linear"))
    return Clip(name, skel, tracks, wrap="loop")


def test_crossfading_a_clip_into_itself_and_layering_it_twice(skel):
    """One clip on both sides of a crossfade, and the same clip on two layers (the mixer
    samples each clip into one buffer, so neither side may overwrite the other), against
    clip.sample and blend; poses returned earlier stay as they were."""
    walk = full_clip(skel, "walk", 1.1)
    arms = cycle(skel, "arms", 0.9, 0.7, bones_=("LArm", "RArm"))
    m = Mixer(skel, [walk, arms])
    m.play("walk")
    m.update(0.3)
    m.play("walk", mix=0.5, curve="linear", start=0.8)
    m.update(0.2)
    first = m.pose()
    kept = first.translation.copy(), first.rotation.copy()
    want = bones.anim.blend(skel, walk.sample(0.5), walk.sample(1.0), 0.2 / 0.5)
    assert first.allclose(want, atol=1e-12)
    m.play("walk", layer=1, start=0.1)
    m.layer(1).weight = 0.5
    m.update(0.1)
    below = bones.anim.blend(skel, walk.sample(0.6), walk.sample(1.1), 0.3 / 0.5)
    want = bones.anim.blend(skel, below, walk.sample(0.2), 0.5)
    assert m.pose().allclose(want, atol=1e-12)
    np.testing.assert_array_equal(first.translation, kept[0])
    np.testing.assert_array_equal(first.rotation, kept[1])
    m2 = Mixer(skel, [walk, arms])
    m2.play("walk")
    m2.play("arms", layer=1)
    m2.update(0.25)
    # arms keys only the arms: the other bones come from walk below
    got = m2.pose()
    w, a = walk.sample(0.25), arms.sample(0.25)
    arm_ids = [skel.index("LArm"), skel.index("RArm")]
    other = [j for j in range(skel.n_bones) if j not in arm_ids]
    np.testing.assert_allclose(got.rotation[arm_ids], a.rotation[arm_ids], atol=1e-12)
    np.testing.assert_allclose(got.rotation[other], w.rotation[other], atol=1e-12)
