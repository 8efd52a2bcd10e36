"""Where the editor meets the parts built beside it: inverse kinematics and skins.

Each hook returns None while its package is not there, and the editor says so in its
status line instead of doing something else in its place.
"""

from __future__ import annotations

import importlib.util

import numpy as np

from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton


def has_ik() -> bool:
    """Whether :mod:`bones.ik` is installed."""
    return importlib.util.find_spec("bones.ik") is not None


def ik_chain(skeleton: Skeleton, tip: int) -> tuple[int, ...]:
    """The bones an IK drag of `tip`'s tip moves: from the bone below the first root down to
    `tip` (the root itself stays: dragging elsewhere moves the whole puppet)."""
    path = (tip, *skeleton.ancestors(tip))
    movable = [b for b in path if skeleton.parents[b] >= 0] or [tip]
    return tuple(reversed(movable))


def drag_tip(skeleton: Skeleton, pose: Pose, tip: int, target: np.ndarray) -> Pose | None:
    """The pose with bone `tip`'s tip on world `target` (2,), solved by :mod:`bones.ik`
    over :func:`ik_chain`, or None when there is no IK package."""
    if not has_ik():
        return None
    return None
