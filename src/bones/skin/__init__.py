"""Skinning: rigid polygons per bone, joint fill, and weighted meshes (LBS and DQS)."""

from bones.skin.deformer import Deformer
from bones.skin.joints import JointFill, fill_joints, joint_layout
from bones.skin.morphs import Morphs
from bones.skin.rigid import BonePolygon, RigidSkin, bone_quad, gen_quads
from bones.skin.skin import Skin
from bones.skin.weights import (
    normalize_weights,
    pad_influences,
    prune_influences,
    sort_influences,
    unnormalized_vertices,
)

__all__ = ["BonePolygon", "Deformer", "JointFill", "Morphs", "RigidSkin", "Skin", "bone_quad",
           "fill_joints", "gen_quads", "joint_layout", "normalize_weights", "pad_influences",
           "prune_influences", "sort_influences", "unnormalized_vertices"]
