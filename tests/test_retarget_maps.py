"""Bone maps: the humanoid parts found in the real rigs and in the naming schemes of Mixamo,
CMU, Unreal, Rigify, SMPL, VRoid and 3ds Max, sides from geometry where names say none,
overrides, and 2D fighters."""

from __future__ import annotations

import warnings

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tests.conftest import data_file
from tests.retarget_support import humanoid

import bones
from bones.retarget import HUMANOID_BONES, map_bones, read_name
from bones.skeleton.skeleton import unique_names

SIDES = (("L", "l", "left"), ("R", "r", "right"))


def _load(*parts: str) -> bones.Skeleton:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bones.load(data_file(*parts)).skeleton


def _sided(fmt: dict[str, str]) -> dict[str, str]:
    """Role -> name for both sides from templates with {s} (L/R), {l} (l/r), {side}."""
    out = {}
    for s, low, side in SIDES:
        for role, name in fmt.items():
            out[role + s] = name.format(s=s, l=low, side=side, Side=side.capitalize())
    return out


def test_mixamo_rig_maps_every_part_and_finger():
    m = map_bones(_load("bvh", "test_freebvh.bvh"))
    assert m["hips"] == "mixamorig:Hips"
    assert (m["spine"], m["chest"], m["upperChest"]) == (
        "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2")
    for side, name in (("left", "Left"), ("right", "Right")):
        assert m[side + "Shoulder"] == f"mixamorig:{name}Shoulder"
        assert m[side + "UpperArm"] == f"mixamorig:{name}Arm"
        assert m[side + "LowerArm"] == f"mixamorig:{name}ForeArm"
        assert m[side + "UpperLeg"] == f"mixamorig:{name}UpLeg"
        assert m[side + "LowerLeg"] == f"mixamorig:{name}Leg"
        assert m[side + "Toes"] == f"mixamorig:{name}ToeBase"
        assert m[side + "ThumbMetacarpal"] == f"mixamorig:{name}HandThumb1"
        assert m[side + "LittleDistal"] == f"mixamorig:{name}HandPinky3"
    assert m.missing == ()
    assert m.unmapped == ()          # End Sites and HeadTop_End are chain ends, not bones


def test_cmu_rig_leaves_the_hip_joints_unmapped():
    m = map_bones(_load("bvh", "01_01.bvh"))
    assert m["leftUpperLeg"] == "LeftUpLeg" and m["rightLowerLeg"] == "RightLeg"
    assert m["leftShoulder"] == "LeftShoulder" and m["leftUpperArm"] == "LeftArm"
    assert (m["spine"], m["chest"], m["upperChest"]) == ("LowerBack", "Spine", "Spine1")
    assert m["neck"] == "Neck" and m["head"] == "Head"
    assert {"LHipJoint", "RHipJoint", "Neck1", "LFingers"} <= set(m.unmapped)
    assert m.missing == ()


@pytest.mark.parametrize("file", ["test_mocapbank.bvh", "Boxing_Toes.bvh"])
def test_collar_then_shoulder_is_shoulder_then_upper_arm(file):
    m = map_bones(_load("bvh", file))
    assert m["leftShoulder"] == "LeftCollar" and m["leftUpperArm"] == "LeftShoulder"
    assert m["leftLowerArm"] == "LeftElbow" and m["leftHand"] == "LeftWrist"
    assert m["rightUpperLeg"] == "RightHip" and m["rightLowerLeg"] == "RightKnee"
    assert m["rightFoot"] == "RightAnkle"
    assert m.missing == ()


