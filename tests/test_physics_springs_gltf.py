"""VRM spring bones written back to glTF: a file with VRMC_springBone read, written (.glb and
.gltf) and read again keeps every setting; the written JSON says what the specification
says (nodes by index, the extension in extensionsUsed); the springs play the same; and the
Khronos glTF-Validator finds no error (where its test helper finds the validator)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

import bones
from bones.io.gltf.container import glb_chunks
from bones.physics import Springs
from bones.physics.vrm import EXTRAS_KEY, VrmJoint, VrmSprings
from test_physics_springs_vrm import SPRING, document, write


def _written_json(path):
    if path.suffix == ".glb":
        return json.loads(bytes(glb_chunks(path, path.read_bytes())[0]))
    return json.loads(path.read_text())


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_a_file_with_springs_round_trips(tmp_path, suffix):
    spring = copy.deepcopy(SPRING)
    spring["springs"][0]["center"] = 0            # a spring simulated in the hips' space
    asset = bones.load(write(tmp_path, document(spring)))
    path = tmp_path / f"again{suffix}"
    notes = bones.save(asset, path)
    assert not any(EXTRAS_KEY in n for n in notes)
    again = bones.load(path)
    assert again.extras[EXTRAS_KEY] == asset.extras[EXTRAS_KEY]
    assert again.extras[EXTRAS_KEY].springs[0].center == "Hips"
    # the JSON as the specification lays it out, read here without bones' reader
    doc = _written_json(path)
    assert "VRMC_springBone" in doc["extensionsUsed"]
    ext = doc["extensions"]["VRMC_springBone"]
    names = [n["name"] for n in doc["nodes"]]
    assert ext["specVersion"] == "1.0"
    joints = ext["springs"][0]["joints"]
    assert [names[j["node"]] for j in joints] == ["Tail0", "Tail1", "Tail2", "Tail3"]
    assert joints[0]["gravityDir"] == [0.0, -1.0, 0.0]       # unit, as read
    assert joints[0]["stiffness"] == 1.5 and joints[1]["dragForce"] == 0.3
    assert names[ext["springs"][0]["center"]] == "Hips"
    assert ext["springs"][0]["colliderGroups"] == [0]
    assert ext["colliderGroups"] == [{"name": "head", "colliders": [0, 1]}]
    assert [names[c["node"]] for c in ext["colliders"]] == ["Head", "Head"]
    assert ext["colliders"][0]["shape"] == {"sphere": {"offset": [0.0, -0.25, 0.05],
                                                       "radius": 0.08}}
    assert ext["colliders"][1]["shape"]["capsule"]["tail"] == [0.0, -0.3, -0.1]


def test_the_springs_read_back_play_the_same(tmp_path):
    asset = bones.load(write(tmp_path, document(SPRING)))
    bones.save(asset, tmp_path / "again.glb")
    again = bones.load(tmp_path / "again.glb")
    runs = []
    for a in (asset, again):
        springs, s = Springs.from_vrm(a), a.skeleton
        hips = s.index("Hips")
        out = []
        for f in range(90):
            pose = s.rest_pose()
            pose.translation[hips] = (0.3 * np.sin(f / 9), 0.0, 0.4 * np.sin(f / 13))
            springs.step(pose, 1 / 60)
            out.append(springs.particles[0].copy())
        runs.append(np.array(out))
    assert np.abs(runs[0] - runs[0][0]).max() > 0.05          # the ponytail swings
    np.testing.assert_allclose(runs[1], runs[0], atol=1e-12)


def test_springs_naming_missing_bones_are_left_out_with_a_note(tmp_path):
    asset = bones.load(write(tmp_path, document(SPRING)))
    vrm = asset.extras[EXTRAS_KEY]
    asset.extras[EXTRAS_KEY] = VrmSprings(vrm.colliders, vrm.collider_groups, (
        vrm.springs[0].__class__("lost", (VrmJoint("Nowhere"), VrmJoint("Tail1"))),))
    notes = bones.save(asset, tmp_path / "lost.gltf")
    assert any("Nowhere" in n and EXTRAS_KEY in n for n in notes)
    doc = json.loads((tmp_path / "lost.gltf").read_text())
    assert "VRMC_springBone" not in doc.get("extensionsUsed", [])
    assert EXTRAS_KEY not in bones.load(tmp_path / "lost.gltf").extras


def test_written_springs_pass_the_validator(tmp_path):
    from test_gltf_validator import _validate, _validator

    _validator()
    asset = bones.load(write(tmp_path, document(SPRING)))
    paths = [tmp_path / "springs.glb", tmp_path / "springs.gltf"]
    for p in paths:
        bones.save(asset, p)
    report = _validate(paths)
    for p in paths:
        r = report[str(p)]
        assert r["errors"] == 0, [m for m in r["messages"] if m["severity"] == 0]
