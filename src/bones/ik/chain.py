"""A chain of bones from a root bone down to a tip bone, solved toward targets.

The effector is the tip bone's tail (its head plus its length along its +x axis). Solvers turn
the chain's local rotations only (two-bone stretch also lengthens its two bones), so what hangs
from the chain follows, and the result is an ordinary :class:`bones.Pose`.
"""

from __future__ import annotations

import itertools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.ik import _kernels
from bones.math import quaternion
from bones.math.rotation2d import wrap_angle
from bones.pose.pose import Pose
from bones.skeleton.skeleton import LIMIT_HINGE, BoneKey, Skeleton

#: Solver names and their kernel codes.
METHODS: dict[str, int] = {"ccd": _kernels.CCD, "fabrik": _kernels.FABRIK,
                           "two_bone": _kernels.TWO_BONE, "aim": _kernels.AIM}

#: Batches at least this large are split over threads, one per CPU core.
_PARALLEL_FROM = 256
_THREADS = max(1, os.cpu_count() or 1)
_POOL: ThreadPoolExecutor | None = None
_X_AXIS = np.array([1.0, 0.0, 0.0])
_Z_AXIS = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class IKResult:
    """How a solve went, per chain of the batch (plain Python values for an unbatched solve).

    - ``error``: distance from the effector to the target in skeleton units (for ``aim``, the
      angle in radians left between the aimed axis and the direction to the target);
    - ``reached``: error <= tolerance;
    - ``reachable``: the target lies within the chain's reach, between its inner radius and its
      full length from the chain's head (ignoring limits); False means the chain was stretched
      as straight toward it as its limits allow;
    - ``iterations``: solver iterations used (1 for the analytic solvers without refinement);
    - ``stretch``: the two-bone length factor (1 where nothing stretched).
    """

    method: str
    error: float | NDArray[np.float64]
    reached: bool | NDArray[np.bool_]
    reachable: bool | NDArray[np.bool_]
    iterations: int | NDArray[np.int64]
    stretch: float | NDArray[np.float64]

    @property
    def all_reached(self) -> bool:
        """Whether every chain of the batch reached its target."""
        return bool(np.all(self.reached))


def bone_id(skeleton: Skeleton, key: BoneKey, what: str = "bone") -> int:
    """The id of a bone by name or id; ValueError naming it where the skeleton has none."""
    try:
        return skeleton.index(key)
    except KeyError:
        raise ValueError(f"{what} {key!r}: no such bone in the skeleton") from None


