"""Ragdolls on pymunk (2D): a dropped body rests on the floor within its joint limits, the
mapped pose is the engine's bodies, the powered ragdoll tracks a clip and recovers from a
hit, velocities carry over from a clip, a simulation bakes to a clip, and bad input is
refused by name. Engine state is read from pymunk's own bodies, never through bones."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from bones.anim import Clip, Track
from bones.pose.edit import clamp_angle
from bones.pose.fk import fk
from bones.samples import human_skeleton, human_walk

pymunk = pytest.importorskip("pymunk", reason="the 2D ragdoll needs pymunk: "
                             'pip install "bones[physics]"')

from bones.physics import SimulationError  # noqa: E402
from bones.physics.colliders import Plane  # noqa: E402
from bones.physics.ragdoll import Ragdoll  # noqa: E402

FLOOR_Y = -150.0
GRAVITY = (0.0, -981.0)  # the human is about 190 units tall: 100 units a metre


def wrapped(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def engine_frames(ragdoll: Ragdoll) -> tuple[np.ndarray, np.ndarray]:
    """Every body's position (J, 2) and angle (J,), read from pymunk."""
    bodies = ragdoll.engine.bodies
    return (np.array([tuple(b.position) for b in bodies]),
            np.array([b.angle for b in bodies]))


def lowest_points(ragdoll: Ragdoll) -> np.ndarray:
    """The lowest y of every body's shape, from pymunk's shapes (segment ends and radius)."""
    out = []
    for body in ragdoll.engine.bodies:
        (shape,) = body.shapes
        if isinstance(shape, pymunk.Segment):
            ends = [body.local_to_world(shape.a), body.local_to_world(shape.b)]
        else:
            ends = [body.local_to_world(shape.offset)]
        out.append(min(p.y for p in ends) - shape.radius)
    return np.array(out)


@pytest.fixture(scope="module")
def dropped():
    """The human dropped from its setup pose onto a floor 60 units below its feet."""
    s = human_skeleton()
    ragdoll = Ragdoll(s, colliders=[Plane((0.0, FLOOR_Y), (0.0, 1.0))], gravity=GRAVITY)
    for _ in range(420):
        pose = ragdoll.step(1 / 60)
    before = ragdoll.world()
    for _ in range(60):
        pose = ragdoll.step(1 / 60)
    return s, ragdoll, pose, before


def test_a_dropped_body_comes_to_rest_on_the_floor(dropped):
    s, ragdoll, _, before = dropped
    low = lowest_points(ragdoll)
    # On the floor: the lowest body touches it (within the engine's collision slop of 0.2
    # units), none sinks through it.
    assert abs(low.min() - FLOOR_Y) < 0.25
    assert low.min() > FLOOR_Y - 0.25
    # It fell: the feet started 60 units above the floor.
    assert fk(s, s.rest_pose())[:, 1, 2].min() > FLOOR_Y + 50
    # At rest: over the last second no body moved more than 0.05 units or turned 1 mrad.
    after = ragdoll.world()
    assert np.abs(after[:, :2, 2] - before[:, :2, 2]).max() < 0.05
    assert np.abs(after[:, :2, :2] - before[:, :2, :2]).max() < 1e-3
    speeds = [b.velocity.length for b in ragdoll.engine.bodies]
    assert max(speeds) < 0.5


def test_every_joint_stays_within_its_limits(dropped):
    s, _, pose, _ = dropped
    angle = pose.rotation
    inside = clamp_angle(angle, s.min_angle, s.max_angle)
    # Chipmunk's limit joints are solved iteratively: within 1e-3 rad.
    assert np.abs(wrapped(angle - inside)).max() < 1e-3


def test_mapped_pose_is_the_engine_bodies(dropped):
    s, ragdoll, pose, _ = dropped
    position, angle = engine_frames(ragdoll)
    world = fk(s, pose)
    assert np.abs(world[:, :2, 2] - position).max() < 1e-6
    world_angle = np.arctan2(world[:, 1, 0], world[:, 0, 0])
    assert np.abs(wrapped(world_angle - angle)).max() < 1e-6
    # Lengths are the skeleton's: each tip is the next body's pivot.
    assert np.allclose(pose.length, s.rest_length)


