"""A chain of bones from a root bone down to a tip bone, solved toward targets.

The effector is the tip bone's tail (its head plus its length along its +x axis). Solvers turn
the chain's local rotations only (two-bone stretch also lengthens its two bones), so what hangs
from the chain follows, and the result is an ordinary :class:`bones.Pose`.
"""

from __future__ import annotations

import itertools
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones._threads import parallel_for, usable_cores
from bones.ik import _bundles as kb
from bones.math import quaternion
from bones.math.transform import sheared_linear
from bones.pose.fk import fk
from bones.pose.pose import Pose
from bones.skeleton.skeleton import INHERIT_ALL, LIMIT_BALL, LIMIT_HINGE, BoneKey, Skeleton

#: Solver names and their kernel codes.
METHODS: dict[str, int] = {"dls": kb.DLS, "fabrik": kb.FABRIK, "ccd": kb.CCD,
                           "two_bone": kb.TWO_BONE, "aim": kb.AIM}
#: Iterations of each method where ``max_iterations`` is not given.
DEFAULT_ITERATIONS: dict[str, int] = {"dls": 100, "fabrik": 20, "ccd": 20, "two_bone": 20,
                                      "aim": 1}
#: The keyword options of :meth:`Chain.solve`.
OPTIONS = ("tolerance", "max_iterations", "pole", "bend", "softness", "stretch", "aim_axis",
           "up", "up_axis")
