"""One unbatched pose toward one point with no options (the game-loop and mouse-drag call):
its lane into the kernel gives what the batched path gives, follows the pose's arrays as they
change, hands back arrays of its own, is safe from several threads, and keeps one prepared
chain per skeleton and chain."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import bones
from bones import ik
from bones.ik.chain import prepared_chain
from bones.ik.samples import ball_chain, hinge_chain, pose_within_limits, tip_positions
from bones.math import quaternion
from test_ik_solvers import _line


def _hanging_arm() -> bones.Skeleton:
    """A three-bone arm under a turned, scaled, offset body: its frame comes from bones.fk."""
    b = bones.SkeletonBuilder(3)
    b.add_bone("Body", translation=(1, 2, 3), scale=(2, 2, 2), length=0.5,
               rotation=quaternion.from_axis_angle((0, 1, 1), 0.7))
    b.add_bone("A", "Body", length=1.0, translation=(0, 0.2, 0))
    b.add_bone("B", "A", length=1.0)
    b.add_bone("C", "B", length=1.0)
    return b.build()


def _batched(chain: ik.Chain, pose: bones.Pose, target: np.ndarray, method: str | None):
    """The same solve through the batched path: a batch of one pose and one target."""
    one = bones.Pose(pose.translation[None], pose.rotation[None], pose.scale[None],
                     pose.length[None])
    solved, result = chain.solve(one, target[None], method)
    return solved[0], result


CASES = [
    ("6 hinges", lambda: hinge_chain(6), "b0", "b5", ("dls", "fabrik", "ccd", "aim")),
    ("3 balls", lambda: ball_chain(3), "b0", "b2", ("dls", "fabrik", "ccd", "two_bone")),
    ("2D knee", lambda: _line(2, [1.0, 0.8, 0.5]).with_angle_limits("b1", -2.5, 0.0), "b0",
     "b2", ("dls", "fabrik", "ccd", "two_bone", "aim")),
    ("hanging arm", _hanging_arm, "A", "C", ("dls", "fabrik", "ccd", "two_bone", "aim")),
]


@pytest.mark.parametrize("name, make, root, tip, methods", CASES, ids=[c[0] for c in CASES])
def test_one_call_equals_the_batched_path(name, make, root, tip, methods):
    sk = make()
    chain = ik.Chain(sk, root, tip)
    rng = np.random.default_rng(5)
    start = sk.rest_pose()
    if sk.dim == 3:
        rot = start.rotation.copy()
        rot[chain.ids[1:]] = quaternion.normalize(rng.normal(size=(len(chain) - 1, 4)))
        start = start.replace(rotation=rot)
    head = bones.heads(bones.fk(sk, start))[chain.ids[0]]
    targets = head + rng.normal(size=(4, sk.dim)) * 1.2
    for method in (None, *methods):
        for target in targets:
            pose, result = chain.solve(start, target, method)
            other, expected = _batched(chain, start, target, method)
            np.testing.assert_array_equal(pose.rotation, other.rotation)
            assert pose.rotation.shape == start.rotation.shape
            assert result.method == (method or chain.default_method)
            assert result.error == expected.error[0]
            assert result.iterations == expected.iterations[0]
            assert result.reachable == expected.reachable[0]
            assert result.reached == (result.error <= 1e-4)
            # independent of both: the tip by bones.fk is `error` from the target
            if method != "aim":
                tip_at = bones.tails(bones.fk(sk, pose), pose.length)[chain.ids[-1]]
                assert np.linalg.norm(tip_at - target) == pytest.approx(result.error, abs=1e-9)
            for field in ("translation", "scale", "length"):
                np.testing.assert_array_equal(getattr(pose, field), getattr(start, field))


def test_one_call_follows_the_pose_arrays_as_they_change():
    """The lane keeps views of the last pose's arrays: changes made in place are seen, new
    arrays are taken up, and arrays it cannot hand over as they are (Fortran order, another
    dtype) go the general way, all with the answers of a fresh chain on a fresh pose."""
    sk = hinge_chain(5)
    chain = ik.Chain(sk, "b0", "b4")
    poses = pose_within_limits(sk, 3, np.random.default_rng(9))
    target = tip_positions(sk, pose_within_limits(sk, 1, np.random.default_rng(10)))[0]

    def fresh(p: bones.Pose):
        return ik.Chain(sk, "b0", "b4").solve(p.copy(), target)

    pose = poses[0].copy()
    chain.solve(pose, target)
    pose.rotation[...] = poses[1].rotation  # in place
    got, res = chain.solve(pose, target)
    want, expected = fresh(poses[1])
    np.testing.assert_array_equal(got.rotation, want.rotation)
    assert res.error == expected.error and res.iterations == expected.iterations
    pose.rotation = poses[2].rotation.copy()  # a new array
    got, _ = chain.solve(pose, target)
    np.testing.assert_array_equal(got.rotation, fresh(poses[2])[0].rotation)
    pose.translation = np.asfortranarray(pose.translation)  # not C order
    assert not pose.translation.flags.c_contiguous
    got, _ = chain.solve(pose, target)
    np.testing.assert_array_equal(got.rotation, fresh(poses[2])[0].rotation)
    pose.length = pose.length.astype(np.float32)
    got, _ = chain.solve(pose, target)
    np.testing.assert_array_equal(got.rotation, fresh(poses[2])[0].rotation)


def test_one_call_hands_back_arrays_of_its_own():
    sk = hinge_chain(4)
    rest = sk.rest_pose()
    before = [a.copy() for a in (rest.rotation, rest.translation, rest.scale, rest.length)]
    first, _ = ik.solve(sk, rest, "b0", "b3", np.array([1.0, 2.0, 0.5]))
    kept = first.rotation.copy()
    second, _ = ik.solve(sk, rest, "b0", "b3", np.array([2.0, -1.0, 1.0]))
    np.testing.assert_array_equal(first.rotation, kept)  # not overwritten by the next call
    assert not np.array_equal(first.rotation, second.rotation)
    for field in ("rotation", "translation", "scale", "length"):
        assert not np.shares_memory(getattr(first, field), getattr(rest, field))
        assert not np.shares_memory(getattr(first, field), getattr(second, field))
        assert getattr(first, field).flags.c_contiguous and getattr(first, field).flags.writeable
    first.translation[0] = 7.0
    for a, b in zip(before, (rest.rotation, rest.translation, rest.scale, rest.length),
                    strict=True):
        np.testing.assert_array_equal(a, b)


def test_one_call_from_several_threads_matches_one_thread():
    sk = hinge_chain(6)
    rest = sk.rest_pose()
    targets = tip_positions(sk, pose_within_limits(sk, 120, np.random.default_rng(3)))

    def solve(i: int):
        pose, result = ik.solve(sk, rest, "b0", "b5", targets[i])
        return pose.rotation, result.error

    alone = [solve(i) for i in range(len(targets))]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(solve, range(len(targets))))
    for (r1, e1), (r2, e2) in zip(alone, together, strict=True):
        np.testing.assert_array_equal(r1, r2)
        assert e1 == e2


def test_solve_keeps_one_prepared_chain_per_skeleton_and_chain():
    sk = hinge_chain(3)
    ik.solve(sk, sk.rest_pose(), "b0", "b2", (1.0, 1.0, 0.0))
    kept = prepared_chain(sk, "b0", "b2")
    assert prepared_chain(sk, "b0", "b2") is kept
    assert prepared_chain(sk, "b1", "b2") is not kept
    # another skeleton (here: a tighter limit) has its own chain, solved within its limits
    tight = sk.with_hinge("b0", (0, 0, 1), -0.1, 0.1)
    assert prepared_chain(tight, "b0", "b2") is not kept
    target = np.array([0.0, 2.5, 0.0])  # straight up: needs b0 at about +1 rad
    _, loose = ik.solve(sk, sk.rest_pose(), "b0", "b2", target)
    pose, held = ik.solve(tight, tight.rest_pose(), "b0", "b2", target)
    angle = 2 * np.arctan2(pose.rotation[0, 3], pose.rotation[0, 0])
    assert loose.reached and not held.reached and abs(angle) <= 0.1 + 1e-12
    # bones by id solve as by name
    by_id, _ = ik.solve(sk, sk.rest_pose(), 0, 2, target)
    by_name, _ = ik.solve(sk, sk.rest_pose(), "b0", "b2", target)
    np.testing.assert_array_equal(by_id.rotation, by_name.rotation)


def test_one_call_bad_values_name_the_value():
    sk = hinge_chain(3)
    rest = sk.rest_pose()
    with pytest.raises(ValueError, match=r"target \[1.0, nan, 0.0\].*not finite"):
        ik.solve(sk, rest, "b0", "b2", np.array([1.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match=r"must have shape \(\.\.\., 3\), got \(2,\)"):
        ik.solve(sk, rest, "b0", "b2", np.array([1.0, 2.0]))
    pose = rest.copy()
    ik.solve(sk, pose, "b0", "b2", np.array([1.0, 1.0, 1.0]))  # the lane now keeps pose's views
    pose.rotation[1] = 0.0
    with pytest.raises(ValueError, match=r"bone 'b1': pose rotation \[0.0, 0.0, 0.0, 0.0\] is "
                                         "a zero quaternion"):
        ik.solve(sk, pose, "b0", "b2", np.array([1.0, 1.0, 1.0]))
    pose.rotation[1] = [1, 0, 0, 0]
    pose.length[2] = -0.5
    with pytest.raises(ValueError, match=r"bone 'b2': pose length -0.5 is negative"):
        ik.solve(sk, pose, "b0", "b2", np.array([1.0, 1.0, 1.0]))
    pose.length[2] = np.nan
    with pytest.raises(ValueError, match=r"bone 'b2': pose length nan is not finite"):
        ik.solve(sk, pose, "b0", "b2", np.array([1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match=r"unknown IK method 'dsl'"):
        ik.solve(sk, rest, "b0", "b2", np.array([1.0, 1.0, 1.0]), "dsl")
    _, result = ik.solve(sk, rest, "b0", "b2", np.array([1, 1, 1]))  # whole numbers are fine
    assert np.isfinite(result.error)
