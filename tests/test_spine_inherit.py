"""World transforms of every Spine inherit mode and of shear: bones' FK on the read skeleton
against the independent evaluator of spine_reference, at the setup pose and at animated
frames (the timelines applied to the setup values by hand, as Spine defines them).

Spine's documentation defines the modes in words. Where the parent has no shear and (for the
two no-scale modes) a uniform scale, every reading of those words gives one world transform,
and bones must match it exactly. Under a sheared or non-uniformly scaled parent the readings
part: spine_reference turns the bone's direction by the parent's whole linear part (noScale)
and drops the parent's shear (noRotationOrReflection), bones' FK takes the parent's x-axis
angle and keeps its shear (see :func:`bones.fk`); that case is the strict expected failure
at the end, so the day the two agree it fails loudly and the mark comes off.
"""

from __future__ import annotations

import copy
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import bones
from spine_reference import load, world

DATA = Path(__file__).parent / "data" / "spine"
MODES = ("normal", "onlyTranslation", "noRotationOrReflection", "noScale",
         "noScaleOrReflection")


def _read(doc: dict, tmp_path: Path) -> bones.Asset:
    path = tmp_path / "modes.json"
    path.write_text(json.dumps(doc))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bones.load(path)


def _mismatches(asset, spine_bones, pose=None, names=None):
    s = asset.skeleton
    got = bones.fk(s, s.rest_pose() if pose is None else pose)
    expect = world(spine_bones)
    return [b["name"] for j, b in enumerate(spine_bones)
            if (names is None or b["name"] in names)
            and not np.allclose(got[j], expect[b["name"]], rtol=0, atol=1e-9)]


def _modes(root: dict) -> dict:
    """modes.json with the root's values replaced by `root`'s."""
    doc = copy.deepcopy(load(DATA / "modes.json"))
    doc["bones"][0].update(root)
    return doc


#: Parents every reading of the modes agrees on: no shear, uniform scale (reflected or not
#: where the mode does not inherit reflection, or inherits scale).
AGREED = {
    "uniform": ({"shearX": 0, "shearY": 0, "scaleX": 1.5, "scaleY": 1.5}, MODES),
    "non-uniform": ({"shearX": 0, "shearY": 0, "scaleY": 0.6},
                    ("normal", "onlyTranslation", "noRotationOrReflection")),
    "reflected": ({"shearX": 0, "shearY": 0, "scaleX": 1.5, "scaleY": -1.5},
                  ("normal", "onlyTranslation", "noRotationOrReflection",
                   "noScaleOrReflection")),
    "sheared": ({"scaleY": 1.5}, ("normal", "onlyTranslation")),
}


@pytest.mark.parametrize("case", sorted(AGREED))
def test_setup_pose_world_of_each_mode(case, tmp_path):
    root, modes = AGREED[case]
    doc = _modes(root)
    asset = _read(doc, tmp_path)
    children = {f"n{i + 1}" for i, m in enumerate(MODES) if m in modes}
    assert _mismatches(asset, doc["bones"], names={"root", *modes, *children}) == []


@pytest.mark.parametrize("t", [0.0, 0.3, 1.0])
def test_animated_world_of_each_mode(t, tmp_path):
    """rotate adds, scale multiplies, shear adds (linear keys); the root stays uniform."""
    doc = _modes({"shearX": 0, "shearY": 0, "scaleX": 1.5, "scaleY": 1.5})
    doc["animations"]["turn"]["bones"]["root"]["scale"] = [{"x": 1, "y": 1},
                                                           {"time": 1, "x": 2, "y": 2}]
    asset = _read(doc, tmp_path)
    posed = copy.deepcopy(doc["bones"])
    by_name = {b["name"]: b for b in posed}
    by_name["root"]["rotation"] += 90 * t
    by_name["root"]["scaleX"] *= 1 + t
    by_name["root"]["scaleY"] *= 1 + t
    by_name["noScale"]["shearX"] += 20 * t
    by_name["noScale"]["shearY"] += -10 * t
    by_name["noRotationOrReflection"]["rotation"] += -45 * t
    names = {"root", *MODES, "n1", "n2", "n3", "n4", "n5"}
    assert _mismatches(asset, posed, asset.clips["turn"].sample(t), names) == []


def test_shear_on_a_chain_of_normal_bones(tmp_path):
    doc = _modes({})
    asset = _read(doc, tmp_path)
    assert _mismatches(asset, doc["bones"], names={"root", "normal", "n1"}) == []


def test_reflection_separates_noscale_from_noscaleorreflection(tmp_path):
    """The root reflects (scaleY < 0): noScale takes the reflection, noScaleOrReflection and
    noRotationOrReflection do not."""
    asset = _read(_modes({}), tmp_path)
    w = bones.fk(asset.skeleton, asset.skeleton.rest_pose())
    s = asset.skeleton
    assert np.linalg.det(w[s.index("noScale"), :2, :2]) < 0
    assert np.linalg.det(w[s.index("noScaleOrReflection"), :2, :2]) > 0
    assert np.linalg.det(w[s.index("noRotationOrReflection"), :2, :2]) > 0


@pytest.mark.xfail(strict=True, reason="under a sheared, non-uniformly scaled parent bones' "
                   "FK reads noRotationOrReflection, noScale and noScaleOrReflection "
                   "differently from spine_reference (see the module docstring)")
def test_modes_under_a_sheared_non_uniform_reflected_parent(tmp_path):
    doc = _modes({})
    asset = _read(doc, tmp_path)
    assert _mismatches(asset, doc["bones"]) == []