class Chain:
    """The bones from `root` down to `tip` (names or ids), with their joint limits, ready to be
    solved toward targets any number of times.

    ValueError where a bone is unknown, the tip is not `root` or below it, or a bone below the
    root has an absolute flag (it would not follow its parent).
    """

    def __init__(self, skeleton: Skeleton, root: BoneKey, tip: BoneKey) -> None:
        r = bone_id(skeleton, root, "chain root")
        t = bone_id(skeleton, tip, "chain tip")
        ids = skeleton.chain(r, t)
        self.skeleton = skeleton
        self.ids = np.array(ids, dtype=np.int64)
        self.names = tuple(skeleton.names[i] for i in ids)
        absolute = [i for i in ids[1:] if skeleton.flags[i]]
        if absolute:
            raise ValueError(f"bone {skeleton.names[absolute[0]]!r} has absolute flags "
                             f"{int(skeleton.flags[absolute[0]])}: inside an IK chain every "
                             "bone below the root must follow its parent")
        self._limits = _limit_arrays(skeleton, self.ids)
        self._path = np.array([*reversed(skeleton.ancestors(r)), *ids], dtype=np.int64)
        self._path_flags = np.ascontiguousarray(skeleton.flags[self._path])

    def __len__(self) -> int:
        return len(self.ids)

    def __repr__(self) -> str:
        return f"Chain({self.names[0]!r} -> {self.names[-1]!r}, {len(self)} bones)"

    # ----------------------------------------------------------------- solving
    def solve(
        self,
        pose: Pose,
        target: ArrayLike,
        method: str = "fabrik",
        *,
        tolerance: float = 1e-4,
        max_iterations: int = 20,
        pole: ArrayLike | None = None,
        bend: ArrayLike | None = None,
        softness: float = 0.0,
        stretch: bool = False,
        aim_axis: ArrayLike | None = None,
        up: ArrayLike | None = None,
        up_axis: ArrayLike = (0.0, 1.0, 0.0),
    ) -> tuple[Pose, IKResult]:
        """Turn the chain so its effector reaches `target`; returns (new pose, result).

        pose: batch shape (...); target: world point (..., D), broadcast against the pose, so
        one call solves many characters toward many targets.
        method: ``fabrik``, ``ccd``, ``two_bone`` (the first two bones, law of cosines; any
        further bones are carried rigidly) or ``aim`` (the root bone turns so the line from its
        head to the effector, or its local `aim_axis`, points at the target).
        tolerance: distance (radians for aim) under which a target counts as reached;
        max_iterations: iterations of the iterative solvers (and of the two-bone refinement
        where limits bend its answer).
        pole (two_bone): world point (..., D) the middle joint bends toward; bend (two_bone,
        2D): sign (...) of the second bone's turn, +1 counter-clockwise; neither keeps the
        current bend. softness (two_bone): fraction 0..1 of the full reach over which the
        chain eases toward straight instead of snapping; stretch (two_bone): lengthen both
        bones where the target is beyond (soft) reach.
        up, up_axis (aim, 3D): twist the bone so its local `up_axis` leans toward world `up`.
        """
        code = _method_code(method)
        self._check_options(code, tolerance, max_iterations, softness)
        sk = self.skeleton
        dim = sk.dim
        if pose.dim != dim or pose.n_bones != sk.n_bones:
            raise ValueError(f"pose ({pose.dim}D, {pose.n_bones} bones) does not fit the "
                             f"skeleton ({dim}D, {sk.n_bones} bones)")
        target = self._points(target, "target")
        pole_arr = None if pole is None else self._points(pole, "pole")
        bend_arr = None if bend is None else self._finite(bend, "bend")
        up_arr = None if up is None else self._points(up, "up", 3)
        if dim == 2 and up is not None:
            raise ValueError("up applies to 3D aims; a 2D bone has no twist")
        if dim == 3 and bend is not None:
            raise ValueError("bend is the 2D bend sign; give a 3D two-bone chain a pole")
        shapes = [pose.shape, target.shape[:-1]]
        shapes += [a.shape[:-1] for a in (pole_arr, up_arr) if a is not None]
        shapes += [bend_arr.shape] if bend_arr is not None else []
        batch = np.broadcast_shapes(*shapes)
        if pose.shape != batch:
            pose = pose.broadcast_to(batch)
        count = int(np.prod(batch, dtype=np.int64))
        quat, trans, scale, length = self._flat_arrays(pose, count)
        pole_mode, pole_pts = _kernels.POLE_KEEP, np.zeros((count, 3))
        if pole_arr is not None:
            pole_mode, pole_pts = _kernels.POLE_POINT, _flat3(pole_arr, batch, count)
        elif bend_arr is not None:
            pole_mode = _kernels.POLE_SIGN
            pole_pts[:, 0] = np.sign(np.broadcast_to(bend_arr, batch).reshape(count))
        up_pts = np.zeros((count, 3)) if up_arr is None else _flat3(up_arr, batch, count)
        axis_vec = _X_AXIS if aim_axis is None else _unit3(aim_axis, dim, "aim_axis")
        up_local = _unit3(up_axis, 3, "up_axis")
        q = np.empty((count, len(self), 4))
        err = np.empty(count)
        its = np.empty(count, dtype=np.int64)
        reachable = np.empty(count, dtype=np.bool_)
        factor = np.empty(count)
        bad = np.empty(count, dtype=np.int64)
        args = (code, quat, trans, scale, length, self._path, self._path_flags, dim,
                _flat3(target, batch, count), pole_pts, pole_mode, float(softness),
                bool(stretch), axis_vec, aim_axis is not None, up_pts,
                up_local, up_arr is not None, *self._limits,
                float(tolerance), int(max_iterations), q, err, its, reachable, factor, bad)
        _run_threaded(count, args)
        if np.any(bad >= 0):
            name = sk.names[self._path[int(bad[bad >= 0][0])]]
            raise ValueError(f"bone {name!r}: IK needs a uniform positive scale on the chain "
                             "and its ancestors")
        solved = self._write_back(pose, batch, q, factor if stretch else None)
        return solved, _result(method, batch, err, tolerance, reachable, its, factor)

    # ----------------------------------------------------------------- helpers
    def _check_options(self, code: int, tolerance: float, max_iterations: int,
                       softness: float) -> None:
        if not (np.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be a positive number, got {tolerance}")
        if int(max_iterations) != max_iterations or max_iterations < 1:
            raise ValueError(f"max_iterations must be a whole number >= 1, got "
                             f"{max_iterations}")
        if not 0.0 <= softness < 1.0:
            raise ValueError(f"softness must be within [0, 1), got {softness}")
        if code == _kernels.TWO_BONE and len(self) < 2:
            raise ValueError(f"two_bone needs a chain of at least 2 bones; {self.names[0]!r} "
                             "alone is one")

    def _finite(self, value: ArrayLike, what: str) -> NDArray[np.float64]:
        arr = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{what} for the chain {self.names[0]!r} -> {self.names[-1]!r} "
                             f"is not finite: {value!r}")
        return arr

    def _points(self, value: ArrayLike, what: str, dim: int | None = None
                ) -> NDArray[np.float64]:
        """Finite points (..., dim), dim being the skeleton's unless given."""
        arr = self._finite(value, what)
        dim = self.skeleton.dim if dim is None else dim
        if arr.ndim < 1 or arr.shape[-1] != dim:
            raise ValueError(f"{what} for the chain {self.names[0]!r} -> {self.names[-1]!r} "
                             f"must have shape (..., {dim}), got {arr.shape}")
        return arr

    def _flat_arrays(self, pose: Pose, count: int) -> tuple[NDArray, ...]:
        """The pose as kernel arrays: quat (N, J, 4), translation and scale (N, J, 3), length
        (N, J); a 2D pose as turns about +z in the plane z = 0."""
        j, dim = pose.n_bones, pose.dim
        length = np.ascontiguousarray(pose.length.reshape(count, j))
        if dim == 3:
            return (np.ascontiguousarray(pose.rotation.reshape(count, j, 4)),
                    np.ascontiguousarray(pose.translation.reshape(count, j, 3)),
                    np.ascontiguousarray(pose.scale.reshape(count, j, 3)), length)
        trans = np.zeros((count, j, 3))
        trans[..., :2] = pose.translation.reshape(count, j, 2)
        scale = np.ones((count, j, 3))
        scale[..., :2] = pose.scale.reshape(count, j, 2)
        return (quaternion.from_axis_angle(_Z_AXIS, pose.rotation.reshape(count, j)), trans,
                scale, length)

    def _write_back(self, pose: Pose, batch: tuple[int, ...], q: NDArray,
                    factor: NDArray | None) -> Pose:
        """`pose` with the chain's solved local rotations (and stretched lengths)."""
        sk, ids = self.skeleton, self.ids
        rotation = pose.rotation.copy()
        q = q.reshape(*batch, len(ids), 4)
        if sk.dim == 3:
            rotation[..., ids, :] = q
        else:
            solved = 2.0 * np.arctan2(q[..., 3], q[..., 0])
            rotation[..., ids] = _angle_in_limits(solved, pose.rotation[..., ids],
                                                  sk.min_angle[ids], sk.max_angle[ids])
        if factor is None:
            return Pose(pose.translation, rotation, pose.scale, pose.length)
        f = factor.reshape(*batch, 1)
        length, trans = pose.length.copy(), pose.translation.copy()
        length[..., ids[:2]] *= f
        trans[..., ids[1:3], :] *= f[..., None]
        return Pose(trans, rotation, pose.scale, length)


