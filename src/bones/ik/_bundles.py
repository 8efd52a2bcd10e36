"""The named bundles of arrays and values that pass between :mod:`bones.ik.chain` and the IK
kernels, and the kernels' codes (plain Python, so the chain can build them before Numba loads).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Joint limit kinds, as :data:`bones.skeleton.LIMIT_NONE` ...
NONE, HINGE, BALL = 0, 1, 2
#: Solver codes.
CCD, FABRIK, TWO_BONE, AIM, DLS = range(5)
#: Pole modes of the two-bone solver: keep the current bend plane, bend toward a world point,
#: or (2D) bend to the side given by the sign in pole[0] (+1: the second bone turns
#: counter-clockwise from the first).
POLE_KEEP, POLE_POINT, POLE_SIGN = range(3)
#: Status codes a kernel writes per chain (``status[i, 0]``), with the bone (``status[i, 1]``)
#: and the pose field (``status[i, 2]``: :data:`FIELDS`) where one is at fault.
OK, BAD_TARGET, NOT_FINITE, ZERO_ROTATION, NEGATIVE_LENGTH, BAD_SCALE = range(6)
FIELDS = ("translation", "rotation", "scale", "length")
#: An iterative solver stops early where its best error shrank by less than STALL_RELATIVE of
#: itself over the last STALL_WINDOW iterations: limits or an unreachable target block it.
#: FABRIK and CCD check from STALL_FROM iterations on (their progress comes in bursts); DLS
#: restarts from another start instead (see :mod:`bones.ik._dls`).
STALL_WINDOW = 8
STALL_RELATIVE = 1e-3
STALL_FROM = 32


class PoseArrays(NamedTuple):
    """The pose being solved, every array's first axis of size 1 (shared) or N (per chain).

    rotation (M, J, 1) 2D angles or (M, J, 4) quaternions; translation and scale (M, J, D);
    length (M, J); frame (F, 8): per chain, the world head of the chain's root, the world
    rotation (w, x, y, z) and uniform scale of the frame its local transform is expressed in;
    F = 0 where the root is a skeleton root (its head is its translation, its frame the
    identity).
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: np.ndarray
    length: np.ndarray
    frame: np.ndarray


class Goal(NamedTuple):
    """Where each chain goes: target (M, D) world points; pole (M, D) world points the two-bone
    middle joint bends toward, or (2D) the bend sign in pole[:, 0]; up (M, 3) world up vectors
    of a 3D aim. First axes 1 or N, as in :class:`PoseArrays`."""

    target: np.ndarray
    pole: np.ndarray
    up: np.ndarray


class Settings(NamedTuple):
    """The solve's options, one value for the whole batch."""

    method: int
    tolerance: float
    max_iterations: int
    pole_mode: int
    softness: float
    stretch: bool
    aim_axis: np.ndarray  #: (3,) the aimed local axis, when has_axis
    has_axis: bool
    up_axis: np.ndarray   #: (3,) the local axis that leans toward up, when has_up
    has_up: bool
    constrained: bool     #: whether any limit of the chain can hold a bone back


#: Columns of a packed :class:`Limits` row and positions in a packed :class:`Settings`: one
#: float64 array each crosses into Numba far faster than a tuple of arrays and values.
LIMIT_COLUMNS = 11
SETTINGS_SIZE = 15


def pack_settings(settings: Settings) -> np.ndarray:
    """The settings as one float64 array (SETTINGS_SIZE,), in field order (aim_axis and
    up_axis three entries each, flags 0/1; max_iterations at most 2**53, where every whole
    number is a float)."""
    s = settings
    return np.array([s.method, s.tolerance, min(s.max_iterations, 2**53), s.pole_mode,
                     s.softness,
                     s.stretch, *s.aim_axis, s.has_axis, *s.up_axis, s.has_up, s.constrained],
                    dtype=np.float64)


def pack_limits(kind: np.ndarray, axis: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                swing: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """The limits of a chain's n bones as one float64 array (n, LIMIT_COLUMNS): kind, axis
    (3), lo, hi, swing, rest (4)."""
    return np.ascontiguousarray(np.column_stack([kind, axis, lo, hi, swing, rest]),
                                dtype=np.float64)


class Output(NamedTuple):
    """What a kernel writes per chain i of N: rotation (N, J, R): the pose's rotations with the
    chain's solved (2D: angles in their limits; 3D: sign-aligned with the input); stats (N, 4):
    error, iterations, reachable (0/1), two-bone stretch factor; status (N, 3): code, bone id,
    field (see :data:`OK` ...)."""

    rotation: np.ndarray
    stats: np.ndarray
    status: np.ndarray


class Limits(NamedTuple):
    """The joint limits of a chain's n bones, root first (see :class:`bones.Skeleton`): inside
    the kernels, views of the columns of :func:`pack_limits`."""

    kind: np.ndarray   #: (n,) NONE, HINGE or BALL (as floats)
    axis: np.ndarray   #: (n, 3) unit hinge / twist axis in the bone's rest frame
    lo: np.ndarray     #: (n,) radians: least hinge angle or twist
    hi: np.ndarray     #: (n,) radians: greatest hinge angle or twist
    swing: np.ndarray  #: (n,) radians: the ball's swing cone half angle
    rest: np.ndarray   #: (n, 4) unit rest rotations the limits are measured from