@pytest.mark.parametrize("file,prefix", [("CesiumMan.glb", "Skeleton_"), ("RiggedFigure.glb", "")])
def test_gltf_sample_rigs_by_tree_and_segment_lengths(file, prefix):
    m = map_bones(_load("gltf", file))
    assert m["hips"] == f"{prefix}torso_joint_1"
    for side in "LR":
        name = "left" if side == "L" else "right"
        assert [m[name + r] for r in ("UpperLeg", "LowerLeg", "Foot", "Toes")] == [
            f"leg_joint_{side}_{k}" for k in (1, 2, 3, 5)]
    if file == "CesiumMan.glb":     # the left arm is numbered from the hand up
        assert [m["left" + r] for r in ("UpperArm", "LowerArm", "Hand")] == [
            "Skeleton_arm_joint_L__4_", "Skeleton_arm_joint_L__3_", "Skeleton_arm_joint_L__2_"]
    else:
        assert [m["right" + r] for r in ("UpperArm", "LowerArm", "Hand")] == [
            f"arm_joint_R_{k}" for k in (1, 2, 3)]
    assert m["head"].endswith("neck_joint_2") and m["neck"].endswith("neck_joint_1")
    assert m.unmapped == ("Z_UP", "Armature")


def test_fox_maps_hind_legs_and_leaves_the_tail():
    m = map_bones(_load("gltf", "Fox.glb"))
    assert m["hips"] == "b_Hip_01" and m["leftUpperLeg"] == "b_LeftLeg01_015"
    assert m["rightUpperArm"] == "b_RightUpperArm_06"
    assert {"b_Tail01_012", "b_Tail02_013", "b_Tail03_014"} <= set(m.unmapped)


UNREAL = {"root": "root", "hips": "pelvis", "spine": "spine_01", "chest": "spine_02",
          "neck": "neck_01", "head": "head",
          **_sided({"shoulder": "clavicle_{l}", "upperArm": "upperarm_{l}",
                    "lowerArm": "lowerarm_{l}", "hand": "hand_{l}", "index1": "index_01_{l}",
                    "index2": "index_02_{l}", "index3": "index_03_{l}",
                    "thumb1": "thumb_01_{l}", "thumb2": "thumb_02_{l}",
                    "thumb3": "thumb_03_{l}", "upperLeg": "thigh_{l}", "lowerLeg": "calf_{l}",
                    "foot": "foot_{l}", "toes": "ball_{l}"})}
RIGIFY = {"hips": "DEF-spine", "spine": "DEF-spine.001", "chest": "DEF-spine.002",
          "neck": "DEF-spine.004", "head": "DEF-spine.006",
          **_sided({"shoulder": "DEF-shoulder.{s}", "upperArm": "DEF-upper_arm.{s}",
                    "upperArmB": "DEF-upper_arm.{s}.001", "lowerArm": "DEF-forearm.{s}",
                    "lowerArmB": "DEF-forearm.{s}.001", "hand": "DEF-hand.{s}",
                    "index1": "DEF-f_index.01.{s}", "index2": "DEF-f_index.02.{s}",
                    "index3": "DEF-f_index.03.{s}", "thumb1": "DEF-thumb.01.{s}",
                    "thumb2": "DEF-thumb.02.{s}", "thumb3": "DEF-thumb.03.{s}",
                    "upperLeg": "DEF-thigh.{s}", "upperLegB": "DEF-thigh.{s}.001",
                    "lowerLeg": "DEF-shin.{s}", "lowerLegB": "DEF-shin.{s}.001",
                    "foot": "DEF-foot.{s}", "toes": "DEF-toe.{s}"})}
SMPL = {"hips": "pelvis", "spine": "spine1", "chest": "spine2", "neck": "neck",
        "head": "head",
        **_sided({"shoulder": "{side}_collar", "upperArm": "{side}_shoulder",
                  "lowerArm": "{side}_elbow", "hand": "{side}_wrist", "index1": "{side}_hand",
                  "upperLeg": "{side}_hip", "lowerLeg": "{side}_knee", "foot": "{side}_ankle",
                  "toes": "{side}_foot"})}
VROID = {"hips": "J_Bip_C_Hips", "spine": "J_Bip_C_Spine", "chest": "J_Bip_C_Chest",
         "neck": "J_Bip_C_Neck", "head": "J_Bip_C_Head",
         **_sided({"shoulder": "J_Bip_{s}_Shoulder", "upperArm": "J_Bip_{s}_UpperArm",
                   "lowerArm": "J_Bip_{s}_LowerArm", "hand": "J_Bip_{s}_Hand",
                   "index1": "J_Bip_{s}_Index1", "index2": "J_Bip_{s}_Index2",
                   "index3": "J_Bip_{s}_Index3", "upperLeg": "J_Bip_{s}_UpperLeg",
                   "lowerLeg": "J_Bip_{s}_LowerLeg", "foot": "J_Bip_{s}_Foot",
                   "toes": "J_Bip_{s}_ToeBase"})}
