"""Skinning: rigid polygons per bone, joint fill, and weighted meshes (LBS and DQS)."""

from bones.skin.skin import Skin
from bones.skin.weights import (
    normalize_weights,
    pad_influences,
    prune_influences,
    sort_influences,
    unnormalized_vertices,
)

__all__ = ["Skin", "normalize_weights", "pad_influences", "prune_influences",
           "sort_influences", "unnormalized_vertices"]
