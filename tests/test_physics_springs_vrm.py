"""VRM spring bones: a hand-written glTF with VRMC_springBone read into the asset with the
specification's values and defaults, refused with its JSON path where a value is wrong, and
played as the public specification's update describes (checked against an independent
implementation of that update written here)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.math import quaternion as quat
from bones.physics import Springs
from bones.physics.vrm import EXTRAS_KEY, VrmCollider, VrmJoint

SPRING = {
    "specVersion": "1.0",
    "colliders": [
        {"node": 5, "shape": {"sphere": {"offset": [0.0, -0.25, 0.05], "radius": 0.08}}},
        {"node": 5, "shape": {"capsule": {"offset": [0.0, 0.0, -0.1], "radius": 0.04,
                                          "tail": [0.0, -0.3, -0.1]}}},
    ],
    "colliderGroups": [{"name": "head", "colliders": [0, 1]}],
    "springs": [{
        "name": "ponytail",
        "joints": [
            {"node": 1, "hitRadius": 0.02, "stiffness": 1.5, "gravityPower": 0.8,
             "gravityDir": [0.0, -2.0, 0.0], "dragForce": 0.4},
            {"node": 2, "stiffness": 0.7, "dragForce": 0.3, "hitRadius": 0.03},
            {"node": 3},
            {"node": 4},
        ],
        "colliderGroups": [0],
    }],
}


def document(spring: dict) -> dict:
    """Hips with a head and a ponytail of four joints hanging back from it."""
    return {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"name": "Hips", "children": [1, 5]},
            {"name": "Tail0", "translation": [0.0, 1.6, -0.1], "children": [2]},
            {"name": "Tail1", "translation": [0.0, 0.0, -0.12], "children": [3]},
            {"name": "Tail2", "translation": [0.0, 0.0, -0.12], "children": [4]},
            {"name": "Tail3", "translation": [0.0, 0.0, -0.12]},
            {"name": "Head", "translation": [0.0, 1.5, 0.0]},
        ],
        "extensionsUsed": ["VRMC_springBone"],
        "extensions": {"VRMC_springBone": spring},
    }


def write(tmp_path: Path, doc: dict) -> Path:
    path = tmp_path / "ponytail.gltf"
    path.write_text(json.dumps(doc))
    return path


def test_the_extension_is_read_as_written(tmp_path):
    asset = bones.load(write(tmp_path, document(SPRING)))
    vrm = asset.extras[EXTRAS_KEY]
    assert vrm.spec_version == "1.0"
    assert vrm.colliders[0] == VrmCollider("Head", "sphere", (0.0, -0.25, 0.05), 0.08)
    assert vrm.colliders[1] == VrmCollider("Head", "capsule", (0.0, 0.0, -0.1), 0.04,
                                           (0.0, -0.3, -0.1))
    assert vrm.collider_groups == (("head", (0, 1)),)
    spring = vrm.springs[0]
    assert spring.name == "ponytail" and spring.collider_groups == (0,)
    assert spring.joints[0] == VrmJoint("Tail0", 0.02, 1.5, 0.8, (0.0, -1.0, 0.0), 0.4)
    # the specification's defaults where the file says nothing
    assert spring.joints[2] == VrmJoint("Tail2", 0.0, 1.0, 0.0, (0.0, -1.0, 0.0), 0.5)
    springs = Springs.from_vrm(asset)
    assert springs.bone_names == ("Tail0", "Tail1", "Tail2")
    p = springs.params
    np.testing.assert_allclose(p[:, 0], [1.5, 0.7, 1.0])                 # stiffness
    np.testing.assert_allclose(p[:, 6], [0.4, 0.3, 0.5])                 # dragForce
    np.testing.assert_allclose(p[:, 5], [0.02, 0.03, 0.0])               # hitRadius
    np.testing.assert_allclose(p[:, 8:11], [[0, -0.8, 0], [0, 0, 0], [0, 0, 0]])
    assert springs.rate == 60.0


def test_a_file_without_the_extension_has_none(tmp_path):
    doc = document(SPRING)
    del doc["extensions"], doc["extensionsUsed"]
    asset = bones.load(write(tmp_path, doc))
    assert EXTRAS_KEY not in asset.extras
    with pytest.raises(ValueError, match="no VRMC_springBone"):
        Springs.from_vrm(asset)


@pytest.mark.parametrize(("change", "message"), [
    (("springs", 0, "joints", 1, "dragForce", 1.5),
     r"springs\[0\]\.joints\[1\]\.dragForce: must be a number within \[0.0, 1.0\]"),
    (("springs", 0, "joints", 0, "stiffness", -1),
     r"springs\[0\]\.joints\[0\]\.stiffness"),
    (("springs", 0, "joints", 2, "node", 17), r"joints\[2\]\.node: must be an index"),
    (("springs", 0, "joints", 0, "gravityDir", [0, 0, 0]), "gravityDir: must be a non-zero"),
    (("springs", 0, "joints", 0, "hitRadius", "big"), r"joints\[0\]\.hitRadius"),
    (("colliders", 0, "shape", "capsule", {"radius": 1}), "exactly one of sphere, capsule"),
    (("colliders", 1, "shape", "capsule", "radius", -0.1), r"colliders\[1\]\.shape\.capsule"),
    (("colliderGroups", 0, "colliders", [0, 5]), r"colliderGroups\[0\]\.colliders\[1\]"),
    (("springs", 0, "colliderGroups", [2]), r"springs\[0\]\.colliderGroups\[0\]"),
    (("springs", 0, "joints", "many"), r"springs\[0\]\.joints: must be a list"),
])
def test_bad_values_name_their_json_path(tmp_path, change, message):
    spring = copy.deepcopy(SPRING)
    *where, key, value = change
    target = spring
    for step in where:
        target = target[step]
    target[key] = value
    with pytest.raises(bones.FormatError, match=message):
        bones.load(write(tmp_path, document(spring)))


def test_joints_not_a_chain_are_refused(tmp_path):
    spring = copy.deepcopy(SPRING)
    spring["springs"][0]["joints"][2]["node"] = 5   # Head is not Tail1's child
    asset = bones.load(write(tmp_path, document(spring)))
    with pytest.raises(ValueError, match="'Head' is not a child of 'Tail1'"):
        Springs.from_vrm(asset)


# ----------------------------------------------------------------- the specification's update
def _reference(doc: dict, hips_path: np.ndarray, dt: float) -> list[np.ndarray]:
    """The VRMC_springBone 1.0 update, frame by frame, written from the specification: per
    joint, inertia = (current - previous) (1 - dragForce); stiffness = dt · (parent world
    rotation · initial local rotation · bone axis) · stiffness; external = dt · gravityDir ·
    gravityPower; the next tail kept at the bone's length from the head, pushed out of each
    sphere or capsule collider (radius + hitRadius) and put back at the length; the joint
    then turned by the shortest arc to it. Returns the tails of every frame after the first.
    Nodes here have no rotation and unit scale, so world rotations are the turns alone."""
    nodes = doc["nodes"]
    spring = doc["extensions"]["VRMC_springBone"]
    joints = spring["springs"][0]["joints"]
    chain = [j["node"] for j in joints]
    offsets = [np.array(nodes[n].get("translation", [0.0, 0.0, 0.0])) for n in chain]
    head_node = np.array(nodes[5]["translation"])
    ident = np.array([1.0, 0.0, 0.0, 0.0])

    def heads_of(hips: np.ndarray, turns: list[np.ndarray]) -> list[np.ndarray]:
        out, rot, pos = [], ident, hips + offsets[0]
        out.append(pos)
        for i in range(1, len(chain)):
            rot = quat.multiply(rot, turns[i - 1])
            pos = pos + quat.rotate_vectors(rot, offsets[i])
            out.append(pos)
        return out

    turns = [ident.copy() for _ in chain[:-1]]
    current = heads_of(hips_path[0], turns)[1:]
    previous = [c.copy() for c in current]
    frames = []
    for hips in hips_path[1:]:
        colliders = []
        for c in spring["colliders"]:
            shape, body = next(iter(c["shape"].items()))
            a = hips + head_node + np.array(body.get("offset", [0, 0, 0]))
            b = hips + head_node + np.array(body.get("tail", body.get("offset", [0, 0, 0])))
            colliders.append((a, b if shape == "capsule" else a, body.get("radius", 0.0)))
        parent_rot = ident
        head = hips + offsets[0]
        for i, joint in enumerate(joints[:-1]):
            axis = offsets[i + 1] / np.linalg.norm(offsets[i + 1])
            length = np.linalg.norm(offsets[i + 1])
            drag = joint.get("dragForce", 0.5)
            power = joint.get("gravityPower", 0.0)
            gdir = np.array(joint.get("gravityDir", [0.0, -1.0, 0.0]), dtype=float)
            gdir /= np.linalg.norm(gdir)
            nxt = (current[i] + (current[i] - previous[i]) * (1 - drag)
                   + dt * quat.rotate_vectors(parent_rot, axis) * joint.get("stiffness", 1.0)
                   + dt * gdir * power)
            nxt = head + (nxt - head) / np.linalg.norm(nxt - head) * length
            for a, b, radius in colliders:
                ab = b - a
                t = 0.0 if not ab.any() else np.clip(np.dot(nxt - a, ab) / np.dot(ab, ab), 0, 1)
                centre = a + t * ab
                reach = radius + joint.get("hitRadius", 0.0)
                d = nxt - centre
                if np.linalg.norm(d) < reach:
                    nxt = centre + d / np.linalg.norm(d) * reach
                    nxt = head + (nxt - head) / np.linalg.norm(nxt - head) * length
            previous[i], current[i] = current[i], nxt
            # the shortest arc from the rest direction (after the parent's turn) to the tail
            rest_dir = quat.rotate_vectors(parent_rot, axis)
            want = (nxt - head) / length
            c = np.cross(rest_dir, want)
            arc = quat.normalize(np.array([1.0 + np.dot(rest_dir, want), *c]))
            world = quat.multiply(arc, parent_rot)
            turns[i] = quat.multiply(quat.conjugate(parent_rot), world)
            parent_rot = world
            head = nxt
        frames.append(np.array(current))
    return frames


def test_plays_as_the_specification_says(tmp_path):
    doc = document(SPRING)
    asset = bones.load(write(tmp_path, doc))
    springs = Springs.from_vrm(asset)
    s = asset.skeleton
    dt = 1 / 60
    t = np.arange(121) * dt
    # the hips run back and forth and bob: the ponytail swings and hits the head's colliders
    hips_path = np.stack([0.3 * np.sin(4 * t), 0.05 * np.sin(9 * t), 0.4 * np.sin(3 * t)], 1)
    expected = _reference(doc, hips_path, dt)
    hips = s.index("Hips")
    got, poses = [], []
    for frame, pos in enumerate(hips_path):
        pose = s.rest_pose()
        pose.translation[hips] = pos
        out = springs.step(pose, dt)
        if frame:
            got.append(springs.particles[0].copy())
            poses.append(out)
    got = np.array(got)
    expected = np.array(expected)
    swing = np.abs(expected - expected[0]).max()
    assert swing > 0.05
    np.testing.assert_allclose(got, expected, atol=1e-9)
    # the posed joints point at the tails, one step behind (the output interpolates between
    # the last two steps and turns the bones of the frame's animation)
    chain = [s.index(f"Tail{i}") for i in range(4)]
    for k in range(1, len(poses)):
        heads = bones.heads(bones.fk(s, poses[k]))[chain]
        before = np.concatenate([hips_path[k, None] + [0.0, 1.6, -0.1], expected[k - 1]])
        np.testing.assert_allclose(np.diff(heads, axis=0), np.diff(before, axis=0), atol=1e-9)
    # and the head's sphere kept them at the radius + hit radius
    centre = hips_path[1:, None] + np.array([0.0, 1.25, 0.05])
    reach = 0.08 + np.array([0.02, 0.03, 0.0])
    assert np.all(np.linalg.norm(got - centre, axis=-1) >= reach - 1e-9)


def _played(springs, skeleton, hips_path, dt, turns=None):
    """The particles of every frame after the first, the hips following hips_path and, where
    given, the joints' local rotations keyed by turns(frame) -> {bone: quaternion}."""
    hips = skeleton.index("Hips")
    got = []
    for frame, pos in enumerate(hips_path):
        pose = skeleton.rest_pose()
        pose.translation[hips] = pos
        for bone, q in (turns(frame) if turns else {}).items():
            pose.rotation[skeleton.index(bone)] = q
        springs.step(pose, dt)
        if frame:
            got.append(springs.particles[0].copy())
    return np.array(got)