BIPED = {"root": "Bip01", "hips": "Bip01_Pelvis", "spine": "Bip01_Spine",
         "chest": "Bip01_Spine1", "neck": "Bip01_Neck", "head": "Bip01_Head",
         **_sided({"shoulder": "Bip01_{s}_Clavicle", "upperArm": "Bip01_{s}_UpperArm",
                   "lowerArm": "Bip01_{s}_Forearm", "hand": "Bip01_{s}_Hand",
                   "upperLeg": "Bip01_{s}_Thigh", "lowerLeg": "Bip01_{s}_Calf",
                   "foot": "Bip01_{s}_Foot", "toes": "Bip01_{s}_Toe0"})}

#: Template role -> humanoid part (side-free).
PARTS = {"hips": "hips", "spine": "spine", "chest": "chest", "neck": "neck", "head": "head",
         "shoulder": "Shoulder", "upperArm": "UpperArm", "lowerArm": "LowerArm",
         "hand": "Hand", "upperLeg": "UpperLeg", "lowerLeg": "LowerLeg", "foot": "Foot",
         "toes": "Toes", "index1": "IndexProximal", "index2": "IndexIntermediate",
         "index3": "IndexDistal", "thumb1": "ThumbMetacarpal", "thumb2": "ThumbProximal",
         "thumb3": "ThumbDistal"}


def _expected(scheme: dict[str, str]) -> dict[str, str]:
    out = {}
    for role, name in scheme.items():
        side = role[-1] if role[-1] in "LR" and role[:-1] in PARTS else None
        base = role[:-1] if side else role
        if base not in PARTS:
            continue
        part = PARTS[base]
        out[part if side is None else ("left" if side == "L" else "right") + part] = name
    return out


@pytest.mark.parametrize("scheme,extra,unmapped", [
    (UNREAL, (("upperarm_twist_01_l", "upperarm_l", (0.3, 1.45, 0.0)),
              ("thigh_twist_01_r", "thigh_r", (-0.1, 0.8, 0.0)),
              ("ik_foot_root", "root", (0.0, 0.0, 0.0))),
     {"root", "upperarm_twist_01_l", "thigh_twist_01_r", "ik_foot_root"}),
    (RIGIFY, (("DEF-breast.L", "DEF-spine.002", (0.1, 1.3, 0.1)),),
     {f"DEF-{b}.{s}.001" for b in ("upper_arm", "forearm", "thigh", "shin") for s in "LR"}
     | {"DEF-breast.L"}),
    (SMPL, (), {"left_hand", "right_hand"}),
    (VROID, (), set()),
    (BIPED, (), {"Bip01"}),
], ids=["unreal", "rigify", "smpl", "vroid", "biped"])
def test_naming_schemes(scheme, extra, unmapped):
    m = map_bones(humanoid(scheme, extra))
    expected = _expected(scheme)
    if scheme is SMPL:               # SMPL's "hand" joint ends the arm chain past the wrist
        expected = {k: v for k, v in expected.items() if not k.endswith("IndexProximal")}
    assert m.bones == {h: expected[h] for h in HUMANOID_BONES if h in expected}
    assert set(m.unmapped) == unmapped


def test_sides_from_the_body_where_names_say_none():
    """Limbs named alike on both sides ('a' and 'b'): left is the side at +x of a figure
    facing +z (toes forward), whichever of the two comes first in the file."""
    names = {"hips": "pelvis", "spine": "torso", "chest": "torso_2", "neck": "neck",
             "head": "head"}
    for side, tag in (("R", "a"), ("L", "b")):      # the right limbs come first, as 'a'
        for k, role in enumerate(("upperLeg", "lowerLeg", "foot", "toes"), 1):
            names[role + side] = f"leg_{tag}_{k}"
        for k, role in enumerate(("upperArm", "lowerArm", "hand"), 1):
            names[role + side] = f"arm_{tag}_{k}"
    m = map_bones(humanoid(names))
    assert m["leftUpperLeg"] == "leg_b_1" and m["rightUpperLeg"] == "leg_a_1"
    assert m["leftHand"] == "arm_b_3" and m["rightLowerArm"] == "arm_a_2"
    assert m["leftToes"] == "leg_b_4"


