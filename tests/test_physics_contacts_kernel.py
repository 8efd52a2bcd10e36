"""The one-call contact kernel against the Python rounds (``solver = "rounds"``: 3D chains by
bones.ik.Chain): the same contact constraints met, joint limits held (hinge angles and ball
cones measured here independently from the quaternions), bones outside the chains untouched,
batches solved as one character at a time, and the kernel really taking the call."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.math import quaternion
from bones.physics import Box, Capsule, Contacts, Plane, Sphere
from bones.samples import human_skeleton
from test_physics_contacts import _leg3d

WALL_X = 60.0
LEG3D = ("Thigh", "Shin", "Foot")
LEG3D_LENGTH = 4.5 + 4.2 + 1.2
THIGH_SWING, THIGH_TWIST = np.deg2rad(100), (-0.3, 0.3)
HINGES = {"Shin": (-2.5, 0.0), "Foot": (-0.5, 0.5)}


def leg3d() -> bones.Skeleton:
    """Hips, a thigh on a ball socket (100° cone, twist ±0.3), a shin and a foot on hinges
    about z."""
    return _leg3d()      # the limits above are the ones it sets


def swung(skeleton: bones.Skeleton, count: int, seed: int) -> bones.Pose:
    """`count` poses of the leg: the thigh swung forward (about z) by 0..1.3 rad and tilted
    out of the plane (about x) by up to ±0.4 rad, the shin bent a little."""
    rng = np.random.default_rng(seed)
    rest = skeleton.rest_pose().broadcast_to((count,))
    pose = bones.Pose(rest.translation, rest.rotation, rest.scale, rest.length)
    forward = np.linspace(0.0, 1.3, count)
    tilt = rng.uniform(-0.4, 0.4, count)
    zero = np.zeros(count)
    turn = quaternion.multiply(
        np.stack([np.cos(tilt / 2), np.sin(tilt / 2), zero, zero], -1),
        np.stack([np.cos(forward / 2), zero, zero, np.sin(forward / 2)], -1))
    thigh, shin = skeleton.index("Thigh"), skeleton.index("Shin")
    pose.rotation[:, thigh] = quaternion.multiply(turn, pose.rotation[:, thigh])
    bend = rng.uniform(-0.4, 0.0, count)
    pose.rotation[:, shin] = np.stack([np.cos(bend / 2), zero, zero, np.sin(bend / 2)], -1)
    return pose


def limits_hold(skeleton: bones.Skeleton, pose: bones.Pose) -> None:
    """Every hinge turns about its axis alone within its range; the thigh's swing stays in
    its cone and its twist about the bone's x axis within range (swing-twist split in
    NumPy)."""
    rest = skeleton.rest_rotation
    for bone, (lo, hi) in HINGES.items():
        j = skeleton.index(bone)
        delta = quaternion.multiply(quaternion.conjugate(rest[j]), pose.rotation[..., j, :])
        np.testing.assert_allclose(delta[..., 1:3], 0.0, atol=1e-9)
        angle = (2 * np.arctan2(delta[..., 3], delta[..., 0]) + np.pi) % (2 * np.pi) - np.pi
        assert np.all((angle >= lo - 1e-9) & (angle <= hi + 1e-9))
    j = skeleton.index("Thigh")
    delta = quaternion.multiply(quaternion.conjugate(rest[j]), pose.rotation[..., j, :])
    delta = delta * np.where(delta[..., :1] < 0, -1.0, 1.0)
    axis = skeleton.limit_axis[j]
    p = delta[..., 1:] @ axis
    twist = (2 * np.arctan2(p, delta[..., 0]) + np.pi) % (2 * np.pi) - np.pi
    assert np.all((twist >= THIGH_TWIST[0] - 1e-9) & (twist <= THIGH_TWIST[1] + 1e-9))
    # the swing: the angle the bone's twist axis is carried away from itself
    carried = quaternion.rotate_vectors(delta, np.broadcast_to(axis, (*delta.shape[:-1], 3)))
    swing = np.arccos(np.clip(carried @ axis, -1.0, 1.0))
    assert np.all(swing <= THIGH_SWING + 1e-9)


def kernel_only(contacts: Contacts, monkeypatch: pytest.MonkeyPatch) -> Contacts:
    """The contacts with the Python rounds made to fail, so a pass shows the kernel solved."""
    contacts.backend = "numba"

    def no_rounds(*_args, **_kwargs):
        raise AssertionError("the Python rounds ran")
    monkeypatch.setattr(contacts, "_rounds", no_rounds)
    return contacts


COLLIDERS = [
    Plane((6.0, 0.0, 0.0), (-1.0, 0.0, 0.0), name="wall"),
    Box((9.0, -4.0, 0.0), (3.0, 6.0, 3.0), name="box"),
    Sphere((8.5, -6.0, 0.0), 3.0, name="ball"),
    Capsule((7.0, -10.0, -3.0), (7.0, 0.0, 3.0), 1.0, name="post"),
]


@pytest.mark.parametrize("collider", COLLIDERS, ids=lambda c: c.name)
def test_3d_kernel_meets_the_constraints_the_chain_path_meets(collider, monkeypatch):
    skeleton = leg3d()
    animated = swung(skeleton, 24, seed=1)
    kernel = kernel_only(Contacts(skeleton, [collider], bones=LEG3D, radius=0.3), monkeypatch)
    chain = Contacts(skeleton, [collider], bones=LEG3D, radius=0.3)
    chain.solver = "rounds"
    before = chain.query(animated).distance.min(axis=(1, 2))
    assert (before < -0.3).sum() >= 5     # the animation goes well inside
    fast, slow = kernel.apply(animated), chain.apply(animated)
    for solved in (fast, slow):
        after = chain.query(solved).distance.min(axis=(1, 2))
        assert after.min() >= -1e-6 * LEG3D_LENGTH
        # where the animation went in, the leg rests on the surface rather than short of it
        np.testing.assert_allclose(after[before < 0], 0.0, atol=1e-6 * LEG3D_LENGTH)
        limits_hold(skeleton, solved)
        np.testing.assert_array_equal(solved.rotation[:, 0], animated.rotation[:, 0])
        np.testing.assert_array_equal(solved.rotation[before > 1e-3],
                                      animated.rotation[before > 1e-3])
    # the chain path's answer is one the kernel finds too where the touch has one solution
    # (a single point of the foot on a plane or a ball); elsewhere both are valid rests
    if collider.name in ("wall", "ball"):
        np.testing.assert_allclose(chain.query(fast).distance, chain.query(slow).distance,
                                   atol=1e-6 * LEG3D_LENGTH)


def test_3d_batches_like_one_by_one(monkeypatch):
    skeleton = leg3d()
    animated = swung(skeleton, 12, seed=2)
    batch = bones.Pose(animated.translation.reshape(3, 4, -1, 3),
                       animated.rotation.reshape(3, 4, -1, 4),
                       animated.scale.reshape(3, 4, -1, 3), animated.length.reshape(3, 4, -1))
    colliders = [COLLIDERS[0], COLLIDERS[2]]
    contacts = kernel_only(Contacts(skeleton, colliders, bones=LEG3D, radius=0.3), monkeypatch)
    solved = contacts.apply(batch)
    assert solved.shape == (3, 4)
    assert contacts.query(solved).distance.min() >= -1e-6 * LEG3D_LENGTH
    assert contacts.query(batch).distance.min() < -0.3
    for i in range(12):
        one = kernel_only(Contacts(skeleton, colliders, bones=LEG3D, radius=0.3),
                          monkeypatch).apply(animated[i])
        np.testing.assert_allclose(solved.rotation.reshape(12, -1, 4)[i], one.rotation,
                                   atol=1e-12)


def test_3d_kernel_under_a_scaled_parent(monkeypatch):
    """A parent scaled evenly by 1.5: the chain's frame carries the scale. The leg stays out
    of the wall by FK, and rests where the chain path rests it."""
    skeleton = leg3d()
    animated = swung(skeleton, 16, seed=3)
    animated.scale[:, 0] = 1.5
    wall = Plane((9.0, 0.0, 0.0), (-1.0, 0.0, 0.0))
    contacts = kernel_only(Contacts(skeleton, [wall], bones=LEG3D, radius=0.3), monkeypatch)
    before = contacts.query(animated).distance.min(axis=(1, 2))
    assert (before < -0.5).sum() >= 4
    solved = contacts.apply(animated)
    world = bones.fk(skeleton, solved)
    tips = bones.tails(world, solved.length)[:, 1:, 0]
    heads = bones.heads(world)[:, 1:, 0]
    gap = 9.0 - 0.3 - np.maximum(tips, heads).max(axis=1)
    assert gap.min() >= -1.5e-6 * LEG3D_LENGTH
    assert (np.abs(gap[before < 0]) <= 1.5e-6 * LEG3D_LENGTH).sum() >= 4
    chain = Contacts(skeleton, [wall], bones=LEG3D, radius=0.3)
    chain.solver = "rounds"
    np.testing.assert_allclose(contacts.query(solved).distance,
                               chain.query(chain.apply(animated)).distance,
                               atol=1.5e-6 * LEG3D_LENGTH)
    limits_hold(skeleton, solved)


def test_2d_kernel_gives_the_rounds_answer(monkeypatch):
    """The tutorial's kick into a wall, a ball, the floor and a crate: the kernel and the
    Python rounds (the same 2D chain solve, driven from Python) agree."""
    skeleton = human_skeleton()
    thigh, shin = skeleton.index("RThigh"), skeleton.index("RShin")
    r = skeleton.rest_rotation
    times = np.array([0.0, 0.5, 1.0])
    clip = bones.Clip("kick", skeleton, [
        bones.Track("RThigh", "angle", times, [r[thigh], np.deg2rad(-35.0), r[thigh]],
                    "linear"),
        bones.Track("RShin", "angle", times, [r[shin], np.deg2rad(2.0), r[shin]], "linear")],
        duration=1.0)
    pose = clip.sample(np.random.default_rng(0).uniform(0.0, 1.0, 80))
    colliders = [Plane((60.0, 0.0), (-1.0, 0.0)), Sphere((35.0, -85.0), 4.0),
                 Plane((0.0, -102.0), (0.0, 1.0)), Box((-60.0, -92.0), (8.0, 8.0), 0.1)]
    legs = ["RThigh", "RShin", "RFoot", "LThigh", "LShin", "LFoot"]
    kernel = kernel_only(Contacts(skeleton, colliders, bones=legs), monkeypatch)
    rounds = Contacts(skeleton, colliders, bones=legs)
    rounds.solver = "rounds"
    fast, slow = kernel.apply(pose), rounds.apply(pose)
    assert (rounds.query(pose).distance.min(axis=(1, 2)) < 0).sum() > 40
    np.testing.assert_allclose(fast.rotation, slow.rotation, atol=1e-9)
    np.testing.assert_allclose(kernel.query(fast).distance, rounds.query(slow).distance,
                               atol=1e-9)
    assert [e.event.value for e in kernel.events] == [e.event.value for e in rounds.events]


def test_2d_kernel_walks_bones_between_contact_bones(monkeypatch):
    """Capsules on the thigh and the foot but not the shin, and chains cut by `reach` (a
    chain hanging from a bone another chain turns): the kernel follows those bones itself.
    It gives the rounds' answer where they run the same 2D solve (the foot's chain hangs in
    the shin's frame from FK) and, where the rounds solve the cut chain by bones.ik.Chain,
    gets every frame at least as far out (a foot alone cannot lift its own head: those
    frames come out as far as it can turn); bones outside the chains keep the animation and
    limits hold."""
    skeleton = human_skeleton()
    thigh = skeleton.index("RThigh")
    count = 40
    pose = skeleton.rest_pose().broadcast_to((count,))
    pose = bones.Pose(pose.translation, pose.rotation, pose.scale, pose.length)
    pose.rotation[:, thigh] = np.linspace(skeleton.rest_rotation[thigh], np.deg2rad(-35.0),
                                          count)
    wall = Plane((WALL_X, 0.0), (-1.0, 0.0))
    leg = float(skeleton.rest_length[skeleton.indices(["RThigh", "RShin", "RFoot"])].sum())
    for names, reach in ((["RThigh", "RFoot"], None), (["RThigh", "RShin", "RFoot"], 2)):
        kernel = kernel_only(Contacts(skeleton, [wall], bones=names, reach=reach), monkeypatch)
        rounds = Contacts(skeleton, [wall], bones=names, reach=reach)
        rounds.solver = "rounds"
        before = rounds.query(pose).distance.min(axis=(1, 2))
        assert (before < -1.0).sum() > 5
        fast, slow = kernel.apply(pose), rounds.apply(pose)
        if reach is None:
            np.testing.assert_allclose(fast.rotation, slow.rotation, atol=1e-9)
        deepest = rounds.query(fast).distance.min(axis=(1, 2))
        assert np.all(deepest >= np.minimum(rounds.query(slow).distance.min(axis=(1, 2)),
                                            0.0) - 1e-6 * leg)
        assert np.all(deepest >= np.minimum(before, 0.0) - 1e-6 * leg)
        assert (deepest > before + 1e-3).sum() > 5   # frames moved out
        ids = set(skeleton.indices(names).tolist())
        others = [j for j in range(skeleton.n_bones) if j not in ids]
        np.testing.assert_array_equal(fast.rotation[:, others], pose.rotation[:, others])
        assert np.all((fast.rotation >= skeleton.min_angle - 1e-12)
                      & (fast.rotation <= skeleton.max_angle + 1e-12))


def test_bad_solver_names_the_attribute():
    skeleton = human_skeleton()
    contacts = Contacts(skeleton, [Plane((60.0, 0.0), (-1.0, 0.0))], bones=["RThigh"])
    contacts.solver = "fast"
    with pytest.raises(ValueError, match="solver must be auto or rounds"):
        contacts.apply(skeleton.rest_pose())


def test_3d_unevenly_scaled_frame_goes_to_the_chain_path():
    """A 3D leg hanging from an unevenly scaled hip: the kernel leaves it to the rounds,
    whose bones.ik.Chain names the problem (a 3D chain needs uniform scales)."""
    skeleton = leg3d()
    animated = swung(skeleton, 8, seed=4)
    animated.scale[:, 0] = (1.0, 2.0, 1.0)
    contacts = Contacts(skeleton, [COLLIDERS[0]], bones=LEG3D, radius=0.3)
    contacts.backend = "numba"
    with pytest.raises(ValueError, match="uniform positive scale"):
        contacts.apply(animated)
