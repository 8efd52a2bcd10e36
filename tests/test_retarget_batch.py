"""The retarget job of ``bones batch``: every file's clips onto one target skeleton, the same
clips bones.retarget makes from one file."""

from __future__ import annotations

import shutil
import warnings

import numpy as np
import pytest
from tests.conftest import data_file

import bones
from bones.batch.jobs import make_job
from bones.cli.app import main


def test_batch_retarget_matches_retargeting_each_file(tmp_path):
    inputs = tmp_path / "in"
    inputs.mkdir()
    for name in ("test_mocapbank.bvh", "Boxing_Toes.bvh"):
        shutil.copy(data_file("bvh", name), inputs / name)
    target = data_file("gltf", "RiggedFigure.glb")
    out = tmp_path / "out"
    status = main(["batch", "retarget", str(inputs), "--target", str(target), "-o", str(out),
                   "--workers", "1", "--no-progress"])
    assert status == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rig = bones.load(target)
        for name in ("test_mocapbank", "Boxing_Toes"):
            written = bones.load(out / f"{name}.glb")
            source = bones.load(inputs / f"{name}.bvh")
            want = bones.retarget(source.clips[name], source.skeleton, rig.skeleton,
                                  reference="tpose")
            times = bones.retarget.key_times(want)
            got = written.clips[name].sample(times)
            np.testing.assert_allclose(bones.fk(written.skeleton, got),
                                       bones.fk(rig.skeleton, want.sample(times)),
                                       atol=1e-4)  # glTF keeps float32
            assert len(written.skins) == 1


def test_batch_retarget_options_are_checked_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="needs --target FILE"):
        make_job("retarget")
    with pytest.raises(ValueError, match="no such file"):
        make_job("retarget", target=str(tmp_path / "rig.glb"))
    rig = str(data_file("gltf", "RiggedFigure.glb"))
    with pytest.raises(ValueError, match="--reference must be"):
        make_job("retarget", target=rig, reference="apose")
    with pytest.raises(ValueError, match="--root must be"):
        make_job("retarget", target=rig, root="float")
    with pytest.raises(ValueError, match="convert needs --to FORMAT"):
        make_job("retarget", target=rig, to="png")
