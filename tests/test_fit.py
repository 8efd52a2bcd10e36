"""Fitting joint positions: bones.from_positions / bones.retarget.fit.fit_pose.

Positions come from known poses through an FK written here with SciPy's Rotation (or, for
the real CMU file, through bones.fk of the file's own clip); the fitted clip's FK must put
every joint back within 1e-6 of the figure's size.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

import bones
from bones.retarget.fit import fit_pose, from_positions, smooth_positions

from conftest import data_file


def xyzw(q: np.ndarray) -> np.ndarray:
    return np.asarray(q)[..., [1, 2, 3, 0]]


def scipy_heads(skeleton: bones.Skeleton, rotation: np.ndarray, translation: np.ndarray
                ) -> np.ndarray:
    """World heads (T, J, 3) by an FK of our own: world rotation = parent's * local (SciPy),
    head = parent head + parent world rotation (rest translation + parent length along x);
    roots at their translation. Unit scales, no flags."""
    frames, count = rotation.shape[:2]
    world: list[Rotation] = []
    heads = np.zeros((frames, count, 3))
    for j in range(count):                       # bones, not frames
        local = Rotation.from_quat(xyzw(rotation[:, j]))
        p = int(skeleton.parents[j])
        if p < 0:
            world.append(local)
            heads[:, j] = translation[:, j]
            continue
        offset = skeleton.rest_translation[j] + np.array([skeleton.rest_length[p], 0, 0])
        heads[:, j] = heads[:, p] + world[p].apply(offset)
        world.append(world[p] * local)
    return heads


def fitted_heads(skeleton: bones.Skeleton, clip: bones.Clip, frames: int, fps: float
                 ) -> np.ndarray:
    return bones.heads(bones.fk(skeleton, clip.sample(np.arange(frames) / fps)))


def figure_size(positions: np.ndarray) -> float:
    return float(np.ptp(positions.reshape(-1, positions.shape[-1]), axis=0).max())


def random_quats(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=(*shape, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def humanoid() -> bones.Skeleton:
    """A small humanoid: hips with three children, a chest with three, single-child limbs,
    a joint at its parent's place (as CMU's LHipJoint) and leaves."""
    names = ["hips", "spine", "chest", "neck", "head", "l_arm", "l_fore", "l_hand",
             "r_arm", "r_fore", "r_hand", "l_hipjoint", "l_thigh", "l_shin", "l_foot",
             "r_thigh", "r_shin", "r_foot"]
    parents = [-1, 0, 1, 2, 3, 2, 5, 6, 2, 8, 9, 0, 11, 12, 13, 0, 15, 16]
    offsets = [[0, 1, 0], [0, 0.1, 0], [0, 0.25, 0.02], [0, 0.25, 0], [0, 0.12, 0.03],
               [0.18, 0.2, 0], [0.28, 0, 0], [0.25, 0, 0], [-0.18, 0.2, 0], [-0.28, 0, 0],
               [-0.25, 0, 0], [0, 0, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0],
               [-0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0.01]]
    return bones.Skeleton(names, parents, dim=3, rest_translation=offsets)


def generated_pose(skeleton: bones.Skeleton, frames: int, seed: int = 0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Smoothly moving rotations (T, J, 4) and a root path (T, J, 3) translations."""
    rng = np.random.default_rng(seed)
    count = skeleton.n_bones
    t = np.arange(frames)[:, None, None] / 30.0
    rotvec = 0.8 * np.sin(t * rng.uniform(0.5, 3, (1, count, 3)) + rng.uniform(0, 6, (1, count, 3)))
    rotation = xyzw_to_wxyz(Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_quat())
    rotation = rotation.reshape(frames, count, 4)
    translation = np.broadcast_to(skeleton.rest_translation, (frames, count, 3)).copy()
    translation[:, 0] += np.concatenate([np.sin(t[:, 0]), 0.1 * t[:, 0], np.cos(t[:, 0])],
                                        axis=-1)
    return rotation, translation


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return q[..., [3, 0, 1, 2]]


