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


def _within_limits(angle, lo, hi, eps=1e-12):
    """Whether each angle is one of [lo, hi] modulo a full turn (any angle where the range
    spans a full turn), written here from the definition."""
    full = ~((hi - lo) < 2 * np.pi)
    mid = 0.5 * (np.where(full, 0, lo) + np.where(full, 0, hi))
    turns = np.round((angle - mid) / (2 * np.pi))
    a = angle - 2 * np.pi * turns
    return full | ((a >= lo - eps) & (a <= hi + eps))


@given(st.lists(st.tuples(st.integers(0, 15), st.floats(-4, 4)), min_size=1, max_size=30))
def test_limits_are_never_exceeded_by_any_sequence_of_rotations(moves):
    skel = human_skeleton()
    pose = skel.rest_pose()
    narrow = skel.max_angle - skel.min_angle < 2 * np.pi
    for bone, delta in moves:
        pose = bones.rotate(skel, pose, bone, delta)
        assert np.all(_within_limits(pose.rotation, skel.min_angle, skel.max_angle))
        # a range under a full turn holds the angle itself, not only its direction
        assert np.all(pose.rotation[narrow] >= skel.min_angle[narrow] - 1e-12)
        assert np.all(pose.rotation[narrow] <= skel.max_angle[narrow] + 1e-12)


def test_clamp_angle_twin_equals_the_kernel_on_random_angles():
    """The NumPy clamp the editor uses and the scalar kernel IK uses give the same angles,
    open and full-turn ranges included."""
    from bones.math import _scalar
    from bones.pose.edit import clamp_angle

    rng = np.random.default_rng(11)
    n = 5000
    angle = rng.uniform(-20, 20, n)
    lo = rng.uniform(-7, 7, n)
    hi = lo + rng.choice([rng.uniform(0, 7), 2 * np.pi, 0.0], n) * rng.uniform(0, 1.2, n)
    lo[::7], hi[::11] = -np.inf, np.inf
    twin = clamp_angle(angle, lo, hi)
    kernel = np.array([_scalar.clamp_angle(a, b, c)
                       for a, b, c in zip(angle, lo, hi, strict=True)])
    np.testing.assert_allclose(twin, kernel, rtol=0, atol=1e-12)
    assert np.all(_within_limits(twin, lo, hi, 1e-9))
    # the nearest allowed direction: no angle of [lo, hi] is nearer around the circle
    narrow = hi - lo < 2 * np.pi
    grid = lo[narrow, None] + (hi - lo)[narrow, None] * np.linspace(0, 1, 201)
    gap = np.abs(np.angle(np.exp(1j * (grid - angle[narrow, None]))))
    got = np.abs(np.angle(np.exp(1j * (twin[narrow] - angle[narrow]))))
    assert np.all(got <= gap.min(axis=1) + 1e-9)


@pytest.mark.parametrize("start, kept", [(2 * np.pi + 0.1, 0.1), (2 * np.pi + 0.7, 0.5),
                                         (-2 * np.pi - 0.9, -0.5), (0.3, 0.3)])
def test_editor_rotation_and_ik_agree_on_what_is_within_limits(start, kept):
    """A bone limited to ±0.5 whose angle is `start`: the arrow keys (rotate by 0) and an IK
    solve toward the tip where it already is both bring it to the same allowed angle."""
    from bones import ik

    b = bones.SkeletonBuilder(2)
    b.add_bone("arm", length=1.0, min_angle=-0.5, max_angle=0.5)
    b.add_bone("hand", "arm", length=0.5)
    skel = b.build()
    pose = skel.rest_pose().replace(rotation=[start, 0.0])
    edited = bones.rotate(skel, pose, "arm", 0.0)
    tip = bones.tails(bones.fk(skel, edited), edited.length)[-1]
    solved, result = ik.solve(skel, pose, "arm", "hand", tip)
    assert edited.rotation[0] == pytest.approx(kept, abs=1e-12)
    assert solved.rotation[0] == pytest.approx(kept, abs=1e-6) and result.reached


def test_clamp_angles_brings_a_batch_into_the_limits():
    skel = human_skeleton()
    rng = np.random.default_rng(0)
    pose = skel.rest_pose().broadcast_to((50,)).replace(
        rotation=rng.uniform(-6, 6, (50, skel.n_bones)))
    clamped = bones.clamp_angles(skel, pose)
    narrow = skel.max_angle - skel.min_angle < 2 * np.pi
    assert np.all(_within_limits(clamped.rotation, skel.min_angle, skel.max_angle))
    assert np.all((clamped.rotation[:, narrow] >= skel.min_angle[narrow])
                  & (clamped.rotation[:, narrow] <= skel.max_angle[narrow]))
    inside = (pose.rotation >= skel.min_angle) & (pose.rotation <= skel.max_angle)
    np.testing.assert_array_equal(clamped.rotation[inside], pose.rotation[inside])
    # an open or full-turn range leaves every angle as it is
    np.testing.assert_array_equal(clamped.rotation[:, ~narrow], pose.rotation[:, ~narrow])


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