#: Chains per thread of a batch split over threads (:func:`bones._threads.parallel_for`: a
#: batch below twice this runs on the calling thread).
_CHAINS_PER_THREAD = 128
_POOL: ThreadPoolExecutor | None = None
#: At most this many option sets are kept per chain.
_KEPT_SETTINGS = 64
#: Most solves of a chain with non-uniformly scaled bones (see :meth:`Chain._solve_uneven`).
_UNEVEN_ROUNDS = 12
_F64 = np.dtype(np.float64)
_F64_STRIDES = (8,)
#: Bone keys of a type that :func:`solve` looks up at once among the kept chains.
_KEY_TYPES = frozenset((str, int))
_X_AXIS = np.array([1.0, 0.0, 0.0])
_Y_AXIS = np.array([0.0, 1.0, 0.0])
_Z_AXIS = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class IKResult:
    """How a solve went, per chain of the batch (plain Python values for an unbatched solve).

    - ``method``: the solver that ran (the chain's default where none was asked for);
    - ``error``: distance from the effector to the target in skeleton units (for ``aim``, the
      angle in radians left between the aimed axis and the direction to the target);
    - ``reached``: error <= tolerance;
    - ``reachable``: the target lies within the chain's reach, between its inner radius and its
      full length from the chain's head (ignoring limits); False means the chain was stretched
      as straight toward it as its limits allow;
    - ``iterations``: solver iterations used (1 for the analytic solvers without refinement;
      fewer than asked where limits or reach stopped the error from shrinking);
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
    solved toward targets any number of times (it keeps the arrays every solve shares).

    ValueError where a bone is unknown, the tip is not `root` or below it, or a bone below the
    root has an absolute flag (it would not follow its parent).
    """

    def __init__(self, skeleton: Skeleton, root: BoneKey, tip: BoneKey) -> None:
        from bones.ik._kernels import solve_pose, solve_range  # compiled or loaded on first use

        self._kernel = solve_range
        self._single = solve_pose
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
        partial = [i for i in ids[1:] if skeleton.inherit[i] != INHERIT_ALL]
        if partial:
            raise ValueError(f"bone {skeleton.names[partial[0]]!r} has inherit "
                             f"{int(skeleton.inherit[partial[0]])}: inside an IK chain every "
                             f"bone below the root must inherit everything ({INHERIT_ALL})")
        #: The chain's joint limits, packed as the kernel takes them.
        self._limits = kb.pack_limits(*_limit_arrays(skeleton, self.ids))
        self.constrained = _constrained(skeleton, self.ids)
        #: The method :meth:`solve` uses where none is given: the analytic two-bone solver on
        #: two bones without limits, damped least squares (which keeps to limits) otherwise.
        self.default_method = "two_bone" if len(ids) == 2 and not self.constrained else "dls"
        self._hangs = skeleton.parents[r] >= 0
        dim = skeleton.dim
        self._none_d = np.zeros((1, dim))
        self._none_3 = np.zeros((1, 3))
        self._no_frame = np.zeros((0, 8))
        self._settings: dict[tuple, tuple] = {}
        #: The single-call lane (see :meth:`_solve_single`): per method asked for (None for the
        #: default), its name and kernel settings; the shapes of an unbatched pose's rotation,
        #: translation, scale and length; the last such arrays found fit for the kernel.
        self._lanes: dict[str | None, tuple[str, tuple, float]] = {}
        j = skeleton.n_bones
        self._single_shapes = ((j,) if dim == 2 else (j, 4), (j, dim), (j, dim), (j,))
        self._rotation_rows = (j, 1 if dim == 2 else 4)
        self._target_shape = (dim,)
        self._planar = dim == 2
        self._fit: tuple = ()

    def __len__(self) -> int:
        return len(self.ids)

    def __repr__(self) -> str:
        return f"Chain({self.names[0]!r} -> {self.names[-1]!r}, {len(self)} bones)"

    # ----------------------------------------------------------------- solving
    def solve(self, pose: Pose, target: ArrayLike, method: str | None = None,
              **options: Any) -> tuple[Pose, IKResult]:
        """Turn the chain so its effector reaches `target`; returns (new pose, result).

        pose: batch shape (...); target: world point (..., D), broadcast against the pose, so
        one call solves many characters toward many targets.
        method: ``dls`` (damped least squares, adaptive damping, within every limit), ``fabrik``,
        ``ccd``, ``two_bone`` (the first two bones, law of cosines; any further bones are
        carried rigidly) or ``aim`` (the root bone turns so the line from its head to the
        effector, or its local `aim_axis`, points at the target); by default
        :attr:`default_method`.
        options (keywords):
        tolerance (default 1e-4): distance (radians for aim) under which a target counts as
        reached; max_iterations (default :data:`DEFAULT_ITERATIONS`): iterations of the
        iterative solvers (and of the two-bone refinement where limits bend its answer); they
        stop sooner where the error stops shrinking (limits in the way, a target out of reach).
        pole (two_bone): world point (..., D) the middle joint bends toward; bend (two_bone,
        2D): sign (...) of the second bone's turn, +1 counter-clockwise; neither keeps the
        current bend. softness (two_bone): fraction 0..1 of the full reach over which the
        chain eases toward straight instead of snapping; stretch (two_bone): lengthen both
        bones where the target is beyond (soft) reach.
        aim_axis, up, up_axis (aim): the aimed local axis; in 3D, twist the bone so its local
        `up_axis` (default +y) leans toward world `up`.

        ValueError names what is wrong: an unknown method or option, a target or pose value
        that is not finite, a zero quaternion, a negative length, batch shapes that do not
        broadcast.

        One unbatched pose toward one point with no options (the game-loop and mouse-drag
        call) builds no arrays but the new pose's: see :meth:`_solve_single`.
        """
        shear = pose.given_shear
        if shear is not None:
            self._check_shear(shear)
        if not options and (method is None or type(method) is str):
            lane = self._lanes.get(method)
            if lane is None:
                lane = self._lane(method)
            if pose.translation.shape == self._single_shapes[1]:
                solved = self._solve_single(pose, target, lane)
                if solved is not None:
                    return solved
        name = self.default_method if method is None else method
        settings, plain, pole, up, bend = self._options(name, options)
        sk = self.skeleton
        dim = sk.dim
        trans = pose.translation
        if trans.shape[-2:] != (sk.n_bones, dim):
            raise ValueError(f"pose ({pose.dim}D, {pose.n_bones} bones) does not fit the "
                             f"skeleton ({dim}D, {sk.n_bones} bones)")
        target = np.asarray(target, dtype=np.float64)
        if target.shape[-1:] != (dim,):
            raise ValueError(f"target for the chain {self.names[0]!r} -> {self.names[-1]!r} "
                             f"must have shape (..., {dim}), got {target.shape}")
        pshape = trans.shape[:-2]
        tshape = target.shape[:-1]
        if pole is None and up is None and bend is None and (tshape == pshape or not tshape):
            batch = pshape
        else:
            batch = self._batch(pshape, target, pole, up, bend)
        if pshape != batch and _count(pshape) != 1:
            pose = pose.broadcast_to(batch)
            pshape = batch
        count = _count(batch)
        rot = pose.rotation
        tail = rot.shape[len(pshape):]
        out = (np.empty((count, sk.n_bones, 1 if dim == 2 else 4)), np.empty((count, 4)),
               np.empty((count, 3), np.int64))
        self._run(count, self._pose_arrays(pose, _count(pshape)),
                  self._goal(target, pole, up, bend, batch, count), plain, out)
        status = out[2]
        if status[0, 0] if count == 1 else status[:, 0].any():
            uneven = self._solve_uneven(pose, target, name, options) \
                if np.any(status[:, 0] == kb.BAD_SCALE) else None
            if uneven is not None:
                return uneven
            self._raise(status, pose, target, batch)
        stats = out[1]
        rotation = out[0][0] if batch == () and dim == 3 else out[0].reshape(*batch, *tail)
        if settings.stretch and name == "two_bone":
            solved = self._stretched(pose, batch, rotation, stats[:, 3])
        else:
            solved = _pose(_spread(pose.translation, pshape, batch), rotation,
                           _spread(pose.scale, pshape, batch), _spread(pose.length, pshape, batch))
        shear = pose.given_shear
        solved._shear = None if shear is None else _spread(shear, pshape, batch)
        return solved, _result(name, batch, stats, settings.tolerance)

    def _solve_uneven(self, pose: Pose, target: ArrayLike, method: str,
                      options: dict[str, Any]) -> tuple[Pose, IKResult] | None:
        """The solve of a chain whose bones have non-uniform positive scales (DragonBones and
        Spine rigs carry small ones, a few per cent at most); None where a scale is not finite
        and positive (the caller raises). The solvers run on the chain with each bone's scale
        made uniform at its x scale, which is exact for the tip bone (its effector lies on its
        x axis) and so for one-bone chains; below a non-uniformly scaled bone the frames are
        sheared, so the positional solvers are run again toward the target moved by what the
        true pose's effector missed, until the true effector is within the tolerance (at most
        :data:`_UNEVEN_ROUNDS` rounds). ``aim`` aims the uniform chain's effector."""
        ids = self.ids
        scale = pose.scale[..., ids, :]
        if not np.all(np.isfinite(scale) & (scale > 0)):
            return None
        even_scale = pose.scale.copy()
        even_scale[..., ids, :] = scale[..., :1]
        even = pose.replace(scale=even_scale)
        goal = np.asarray(target, dtype=np.float64)
        aimed = goal
        tolerance = options.get("tolerance", 1e-4)
        rounds = 1 if method == "aim" or len(ids) == 1 \
            or not np.any(np.ptp(scale[..., :-1, :], axis=-1)) else _UNEVEN_ROUNDS
        for _ in range(rounds):
            solved, result = self.solve(even, aimed, method, **options)
            solved = solved.replace(scale=np.broadcast_to(pose.scale, solved.scale.shape))
            if rounds == 1:
                return solved, result
            miss = goal - self.effector(solved)
            error = np.linalg.norm(miss, axis=-1)
            if np.all(error <= tolerance):
                break
            aimed = aimed + miss
        error = error if result.error.__class__ is np.ndarray else float(error)
        return solved, replace(result, error=error, reached=error <= tolerance)

    def effector(self, pose: Pose) -> NDArray[np.float64]:
        """(..., D): the world point of the chain's tip bone's tail in `pose`, from
        :func:`bones.fk`."""
        world = fk(self.skeleton, pose)[..., self.ids[-1], :, :]
        dim = self.skeleton.dim
        return world[..., :dim, dim] + world[..., :dim, 0] * pose.length[..., self.ids[-1],
                                                                          None]

    def _check_shear(self, shear: NDArray[np.float64]) -> None:
        """ValueError where a chain bone of the pose is sheared (the solvers turn unsheared
        bones)."""
        if np.any(shear[..., self.ids, :]):
            raise ValueError(f"the chain {self.names[0]!r} -> {self.names[-1]!r} has sheared "
                             "bones in the pose; IK solves bones without shear")

    def _lane(self, method: str | None) -> tuple[str, tuple, float]:
        """The single-call lane's (method name, kernel settings, tolerance) for `method` with no
        options; ValueError for an unknown method."""
        name = self.default_method if method is None else method
        settings, plain, _, _, _ = self._parsed(name, {})
        lane = (name, plain, settings.tolerance)
        if len(self._lanes) < _KEPT_SETTINGS:
            self._lanes[method] = lane
        return lane

    def _solve_single(self, pose: Pose, target: ArrayLike, lane: tuple[str, tuple, float]
                      ) -> tuple[Pose, IKResult] | None:
        """One unbatched pose toward one target with no options: the game-loop and mouse-drag
        case. The kernel reads views of the pose's own arrays, made once and kept while the
        pose's arrays are the same objects (as :class:`bones.pose.FK` does). None (the caller
        takes the general path) where the arrays are not C-contiguous float64 of the
        skeleton's shapes or the target is not one point."""
        arrays = (pose.rotation, pose.translation, pose.scale, pose.length)
        fit = self._fit
        if not (fit and arrays[0] is fit[0][0] and arrays[1] is fit[0][1]
                and arrays[2] is fit[0][2] and arrays[3] is fit[0][3]):
            fit = self._fit_arrays(arrays)
            if fit is None:
                return None
        if type(target) is not np.ndarray or target.dtype is not _F64 \
                or target.strides != _F64_STRIDES:
            target = np.ascontiguousarray(target, dtype=np.float64)
        if target.shape != self._target_shape:
            return None
        name, settings, tolerance = lane
        frame = _root_frame(self.skeleton, pose, self.ids[0], 1) if self._hangs \
            else self._no_frame
        rotation = np.empty(self._rotation_rows)
        views = fit[1]
        err, its, reachable, factor, code, bone, field = self._single(
            views[0], views[1], views[2], views[3], frame, target, self.ids, self._limits,
            settings, rotation)
        if code:
            uneven = self._solve_uneven(pose, target, name, {}) if code == kb.BAD_SCALE \
                else None
            if uneven is not None:
                return uneven
            self._raise(np.array([[code, bone, field]]), pose, target, ())
        solved = Pose.__new__(Pose)
        solved.translation = arrays[1].copy()
        solved.rotation = rotation.reshape(-1) if self._planar else rotation
        solved.scale = arrays[2].copy()
        solved.length = arrays[3].copy()
        shear = pose.given_shear
        solved._shear = None if shear is None else shear.copy()
        return solved, _one_result(name, err, its, reachable, factor, tolerance)

    def _fit_arrays(self, arrays: tuple[NDArray, ...]) -> tuple[tuple, tuple] | None:
        """(arrays, their views with a batch axis of 1 for the kernel), kept for the next
        call, where all four are C-contiguous float64 of an unbatched pose's shapes; else
        None."""
        if not all(type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous
                   and a.shape == s for a, s in zip(arrays, self._single_shapes, strict=True)):
            return None
        rows = self._rotation_rows
        fit = (arrays, (arrays[0].reshape(1, *rows), arrays[1][None], arrays[2][None],
                        arrays[3][None]))
        self._fit = fit
        return fit

    def _run(self, count: int, pose: tuple, goal: tuple, settings: tuple, out: tuple) -> None:
        """Run the kernel over chains 0..count-1, in one piece or in a slice per thread (as
        many as bones._threads allows: set_threads, BONES_THREADS, the free cores)."""
        global _POOL
        args = (pose, self.ids, self._limits, goal, settings, out)
        threads = 1 if count < 2 * _CHAINS_PER_THREAD else parallel_for(count, _CHAINS_PER_THREAD)
        if threads == 1:
            self._kernel(0, count, *args)
            return
        if _POOL is None:
            _POOL = ThreadPoolExecutor(usable_cores(), thread_name_prefix="bones-ik")
        edges = np.linspace(0, count, threads + 1).astype(np.int64)
        jobs = [_POOL.submit(self._kernel, int(a), int(b), *args)
                for a, b in itertools.pairwise(edges)]
        for job in jobs:
            job.result()

    # ----------------------------------------------------------------- options
    def _options(self, name: str, options: dict[str, Any]) -> tuple:
        """:meth:`_parsed`, kept for methods and options of plain values (the common case of
        one chain solved again and again with the same options)."""
        try:
            key = (name, *sorted(options.items()))
            cached = self._settings.get(key)
        except TypeError:  # an array among the options: parse it each time
            return self._parsed(name, options)
        if cached is None:
            cached = self._parsed(name, options)
            if len(self._settings) < _KEPT_SETTINGS:
                self._settings[key] = cached
        return cached

    def _parsed(self, name: str, options: dict[str, Any]) -> tuple:
        """(Settings, the same packed for the kernel, pole, up, bend) from a method name and
        solve's keyword options."""
        unknown = [k for k in options if k not in OPTIONS]
        if unknown:
            raise ValueError(f"unknown IK option {unknown[0]!r}; valid options: "
                             f"{', '.join(OPTIONS)}")
        code = METHODS.get(name) if isinstance(name, str) else None
        if code is None:
            raise ValueError(f"unknown IK method {name!r}; known: {', '.join(METHODS)}")
        dim = self.skeleton.dim
        tolerance = options.get("tolerance", 1e-4)
        max_iterations = options.get("max_iterations", DEFAULT_ITERATIONS[name])
        softness = options.get("softness", 0.0)
        _check_numbers(tolerance, max_iterations, softness)
        if name == "two_bone" and len(self) < 2:
            raise ValueError(f"two_bone needs a chain of at least 2 bones; {self.names[0]!r} "
                             "alone is one")
        pole = options.get("pole")
        bend = options.get("bend")
        up = options.get("up")
        if dim == 2 and up is not None:
            raise ValueError("up applies to 3D aims; a 2D bone has no twist")
        if dim == 3 and bend is not None:
            raise ValueError("bend is the 2D bend sign; give a 3D two-bone chain a pole")
        pole = None if pole is None else self._points(pole, "pole", dim)
        up = None if up is None else self._points(up, "up", 3)
        bend = None if bend is None else self._finite(bend, "bend")
        pole_mode = (kb.POLE_POINT if pole is not None else
                     kb.POLE_SIGN if bend is not None else kb.POLE_KEEP)
        aim_axis = options.get("aim_axis")
        settings = kb.Settings(
            code, float(tolerance), int(max_iterations), pole_mode, float(softness),
            bool(options.get("stretch", False)),
            _X_AXIS if aim_axis is None else _unit3(aim_axis, dim, "aim_axis"),
            aim_axis is not None, _unit3(options.get("up_axis", _Y_AXIS), 3, "up_axis"),
            up is not None, self.constrained)
        return settings, kb.pack_settings(settings), pole, up, bend

    def _finite(self, value: ArrayLike, what: str) -> NDArray[np.float64]:
        arr = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{what} for the chain {self.names[0]!r} -> {self.names[-1]!r} "
                             f"is not finite: {value!r}")
        return arr

    def _points(self, value: ArrayLike, what: str, dim: int) -> NDArray[np.float64]:
        """Finite points (..., dim)."""
        arr = self._finite(value, what)
        if arr.ndim < 1 or arr.shape[-1] != dim:
            raise ValueError(f"{what} for the chain {self.names[0]!r} -> {self.names[-1]!r} "
                             f"must have shape (..., {dim}), got {arr.shape}")
        return arr

    # ----------------------------------------------------------------- batch
    def _batch(self, pshape: tuple[int, ...], target: NDArray, pole: NDArray | None,
               up: NDArray | None, bend: NDArray | None) -> tuple[int, ...]:
        """The batch shape of a solve; ValueError naming the shapes that do not broadcast."""
        tshape = target.shape[:-1]
        if pole is None and up is None and bend is None:
            if tshape == pshape or tshape == ():
                return pshape
            if pshape == ():
                return tshape
        named = [("pose", pshape), ("target", tshape)]
        named += [(w, a.shape[:-1]) for w, a in (("pole", pole), ("up", up)) if a is not None]
        named += [("bend", bend.shape)] if bend is not None else []
        try:
            return np.broadcast_shapes(*(s for _, s in named))
        except ValueError:
            first = named[0]
            other = next(n for n in named[1:] if not _broadcasts(first[1], n[1]))
            raise ValueError(f"the {first[0]}'s batch shape {first[1]} and the {other[0]}'s "
                             f"batch shape {other[1]} do not broadcast") from None

    def _pose_arrays(self, pose: Pose, m: int) -> tuple:
        """The pose as the kernel's PoseArrays (a plain tuple), first axis m (1 or the batch's
        count)."""
        j = self.skeleton.n_bones
        dim = self.skeleton.dim
        frame = _root_frame(self.skeleton, pose, self.ids[0], m) if self._hangs \
            else self._no_frame
        rot = pose.rotation
        return (rot.reshape(m, j, 1 if dim == 2 else 4), pose.translation.reshape(m, j, dim),
                pose.scale.reshape(m, j, dim), pose.length.reshape(m, j), frame)

    def _goal(self, target: NDArray, pole: NDArray | None, up: NDArray | None,
              bend: NDArray | None, batch: tuple[int, ...], count: int) -> tuple:
        """The kernel's Goal (a plain tuple)."""
        dim = self.skeleton.dim
        if bend is not None:
            pole = np.zeros((*np.shape(bend), dim))
            pole[..., 0] = np.sign(bend)
        return (_rows(target, batch, count),
                self._none_d if pole is None else _rows(pole, batch, count),
                self._none_3 if up is None else _rows(up, batch, count))

    def _stretched(self, pose: Pose, batch: tuple[int, ...], rotation: NDArray,
                   factor: NDArray) -> Pose:
        """The solved pose with the two-bone stretch: both bones' lengths and the offsets of the
        bones after each times the factor."""
        pshape = pose.shape
        ids = self.ids
        length = _spread(pose.length, pshape, batch)
        trans = _spread(pose.translation, pshape, batch)
        f = factor.reshape(*batch, 1)
        length[..., ids[:2]] *= f
        trans[..., ids[1:3], :] *= f[..., None]
        return _pose(trans, rotation, _spread(pose.scale, pshape, batch), length)

    def _raise(self, status: NDArray, pose: Pose, target: NDArray, batch: tuple) -> None:
        """ValueError for the first chain of the batch the kernel could not solve."""
        i = int(np.flatnonzero(status[:, 0])[0])
        code, bone, field = (int(v) for v in status[i])
        where = (f" (chain {tuple(int(k) for k in np.unravel_index(i, batch))} of the batch)"
                 if batch else "")
        if code == kb.BAD_TARGET:
            value = np.broadcast_to(target, (*batch, target.shape[-1])).reshape(-1,
                                                                                  target.shape[-1])[i]
            raise ValueError(f"target {value.tolist()} for the chain {self.names[0]!r} -> "
                             f"{self.names[-1]!r} is not finite{where}")
        name = self.skeleton.names[bone]
        what = kb.FIELDS[field]
        arr = getattr(pose, what)
        arr = arr.reshape(-1, *arr.shape[len(pose.shape):])
        value = np.asarray(arr[i if len(arr) > 1 else 0][bone]).tolist()
        reason = {kb.NOT_FINITE: "is not finite",
                  kb.ZERO_ROTATION: "is a zero quaternion (no rotation)",
                  kb.NEGATIVE_LENGTH: "is negative",
                  kb.BAD_SCALE: "is not a uniform positive scale, which IK needs on the "
                                    "chain and its ancestors"}[code]
        raise ValueError(f"bone {name!r}: pose {what} {value} {reason}{where}")