# ----------------------------------------------------------------------- round trips
@pytest.mark.parametrize("twist", ["previous", "rest", "up"])
def test_cmu_01_01_positions_fit_back_to_the_same_joints(twist):
    asset = bones.load(data_file("bvh", "01_01.bvh"))
    skeleton, clip = asset.skeleton, asset.clips["01_01"]
    frames, fps = 2752, 120.0
    source = fitted_heads(skeleton, clip, frames, fps)
    fitted = from_positions(skeleton, source, fps, twist=twist)
    assert fitted.duration == pytest.approx((frames - 1) / fps)
    error = np.abs(fitted_heads(skeleton, fitted, frames, fps) - source).max()
    assert error <= 1e-6 * figure_size(source)


def test_generated_clip_fits_back_against_an_independent_fk():
    skeleton = humanoid()
    rotation, translation = generated_pose(skeleton, 200)
    positions = scipy_heads(skeleton, rotation, translation)
    clip = from_positions(skeleton, positions, 30.0)
    error = np.abs(fitted_heads(skeleton, clip, 200, 30.0) - positions).max()
    assert error <= 1e-6 * figure_size(positions)
    # the root follows the path; the bones keep their rest translations
    pose = clip.sample(np.arange(200) / 30.0)
    np.testing.assert_allclose(pose.translation[:, 0], translation[:, 0], atol=1e-12)
    np.testing.assert_allclose(pose.translation[:, 1:], translation[:, 1:], atol=1e-12)


def test_bones_with_several_children_get_their_true_rotation():
    """Hips and chest (three non-collinear children) are fully determined by positions:
    the fit's world rotation is the source's, twist and all."""
    skeleton = humanoid()
    rotation, translation = generated_pose(skeleton, 60, seed=3)
    positions = scipy_heads(skeleton, rotation, translation)
    pose = fit_pose(skeleton, positions)
    hips, spine, chest = 0, 1, 2
    np.testing.assert_allclose(np.abs(np.sum(pose.rotation[:, hips] * rotation[:, hips], -1)),
                               1.0, atol=1e-9)
    true_chest = (Rotation.from_quat(xyzw(rotation[:, hips]))
                  * Rotation.from_quat(xyzw(rotation[:, spine]))
                  * Rotation.from_quat(xyzw(rotation[:, chest])))
    fit_chest = (Rotation.from_quat(xyzw(pose.rotation[:, hips]))
                 * Rotation.from_quat(xyzw(pose.rotation[:, spine]))
                 * Rotation.from_quat(xyzw(pose.rotation[:, chest])))
    assert (true_chest.inv() * fit_chest).magnitude().max() < 1e-8


def test_noisy_positions_give_the_least_squares_rotation_of_a_hub():
    """With noise, a bone with several children gets the Kabsch best fit of their
    directions: SciPy's align_vectors on the same unit vectors agrees."""
    skeleton = humanoid()
    rotation, translation = generated_pose(skeleton, 20, seed=5)
    rng = np.random.default_rng(9)
    positions = scipy_heads(skeleton, rotation, translation)
    positions += rng.normal(scale=0.02, size=positions.shape)
    pose = fit_pose(skeleton, positions)
    kids = [1, 11, 15]                         # spine, l_hipjoint (zero offset: skipped), r_thigh
    used = [1, 15]
    assert 11 in kids
    rest = skeleton.rest_translation[used]
    for t in range(20):
        observed = positions[t, used] - positions[t, 0]
        expected, _ = Rotation.align_vectors(observed / np.linalg.norm(observed, axis=1)[:, None],
                                             rest / np.linalg.norm(rest, axis=1)[:, None])
        got = Rotation.from_quat(xyzw(pose.rotation[t, 0]))
        assert (expected.inv() * got).magnitude() < 1e-7


# ----------------------------------------------------------------------- twist
def chain(n: int = 3) -> bones.Skeleton:
    names = [f"b{i}" for i in range(n)]
    offsets = [[0, 0, 0]] + [[1.0, 0, 0]] * (n - 1)
    return bones.Skeleton(names, list(range(-1, n - 1)), dim=3, rest_translation=offsets)


def sweep(frames: int, turns: float = 1.0) -> np.ndarray:
    """Positions of a 3-bone chain whose first bone sweeps a cone round +y and whose second
    points along z then back."""
    a = np.linspace(0, 2 * np.pi * turns, frames)
    d1 = np.stack([np.cos(a) * 0.6, np.full_like(a, 0.8), np.sin(a) * 0.6], -1)
    d2 = np.stack([np.sin(a), np.cos(a), np.zeros_like(a)], -1)
    p = np.zeros((frames, 3, 3))
    p[:, 1] = d1
    p[:, 2] = d1 + d2
    return p


