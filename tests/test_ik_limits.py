"""Joint limits hold for every solver: 2D angle ranges, 3D hinges and ball-and-sockets,
and the tutorial's knee that opens to 180 degrees and closes to no less than 20."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bones
from bones.ik import Chain, with_angle_limits, with_ball_socket, with_hinge
from bones.math import quaternion
from bones.samples import human_skeleton

METHODS = ["dls", "fabrik", "ccd", "two_bone", "aim"]
angles = st.floats(-3.0, 3.0)


def _wrapped_inside(angle, lo, hi, eps=1e-9):
    """Whether an angle equals one of [lo, hi] modulo a full turn."""
    mid = 0.5 * (lo + hi)
    a = mid + (angle - mid + np.pi) % (2 * np.pi) - np.pi
    return (a >= lo - eps) & (a <= hi + eps)


@settings(max_examples=40)
@given(lims=st.lists(st.tuples(angles, angles), min_size=3, max_size=3),
       target=st.tuples(st.floats(-4, 4), st.floats(-4, 4)), method=st.sampled_from(METHODS))
def test_2d_limits_never_exceeded(lims, target, method):
    b = bones.SkeletonBuilder(2)
    prev = None
    for i, (x, y) in enumerate(lims):
        prev = b.add_bone(f"b{i}", prev, length=1.0, rotation=0.5 * (x + y),
                          min_angle=min(x, y), max_angle=max(x, y))
    sk = b.build()
    root = "b2" if method == "aim" else "b0"
    pose, result = Chain(sk, root, "b2").solve(sk.rest_pose(), target, method)
    assert np.all(pose.rotation >= sk.min_angle - 1e-12)
    assert np.all(pose.rotation <= sk.max_angle + 1e-12)
    assert np.isfinite(result.error)


def _delta(sk, pose):
    return quaternion.multiply(quaternion.conjugate(sk.rest_rotation), pose.rotation)


def _twist_angle(delta, axis):
    p = np.einsum("...i,...i->...", delta[..., 1:], axis)
    return 2 * np.arctan2(p, delta[..., 0])


unit = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: np.linalg.norm(v) > 0.2)


@settings(max_examples=40)
@given(axis=unit, lo=angles, width=st.floats(0.0, 3.0), swing=st.floats(0.0, 3.1),
       rest_axis=unit, rest_angle=angles,
       target=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)),
       method=st.sampled_from(METHODS), kind=st.sampled_from(["hinge", "ball"]))
def test_3d_limits_never_exceeded(axis, lo, width, swing, rest_axis, rest_angle, target,
                                  method, kind):
    hi = lo + width
    b = bones.SkeletonBuilder(3)
    prev = None
    rest = quaternion.from_axis_angle(rest_axis, rest_angle)
    for i in range(3):
        prev = b.add_bone(f"b{i}", prev, length=1.0, rotation=rest)
    sk = b.build()
    for name in sk.names:
        sk = (with_hinge(sk, name, axis, lo, hi) if kind == "hinge"
              else with_ball_socket(sk, name, swing, lo, hi, axis=axis))
    root = "b2" if method == "aim" else "b0"
    pose, _ = Chain(sk, root, "b2").solve(sk.rest_pose(), target, method)
    chain = [2] if method == "aim" else [0, 1, 2]
    delta = _delta(sk, pose)[chain]
    a = np.asarray(axis) / np.linalg.norm(axis)
    twist = _twist_angle(delta, a)
    assert np.all(_wrapped_inside(twist, lo, hi, 1e-7))
    if kind == "hinge":
        v = delta[..., 1:]
        off_axis = v - np.outer(v @ a, a)
        assert np.all(np.linalg.norm(off_axis, axis=-1) < 1e-9)
    else:
        # the swing is the turn taking the limit axis to where the bone now points it
        moved = quaternion.rotate_vectors(delta, a)
        swung = np.arccos(np.clip(moved @ a, -1, 1))
        assert np.all(swung <= swing + 1e-7)


def _knee_angle(sk, pose):
    """The opening between thigh and shin, degrees: 180 straight, smaller folded."""
    world = bones.fk(sk, pose)
    hip, knee = bones.heads(world)[..., sk.index("LThigh"), :], \
        bones.heads(world)[..., sk.index("LShin"), :]
    ankle = bones.tails(world, pose.length)[..., sk.index("LShin"), :]
    u, v = hip - knee, ankle - knee
    cos = np.einsum("...i,...i->...", u, v) / (np.linalg.norm(u, axis=-1)
                                               * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


@pytest.mark.parametrize("method", ["dls", "fabrik", "ccd", "two_bone"])
def test_tutorial_knee_stays_within_20_to_180_degrees(method):
    sk = human_skeleton()
    sk = with_angle_limits(sk, "LShin", -np.radians(160), 0.0)  # opening 20..180 degrees
    sk = with_angle_limits(sk, "LThigh", -np.inf, np.inf)  # a free hip, to see the knee alone
    rng = np.random.default_rng(8)
    hip = bones.heads(bones.fk(sk, sk.rest_pose()))[sk.index("LThigh")]
    r = rng.uniform(0, 100, 400)
    phi = rng.uniform(-np.pi, np.pi, 400)
    targets = hip + np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)
    pose, result = Chain(sk, "LThigh", "LShin").solve(sk.rest_pose(), targets, method)
    opening = _knee_angle(sk, pose)
    assert np.all(opening >= 20 - 1e-6) and np.all(opening <= 180 + 1e-6)
    shin = pose.rotation[:, sk.index("LShin")]
    assert np.all((shin >= -np.radians(160) - 1e-12) & (shin <= 1e-12))
    # targets the limited knee can reach (not nearer the hip than its 20 degree fold) are
    # reached, with the knee bent its one allowed way
    a, b = sk.rest_length[sk.index("LThigh")], sk.rest_length[sk.index("LShin")]
    fold = np.sqrt(a * a + b * b - 2 * a * b * np.cos(np.radians(20)))
    easy = (r > fold + 1e-3) & (r < a + b - 1e-3)
    if method == "two_bone":
        assert np.all(result.reached[easy])
    else:
        assert np.mean(result.reached[easy]) > 0.9
    assert np.all(result.error[r < fold - 1] > 0.5)  # too near: the knee will not fold more


def test_limits_bend_two_bone_to_the_allowed_side():
    """A 2D knee that only bends clockwise takes that side even when asked for the other."""
    b = bones.SkeletonBuilder(2)
    b.add_bone("Thigh", length=1.0)
    b.add_bone("Shin", "Thigh", length=1.0, min_angle=-2.8, max_angle=0.0)
    sk = b.build()
    pose, result = Chain(sk, "Thigh", "Shin").solve(sk.rest_pose(), (1.2, 0.3), "two_bone",
                                                    bend=1.0)
    assert result.reached and -2.8 <= pose.rotation[1] <= 0.0


def test_3d_hinge_knee_reaches_its_workspace():
    """A 3D knee hinged about z (0..160 degrees of bend) under a free hip: every target
    between the folded and the straight leg is reached by two-bone, nearly all by the others,
    and the knee never leaves its hinge."""
    b = bones.SkeletonBuilder(3)
    b.add_bone("Thigh", length=1.0, rotation=quaternion.from_axis_angle((0, 0, 1), -np.pi / 2))
    b.add_bone("Shin", "Thigh", length=1.0)
    sk = with_hinge(b.build(), "Shin", (0, 0, 1), -np.radians(160), 0.0)
    rng = np.random.default_rng(9)
    d = rng.normal(size=(300, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    fold = 2 * np.sin(np.radians(10))
    targets = d * rng.uniform(fold + 0.01, 1.99, (300, 1))
    for method, share in (("two_bone", 1.0), ("dls", 1.0), (None, 1.0), ("fabrik", 0.9),
                          ("ccd", 0.9)):
        pose, result = Chain(sk, "Thigh", "Shin").solve(sk.rest_pose(), targets, method)
        assert np.mean(result.reached) >= share, method
        knee = pose.rotation[:, 1]
        assert np.allclose(knee[:, 1:3], 0, atol=1e-12)
        bend = 2 * np.arctan2(knee[:, 3], knee[:, 0])
        assert np.all((bend >= -np.radians(160) - 1e-9) & (bend <= 1e-9))


def _tip_distance(skeleton, pose, targets):
    """Distance from the chain's last tip to each target, from FK of the returned pose."""
    tips = bones.tails(bones.fk(skeleton, pose), pose.length)[:, -1]
    return np.linalg.norm(tips - targets, axis=-1)


