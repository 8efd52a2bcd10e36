"""Contacts: the tutorial's kick stops at the wall, the rest of the body keeps its animation,
joint limits hold, touches are events on the clip event path; capsule distances against
independent computations; the Numba kernel against the NumPy reference; bad input."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.anim import Clip, Mixer, Track
from bones.physics import Box, Capsule, Contacts, Plane, Segment, Sphere
from bones.physics.colliders import pack, signed_distance
from bones.physics.contacts import query_kernel, query_numpy
from bones.samples import human_skeleton
from bones.skeleton import SkeletonBuilder

LEG = ("RThigh", "RShin", "RFoot")
WALL_X = 60.0


def kick_clip(skeleton: bones.Skeleton) -> Clip:
    """One second: the right thigh swings from its setup angle up to -35° and back while the
    shin straightens; the left arm swings too (a bone outside the leg)."""
    r = skeleton.rest_rotation
    times = np.array([0.0, 0.5, 1.0])
    thigh, shin, arm = (skeleton.index(n) for n in ("RThigh", "RShin", "LArm"))
    return Clip("kick", skeleton, [
        Track("RThigh", "angle", times, [r[thigh], np.deg2rad(-35.0), r[thigh]], "linear"),
        Track("RShin", "angle", times, [r[shin], np.deg2rad(2.0), r[shin]], "linear"),
        Track("LArm", "angle", times, [r[arm], 0.3, r[arm]], "linear"),
    ], duration=1.0)


@pytest.fixture(scope="module")
def kick():
    skeleton = human_skeleton()
    clip = kick_clip(skeleton)
    times = np.linspace(0.0, 1.0, 61)
    return skeleton, clip, times, clip.sample(times)


def test_the_kick_stops_at_the_wall(kick):
    skeleton, _, _, animated = kick
    wall = Plane((WALL_X, 0.0), (-1.0, 0.0), name="wall")
    contacts = Contacts(skeleton, [wall], bones=LEG)
    solved = contacts.apply(animated)
    leg = skeleton.indices(LEG)
    leg_length = float(skeleton.rest_length[leg].sum())
    foot = skeleton.index("RFoot")
    before = bones.tails(bones.fk(skeleton, animated), animated.length)
    after = bones.tails(bones.fk(skeleton, solved), solved.length)
    assert before[:, foot, 0].max() > WALL_X + 10.0       # the animation kicks through the wall
    # every leg capsule (tip and head) stays on its side of the plane, by its radius
    radius = contacts.radius
    world = bones.fk(skeleton, solved)
    heads = bones.heads(world)
    for k, b in enumerate(leg):
        limit = WALL_X - radius[k] + 1e-6 * leg_length
        assert after[:, b, 0].max() <= limit
        assert heads[:, b, 0].max() <= limit
    # where the animation would cross, the leg rests on the surface, not short of it: its
    # nearest capsule touches (measured here from the heads and tips, independently)
    crossing = before[:, foot, 0] > WALL_X - radius[2]
    assert crossing.sum() > 10
    gap = np.min([WALL_X - radius[k] - np.maximum(after[:, b, 0], heads[:, b, 0])
                  for k, b in enumerate(leg)], axis=0)
    np.testing.assert_allclose(gap[crossing], 0.0, atol=1e-6 * leg_length)
    # bones outside the leg's chain keep the animation exactly, in every frame
    others = [j for j in range(skeleton.n_bones) if j not in set(leg.tolist())]
    np.testing.assert_array_equal(solved.rotation[:, others], animated.rotation[:, others])
    np.testing.assert_array_equal(solved.translation, animated.translation)
    # frames without a touch are the animation, leg included
    np.testing.assert_array_equal(solved.rotation[~crossing], animated.rotation[~crossing])
    # joint limits hold
    assert np.all(solved.rotation >= skeleton.min_angle - 1e-12)
    assert np.all(solved.rotation <= skeleton.max_angle + 1e-12)


def test_a_wall_out_of_reach_changes_nothing(kick):
    skeleton, _, _, animated = kick
    contacts = Contacts(skeleton, [Plane((500.0, 0.0), (-1.0, 0.0))], bones=LEG)
    solved = contacts.apply(animated)
    np.testing.assert_array_equal(solved.rotation, animated.rotation)
    assert contacts.events == []


def test_touches_are_events_on_the_mixer_path(kick):
    skeleton, clip, _, _ = kick
    wall = Plane((WALL_X, 0.0), (-1.0, 0.0), name="wall")
    contacts = Contacts(skeleton, [wall], bones=LEG)
    mixer = Mixer(skeleton, [clip])
    mixer.play("kick")
    heard: list = []
    mixer.listeners.append(heard.append)
    fired = []
    t = 0.0
    for _ in range(60):
        fired += mixer.update(1 / 60)
        t += 1 / 60
        contacts.apply(mixer.pose(), time=t, mixer=mixer)
        fired += contacts.events
    contact_events = [e for e in heard if e.clip == "contacts"]
    phases = [(e.event.name, e.event.value.bone) for e in contact_events]
    assert phases[0] == ("contact", "RFoot")
    assert ("release", "RFoot") in phases
    first = contact_events[0]
    assert isinstance(first, bones.anim.mixer.FiredEvent)
    assert first.event.value.collider_name == "wall"
    assert first.event.value.point[0] == pytest.approx(WALL_X, abs=1e-6)
    assert first.event.value.normal == pytest.approx((-1.0, 0.0))
    assert 0.1 < first.time < 0.5 and first.event.time == first.time
    # the same objects the mixer's listeners heard are in each call's events
    assert [e for e in fired if e.clip == "contacts"] == contact_events


def test_batched_like_one_by_one(kick):
    skeleton, _, _, animated = kick
    wall = [Plane((WALL_X, 0.0), (-1.0, 0.0)), Sphere((30.0, -40.0), 8.0)]
    batch = bones.Pose(animated.translation[:12].reshape(3, 4, -1, 2),
                       animated.rotation[:12].reshape(3, 4, -1),
                       animated.scale[:12].reshape(3, 4, -1, 2),
                       animated.length[:12].reshape(3, 4, -1))
    solved = Contacts(skeleton, wall, bones=LEG).apply(batch)
    assert solved.shape == (3, 4)
    for i in range(12):
        one = Contacts(skeleton, wall, bones=LEG).apply(animated[i])
        np.testing.assert_allclose(solved.rotation.reshape(12, -1)[i], one.rotation, atol=1e-9)


def _leg3d() -> bones.Skeleton:
    b = SkeletonBuilder(dim=3)
    b.add_bone("Hips")
    b.add_bone("Thigh", "Hips", rotation=(np.cos(-np.pi / 4), 0, 0, np.sin(-np.pi / 4)),
               length=4.5)
    b.add_bone("Shin", "Thigh", length=4.2)
    b.add_bone("Foot", "Shin", rotation=(np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)),
               length=1.2)
    s = b.build()
    s = s.with_ball_socket("Thigh", np.deg2rad(100), -0.3, 0.3)
    s = s.with_hinge("Shin", (0, 0, 1), -2.5, 0.0)
    return s.with_hinge("Foot", (0, 0, 1), -0.5, 0.5)


def _turned(skeleton: bones.Skeleton, bone: str, angle: np.ndarray) -> bones.Pose:
    rest = skeleton.rest_pose().broadcast_to(angle.shape)
    pose = bones.Pose(rest.translation, rest.rotation, rest.scale, rest.length)
    i = skeleton.index(bone)
    turn = np.stack([np.cos(angle / 2), 0 * angle, 0 * angle, np.sin(angle / 2)], -1)
    pose.rotation[:, i] = bones.math.quaternion.multiply(turn, pose.rotation[:, i])
    return pose


@pytest.mark.parametrize("collider", [
    Plane((6.0, 0.0, 0.0), (-1.0, 0.0, 0.0)),
    Box((9.0, -4.0, 0.0), (3.0, 6.0, 3.0)),
    Sphere((8.5, -6.0, 0.0), 3.0),
    Capsule((7.0, -10.0, -3.0), (7.0, 0.0, 3.0), 1.0),
])
def test_3d_leg_kept_out_of_every_collider_kind(collider):
    skeleton = _leg3d()
    animated = _turned(skeleton, "Thigh", np.linspace(0.0, 1.3, 14))
    contacts = Contacts(skeleton, [collider], bones=["Thigh", "Shin", "Foot"], radius=0.3)
    before = contacts.query(animated).distance.min()
    assert before < -0.5
    solved = contacts.apply(animated)
    after = contacts.query(solved).distance
    assert after.min() >= -1e-6 * 9.9
    np.testing.assert_array_equal(solved.rotation[:, 0], animated.rotation[:, 0])
    # limits: the shin and foot stay hinges within range, the thigh within its cone
    rest = skeleton.rest_rotation
    for bone, lo, hi in (("Shin", -2.5, 0.0), ("Foot", -0.5, 0.5)):
        j = skeleton.index(bone)
        delta = bones.math.quaternion.multiply(
            bones.math.quaternion.conjugate(rest[j]), solved.rotation[:, j])
        np.testing.assert_allclose(delta[:, 1:3], 0.0, atol=1e-9)
        angle = 2 * np.arctan2(delta[:, 3], delta[:, 0])
        angle = (angle + np.pi) % (2 * np.pi) - np.pi
        assert np.all((angle >= lo - 1e-9) & (angle <= hi + 1e-9))


def _segment_point_distance(a, b, p):
    """Independent closed form: distance from p to the segment a-b."""
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0, 1)
    return np.linalg.norm(p - (a + t * ab))


def test_capsule_distances_against_closed_forms_and_dense_sampling():
    rng = np.random.default_rng(3)
    colliders = [Sphere(rng.normal(size=3), 0.7), Capsule(rng.normal(size=3),
                                                          rng.normal(size=3), 0.4),
                 Box(rng.normal(size=3), (0.5, 0.9, 0.3), rng.normal(size=4)),
                 Plane(rng.normal(size=3), rng.normal(size=3))]
    packed = pack(colliders, 3)
    heads = rng.normal(size=(1, 40, 3)) * 2
    tails = heads + rng.normal(size=(1, 40, 3))
    radii = rng.uniform(0, 0.3, 40)
    dist, param, _ = query_numpy(heads, tails, radii, packed)
    s = np.linspace(0, 1, 20001)
    for b in range(40):
        h, t = heads[0, b], tails[0, b]
        pts = h + s[:, None] * (t - h)
        sphere = min(np.linalg.norm(pts - colliders[0].center, axis=1)) - 0.7
        c = colliders[1]
        capsule = min(_segment_point_distance(c.a, c.b, p) for p in pts[::50]) - 0.4
        plane = min((pts - colliders[3].point) @ colliders[3].normal)
        box = colliders[2]
        rot = bones.math.quaternion.to_matrix(box.rotation)
        local = (pts - box.center) @ rot
        q = np.abs(local) - box.half_size
        sdf = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
        expect = np.array([sphere, capsule, sdf.min(), plane]) - radii[b]
        np.testing.assert_allclose(dist[0, b], expect, atol=2e-4)
    assert np.all((param >= 0) & (param <= 1))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kind", ["plane", "sphere", "capsule", "segment", "box"])
def test_closed_forms_against_dense_sampling(dim, kind):
    """The kernel's closed forms: no sampled point of the bone lies deeper than the deepest
    point found (within rounding), the best of 20,001 samples is no more than the sampling
    step's worth above it, and the distance there is the collider's distance evaluated
    independently (NumPy)."""
    rng = np.random.default_rng(11 + dim)

    def v():
        return rng.normal(size=dim) * 0.7

    collider = {"plane": lambda: Plane(v(), v()), "sphere": lambda: Sphere(v(), 0.8),
                "capsule": lambda: Capsule(v(), v(), 0.5), "segment": lambda: Segment(v(), v()),
                "box": lambda: Box(v(), np.abs(v()) + 0.2, rng.normal() if dim == 2
                                   else rng.normal(size=4))}[kind]()
    row = pack([collider], dim)
    heads = np.zeros((1, 200, 3))
    heads[..., :dim] = rng.normal(size=(1, 200, dim)) * 1.2
    tails = heads.copy()
    tails[..., :dim] += rng.normal(size=(1, 200, dim)) * 1.5
    dist, param, _ = query_kernel(heads, tails, np.zeros(200), row)
    s = np.linspace(0.0, 1.0, 20001)
    points = heads[0, :, None] + s[:, None] * (tails - heads)[0, :, None]
    sampled = signed_distance(row[0], points)[0].min(axis=1)
    length = np.linalg.norm(tails - heads, axis=-1)[0]
    assert np.all(dist[0, :, 0] <= sampled + 1e-12)
    assert np.all(sampled - dist[0, :, 0] <= 1e-4 * length + 1e-12)
    at = heads[0] + param[0, :, 0, None] * (tails - heads)[0]
    np.testing.assert_allclose(signed_distance(row[0], at)[0], dist[0, :, 0], atol=1e-12)
    assert (dist < 0.1).sum() >= 3 and (dist > 0).any()   # near or inside, and apart


def test_kernel_matches_numpy_reference():
    rng = np.random.default_rng(7)
    for dim in (2, 3):
        def v():
            return rng.normal(size=dim) * 2  # noqa: B023
        colliders = [Plane(v(), v()), Sphere(v(), 0.8), Capsule(v(), v(), 0.5), Segment(v(), v()),
                     Box(v(), np.abs(v()) + 0.2, rng.normal() if dim == 2 else rng.normal(size=4))]
        packed = pack(colliders, dim)
        heads = np.zeros((50, 6, 3))
        tails = np.zeros((50, 6, 3))
        heads[..., :dim] = rng.normal(size=(50, 6, dim)) * 3
        tails[..., :dim] = heads[..., :dim] + rng.normal(size=(50, 6, dim))
        radii = rng.uniform(0, 0.4, 6)
        a = query_numpy(heads, tails, radii, packed)
        b = query_kernel(heads, tails, radii, packed)
        np.testing.assert_allclose(a[0], b[0], atol=1e-9)   # distances
        np.testing.assert_allclose(a[1], b[1], atol=1e-6)   # where along the bone
        # the normal: the same where the distance is smooth there; where the deepest point
        # sits on a crease (two box faces, a bone crossing a capsule's axis) any normal of
        # the crease is one, so the kernel's is checked as the direction the distance grows
        # fastest in, by the NumPy evaluator of the collider's distance
        agree = np.abs(a[2] - b[2]).max(axis=-1) < 1e-9
        assert agree.mean() > 0.8
        point = heads[:, :, None] + b[1][..., None] * (tails - heads)[:, :, None]
        step = 1e-6
        for c, row in enumerate(packed):
            here = signed_distance(row, point[:, :, c])[0]
            out = signed_distance(row, point[:, :, c] + step * b[2][:, :, c])[0]
            np.testing.assert_allclose(out - here, step, rtol=1e-3)


def test_far_pairs_get_a_lower_bound_when_asked():
    rng = np.random.default_rng(5)
    colliders = [Capsule(rng.normal(size=3), rng.normal(size=3), 0.3),
                 Box(rng.normal(size=3), (0.4, 0.2, 0.6), rng.normal(size=4))]
    packed = pack(colliders, 3)
    heads = rng.normal(size=(30, 4, 3)) * 4
    tails = heads + rng.normal(size=(30, 4, 3))
    radii = np.full(4, 0.1)
    exact = query_kernel(heads, tails, radii, packed)[0]
    for query in (query_kernel, query_numpy):
        bounded = query(heads, tails, radii, packed, 0.5)[0]
        near = exact <= 0.5
        np.testing.assert_allclose(bounded[near], exact[near], atol=1e-9)
        assert np.all(bounded <= exact + 1e-9)
        bound = np.abs(bounded - exact) > 1e-9
        assert np.all(bounded[bound] > 0.5)
        assert bound.sum() > 20


def test_bad_input_names_the_parameter():
    s = human_skeleton()
    wall = Plane((WALL_X, 0.0), (-1.0, 0.0))
    with pytest.raises(ValueError, match="'Tail': no such bone"):
        Contacts(s, [wall], bones=["Tail"])
    with pytest.raises(ValueError, match="radius of bone 'RShin'"):
        Contacts(s, [wall], bones=LEG, radius={"RShin": -1.0})
    with pytest.raises(ValueError, match="radius"):
        Contacts(s, [wall], bones=LEG, radius=[1.0, np.nan, 1.0])
    with pytest.raises(ValueError, match="not one of the contact bones"):
        Contacts(s, [wall], bones=LEG, radius={"Head": 1.0})
    with pytest.raises(ValueError, match="iterations"):
        Contacts(s, [wall], bones=LEG, iterations=0)
    for tolerance in (0.0, 1.0, -1e-9, float("nan")):
        with pytest.raises(ValueError, match=r"tolerance must be a number in \(0, 1\)"):
            Contacts(s, [wall], bones=LEG, tolerance=tolerance)
    with pytest.raises(ValueError, match=r"colliders\[0\].*3D"):
        Contacts(s, [Plane((0, 0, 0), (1, 0, 0))], bones=LEG)
    with pytest.raises(ValueError, match="normal must be a non-zero"):
        Plane((0, 0), (0, 0))
    with pytest.raises(ValueError, match="radius must be finite and > 0"):
        Sphere((0, 0), 0.0)
    with pytest.raises(ValueError, match="radius must be finite and > 0"):
        Sphere((0, 0), -2.0)
    with pytest.raises(ValueError, match="no size"):
        Capsule((1, 1), (1, 1), 0.0)
    with pytest.raises(ValueError, match="half_size"):
        Box((0, 0), (1.0, 0.0))
    with pytest.raises(ValueError, match="center must be finite"):
        Sphere((np.nan, 0), 1.0)
    contacts = Contacts(s, [wall], bones=LEG)
    pose = s.rest_pose()
    pose.rotation[3] = np.nan
    with pytest.raises(ValueError, match="pose rotation is not finite"):
        contacts.apply(pose)


def test_physics_is_light_to_import():
    import subprocess
    import sys

    code = ("import sys, bones; assert 'bones.physics' not in sys.modules; "
            "from bones.physics import Contacts, Springs, Plane; "
            "assert 'numba' not in sys.modules, 'numba'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_2d_chain_under_a_stretched_parent_rests_on_the_wall(kick):
    """The 2D chain solve's Jacobian accounts for a parent scaled unevenly (its frame turns
    the leg's rotations into shears): the kick still stops on the wall, checked by FK."""
    skeleton, _, _, animated = kick
    pose = bones.Pose(animated.translation.copy(), animated.rotation.copy(),
                      animated.scale.copy(), animated.length.copy())
    hips = skeleton.parents[skeleton.index("RThigh")]
    pose.scale[:, hips] = (1.4, 0.6)
    wall = Plane((WALL_X, 0.0), (-1.0, 0.0))
    contacts = Contacts(skeleton, [wall], bones=LEG)
    before = contacts.query(pose).distance.min(axis=(1, 2))
    assert (before < -1.0).sum() > 5
    solved = contacts.apply(pose)
    world = bones.fk(skeleton, solved)
    leg = skeleton.indices(LEG)
    length = float(skeleton.rest_length[leg].sum())
    heads = bones.heads(world)[:, leg, 0]
    tails = bones.tails(world, solved.length)[:, leg, 0]
    gap = (WALL_X - contacts.radius) - np.maximum(heads, tails)
    assert gap.min() >= -1e-6 * length
    np.testing.assert_allclose(gap.min(axis=1)[before < 0], 0.0, atol=1e-6 * length)


def test_shear_outside_the_leg_passes_through(kick):
    """A shear on a bone outside the walked ones (the left arm) comes out as it went in, and
    the leg still stops at the wall; a pose without shear stays without."""
    skeleton, _, _, animated = kick
    arm = skeleton.index("LArm")
    shear = np.zeros((*animated.shape, skeleton.n_bones, 2))
    shear[..., arm, :] = (0.2, -0.1)
    sheared = animated.replace(shear=shear)
    wall = Plane((WALL_X, 0.0), (-1.0, 0.0), name="wall")
    solved = Contacts(skeleton, [wall], bones=LEG).apply(sheared)
    assert solved.given_shear is not None
    np.testing.assert_array_equal(solved.shear, shear)
    plain = Contacts(skeleton, [wall], bones=LEG).apply(animated)
    np.testing.assert_allclose(solved.rotation, plain.rotation, atol=1e-9)
    one = Contacts(skeleton, [wall], bones=LEG).apply(sheared[30])
    np.testing.assert_array_equal(one.shear, shear[30])
