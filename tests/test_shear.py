"""2D shear: the Pose field, FK against hand-built matrices, sampled and blended shear tracks,
the native and tutorial formats, the editor, and bad input."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest

import bones
from bones.anim.blend import add, blend
from bones.anim.from_poses import clip_from_poses
from bones.anim.packed import kernels
from bones.io.native.document import document
from bones.io.tutorial import asset as tutorial_asset
from bones.pose.fk import fk, fk_numpy, pose_from_world


def _sheared_matrix(angle, shx, shy, sx, sy):
    """Spine's definition: shear_x turns the bone's x axis by shx, shear_y its y axis by shy,
    on top of the rotation; the axes are then scaled."""
    x_axis = sx * np.array([math.cos(angle + shx), math.sin(angle + shx)])
    y_axis = sy * np.array([-math.sin(angle + shy), math.cos(angle + shy)])
    return np.column_stack([x_axis, y_axis])


def _skeleton(n=5, shear=None, dim=2):
    rng = np.random.default_rng(n)
    return bones.Skeleton([f"b{i}" for i in range(n)], [-1, *range(n - 1)],
                          rest_translation=rng.normal(size=(n, 2)),
                          rest_rotation=rng.uniform(-2, 2, n),
                          rest_scale=rng.uniform(0.5, 1.5, (n, 2)),
                          rest_length=rng.uniform(0.5, 2, n), rest_shear=shear)


# ----------------------------------------------------------------- the Pose field
def test_pose_shear_defaults_to_zeros_and_travels_with_the_pose():
    p = bones.Pose(np.zeros((3, 4, 2)), np.zeros((3, 4)), np.ones((3, 4, 2)), np.zeros((3, 4)))
    assert not p.has_shear and p.given_shear is None
    assert p.shear.shape == (3, 4, 2) and not p.shear.any()
    h = np.arange(24.0).reshape(3, 4, 2) / 100
    q = p.replace(shear=h)
    assert q.has_shear
    np.testing.assert_array_equal(q[1].shear, h[1])
    np.testing.assert_array_equal(q.copy().shear, h)
    np.testing.assert_array_equal(bones.Pose.stack([q, p]).shear, np.stack([h, h * 0]))
    np.testing.assert_array_equal(q[0].broadcast_to((2,)).shear, np.stack([h[0], h[0]]))
    assert q.allclose(q.copy()) and not q.allclose(p)
    one = bones.Pose(np.zeros((4, 2)), np.zeros(4), np.ones((4, 2)), np.zeros(4), h[0])
    assert one.shear.shape == (4, 2) and one.has_shear
    # broadcast: one shear for a batch
    many = bones.Pose(np.zeros((3, 4, 2)), np.zeros((3, 4)), np.ones((3, 4, 2)),
                      np.zeros((3, 4)), h[0])
    np.testing.assert_array_equal(many.shear, np.broadcast_to(h[0], (3, 4, 2)))


def test_bad_shear_is_a_value_error_naming_it():
    kw = dict(translation=np.zeros((4, 2)), rotation=np.zeros(4), scale=np.ones((4, 2)),
              length=np.zeros(4))
    for bad in (np.zeros((3, 2)), np.zeros((4, 3)), np.zeros(4), [[0.0, math.nan]] * 4,
                [[math.inf, 0.0]] * 4):
        with pytest.raises(ValueError, match="shear"):
            bones.Pose(**kw, shear=bad)
    with pytest.raises(ValueError, match="shear"):
        bones.Pose(np.zeros((4, 3)), np.tile([1.0, 0, 0, 0], (4, 1)), np.ones((4, 3)),
                   np.zeros(4), np.zeros((4, 2)))
    p = bones.Pose(**kw)
    with pytest.raises(ValueError, match="shear"):
        p.shear = np.zeros((5, 2))
    for bad in (np.zeros((5, 3)), np.zeros(5), [[0.0, math.nan]] * 5):
        with pytest.raises(ValueError, match="rest_shear"):
            _skeleton(shear=bad)
    with pytest.raises(ValueError, match="rest_shear"):
        bones.Skeleton(["a"], [-1], dim=3, rest_shear=[[0.1, 0.0]])


# ----------------------------------------------------------------- FK
def test_a_sheared_root_is_its_local_matrix():
    sk = bones.Skeleton(["a"], [-1], rest_translation=[[1.0, 2.0]], rest_rotation=[0.7],
                        rest_scale=[[1.5, -0.5]], rest_length=[1.0],
                        rest_shear=[[0.2, -0.4]])
    want = np.eye(3)
    want[:2, :2] = _sheared_matrix(0.7, 0.2, -0.4, 1.5, -0.5)
    want[:2, 2] = (1.0, 2.0)
    np.testing.assert_allclose(fk(sk, sk.rest_pose()), [want], atol=1e-15)
    np.testing.assert_allclose(fk_numpy(sk, sk.rest_pose()), [want], atol=1e-15)
    tail = bones.tails(fk(sk, sk.rest_pose()), sk.rest_length)[0]
    np.testing.assert_allclose(tail, [1.0 + 1.5 * math.cos(0.9), 2.0 + 1.5 * math.sin(0.9)])


def test_sheared_chains_match_a_matrix_loop_on_both_paths():
    rng = np.random.default_rng(4)
    sk = _skeleton(9, shear=rng.uniform(-0.6, 0.6, (9, 2)))
    poses = bones.Pose(rng.normal(size=(300, 9, 2)), rng.uniform(-3, 3, (300, 9)),
                       rng.uniform(0.5, 2, (300, 9, 2)), rng.uniform(0, 2, (300, 9)),
                       rng.uniform(-0.6, 0.6, (300, 9, 2)))
    kernel, numpy_path = fk(sk, poses), fk_numpy(sk, poses)
    np.testing.assert_allclose(kernel, numpy_path, atol=1e-12, rtol=0)
    for k in (0, 123, 299):
        world = np.eye(3)
        for j in range(9):
            local = np.eye(3)
            local[:2, :2] = _sheared_matrix(poses.rotation[k, j], *poses.shear[k, j],
                                            *poses.scale[k, j])
            local[:2, 2] = poses.translation[k, j]
            if j:
                local[0, 2] += poses.length[k, j - 1]
            world = world @ local if j else local
            np.testing.assert_allclose(kernel[k, j], world, atol=1e-10)


def test_pose_from_world_recovers_a_sheared_pose():
    rng = np.random.default_rng(8)
    sk = _skeleton(6)
    pose = bones.Pose(rng.normal(size=(6, 2)), rng.uniform(-3, 3, 6),
                      rng.uniform(0.5, 2, (6, 2)), rng.uniform(0, 2, 6),
                      rng.uniform(-0.6, 0.6, (6, 2)))
    world = fk(sk, pose)
    back = pose_from_world(sk, world, pose.length)
    np.testing.assert_allclose(fk(sk, back), world, atol=1e-10)
    assert not back.shear[:, 0].any()          # the decomposition's convention: shear_x 0
    # the x axis keeps its direction: angle + shear_x
    np.testing.assert_allclose(np.cos(back.rotation), np.cos(pose.rotation + pose.shear[:, 0]),
                               atol=1e-10)


# ----------------------------------------------------------------- sampling and blending
def _shear_clip(sk):
    tracks = [bones.Track("b1", "shear_x", [0.0, 1.0, 2.0], [0.0, 0.4, -0.2]),
              bones.Track("b2", "shear_y", [0.0, 2.0], [0.1, 0.5]),
              bones.Track("b3", "shear", [0.5, 1.5], [[0.2, -0.3], [0.0, 0.3]])]
    return bones.Clip("lean", sk, tracks, duration=2.0)


def _expected_shear(sk, t):
    out = np.tile(sk.rest_shear, (len(t), 1, 1))
    out[:, 1, 0] = np.interp(t, [0, 1, 2], [0.0, 0.4, -0.2])
    out[:, 2, 1] = np.interp(t, [0, 2], [0.1, 0.5])
    out[:, 3, 0] = np.interp(t, [0.5, 1.5], [0.2, 0.0])
    out[:, 3, 1] = np.interp(t, [0.5, 1.5], [-0.3, 0.3])
    return out


def test_clips_sample_shear_tracks_on_both_paths():
    sk = _skeleton(5, shear=np.full((5, 2), 0.05))
    clip = _shear_clip(sk)
    few = np.array([0.0, 0.25, 1.7])
    many = np.linspace(0, 2, 2001)
    np.testing.assert_allclose(clip.sample(few).shear, _expected_shear(sk, few), atol=1e-12)
    sampled = clip.sample(many)
    np.testing.assert_allclose(sampled.shear, _expected_shear(sk, many), atol=1e-12)
    np.testing.assert_allclose(fk(sk, sampled)[::400], fk_numpy(sk, sampled[::400]),
                               atol=1e-12)
    sampler = clip.sampler()
    np.testing.assert_allclose(sampler.sample(0.8).shear, _expected_shear(sk, [0.8])[0],
                               atol=1e-12)
    np.testing.assert_allclose(sampler.world(0.8), fk_numpy(sk, clip.sample(0.8)), atol=1e-12)
    with pytest.raises(ValueError):
        bones.Clip("bad", bones.Skeleton(["a"], [-1], dim=3),
                   [bones.Track("a", "shear_x", [0.0], [0.1])])


@pytest.mark.parametrize("sheared", [False, True])
def test_the_numpy_sampling_path_matches_the_kernel(monkeypatch, sheared):
    sk = _skeleton(5, shear=np.full((5, 2), 0.1) if sheared else None)
    clip = _shear_clip(sk) if sheared else bones.Clip("turn", sk, [
        bones.Track("b1", "angle", [0.0, 1.0], [0.0, 1.0]),
        bones.Track("b2", "translation", [0.0, 2.0], [[0.0, 1.0], [2.0, 3.0]])])
    t = np.array([0.0, 0.3, 1.2, 2.0])
    kernels()
    kernel = clip.sample(t)
    monkeypatch.delitem(sys.modules, "bones.anim._kernels")
    numpy_path = clip.sample(t)
    assert (numpy_path.given_shear is None) == (kernel.given_shear is None) == (not sheared)
    for f in ("translation", "rotation", "scale", "length", "shear"):
        np.testing.assert_array_equal(getattr(numpy_path, f), getattr(kernel, f), err_msg=f)


def test_a_skeleton_without_shear_samples_poses_without_a_shear_array():
    sk = _skeleton(4)
    clip = bones.Clip("turn", sk, [bones.Track("b1", "angle", [0.0, 1.0], [0.0, 1.0])])
    assert clip.sample(np.linspace(0, 1, 1000)).given_shear is None
    assert not clip.packed.sheared and _shear_clip(_skeleton(5)).packed.sheared


def test_the_mixer_and_blends_lerp_shear():
    sk = _skeleton(5)
    lean = _shear_clip(sk)
    still = bones.Clip("still", sk, [bones.Track("b1", "shear_x", [0.0], [-0.6])])
    mixer = bones.Mixer(sk, [lean, still])
    mixer.play("lean")
    mixer.update(1.0)
    mixer.play("still", mix=0.5)
    mixer.update(0.25)                            # half way through the crossfade
    pose = mixer.pose()
    a, b = lean.sample(1.25).shear, still.sample(0.25).shear
    np.testing.assert_allclose(pose.shear, a + (b - a) * 0.5, atol=1e-12)
    blended = blend(sk, lean.sample(1.0), still.sample(0.0), 0.25)
    np.testing.assert_allclose(blended.shear, 0.75 * lean.sample(1.0).shear
                               + 0.25 * still.sample(0.0).shear, atol=1e-12)
    added = add(sk, still.sample(0.0), lean.sample(1.0), weight=0.5)
    np.testing.assert_allclose(added.shear, still.sample(0.0).shear
                               + 0.5 * lean.sample(1.0).shear, atol=1e-12)
    bank = bones.ClipBank([lean, still])
    crowd = bank.blend([[0, 1]] * 3, [[1.0, 0.0]] * 3, [[3.0, 1.0]])
    np.testing.assert_allclose(crowd.shear[0], blended.shear, atol=1e-12)
    crowd_pose, world = bank.world([[0, 1]] * 3, [[1.0, 0.0]] * 3, [[3.0, 1.0]])
    np.testing.assert_allclose(crowd_pose.shear, crowd.shear, atol=0)
    np.testing.assert_allclose(world, fk_numpy(sk, crowd), atol=1e-12)


def test_clips_from_poses_keep_shear():
    sk = _skeleton(4)
    frames = sk.rest_pose().broadcast_to((3,)).copy()
    frames.shear = np.zeros((3, 4, 2))
    frames.shear[:, 2, 1] = [0.0, 0.2, 0.4]
    clip = clip_from_poses("bend", sk, frames, fps=10)
    assert [(sk.names[b], t.channel) for b, t in zip(clip.bone_ids, clip.tracks,
                                                     strict=True)] == [("b2", "shear")]
    np.testing.assert_allclose(clip.sample(0.15).shear[2], [0.0, 0.3], atol=1e-12)


# ----------------------------------------------------------------- files
def test_native_round_trip_keeps_shear_and_inherit(tmp_path):
    sk = _skeleton(5, shear=np.linspace(-0.3, 0.3, 10).reshape(5, 2)).replace(
        inherit=[15, 1, 5, 11, 3])
    asset = bones.Asset(sk, clips={"lean": _shear_clip(sk)})
    path = tmp_path / "a.json"
    bones.save(asset, path)
    back = bones.load(path)
    assert back.skeleton == sk
    np.testing.assert_array_equal(back.skeleton.inherit, [15, 1, 5, 11, 3])
    t = np.linspace(0, 2, 7)
    np.testing.assert_array_equal(back.clips["lean"].sample(t).shear,
                                  asset.clips["lean"].sample(t).shear)
    np.testing.assert_allclose(fk(back.skeleton, back.clips["lean"].sample(t)),
                               fk(sk, asset.clips["lean"].sample(t)), atol=0)


def test_native_files_without_shear_or_inherit_do_not_write_them():
    doc, _ = document(bones.Asset(_skeleton(3)))
    assert "rest_shear" not in doc["skeleton"]["arrays"]
    assert "inherit" not in doc["skeleton"]["arrays"]
    doc, _ = document(bones.Asset(_skeleton(3).replace(inherit=[15, 15, 1])))
    assert "inherit" in doc["skeleton"]["arrays"]
    assert "rest_shear" not in doc["skeleton"]["arrays"]


def test_native_refuses_bad_inherit_in_a_file(tmp_path):
    sk = _skeleton(3).replace(inherit=[15, 15, 1])
    path = tmp_path / "a.json"
    bones.save(bones.Asset(sk), path)
    doc = json.loads(path.read_text())
    doc["skeleton"]["arrays"]["inherit"]["data"] = [15, 15, 99]
    path.write_text(json.dumps(doc))
    with pytest.raises(bones.FormatError, match="inherit"):
        bones.load(path)


def test_tutorial_writes_flags_for_what_it_can_say_and_notes_the_rest(tmp_path):
    b = bones.SkeletonBuilder()
    b.add_child(None, 0, 0, 0, 1, name="root")
    b.add_child("root", 0, 0, 0.5, 1, name="angle")
    b.add_bone("onlyT", "root", translation=(0.2, 0.0), length=1.0,
               inherit=bones.SPINE_INHERIT["onlyTranslation"])
    b.add_bone("free", "root", translation=(3.0, 1.0), length=1.0, inherit=0)
    b.add_bone("noscale", "root", length=1.0, inherit=bones.SPINE_INHERIT["noScale"],
               shear=(0.1, 0.0))
    sk = b.build()
    path = tmp_path / "s.txt"
    notes = tutorial_asset.write(bones.Asset(sk), path)
    assert any("shear" in n for n in notes)
    assert any("inherit" in n and "noscale" in n for n in notes)
    back = bones.load(path).skeleton
    assert back.flags.tolist() == [0, 0, 1, 3, 0]
    # the bones the flags can say evaluate as before
    w0, w1 = fk(sk, sk.rest_pose()), fk(back, back.rest_pose())
    np.testing.assert_allclose(w1[:4], w0[:4], atol=1e-4)


# ----------------------------------------------------------------- the editor
def test_the_editor_edits_shear_and_inherit():
    from bones.editor.controller import Controller, inherit_name
    from bones.editor.document import Document

    doc = Document(_skeleton(3))
    doc.select(1)
    assert doc.change_shear(1, 0.25)
    assert doc.pose.shear[1].tolist() == [0.0, 0.25]
    assert doc.cycle_inherit()
    assert int(doc.skeleton.inherit[1]) == bones.SPINE_INHERIT["onlyTranslation"]
    assert doc.toggle_inherit_bit(bones.INHERIT_TRANSLATION)
    assert int(doc.skeleton.inherit[1]) == 0
    ctl = Controller(doc)
    line = ctl.status_line()
    assert "shear +0.000 +0.250" in line and "inherit -" in line
    doc.undo()
    doc.undo()
    assert int(doc.skeleton.inherit[1]) == 15 and "inherit normal" in ctl.status_line()
    ctl.key("u")
    assert math.isclose(float(doc.pose.shear[1, 0]), 0.1)
    ctl.key("i")
    assert inherit_name(int(doc.skeleton.inherit[1])) == "onlyTranslation"
    assert inherit_name(12) == "sf"
    np.testing.assert_allclose(doc.world(), fk_numpy(doc.skeleton, doc.pose), atol=1e-12)


# ----------------------------------------------------------------- IK
def test_ik_keeps_shear_off_the_chain_and_refuses_it_on_the_chain():
    sk = _skeleton(5).replace(rest_scale=np.ones((5, 2)))
    pose = sk.rest_pose()
    pose.shear = np.zeros((5, 2))
    pose.shear[4] = (0.2, 0.1)                    # below the chain b0..b3
    target = bones.heads(fk(sk, pose))[3] + (0.3, -0.2)
    from bones.ik import Chain, solve

    solved, result = solve(sk, pose, "b0", "b3", target)
    np.testing.assert_array_equal(solved.shear, pose.shear)
    assert result.reached
    batch, _ = solve(sk, pose.broadcast_to((2,)), "b0", "b3", [target, target],
                              method="fabrik")
    np.testing.assert_array_equal(batch.shear, np.stack([pose.shear] * 2))
    pose.shear[2] = (0.1, 0.0)
    with pytest.raises(ValueError, match="shear"):
        solve(sk, pose, "b0", "b3", target)
    with pytest.raises(ValueError, match="inherit"):
        Chain(sk.replace(inherit=[15, 15, 3, 15, 15]), "b0", "b3")