def test_mass_is_area_times_density():
    s = human_skeleton()
    ragdoll = Ragdoll(s, radius=4.0, density=2.5)
    back = ragdoll.engine.bodies[s.index("Back")]
    area = 2 * 4.0 * 60.0 + np.pi * 4.0 ** 2          # a 60-long capsule of radius 4
    assert back.mass == pytest.approx(2.5 * area, rel=1e-9)
    assert tuple(back.center_of_gravity) == pytest.approx((30.0, 0.0))


def track(ragdoll: Ragdoll, clip: Clip, frames: int, fps: float = 60.0) -> np.ndarray:
    """Angle errors (frames, J) of a powered ragdoll against the clip, limits applied."""
    s = ragdoll.skeleton
    errors = []
    for f in range(1, frames + 1):
        target = clip.sample(f / fps)
        pose = ragdoll.step(1 / fps, target)
        goal = clamp_angle(target.rotation, s.min_angle, s.max_angle)
        errors.append(np.abs(wrapped(pose.rotation - goal)))
    return np.array(errors)


def test_powered_ragdoll_tracks_the_walk():
    s = human_skeleton()
    walk = human_walk(s)
    ragdoll = Ragdoll(s, gravity=GRAVITY, strength=1.0, root_strength=1.0)
    ragdoll.start(walk.sample(0.0), walk.sample(-1 / 60), 1 / 60)
    errors = track(ragdoll, walk, 120)
    # Stated error: RMS over every joint and frame of two walk cycles under gravity
    # within 0.05 rad, and each joint's median error within 0.025 rad (1.4°).
    assert np.sqrt(np.mean(errors ** 2)) < 0.05
    assert np.median(errors, axis=0).max() < 0.025


def test_a_hit_knocks_the_powered_ragdoll_and_it_recovers():
    s = human_skeleton()
    stand = Clip("stand", s, [Track("Head", "angle", [0.0, 1.0], [0.0, 0.0])], wrap="loop")
    ragdoll = Ragdoll(s, gravity=GRAVITY, strength=0.5, root_strength=1.0)
    held = track(ragdoll, stand, 30)
    # Under gravity the joints hold the stance within 0.02 rad.
    assert held[-1].max() < 0.02
    head = s.index("Head")
    mass = ragdoll.engine.bodies[head].mass
    ragdoll.hit("Head", (mass * 2000.0, 0.0))
    knocked = track(ragdoll, stand, 6)
    assert knocked[:, [s.index("Neck"), head]].max() > 0.3
    settled = track(ragdoll, stand, 120)
    assert settled[-10:].max() < 0.02


def test_the_first_ragdoll_step_continues_the_clips_motion():
    s = human_skeleton()
    swing = Clip("swing", s, [
        Track("Root", "translation", [0.0, 1.0], [[0.0, 0.0], [120.0, 60.0]]),
        Track("LArm", "angle", [0.0, 1.0], [s.rest_rotation[s.index("LArm")],
                                            s.rest_rotation[s.index("LArm")] + 1.5]),
    ])
    dt = 1 / 120
    t = 0.5
    ragdoll = Ragdoll(s, gravity=(0.0, 0.0))
    ragdoll.start(swing.sample(t), swing.sample(t - dt), dt)
    moved = fk(s, ragdoll.step(dt))[:, :2, 2]
    expected = fk(s, swing.sample(t + dt))[:, :2, 2]
    now = fk(s, swing.sample(t))[:, :2, 2]
    step = np.linalg.norm(expected - now, axis=-1)
    assert step.min() > 0.9
    # Every body moved on as the clip does: within 2% of a frame's motion.
    assert np.linalg.norm(moved - expected, axis=-1).max() < 0.02 * step.min()
    # Without the previous pose the ragdoll starts at rest.
    still = Ragdoll(s, gravity=(0.0, 0.0))
    still.start(swing.sample(t))
    assert np.abs(fk(s, still.step(dt))[:, :2, 2] - now).max() < 1e-9


def test_bake_to_a_clip_round_trip():
    s = human_skeleton()
    floor = [Plane((0.0, FLOOR_Y), (0.0, 1.0))]
    baked = Ragdoll(s, colliders=floor, gravity=GRAVITY)
    clip = baked.bake(1.0, 30.0, name="fall")
    twin = Ragdoll(s, colliders=floor, gravity=GRAVITY)
    poses = [twin.pose()] + [twin.step(1 / 30) for _ in range(30)]
    assert clip.name == "fall"
    assert clip.duration == pytest.approx(1.0)
    for f, pose in enumerate(poses):
        sampled = clip.sample(f / 30)
        assert np.allclose(fk(s, sampled), fk(s, pose), atol=1e-9)
    assert np.abs(fk(s, poses[-1])[:, 1, 2] - fk(s, poses[0])[:, 1, 2]).max() > 10