def test_twist_from_the_previous_frame_is_the_least_turn():
    """Each frame's local rotation is the previous one turned about an axis perpendicular
    to the bone's new direction (no twist about the bone added frame to frame)."""
    skeleton = chain()
    positions = sweep(240)
    pose = fit_pose(skeleton, positions, twist="previous")
    q = Rotation.from_quat(xyzw(pose.rotation[:, 0]))
    step = (q[1:] * q[:-1].inv()).as_rotvec()
    direction = positions[1:, 1] / np.linalg.norm(positions[1:, 1], axis=-1, keepdims=True)
    assert np.abs(np.sum(step * direction, -1)).max() < 1e-10
    assert np.linalg.norm(step, axis=-1).max() < 0.1        # small steps: continuous


def test_twist_from_rest_is_the_least_turn_from_rest():
    skeleton = chain()
    positions = sweep(50)
    pose = fit_pose(skeleton, positions, twist="rest")
    rotvec = Rotation.from_quat(xyzw(pose.rotation[:, 0])).as_rotvec()
    assert np.abs(rotvec[:, 0]).max() < 1e-10          # no turn about the rest direction +x


def test_twist_from_an_up_vector_leans_the_up_axis_toward_it():
    skeleton = chain()
    positions = sweep(50)
    up = np.array([0.0, 0.0, 1.0])
    pose = fit_pose(skeleton, positions, twist="up", up=up, up_axis=(0.0, 1.0, 0.0))
    world = Rotation.from_quat(xyzw(pose.rotation[:, 0]))
    axis = world.apply([0.0, 1.0, 0.0])
    direction = positions[:, 1] / np.linalg.norm(positions[:, 1], axis=-1, keepdims=True)
    # the up axis lies in the plane of the bone's direction and `up`, on up's side
    normal = np.cross(direction, up)
    assert np.abs(np.sum(axis * normal, -1)).max() < 1e-9
    assert (axis @ up - (direction @ up) * np.sum(axis * direction, -1) > 0).all()
    error = np.abs(bones.heads(bones.fk(skeleton, pose)) - positions).max()
    assert error < 1e-9


def test_previous_twist_stays_continuous_where_rest_twist_flips():
    """A bone swinging through the direction opposite its rest one: the least turn from
    rest jumps by half a turn there; the least turn from the last frame does not."""
    skeleton = chain(2)
    a = np.linspace(0.2, 2 * np.pi - 0.2, 400)
    p = np.zeros((400, 2, 3))
    p[:, 1] = np.stack([np.cos(a), np.sin(a), 0.002 * np.ones_like(a)], -1)
    steps = {}
    for twist in ("rest", "previous"):
        q = Rotation.from_quat(xyzw(fit_pose(skeleton, p, twist=twist).rotation[:, 0]))
        steps[twist] = (q[1:] * q[:-1].inv()).magnitude().max()
    assert steps["previous"] < 0.05
    assert steps["rest"] > 1.0


def test_quaternions_never_flip_sign_between_frames():
    asset = bones.load(data_file("bvh", "01_01.bvh"))
    skeleton = asset.skeleton
    source = fitted_heads(skeleton, asset.clips["01_01"], 600, 120.0)
    rng = np.random.default_rng(2)
    noisy = source + rng.normal(scale=0.05, size=source.shape)
    for positions in (source, noisy):
        clip = from_positions(skeleton, positions, 120.0)
        for track in clip.tracks:
            if track.channel == "rotation":
                dots = np.sum(track.values[1:] * track.values[:-1], -1)
                assert (dots >= 0).all(), track.bone


def test_leaves_and_joints_without_children_keep_their_rest_rotation():
    skeleton = humanoid().replace(rest_rotation=random_quats(np.random.default_rng(4), (18,)))
    rotation, translation = generated_pose(skeleton, 10)
    positions = bones.heads(bones.fk(skeleton, bones.Pose(
        translation, rotation, np.ones((10, 18, 3)), np.zeros((10, 18)))))
    pose = fit_pose(skeleton, positions)
    for leaf in ("head", "l_hand", "r_hand", "l_foot", "r_foot"):
        j = skeleton.index(leaf)
        np.testing.assert_allclose(np.abs(pose.rotation[:, j] @ skeleton.rest_rotation[j]),
                                   1.0, atol=1e-12)
    error = np.abs(bones.heads(bones.fk(skeleton, pose)) - positions).max()
    assert error <= 1e-6 * figure_size(positions)