# --------------------------------------------------------------------- module helpers
def _count(shape: tuple[int, ...]) -> int:
    n = 1
    for s in shape:
        n *= s
    return n


def _broadcasts(a: tuple[int, ...], b: tuple[int, ...]) -> bool:
    try:
        np.broadcast_shapes(a, b)
    except ValueError:
        return False
    return True


def _rows(values: NDArray, batch: tuple[int, ...], count: int) -> NDArray[np.float64]:
    """Per-chain values (..., K) as (1, K) where shared by the whole batch, else (count, K)."""
    k = values.shape[-1]
    if _count(values.shape[:-1]) == 1:
        return values.reshape(1, k)
    if values.shape[:-1] != batch:
        values = np.broadcast_to(values, (*batch, k))
    return values.reshape(count, k)


def _spread(values: NDArray, shape: tuple[int, ...], batch: tuple[int, ...]) -> NDArray:
    """A fresh copy of pose values of batch shape `shape` over `batch`."""
    if shape == batch:
        return values.copy()
    return np.array(np.broadcast_to(values, (*batch, *values.shape[len(shape):])))


def _pose(translation: NDArray, rotation: NDArray, scale: NDArray, length: NDArray) -> Pose:
    """A Pose of fresh C-contiguous float64 arrays of matching shapes, taken as they are."""
    pose = Pose.__new__(Pose)
    pose.translation = translation
    pose.rotation = rotation
    pose.scale = scale
    pose.length = length
    pose._shear = None
    return pose