@pytest.mark.parametrize("wanted, kept", [(2.0, 0.5), (-3.0, -1.0), (0.2, 0.2),
                                          (2 * np.pi + 0.1, 0.1), (-1.0 - 1e-15, -1.0)])
def test_a_2d_angle_goes_to_the_nearest_allowed_angle_modulo_a_turn(wanted, kept):
    """Aiming a bone limited to [-1, 0.5] at a direction: the angle it keeps is the one of
    [-1, 0.5] nearest the wanted direction around the circle (2.0 is 1.5 past 0.5 but 3.28
    short of -1 going round; -3.0 is 2 short of -1 and 2.78 past 0.5)."""
    b = bones.SkeletonBuilder(2)
    b.add_bone("arm", length=1.0, min_angle=-1.0, max_angle=0.5)
    sk = b.build()
    pose, _ = Chain(sk, "arm", "arm").solve(sk.rest_pose(), (np.cos(wanted), np.sin(wanted)),
                                            "aim")
    assert pose.rotation[0] == pytest.approx(kept, abs=1e-9)
    assert -1.0 <= pose.rotation[0] <= 0.5


@pytest.mark.parametrize("method", ["dls", "fabrik", "ccd", "two_bone"])
def test_2d_limited_results_describe_the_pose_returned(method):
    rng = np.random.default_rng(5)
    for trial in range(20):
        n = 2 if method == "two_bone" else int(rng.integers(2, 6))
        b = bones.SkeletonBuilder(2)
        parent = None
        for i in range(n):
            lo = rng.uniform(-3, 3)
            hi = lo + rng.uniform(0.1, 3)
            parent = b.add_bone(f"b{i}", parent, length=float(rng.uniform(0.3, 1.5)),
                                rotation=(lo + hi) / 2, min_angle=lo, max_angle=hi)
        skeleton = b.build()
        targets = rng.uniform(-4, 4, (50, 2))
        pose, result = Chain(skeleton, "b0", f"b{n - 1}").solve(skeleton.rest_pose(), targets,
                                                                method)
        actual = _tip_distance(skeleton, pose, targets)
        np.testing.assert_allclose(result.error, actual, atol=1e-6, err_msg=f"trial {trial}")
        assert not (result.reached & (actual > 1e-3)).any()


def test_3d_limited_two_bone_reports_the_error_of_the_pose_returned():
    b = bones.SkeletonBuilder(3)
    b.add_bone("Upper", length=1.0)
    b.add_bone("Fore", "Upper", length=1.0)
    skeleton = with_hinge(with_ball_socket(b.build(), "Upper", 0.8, -0.5, 0.5),
                          "Fore", (0, 0, 1), 0.0, 2.5)
    targets = np.random.default_rng(0).normal(size=(500, 3)) * 1.2
    for method in ("dls", "two_bone", "fabrik", "ccd"):
        pose, result = Chain(skeleton, "Upper", "Fore").solve(skeleton.rest_pose(), targets,
                                                              method)
        np.testing.assert_allclose(result.error, _tip_distance(skeleton, pose, targets),
                                   atol=1e-6, err_msg=method)