# ----------------------------------------------------------------------- limits
def limited_arm() -> bones.Skeleton:
    names = ["root", "shoulder", "elbow", "wrist"]
    skeleton = bones.Skeleton(names, [-1, 0, 1, 2], dim=3,
                              rest_translation=[[0, 0, 0], [0, 1, 0], [1, 0, 0], [1, 0, 0]])
    skeleton = skeleton.with_ball_socket("shoulder", 0.6, -0.3, 0.3)
    return skeleton.with_hinge("elbow", (0, 0, 1), 0.0, 2.0)


def test_joint_limits_are_kept():
    skeleton = limited_arm()
    rng = np.random.default_rng(7)
    frames = 300
    rotation = random_quats(rng, (frames, 4))
    translation = np.broadcast_to(skeleton.rest_translation, (frames, 4, 3))
    positions = scipy_heads(skeleton, rotation, translation)
    pose = fit_pose(skeleton, positions)
    shoulder = Rotation.from_quat(xyzw(pose.rotation[:, 1]))
    # ball: the +x axis swings at most 0.6 rad; the twist about it within [-0.3, 0.3]
    swung = shoulder.apply([1.0, 0.0, 0.0])
    assert np.arccos(np.clip(swung[:, 0], -1, 1)).max() <= 0.6 + 1e-9
    q = pose.rotation[:, 1]
    twist = 2 * np.arctan2(q[:, 1], q[:, 0])
    twist = (twist + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(twist).max() <= 0.3 + 1e-9
    # hinge: a turn about +z only, by 0..2 rad
    elbow = Rotation.from_quat(xyzw(pose.rotation[:, 2])).as_rotvec()
    assert np.abs(elbow[:, :2]).max() < 1e-9
    assert elbow[:, 2].min() >= -1e-9 and elbow[:, 2].max() <= 2.0 + 1e-9
    # without limits the same positions are reached exactly
    free = fit_pose(skeleton, positions, limits=False)
    assert np.abs(bones.heads(bones.fk(skeleton, free)) - positions).max() < 1e-9


def test_positions_within_the_limits_are_reproduced_with_limits_on():
    skeleton = limited_arm()
    frames = 50
    a = np.linspace(0, 1, frames)
    rotation = np.zeros((frames, 4, 4))
    rotation[..., 0] = 1
    rotation[:, 1] = xyzw_to_wxyz(Rotation.from_rotvec(np.outer(a, [0, 0.2, 0.4])).as_quat())
    rotation[:, 2] = xyzw_to_wxyz(Rotation.from_rotvec(np.outer(a, [0, 0, 1.5])).as_quat())
    translation = np.broadcast_to(skeleton.rest_translation, (frames, 4, 3))
    positions = scipy_heads(skeleton, rotation, translation)
    pose = fit_pose(skeleton, positions, twist="rest")
    assert np.abs(bones.heads(bones.fk(skeleton, pose)) - positions).max() < 1e-9


# ----------------------------------------------------------------------- 2D
def skeleton_2d() -> bones.Skeleton:
    names = ["pelvis", "torso", "head", "l_arm", "r_arm", "l_leg", "r_leg", "l_shin", "l_foot"]
    parents = [-1, 0, 1, 1, 1, 0, 0, 5, 7]
    return bones.Skeleton(names, parents, dim=2,
                          rest_translation=[[0, 0], [0, 0.2], [0, 0], [0, 0.05], [0, -0.05],
                                            [0.1, 0], [-0.1, 0], [0, 0], [0, 0]],
                          rest_rotation=[1.57, 0.1, 0, 0.5, -0.5, -1.57, -1.6, -0.1, 0.3],
                          rest_length=[0.2, 0.5, 0.2, 0.4, 0.4, 0.45, 0.45, 0.4, 0.1],
                          min_angle=[-np.inf] * 7 + [-2.5, -np.inf],
                          max_angle=[np.inf] * 7 + [0.0, np.inf])


def heads_2d(skeleton: bones.Skeleton, angle: np.ndarray, root: np.ndarray) -> np.ndarray:
    """2D heads by hand: world angle sums, child head = parent head + R(parent world)
    (offset + parent length along x)."""
    frames, count = angle.shape
    world = np.zeros((frames, count))
    heads = np.zeros((frames, count, 2))
    for j in range(count):
        p = int(skeleton.parents[j])
        if p < 0:
            world[:, j] = angle[:, j]
            heads[:, j] = root
            continue
        o = skeleton.rest_translation[j] + [skeleton.rest_length[p], 0]
        c, s = np.cos(world[:, p]), np.sin(world[:, p])
        heads[:, j] = heads[:, p] + np.stack([c * o[0] - s * o[1], s * o[0] + c * o[1]], -1)
        world[:, j] = world[:, p] + angle[:, j]
    return heads


def test_2d_fit_reproduces_positions_and_keeps_angles_continuous():
    skeleton = skeleton_2d()
    frames = 300
    t = np.linspace(0, 10, frames)[:, None]
    angle = skeleton.rest_rotation + 3.0 * np.sin(t * np.linspace(0.3, 1.0, 9))
    angle[:, 7] = -1.2 + np.sin(t[:, 0])                 # within its limits [-2.5, 0]
    root = np.concatenate([t, np.sin(t)], -1)
    positions = heads_2d(skeleton, angle, root)
    clip = from_positions(skeleton, positions, 30.0)
    pose = clip.sample(np.arange(frames) / 30.0)
    fitted = bones.heads(bones.fk(skeleton, pose))
    assert np.abs(fitted - positions).max() <= 1e-6 * figure_size(positions)
    # the angles unwrap (no jumps of a turn), and the bones with one child match exactly
    assert np.abs(np.diff(pose.rotation, axis=0)).max() < 0.5
    for j in (0, 1, 5, 7):              # the bones with children; leaves keep rest
        np.testing.assert_allclose(pose.rotation[:, j], angle[:, j], atol=1e-9)


def test_2d_angle_limits_are_clamped():
    skeleton = skeleton_2d()
    frames = 100
    angle = np.tile(skeleton.rest_rotation, (frames, 1))
    angle[:, 7] = np.linspace(-3.0, 1.0, frames)         # leaves [-2.5, 0] at both ends
    positions = heads_2d(skeleton, angle, np.zeros((frames, 2)))
    pose = fit_pose(skeleton, positions)
    assert pose.rotation[:, 7].min() >= -2.5 - 1e-12 and pose.rotation[:, 7].max() <= 1e-12
    inside = (angle[:, 7] >= -2.5) & (angle[:, 7] <= 0)
    np.testing.assert_allclose(pose.rotation[inside, 7], angle[inside, 7], atol=1e-9)


# ----------------------------------------------------------------------- smoothing
def test_smoothing_is_a_gaussian_over_frames():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(120, 5, 3))
    expected = gaussian_filter1d(p, 2.5, axis=0, mode="nearest", truncate=3.0)
    np.testing.assert_allclose(smooth_positions(p, 2.5), expected, atol=1e-12)