def test_stiffness_pulls_toward_the_rest_direction_when_the_animation_turns_joints(tmp_path):
    """The specification's stiffness direction is parent world rotation · initial local
    rotation · bone axis: turning the joints in the animation does not move the tails."""
    doc = document(SPRING)
    asset = bones.load(write(tmp_path, doc))
    dt = 1 / 60
    t = np.arange(91) * dt
    hips_path = np.stack([0.3 * np.sin(4 * t), 0.0 * t, 0.4 * np.sin(3 * t)], 1)
    expected = np.array(_reference(doc, hips_path, dt))

    def turns(frame):
        out = {}
        for i, bone in enumerate(("Tail0", "Tail1", "Tail2")):
            a = 0.9 * np.sin(0.1 * frame) * (1.0 + 0.3 * i)   # the rest pose at first
            axis = np.array([1.0, 0.5 * i, 0.2])
            axis /= np.linalg.norm(axis)
            out[bone] = np.array([np.cos(a / 2), *(np.sin(a / 2) * axis)])
        return out

    got = _played(Springs.from_vrm(asset), asset.skeleton, hips_path, dt, turns)
    assert np.abs(expected - expected[0]).max() > 0.05
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_a_spring_with_a_center_moves_with_it(tmp_path):
    """center: the spring is simulated in the center bone's space, so a moving center carries
    the tails rigidly: the hips running about give the still hips' tails, moved along."""
    spring = copy.deepcopy(SPRING)
    spring["springs"][0]["center"] = 0
    doc = document(spring)
    asset = bones.load(write(tmp_path, doc))
    assert asset.extras[EXTRAS_KEY].springs[0].center == "Hips"
    dt = 1 / 60
    t = np.arange(91) * dt
    hips_path = np.stack([0.3 * np.sin(4 * t), 0.05 * np.sin(9 * t), 0.4 * np.sin(3 * t)], 1)
    still = np.array(_reference(doc, np.zeros_like(hips_path), dt))
    got = _played(Springs.from_vrm(asset), asset.skeleton, hips_path, dt)
    assert np.abs(still - still[0]).max() > 0.05        # it still swings under gravity
    np.testing.assert_allclose(got, still + hips_path[1:, None], atol=1e-9)
    # without the center the same run lags behind the hips
    loose = _played(Springs.from_vrm(bones.load(write(tmp_path, document(SPRING)))),
                    asset.skeleton, hips_path, dt)
    assert np.abs(loose - (still + hips_path[1:, None])).max() > 0.05


