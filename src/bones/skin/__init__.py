"""Skinning: rigid polygons per bone, joint fill, morph targets, materials, and weighted meshes
(LBS and DQS)."""

from bones.skin.deformer import Deformer
from bones.skin.joints import JointFill, fill_joints, joint_layout
from bones.skin.material import Material, TextureRef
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

__all__ = ["BonePolygon", "Deformer", "JointFill", "Material", "Morphs", "RigidSkin", "Skin",
           "TextureRef", "bone_quad", "fill_joints", "gen_quads", "joint_layout",
           "normalize_weights", "pad_influences", "prune_influences", "sort_influences",
           "unnormalized_vertices"]
