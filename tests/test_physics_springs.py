"""Spring chains: the same motion at 30, 60 and 144 fps and in bullet time agrees; an undamped
spring keeps its amplitude and a damped one decays as the damping says (closed forms); a
pendulum swings with its closed-form period; teleport, limit, mix, colliders, reset; the
Numba kernels against the NumPy references; bad input."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones._threads import parallel_for
from bones.physics import BoneSphere, Plane, SimulationError, Sphere, Springs, _spring_kernels
from bones.skeleton import SkeletonBuilder

H = 1 / 60


def tail_skeleton(bones_in_chain: int = 6, length: float = 10.0, dim: int = 2,
                  angle: float = -np.pi / 2) -> bones.Skeleton:
    """A root with a chain hanging from it (2D: pointing at `angle`; 3D: down -y)."""
    b = SkeletonBuilder(dim=dim)
    b.add_bone("Root")
    prev = "Root"
    for i in range(bones_in_chain):
        if dim == 2:
            rotation = angle if i == 0 else 0.0
        else:
            rotation = (np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)) if i == 0 else None
        b.add_bone(f"T{i}", prev, rotation=rotation, length=length)
        prev = f"T{i}"
    return b.build()


def driven(skeleton: bones.Skeleton, t: float) -> bones.Pose:
    """The root swaying and turning: a character's hips carrying a tail."""
    p = skeleton.rest_pose()
    p.translation[0, :2] = (10 * np.sin(2 * np.pi * 0.7 * t), 10 / 3 * np.sin(2 * np.pi * 1.3 * t))
    if skeleton.dim == 2:
        p.rotation[0] = 0.3 * np.sin(np.pi * t)
    else:
        a = 0.3 * np.sin(np.pi * t)
        p.rotation[0] = (np.cos(a / 2), 0.0, 0.0, np.sin(a / 2))
    return p


def tips_at_sixths(skeleton, fps: float, seconds: float = 4.0, time_scale: float = 1.0,
                   **params) -> dict[int, np.ndarray]:
    """The chain's world tip at every sixth of a second of animation time, played at `fps`
    (a sixth is a whole number of frames at 30, 60 and 144)."""
    springs = Springs(skeleton, [("T0", f"T{skeleton.n_bones - 2}")], **params)
    dt = 1 / fps
    out = {}
    frames = round(seconds * fps / time_scale)
    for f in range(frames + 1):
        t = f * dt * time_scale
        pose = springs.step(driven(skeleton, t), dt, time_scale=time_scale)
        sixth = round(t * 6)
        if abs(t * 6 - sixth) < 1e-9:
            world = bones.fk(skeleton, pose)
            out[sixth] = bones.tails(world, pose.length)[-1]
    return out


PARAMS = {"stiffness": 100.0, "damping": 6.0, "gravity": (0.0, -200.0)}


VRM_3D = {"model": "vrm", "stiffness": 40.0, "drag": 0.15, "gravity": (0.0, -150.0, 0.0)}


@pytest.mark.parametrize(("case", "fps"), [("spine 2D", 30), ("spine 2D", 144),
                                           ("vrm 3D", 30), ("vrm 3D", 60), ("vrm 3D", 144)])
def test_same_motion_at_any_frame_rate(case, fps):
    """The chain's tip at 30, 60 or 144 fps within 1% of its length of the same motion at
    60 fps: a six-bone 2D tail under the spine law, a four-bone 3D tail under the VRM law."""
    if case == "spine 2D":
        s, params, chain_length, swing = tail_skeleton(), PARAMS, 60.0, 0.3
    else:
        s, params, chain_length, swing = tail_skeleton(4, dim=3), VRM_3D, 40.0, 0.2
    reference = tips_at_sixths(s, 60, **params)
    other = tips_at_sixths(s, fps, **params)
    assert set(other) == set(reference)
    moved = max(np.linalg.norm(reference[k] - reference[0]) for k in reference)
    assert moved > swing * chain_length          # the tail really swings
    worst = max(np.linalg.norm(other[k] - reference[k]) for k in reference)
    assert worst <= 0.01 * chain_length


