"""retarget(): identity, proportions, reference poses, round trips, Y-up against Z-up, root
modes, 2D fighters and bad input; world poses checked with forward kinematics written in the
tests (SciPy rotations), not bones' own."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from tests.conftest import data_file
from tests.retarget_support import T_RIG, angle_between, direction, humanoid, wiggle, world

import bones
from bones.retarget import key_times, map_bones


def _load(*parts: str) -> bones.Asset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bones.load(data_file(*parts))


def _frames(clip: bones.Clip) -> bones.Pose:
    return clip.sample(key_times(clip))


def _child_pairs(skeleton: bones.Skeleton) -> list[tuple[int, int]]:
    """(bone, its first child away from its head) for every bone with one: the joint
    directions."""
    out = []
    for j in range(skeleton.n_bones):
        away = [c for c in skeleton.children(j)
                if np.linalg.norm(skeleton.rest_translation[c]) > 1e-9]
        if away:
            out.append((j, away[0]))
    return out


def test_identity_on_a_copy_of_the_skeleton_cmu():
    asset = _load("bvh", "01_01.bvh")
    sk, clip = asset.skeleton, asset.clips["01_01"]
    copy = bones.Skeleton(sk.names, sk.parents, dim=3, rest_translation=sk.rest_translation,
                          rest_rotation=sk.rest_rotation)
    out = bones.retarget(clip, sk, copy)
    assert out.skeleton is copy
    np.testing.assert_array_equal(key_times(out), key_times(clip))
    src = bones.fk(sk, _frames(clip))
    dst = bones.fk(copy, _frames(out))
    np.testing.assert_allclose(dst, src, atol=1e-9)
    _rot_s, heads_s = world(sk, _frames(clip))
    _rot_t, heads_t = world(copy, _frames(out))
    np.testing.assert_allclose(heads_t, heads_s, atol=1e-9)


def test_identity_on_a_rig_with_rest_rotations():
    sk = humanoid(T_RIG)
    turned = Rotation.from_rotvec(np.random.default_rng(1).normal(0, 0.4, (sk.n_bones, 3)))
    q = turned.as_quat()[:, [3, 0, 1, 2]]          # bone rolls: every joint's axes turned
    rolled = bones.Skeleton(sk.names, sk.parents, dim=3, rest_rotation=q,
                            rest_translation=sk.rest_translation)
    clip = wiggle(rolled)
    out = bones.retarget(clip, rolled, rolled, reference="tpose")
    np.testing.assert_allclose(bones.fk(rolled, _frames(out)),
                               bones.fk(rolled, _frames(clip)), atol=1e-9)


def test_twice_the_size_same_world_rotations_hips_path_doubled():
    asset = _load("bvh", "01_01.bvh")
    sk, clip = asset.skeleton, asset.clips["01_01"]
    big = sk.replace(rest_translation=2.0 * sk.rest_translation)
    out = bones.retarget(clip, sk, big)
    rot_s, heads_s = world(sk, _frames(clip))
    rot_t, heads_t = world(big, _frames(out))
    for j in range(sk.n_bones):
        assert np.all((rot_t[j] * rot_s[j].inv()).magnitude() < 1e-9), sk.names[j]
    hips = sk.index("Hips")
    np.testing.assert_allclose(heads_t[:, hips], 2.0 * heads_s[:, hips], atol=1e-9)
    np.testing.assert_allclose(heads_t, 2.0 * heads_s, atol=1e-8)


def test_morph_weight_tracks_travel_with_the_clip():
    sk = humanoid(T_RIG)
    clip = wiggle(sk)
    face = bones.WeightsTrack("Face", [0.0, clip.duration], [[0.0, 1.0], [1.0, 0.25]])
    clip = bones.Clip(clip.name, sk, clip.tracks, morph_tracks=[face])
    out = bones.retarget(clip, sk, sk.replace(rest_translation=2.0 * sk.rest_translation))
    t = np.linspace(0.0, clip.duration, 7)
    np.testing.assert_array_equal(out.sample_morphs(t)["Face"], clip.sample_morphs(t)["Face"])


def _a_pose(skeleton: bones.Skeleton, degrees: float) -> bones.Skeleton:
    """The rig with its upper arms lowered by `degrees` in the rest pose."""
    q = np.array(skeleton.rest_rotation)
    for side, sign in (("LeftArm", -1.0), ("RightArm", 1.0)):
        turn = Rotation.from_rotvec([0.0, 0.0, sign * np.radians(degrees)])
        q[skeleton.index(side)] = turn.as_quat()[[3, 0, 1, 2]]
    return skeleton.replace(rest_rotation=q)


def test_a_pose_copy_of_a_t_pose_rig_gets_the_same_world_bone_directions():
    t_rig = humanoid(T_RIG)
    a_rig = _a_pose(t_rig, 40.0)
    clip = wiggle(t_rig)
    _, heads_s = world(t_rig, _frames(clip))
    pairs = _child_pairs(t_rig)
    out = bones.retarget(clip, t_rig, a_rig, reference="tpose")
    _, heads_t = world(a_rig, _frames(out))
    for a, b in pairs:
        err = angle_between(direction(heads_t, a, b), direction(heads_s, a, b))
        assert err.max() < 1e-9, (t_rig.names[a], err.max())
    # through the rest poses instead, the arms hang 40 degrees lower throughout
    rest = bones.retarget(clip, t_rig, a_rig, reference="rest")
    _, heads_r = world(a_rig, _frames(rest))
    arm = (t_rig.index("LeftArm"), t_rig.index("LeftForeArm"))
    err = angle_between(direction(heads_r, *arm), direction(heads_s, *arm))
    np.testing.assert_allclose(err, np.radians(40.0), atol=1e-9)


def test_round_trip_cmu_mixamo_cmu_keeps_joint_directions():
    cmu = _load("bvh", "01_01.bvh")
    mixamo = _load("bvh", "test_freebvh.bvh").skeleton
    sk, clip = cmu.skeleton, cmu.clips["01_01"]
    there = bones.retarget(clip, sk, mixamo, reference="tpose")
    back = bones.retarget(there, mixamo, sk, reference="tpose")
    _, heads_s = world(sk, _frames(clip))
    _, heads_b = world(sk, _frames(back))
    mapped = set(map_bones(sk).bones.values())
    checked = 0
    for a, b in _child_pairs(sk):
        if sk.names[a] not in mapped:
            continue
        err = angle_between(direction(heads_b, a, b), direction(heads_s, a, b))
        assert np.degrees(err.max()) < 1.0, sk.names[a]
        checked += 1
    assert checked >= 20
    hips = sk.index("Hips")
    np.testing.assert_allclose(heads_b[:, hips], heads_s[:, hips], atol=1e-9)


def test_y_up_source_onto_a_z_up_rig():
    asset = _load("bvh", "01_01.bvh")
    sk, clip = asset.skeleton, asset.clips["01_01"]
    to_z = Rotation.from_rotvec([np.pi / 2, 0.0, 0.0])      # +y -> +z
    q = np.array(sk.rest_rotation)
    q[sk.index("Hips")] = to_z.as_quat()[[3, 0, 1, 2]]
    z_up = sk.replace(rest_rotation=q)
    out = bones.retarget(clip, sk, z_up)
    _, heads_s = world(sk, _frames(clip))
    _, heads_t = world(z_up, _frames(out))
    np.testing.assert_allclose(heads_t, to_z.apply(heads_s.reshape(-1, 3)).reshape(
        heads_s.shape), atol=1e-8)


def test_root_modes():
    rig = humanoid(T_RIG)
    small = rig.replace(rest_translation=0.5 * rig.rest_translation)
    clip = wiggle(rig, walk=1.0)
    hips = rig.index("Hips")
    _, heads_s = world(rig, _frames(clip))
    paths = {}
    for root in ("scale", "keep", "in_place"):
        _, heads = world(small, _frames(bones.retarget(clip, rig, small, root=root)))
        paths[root] = heads[:, hips]
    np.testing.assert_allclose(paths["scale"], 0.5 * heads_s[:, hips], atol=1e-9)
    np.testing.assert_allclose(paths["keep"], heads_s[:, hips], atol=1e-9)
    np.testing.assert_allclose(paths["in_place"][:, [0, 2]], 0.0, atol=1e-12)
    np.testing.assert_allclose(paths["in_place"][:, 1], 0.5 * heads_s[:, hips, 1], atol=1e-9)


def test_reference_frame_matches_that_frame_to_the_target_rest_pose():
    rig = humanoid(T_RIG)
    clip = wiggle(rig)
    out = bones.retarget(clip, rig, rig, reference=5)
    frames = _frames(out)
    rest = rig.rest_pose()
    np.testing.assert_allclose(np.abs(np.sum(frames.rotation[5] * rest.rotation, axis=-1)),
                               1.0, atol=1e-9)
    with pytest.raises(ValueError, match="reference frame 99"):
        bones.retarget(clip, rig, rig, reference=99)


def test_foot_planting_holds_feet_in_contact():
    cmu = _load("bvh", "01_01.bvh")
    mixamo = _load("bvh", "test_freebvh.bvh").skeleton
    from bones.retarget.planting import find_contacts, runs
    from bones.retarget.reference import leg_length, positions, tpose

    sk, clip = cmu.skeleton, cmu.clips["01_01"]
    smap, tmap = map_bones(sk), map_bones(mixamo)
    feet_s = [sk.index(n) for n in ("LeftFoot", "RightFoot")]
    feet_t = [tmap.id("leftFoot"), tmap.id("rightFoot")]
    times = key_times(clip)
    _, heads_s = world(sk, _frames(clip))
    leg_s = leg_length(smap, positions(sk, tpose(sk, smap)))
    leg_t = leg_length(tmap, positions(mixamo, tpose(mixamo, tmap)))
    contact = find_contacts(heads_s[:, feet_s], times, np.array([0.0, 1.0, 0.0]), leg_s)
    assert contact.sum() > 500

    def worst_slide(out: bones.Clip) -> float:
        _, heads = world(mixamo, _frames(out))
        worst = 0.0
        for n in range(2):
            for start, end in runs(contact[:, n]):
                run = heads[start:end, feet_t[n]]
                worst = max(worst, float(np.linalg.norm(run - run.mean(axis=0), axis=1).max()))
        return worst / leg_t

    assert worst_slide(bones.retarget(clip, sk, mixamo, reference="tpose")) > 1e-2
    assert worst_slide(bones.retarget(clip, sk, mixamo, reference="tpose",
                                      plant_feet=True)) < 1e-3


def test_2d_fighters_turn_alike():
    human18 = _load("gpwiki", "human18Skel.txt").skeleton
    human = _load("gpwiki", "humanSkel.txt").skeleton
    t = np.linspace(0.0, 1.0, 11)
    clip = bones.Clip("kick", human18, [
        bones.Track("LHips", "angle", t, -0.8 + 0.5 * np.sin(2 * np.pi * t)),
        bones.Track("LLeg", "angle", t, 0.8 + 0.3 * t),
        bones.Track("RArm", "angle", t, 0.5 + 0.4 * t),
        bones.Track("Root", "translation", t, np.stack([10 * t, 2 * t], axis=1)),
    ])
    out = bones.retarget(clip, human18, human)

    def world_angles(sk: bones.Skeleton, pose: bones.Pose) -> np.ndarray:
        w = np.array(pose.rotation)
        for j in range(sk.n_bones):
            if sk.parents[j] >= 0:
                w[..., j] += w[..., sk.parents[j]]
        return w

    ws, wt = world_angles(human18, clip.sample(t)), world_angles(human, out.sample(t))
    ws0 = world_angles(human18, human18.rest_pose())
    wt0 = world_angles(human, human.rest_pose())
    for a, b in (("LHips", "LLeg"), ("LLeg", "LLeg2"), ("RArm", "RArm")):
        np.testing.assert_allclose(wt[:, human.index(b)] - wt0[human.index(b)],
                                   ws[:, human18.index(a)] - ws0[human18.index(a)], atol=1e-12)
    leg18 = 60.0 + 50.0
    leg = 50.0 + 50.0
    np.testing.assert_allclose(out.sample(t).translation[:, 0], clip.sample(t).translation[:, 0]
                               * leg / leg18, atol=1e-9)


def test_user_map_pairs_override_the_automatic_ones():
    rig = humanoid(T_RIG)
    clip = wiggle(rig)
    out = bones.retarget(clip, rig, rig, map={"LeftArm": "RightArm", "RightArm": None})
    rot_s, _ = world(rig, _frames(clip))
    rot_t, _ = world(rig, _frames(out))
    left, right = rig.index("LeftArm"), rig.index("RightArm")
    assert np.all((rot_t[right] * rot_s[left].inv()).magnitude() < 1e-9)


def test_bad_input_names_the_bone():
    rig = humanoid(T_RIG)
    clip = wiggle(rig)
    with pytest.raises(ValueError, match="'nope'"):
        bones.retarget(clip, rig, rig, map={"nope": "Hips"})
    with pytest.raises(ValueError, match="'elsewhere'"):
        bones.retarget(clip, rig, rig, map={"Hips": "elsewhere"})
    one_leg = humanoid({k: v for k, v in T_RIG.items() if not k.endswith("L")
                        or not k.startswith(("upperLeg", "lowerLeg", "foot", "toes"))})
    assert "LeftUpLeg" not in one_leg
    with pytest.raises(ValueError, match="target skeleton has no bone for 'leftUpperLeg'"):
        bones.retarget(clip, rig, one_leg)
    stick = bones.Skeleton(["a", "b"], [-1, 0], dim=3, rest_translation=[[0, 0, 0], [0, 1, 0]])
    with pytest.raises(ValueError, match="target skeleton has no bone for 'hips'"):
        bones.retarget(clip, rig, stick)
    with pytest.raises(ValueError, match="source skeleton has no bone for 'hips'"):
        bones.retarget(wiggle(stick), stick, rig)
    other = humanoid({k: v + "_x" for k, v in T_RIG.items()})
    with pytest.raises(ValueError, match="not source_skeleton"):
        bones.retarget(clip, other, rig)
    with pytest.raises(ValueError, match="root must be one of"):
        bones.retarget(clip, rig, rig, root="float")
    with pytest.raises(ValueError, match="reference must be"):
        bones.retarget(clip, rig, rig, reference="apose")


@settings(max_examples=80, deadline=None)
@given(st.sets(st.sampled_from(sorted(T_RIG))), st.floats(0.0, 3.0),
       st.sampled_from(["rest", "tpose"]))
def test_rigs_missing_any_bones_give_a_clip_or_a_value_error(drop, scale, reference):
    """Targets with any bones left out, shrunk to a point or grown: either a clip of finite
    keys or a ValueError, never another exception or NaN."""
    names = {k: v for k, v in T_RIG.items() if k not in drop}
    assume(names)
    source = humanoid(T_RIG)
    target = humanoid(names)
    target = target.replace(rest_translation=scale * target.rest_translation)
    try:
        out = bones.retarget(wiggle(source, frames=4), source, target, reference=reference)
    except ValueError:
        return
    assert all(np.isfinite(track.values).all() for track in out.tracks)


def test_a_t_pose_for_one_side_only():
    """An A-pose source onto an exact T-pose rig: T-posing the source alone is T-posing both
    (the rig's T-pose is its rest pose), and differs from matching the rest poses."""
    t_rig = humanoid(T_RIG)
    a_rig = _a_pose(t_rig, 30.0)
    clip = wiggle(a_rig)
    both = bones.retarget(clip, a_rig, t_rig, reference="tpose")
    source_only = bones.retarget(clip, a_rig, t_rig, reference=("tpose", "rest"))
    rests = bones.retarget(clip, a_rig, t_rig, reference="rest")
    world_both = bones.fk(t_rig, _frames(both))
    np.testing.assert_allclose(bones.fk(t_rig, _frames(source_only)), world_both, atol=1e-9)
    assert np.abs(bones.fk(t_rig, _frames(rests)) - world_both).max() > 0.05
    with pytest.raises(ValueError, match="target's reference must be"):
        bones.retarget(clip, a_rig, t_rig, reference=("tpose", 3))