def test_overrides_replace_and_remove_parts():
    sk = _load("bvh", "01_01.bvh")
    m = map_bones(sk, {"leftUpperLeg": "LHipJoint", "neck": None})
    assert m["leftUpperLeg"] == "LHipJoint" and "neck" not in m.bones
    assert "LeftUpLeg" in m.unmapped and "Neck" in m.unmapped
    with pytest.raises(ValueError, match="'leftElbow' is not a humanoid bone"):
        map_bones(sk, {"leftElbow": "LeftForeArm"})
    with pytest.raises(ValueError, match="'NoSuchBone'"):
        map_bones(sk, {"leftHand": "NoSuchBone"})


def test_tutorial_fighters_map_by_name():
    human = map_bones(_load("gpwiki", "humanSkel.txt"))
    assert [human[k] for k in ("hips", "spine", "head", "leftUpperLeg", "leftLowerLeg",
                               "rightUpperArm", "rightLowerArm")] == [
        "Root", "Back", "Head", "LLeg", "LLeg2", "RArm", "RArm2"]
    human18 = map_bones(_load("gpwiki", "human18Skel.txt"))
    assert [human18[k] for k in ("leftShoulder", "leftUpperArm", "leftLowerArm", "leftHand",
                                 "rightUpperLeg", "rightLowerLeg", "rightFoot", "neck")] == [
        "LShoulder", "LArm", "LArm2", "LPalm", "RHips", "RLeg", "RFoot", "Neck"]


@pytest.mark.parametrize("name,side,kind,role", [
    ("mixamorig:LeftForeArm", "L", "arm", "LowerArm"), ("upperarm_r", "R", "arm", "UpperArm"),
    ("DEF-thigh.L.001", "L", "leg", "UpperLeg"), ("left_knee", "L", "leg", "LowerLeg"),
    ("J_Bip_R_ToeBase", "R", "leg", "Toes"), ("Bip01_L_Clavicle", "L", "arm", "Shoulder"),
    ("LHipJoint", "L", "leg", "UpperLeg"), ("RFingers", "R", "finger", None),
    ("spine_03", None, "spine", None), ("Hips", None, "hips", None),
    ("prop_sword", None, None, None),
])
def test_read_name(name, side, kind, role):
    info = read_name(name)
    assert (info.side, info.kind, info.role) == (side, kind, role)


WORDS = ["Hips", "pelvis", "Spine", "Chest", "Neck", "Head", "Left", "Right", "L", "R", "l", "r",
         "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "Toe", "Shoulder", "thumb", "Index",
         "End", "twist", "_", ".", ":", "1", "01", "mixamorig", "DEF-", "joint", "x"]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 40), st.lists(st.sampled_from(WORDS), max_size=5),
                          st.tuples(*[st.floats(-2, 2, allow_nan=False)] * 3)),
                min_size=1, max_size=40))
def test_any_tree_of_any_names_maps_without_error(bones_spec):
    """Whatever the names and the tree, a map names distinct bones of the skeleton, and every
    bone is mapped, unmapped or a chain end."""
    names = unique_names("".join(words) or "bone" for _, words, _ in bones_spec)
    parents = [p % (i + 1) - 1 for i, (p, _, _) in enumerate(bones_spec)]  # -1 .. i-1
    offsets = [xyz for _, _, xyz in bones_spec]
    sk = bones.Skeleton(names, parents, dim=3, rest_translation=offsets)
    m = map_bones(sk)
    assert len(set(m.bones.values())) == len(m.bones)
    assert set(m.bones.values()) <= set(sk.names)
    assert set(m.bones) <= set(HUMANOID_BONES)
    assert not set(m.unmapped) & set(m.bones.values())