def test_bullet_time_gives_the_same_motion():
    s = tail_skeleton()
    reference = tips_at_sixths(s, 60, **PARAMS)
    slow = tips_at_sixths(s, 60, time_scale=0.25, **PARAMS)
    worst = max(np.linalg.norm(slow[k] - reference[k]) for k in reference)
    assert worst <= 1e-9 * 60


def test_bullet_time_from_the_mixer():
    s = tail_skeleton(2)
    mixer = bones.Mixer(s)
    mixer.time_scale = 0.5
    a = Springs(s, [("T0", "T1")], **PARAMS)
    b = Springs(s, [("T0", "T1")], **PARAMS)
    for f in range(30):
        pose = driven(s, f * H * 0.5)
        pa = a.step(pose, H, mixer=mixer)
        pb = b.step(pose, H, time_scale=0.5)
    np.testing.assert_array_equal(pa.rotation, pb.rotation)


def swing(stiffness: float, damping: float, theta0: float, seconds: float,
          gravity: float = 0.0, length: float = 10.0, rate: float = 60.0
          ) -> tuple[np.ndarray, np.ndarray]:
    """One bone deflected by theta0 and let go (its root still): the angle from rest at every
    frame (60 fps)."""
    s = tail_skeleton(1, length, angle=0.0 if not gravity else -np.pi / 2)
    springs = Springs(s, ["T0"], stiffness=stiffness, damping=damping,
                      gravity=(0.0, -gravity), rate=rate)
    rest = s.rest_pose()
    start = rest.replace(rotation=rest.rotation + np.array([0.0, theta0]))
    springs.step(start, H)
    times, angles = [], []
    for f in range(1, int(seconds * 60) + 1):
        out = springs.step(rest, H)
        times.append(f * H)
        angles.append(out.rotation[1] - rest.rotation[1])
    return np.array(times), np.array(angles)


def _period(t: np.ndarray, x: np.ndarray) -> float:
    """The mean period of x(t) from its zero crossings (linearly interpolated between
    frames), after the first tenth of a second (the release)."""
    keep = t > 0.1
    t, x = t[keep], x[keep]
    i = np.flatnonzero(np.sign(x[1:]) != np.sign(x[:-1]))
    crossings = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    return float(2 * np.mean(np.diff(crossings)))


