"""The damped least-squares solver: closed forms, SciPy's bounded least squares, reach rates
on limited chains, early stops, the default method, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones import ik
from bones.ik.samples import ball_chain, hinge_chain, pose_within_limits, tip_positions
from bones.math import quaternion
from bones.skeleton import LIMIT_HINGE
from test_ik_solvers import _line


# ------------------------------------------------------------------ closed forms
def test_dls_two_bones_2d_matches_the_law_of_cosines():
    a, b = 1.3, 0.8
    sk = _line(2, [a, b])
    rng = np.random.default_rng(21)
    r = rng.uniform(abs(a - b) + 0.05, a + b - 0.05, 300)
    phi = rng.uniform(-np.pi, np.pi, 300)
    targets = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)
    start = sk.rest_pose().replace(rotation=[0.0, 0.3])  # bent, so the elbow has a side
    pose, result = ik.Chain(sk, "b0", "b1").solve(start, targets, "dls", tolerance=1e-11)
    assert result.all_reached and result.method == "dls"
    elbow = np.arccos((r**2 - a**2 - b**2) / (2 * a * b))  # closed form, either side
    got = np.angle(np.exp(1j * pose.rotation[:, 1]))
    np.testing.assert_allclose(np.abs(got), elbow, atol=1e-8)
    shoulder = phi - np.arctan2(b * np.sin(got), a + b * np.cos(got))
    np.testing.assert_allclose(np.cos(pose.rotation[:, 0] - shoulder), 1.0, atol=1e-12)
    np.testing.assert_allclose(tip_positions(sk, pose), targets, atol=1e-10)


def test_dls_two_bones_3d_matches_the_law_of_cosines():
    a, b = 1.0, 1.4
    sk = _line(3, [a, b])
    rng = np.random.default_rng(22)
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = rng.uniform(0.5, 2.35, 200)
    targets = d * r[:, None]
    start = sk.rest_pose().replace(rotation=[[1, 0, 0, 0],
                                             quaternion.from_axis_angle((0, 1, 1), 0.4)])
    pose, result = ik.solve(sk, start, "b0", "b1", targets, "dls", tolerance=1e-11)
    assert result.all_reached
    world = bones.fk(sk, pose)
    mid = bones.heads(world)[:, 1]
    np.testing.assert_allclose(np.linalg.norm(mid, axis=1), a, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(targets - mid, axis=1), b, atol=1e-9)
    # the angle at the middle joint, from the law of cosines
    u, v = -mid, targets - mid
    inner = np.arccos(np.einsum("ij,ij->i", u, v) / (a * np.linalg.norm(v, axis=1)))
    np.testing.assert_allclose(np.cos(inner), (a**2 + b**2 - r**2) / (2 * a * b), atol=1e-8)


# ------------------------------------------------------------------ SciPy least squares
def _hinge_tip(angles: np.ndarray) -> np.ndarray:
    """The tip of hinge_chain(n) written out here: bone i turns about z (even) or y (odd) and
    has length 1 along its own +x."""
    rot = np.eye(3)
    head = np.zeros(3)
    for i, t in enumerate(angles):
        c, s = np.cos(t), np.sin(t)
        turn = (np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) if i % 2 == 0
                else np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]))
        rot = rot @ turn
        head = head + rot[:, 0]
    return head


@pytest.mark.parametrize("n", [3, 6])
def test_dls_is_as_good_as_scipy_bounded_least_squares_on_hinge_chains(n):
    from scipy.optimize import least_squares

    sk = hinge_chain(n, limit=1.5)
    rng = np.random.default_rng(30 + n)
    reachable = tip_positions(sk, pose_within_limits(sk, 20, rng))
    anywhere = rng.normal(size=(20, 3)) * n * 0.6  # many of these the limits cannot reach
    targets = np.concatenate([reachable, anywhere])
    pose, result = ik.Chain(sk, "b0", f"b{n - 1}").solve(sk.rest_pose(), targets,
                                                         tolerance=1e-9)
    assert result.method == "dls"
    ours = np.linalg.norm(tip_positions(sk, pose) - targets, axis=-1)
    np.testing.assert_allclose(ours, result.error, atol=1e-9)
    theirs = np.array([
        np.linalg.norm(least_squares(lambda x, t=t: _hinge_tip(x) - t, np.zeros(n),
                                     bounds=(-1.5, 1.5), xtol=1e-14, ftol=1e-14).fun)
        for t in targets])
    # the same forward kinematics: scipy's answer evaluated by bones' FK is the same distance
    assert np.mean(ours <= theirs + 1e-6) >= 0.9
    assert np.all(ours[:20] <= 1e-9)  # every in-limit target reached
    # the hinge angles stay within ±1.5
    angle = 2 * np.arctan2(np.linalg.norm(pose.rotation[..., 1:], axis=-1), pose.rotation[..., 0])
    assert np.all(angle <= 1.5 + 1e-9)


# ------------------------------------------------------------------ reach rates
@pytest.mark.parametrize("make, name", [(lambda: hinge_chain(3), "3 hinges"),
                                        (lambda: hinge_chain(6), "6 hinges"),
                                        (lambda: ball_chain(3), "3 ball-and-sockets"),
                                        (lambda: ball_chain(6), "6 ball-and-sockets")])
def test_default_solve_reaches_95_percent_of_in_limit_targets(make, name):
    """Targets are tips of random poses within the limits (fixed seed); from the straight rest
    pose, ik.solve with no method and its default iterations reaches >= 95% of them within
    the default tolerance, and every solved pose keeps the limits."""
    sk = make()
    rng = np.random.default_rng(40)
    targets = tip_positions(sk, pose_within_limits(sk, 400, rng))
    pose, result = ik.solve(sk, sk.rest_pose(), "b0", f"b{sk.n_bones - 1}", targets)
    assert result.method == "dls"
    rate = np.mean(result.reached)
    assert rate >= 0.95, f"{name}: {rate:.1%}"
    np.testing.assert_allclose(np.linalg.norm(tip_positions(sk, pose) - targets, axis=-1),
                               result.error, atol=1e-9)
    delta = quaternion.multiply(quaternion.conjugate(sk.rest_rotation), pose.rotation)
    axis = sk.limit_axis
    if sk.limit_kind[0] == LIMIT_HINGE:
        off_axis = delta[..., 1:] - np.einsum("...i,...i->...", delta[..., 1:], axis)[..., None] \
            * axis
        assert np.all(np.linalg.norm(off_axis, axis=-1) < 1e-9)
        twist = 2 * np.arctan2(np.einsum("...i,...i->...", delta[..., 1:], axis), delta[..., 0])
        assert np.all(np.abs(np.angle(np.exp(1j * twist))) <= 1.5 + 1e-9)
    else:
        moved = quaternion.rotate_vectors(delta, axis)
        swung = np.arccos(np.clip(np.einsum("...i,...i->...", moved, axis), -1, 1))
        assert np.all(swung <= sk.limit_swing + 1e-7)


def test_fabrik_and_ccd_fall_short_on_the_same_hinge_targets():
    """What the default replaces: the geometric solvers stall on hinge limits."""
    sk = hinge_chain(6)
    targets = tip_positions(sk, pose_within_limits(sk, 400, np.random.default_rng(40)))
    for method in ("fabrik", "ccd"):
        _, result = ik.solve(sk, sk.rest_pose(), "b0", "b5", targets, method)
        assert np.mean(result.reached) < 0.9, method


# ------------------------------------------------------------------ early stops
@pytest.mark.parametrize("method", ["dls", "fabrik", "ccd"])
def test_a_target_the_limits_block_stops_early(method):
    """A target within reach but outside what ±0.3 rad hinges allow: even with 10**7
    iterations allowed the solver stops once the error stops shrinking, and says so."""
    sk = hinge_chain(4, limit=0.3)
    targets = np.array([[-1.0, 0.5, 0.0], [0.5, 2.5, 0.3], [1.0, -1.0, -1.0]])
    _, result = ik.solve(sk, sk.rest_pose(), "b0", "b3", targets, method,
                         max_iterations=10**7)
    assert not np.any(result.reached)
    assert np.all(result.iterations < 2000), result.iterations


def test_unreachable_target_stops_early_and_points_the_chain():
    sk = _line(3, [1.0, 0.5, 0.7])
    target = np.array([3.0, 4.0, 2.0])
    _, result = ik.solve(sk, sk.rest_pose(), "b0", "b2", target, "dls",
                         max_iterations=10**7)
    assert not result.reached and not result.reachable and result.iterations < 2000
    assert result.error == pytest.approx(np.linalg.norm(target) - 2.2, abs=1e-4)


# ------------------------------------------------------------------ default method, batches
def test_default_method_per_chain():
    free2 = _line(3, [1.0, 1.0])
    assert ik.Chain(free2, "b0", "b1").default_method == "two_bone"
    _, result = ik.solve(free2, free2.rest_pose(), "b0", "b1", (0.5, 1.0, 0.2))
    assert result.method == "two_bone" and result.reached
    limited2 = free2.with_hinge("b1", (0, 0, 1), -2.0, 0.0)
    assert ik.Chain(limited2, "b0", "b1").default_method == "dls"
    assert ik.Chain(_line(2, [1, 1, 1]), "b0", "b2").default_method == "dls"
    knee = _line(2, [1.0, 1.0]).with_angle_limits("b1", -2.5, 0.0)
    assert ik.Chain(knee, "b0", "b1").default_method == "dls"


def test_dls_batched_equals_one_at_a_time():
    sk = hinge_chain(5)
    targets = np.random.default_rng(8).normal(size=(60, 3)) * 2
    chain = ik.Chain(sk, "b0", "b4")
    batch, res = chain.solve(sk.rest_pose(), targets, "dls")
    for i in (0, 17, 59):
        one, r1 = chain.solve(sk.rest_pose(), targets[i], "dls")
        np.testing.assert_array_equal(one.rotation, batch.rotation[i])
        assert r1.error == res.error[i] and r1.iterations == res.iterations[i]


def test_poses_and_targets_broadcast_against_each_other():
    sk = hinge_chain(3)
    rng = np.random.default_rng(12)
    four = pose_within_limits(sk, 4, rng)
    poses = bones.Pose(four.translation[:, None], four.rotation[:, None], four.scale[:, None],
                       four.length[:, None])  # batch (4, 1)
    targets = tip_positions(sk, pose_within_limits(sk, 3, rng))  # batch (3,)
    pose, result = ik.solve(sk, poses, "b0", "b2", targets)
    assert pose.shape == (4, 3) and result.error.shape == (4, 3)
    assert pose.translation.shape == (4, 3, 3, 3) and pose.length.shape == (4, 3, 3)
    np.testing.assert_allclose(np.linalg.norm(tip_positions(sk, pose) - targets, axis=-1),
                               result.error, atol=1e-9)
    for i, j in ((0, 0), (3, 2)):
        one, r = ik.solve(sk, poses[i, 0], "b0", "b2", targets[j])
        np.testing.assert_array_equal(one.rotation, pose.rotation[i, j])
        assert r.error == result.error[i, j]


def test_dls_chain_below_moved_scaled_parents_and_an_absolute_root():
    """The chain's frame comes from bones.fk: a turned, scaled, offset parent in 3D, and in 2D
    a chain root with the absolute-angle flag under a turned parent."""
    b = bones.SkeletonBuilder(3)
    b.add_bone("Base", translation=(1, 2, 3), scale=(2, 2, 2), length=0.5,
               rotation=quaternion.from_axis_angle((0, 1, 1), 0.7))
    b.add_bone("A", "Base", length=1.0, translation=(0, 0.2, 0))
    b.add_bone("B", "A", length=1.0)
    b.add_bone("C", "B", length=1.0, scale=(0.5, 0.5, 0.5))
    sk = b.build()
    rest = sk.rest_pose()
    rng = np.random.default_rng(6)
    rot = np.array(np.broadcast_to(rest.rotation, (40, 4, 4)))
    rot[:, 1:] = quaternion.normalize(rng.normal(size=(40, 3, 4)))
    targets = tip_positions(sk, rest.replace(rotation=rot))
    pose, result = ik.solve(sk, rest, "A", "C", targets, "dls", tolerance=1e-8)
    assert result.all_reached
    np.testing.assert_allclose(tip_positions(sk, pose), targets, atol=1e-8)

    b = bones.SkeletonBuilder(2)
    b.add_bone("Body", rotation=1.0, translation=(2.0, 1.0), length=3.0)
    b.add_bone("Arm", "Body", rotation=0.2, length=1.0, flags=bones.ABSOLUTE_ANGLE)
    b.add_bone("Hand", "Arm", length=0.8)
    sk2 = b.build()
    body = bones.fk(sk2, sk2.rest_pose())[0]
    arm_head = body[:2, 2] + body[:2, 0] * 3.0
    target = arm_head + np.array([0.3, 1.4])
    pose, result = ik.solve(sk2, sk2.rest_pose(), "Arm", "Hand", target, "dls")
    assert result.reached
    np.testing.assert_allclose(bones.tails(bones.fk(sk2, pose), pose.length)[2], target,
                               atol=1e-4)


# ------------------------------------------------------------------ bad input
def test_bad_values_name_the_value():
    sk = _line(3, [1.0, 1.0, 1.0])
    rest = sk.rest_pose()
    with pytest.raises(ValueError, match=r"target \[nan, 1.0, 1.0\].*not finite"):
        ik.solve(sk, rest, "b0", "b2", (np.nan, 1, 1))
    with pytest.raises(ValueError, match=r"target \[1.0, inf, 1.0\].*chain \(3,\) of the batch"):
        ik.solve(sk, rest, "b0", "b2", [[1, 1, 1]] * 3 + [[1, np.inf, 1]])
    rot = rest.rotation.copy()
    rot[1] = [np.nan, 0, 0, 0]
    with pytest.raises(ValueError, match=r"bone 'b1': pose rotation \[nan, 0.0, 0.0, 0.0\] is "
                                         "not finite"):
        ik.solve(sk, rest.replace(rotation=rot), "b0", "b2", (1, 1, 1))
    rot[1] = 0.0
    with pytest.raises(ValueError, match=r"bone 'b1': pose rotation \[0.0, 0.0, 0.0, 0.0\] is "
                                         "a zero quaternion"):
        ik.solve(sk, rest.replace(rotation=rot), "b0", "b2", (1, 1, 1))
    with pytest.raises(ValueError, match=r"bone 'b2': pose length -1.0 is negative"):
        ik.solve(sk, rest.replace(length=[1.0, 1.0, -1.0]), "b0", "b2", (1, 1, 1))
    trans = rest.translation.copy()
    trans[2, 1] = np.inf
    with pytest.raises(ValueError, match=r"bone 'b2': pose translation \[0.0, inf, 0.0\]"):
        ik.solve(sk, rest.replace(translation=trans), "b0", "b2", (1, 1, 1))
    sk2 = _line(2, [1.0, 1.0])
    with pytest.raises(ValueError, match=r"bone 'b0': pose rotation nan is not finite"):
        ik.solve(sk2, sk2.rest_pose().replace(rotation=[np.nan, 0.0]), "b0", "b1", (1, 1))


def test_bad_shapes_and_options_are_named():
    sk = _line(3, [1.0, 1.0, 1.0])
    poses = sk.rest_pose().broadcast_to((4,))
    with pytest.raises(ValueError, match=r"pose's batch shape \(4,\) and the target's batch "
                                         r"shape \(3,\)"):
        ik.solve(sk, poses, "b0", "b2", np.ones((3, 3)))
    with pytest.raises(ValueError, match=r"unknown IK method 'fabrk'; known: dls, fabrik, ccd, "
                                         "two_bone, aim"):
        ik.solve(sk, poses, "b0", "b2", (1, 1, 1), "fabrk")
    with pytest.raises(ValueError, match=r"unknown IK option 'max_iteration'; valid options: "
                                         "tolerance, max_iterations"):
        ik.solve(sk, poses, "b0", "b2", (1, 1, 1), max_iteration=5)
    with pytest.raises(ValueError, match="unknown IK option 'tol'"):
        ik.Chain(sk, "b0", "b2").solve(poses, (1, 1, 1), tol=1e-3)


def test_the_input_pose_is_left_alone():
    sk = hinge_chain(3)
    rest = sk.rest_pose()
    before = [a.copy() for a in (rest.translation, rest.rotation, rest.scale, rest.length)]
    pose, _ = ik.solve(sk, rest, "b0", "b2", (1.0, 1.5, 0.5))
    for a, b in zip(before, (rest.translation, rest.rotation, rest.scale, rest.length),
                    strict=True):
        np.testing.assert_array_equal(a, b)
    pose.rotation[0] = [1, 0, 0, 0]
    pose.translation[0] = 5.0
    np.testing.assert_array_equal(rest.translation, before[0])


def test_a_non_finite_or_uneven_ancestor_is_named():
    b = bones.SkeletonBuilder(3)
    b.add_bone("Hips", length=1.0)
    b.add_bone("Thigh", "Hips", length=1.0)
    b.add_bone("Shin", "Thigh", length=1.0)
    sk = b.build()
    rest = sk.rest_pose()
    trans = rest.translation.copy()
    trans[0, 0] = np.nan
    with pytest.raises(ValueError, match=r"'Thigh' hangs from bones \['Hips'\].*not finite"):
        ik.solve(sk, rest.replace(translation=trans), "Thigh", "Shin", (1.0, 1.0, 0.0))
    with pytest.raises(ValueError, match=r"'Thigh' hangs from bones \['Hips'\].*uniform"):
        ik.solve(sk, rest.replace(scale=[[1, 2, 1], [1, 1, 1], [1, 1, 1]]), "Thigh", "Shin",
                 (1.0, 1.0, 0.0))
