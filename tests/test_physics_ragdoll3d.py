"""Ragdolls on MuJoCo (3D): the generated MJCF holds the skeleton's capsules and joint limits,
a dropped body rests on the floor within its limits, the mapped pose is the engine's bodies
(read from MuJoCo's ``xpos`` / ``xquat``), the powered ragdoll tracks a clip, velocities carry
over from a clip and a simulation bakes to a clip."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import bones
from bones.anim import Clip, Track
from bones.math.quaternion import conjugate, from_axis_angle, multiply, rotate_vectors
from bones.pose.fk import fk
from bones.samples import ragdoll_humanoid

from conftest import data_file

mujoco = pytest.importorskip("mujoco", reason="the 3D ragdoll needs MuJoCo: "
                             'pip install "bones[physics]"')

from bones.physics.colliders import Plane  # noqa: E402
from bones.physics.mjcf import skeleton_mjcf  # noqa: E402
from bones.physics.ragdoll import Ragdoll  # noqa: E402

RADIUS = 0.06
Z = (0.0, 0.0, 1.0)


def swing_twist(skeleton, pose):
    """Per bone: the swing angle of its limit axis and the signed twist about it, of the
    local rotation relative to the setup one (a decomposition written out here)."""
    delta = multiply(conjugate(skeleton.rest_rotation), pose.rotation)
    axis = skeleton.limit_axis
    moved = rotate_vectors(delta, axis)
    swing = np.arccos(np.clip(np.sum(moved * axis, -1), -1, 1))
    along = np.sum(delta[:, 1:] * axis, -1)
    twist = 2 * np.arctan2(along, delta[:, 0])
    twist = (twist + np.pi) % (2 * np.pi) - np.pi
    return swing, twist


def engine_world(ragdoll) -> np.ndarray:
    """Every bone's body frame (J, 4, 4) read from MuJoCo's data by body name."""
    m, d = ragdoll.engine.model, ragdoll.engine.data
    out = np.zeros((ragdoll.skeleton.n_bones, 4, 4))
    for i, name in enumerate(ragdoll.skeleton.names):
        body = m.body(name).id
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, d.xquat[body])
        out[i, :3, :3] = rot.reshape(3, 3)
        out[i, :3, 3] = d.xpos[body]
        out[i, 3, 3] = 1.0
    return out


def test_mjcf_holds_the_capsules_and_the_limits():
    s = ragdoll_humanoid()
    root = ET.fromstring(skeleton_mjcf(s, radius=RADIUS, colliders=[Plane((0, 0, 0), (0, 1, 0))]))
    bodies = {b.get("name"): b for b in root.iter("body")}
    assert set(bodies) == set(s.names)
    # Nested as the skeleton: every body's parent element is its parent bone's body.
    for child in bodies.values():
        for inner in child.findall("body"):
            assert s.names[s.parents[s.index(inner.get("name"))]] == child.get("name")
    shin = bodies["LShin"].find("joint")
    assert shin.get("type") == "hinge"
    assert [float(v) for v in shin.get("range").split()] == [-2.4, 0.0]
    assert [float(v) for v in shin.get("axis").split()] == [0.0, 0.0, 1.0]
    chest = bodies["Chest"].find("joint")
    assert chest.get("type") == "ball"
    # One cone inside the swing (0.5) and the twist range (±0.3).
    assert float(chest.get("range").split()[1]) == pytest.approx(0.3)
    assert bodies["Hips"].find("freejoint") is not None
    geom = bodies["LThigh"].find("geom")
    assert geom.get("type") == "capsule"
    assert [float(v) for v in geom.get("fromto").split()] == [0, 0, 0, 0.45, 0, 0]
    assert float(geom.get("size")) == RADIUS
    floor = root.find("worldbody").find("geom")
    assert floor.get("type") == "plane"


@pytest.fixture(scope="module")
def dropped():
    s = ragdoll_humanoid(lying=True)
    ragdoll = Ragdoll(s, colliders=[Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))], radius=RADIUS)
    for _ in range(240):
        pose = ragdoll.step(1 / 60)
    before = engine_world(ragdoll)
    for _ in range(60):
        pose = ragdoll.step(1 / 60)
    return s, ragdoll, pose, before


def test_a_dropped_body_comes_to_rest_on_the_floor(dropped):
    s, ragdoll, _, before = dropped
    world = engine_world(ragdoll)
    heads = world[:, :3, 3]
    tips = heads + world[:, :3, 0] * s.rest_length[:, None]
    low = np.minimum(heads[:, 1], tips[:, 1]) - RADIUS
    # On the floor (MuJoCo lets contacts sink by a millimetre or so), none through it.
    assert abs(low.min()) < 3e-3
    assert low.min() > -3e-3
    # It fell from 0.4 m.
    assert fk(s, s.rest_pose())[:, 1, 3].min() > 0.3
    # At rest over the last second: under a millimetre and a milliradian.
    assert np.abs(world[:, :3, 3] - before[:, :3, 3]).max() < 1e-3
    assert np.abs(world[:, :3, :3] - before[:, :3, :3]).max() < 1e-3


def test_every_joint_stays_within_its_limits(dropped):
    s, _, pose, _ = dropped
    swing, twist = swing_twist(s, pose)
    hinge = s.limit_kind == 1
    ball = s.limit_kind == 2
    tol = 0.01  # MuJoCo's limits are soft constraints: within 0.01 rad
    assert np.all(twist[hinge] >= s.limit_min[hinge] - tol)
    assert np.all(twist[hinge] <= s.limit_max[hinge] + tol)
    assert np.all(swing[hinge] < 1e-6)            # a hinge turns about its axis only
    assert np.all(swing[ball] <= s.limit_swing[ball] + tol)
    assert np.all(twist[ball] >= s.limit_min[ball] - tol)
    assert np.all(twist[ball] <= s.limit_max[ball] + tol)


def test_mapped_pose_is_the_engine_bodies(dropped):
    s, ragdoll, pose, _ = dropped
    assert np.abs(fk(s, pose) - engine_world(ragdoll)).max() < 1e-6


def walk_clip(s):
    times = np.linspace(0.0, 1.0, 17)
    phase = 2 * np.pi * times

    def swing(bone, angle):
        rest = s.rest_rotation[s.index(bone)]
        return Track(bone, "rotation", times, multiply(rest, from_axis_angle(Z, angle)),
                     "linear")

    return Clip("walk", s, [swing("LThigh", 0.5 * np.sin(phase)),
                            swing("RThigh", -0.5 * np.sin(phase)),
                            swing("LShin", -0.6 - 0.5 * np.sin(phase)),
                            swing("RShin", -0.6 + 0.5 * np.sin(phase)),
                            swing("LArm", -0.4 * np.sin(phase))], wrap="loop")


def angle_between(a, b):
    return 2 * np.arccos(np.clip(np.abs(np.sum(a * b, -1)), 0, 1))


def test_powered_ragdoll_tracks_the_walk():
    s = ragdoll_humanoid()
    walk = walk_clip(s)
    ragdoll = Ragdoll(s, radius=RADIUS, strength=1.0, root_strength=1.0)
    ragdoll.start(walk.sample(0.0), walk.sample(-1 / 60), 1 / 60)
    errors = []
    for f in range(1, 121):
        target = walk.sample(f / 60)
        errors.append(angle_between(ragdoll.step(1 / 60, target).rotation, target.rotation))
    errors = np.array(errors)
    # Stated error: under gravity, two walk cycles, RMS over every joint and frame within
    # 0.03 rad and no joint ever off by more than 0.1 rad.
    assert np.sqrt(np.mean(errors ** 2)) < 0.03
    assert errors.max() < 0.1


def test_the_first_ragdoll_step_continues_the_clips_motion():
    s = ragdoll_humanoid()
    rest = s.rest_rotation
    arm = s.index("LArm")
    times = [0.0, 1.0]
    moving = Clip("moving", s, [
        Track("Hips", "translation", times, [[0.0, 1.0, 0.0], [1.2, 1.6, 0.0]]),
        Track("LArm", "rotation", times,
              [rest[arm], multiply(rest[arm], from_axis_angle(Z, 0.8))]),
    ])
    dt = 1 / 120
    t = 0.5
    ragdoll = Ragdoll(s, radius=RADIUS, gravity=(0.0, 0.0, 0.0))
    ragdoll.start(moving.sample(t), moving.sample(t - dt), dt)
    moved = fk(s, ragdoll.step(dt))[:, :3, 3]
    now = fk(s, moving.sample(t))[:, :3, 3]
    expected = fk(s, moving.sample(t + dt))[:, :3, 3]
    step = np.linalg.norm(expected - now, axis=-1)
    assert step.min() > 0.009
    assert np.linalg.norm(moved - expected, axis=-1).max() < 0.02 * step.min()


def test_bake_to_a_clip_round_trip():
    s = ragdoll_humanoid(lying=True)
    floor = [Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))]
    clip = Ragdoll(s, colliders=floor, radius=RADIUS).bake(0.5, 30.0)
    twin = Ragdoll(s, colliders=floor, radius=RADIUS)
    poses = [twin.pose()] + [twin.step(1 / 30) for _ in range(15)]
    assert clip.duration == pytest.approx(0.5)
    for f, pose in enumerate(poses):
        assert np.allclose(fk(s, clip.sample(f / 30)), fk(s, pose), atol=1e-9)
    assert np.abs(fk(s, poses[-1])[:, 1, 3] - fk(s, poses[0])[:, 1, 3]).max() > 0.1


def test_a_hit_moves_the_body_it_strikes():
    s = ragdoll_humanoid()
    ragdoll = Ragdoll(s, radius=RADIUS, gravity=(0.0, 0.0, 0.0))
    hips = ragdoll.engine.model.body("Hips").id
    mass = ragdoll.engine.model.body_subtreemass[hips]
    centre = np.array(ragdoll.engine.data.subtree_com[hips])
    ragdoll.hit("Hips", (0.0, 0.0, mass * 1.0), point=centre)
    before = ragdoll.pose()
    after = ragdoll.step(0.1)
    # The figure's centre of mass moves at impulse / mass = 1 m/s (MuJoCo's own figure).
    mujoco.mj_forward(ragdoll.engine.model, ragdoll.engine.data)
    moved = ragdoll.engine.data.subtree_com[hips] - centre
    assert moved == pytest.approx([0.0, 0.0, 0.1], abs=1e-3)  # 1% (implicit integrator)
    # The struck body moves first: the hips move further than the far arm's head.
    lift = fk(s, after)[:, 2, 3] - fk(s, before)[:, 2, 3]
    assert lift[s.index("Hips")] > lift[s.index("LArm")]


def test_without_mujoco_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r'bones\[physics\]'):
        Ragdoll(ragdoll_humanoid())


def test_a_kinematic_root_is_a_mocap_body_that_follows_the_target():
    s = ragdoll_humanoid()
    ragdoll = Ragdoll(s, radius=RADIUS, kinematic=["Hips"])
    root = ET.fromstring(ragdoll.engine.xml)
    hips = next(b for b in root.iter("body") if b.get("name") == "Hips")
    assert hips.get("mocap") == "true" and hips.find("freejoint") is None
    target = s.rest_pose()
    target.translation[0] = (0.5, 1.2, 0.0)
    for _ in range(30):
        pose = ragdoll.step(1 / 60, target)
    assert engine_world(ragdoll)[0, :3, 3] == pytest.approx((0.5, 1.2, 0.0), abs=1e-9)
    assert fk(s, pose)[0, :3, 3] == pytest.approx((0.5, 1.2, 0.0), abs=1e-9)


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb"])
def test_a_gltf_characters_ragdoll_falls_onto_the_floor(name):
    s = bones.load(data_file("gltf", name)).skeleton
    rest = fk(s, s.rest_pose())
    size = np.ptp(rest[:, :3, 3], axis=0).max()
    floor = rest[:, 1, 3].min() - 0.2 * size
    # joints of length 0 become capsules to their first child; gravity scaled to the figure
    ragdoll = Ragdoll(s, colliders=[Plane((0.0, floor, 0.0), (0.0, 1.0, 0.0))],
                      gravity=(0.0, -9.81 * size / 1.7, 0.0))
    for _ in range(240):
        pose = ragdoll.step(1 / 60)
    world = engine_world(ragdoll)
    assert np.abs(fk(s, pose) - world)[:, :3, :].max() < 1e-6 * size
    heads = world[:, 1, 3]
    # it fell the 20% of its size onto the floor and lies on it, not through it
    assert heads.min() > floor - 1e-3 * size
    assert heads.min() < floor + 0.1 * size
