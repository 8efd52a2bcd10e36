"""Forward kinematics against the tutorial's formula computed by hand in the test."""

from __future__ import annotations

import math
from contextlib import nullcontext

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import bones
from bones.io.tutorial import text as tutorial

from conftest import data_file


def tutorial_heads_tails(skeleton: bones.Skeleton, angles=None, lengths=None):
    """The tutorial's boneDraw, written out with cos and sin, bone by bone, recursively:
    translate to (x, y) in the parent's frame at its tip, rotate by the angle, draw `length`
    along x. Flag 1 makes the angle world-absolute, flag 2 makes (x, y) a world position."""
    n = skeleton.n_bones
    angles = skeleton.rest_rotation if angles is None else angles
    lengths = skeleton.rest_length if lengths is None else lengths
    head = [None] * n
    tail = [None] * n
    world_angle = [0.0] * n

    def visit(i, tip, parent_angle):
        x, y = skeleton.rest_translation[i]
        flags = int(skeleton.flags[i])
        if flags & 2 or tip is None:
            hx, hy = x, y
        else:
            c, s = math.cos(parent_angle), math.sin(parent_angle)
            hx, hy = tip[0] + c * x - s * y, tip[1] + s * x + c * y
        a = angles[i] if (flags & 1 or tip is None) else parent_angle + angles[i]
        head[i] = (hx, hy)
        tail[i] = (hx + lengths[i] * math.cos(a), hy + lengths[i] * math.sin(a))
        world_angle[i] = a
        for c in skeleton.children(i):
            visit(c, tail[i], a)

    for r in skeleton.roots:
        visit(r, None, 0.0)
    return np.array(head), np.array(tail), np.array(world_angle)


@pytest.mark.parametrize("name", ["starSkel.txt", "snakeSkel.txt", "humanSkel.txt",
                                  "human18Skel.txt"])
def test_fk_of_the_tutorials_files_matches_the_hand_formula(name):
    expect = pytest.warns(bones.FormatWarning) if name == "human18Skel.txt" else nullcontext()
    with expect:
        skel = bones.load(data_file("gpwiki", name)).skeleton
    world = bones.fk(skel, skel.rest_pose())
    head, tail, angle = tutorial_heads_tails(skel)
    np.testing.assert_allclose(bones.heads(world), head, atol=1e-9)
    np.testing.assert_allclose(bones.tails(world, skel.rest_length), tail, atol=1e-9)
    np.testing.assert_allclose(np.arctan2(world[:, 1, 0], world[:, 0, 0]),
                               np.arctan2(np.sin(angle), np.cos(angle)), atol=1e-9)


def test_star_arms_are_at_the_written_angles():
    skel = bones.load(data_file("gpwiki", "starSkel.txt")).skeleton
    world = bones.fk(skel, skel.rest_pose())
    tips = bones.tails(world, skel.rest_length)[1:]
    for tip, a in zip(tips, [0.0, 1.256, 2.512, 3.768, 5.024], strict=True):
        np.testing.assert_allclose(tip, [100 * math.cos(a), 100 * math.sin(a)], atol=1e-9)


def test_snake_root_is_absolute_and_the_chain_accumulates_angles():
    skel = bones.load(data_file("gpwiki", "snakeSkel.txt")).skeleton
    assert skel.flags[0] == 3
    world = bones.fk(skel, skel.rest_pose())
    cumulative = np.cumsum(skel.rest_rotation)
    tip = np.zeros(2)
    for i in range(skel.n_bones):
        tip = tip + 50.0 * np.array([math.cos(cumulative[i]), math.sin(cumulative[i])])
        np.testing.assert_allclose(bones.tails(world, skel.rest_length)[i], tip, atol=1e-9)


def _flagged_skeleton(flags: int) -> bones.Skeleton:
    b = bones.SkeletonBuilder()
    b.add_child(None, 10, 20, 0.5, 30, 0, "Root")
    b.add_child("Root", 3, 4, 0.25, 10, 0, "Mid")
    b.add_child("Mid", 7, -2, 0.3, 5, flags, "Tip")
    return b.build()