_VRM_KEYS = ("colliders", "colliderGroups", "springs", "joints", "node", "shape", "sphere",
             "capsule", "offset", "radius", "tail", "name", "hitRadius", "stiffness",
             "gravityPower", "gravityDir", "dragForce", "center", "specVersion")
_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-2, 6), st.floats(),
                    st.sampled_from(["1.0", "x", 10**30, 1e300]))
_VRM_JSON = st.recursive(_VALUES, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.sampled_from(_VRM_KEYS), inner, max_size=5)), max_leaves=40)


@settings(max_examples=80, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(extension=_VRM_JSON, spring=st.sampled_from(["keep", "mutate"]), data=st.data())
def test_fuzz_the_extension_reads_or_names_the_file(tmp_path, extension, spring, data):
    """Any value of the extension, or of one field of a good one, reads or raises a
    FormatError naming the file: nothing else escapes."""
    if spring == "mutate":
        extension = copy.deepcopy(SPRING)
        joint = data.draw(st.sampled_from(["hitRadius", "stiffness", "gravityPower",
                                           "gravityDir", "dragForce", "node"]))
        extension["springs"][0]["joints"][data.draw(st.integers(0, 3))][joint] = \
            data.draw(_VRM_JSON)
    path = write(tmp_path, document(extension))
    try:
        asset = bones.load(path)
    except bones.FormatError as e:
        assert e.path == str(path)
    else:
        description = asset.extras.get(EXTRAS_KEY)
        if description is not None and description.springs:
            try:
                Springs.from_vrm(asset)
            except ValueError as e:   # a chain that is not one: named, not a crash
                assert "springs[" in str(e) or "no spring" in str(e) or "colliders" in str(e)