def test_smoothing_calms_a_jittery_estimate():
    skeleton = humanoid()
    rotation, translation = generated_pose(skeleton, 300, seed=1)
    clean = scipy_heads(skeleton, rotation, translation)
    noisy = clean + np.random.default_rng(1).normal(scale=0.01, size=clean.shape)
    raw = fitted_heads(skeleton, from_positions(skeleton, noisy, 30.0), 300, 30.0)
    calm = fitted_heads(skeleton, from_positions(skeleton, noisy, 30.0, smooth=0.05), 300,
                        30.0)

    def jitter(p: np.ndarray) -> float:           # RMS of the second differences
        return float(np.sqrt(np.mean(np.diff(p, 2, axis=0) ** 2)))

    assert jitter(calm) < 0.3 * jitter(raw)
    assert np.abs(calm - clean).mean() < 3 * 0.01


# ----------------------------------------------------------------------- bad input
def test_non_finite_positions_name_the_bone_and_frame():
    skeleton = humanoid()
    rotation, translation = generated_pose(skeleton, 20)
    positions = scipy_heads(skeleton, rotation, translation)
    positions[7, skeleton.index("l_fore"), 1] = np.nan
    positions[9, 2, 0] = np.inf
    for twist in ("previous", "rest"):
        with pytest.raises(ValueError, match=r"bone 'l_fore' frame 7 is not finite"):
            from_positions(skeleton, positions, 30.0, twist=twist)
    flat = heads_2d(skeleton_2d(), np.zeros((5, 9)), np.zeros((5, 2)))
    flat[3, 4, 0] = np.nan
    with pytest.raises(ValueError, match=r"bone 'r_arm' frame 3 is not finite"):
        from_positions(skeleton_2d(), flat, 30.0)