def _peaks(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.abs(x)
    i = np.flatnonzero((a[1:-1] >= a[:-2]) & (a[1:-1] >= a[2:])) + 1
    return t[i], a[i]


def test_undamped_spring_keeps_its_amplitude():
    theta0 = 0.05
    t, theta = swing(40.0, 0.0, theta0, 10.0)
    _, peaks = _peaks(t, theta)
    assert len(peaks) > 15
    # the first peak is the frame of release (sampled a step after it)
    assert np.all(np.abs(peaks[1:] / theta0 - 1.0) <= 0.01)
    # and it swings at the spring's frequency, sqrt(stiffness) (per unit mass)
    assert _period(t, theta) == pytest.approx(2 * np.pi / np.sqrt(40.0), rel=0.002)


def test_damped_spring_decays_as_the_damping_says():
    theta0, c = 0.05, 0.5
    t, theta = swing(40.0, c, theta0, 10.0)
    tp, peaks = _peaks(t, theta)
    # x'' = -k x - c x': the envelope of every peak is theta0 exp(-c t / 2); the output lags
    # the last step by one step (it interpolates between the last two)
    expected = theta0 * np.exp(-c * (tp - H) / 2)
    np.testing.assert_allclose(peaks, expected, rtol=0.01)
    assert peaks[-1] < 0.1 * theta0


def test_pendulum_period_under_gravity():
    g, length = 400.0, 10.0
    exact = 2 * np.pi * np.sqrt(length / g)
    # the steps' error shrinks with the square of the step: 60 steps a second, then 240
    t, theta = swing(0.0, 0.0, 0.05, 6.0, gravity=g, length=length)
    assert _period(t, theta) == pytest.approx(exact, rel=0.005)
    t, theta = swing(0.0, 0.0, 0.05, 6.0, gravity=g, length=length, rate=240.0)
    assert _period(t, theta) == pytest.approx(exact, rel=0.0005)


def _hanging_run(jump: float, teleport: bool, frames: int = 40) -> list[np.ndarray]:
    s = tail_skeleton(3)
    springs = Springs(s, [("T0", "T2")], **PARAMS)
    out = []
    for f in range(frames):
        pose = driven(s, f * H)
        if f >= 20:
            pose.translation[0, 0] += jump
        if f == 20 and teleport:
            springs.teleport((jump, 0.0))
        out.append(springs.step(pose, H).rotation.copy())
    return out


def test_teleport_moves_the_chain_without_a_whip():
    still = _hanging_run(0.0, False)
    moved = _hanging_run(1000.0, True)
    for a, b in zip(still, moved, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)
    whipped = _hanging_run(1000.0, False)
    assert max(np.abs(w - a).max() for w, a in zip(whipped, still, strict=True)) > 0.5


def _trail(speed: float, limit: float) -> float:
    s = tail_skeleton(1)
    springs = Springs(s, ["T0"], stiffness=50.0, damping=3.0, limit=limit)
    angle = 0.0
    for f in range(240):
        pose = s.rest_pose()
        pose.translation[0, 0] = speed * f * H
        angle = springs.step(pose, H).rotation[1] - pose.rotation[1]
    return float(angle)


def test_limit_carries_fast_movement_without_lag():
    slow = _trail(30.0, np.inf)
    assert abs(slow) > 0.01
    fast_limited = _trail(3000.0, 30.0)
    assert fast_limited == pytest.approx(slow, rel=1e-6)
    assert abs(_trail(3000.0, np.inf)) > 10 * abs(slow)


def test_inertia_zero_follows_the_character():
    s = tail_skeleton(2)
    springs = Springs(s, [("T0", "T1")], inertia=0.0, **PARAMS)
    for f in range(30):
        pose = s.rest_pose()
        pose.translation[0, 0] = 200 * f * H
        out = springs.step(pose, H)
    # carried along rigidly, the chain hangs where gravity and stiffness balance, as if still
    still = Springs(s, [("T0", "T1")], inertia=0.0, **PARAMS)
    for _ in range(30):
        ref = still.step(s.rest_pose(), H)
    np.testing.assert_allclose(out.rotation, ref.rotation, atol=1e-9)


@pytest.mark.parametrize("dim", [2, 3])
def test_inertia_zero_follows_a_turning_character_rigidly(dim):
    """Carried with the character's turn as well as its movement, a chain at rest in the
    character's frame stays at rest: the output is the animation, bone for bone."""
    s = tail_skeleton(3, dim=dim)
    springs = Springs(s, [("T0", "T2")], inertia=0.0, stiffness=100.0, damping=6.0)
    for f in range(60):
        pose = s.rest_pose()
        pose.translation[0, :2] = (40 * f * H, 10 * np.sin(3 * f * H))
        a = 2.5 * f * H
        if dim == 2:
            pose.rotation[0] = a
        else:
            pose.rotation[0] = (np.cos(a / 2), 0.0, 0.0, np.sin(a / 2))
        out = springs.step(pose, H)
        np.testing.assert_allclose(bones.fk(s, out), bones.fk(s, pose), atol=1e-9)


def test_a_hitch_ends_its_steps_at_the_frame():
    """A frame longer than MAX_STEPS steps runs its capped steps over the whole frame: the
    chain ends the frame hanging from where the character is, not from where it was part
    of the way."""
    from bones.physics.springs import MAX_STEPS

    s = tail_skeleton(2)
    springs = Springs(s, [("T0", "T1")], **PARAMS)
    for _ in range(5):
        springs.step(s.rest_pose(), H)
    pose = s.rest_pose()
    pose.translation[0, 0] = 100.0
    hitch = 5 * MAX_STEPS * H
    springs.step(pose, hitch)
    head = bones.heads(bones.fk(s, pose))[s.index("T0")]
    assert np.linalg.norm(springs.particles[0, 0] - head) == pytest.approx(10.0, abs=1e-9)


def test_mix_zero_is_the_animation_and_mix_is_keyable():
    s = tail_skeleton(3)
    springs = Springs(s, [("T0", "T2")], **PARAMS)
    for f in range(20):
        pose = driven(s, f * H)
        full = springs.step(pose, H, mix=np.ones(3)) if f < 19 else None
    pose = driven(s, 20 * H)
    pa = Springs(s, [("T0", "T2")], **PARAMS)
    pb = Springs(s, [("T0", "T2")], **PARAMS)
    pc = Springs(s, [("T0", "T2")], **PARAMS)
    for f in range(21):
        p = driven(s, f * H)
        full = pa.step(p, H)
        none = pb.step(p, H, mix=0.0)
        half = pc.step(p, H, mix=0.5)
    np.testing.assert_array_equal(none.rotation, pose.rotation)
    # in 2D the mix scales each bone's turn away from the animation
    np.testing.assert_allclose(half.rotation - pose.rotation,
                               0.5 * (full.rotation - pose.rotation), atol=1e-12)


def test_reset_starts_again():
    s = tail_skeleton(2)
    springs = Springs(s, [("T0", "T1")], **PARAMS)
    for f in range(30):
        springs.step(driven(s, f * H), H)
    springs.reset()
    again = springs.step(driven(s, 0.0), H)
    np.testing.assert_allclose(again.rotation, driven(s, 0.0).rotation, atol=1e-12)


def test_colliders_keep_the_particles_out():
    s = tail_skeleton(4, angle=0.0)      # pointing sideways: gravity swings it down
    ball = Sphere((15.0, -25.0), 8.0)
    floor = Plane((0.0, -42.0), (0.0, 1.0))
    springs = Springs(s, [("T0", "T3")], stiffness=5.0, damping=1.0, gravity=(0.0, -400.0),
                      hit_radius=1.5, colliders=[ball, floor])
    free = Springs(s, [("T0", "T3")], stiffness=5.0, damping=1.0, gravity=(0.0, -400.0))
    closest, free_closest = np.inf, np.inf
    for _ in range(120):
        springs.step(s.rest_pose(), H)
        free.step(s.rest_pose(), H)
        p = springs.particles[0]
        closest = min(closest, (np.linalg.norm(p - ball.center, axis=1) - 8.0).min(),
                      (p[:, 1] + 42.0).min())
        q = free.particles[0]
        free_closest = min(free_closest, (np.linalg.norm(q - ball.center, axis=1) - 8.0).min())
    assert free_closest < 0.0                  # without colliders it swings through the ball
    assert closest >= 1.5 - 1e-9


def _mixed_3d_springs(backend: str) -> tuple[Springs, bones.Skeleton]:
    b = SkeletonBuilder(dim=3)
    b.add_bone("Hips")
    b.add_bone("Head", "Hips", translation=(0.0, 1.5, 0.0))
    for side, x in (("L", 0.3), ("R", -0.3)):
        prev = "Head"
        for i in range(4):
            b.add_bone(f"{side}{i}", prev, translation=(x, 0.0, 0.1) if i == 0 else (0, -0.2, 0))
            prev = f"{side}{i}"
    s = b.build()
    springs = Springs(
        s, [("L0", "L2", "L3"), ("R0", "R2", "R3")],
        model={"L0": "vrm", "L1": "vrm", "L2": "vrm"},
        stiffness={"L0": 1.0, "L1": 0.5, "L2": 0.5, "R0": 80.0, "R1": 60.0, "R2": 40.0},
        drag={"L0": 0.4, "L1": 0.4, "L2": 0.5}, damping=3.0, mass={"R2": 2.0},
        gravity=(0.0, -9.8, 0.0), wind={"R1": (1.0, 0.0, 0.5)}, inertia={"R0": 0.5},
        limit={"R0": 2.0}, hit_radius=0.05,
        colliders=[BoneSphere("Head", (0.0, 0.0, 0.0), 0.25), Sphere((0.0, 0.5, 0.3), 0.4),
                   Plane((0.0, 0.2, 0.0), (0.0, 1.0, 0.0))],
        collider_groups=[[0, 2], [0, 1, 2]], centers=["Hips", None])
    springs.backend = backend
    return springs, s


@pytest.mark.parametrize("stretched", [False, True])
def test_kernels_match_numpy_reference(stretched):
    """Every feature at once; stretched: a non-uniform scale on the head, so the kernel reads
    the chains' frames from the world matrices instead of composing the local rotations."""
    runs = {}
    for backend in ("numpy", "numba"):
        springs, s = _mixed_3d_springs(backend)
        rots = []
        for f in range(90):
            t = f / 45
            rest = s.rest_pose().broadcast_to((3,))
            pose = bones.Pose(rest.translation, rest.rotation, rest.scale, rest.length)
            pose.translation[:, 0, 0] = np.sin(3 * t) * np.array([0.5, 1.0, 2.0])
            a = 0.8 * np.sin(2 * t)
            pose.rotation[:, 1] = (np.cos(a / 2), 0.0, np.sin(a / 2), 0.0)
            pose.rotation[:, 0] = (np.cos(a / 3), np.sin(a / 3), 0.0, 0.0)
            if stretched:
                pose.scale[:, 1] = (1.0, 1.2, 0.9)
            if f == 60:
                springs.teleport()
                pose.translation[:, 0, 2] += 5.0
            rots.append(springs.step(pose, 1 / 45).rotation)
        runs[backend] = np.array(rots)
    assert np.abs(runs["numba"][-1] - runs["numba"][0]).max() > 0.1
    np.testing.assert_allclose(runs["numpy"], runs["numba"], atol=1e-9)


def test_a_blown_up_simulation_names_the_bone():
    s = tail_skeleton(2)
    springs = Springs(s, [("T0", "T1")], mass=1e-300, stiffness=0.0,
                      wind={"T1": (1e300, 0.0)})
    springs.step(s.rest_pose(), H)
    with pytest.raises(SimulationError, match="'T1'"):
        springs.step(s.rest_pose(), H)


def test_bad_input_names_the_parameter():
    s = tail_skeleton(3)
    chain = [("T0", "T2")]
    cases = [
        ({"chains": [("T0", "Tail")]}, "'Tail': no such bone"),
        ({"chains": [("T2", "T0")]}, "chains\\[0\\]"),
        ({"chains": [("T0", "T2"), ("T1", "T1")]}, "another chain"),
        ({"mass": -1.0}, "mass"),
        ({"mass": 0.0}, "mass of bone 'T0' must be > 0"),
        ({"damping": -0.1}, "damping"),
        ({"stiffness": -1.0}, "stiffness"),
        ({"stiffness": 1e6}, "too stiff"),
        ({"inertia": 1.5}, "inertia"),
        ({"mix": -0.5}, "mix"),
        ({"drag": 2.0}, "drag"),
        ({"hit_radius": -1.0}, "hit_radius"),
        ({"stiffness": {"Root": 3.0}}, "not in a chain"),
        ({"stiffness": {"Nope": 3.0}}, "'Nope': no such bone"),
        ({"gravity": (0.0, np.nan)}, "gravity"),
        ({"gravity": (0.0, 1.0, 2.0)}, "gravity must be a finite 2-vector"),
        ({"rate": 0.0}, "rate"),
        ({"model": "bullet"}, "model"),
        ({"colliders": [BoneSphere("Nope", (0, 0), 1.0)]}, "'Nope': no such bone"),
        ({"collider_groups": [[3]], "colliders": [Sphere((0, 0), 1.0)]}, "collider_groups"),
    ]
    for kwargs, message in cases:
        chains = kwargs.pop("chains", chain)
        with pytest.raises(ValueError, match=message):
            Springs(s, chains, **kwargs)
    springs = Springs(s, chain)
    for dt in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="dt"):
            springs.step(s.rest_pose(), dt)
    with pytest.raises(ValueError, match="time_scale"):
        springs.step(s.rest_pose(), H, time_scale=-1.0)
    with pytest.raises(ValueError, match="mix"):
        springs.step(s.rest_pose(), H, mix=2.0)
    bad = s.rest_pose()
    bad.translation[0, 0] = np.nan
    with pytest.raises(ValueError, match="pose translation is not finite"):
        springs.step(bad, H)
    springs.step(s.rest_pose(), H)
    with pytest.raises(ValueError, match="reset"):
        springs.step(s.rest_pose().broadcast_to((2,)), H)


