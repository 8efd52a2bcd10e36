"""Forward kinematics: local poses to world matrices, head and tail points, and back."""

from __future__ import annotations

import sys
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from bones.math.transform import compose, decompose_linear
from bones.pose.pose import Pose
from bones.skeleton.skeleton import ABSOLUTE_ANGLE, ABSOLUTE_POSITION, Skeleton

#: At most this many bone-poses (poses × bones) run on the NumPy path of :func:`fk`, one
#: batched step per depth level, while Numba is not loaded: a handful of poses (a command
#: printing one pose) then never loads it (0.4 s). Larger work, or any work once Numba is
#: loaded (the kernel is then cheaper at every size), runs the Numba kernel.
NUMPY_MAX_BONE_POSES = 512


def _check(skeleton: Skeleton, pose: Pose) -> None:
    if pose.dim != skeleton.dim:
        raise ValueError(f"pose is {pose.dim}D but the skeleton is {skeleton.dim}D")
    if pose.n_bones != skeleton.n_bones:
        raise ValueError(f"pose has {pose.n_bones} bones, the skeleton {skeleton.n_bones}")


def _out_buffer(out: NDArray[np.float64] | None, shape: tuple[int, ...]) -> NDArray[np.float64]:
    if out is None:
        return np.empty(shape)
    if out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float64 array of shape {shape}")
    return out


def fk(skeleton: Skeleton, pose: Pose, out: NDArray[np.float64] | None = None
       ) -> NDArray[np.float64]:
    """World matrices of every bone, shape (..., J, D+1, D+1), for a pose of batch shape (...).

    The tutorial's rule, batched: a bone's origin is its parent's tip (parent's length along the
    parent's local +x axis) plus its own translation in the parent's frame, and its rotation and
    scale compose with the parent's. Flag 1 (absolute angle) makes the bone's rotation and scale
    its world ones; flag 2 (absolute position) makes its translation its world origin.

    out: optional float64 C-contiguous array of the result's shape to write into.
    Up to NUMPY_MAX_BONE_POSES bone-poses run in NumPy unless Numba is loaded already, more
    in a Numba kernel (threads chosen by :mod:`bones._threads`); both agree to 1e-12. For
    one character evaluated again and again, a prepared :class:`FK` skips the checks and
    keeps its buffers.
    """
    _check(skeleton, pose)
    dim, bones = skeleton.dim, skeleton.n_bones
    out = _out_buffer(out, (*pose.shape, bones, dim + 1, dim + 1))
    n = int(np.prod(pose.shape, dtype=np.int64))
    if n * bones <= NUMPY_MAX_BONE_POSES and "numba" not in sys.modules:
        out[...] = fk_numpy(skeleton, pose)
        return out
    args = _kernel_args(skeleton, pose, n)
    _pair(dim)(n * bones, *args, out.reshape(n, bones, dim + 1, dim + 1))
    return out


def _pair(dim: int) -> Any:
    from bones.pose import _kernels

    return _kernels.FK2D if dim == 2 else _kernels.FK3D


def _kernel_args(skeleton: Skeleton, pose: Pose, n: int) -> tuple[NDArray, ...]:
    """The kernel's inputs before `out`: rotation, translation, scale, length flattened to
    N poses, parents and flags, all C-contiguous."""
    dim, bones = skeleton.dim, skeleton.n_bones
    rot_shape = (n, bones) if dim == 2 else (n, bones, 4)
    f64 = np.float64
    return (np.ascontiguousarray(np.reshape(pose.rotation, rot_shape), dtype=f64),
            np.ascontiguousarray(np.reshape(pose.translation, (n, bones, dim)), dtype=f64),
            np.ascontiguousarray(np.reshape(pose.scale, (n, bones, dim)), dtype=f64),
            np.ascontiguousarray(np.reshape(pose.length, (n, bones)), dtype=f64),
            np.ascontiguousarray(skeleton.parents, dtype=np.int64),
            np.ascontiguousarray(skeleton.flags, dtype=np.int64))


