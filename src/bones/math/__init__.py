"""Rotations, homogeneous transforms and interpolation of rotations; knows nothing of skeletons."""

from bones.math import euler, quaternion, rotation2d, transform
from bones.math.transform import compose, decompose, invert, transform_points

__all__ = ["compose", "decompose", "euler", "invert", "quaternion", "rotation2d", "transform",
           "transform_points"]
