"""Where the editor meets inverse kinematics: dragging a tip poses its chain with
:func:`bones.ik.solve`. While that package is not installed the hook returns None and the
editor says so in its status line instead of doing something else in its place.
"""

from __future__ import annotations

import importlib.util

import numpy as np

from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

#: At most this many bones, ending at the dragged one, turn in an IK drag.
MAX_CHAIN = 3
#: The solvers for mouse drags, tried in turn until one reaches the target (damped least
#: squares first: it keeps to joint limits and converges where CCD and FABRIK stall; CCD as
#: the fallback), their iterations and tolerance (world units).
METHODS = ("dls", "ccd")
ITERATIONS = 64
TOLERANCE = 1e-3


def has_ik() -> bool:
    """Whether :mod:`bones.ik` is installed."""
    return importlib.util.find_spec("bones.ik") is not None


def ik_chain(skeleton: Skeleton, tip: int) -> tuple[int, ...]:
    """The bones an IK drag of `tip`'s tip turns, root first: up to MAX_CHAIN bones ending at
    `tip`, never a root (dragging empty space moves the whole puppet), and stopping at a bone
    with an absolute flag (it does not follow its parent, so it can only start a chain)."""
    chain = [tip]
    while len(chain) < MAX_CHAIN and not skeleton.flags[chain[-1]]:
        parent = int(skeleton.parents[chain[-1]])
        if parent < 0 or skeleton.parents[parent] < 0:
            break
        chain.append(parent)
    return tuple(reversed(chain))


def drag_tip(skeleton: Skeleton, pose: Pose, tip: int, target: np.ndarray
             ) -> tuple[Pose, float] | None:
    """The pose with bone `tip`'s tip moved toward world `target` (2,) by turning
    :func:`ik_chain` within the joint limits, and the distance left between that tip and the
    target; None when there is no IK package."""
    if not has_ik():
        return None
    from bones import ik

    chain = ik.Chain(skeleton, ik_chain(skeleton, tip)[0], tip)
    goal = np.asarray(target, dtype=np.float64)
    best: tuple[Pose, float] | None = None
    for method in METHODS:
        solved, result = chain.solve(pose, goal, method, max_iterations=ITERATIONS,
                                     tolerance=TOLERANCE)
        if best is None or result.error < best[1]:
            best = (solved, float(result.error))
        if result.reached:
            break
    return best
