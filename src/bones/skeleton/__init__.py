"""Skeletons: names, parent-first hierarchy, setup pose, flags and angle limits."""

from bones.skeleton.builder import BoneSpec, SkeletonBuilder
from bones.skeleton.skeleton import (
    ABSOLUTE,
    ABSOLUTE_ANGLE,
    ABSOLUTE_POSITION,
    INHERIT_ALL,
    INHERIT_REFLECTION,
    INHERIT_ROTATION,
    INHERIT_SCALE,
    INHERIT_TRANSLATION,
    LIMIT_BALL,
    LIMIT_HINGE,
    LIMIT_NONE,
    SPINE_INHERIT,
    Skeleton,
    unique_names,
)

__all__ = ["ABSOLUTE", "ABSOLUTE_ANGLE", "ABSOLUTE_POSITION", "INHERIT_ALL",
           "INHERIT_REFLECTION", "INHERIT_ROTATION", "INHERIT_SCALE", "INHERIT_TRANSLATION",
           "LIMIT_BALL", "LIMIT_HINGE", "LIMIT_NONE", "SPINE_INHERIT", "BoneSpec", "Skeleton",
           "SkeletonBuilder", "unique_names"]