def fk_numpy(skeleton: Skeleton, pose: Pose) -> NDArray[np.float64]:
    """:func:`fk` in NumPy, one batched matrix product per depth level: (..., J, D+1, D+1).

    Each bone's local matrix is built with its parent's length added to its translation
    (the parent's tip along the parent's +x axis), so a level is world[parents] @ local;
    the absolute-angle and absolute-position flags then put back the local linear part or
    translation where they are set.
    """
    _check(skeleton, pose)
    dim = skeleton.dim
    plan = _level_plan(skeleton)
    translation = pose.translation.copy()
    translation[..., plan.shifted, 0] += pose.length[..., plan.shift_from]
    local = compose(translation, pose.rotation, pose.scale)
    world = local.copy()                       # roots: world = local
    for level, parents, keep_angle, keep_position in plan.levels:
        w = world[..., parents, :, :] @ local[..., level, :, :]
        if keep_angle is not None:
            w[..., :dim, :dim] = np.where(keep_angle, local[..., level, :dim, :dim],
                                          w[..., :dim, :dim])
        if keep_position is not None:
            w[..., :dim, dim] = np.where(keep_position, pose.translation[..., level, :],
                                         w[..., :dim, dim])
        world[..., level, :, :] = w
    return world


class _Plan(NamedTuple):
    """What :func:`fk_numpy` needs of a skeleton: the bones whose translation starts at
    their parent's tip (and those parents), and per depth level below the roots the bones,
    their parents and masks of the flags set there (None where none is)."""

    shifted: NDArray[np.int64]
    shift_from: NDArray[np.int64]
    levels: tuple[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_] | None,
                        NDArray[np.bool_] | None], ...]


#: Plans of the skeletons seen last (a few; cleared when it grows past 64).
_PLANS: dict[int, tuple[Skeleton, _Plan]] = {}


def _level_plan(skeleton: Skeleton) -> _Plan:
    cached = _PLANS.get(id(skeleton))
    if cached is not None and cached[0] is skeleton:
        return cached[1]
    parents, flags = skeleton.parents, skeleton.flags
    shifted = np.flatnonzero((parents >= 0) & ~(flags & ABSOLUTE_POSITION).astype(bool))
    levels = []
    for level in skeleton.levels:
        p = parents[level]
        if p[0] < 0:
            continue
        angle = (flags[level] & ABSOLUTE_ANGLE).astype(bool)
        position = (flags[level] & ABSOLUTE_POSITION).astype(bool)
        levels.append((level, p, angle[:, None, None] if angle.any() else None,
                       position[:, None] if position.any() else None))
    plan = _Plan(shifted, parents[shifted], tuple(levels))
    if len(_PLANS) > 64:
        _PLANS.clear()
    _PLANS[id(skeleton)] = (skeleton, plan)
    return plan


class FK:
    """Forward kinematics prepared for one skeleton and one pose batch shape: the game-loop
    and editor case, one character (or a fixed crowd) evaluated every frame.

    ``fk = FK(skeleton)`` then ``world = fk(pose)`` returns world matrices (*shape, J, D+1,
    D+1) in a buffer the object keeps and overwrites on every call (pass ``out=`` for your
    own). A call checks only that the pose's arrays are the ones of the last call (then
    their flattened views are reused) or, for new arrays, their shape; it always runs the
    Numba kernel, serial for small work and on :mod:`bones._threads`' threads for large.
    """

    __slots__ = ("_args", "_arrays", "_kernel", "_out_flat", "_shapes", "_work", "out",
                 "shape", "skeleton")

    def __init__(self, skeleton: Skeleton, shape: tuple[int, ...] = ()) -> None:
        self.skeleton = skeleton
        self.shape = tuple(int(s) for s in shape)
        dim, bones = skeleton.dim, skeleton.n_bones
        n = int(np.prod(self.shape, dtype=np.int64))
        self.out = np.empty((*self.shape, bones, dim + 1, dim + 1))
        self._out_flat = self.out.reshape(n, bones, dim + 1, dim + 1)
        rot_tail = () if dim == 2 else (4,)
        self._shapes = ((*self.shape, bones, dim), (*self.shape, bones, *rot_tail),
                        (*self.shape, bones, dim), (*self.shape, bones))
        self._work = n * bones
        pair = _pair(dim)
        self._kernel = pair.serial if self._work < 2 * pair.min_per_thread else None
        self._arrays: tuple[Any, ...] = ()
        self._args: tuple[NDArray, ...] = ()

    def __call__(self, pose: Pose, out: NDArray[np.float64] | None = None
                 ) -> NDArray[np.float64]:
        """World matrices of `pose` (batch shape ``self.shape``), (*shape, J, D+1, D+1)."""
        arrays = (pose.translation, pose.rotation, pose.scale, pose.length)
        last = self._arrays
        if not (last and arrays[0] is last[0] and arrays[1] is last[1]
                and arrays[2] is last[2] and arrays[3] is last[3]):
            self._prepare(pose, arrays)
        if out is None:
            target = self._out_flat
            out = self.out
        else:
            target = _out_buffer(out, self.out.shape).reshape(self._out_flat.shape)
        if self._kernel is not None:
            self._kernel(*self._args, target)
        else:
            _pair(self.skeleton.dim)(self._work, *self._args, target)
        return out

    def _prepare(self, pose: Pose, arrays: tuple[Any, ...]) -> None:
        got = tuple(np.shape(a) for a in arrays)
        if got != self._shapes:
            raise ValueError(f"pose arrays (translation, rotation, scale, length) have shapes "
                             f"{got}; this FK was prepared for {self._shapes}")
        n = self._out_flat.shape[0]
        self._args = _kernel_args(self.skeleton, pose, n)
        # Views of the pose's own arrays can be reused while those arrays are the pose's;
        # copies (another dtype or layout) must be made again on the next call.
        shared = all(a.dtype == np.float64 and a.flags.c_contiguous for a in arrays)
        self._arrays = arrays if shared else ()