def _root_frame(skeleton: Skeleton, pose: Pose, root: int, m: int) -> NDArray[np.float64]:
    """(m, 8): per pose, the world head of bone `root` and the world rotation (w, x, y, z) and
    uniform scale of the frame its local transform is expressed in: world_root · local_root⁻¹,
    the root's world matrix from :func:`bones.fk` (so every flag and inherit rule is the pose
    package's) with the root's whole local linear part (rotation, shear, scale) divided out.
    ValueError where that frame is not finite or not a rotation times a uniform positive
    scale."""
    dim = skeleton.dim
    j = skeleton.n_bones
    world = fk(skeleton, pose)[..., root, :, :].reshape(m, dim + 1, dim + 1)
    rot = pose.rotation.reshape(m, j, -1)[:, root]
    scale = pose.scale.reshape(m, j, dim)[:, root]
    frame = np.zeros((m, 8))
    with np.errstate(all="ignore"):
        if dim == 2:
            shear = pose.given_shear
            shear = np.zeros((m, 2)) if shear is None else shear.reshape(m, j, 2)[:, root]
            local = sheared_linear(rot[:, 0], shear, scale)
            det = local[:, 0, 0] * local[:, 1, 1] - local[:, 0, 1] * local[:, 1, 0]
            inverse = np.stack([np.stack([local[:, 1, 1], -local[:, 0, 1]], axis=-1),
                                np.stack([-local[:, 1, 0], local[:, 0, 0]], axis=-1)],
                               axis=-2) / det[:, None, None]
            base = world[:, :2, :2] @ inverse
            frame[:, :2] = world[:, :2, 2]
            half = 0.5 * np.arctan2(base[:, 1, 0], base[:, 0, 0])
            frame[:, 3], frame[:, 6] = np.cos(half), np.sin(half)
            c = np.hypot(base[:, 0, 0], base[:, 1, 0])
            even = (np.abs(base[:, 1, 1] - base[:, 0, 0]) <= 1e-9 * c) \
                & (np.abs(base[:, 0, 1] + base[:, 1, 0]) <= 1e-9 * c)
            frame[:, 7] = c
        else:
            frame[:, :3] = world[:, :3, 3]
            q0 = rot / np.linalg.norm(rot, axis=-1, keepdims=True)
            base = (world[:, :3, :3] / scale[:, None, :]) \
                @ np.swapaxes(quaternion.to_matrix(q0), -1, -2)
            c = np.linalg.norm(base[:, :, 0], axis=-1)
            unit = base / c[:, None, None]
            gram = np.swapaxes(unit, -1, -2) @ unit
            even = np.all(np.abs(gram - np.eye(3)) <= 1e-9, axis=(-2, -1)) \
                & (np.linalg.det(unit) > 0)
            frame[:, 3:7] = quaternion.from_matrix(np.where(even[:, None, None], unit,
                                                            np.eye(3)))
            frame[:, 7] = c
    bad = ~(even & np.all(np.isfinite(frame), axis=-1) & (frame[:, 7] > 0))
    if np.any(bad):
        path = skeleton.ancestors(root)
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"the chain's root {skeleton.names[root]!r} hangs from bones "
                         f"{[skeleton.names[b] for b in reversed(path)]} whose pose (chain {i} "
                         "of the batch) is not finite or not a uniform positive scale")
    return frame


