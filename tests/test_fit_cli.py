"""``bones import-positions``: positions (.npy) and SMPL parameters (.npz) written through
the BVH, glTF and native writers, read back and compared with the input joints."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.cli.app import main
from bones.retarget import smpl
from test_smpl import smpl_fk

from conftest import data_file


def smpl_positions(frames: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(poses (T, 72), trans (T, 3), posed joints (T, 24, 3)) of a smooth random motion, the
    joints by the SciPy FK of the axis-angles in test_smpl."""
    rng = np.random.default_rng(seed)
    poses = np.cumsum(rng.normal(scale=0.04, size=(frames, 72)), axis=0)
    trans = np.cumsum(rng.normal(scale=0.01, size=(frames, 3)), axis=0)
    return poses, trans, smpl_fk(poses, trans, smpl.rest_joints("smpl"), smpl.SMPL_PARENTS)


def read_back(path, frames: int, fps: float, names) -> np.ndarray:
    """World heads (T, J, 3) of the file's first clip, joints in the order of `names` (a
    BVH writer lists joints depth first)."""
    asset = bones.load(path)
    clip = next(iter(asset.clips.values()))
    heads = bones.heads(bones.fk(asset.skeleton, clip.sample(np.arange(frames) / fps)))
    return heads[:, asset.skeleton.indices(names)]


@pytest.mark.parametrize(("suffix", "tolerance"), [(".bvh", 1e-5), (".glb", 1e-5),
                                                    (".json", 1e-9)])
def test_positions_onto_the_smpl_skeleton_through_every_writer(tmp_path, capsys, suffix,
                                                               tolerance):
    _, _, positions = smpl_positions(60)
    source = tmp_path / "walk.npy"
    np.save(source, positions)
    out = tmp_path / f"walk{suffix}"
    assert main(["import-positions", str(source), "--skeleton", "smpl", "--fps", "30",
                 "-o", str(out)]) == 0
    assert f"wrote {out}: 24 bones, clip 'walk' of 60 frames" in capsys.readouterr().out
    assert np.abs(read_back(out, 60, 30.0, smpl.SMPL_NAMES) - positions).max() < tolerance * 2.0


def test_smpl_parameters_npz_in_the_amass_layout(tmp_path, capsys):
    poses, trans, positions = smpl_positions(50, seed=2)
    wide = np.zeros((50, 156))
    wide[:, :66] = poses[:, :66]                   # SMPL+H: SMPL's body, hands at rest
    source = tmp_path / "amass.npz"
    np.savez(source, poses=wide, trans=trans, mocap_framerate=np.array(120.0),
             betas=np.ones(16))
    out = tmp_path / "amass.json"
    assert main(["import-positions", str(source), "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert "its betas (body shape) are not applied" in captured.err
    assert "52 bones" in captured.out
    got = read_back(out, 50, 120.0, smpl.SMPL_NAMES[:22])
    np.testing.assert_allclose(got, positions[:, :22], atol=1e-9)


def test_positions_onto_a_skeleton_from_a_file(tmp_path, capsys):
    asset = bones.load(data_file("bvh", "01_01.bvh"))
    clip = asset.clips["01_01"]
    positions = bones.heads(bones.fk(asset.skeleton, clip.sample(np.arange(120) / 120.0)))
    source = tmp_path / "cmu.npy"
    np.save(source, positions)
    out = tmp_path / "cmu.json"
    assert main(["import-positions", str(source), "--skeleton",
                 str(data_file("bvh", "01_01.bvh")), "--fps", "120", "--twist", "up",
                 "--up", "0,1,0", "-o", str(out)]) == 0
    size = np.ptp(positions.reshape(-1, 3), axis=0).max()
    got = read_back(out, 120, 120.0, asset.skeleton.names)
    assert np.abs(got - positions).max() < 1e-6 * size


@pytest.mark.parametrize(("argv", "message"), [
    (["--skeleton", "smpl", "--up", "1,2"], "--up must be three numbers"),
    (["--skeleton", "smplx"], "17 joints per frame but the skeleton has 55 bones"),
])
def test_bad_command_lines_are_one_line_errors(tmp_path, capsys, argv, message):
    source = tmp_path / "p.npy"
    np.save(source, np.ones((4, 17, 3)))
    code = main(["import-positions", str(source), "-o", str(tmp_path / "p.bvh"), *argv])
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "p.bvh").exists()


def test_a_nan_position_names_bone_and_frame_and_writes_nothing(tmp_path, capsys):
    _, _, positions = smpl_positions(10)
    positions[6, 18] = np.nan
    source = tmp_path / "nan.npy"
    np.save(source, positions)
    out = tmp_path / "nan.bvh"
    assert main(["import-positions", str(source), "-o", str(out)]) == 2
    assert "bone 'left_elbow' frame 6 is not finite" in capsys.readouterr().err
    assert not out.exists()


def test_smpl_parameters_refuse_another_skeleton(tmp_path, capsys):
    source = tmp_path / "p.npz"
    np.savez(source, poses=np.zeros((3, 72)), trans=np.zeros((3, 3)))
    assert main(["import-positions", str(source), "--skeleton", "rig.bvh",
                 "-o", str(tmp_path / "p.bvh")]) == 2
    assert "go onto the smpl skeleton" in capsys.readouterr().err


def test_22_joint_positions_on_a_body_model_are_its_body_joints(tmp_path, capsys):
    _, _, positions = smpl_positions(30, seed=4)
    source = tmp_path / "humanml.npy"
    np.save(source, positions[:, :22])
    out = tmp_path / "humanml.json"
    assert main(["import-positions", str(source), "--fps", "20", "-o", str(out)]) == 0
    assert "22 joints per frame, read as smpl's body joints" in capsys.readouterr().err
    got = read_back(out, 30, 20.0, smpl.SMPL_NAMES[:22])
    assert np.abs(got - positions[:, :22]).max() < 1e-9
