"""Physics settings JSON: read, written back, checked against a skeleton, stored in the native
format, and every bad input named by its JSON place."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bones
from bones.anim import Clip, Track
from bones.errors import FormatError
from bones.io.native import physics as native_physics
from bones.physics.colliders import Box, Capsule, Plane, Sphere
from bones.physics.settings import PhysicsSettings
from bones.pose.fk import fk
from bones.samples import animated_human, human_skeleton

DOC = {
    "colliders": [
        {"type": "plane", "point": [40.0, 0.0], "normal": [-2.0, 0.0], "name": "wall"},
        {"type": "sphere", "center": [0.0, 80.0], "radius": 10.0},
        {"type": "capsule", "a": [0.0, 0.0], "b": [10.0, 0.0], "radius": 2.0},
        {"type": "segment", "a": [0.0, -5.0], "b": [10.0, -5.0]},
        {"type": "box", "center": [0.0, -95.0], "half_size": [50.0, 5.0], "rotation": 0.1},
    ],
    "contacts": {"bones": ["RThigh", "RShin", "RFoot"], "radius": {"RFoot": 4.0}},
    "springs": [{"chains": [["LShoulder", "LForearm"]], "stiffness": 80.0, "damping": 5.0,
                 "gravity": [0.0, -300.0]}],
    "ragdoll": {"start": 0.5, "after": 0.5, "gravity": [0.0, -981.0], "radius": 5.0,
                "density": {"Head": 500.0}},
}


def test_settings_read_back_what_they_write():
    s = PhysicsSettings.from_json(DOC, "p.json")
    again = PhysicsSettings.from_json(json.loads(json.dumps(s.to_json())), "p.json")
    assert again.to_json() == s.to_json() == DOC


def test_colliders_are_the_physics_classes():
    wall, ball, capsule, segment, box = PhysicsSettings.from_json(DOC).world_colliders()
    assert isinstance(wall, Plane) and wall.name == "wall"
    assert np.allclose(wall.normal, (-1.0, 0.0)) and np.allclose(wall.point, (40.0, 0.0))
    assert isinstance(ball, Sphere) and ball.radius == 10.0
    assert isinstance(capsule, Capsule) and capsule.radius == 2.0
    assert isinstance(segment, Capsule) and segment.radius == 0.0
    assert isinstance(box, Box) and np.allclose(box.half_size, (50.0, 5.0))
    assert np.allclose(box.rotation, (np.cos(0.05), 0.0, 0.0, np.sin(0.05)))


def test_build_makes_the_stepping_objects():
    run = PhysicsSettings.from_json(DOC).build(human_skeleton())
    assert run.contacts.bone_names == ("RThigh", "RShin", "RFoot")
    assert run.contacts.radius[2] == 4.0
    assert len(run.springs) == 1 and len(run.colliders) == 5
    assert run.start == 0.5 and run.after == 0.5


@pytest.mark.parametrize(("doc", "place"), [
    ({"wobble": 1}, "wobble"),
    ({"colliders": {}}, "colliders"),
    ({"colliders": [{"type": "cone"}]}, "colliders[0].type"),
    ({"colliders": [{"type": "plane", "point": [0, 0]}]}, "colliders[0].normal"),
    ({"colliders": [{"type": "plane", "point": [0, 0], "normal": [0, 0]}]}, "colliders[0]"),
    ({"colliders": [{"type": "sphere", "center": [0, 0], "radius": -1}]}, "colliders[0]"),
    ({"colliders": [{"type": "sphere", "center": [0, 0], "radius": 0}]}, "colliders[0]"),
    ({"colliders": [{"type": "sphere", "center": [0], "radius": 1}]}, "colliders[0].center"),
    ({"colliders": [{"type": "box", "center": [0, 0], "half_size": [1, 0]}]}, "colliders[0]"),
    ({"colliders": [{"type": "segment", "a": [1, 1], "b": [1, 1]}]}, "colliders[0]"),
    ({"colliders": [{"type": "plane", "point": [0, 0], "normal": [0, 1], "r": 1}]},
     "colliders[0].r"),
    ({"contacts": {"bones": "RFoot"}}, "contacts.bones"),
    ({"contacts": {"radius": {"RFoot": "big"}}}, "contacts.radius.RFoot"),
    ({"contacts": {"iterations": 2.5}}, "contacts.iterations"),
    ({"springs": [{"stiffness": 3.0}]}, "springs[0].chains"),
    ({"springs": [{"chains": [["A"]]}]}, "springs[0].chains[0]"),
    ({"springs": [{"chains": ["A"], "model": "jelly"}]}, "springs[0].model"),
    ({"springs": [{"chains": ["A"], "gravity": [0, "x"]}]}, "springs[0].gravity[1]"),
    ({"ragdoll": {"start": -1.0}}, "ragdoll.start"),
    ({"ragdoll": {"density": float("nan")}}, "ragdoll.density"),
    ({"ragdoll": {"gravity": [0, float("inf")]}}, "ragdoll.gravity[1]"),
    ({"ragdoll": {"strength": True}}, "ragdoll.strength"),
    ([1, 2], "the document"),
])
def test_bad_settings_name_the_json_place(doc, place):
    with pytest.raises(FormatError) as caught:
        PhysicsSettings.from_json(doc, "physics.json")
    message = str(caught.value)
    assert message.startswith("physics.json") and place in message


@pytest.mark.parametrize(("doc", "words"), [
    ({"contacts": {"bones": ["Tail"]}}, ("contacts", "Tail")),
    ({"springs": [{"chains": [["Hair1", "Hair3"]]}]}, ("springs[0]", "Hair1")),
    ({"ragdoll": {"radius": {"LArm": -2.0}}}, ("ragdoll", "radius", "LArm")),
    ({"ragdoll": {"radius": {"Tail": 2.0}}}, ("ragdoll", "Tail")),
    ({"ragdoll": {"density": 0.0}}, ("ragdoll", "density")),
    ({"ragdoll": {"kinematic": ["Tail"]}}, ("ragdoll", "kinematic", "Tail")),
    ({"colliders": [{"type": "sphere", "center": [0, 0, 0], "radius": 1}]},
     ("colliders[0]", "3D")),
    ({"springs": [{"chains": ["LArm"], "damping": -1.0}]}, ("springs[0]", "damping")),
])
def test_settings_that_do_not_fit_the_skeleton_name_the_place(doc, words):
    pytest.importorskip("pymunk", reason='the ragdoll needs pymunk: pip install "bones[physics]"')
    with pytest.raises(ValueError) as caught:
        PhysicsSettings.from_json(doc, "physics.json").build(human_skeleton())
    message = str(caught.value)
    assert message.startswith("physics.json")
    for word in words:
        assert word in message


def test_a_settings_file_loads_and_bad_json_names_the_line(tmp_path):
    good = tmp_path / "physics.json"
    good.write_text(json.dumps(DOC))
    assert native_physics.load(good).to_json() == DOC
    bad = tmp_path / "bad.json"
    bad.write_text('{"colliders": [\n  {"type": "plane",, }]}')
    with pytest.raises(FormatError, match=r"bad\.json:2"):
        native_physics.load(bad)
    with pytest.raises(FormatError, match=r"missing\.json"):
        native_physics.load(tmp_path / "missing.json")


def test_the_native_format_keeps_the_physics_settings(tmp_path):
    asset = animated_human()
    native_physics.attach(asset, PhysicsSettings.from_json(DOC))
    path = tmp_path / "human.json"
    bones.save(asset, path)
    back = bones.load(path)
    assert native_physics.settings_of(back).to_json() == DOC
    native_physics.attach(back, None)
    assert native_physics.settings_of(back) is None


def test_a_native_file_with_bad_physics_names_the_place_on_load(tmp_path):
    asset = animated_human()
    asset.extras["physics"] = {"colliders": [{"type": "sphere", "center": [0, 0],
                                              "radius": "big"}]}
    path = tmp_path / "human.json"
    bones.save(asset, path)
    with pytest.raises(FormatError) as caught:
        bones.load(path)
    message = str(caught.value)
    assert "human.json" in message and "extras.physics.colliders[0].radius" in message


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=True)
    | st.sampled_from(["plane", "sphere", "box", "capsule", "segment", "RFoot", "spine"]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
        st.sampled_from(["colliders", "contacts", "springs", "ragdoll", "type", "point",
                         "normal", "center", "radius", "a", "b", "half_size", "chains",
                         "bones", "start", "gravity", "x"]), inner, max_size=5),
    max_leaves=20)


@settings(max_examples=300, deadline=None)
@given(json_values)
def test_any_json_reads_or_fails_with_a_format_error(doc):
    try:
        PhysicsSettings.from_json(doc, "fuzz.json")
    except FormatError as e:
        assert str(e).startswith("fuzz.json")


def test_bake_keeps_the_clip_until_the_ragdoll_starts_then_it_falls():
    pytest.importorskip("pymunk", reason='the ragdoll needs pymunk: pip install "bones[physics]"')
    s = human_skeleton()
    clip = Clip("wave", s, [Track("LArm", "angle", [0.0, 1.0], [1.2, 2.2])])
    doc = {"ragdoll": {"start": 0.5, "after": 0.5, "gravity": [0.0, -981.0]}}
    baked = PhysicsSettings.from_json(doc).build(s).bake(clip, 10.0)
    assert baked.duration == pytest.approx(1.5)
    for t in (0.0, 0.2, 0.4):
        assert np.allclose(fk(s, baked.sample(t)), fk(s, clip.sample(t)), atol=1e-9)
    # At the start the ragdoll takes the pose; then it falls (1.0 s of gravity: ~490 units).
    assert np.allclose(fk(s, baked.sample(0.5)), fk(s, clip.sample(0.5)), atol=1e-6)
    drop = fk(s, baked.sample(0.5))[:, 1, 2] - fk(s, baked.sample(1.5))[:, 1, 2]
    assert drop.min() > 300
