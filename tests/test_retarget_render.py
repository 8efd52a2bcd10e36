"""``bones render --compare``: a clip and its retargeted copies side by side in one picture."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from PIL import Image

import bones
from bones.cli import main
from bones.io.asset import Asset
from render_support import difference, headless

from conftest import data_file


def _read(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGBA"))


def test_compare_puts_each_file_in_its_own_panel(tmp_path):
    headless((8, 8))                       # skip where no context opens
    src = data_file("bvh", "01_01.bvh")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        asset = bones.load(src)
        mixamo = bones.load(data_file("bvh", "test_freebvh.bvh")).skeleton
    clip = asset.clips["01_01"]
    same = tmp_path / "same.json"            # onto its own skeleton: the same motion
    bones.save(Asset(asset.skeleton, {"01_01": bones.retarget(clip, asset.skeleton,
                                                               asset.skeleton)}), same)
    other = tmp_path / "mixamo.json"
    bones.save(Asset(mixamo, {"01_01": bones.retarget(clip, asset.skeleton, mixamo,
                                                       reference="tpose")}), other)
    alone, side = tmp_path / "alone.png", tmp_path / "side.png"
    size = ["--size", "160x120", "--time", "3.5"]
    assert main(["render", str(src), *size, "-o", str(alone)]) == 0
    assert main(["render", str(src), "--compare", str(same), "--compare", str(other), *size,
                 "-o", str(side)]) == 0
    picture, single = _read(side), _read(alone)
    assert picture.shape == (120, 480, 4)
    left, middle, right = picture[:, :160], picture[:, 160:320], picture[:, 320:]
    assert difference(left, single) == pytest.approx((0.0, 0.0), abs=0.2)
    mean, frac = difference(middle, left)
    assert mean < 0.5 and frac < 0.02
    mean, frac = difference(right, left)
    assert frac > 0.05                       # another figure: other proportions, fingers


def test_compare_refuses_what_does_not_go_with_it(tmp_path, capsys):
    src = str(data_file("bvh", "01_01.bvh"))
    assert main(["render", src, "--compare", src, "--sheet", "-o", str(tmp_path / "a.png")]
                ) == 2
    assert "--sheet does not go with --compare" in capsys.readouterr().err
