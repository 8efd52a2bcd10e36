"""IK constraints on sampled poses: target points and bones, keyed mix, order, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.ik import IKConstraint, apply_constraints, sample_with_ik, solve


def _rig() -> bones.Skeleton:
    b = bones.SkeletonBuilder(2)
    b.add_bone("Root")
    b.add_bone("Thigh", "Root", rotation=-1.4, length=1.0)
    b.add_bone("Shin", "Thigh", rotation=-0.2, length=1.0)
    b.add_bone("Target", "Root", translation=(0.5, -1.5))
    b.add_bone("LegIK", "Root")  # a control bone whose x carries the mix
    return b.build()


def _ankle(sk, pose):
    return bones.tails(bones.fk(sk, pose), pose.length)[..., sk.index("Shin"), :]


def test_point_target_matches_solve():
    sk = _rig()
    c = IKConstraint("Thigh", "Shin", target=(0.8, -1.2), method="two_bone", bend=-1)
    pose, (result,) = apply_constraints(sk, sk.rest_pose(), [c])
    direct, _ = solve(sk, sk.rest_pose(), "Thigh", "Shin", (0.8, -1.2), "two_bone", bend=-1)
    assert np.array_equal(pose.rotation, direct.rotation) and result.reached


def test_mix_zero_keeps_pose_and_half_is_halfway():
    sk = _rig()
    rest = sk.rest_pose()
    full, _ = apply_constraints(sk, rest, [IKConstraint("Thigh", "Shin", target=(1.0, -1.0))])
    none, _ = apply_constraints(sk, rest, [IKConstraint("Thigh", "Shin", target=(1.0, -1.0),
                                                        mix=0.0)])
    half, _ = apply_constraints(sk, rest, [IKConstraint("Thigh", "Shin", target=(1.0, -1.0),
                                                        mix=0.5)])
    assert none.allclose(rest)
    assert np.allclose(half.rotation, 0.5 * (rest.rotation + full.rotation))


def test_target_bone_and_mix_keyed_in_a_clip():
    sk = _rig()
    clip = bones.Clip("step", sk, [
        bones.Track("Target", "translation", [0.0, 1.0], [[0.5, -1.5], [1.0, -1.0]]),
        bones.Track("LegIK", "x", [0.0, 1.0], [1.0, 0.0]),
    ])
    c = IKConstraint("Thigh", "Shin", target_bone="Target", method="two_bone",
                     mix_from=("LegIK", "x"))
    times = np.array([0.0, 0.5, 1.0])
    pose, (result,) = sample_with_ik(clip, times, [c])
    sampled = clip.sample(times)
    target = bones.heads(bones.fk(sk, sampled))[:, sk.index("Target")]
    # t=0: mix 1, the ankle on the keyed target; t=1: mix 0, the animation untouched
    assert np.allclose(_ankle(sk, pose[0]), target[0], atol=1e-9)
    assert pose[2].allclose(sampled[2])
    solved, _ = solve(sk, sampled[1], "Thigh", "Shin", target[1], "two_bone")
    assert np.allclose(pose.rotation[1], 0.5 * (sampled.rotation[1] + solved.rotation))
    assert result.error.shape == (3,)


def test_constraints_apply_in_order():
    sk = _rig()
    first = IKConstraint("Thigh", "Shin", target=(1.0, -1.0), method="two_bone")
    second = IKConstraint("Thigh", "Shin", target=(-0.5, -1.6), method="two_bone")
    pose, results = apply_constraints(sk, sk.rest_pose(), [first, second])
    assert np.allclose(_ankle(sk, pose), (-0.5, -1.6), atol=1e-9) and len(results) == 2
    pose, _ = apply_constraints(sk, sk.rest_pose(), [second, first])
    assert np.allclose(_ankle(sk, pose), (1.0, -1.0), atol=1e-9)


@pytest.mark.parametrize("kwargs, message", [
    ({}, "exactly one of target and target_bone"),
    ({"target": (1, 1), "target_bone": "Target"}, "exactly one"),
    ({"target_bone": "Nope"}, "'Nope'"),
    ({"target_bone": "Shin"}, "hangs from the chain"),
    ({"target": (1, 1), "mix": 1.5}, "mix"),
    ({"target": (1, 1), "mix_from": ("LegIK", "angle")}, "channel"),
    ({"target": (1, 1), "mix_from": "LegIK"}, r"mix_from must be a \(bone, channel\) pair"),
    ({"target": (np.nan, 1)}, "not finite"),
])
def test_bad_constraints(kwargs, message):
    sk = _rig()
    with pytest.raises(ValueError, match=message):
        apply_constraints(sk, sk.rest_pose(), [IKConstraint("Thigh", "Shin", **kwargs)])