def heads(world: NDArray[np.float64]) -> NDArray[np.float64]:
    """World origins (heads) of bones from world matrices (..., J, D+1, D+1): (..., J, D)."""
    dim = world.shape[-1] - 1
    return world[..., :dim, dim]


def tails(world: NDArray[np.float64], length: NDArray[np.float64]) -> NDArray[np.float64]:
    """World tips of bones, shape (..., J, D): each head plus `length` (..., J) along its
    world +x axis (the matrix's first column, so the bone's scale applies)."""
    dim = world.shape[-1] - 1
    return world[..., :dim, dim] + world[..., :dim, 0] * np.asarray(length)[..., None]


def parent_frames(skeleton: Skeleton, world: NDArray[np.float64],
                  length: NDArray[np.float64]) -> NDArray[np.float64]:
    """For every bone, the frame its local transform is expressed in: its parent's world matrix
    moved to the parent's tip, or the identity for a root. Shape (..., J, D+1, D+1)."""
    dim = skeleton.dim
    parents = skeleton.parents
    has_parent = parents >= 0
    safe = np.where(has_parent, parents, 0)
    frames = world[..., safe, :, :].copy()
    tip = np.asarray(length)[..., safe]
    frames[..., :dim, dim] += frames[..., :dim, 0] * tip[..., None]
    frames[..., ~has_parent, :, :] = np.eye(dim + 1)
    return frames


def pose_from_world(skeleton: Skeleton, world: NDArray[np.float64],
                    length: NDArray[np.float64] | None = None) -> Pose:
    """The local pose whose :func:`fk` is `world` (..., J, D+1, D+1): the inverse of fk.

    length: bone lengths (..., J); the skeleton's rest lengths by default. World matrices
    must be rotation·scale without shear in each bone's local frame.
    """
    dim = skeleton.dim
    world = np.asarray(world, dtype=np.float64)
    if world.shape[-3:] != (skeleton.n_bones, dim + 1, dim + 1):
        raise ValueError(f"world must have shape (..., {skeleton.n_bones}, {dim + 1}, "
                         f"{dim + 1}), got {world.shape}")
    if length is None:
        length = np.broadcast_to(skeleton.rest_length, world.shape[:-2])
    length = np.asarray(length, dtype=np.float64)
    frame = parent_frames(skeleton, world, length)
    root = skeleton.parents < 0
    abs_angle = root | (skeleton.flags & ABSOLUTE_ANGLE).astype(bool)
    abs_pos = root | (skeleton.flags & ABSOLUTE_POSITION).astype(bool)
    inv_lin = np.linalg.inv(frame[..., :dim, :dim])
    lin = np.where(abs_angle[:, None, None], world[..., :dim, :dim],
                   inv_lin @ world[..., :dim, :dim])
    rel = np.einsum("...ij,...j->...i", inv_lin, world[..., :dim, dim] - frame[..., :dim, dim])
    trans = np.where(abs_pos[:, None], world[..., :dim, dim], rel)
    rotation, scale = decompose_linear(lin)
    return Pose(trans, rotation, scale, length)