@pytest.mark.parametrize("flags", [0, 1, 2, 3])
def test_absolute_angle_and_position_flags(flags):
    skel = _flagged_skeleton(flags)
    world = bones.fk(skel, skel.rest_pose())
    head, tail, angle = tutorial_heads_tails(skel)
    np.testing.assert_allclose(bones.heads(world), head, atol=1e-12)
    np.testing.assert_allclose(bones.tails(world, skel.rest_length), tail, atol=1e-12)
    if flags & 2:
        np.testing.assert_allclose(head[2], [7, -2])
    if flags & 1:
        assert angle[2] == pytest.approx(0.3)
    else:
        assert angle[2] == pytest.approx(0.5 + 0.25 + 0.3)


@given(st.lists(st.floats(-7, 7), min_size=11, max_size=11),
       st.lists(st.floats(0, 80), min_size=11, max_size=11))
def test_fk_of_any_pose_of_the_human_matches_the_hand_formula(angles, lengths):
    skel = tutorial.parse_skeleton(data_file("gpwiki", "humanSkel.txt").read_text()).skeleton
    pose = skel.rest_pose().replace(rotation=angles, length=lengths)
    world = bones.fk(skel, pose)
    head, tail, _ = tutorial_heads_tails(skel, np.array(angles), np.array(lengths))
    np.testing.assert_allclose(bones.heads(world), head, atol=1e-9)
    np.testing.assert_allclose(bones.tails(world, pose.length), tail, atol=1e-9)


def test_fk_is_batched_over_any_leading_shape():
    skel = bones.load(data_file("gpwiki", "humanSkel.txt")).skeleton
    rng = np.random.default_rng(3)
    angles = rng.uniform(-3, 3, size=(4, 5, skel.n_bones))
    pose = skel.rest_pose().broadcast_to((4, 5)).replace(rotation=angles)
    world = bones.fk(skel, pose)
    assert world.shape == (4, 5, skel.n_bones, 3, 3)
    for i, j in [(0, 0), (3, 4), (2, 1)]:
        np.testing.assert_allclose(world[i, j], bones.fk(skel, pose[i, j]), atol=1e-12)
        head, _, _ = tutorial_heads_tails(skel, angles[i, j])
        np.testing.assert_allclose(bones.heads(world[i, j]), head, atol=1e-9)
    out = np.empty_like(world)
    assert bones.fk(skel, pose, out=out) is out


def test_fk_out_of_the_wrong_shape_is_refused():
    skel = _flagged_skeleton(0)
    with pytest.raises(ValueError, match="out must be"):
        bones.fk(skel, skel.rest_pose(), out=np.empty((2, 3, 3)))


def test_fk_refuses_a_pose_of_another_skeleton():
    skel = _flagged_skeleton(0)
    other = bones.load(data_file("gpwiki", "starSkel.txt")).skeleton
    with pytest.raises(ValueError, match="bones"):
        bones.fk(skel, other.rest_pose())