def test_one_pass_kernel_matches_numpy_with_flags_lengths_and_many_characters():
    """The 3D one-pass kernel computes the chains' world transforms itself: absolute angle
    and position flags above a chain, bone lengths, a turned and scaled parent, and a batch
    of more characters than its scratch blocks hold, serial and on two threads, all as the
    NumPy reference (which takes them from bones.fk)."""
    b = SkeletonBuilder(dim=3)
    b.add_bone("Root", length=0.3)
    b.add_bone("Neck", "Root", translation=(0.0, 0.2, 0.0), length=0.1, flags=1)
    b.add_bone("Head", "Neck", translation=(0.1, 0.1, 0.0), flags=2)
    for c, x in enumerate((0.2, -0.2)):
        prev = "Head"
        for i in range(3):
            b.add_bone(f"T{c}{i}", prev, translation=(x, -0.1, 0.0) if i == 0 else (0, -0.2, 0),
                       length=0.05)
            prev = f"T{c}{i}"
    s = b.build()
    n = 700     # 700 characters x 6 bones: enough work for the parallel variant
    rng = np.random.default_rng(3)
    phase = rng.uniform(0, 2 * np.pi, n)
    runs = {}
    for name, threads in (("numpy", None), ("numba", 1), ("numba-2", 2)):
        springs = Springs(s, [("T00", "T02"), ("T10", "T12")], stiffness=90.0, damping=2.0,
                          gravity=(0.0, -9.8, 0.0), colliders=[BoneSphere("Head", (0, 0, 0),
                                                                          0.15)])
        springs.backend = name.split("-")[0]
        bones.set_threads(threads)
        try:
            if threads == 2:    # the frame's work takes two threads
                assert parallel_for(n * 6, _spring_kernels.frame.min_per_thread) == 2
            rots = []
            for f in range(25):
                pose = s.rest_pose().broadcast_to((n,))
                pose = bones.Pose(pose.translation, pose.rotation, pose.scale, pose.length)
                t = f / 60
                pose.translation[:, 0, 0] = 0.3 * np.sin(4 * t + phase)
                a = 0.6 * np.sin(3 * t + phase)
                pose.rotation[:, 0] = np.stack([np.cos(a / 2), 0 * a, 0 * a, np.sin(a / 2)], -1)
                pose.rotation[:, 1] = (np.cos(0.2), np.sin(0.2), 0.0, 0.0)
                pose.scale[:, 0] = 1.3
                rots.append(springs.step(pose, 1 / 50).rotation)
        finally:
            bones.set_threads(None)
        runs[name] = np.array(rots)
    assert np.abs(runs["numba"][-1] - runs["numba"][0]).max() > 0.05
    np.testing.assert_allclose(runs["numba"], runs["numpy"], atol=1e-9)
    np.testing.assert_array_equal(runs["numba-2"], runs["numba"])