# --------------------------------------------------------------------- module helpers
def _method_code(method: str) -> int:
    try:
        return METHODS[method]
    except KeyError:
        raise ValueError(f"unknown IK method {method!r}; known: {', '.join(METHODS)}") from None


def _run_threaded(count: int, args: tuple) -> None:
    """Run the kernel over chains 0..count-1, in one piece or in a slice per core."""
    global _POOL
    if count < _PARALLEL_FROM or _THREADS == 1:
        _kernels.solve_range(0, count, *args)
        return
    if _POOL is None:
        _POOL = ThreadPoolExecutor(_THREADS, thread_name_prefix="bones-ik")
    edges = np.linspace(0, count, _THREADS + 1).astype(np.int64)
    jobs = [_POOL.submit(_kernels.solve_range, int(a), int(b), *args)
            for a, b in itertools.pairwise(edges)]
    for job in jobs:
        job.result()


def _flat3(points: NDArray, batch: tuple[int, ...], count: int) -> NDArray[np.float64]:
    """Points (..., D) broadcast over `batch` as a fresh (N, 3) array, z = 0 for D = 2."""
    out = np.zeros((count, 3))
    dim = points.shape[-1]
    out[:, :dim] = np.broadcast_to(points, (*batch, dim)).reshape(count, dim)
    return out


