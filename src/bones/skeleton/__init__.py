"""Skeletons: names, parent-first hierarchy, setup pose, flags and angle limits."""

from bones.skeleton.builder import BoneSpec, SkeletonBuilder
from bones.skeleton.skeleton import (
    ABSOLUTE,
    ABSOLUTE_ANGLE,
    ABSOLUTE_POSITION,
    LIMIT_BALL,
    LIMIT_HINGE,
    LIMIT_NONE,
    Skeleton,
    unique_names,
)

__all__ = ["ABSOLUTE", "ABSOLUTE_ANGLE", "ABSOLUTE_POSITION", "LIMIT_BALL", "LIMIT_HINGE",
           "LIMIT_NONE", "BoneSpec", "Skeleton",
           "SkeletonBuilder", "unique_names"]
