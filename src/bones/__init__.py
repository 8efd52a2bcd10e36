"""bones: skeletal animation for Python.

One import gives the public surface::

    import bones
    asset = bones.load("starSkel.txt")
    pose = asset.skeleton.rest_pose()
    world = bones.fk(asset.skeleton, pose)      # (..., J, D+1, D+1)
"""

from bones.anim import Clip, ClipBank, Event, Mixer, Track
from bones.errors import FormatError, FormatWarning
from bones.ik import IKConstraint, IKResult, apply_constraints
from bones.io import Asset, load, save
from bones.pose import (
    Pose,
    bone_state,
    clamp_angles,
    fk,
    heads,
    move_to,
    pose_from_world,
    rotate,
    set_angle,
    set_length,
    tails,
)
from bones.skeleton import (
    ABSOLUTE,
    ABSOLUTE_ANGLE,
    ABSOLUTE_POSITION,
    Skeleton,
    SkeletonBuilder,
)
from bones.skin import Skin

__version__ = "0.1.0"

__all__ = [
    "ABSOLUTE",
    "ABSOLUTE_ANGLE",
    "ABSOLUTE_POSITION",
    "Asset",
    "Clip",
    "ClipBank",
    "Event",
    "FormatError",
    "FormatWarning",
    "IKConstraint",
    "IKResult",
    "Mixer",
    "Pose",
    "Skeleton",
    "SkeletonBuilder",
    "Skin",
    "Track",
    "apply_constraints",
    "bone_state",
    "clamp_angles",
    "fk",
    "heads",
    "load",
    "move_to",
    "pose_from_world",
    "rotate",
    "save",
    "set_angle",
    "set_length",
    "tails",
]