def test_one_pass_kernel_refuses_a_non_finite_pose_and_resets():
    springs, s = _mixed_3d_springs("numba")
    springs.step(s.rest_pose(), H)
    bad = s.rest_pose()
    bad.rotation[0, 1] = np.nan
    with pytest.raises(ValueError, match="pose rotation is not finite"):
        springs.step(bad, H)
    assert springs.particles is None


def test_a_sheared_parent_keeps_its_shear_and_the_chain_stays_finite():
    """Shear on the chain's parent passes through the step unchanged, and the chain hangs
    toward gravity under the sheared frame (approximately: the 2D turn is exact only under
    rotation-times-uniform-scale parents)."""
    sk = tail_skeleton(2, 10.0, 2)
    springs = Springs(sk, [("T0", "T1")], **PARAMS)
    shear = np.zeros((sk.n_bones, 2))
    shear[0] = (0.0, 0.4)
    pose = driven(sk, 0.0).replace(shear=shear)
    for _ in range(120):
        out = springs.step(pose, 1 / 60)
    np.testing.assert_array_equal(out.shear, shear)
    tip = bones.tails(bones.fk(sk, out), out.length)[-1]
    head = bones.fk(sk, out)[1, :2, 2]
    down = (tip - head) / np.linalg.norm(tip - head)
    assert np.all(np.isfinite(out.rotation)) and down[1] < -0.9
