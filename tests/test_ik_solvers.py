"""The chain solvers against closed forms and on many random reachable targets."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.ik import Chain, solve
from bones.math import quaternion


def _line(dim: int, lengths, **limits) -> bones.Skeleton:
    b = bones.SkeletonBuilder(dim)
    prev = None
    for i, length in enumerate(lengths):
        prev = b.add_bone(f"b{i}", prev, length=float(length), **limits)
    return b.build()


def _tip(skeleton, pose):
    return bones.tails(bones.fk(skeleton, pose), pose.length)[..., -1, :]


def _random_rotations(rng, dim, shape):
    if dim == 2:
        return rng.uniform(-np.pi, np.pi, size=shape)
    return quaternion.normalize(rng.normal(size=(*shape, 4)))


# ------------------------------------------------------------------ two-bone, closed form
@pytest.mark.parametrize("bend", [1.0, -1.0])
def test_two_bone_2d_matches_law_of_cosines(bend):
    a, b = 1.3, 0.8
    sk = _line(2, [a, b])
    rng = np.random.default_rng(3)
    r = rng.uniform(abs(a - b) + 0.05, a + b - 0.05, 200)
    phi = rng.uniform(-np.pi, np.pi, 200)
    targets = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)
    pose, result = solve(sk, sk.rest_pose(), "b0", "b1", targets, "two_bone", bend=bend)
    # closed form written here: elbow from the law of cosines, shoulder from the triangle
    elbow = bend * np.arccos((r**2 - a**2 - b**2) / (2 * a * b))
    shoulder = phi - np.arctan2(b * np.sin(elbow), a + b * np.cos(elbow))
    assert np.allclose(np.cos(pose.rotation[:, 1] - elbow), 1.0, atol=1e-12)
    assert np.allclose(np.cos(pose.rotation[:, 0] - shoulder), 1.0, atol=1e-12)
    assert result.all_reached and np.all(result.error < 1e-9)
    assert np.allclose(_tip(sk, pose), targets, atol=1e-9)


def test_two_bone_3d_bends_toward_pole():
    a, b = 1.0, 1.4
    sk = _line(3, [a, b])
    rng = np.random.default_rng(4)
    d = rng.normal(size=(100, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    targets = d * rng.uniform(0.5, 2.3, (100, 1))
    poles = rng.normal(size=(100, 3)) * 3
    pose, result = solve(sk, sk.rest_pose(), "b0", "b1", targets, "two_bone", pole=poles)
    world = bones.fk(sk, pose)
    mid = bones.heads(world)[:, 1]
    assert np.allclose(np.linalg.norm(mid, axis=1), a)
    assert np.allclose(np.linalg.norm(targets - mid, axis=1), b)
    assert np.allclose(_tip(sk, pose), targets, atol=1e-9)
    # the middle joint lies in the plane (head, target, pole), on the pole's side
    normal = np.cross(targets, poles)
    assert np.allclose(np.einsum("ij,ij->i", mid, normal / np.linalg.norm(normal, axis=1,
                                                                            keepdims=True)),
                       0, atol=1e-9)
    t_hat = targets / np.linalg.norm(targets, axis=1, keepdims=True)

    def off_line(p):
        return p - np.einsum("ij,ij->i", p, t_hat)[:, None] * t_hat

    assert np.all(np.einsum("ij,ij->i", off_line(mid), off_line(poles)) > 0)
    assert result.all_reached


def test_two_bone_softness_and_stretch():
    sk = _line(2, [1.0, 1.0])
    far = np.array([2.5, 0.0])
    near_full = np.array([1.99, 0.0])
    hard, _ = solve(sk, sk.rest_pose(), "b0", "b1", near_full, "two_bone")
    soft, res = solve(sk, sk.rest_pose(), "b0", "b1", near_full, "two_bone", softness=0.2)
    assert np.linalg.norm(_tip(sk, hard)) == pytest.approx(1.99)
    # the soft chain eases: short of the target, but still bent and below full reach
    assert 1.8 < np.linalg.norm(_tip(sk, soft)) < 1.99 and not res.reached
    stretched, res = solve(sk, sk.rest_pose(), "b0", "b1", far, "two_bone", stretch=True)
    assert np.allclose(_tip(sk, stretched), far) and res.reached
    assert res.stretch == pytest.approx(1.25)
    assert np.allclose(stretched.length, [1.25, 1.25])


def test_two_bone_stretch_reaches_with_a_rigid_bone_after_the_pair():
    b = bones.SkeletonBuilder(2)
    b.add_bone("Thigh", length=1.0)
    b.add_bone("Shin", "Thigh", length=1.0)
    b.add_bone("Foot", "Shin", length=0.5, rotation=1.0)
    sk = b.build()
    target = np.array([3.0, 0.5])
    pose, res = solve(sk, sk.rest_pose(), "Thigh", "Foot", target, "two_bone", stretch=True)
    assert res.reached and res.stretch > 1.0
    assert np.allclose(_tip(sk, pose), target, atol=1e-9)
    assert np.allclose(pose.length, [res.stretch, res.stretch, 0.5])   # the foot keeps its own
    assert pose.rotation[2] == 1.0


def test_two_bone_with_rigid_zero_length_tip():
    """A glTF-like leg: thigh, shin and a zero-length foot joint offset from the shin."""
    b = bones.SkeletonBuilder(3)
    b.add_bone("Thigh")
    b.add_bone("Shin", "Thigh", translation=(0, -1.0, 0))
    b.add_bone("Foot", "Shin", translation=(0, -0.9, 0))
    sk = b.build()
    target = np.array([0.3, -1.5, 0.4])
    pose, result = solve(sk, sk.rest_pose(), "Thigh", "Foot", target, "two_bone",
                         pole=(0, -1, 5))
    assert result.reached
    assert np.allclose(bones.heads(bones.fk(sk, pose))[2], target, atol=1e-9)
    assert np.allclose(pose.rotation[2], [1, 0, 0, 0])  # the foot joint itself kept


# ------------------------------------------------------------------ iterative solvers
@pytest.mark.parametrize("method", ["fabrik", "ccd"])
@pytest.mark.parametrize("dim", [2, 3])
def test_random_reachable_targets(method, dim):
    """1,000 targets (random poses' tips) on chains of 2..10 bones: >= 99% reached within
    1e-4 x chain length in 20 iterations, from the straight rest pose."""
    rng = np.random.default_rng(10 + dim)
    hits = total = 0
    for n in range(2, 11):
        count = 112 if n < 10 else 1000 - 8 * 112
        sk = _line(dim, rng.uniform(0.3, 1.5, n))
        rest = sk.rest_pose()
        goal = bones.Pose(rest.translation, _random_rotations(rng, dim, (count, n)),
                          rest.scale, rest.length)
        targets = _tip(sk, goal)
        length = sk.rest_length.sum()
        pose, result = Chain(sk, "b0", f"b{n - 1}").solve(
            rest, targets, method, tolerance=1e-4 * length, max_iterations=20)
        dist = np.linalg.norm(_tip(sk, pose) - targets, axis=-1)
        assert np.allclose(dist, result.error, atol=1e-9)
        assert np.all(result.iterations <= 20) and np.all(result.reachable)
        hits += int(np.sum(dist <= 1e-4 * length))
        total += count
    assert total == 1000
    assert hits >= 990, f"{method} {dim}D reached {hits} of 1000"


@pytest.mark.parametrize("method", ["fabrik", "ccd", "two_bone"])
@pytest.mark.parametrize("dim", [2, 3])
def test_unreachable_target_gives_straight_reach(method, dim):
    sk = _line(dim, [1.0, 0.5, 0.7])
    target = np.array([3.0, 4.0, 2.0][:dim])
    pose, result = solve(sk, sk.rest_pose(), "b0", "b2", target, method)
    pts = np.concatenate([bones.heads(bones.fk(sk, pose)), _tip(sk, pose)[None]])
    direction = target / np.linalg.norm(target)
    assert not result.reached and not result.reachable
    assert np.allclose(pts, np.outer(np.cumsum([0, 1.0, 0.5, 0.7]), direction), atol=1e-6)
    assert result.error == pytest.approx(np.linalg.norm(target) - 2.2, abs=1e-6)


@pytest.mark.parametrize("dim", [2, 3])
def test_aim_points_the_bone(dim):
    sk = _line(dim, [1.0, 2.0])
    rng = np.random.default_rng(5)
    targets = rng.normal(size=(50, dim)) * 4
    pose, result = solve(sk, sk.rest_pose(), "b1", "b1", targets, "aim")
    world = bones.fk(sk, pose)
    head = bones.heads(world)[:, 1]
    axis = world[:, 1, :dim, 0]
    want = targets - head
    cos = np.einsum("ij,ij->i", axis, want) / np.linalg.norm(want, axis=1)
    assert np.allclose(cos, 1.0) and np.all(result.error < 1e-9)
    assert np.allclose(pose.rotation[:, 0], sk.rest_pose().rotation[0])


def test_aim_3d_with_up_vector():
    sk = _line(3, [1.0])
    pose, result = solve(sk, sk.rest_pose(), "b0", "b0", (0, 0, 5), "aim", up=(1, 0, 0),
                         up_axis=(0, 1, 0))
    m = quaternion.to_matrix(pose.rotation[0])
    assert np.allclose(m[:, 0], [0, 0, 1]) and np.allclose(m[:, 1], [1, 0, 0])
    assert result.reached


def test_chain_hangs_from_a_moved_parent_with_scale():
    """A chain below a turned, scaled, offset parent: targets are world points."""
    b = bones.SkeletonBuilder(3)
    b.add_bone("Base", translation=(1, 2, 3), rotation=quaternion.from_axis_angle((0, 1, 1),
                                                                                  0.7),
               scale=(2, 2, 2), length=0.5)
    b.add_bone("A", "Base", length=1.0, translation=(0, 0.2, 0))
    b.add_bone("B", "A", length=1.0)
    b.add_bone("C", "B", length=1.0, scale=(0.5, 0.5, 0.5))
    sk = b.build()
    rng = np.random.default_rng(6)
    rest = sk.rest_pose()
    rot = np.array(np.broadcast_to(rest.rotation, (40, 4, 4)))
    rot[:, 1:] = quaternion.normalize(rng.normal(size=(40, 3, 4)))
    goal = bones.Pose(rest.translation, rot, rest.scale, rest.length)
    targets = _tip(sk, goal)
    for method in ("fabrik", "ccd"):
        pose, result = solve(sk, rest, "A", "C", targets, method, tolerance=1e-6)
        assert result.all_reached, method
        assert np.allclose(_tip(sk, pose), targets, atol=1e-6)
        assert np.allclose(pose.rotation[:, 0], rest.rotation[0])


def test_batched_equals_one_at_a_time_and_is_deterministic():
    sk = _line(3, [1.0, 0.8, 0.6, 0.9])
    rng = np.random.default_rng(7)
    targets = rng.normal(size=(100, 3))
    chain = Chain(sk, "b0", "b3")
    for method in ("fabrik", "ccd", "two_bone"):
        batch, res = chain.solve(sk.rest_pose(), targets, method)
        again, res2 = chain.solve(sk.rest_pose(), targets, method)
        assert np.array_equal(batch.rotation, again.rotation)
        assert np.array_equal(res.error, res2.error)
        for i in (0, 37, 99):
            one, r1 = chain.solve(sk.rest_pose(), targets[i], method)
            assert np.array_equal(one.rotation, batch.rotation[i])
            assert r1.error == res.error[i]


def test_batch_shapes_broadcast():
    sk = _line(2, [1.0, 1.0])
    poses = sk.rest_pose().broadcast_to((4, 3))
    pose, result = solve(sk, poses, 0, 1, np.full((3, 2), 1.0))
    assert pose.shape == (4, 3) and result.error.shape == (4, 3)
    assert np.allclose(_tip(sk, pose), [1.0, 1.0], atol=1e-4)


def test_pose_is_an_ordinary_pose():
    from bones.samples import human_skeleton

    sk = human_skeleton()
    pose, _ = solve(sk, sk.rest_pose(), "LArm", "LForearm", (-30.0, 20.0), "two_bone")
    assert isinstance(pose, bones.Pose) and pose.shape == ()
    others = [i for i in range(sk.n_bones) if sk.names[i] not in ("LArm", "LForearm")]
    assert np.array_equal(pose.rotation[others], sk.rest_rotation[others])
    assert np.array_equal(pose.translation, sk.rest_translation)


# ------------------------------------------------------------------ bad input
def test_bad_input_names_the_bone():
    sk = _line(3, [1.0, 1.0, 1.0])
    rest = sk.rest_pose()
    with pytest.raises(ValueError, match="'b0' is not a descendant of 'b2'"):
        solve(sk, rest, "b2", "b0", (1, 1, 1))
    with pytest.raises(ValueError, match="'Elbow'"):
        solve(sk, rest, "b0", "Elbow", (1, 1, 1))
    with pytest.raises(ValueError, match="'Hip'"):
        solve(sk, rest, "Hip", "b1", (1, 1, 1))
    with pytest.raises(ValueError, match="not finite"):
        solve(sk, rest, "b0", "b2", (np.nan, 1, 1))
    with pytest.raises(ValueError, match="not finite"):
        solve(sk, rest, "b0", "b2", (np.inf, 1, 1))
    with pytest.raises(ValueError, match="shape"):
        solve(sk, rest, "b0", "b2", (1, 1))
    with pytest.raises(ValueError, match="unknown IK method"):
        solve(sk, rest, "b0", "b2", (1, 1, 1), "jacobian")
    with pytest.raises(ValueError, match="two_bone needs"):
        solve(sk, rest, "b1", "b1", (1, 1, 1), "two_bone")
    with pytest.raises(ValueError, match="tolerance"):
        solve(sk, rest, "b0", "b2", (1, 1, 1), tolerance=0)
    with pytest.raises(ValueError, match="max_iterations"):
        solve(sk, rest, "b0", "b2", (1, 1, 1), max_iterations=0)


def test_absolute_flags_and_non_positive_scale_are_refused():
    b = bones.SkeletonBuilder(2)
    b.add_child(None, 0, 0, 0, 1, name="A")
    b.add_child("A", 0, 0, 0, 1, flags=bones.ABSOLUTE_ANGLE, name="B")
    with pytest.raises(ValueError, match=r"'B'.*absolute"):
        solve(b.build(), b.build().rest_pose(), "A", "B", (1, 1))
    sk = _line(2, [1.0, 1.0])
    flipped = sk.rest_pose().replace(scale=[[1, 1], [-1, 1]])
    with pytest.raises(ValueError, match=r"'b1'.*uniform positive"):
        solve(sk, flipped, "b0", "b1", (1, 1))
