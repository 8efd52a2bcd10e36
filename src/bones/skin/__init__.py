"""Skinning: rigid polygons per bone, joint fill, morph targets, materials, weighted meshes
(LBS and DQS), and 2D slots with their attachments and atlases."""

from bones.skin.atlas import Atlas, AtlasPage, AtlasRegion
from bones.skin.deformer import Deformer
from bones.skin.joints import JointFill, fill_joints, joint_layout
from bones.skin.material import Material, TextureRef
from bones.skin.morphs import Morphs
from bones.skin.rigid import BonePolygon, RigidSkin, bone_quad, gen_quads
from bones.skin.skin import Skin
from bones.skin.slot_geometry import DrawList, draw_list
from bones.skin.slots import (
    BLEND_MODES,
    DEFAULT_SKIN,
    BoundingBoxAttachment,
    ClippingAttachment,
    MeshAttachment,
    PathAttachment,
    PointAttachment,
    RegionAttachment,
    Slot,
    SlotLayer,
)
from bones.skin.weights import (
    normalize_weights,
    pad_influences,
    prune_influences,
    sort_influences,
    unnormalized_vertices,
)

__all__ = ["BLEND_MODES", "DEFAULT_SKIN", "Atlas", "AtlasPage", "AtlasRegion", "BonePolygon",
           "BoundingBoxAttachment", "ClippingAttachment", "Deformer", "DrawList", "JointFill",
           "Material", "MeshAttachment", "Morphs", "PathAttachment", "PointAttachment",
           "RegionAttachment", "RigidSkin", "Skin", "Slot", "SlotLayer", "TextureRef",
           "bone_quad", "draw_list", "fill_joints", "gen_quads", "joint_layout",
           "normalize_weights", "pad_influences", "prune_influences", "sort_influences",
           "unnormalized_vertices"]
