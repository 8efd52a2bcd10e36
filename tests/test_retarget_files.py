"""Real files: CMU 01_01 and mocapbank retargeted onto the Mixamo rig of test_freebvh.bvh and
onto the Khronos CesiumMan and RiggedFigure, checked against the source by world bone
directions and hips height computed with forward kinematics written in the tests."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from tests.conftest import data_file
from tests.retarget_support import angle_between, direction, world

import bones
from bones.retarget import key_times, map_bones

SOURCES = [("bvh", "01_01.bvh"), ("bvh", "test_mocapbank.bvh")]
TARGETS = [("bvh", "test_freebvh.bvh"), ("gltf", "CesiumMan.glb"), ("gltf", "RiggedFigure.glb")]
#: The limb segments a T-pose points the same way on every rig: (bone, the bone it points at).
LIMBS = [(side + a, side + b) for side in ("left", "right")
         for a, b in (("UpperArm", "LowerArm"), ("LowerArm", "Hand"), ("UpperLeg", "LowerLeg"),
                      ("LowerLeg", "Foot"))]


def _load(parts: tuple[str, str]) -> bones.Asset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bones.load(data_file(*parts))


@pytest.mark.parametrize("target_file", TARGETS, ids=[t[1] for t in TARGETS])
@pytest.mark.parametrize("source_file", SOURCES, ids=[s[1] for s in SOURCES])
def test_limbs_point_where_the_source_limbs_point(source_file, target_file):
    source, target = _load(source_file), _load(target_file)
    src, tgt = source.skeleton, target.skeleton
    clip = next(iter(source.clips.values()))
    out = bones.retarget(clip, src, tgt, reference="tpose")
    assert out.skeleton is tgt and out.duration == pytest.approx(clip.duration)
    times = key_times(clip)
    _, heads_s = world(src, clip.sample(times))
    _, heads_t = world(tgt, out.sample(times))
    smap, tmap = map_bones(src), map_bones(tgt)
    for a, b in LIMBS:
        err = angle_between(direction(heads_t, tmap.id(a), tmap.id(b)),
                            direction(heads_s, smap.id(a), smap.id(b)))
        assert err.max() < 1e-6, (a, np.degrees(err.max()))
    # the hips keep their height in leg lengths: a figure of other proportions stands on
    # the same ground
    def leg(heads, m, f):         # thigh plus shin, both legs averaged
        return np.mean([sum(np.linalg.norm(heads[f, m.id(s + q)] - heads[f, m.id(s + p)])
                            for p, q in (("UpperLeg", "LowerLeg"), ("LowerLeg", "Foot")))
                        for s in ("left", "right")])
    _, rest_s = world(src, bones.Pose.stack([bones.retarget.tpose(src, smap)]))
    _, rest_t = world(tgt, bones.Pose.stack([bones.retarget.tpose(tgt, tmap)]))
    hips_s = heads_s[:, smap.id("hips"), 1] / leg(rest_s, smap, 0)
    hips_t = heads_t[:, tmap.id("hips"), 1] / leg(rest_t, tmap, 0)
    np.testing.assert_allclose(hips_t, hips_s, rtol=2e-6)  # float32 rest quaternions


def test_every_mapped_bone_turns_as_the_source_bone_turns():
    """Beyond the limbs (whose reference directions the T-pose sets), every bone's world
    rotation changes from the reference as its source bone's does."""
    source, target = _load(SOURCES[0]), _load(TARGETS[1])
    src, tgt = source.skeleton, target.skeleton
    clip = source.clips["01_01"]
    out = bones.retarget(clip, src, tgt, reference="tpose")
    smap, tmap = map_bones(src), map_bones(tgt)
    times = key_times(clip)
    rot_s, _ = world(src, clip.sample(times))
    rot_t, _ = world(tgt, out.sample(times))
    ref_s, _ = world(src, bones.Pose.stack([bones.retarget.tpose(src, smap)]))
    ref_t, _ = world(tgt, bones.Pose.stack([bones.retarget.tpose(tgt, tmap)]))
    common = [h for h in smap.bones if h in tmap.bones]
    assert len(common) >= 17
    for h in common:
        j, k = smap.id(h), tmap.id(h)
        change_s = rot_s[j] * ref_s[j].inv()
        change_t = rot_t[k] * ref_t[k].inv()
        assert np.all((change_t * change_s.inv()).magnitude() < 1e-9), h


def test_the_command_writes_a_file_that_reads_back(tmp_path):
    from bones.cli.app import main

    src, tgt = data_file(*SOURCES[1]), data_file(*TARGETS[1])
    out = tmp_path / "moved.glb"
    assert main(["retarget", str(src), str(tgt), "-o", str(out)]) == 0
    back = bones.load(out)
    assert back.skeleton.names == _load(TARGETS[1]).skeleton.names
    clip = back.clips["test_mocapbank"]
    assert clip.duration == pytest.approx(_load(SOURCES[1]).clips["test_mocapbank"].duration,
                                          abs=1e-6)
    assert len(back.skins) == 1
    bvh = tmp_path / "moved.bvh"
    assert main(["retarget", str(src), str(data_file(*TARGETS[0])), "-o", str(bvh),
                 "--reference", "rest", "--root", "in_place"]) == 0
    assert bones.load(bvh).skeleton.n_bones == _load(TARGETS[0]).skeleton.n_bones


def test_the_command_reads_a_map_file_and_names_bad_bones(tmp_path, capsys):
    from bones.cli.app import main

    src, tgt = data_file(*SOURCES[1]), data_file(*TARGETS[0])
    good = tmp_path / "map.json"
    good.write_text('{"LeftWrist": "mixamorig:LeftHand", "Head": null}')
    assert main(["retarget", str(src), str(tgt), "-o", str(tmp_path / "a.bvh"), "--map",
                 str(good), "--show-map"]) == 0
    assert "leftUpperArm" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text('{"LeftWrist": "mixamorig:NoSuchHand"}')
    assert main(["retarget", str(src), str(tgt), "-o", str(tmp_path / "b.bvh"), "--map",
                 str(bad)]) == 2
    assert "'mixamorig:NoSuchHand'" in capsys.readouterr().err
    assert not (tmp_path / "b.bvh").exists()
    wrong = tmp_path / "wrong.json"
    wrong.write_text('["LeftWrist"]')
    assert main(["retarget", str(src), str(tgt), "-o", str(tmp_path / "c.bvh"), "--map",
                 str(wrong)]) == 2
    assert "JSON object" in capsys.readouterr().err
    assert main(["retarget", str(src), str(tgt), "-o", str(tmp_path / "d.bvh"), "--reference",
                 "rest,apose"]) == 2
    assert "the target's reference must be 'rest' or 'tpose'" in capsys.readouterr().err
