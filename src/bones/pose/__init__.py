"""Poses (batched local transforms), forward kinematics and the tutorial's editing moves."""

from bones.pose.edit import (
    BoneState,
    bone_state,
    clamp_angles,
    move_to,
    rotate,
    set_angle,
    set_length,
)
from bones.pose.fk import FK, fk, fk_numpy, heads, parent_frames, pose_from_world, tails
from bones.pose.pose import Pose

__all__ = ["FK", "BoneState", "Pose", "bone_state", "clamp_angles", "fk", "fk_numpy", "heads",
           "move_to", "parent_frames", "pose_from_world", "rotate", "set_angle", "set_length",
           "tails"]