def test_blend_hands_the_character_back_to_its_animation():
    s = human_skeleton()
    walk = human_walk(s)
    ragdoll = Ragdoll(s, gravity=GRAVITY)
    for _ in range(20):
        ragdoll.step(1 / 60)
    limp = ragdoll.pose()
    anim = walk.sample(0.3)
    assert ragdoll.blend(anim, 0.0).allclose(limp)
    assert ragdoll.blend(anim, 1.0).allclose(anim)
    half = ragdoll.blend(anim, 0.5)
    mid = limp.rotation + 0.5 * wrapped(anim.rotation - limp.rotation)
    assert np.abs(wrapped(half.rotation - mid)).max() < 1e-9
    assert np.allclose(half.translation, 0.5 * (limp.translation + anim.translation))


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"radius": {"Tail": 3.0}}, "Tail"),
    ({"radius": -1.0}, "radius"),
    ({"radius": {"LArm": 0.0}}, "radius"),
    ({"density": -2.0}, "density"),
    ({"density": float("nan")}, "density"),
    ({"strength": -1.0}, "strength"),
    ({"gravity": (0.0, 1.0, 2.0)}, "gravity"),
    ({"rate": 0.0}, "rate"),
    ({"iterations": 0}, "iterations"),
    ({"frequency": 0.0}, "frequency"),
])
def test_bad_settings_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Ragdoll(human_skeleton(), **kwargs)


@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan"), float("inf")])
def test_bad_time_steps_are_refused(dt):
    ragdoll = Ragdoll(human_skeleton())
    with pytest.raises(ValueError, match="dt"):
        ragdoll.step(dt)
    s = ragdoll.skeleton
    with pytest.raises(ValueError, match="dt"):
        ragdoll.start(s.rest_pose(), s.rest_pose(), dt)


def test_bad_hits_and_poses_are_refused():
    s = human_skeleton()
    ragdoll = Ragdoll(s)
    with pytest.raises(ValueError, match="Tail"):
        ragdoll.hit("Tail", (1.0, 0.0))
    with pytest.raises(ValueError, match="impulse"):
        ragdoll.hit("Head", (1.0, float("nan")))
    broken = s.rest_pose()
    broken.rotation[3] = np.nan
    with pytest.raises(ValueError, match="Head"):
        ragdoll.start(broken)


def test_a_simulation_that_blows_up_stops_naming_the_body():
    s = human_skeleton()
    ragdoll = Ragdoll(s, gravity=GRAVITY)
    with pytest.raises(SimulationError, match="LFoot"):
        ragdoll.hit("LFoot", (1e300, 1e300))
    crushed = Ragdoll(s, gravity=(0.0, -1e300))
    with pytest.raises(SimulationError, match=r"body '(" + "|".join(s.names) + ")'"):
        crushed.step(1 / 60)


def test_without_pymunk_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pymunk", None)
    with pytest.raises(ImportError, match=r'bones\[physics\]'):
        Ragdoll(human_skeleton())


def test_kinematic_bones_follow_the_target_and_the_rest_hangs_from_them():
    s = human_skeleton()
    ragdoll = Ragdoll(s, gravity=GRAVITY, kinematic=["Root", "Back"])
    target = s.rest_pose()
    target.translation[0] = (30.0, 5.0)
    for _ in range(240):
        pose = ragdoll.step(1 / 60, target)
    root = ragdoll.engine.bodies[s.index("Root")]
    assert tuple(root.position) == pytest.approx((30.0, 5.0), abs=1e-9)
    world = fk(s, pose)
    # The pinned back holds still; the legs hang from the pinned hips (pivots hold within
    # 0.01 units), swung from their setup slant to straight below the hips.
    assert world[s.index("Back"), :2, 2] == pytest.approx((30.0, 5.0), abs=1e-6)
    assert np.linalg.norm(world[s.index("LThigh"), :2, 2] - (30.0, 5.0)) < 0.01
    rest_foot = fk(s, target)[s.index("LFoot"), 0, 2]
    assert abs(rest_foot - 30.0) > 8.0
    assert abs(world[s.index("LFoot"), 0, 2] - 30.0) < 3.0
    with pytest.raises(ValueError, match="kinematic"):
        Ragdoll(s, kinematic=["Tail"])
