"""What a file holds: a skeleton, its clips and its skins."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from bones.skeleton.skeleton import Skeleton

if TYPE_CHECKING:
    from bones.ik.constraint import IKConstraint
    from bones.skin.atlas import Atlas
    from bones.skin.slots import SlotLayer


@dataclass
class Asset:
    """A skeleton with the animation clips and skinned meshes bound to it.

    clips maps clip names to :class:`bones.Clip`; skins lists :class:`bones.Skin`;
    warnings holds the reader's warnings as ``path:line: message`` strings; source is the
    path it was read from, if any; format names the reader that produced it.
    slots is the 2D slot layer (:class:`bones.skin.SlotLayer`: slots in draw order and the
    skins of their attachments) or None; atlas the texture atlas its attachments' images
    come from (:class:`bones.skin.Atlas`) or None; constraints the IK constraints the file
    sets up (:class:`bones.ik.IKConstraint`, applied after sampling by
    :func:`bones.ik.apply_constraints`).
    extras holds what a format knows beyond bones' model, keyed by format name
    (``extras["bvh"]`` keeps each joint's channel order), so a writer of the same format can
    put it back.
    """

    skeleton: Skeleton
    clips: dict[str, Any] = field(default_factory=dict)
    skins: list[Any] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    source: str | None = None
    format: str | None = None
    extras: dict[str, Any] = field(default_factory=dict)
    slots: SlotLayer | None = None
    atlas: Atlas | None = None
    constraints: list[IKConstraint] = field(default_factory=list)