def test_3d_fk_against_scipy_rotations():
    rng = np.random.default_rng(7)
    rot = Rotation.random(4, random_state=11)
    quat_xyzw = rot.as_quat()
    quat = np.concatenate([quat_xyzw[:, 3:], quat_xyzw[:, :3]], axis=1)
    offsets = rng.normal(size=(4, 3))
    lengths = np.array([2.0, 1.5, 0.0, 1.0])
    skel = bones.Skeleton(["a", "b", "c", "d"], [-1, 0, 1, 1], dim=3,
                          rest_translation=offsets, rest_rotation=quat, rest_length=lengths)
    world = bones.fk(skel, skel.rest_pose())
    # Independent: accumulate rotations and positions by hand with scipy.
    w_rot = [None] * 4
    w_pos = [None] * 4
    for i, p in enumerate(skel.parents):
        if p < 0:
            w_rot[i], w_pos[i] = rot[i], offsets[i]
        else:
            tip = w_pos[p] + w_rot[p].apply([lengths[p], 0, 0])
            w_pos[i] = tip + w_rot[p].apply(offsets[i])
            w_rot[i] = w_rot[p] * rot[i]
    for i in range(4):
        np.testing.assert_allclose(world[i, :3, :3], w_rot[i].as_matrix(), atol=1e-12)
        np.testing.assert_allclose(world[i, :3, 3], w_pos[i], atol=1e-12)
        np.testing.assert_allclose(bones.tails(world, lengths)[i],
                                   w_pos[i] + w_rot[i].apply([lengths[i], 0, 0]), atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("flags", [0, 1, 2, 3])
def test_pose_from_world_inverts_fk(dim, flags):
    rng = np.random.default_rng(flags + 10 * dim)
    n = 6
    parents = [-1, 0, 1, 1, 3, 0]
    if dim == 2:
        rotation = rng.uniform(-3, 3, size=(5, n))
    else:
        rotation = Rotation.random((5 * n), random_state=flags).as_quat()[:, [3, 0, 1, 2]]
        rotation = rotation.reshape(5, n, 4)
    skel = bones.Skeleton(list("abcdef"), parents, dim=dim,
                          rest_length=rng.uniform(0, 3, n), flags=[0, 0, flags, 0, flags, 0])
    pose = bones.Pose(rng.normal(size=(5, n, dim)), rotation,
                      rng.uniform(0.5, 2.0, size=(5, n, dim)), rng.uniform(0, 3, (5, n)))
    back = bones.pose_from_world(skel, bones.fk(skel, pose), pose.length)
    assert back.allclose(pose, atol=1e-9)


# --- the NumPy path, the serial and parallel kernels and the prepared FK agree ----------------

def _kernel_world(skel, pose, variant):
    """World matrices from one Numba FK variant ("serial" or "parallel"), called directly."""
    import sys

    from bones.pose import _kernels

    fk_module = sys.modules["bones.pose.fk"]
    n = int(np.prod(pose.shape, dtype=np.int64))
    out = np.empty((*pose.shape, skel.n_bones, skel.dim + 1, skel.dim + 1))
    pair = _kernels.FK2D if skel.dim == 2 else _kernels.FK3D
    getattr(pair, variant)(*fk_module._kernel_args(skel, pose, n),
                           out.reshape(n, skel.n_bones, skel.dim + 1, skel.dim + 1))
    return out


def _clip_poses(path, count, seed=0):
    asset = bones.load(path)
    clip = next(iter(asset.clips.values()))
    times = np.random.default_rng(seed).uniform(0, clip.duration, count)
    return asset.skeleton, clip.sample(times)


@pytest.mark.parametrize("path", [("gltf", "Fox.glb"), ("gltf", "CesiumMan.glb"),
                                  ("bvh", "01_01.bvh")])
def test_numpy_path_and_kernels_agree_on_real_clips(path):
    skel, pose = _clip_poses(data_file(*path), 50)
    ref = bones.pose.fk_numpy(skel, pose)
    scale = max(1.0, np.abs(ref).max())
    for variant in ("serial", "parallel"):
        np.testing.assert_allclose(_kernel_world(skel, pose, variant), ref,
                                   atol=1e-12 * scale, rtol=0)
    np.testing.assert_allclose(bones.fk(skel, pose), ref, atol=1e-12 * scale, rtol=0)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("flags", [0, 1, 2, 3])
def test_numpy_path_and_kernels_agree_with_flags_scale_and_lengths(dim, flags):
    rng = np.random.default_rng(flags + 4 * dim)
    n = 7
    parents = [-1, 0, 1, 1, 3, 0, 5]
    if dim == 2:
        rotation = rng.uniform(-4, 4, size=(6, n))
    else:
        rotation = Rotation.random(6 * n, random_state=flags).as_quat()[:, [3, 0, 1, 2]]
        rotation = rotation.reshape(6, n, 4)
    skel = bones.Skeleton(list("abcdefg"), parents, dim=dim, rest_length=rng.uniform(0, 3, n),
                          flags=[0, flags, 0, flags, flags, 0, 3 - flags])
    pose = bones.Pose(rng.normal(size=(6, n, dim)), rotation,
                      rng.uniform(-2.0, 2.0, size=(6, n, dim)), rng.uniform(0, 3, (6, n)))
    ref = bones.pose.fk_numpy(skel, pose)
    for variant in ("serial", "parallel"):
        np.testing.assert_allclose(_kernel_world(skel, pose, variant), ref, atol=1e-12, rtol=0)
    if dim == 2:   # and the tutorial's formula, bone by bone, for the one pose with unit scale
        one = pose[2].replace(scale=np.ones((n, 2)))
        skel_one = skel.replace(rest_translation=one.translation)
        head, tail, _ = tutorial_heads_tails(skel_one, one.rotation, one.length)
        world = bones.pose.fk_numpy(skel, one)
        np.testing.assert_allclose(bones.heads(world), head, atol=1e-12)
        np.testing.assert_allclose(bones.tails(world, one.length), tail, atol=1e-12)


def test_prepared_fk_matches_fk_and_keeps_its_buffer():
    skel, poses = _clip_poses(data_file("gltf", "Fox.glb"), 5, seed=3)
    prepared = bones.pose.FK(skel)
    first = prepared(poses[0])
    assert first is prepared.out and first.shape == (skel.n_bones, 4, 4)
    np.testing.assert_allclose(first, bones.pose.fk_numpy(skel, poses[0]), atol=1e-12, rtol=0)
    # the same pose object changed in place is seen on the next call
    pose = poses[1]
    prepared(pose)
    pose.rotation[...] = poses[2].rotation
    pose.translation[...] = poses[2].translation
    np.testing.assert_allclose(prepared(pose), bones.pose.fk_numpy(skel, poses[2]),
                               atol=1e-12, rtol=0)
    out = np.empty((skel.n_bones, 4, 4))
    assert prepared(poses[3], out=out) is out
    np.testing.assert_allclose(out, bones.pose.fk_numpy(skel, poses[3]), atol=1e-12, rtol=0)
    with pytest.raises(ValueError, match="out must be"):
        prepared(poses[3], out=np.empty((3, 4, 4)))
    with pytest.raises(ValueError, match="prepared for"):
        prepared(poses)                                  # a batch of 5, not one pose


def test_prepared_fk_of_a_batch_and_of_2d():
    skel = bones.load(data_file("gpwiki", "humanSkel.txt")).skeleton
    rng = np.random.default_rng(9)
    pose = skel.rest_pose().broadcast_to((3, 4)).replace(
        rotation=rng.uniform(-3, 3, (3, 4, skel.n_bones)))
    prepared = bones.pose.FK(skel, (3, 4))
    np.testing.assert_allclose(prepared(pose), bones.pose.fk_numpy(skel, pose), atol=1e-12)
    head, _, _ = tutorial_heads_tails(skel, pose.rotation[2, 1])
    np.testing.assert_allclose(bones.heads(prepared.out[2, 1]), head, atol=1e-9)


def test_fk_of_a_few_poses_does_not_load_numba():
    import subprocess
    import sys

    code = (
        "import sys, numpy as np, bones\n"
        "b = bones.SkeletonBuilder(dim=2)\n"
        "b.add_bone('a', None, length=2.0)\n"
        "b.add_bone('b', 'a', rotation=0.5, length=1.0)\n"
        "s = b.build()\n"
        "w = bones.fk(s, s.rest_pose().broadcast_to((3,)))\n"
        "assert np.allclose(bones.heads(w)[0, 1], [2.0, 0.0])\n"
        "print('numba' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "False"
