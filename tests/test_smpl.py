"""SMPL-family trees and pose parameters: bones.from_smpl against an FK of axis-angles
written here with SciPy's Rotation, the published trees, .npz layouts and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import bones
from bones.retarget import smpl
from bones.retarget.fit import fit_pose


def smpl_fk(poses: np.ndarray, trans: np.ndarray, joints: np.ndarray, parents) -> np.ndarray:
    """Posed joint locations (T, J, 3) the way the SMPL papers write it: G_k = G_parent ·
    [R(theta_k) | J_k - J_parent], G_0 = [R(theta_0) | J_0], plus trans."""
    frames, count = poses.shape[0], len(parents)
    rotvec = poses.reshape(frames, count, 3)
    world: list[Rotation] = []
    out = np.zeros((frames, count, 3))
    for k, p in enumerate(parents):
        local = Rotation.from_rotvec(rotvec[:, k])
        if p < 0:
            world.append(local)
            out[:, k] = joints[k] + trans
        else:
            world.append(world[p] * local)
            out[:, k] = out[:, p] + world[p].apply(joints[k] - joints[p])
    return out


def sampled_heads(clip: bones.Clip, frames: int, fps: float) -> np.ndarray:
    return bones.heads(bones.fk(clip.skeleton, clip.sample(np.arange(frames) / fps)))


def test_the_published_trees():
    assert len(smpl.SMPL_NAMES) == 24 and len(smpl.SMPLH_NAMES) == 52
    assert len(smpl.SMPLX_NAMES) == 55
    for model, (names, parents) in smpl.MODELS.items():
        assert len(parents) == len(names), model
        assert parents[0] == -1 and all(p < i for i, p in enumerate(parents)), model
    x = dict(zip(smpl.SMPLX_NAMES, smpl.SMPLX_PARENTS, strict=True))
    name = smpl.SMPLX_NAMES.__getitem__
    assert name(x["jaw"]) == "head" and name(x["left_eye_smplhf"]) == "head"
    assert name(x["left_index1"]) == "left_wrist" and name(x["left_index3"]) == "left_index2"
    assert name(x["right_thumb1"]) == "right_wrist"
    assert name(x["left_collar"]) == "spine3" and name(x["head"]) == "neck"
    h = dict(zip(smpl.SMPLH_NAMES, smpl.SMPLH_PARENTS, strict=True))
    assert smpl.SMPLH_NAMES[h["right_pinky2"]] == "right_pinky1"
    # SMPL-X's and SMPL+H's bodies are SMPL's first 22 joints
    assert smpl.SMPLX_PARENTS[:22] == smpl.SMPL_PARENTS[:22] == smpl.SMPLH_PARENTS[:22]


def test_rest_skeleton_puts_the_joints_at_their_rest_locations():
    for model in smpl.MODELS:
        skeleton = smpl.smpl_skeleton(model)
        heads = bones.heads(bones.fk(skeleton, skeleton.rest_pose()))
        np.testing.assert_allclose(heads, smpl.rest_joints(model), atol=1e-12)
    j = smpl.rest_joints("smplx")
    assert j[smpl.SMPLX_NAMES.index("left_index1"), 0] > j[20, 0] > 0     # left is +x
    assert j[smpl.SMPLX_NAMES.index("right_index1"), 0] < j[21, 0] < 0
    assert j[15, 1] > j[12, 1] > j[9, 1] > j[0, 1] > j[1, 1] > j[4, 1] > j[7, 1]  # y up


@pytest.mark.parametrize("width", [72, 156, 165])
def test_from_smpl_matches_an_independent_fk_of_the_axis_angles(width):
    rng = np.random.default_rng(width)
    frames = 40
    poses = rng.normal(scale=0.6, size=(frames, width))
    trans = rng.normal(size=(frames, 3))
    clip = bones.from_smpl(poses, trans, fps=60.0)
    model = smpl.MODEL_OF_WIDTH[width]
    names, parents = smpl.MODELS[model]
    assert clip.skeleton.names == names
    expected = smpl_fk(poses, trans, smpl.rest_joints(model), parents)
    np.testing.assert_allclose(sampled_heads(clip, frames, 60.0), expected, atol=1e-9)
    # and the rotations themselves, joint by joint
    pose = clip.sample(np.arange(frames) / 60.0)
    local = Rotation.from_quat(pose.rotation[..., [1, 2, 3, 0]].reshape(-1, 4))
    turn = local * Rotation.from_rotvec(poses.reshape(-1, 3)).inv()
    assert turn.magnitude().max() < 1e-9


def test_own_model_joints_give_exact_offsets_and_betas_are_refused_without_them():
    rng = np.random.default_rng(5)
    joints = smpl.rest_joints("smpl") * 1.1 + rng.normal(scale=0.01, size=(24, 3))
    poses = rng.normal(scale=0.4, size=(10, 72))
    trans = rng.normal(size=(10, 3))
    betas = rng.normal(size=10)
    with pytest.raises(ValueError, match=r"betas .* pass joints="):
        bones.from_smpl(poses, trans, betas)
    clip = bones.from_smpl(poses, trans, betas, joints=joints, fps=30.0)
    np.testing.assert_allclose(sampled_heads(clip, 10, 30.0),
                               smpl_fk(poses, trans, joints, smpl.SMPL_PARENTS), atol=1e-9)
    neutral = bones.from_smpl(poses, trans, np.zeros(10), fps=30.0)
    np.testing.assert_allclose(sampled_heads(neutral, 10, 30.0),
                               smpl_fk(poses, trans, smpl.rest_joints("smpl"),
                                       smpl.SMPL_PARENTS), atol=1e-9)


def test_z_up_data_comes_out_y_up():
    rng = np.random.default_rng(8)
    poses = rng.normal(scale=0.5, size=(12, 156))
    trans = rng.normal(size=(12, 3))
    clip = bones.from_smpl(poses, trans, fps=30.0, z_up=True)
    z_up = smpl_fk(poses, trans, smpl.rest_joints("smplh"), smpl.SMPLH_PARENTS)
    turn = Rotation.from_rotvec([-np.pi / 2, 0, 0])          # +z -> +y
    np.testing.assert_allclose(sampled_heads(clip, 12, 30.0),
                               turn.apply(z_up.reshape(-1, 3)).reshape(z_up.shape), atol=1e-9)
    np.testing.assert_allclose(turn.apply([0, 0, 1]), [0, 1, 0], atol=1e-15)


def test_no_quaternion_flips_in_smpl_clips():
    frames = 400
    t = np.linspace(0, 4 * np.pi, frames)
    poses = np.zeros((frames, 72))
    poses[:, 3:6] = np.stack([3.0 * np.sin(t), np.cos(t), 0.2 * t], -1)   # past half turns
    clip = bones.from_smpl(poses, None, fps=30.0)
    for track in clip.tracks:
        if track.channel == "rotation":
            assert (np.sum(track.values[1:] * track.values[:-1], -1) >= 0).all()


def test_positions_of_an_smpl_body_fit_back_onto_the_smpl_skeleton():
    """The 24 posed joints of from_smpl, fitted by from_positions: every joint back, and
    the pelvis (three children) with its true world rotation."""
    rng = np.random.default_rng(11)
    frames = 100
    poses = np.cumsum(rng.normal(scale=0.05, size=(frames, 72)), axis=0)
    trans = np.cumsum(rng.normal(scale=0.01, size=(frames, 3)), axis=0)
    expected = smpl_fk(poses, trans, smpl.rest_joints("smpl"), smpl.SMPL_PARENTS)
    skeleton = smpl.smpl_skeleton("smpl")
    clip = bones.from_positions(skeleton, expected, 30.0)
    assert np.abs(sampled_heads(clip, frames, 30.0) - expected).max() < 1e-6 * 2.0
    pose = fit_pose(skeleton, expected)
    pelvis = Rotation.from_quat(pose.rotation[:, 0, [1, 2, 3, 0]])
    assert (pelvis * Rotation.from_rotvec(poses[:, :3]).inv()).magnitude().max() < 1e-8


@pytest.mark.parametrize(("poses", "trans", "message"), [
    (np.zeros((5, 70)), None, r"70 values per frame; SMPL has 72"),
    (np.zeros(72), None, r"poses must have shape \(frames, 72 \| 156 \| 165\)"),
    (np.zeros((5, 72)), np.zeros((4, 3)), r"trans must have shape \(5, 3\)"),
])
def test_bad_shapes_are_named(poses, trans, message):
    with pytest.raises(ValueError, match=message):
        bones.from_smpl(poses, trans)


def test_non_finite_values_name_the_joint_and_frame():
    poses = np.zeros((6, 165))
    poses[4, 3 * 21 + 1] = np.nan
    with pytest.raises(ValueError, match=r"poses: joint 'right_wrist' frame 4 is not finite"):
        bones.from_smpl(poses)
    trans = np.zeros((6, 3))
    trans[2, 0] = np.inf
    with pytest.raises(ValueError, match=r"trans: joint 'pelvis' frame 2 is not finite"):
        bones.from_smpl(np.zeros((6, 72)), trans)
    with pytest.raises(ValueError, match=r"joints for smpl must have shape \(24, 3\)"):
        bones.from_smpl(np.zeros((6, 72)), joints=np.zeros((22, 3)))
    with pytest.raises(ValueError, match="unknown body model 'smpl9'"):
        smpl.smpl_skeleton("smpl9")


def test_npz_layouts(tmp_path):
    rng = np.random.default_rng(3)
    poses, trans = rng.normal(size=(7, 156)), rng.normal(size=(7, 3))
    amass = tmp_path / "amass.npz"
    np.savez(amass, poses=poses, trans=trans, mocap_framerate=np.array(120.0),
             betas=rng.normal(size=16), gender=np.array("neutral"))
    got = smpl.read_smpl_npz(amass)
    np.testing.assert_array_equal(got["poses"], poses)
    np.testing.assert_array_equal(got["trans"], trans)
    assert got["fps"] == 120.0 and got["betas"].shape == (16,)
    split = tmp_path / "split.npz"
    np.savez(split, root_orient=poses[:, :3], pose_body=poses[:, 3:66], trans=trans,
             mocap_frame_rate=np.array(60.0))
    got = smpl.read_smpl_npz(split)
    np.testing.assert_array_equal(got["poses"][:, :66], poses[:, :66])
    assert got["poses"].shape == (7, 156) and not got["poses"][:, 66:].any()
    assert got["fps"] == 60.0
    other = tmp_path / "other.npz"
    np.savez(other, something=np.zeros(3))
    with pytest.raises(ValueError, match=r"other.npz: no 'poses' array .* something"):
        smpl.read_smpl_npz(other)
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match=r"broken.npz: not a readable .npz"):
        smpl.read_smpl_npz(broken)


def test_22_body_joints_fit_onto_the_24_joint_skeleton_by_name():
    """HumanML3D / MDM positions (22 joints, SMPL's first 22): named columns fit every
    given joint back; the unobserved hands and the wrists above them keep rest."""
    rng = np.random.default_rng(12)
    frames = 60
    poses = np.cumsum(rng.normal(scale=0.05, size=(frames, 72)), axis=0)
    expected = smpl_fk(poses, np.zeros((frames, 3)), smpl.rest_joints("smpl"),
                       smpl.SMPL_PARENTS)[:, :22]
    skeleton = smpl.smpl_skeleton("smpl")
    names = smpl.SMPL_NAMES[:22]
    clip = bones.from_positions(skeleton, expected, 30.0, names=names)
    got = sampled_heads(clip, frames, 30.0)
    assert np.abs(got[:, :22] - expected).max() < 1e-6 * 2.0
    for bone in ("left_wrist", "right_wrist", "left_hand", "right_hand"):
        assert clip.track(bone, "rotation") is None
    smoothed = bones.from_positions(skeleton, expected, 30.0, names=names, smooth=0.02)
    assert np.abs(sampled_heads(smoothed, frames, 30.0)[:, :22] - expected).max() < 0.05


@pytest.mark.parametrize(("names", "message"), [
    (["pelvis", "left_hip", "nose"], r"names\[2\]: no bone 'nose'"),
    (["pelvis", "left_hip", "pelvis"], r"names\[2\]: bone 'pelvis' is given twice"),
    (["left_hip", "left_knee", "spine1"], r"bone 'pelvis': a root needs positions"),
    (["pelvis", "left_hip", "left_ankle"], r"bone 'left_ankle' has positions but its parent "
                                           r"'left_knee' has none"),
])
def test_bad_column_names_are_named(names, message):
    with pytest.raises(ValueError, match=message):
        bones.from_positions(smpl.smpl_skeleton("smpl"), np.ones((3, 3, 3)), 30.0,
                             names=names)
    with pytest.raises(ValueError, match=r"shape \(frames, 2, 3\) for 2 names"):
        bones.from_positions(smpl.smpl_skeleton("smpl"), np.ones((3, 3, 3)), 30.0,
                             names=["pelvis", "left_hip"])


def test_joints_at_rest_in_every_frame_get_no_track():
    rng = np.random.default_rng(13)
    poses = np.zeros((8, 156))
    poses[:, :66] = rng.normal(scale=0.3, size=(8, 66))
    clip = bones.from_smpl(poses, fps=30.0)
    assert clip.track("left_index1", "rotation") is None
    assert clip.track("left_wrist", "rotation") is not None
    np.testing.assert_allclose(sampled_heads(clip, 8, 30.0),
                               smpl_fk(poses, np.zeros((8, 3)), smpl.rest_joints("smplh"),
                                       smpl.SMPLH_PARENTS), atol=1e-9)
