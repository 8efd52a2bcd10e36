"""Rotations, homogeneous transforms and interpolation of rotations; knows nothing of skeletons."""

from bones.math import euler as euler
from bones.math import quaternion, rotation2d, transform
from bones.math.transform import compose, decompose, invert, transform_points

__all__ = ["compose", "decompose", "invert", "quaternion", "rotation2d", "transform",
           "transform_points"]
__all__ += ["euler"]
