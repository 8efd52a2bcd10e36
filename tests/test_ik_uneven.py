"""IK on chains whose bones carry non-uniform scales (DragonBones and Spine rigs do)."""

import numpy as np
import pytest

import bones
from bones import ik
from bones.io import registry

from conftest import data_file


def _tip(skeleton, pose):
    return bones.tails(bones.fk(skeleton, pose), pose.length)[..., -1, :]


def _hanging_chain(dim: int) -> bones.Skeleton:
    """A uniformly scaled, turned parent and three chain bones below it."""
    b = bones.SkeletonBuilder(dim)
    prev = b.add_bone("hips", None, length=0.5)
    for i, length in enumerate((1.0, 0.8, 0.6)):
        prev = b.add_bone(f"b{i}", prev, length=length)
    return b.build()


@pytest.mark.parametrize("dim", [2, 3])
def test_non_uniformly_scaled_chain_bones_reach_the_target(dim):
    sk = _hanging_chain(dim)
    rest = sk.rest_pose()
    scale = np.ones((4, dim))
    scale[0] = 1.5                      # the parent: uniform
    scale[1, 1] = 0.95                  # the chain's root: (1, 0.95[, 1])
    scale[2, 0] = 1.05                  # the middle bone: (1.05, 1[, 1])
    if dim == 2:
        pose = rest.replace(scale=scale, rotation=[0.4, 0.3, 0.5, -0.2])
    else:
        scale[3, 2] = 1.05
        rot = bones.math.quaternion.from_axis_angle([[0, 0, 1], [0, 0, 1], [0, 1, 1], [1, 0, 0]],
                                                    [0.4, 0.3, 0.5, -0.2])
        pose = rest.replace(scale=scale, rotation=rot)
    rng = np.random.default_rng(3)
    world = bones.fk(sk, pose)
    head = world[1, :dim, dim]
    for _ in range(6):
        direction = rng.normal(size=dim)
        direction /= np.linalg.norm(direction)
        target = head + direction * rng.uniform(0.8, 2.2)
        for method in ("dls", "fabrik", "ccd"):
            solved, result = ik.solve(sk, pose, "b0", "b2", target, method)
            assert result.reached, (method, result)
            # independent: the true world tail of the tip from FK of the solved pose
            assert np.linalg.norm(_tip(sk, solved) - target) <= 1e-4
            np.testing.assert_array_equal(solved.scale, pose.scale)


def test_a_non_uniformly_scaled_root_is_aimed_exactly():
    sk = _hanging_chain(2)
    pose = sk.rest_pose().replace(scale=[[2, 2], [1.005, 0.9973], [1, 1], [1, 1]],
                                  rotation=[0.3, -0.2, 0, 0])
    target = np.array([-1.0, 2.5])
    solved, result = ik.solve(sk, pose, "b0", "b0", target, "aim")
    world = bones.fk(sk, solved)
    x_axis = world[1, :2, 0]
    to_target = target - world[1, :2, 2]
    cross = x_axis[0] * to_target[1] - x_axis[1] * to_target[0]
    assert abs(np.arctan2(cross, x_axis @ to_target)) <= 1e-9
    assert result.reached


def test_an_uneven_parent_is_still_refused():
    sk = _hanging_chain(2)
    pose = sk.rest_pose().replace(scale=[[1, 2], [1, 1], [1, 1], [1, 1]])
    with pytest.raises(ValueError, match=r"'b0' hangs from bones \['hips'\].*uniform"):
        ik.solve(sk, pose, "b0", "b2", (1.0, 1.0))


def test_mecha_constraints_apply_over_the_walk():
    asset = registry.load(data_file("dragonbones", "mecha_1406_ske.json"))
    sk = asset.skeleton
    aims = [c for c in asset.constraints if c.method == "aim"]
    others = [c for c in asset.constraints if c.method != "aim"]
    assert aims and others
    clip = asset.clips["walk"]
    for t in np.linspace(0.0, clip.duration, 7):
        pose = clip.sample(t)
        roots = [sk.index(c.root) for c in aims]
        assert np.any(np.ptp(pose.scale[roots], axis=-1) > 1e-3)   # uneven roots
        solved, results = ik.apply_constraints(sk, pose, aims)
        world = bones.fk(sk, solved)
        for c, r in zip(aims, results, strict=True):
            b, goal = sk.index(c.root), sk.index(c.target_bone)
            x_axis = world[b, :2, 0]
            to_target = world[goal, :2, 2] - world[b, :2, 2]
            cross = x_axis[0] * to_target[1] - x_axis[1] * to_target[0]
            assert abs(np.arctan2(cross, x_axis @ to_target)) <= 1e-4, c.name
            assert r.reached
        # the two-bone chains hold a bone that does not inherit scale: refused, by name
        for c in others:
            with pytest.raises(ValueError, match=rf"^{c.name}: .*inherit"):
                ik.apply_constraints(sk, pose, [c])