def _unit3(v: ArrayLike, dim: int, what: str) -> NDArray[np.float64]:
    arr = np.asarray(v, dtype=np.float64).reshape(-1)
    if arr.shape != (dim,) or not np.all(np.isfinite(arr)) or np.linalg.norm(arr) == 0:
        raise ValueError(f"{what} must be a finite non-zero {dim}-vector, got {v!r}")
    out = np.zeros(3)
    out[:dim] = arr / np.linalg.norm(arr)
    return out


def _angle_in_limits(solved: NDArray, previous: NDArray, lo: NDArray, hi: NDArray
                     ) -> NDArray[np.float64]:
    """2D angles equal to `solved` modulo a full turn: the turn nearest `previous`, moved by
    whole turns into [lo, hi] where that holds the angle; an angle no turn brings into
    [lo, hi] (a rounding error outside a limit) goes to the limit nearest around the circle."""
    two_pi = 2.0 * np.pi
    angle = previous + wrap_angle(solved - previous)
    above = np.isfinite(hi) & (angle > hi)
    angle = np.where(above, angle - two_pi * np.ceil((angle - hi) / two_pi), angle)
    below = np.isfinite(lo) & (angle < lo)
    angle = np.where(below, angle + two_pi * np.ceil((lo - angle) / two_pi), angle)
    # Still above hi means in the gap (hi, lo + 2π): lo is (lo + 2π - angle) away, one turn on.
    gap = angle > hi
    return np.where(gap, np.where(angle - hi <= lo + two_pi - angle, hi, lo), angle)


def _limit_arrays(skeleton: Skeleton, ids: NDArray[np.int64]) -> tuple[NDArray, ...]:
    """Kernel limit arrays of the chain: kind (n,), axis (n, 3), lo, hi, swing (n,),
    rest (n, 4). 2D bones are hinges about +z on their absolute local angle."""
    n = len(ids)
    if skeleton.dim == 2:
        kind = np.full(n, LIMIT_HINGE, dtype=np.int64)
        axis = np.tile(_Z_AXIS, (n, 1))
        lo, hi = skeleton.min_angle[ids].copy(), skeleton.max_angle[ids].copy()
        swing = np.full(n, np.pi)
        rest = quaternion.identity((n,))
    else:
        kind = skeleton.limit_kind[ids].astype(np.int64)
        axis = skeleton.limit_axis[ids].copy()
        lo, hi = skeleton.limit_min[ids].copy(), skeleton.limit_max[ids].copy()
        swing = skeleton.limit_swing[ids].copy()
        rest = quaternion.normalize(skeleton.rest_rotation[ids])
    return kind, axis, lo, hi, swing, np.ascontiguousarray(rest)


def _result(method: str, batch: tuple[int, ...], err: NDArray, tolerance: float,
            reachable: NDArray, its: NDArray, factor: NDArray) -> IKResult:
    if batch == ():
        return IKResult(method, float(err[0]), bool(err[0] <= tolerance), bool(reachable[0]),
                        int(its[0]), float(factor[0]))
    return IKResult(method, err.reshape(batch), (err <= tolerance).reshape(batch),
                    reachable.reshape(batch), its.reshape(batch), factor.reshape(batch))


def solve(skeleton: Skeleton, pose: Pose, root: BoneKey, tip: BoneKey, target: ArrayLike,
          method: str = "fabrik", **options) -> tuple[Pose, IKResult]:
    """Solve the chain `root` .. `tip` (names or ids) of `pose` toward `target` (..., D).

    The one-call entry point (e.g. dragging a tip with the mouse); options as
    :meth:`Chain.solve`. Returns (new pose, :class:`IKResult`). To solve one chain many times,
    make a :class:`Chain` once and call its ``solve``.
    """
    return Chain(skeleton, root, tip).solve(pose, target, method, **options)