def _check_numbers(tolerance: Any, max_iterations: Any, softness: Any) -> None:
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be a positive number, got {tolerance}")
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise ValueError(f"max_iterations must be a whole number >= 1, got {max_iterations}")
    if not 0.0 <= softness < 1.0:
        raise ValueError(f"softness must be within [0, 1), got {softness}")


def _unit3(v: ArrayLike, dim: int, what: str) -> NDArray[np.float64]:
    arr = np.asarray(v, dtype=np.float64).reshape(-1)
    if arr.shape != (dim,) or not np.all(np.isfinite(arr)) or np.linalg.norm(arr) == 0:
        raise ValueError(f"{what} must be a finite non-zero {dim}-vector, got {v!r}")
    out = np.zeros(3)
    out[:dim] = arr / np.linalg.norm(arr)
    return out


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


def _constrained(skeleton: Skeleton, ids: NDArray[np.int64]) -> bool:
    """Whether any limit of the chain can hold a bone back (2D bones are free unless their
    angle range is narrower than a full turn)."""
    if skeleton.dim == 2:
        return bool(np.any(skeleton.max_angle[ids] - skeleton.min_angle[ids] < 2.0 * np.pi))
    kind = skeleton.limit_kind[ids]
    return bool(np.any((kind == LIMIT_HINGE) | (kind == LIMIT_BALL)))