def test_a_bone_of_zero_observed_length_names_the_bone_and_frame():
    skeleton = humanoid()
    rotation, translation = generated_pose(skeleton, 20)
    positions = scipy_heads(skeleton, rotation, translation)
    shin = skeleton.index("l_shin")
    positions[12, shin] = positions[12, skeleton.index("l_thigh")]
    with pytest.raises(ValueError, match=r"bone 'l_shin' frame 12 has zero length.*'l_thigh'"):
        from_positions(skeleton, positions, 30.0)
    # a joint that sits on its parent in the rest pose too (l_hipjoint) is no error
    positions[12, shin] = positions[11, shin]
    positions[:, skeleton.index("l_hipjoint")] = positions[:, 0]
    assert from_positions(skeleton, positions, 30.0).duration > 0


@pytest.mark.parametrize(("shape", "message"), [
    ((10, 17, 3), r"17 joints per frame but the skeleton has 18 bones"),
    ((10, 18, 2), r"positions are 2D .* skeleton is 3D"),
    ((18, 3), r"must have shape \(frames, 18, 3\)"),
    ((0, 18, 3), r"must have shape \(frames, 18, 3\)"),
])
def test_wrong_shapes_are_named(shape, message):
    with pytest.raises(ValueError, match=message):
        from_positions(humanoid(), np.ones(shape), 30.0)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"fps": 0.0}, "fps must be a positive number"),
    ({"fps": float("nan")}, "fps must be a positive number"),
    ({"twist": "spin"}, "unknown twist mode 'spin'"),
    ({"smooth": -1.0}, "smooth must be"),
    ({"twist": "up", "up": (0.0, 0.0, 0.0)}, "up vectors must be finite and non-zero"),
    ({"twist": "up", "up": np.ones((3, 3))}, r"up must have shape"),
])
def test_bad_options_are_named(kwargs, message):
    skeleton = chain()
    options = {"fps": 30.0, **kwargs}
    with pytest.raises(ValueError, match=message):
        from_positions(skeleton, sweep(10), **options)


