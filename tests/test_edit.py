"""The tutorial's moves: the puppet to a point, rotation within limits, length, read-back."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import bones
from bones.samples import human_skeleton

from conftest import data_file


@pytest.fixture(scope="module")
def human():
    return bones.load(data_file("gpwiki", "humanSkel.txt")).skeleton


def _points(skel, pose):
    world = bones.fk(skel, pose)
    return bones.heads(world), bones.tails(world, pose.length)


@pytest.mark.parametrize("bone", ["Back", "LLeg", "RArm", "Root", "Head"])
def test_rotating_a_bone_moves_exactly_its_subtree_and_keeps_lengths(human, bone):
    pose = human.rest_pose()
    turned = bones.rotate(human, pose, bone, 0.4)
    h0, t0 = _points(human, pose)
    h1, t1 = _points(human, turned)
    inside = np.zeros(human.n_bones, bool)
    inside[list(human.subtree(bone))] = True
    moved = np.any(np.abs(t1 - t0) > 1e-9, axis=1)
    # Every tail below the bone moves (the human has no zero-length bones below Root) ...
    expected = inside & (human.rest_length > 0)
    np.testing.assert_array_equal(moved, expected)
    # ... nothing outside it moves, and every bone keeps its length.
    np.testing.assert_allclose(h1[~inside], h0[~inside], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(t1 - h1, axis=1), human.rest_length, atol=1e-9)
    b = human.index(bone)
    assert turned.rotation[b] == pytest.approx(pose.rotation[b] + 0.4)


def test_rotation_is_clamped_to_the_bones_limits():
    skel = human_skeleton()
    knee = skel.index("LShin")
    pose = skel.rest_pose()
    for _ in range(100):
        pose = bones.rotate(skel, pose, knee, -0.1)
    assert pose.rotation[knee] == pytest.approx(skel.min_angle[knee])
    for _ in range(100):
        pose = bones.rotate(skel, pose, knee, +0.1)
    assert pose.rotation[knee] == pytest.approx(skel.max_angle[knee])


@given(st.lists(st.tuples(st.integers(0, 15), st.floats(-4, 4)), min_size=1, max_size=30))
def test_limits_are_never_exceeded_by_any_sequence_of_rotations(moves):
    skel = human_skeleton()
    pose = skel.rest_pose()
    for bone, delta in moves:
        pose = bones.rotate(skel, pose, bone, delta)
        assert np.all(pose.rotation >= skel.min_angle - 1e-12)
        assert np.all(pose.rotation <= skel.max_angle + 1e-12)


def test_clamp_angles_brings_a_batch_into_the_limits():
    skel = human_skeleton()
    rng = np.random.default_rng(0)
    pose = skel.rest_pose().broadcast_to((50,)).replace(
        rotation=rng.uniform(-6, 6, (50, skel.n_bones)))
    clamped = bones.clamp_angles(skel, pose)
    assert np.all((clamped.rotation >= skel.min_angle) & (clamped.rotation <= skel.max_angle))
    inside = (pose.rotation >= skel.min_angle) & (pose.rotation <= skel.max_angle)
    np.testing.assert_array_equal(clamped.rotation[inside], pose.rotation[inside])


def test_move_the_puppet_to_a_point_moves_everything_rigidly(human):
    pose = human.rest_pose()
    moved = bones.move_to(human, pose, (37.0, -12.5))
    h0, t0 = _points(human, pose)
    h1, t1 = _points(human, moved)
    np.testing.assert_allclose(h1[0], [37.0, -12.5])
    np.testing.assert_allclose(h1 - h0, np.broadcast_to([37.0, -12.5], h0.shape), atol=1e-12)
    np.testing.assert_allclose(t1 - t0, np.broadcast_to([37.0, -12.5], t0.shape), atol=1e-12)


def test_move_a_child_bone_puts_its_head_on_the_point(human):
    pose = bones.rotate(human, human.rest_pose(), "Back", 0.7)
    moved = bones.move_to(human, pose, (5.0, 6.0), bone="LLeg")
    heads, _ = _points(human, moved)
    np.testing.assert_allclose(heads[human.index("LLeg")], [5.0, 6.0], atol=1e-12)


def test_set_length_never_negative(human):
    pose = bones.set_length(human, human.rest_pose(), "Head", 12.5)
    assert pose.length[human.index("Head")] == 12.5
    with pytest.raises(ValueError, match=r"'Head'.*>= 0"):
        bones.set_length(human, pose, "Head", -0.1)
    with pytest.raises(ValueError, match="finite"):
        bones.set_length(human, pose, "Head", float("nan"))


def test_bone_state_reads_everything_back(human):
    pose = bones.set_angle(human, human.rest_pose(), "LArm", 0.25)
    pose = bones.set_length(human, pose, "LArm", 33.0)
    state = bones.bone_state(human, pose, "LArm")
    assert state.name == "LArm" and state.parent == "Root" and state.id == 7
    assert state.rotation == 0.25 and state.length == 33.0
    assert state.head == (0.0, 0.0)
    assert state.tail == pytest.approx((33 * np.cos(0.25), 33 * np.sin(0.25)))


def test_3d_rotation_about_a_local_axis():
    skel = bones.Skeleton(["a", "b"], [-1, 0], dim=3, rest_length=[1.0, 1.0])
    pose = bones.rotate(skel, skel.rest_pose(), "a", np.pi / 2, axis=(0, 0, 1))
    tips = bones.tails(bones.fk(skel, pose), pose.length)
    np.testing.assert_allclose(tips, [[0, 1, 0], [0, 2, 0]], atol=1e-12)