def _one_result(method: str, err: float, its: float, reachable: float, factor: float,
                tolerance: float) -> IKResult:
    """The IKResult of one chain from the kernel's stats. The frozen dataclass's own __init__
    sets each field through object.__setattr__, the larger part of a one-chain solve's
    bookkeeping: its fields are filled at once."""
    result = object.__new__(IKResult)
    result.__dict__.update(method=method, error=err, reached=err <= tolerance,
                           reachable=reachable > 0.5, iterations=int(its), stretch=factor)
    return result


def _result(method: str, batch: tuple[int, ...], stats: NDArray, tolerance: float
            ) -> IKResult:
    if batch == ():
        return _one_result(method, *stats[0].tolist(), tolerance)
    err = stats[:, 0].reshape(batch)
    return IKResult(method, err, err <= tolerance, stats[:, 2].reshape(batch) > 0.5,
                    stats[:, 1].astype(np.int64).reshape(batch), stats[:, 3].reshape(batch))


def solve(skeleton: Skeleton, pose: Pose, root: BoneKey, tip: BoneKey, target: ArrayLike,
          method: str | None = None, **options: Any) -> tuple[Pose, IKResult]:
    """Solve the chain `root` .. `tip` (names or ids) of `pose` toward `target` (..., D).

    The one-call entry point (e.g. dragging a tip with the mouse); method and options as
    :meth:`Chain.solve`. Returns (new pose, :class:`IKResult`). The prepared :class:`Chain` is
    kept with the (immutable) skeleton, so calling this again for the same chain costs what
    ``Chain.solve`` does.
    """
    chains = skeleton.__dict__.get("_ik_chains")
    chain = chains.get((root, tip)) if chains is not None and type(root) in _KEY_TYPES \
        and type(tip) in _KEY_TYPES else None
    if chain is None:
        chain = prepared_chain(skeleton, root, tip)
    return chain.solve(pose, target, method, **options)


def prepared_chain(skeleton: Skeleton, root: BoneKey, tip: BoneKey) -> Chain:
    """The skeleton's prepared chain root .. tip, made on first use and kept with the
    skeleton (whose arrays are read-only, so the chain's copies of its limits stay true)."""
    if not (isinstance(root, (str, int, np.integer)) and isinstance(tip, (str, int, np.integer))):
        return Chain(skeleton, root, tip)
    chains = skeleton.__dict__.setdefault("_ik_chains", {})
    chain = chains.get((root, tip))
    if chain is None:
        chain = chains[(root, tip)] = Chain(skeleton, root, tip)
    return chain