def test_up_twist_is_refused_in_2d_and_uneven_scales_above_fitted_bones():
    skeleton = skeleton_2d()
    positions = heads_2d(skeleton, np.zeros((4, 9)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="twist='up' is for 3D"):
        fit_pose(skeleton, positions, twist="up")
    stretched = chain(4).replace(rest_scale=[[1, 1, 1], [1, 2, 1], [1, 1, 1], [1, 1, 1]])
    with pytest.raises(ValueError, match=r"bone 'b1': rest scale .* not uniform"):
        fit_pose(stretched, np.zeros((2, 4, 3)) + np.arange(4)[:, None])
    mirrored = chain(4).replace(rest_scale=[[1, 1, 1], [-1, -1, -1], [1, 1, 1], [1, 1, 1]])
    with pytest.raises(ValueError, match=r"bone 'b1': rest scale .* and positive"):
        fit_pose(mirrored, np.zeros((2, 4, 3)) + np.arange(4)[:, None])
    # a uniform scale above fitted bones is fine: directions do not change
    grown = chain(4).replace(rest_scale=[[2, 2, 2], [0.5, 0.5, 0.5], [1, 1, 1], [1, 1, 1]])
    rotation = random_quats(np.random.default_rng(1), (6, 4))
    pose = bones.Pose(np.broadcast_to(grown.rest_translation, (6, 4, 3)), rotation,
                      np.broadcast_to(grown.rest_scale, (6, 4, 3)), np.zeros((6, 4)))
    positions = bones.heads(bones.fk(grown, pose))
    fitted = fit_pose(grown, positions)
    assert np.abs(bones.heads(bones.fk(grown, fitted)) - positions).max() < 1e-9


# ----------------------------------------------------------------------- property
@st.composite
def trees(draw):
    count = draw(st.integers(1, 12))
    parents = [-1] + [draw(st.integers(0, i - 1)) for i in range(1, count)]
    seed = draw(st.integers(0, 2**32 - 1))
    frames = draw(st.integers(1, 5))
    return parents, seed, frames


@given(trees(), st.sampled_from(["previous", "rest", "up"]))
def test_random_trees_and_poses_fit_back(tree, twist):
    parents, seed, frames = tree
    rng = np.random.default_rng(seed)
    count = len(parents)
    offsets = rng.normal(size=(count, 3))
    offsets[rng.random(count) < 0.2] = 0.0              # some joints on their parent
    offsets[0] = rng.normal(size=3)
    skeleton = bones.Skeleton([f"j{i}" for i in range(count)], parents, dim=3,
                              rest_translation=offsets,
                              rest_rotation=random_quats(rng, (count,)))
    rotation = random_quats(rng, (frames, count))
    translation = np.broadcast_to(offsets, (frames, count, 3)).copy()
    translation[:, 0] = rng.normal(size=(frames, 3))
    positions = bones.heads(bones.fk(skeleton, bones.Pose(
        translation, rotation, np.ones((frames, count, 3)), np.zeros((frames, count)))))
    pose = fit_pose(skeleton, positions, twist=twist)
    size = max(figure_size(positions), float(np.abs(offsets).max()))
    assert np.abs(bones.heads(bones.fk(skeleton, pose)) - positions).max() <= 1e-6 * size
    assert np.allclose(np.linalg.norm(pose.rotation, axis=-1), 1.0, atol=1e-12)


def test_frames_in_parallel_give_the_serial_result():
    """twist='rest' runs frames on threads where the work is large: the same bits as on
    one thread, and a bad frame is still found and named."""
    skeleton = humanoid()
    rotation, translation = generated_pose(skeleton, 4000, seed=6)
    positions = scipy_heads(skeleton, rotation, translation)
    try:
        bones.set_threads(1)
        serial = fit_pose(skeleton, positions, twist="rest")
        bones.set_threads(2)
        parallel = fit_pose(skeleton, positions, twist="rest")
        np.testing.assert_array_equal(parallel.rotation, serial.rotation)
        positions[3100, 5] = np.nan
        with pytest.raises(ValueError, match=r"bone 'l_arm' frame 3100 is not finite"):
            fit_pose(skeleton, positions, twist="rest")
    finally:
        bones.set_threads(None)


@pytest.mark.parametrize("dim", [2, 3])
def test_bones_with_absolute_angle_or_position_flags(dim):
    """The tutorial's flags: an absolute-position bone takes its observed head as its
    translation (a world position), an absolute-angle bone's rotation is its world one."""
    names = ["root", "a", "b", "c", "d", "e"]
    parents = [-1, 0, 1, 2, 1, 4]
    flags = [0, 0, bones.ABSOLUTE_ANGLE, 0, bones.ABSOLUTE_POSITION, 0]
    rng = np.random.default_rng(dim)
    offsets = rng.normal(size=(6, dim))
    skeleton = bones.Skeleton(names, parents, dim=dim, rest_translation=offsets, flags=flags,
                              rest_length=[0.5, 1.0, 0.7, 0.3, 0.4, 0.2])
    frames = 30
    rotation = rng.uniform(-3, 3, (frames, 6)) if dim == 2 else random_quats(rng, (frames, 6))
    translation = np.broadcast_to(offsets, (frames, 6, dim)).copy()
    translation[:, 4] = rng.normal(size=(frames, dim))          # d: a world position
    translation[:, 0] = rng.normal(size=(frames, dim))
    truth = bones.Pose(translation, rotation, np.ones((frames, 6, dim)),
                       np.broadcast_to(skeleton.rest_length, (frames, 6)))
    world = bones.fk(skeleton, truth)
    positions = bones.heads(world)
    pose = fit_pose(skeleton, positions)
    np.testing.assert_allclose(pose.translation[:, 4], translation[:, 4], atol=1e-12)
    fitted = bones.fk(skeleton, pose)
    assert np.abs(bones.heads(fitted) - positions).max() < 1e-9
    # b (absolute angle, one child c): its world frame carries its offset to c onto the
    # observed b -> c
    bc = positions[:, 3] - positions[:, 2]
    tip = np.zeros(dim)
    tip[0] = 0.7                                                  # b's length along its x
    got = np.einsum("tij,j->ti", fitted[:, 2, :dim, :dim], offsets[3] + tip)
    np.testing.assert_allclose(got, bc, atol=1e-9)
