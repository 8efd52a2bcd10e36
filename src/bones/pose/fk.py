"""Forward kinematics: local poses to world matrices, head and tail points, and back."""

from __future__ import annotations

import sys
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from bones.math.rotation2d import angle_matrix
from bones.math.transform import compose, decompose_linear, decompose_sheared, sheared_linear
from bones.pose.pose import Pose
from bones.skeleton.skeleton import (
    INHERIT_REFLECTION,
    INHERIT_ROTATION,
    INHERIT_SCALE,
    INHERIT_TRANSLATION,
    Skeleton,
)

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

    2D inherit modes. A bone's local linear part, from its angle r, shear (shx, shy) and
    scale (sx, sy), is ``A = [[sx cos(r+shx), -sy sin(r+shy)], [sx sin(r+shx), sy cos(r+shy)]]``
    (:func:`bones.math.transform.sheared_linear`). For a bone with a parent of world linear
    part P (2x2) and world origin o, let tip = o + P·(parent length, 0),
    ρ = atan2(P[1,0], P[0,0]) (the direction of the parent's x axis), R(a) the rotation by a,
    M = R(ρ)·diag(1, -1)·R(-ρ) (the mirror across the line of the parent's x axis), and
    ``A⁻`` the bone's A with its angle negated (r → -r, shear and scale kept). The bits of
    ``skeleton.inherit`` give the world origin and linear part W:

    - ``INHERIT_TRANSLATION`` (1): origin = tip + P·t; without it origin = t (a world point).
    - rotation 2, scale 4, reflection 8, by the bits set among them:
        - 2|4|8: W = P·A (the plain composition).
        - 2|4: W = P·A, then M·W where det P < 0 (the parent's reflection taken out).
        - 4|8: W = P·R(-θ)·A with θ the parent's world rotation as DragonBones' runtime
          reads it: ρ + π where the parent's own local scale_x is negative and either the
          parent's rotation is its own turn (a root, or a parent without bit 4) or its world
          x axis points to -x (P[0,0] < 0, where the runtime's atan(b / a) keeps the sign of
          the local scale_x); ρ otherwise.
        - 4: W = P·R(-ρ)·A, then M·W where det P < 0.
        - 2 or 2|8: W = R(ρ)·A where det P >= 0; where det P < 0 the bone turns the other
          way, W = R(ρ)·A⁻, and with bit 8 its y axis is mirrored too, W = R(ρ)·A⁻·diag(1, -1).
        - none (or 8 alone): W = A.

    Spine's modes (:data:`bones.skeleton.skeleton.SPINE_INHERIT`) are normal 1|2|4|8,
    onlyTranslation 1, noRotationOrReflection 1|4, noScale 1|2|8, noScaleOrReflection 1|2.
    Spine's documentation defines them in words (rotation: the bone does not turn with its
    parents, its world angle may still change under non-uniform parent scale; scale: its size
    does not change with its parents'; reflection: a negative parent scale does not flip it);
    the formulas above are the ones chosen for those words: without rotation the parent's
    turn R(ρ) is taken off on the bone's side of P (so non-uniform parent scale still acts
    along the parent's axes), without scale only the parent's x direction (and mirroring) is
    kept, and without reflection the result is mirrored back across the parent's x axis.
    DragonBones' four flags (inheritTranslation, inheritRotation, inheritScale,
    inheritReflection) map bit by bit and follow its runtime (Bone._updateGlobalTransformMatrix
    without armature flips), except that its runtime ignores inheritReflection where
    inheritScale is set: a reader reproduces that by setting bit 8 wherever inheritScale is.

    The tutorial's flags clear bits (:attr:`bones.Skeleton.effective_inherit`): flag 1
    (absolute angle) clears rotation, scale and reflection (W = A), flag 2 (absolute
    position) clears translation (origin = t); a bone with both flags and INHERIT_ALL, or with
    flags 0 and inherit 1 (onlyTranslation) plus flag 2, evaluates the same either way. A root
    has W = A and origin t. 3D skeletons have neither shear nor inherit bits (the flags act
    as in 2D).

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


def kernel_bits(skeleton: Skeleton) -> NDArray[np.int64]:
    """The per-bone integers the FK kernels take after ``parents`` (J,) int64: in 2D the
    effective inherit bits (:attr:`bones.Skeleton.effective_inherit`), in 3D the flags."""
    if skeleton.dim == 2:
        return skeleton.effective_inherit
    return np.ascontiguousarray(skeleton.flags, dtype=np.int64)


def kernel_shear(pose: Pose, n: int, look: bool = True) -> NDArray[np.float64]:
    """The 2D kernel's shear input: the pose's shear as (N, J, 2), or an empty (0, J, 2)
    where it has none (the kernel then skips the shear terms). look: whether a shear array
    of zeros counts as none (False: only a pose given no shear array has none, so the
    result stays a view of an array the caller may write into later)."""
    if pose.given_shear is None or (look and not pose.has_shear):
        return np.empty((0, pose.n_bones, 2))
    return np.ascontiguousarray(np.reshape(pose.shear, (n, pose.n_bones, 2)), dtype=np.float64)


def _kernel_args(skeleton: Skeleton, pose: Pose, n: int, look: bool = True
                 ) -> tuple[NDArray, ...]:
    """The kernel's inputs before `out`: rotation (and in 2D shear, see
    :func:`kernel_shear` for `look`), translation, scale, length flattened to N poses,
    parents and :func:`kernel_bits`, all C-contiguous."""
    dim, bones = skeleton.dim, skeleton.n_bones
    rot_shape = (n, bones) if dim == 2 else (n, bones, 4)
    f64 = np.float64
    rotation = (np.ascontiguousarray(np.reshape(pose.rotation, rot_shape), dtype=f64),)
    if dim == 2:
        rotation += (kernel_shear(pose, n, look),)
    return (*rotation,
            np.ascontiguousarray(np.reshape(pose.translation, (n, bones, dim)), dtype=f64),
            np.ascontiguousarray(np.reshape(pose.scale, (n, bones, dim)), dtype=f64),
            np.ascontiguousarray(np.reshape(pose.length, (n, bones)), dtype=f64),
            np.ascontiguousarray(skeleton.parents, dtype=np.int64),
            kernel_bits(skeleton))


def fk_numpy(skeleton: Skeleton, pose: Pose) -> NDArray[np.float64]:
    """:func:`fk` in NumPy, one batched matrix product per depth level: (..., J, D+1, D+1).

    Each bone's local matrix is built with its parent's length added to its translation
    (the parent's tip along the parent's +x axis), so a level is world[parents] @ local;
    the bones of a level whose inherit bits are not all set then get their linear part from
    :func:`inherited_linear`, and those without INHERIT_TRANSLATION their translation as
    their origin.
    """
    _check(skeleton, pose)
    dim = skeleton.dim
    plan = _level_plan(skeleton)
    translation = pose.translation.copy()
    translation[..., plan.shifted, 0] += pose.length[..., plan.shift_from]
    shear = pose.shear if dim == 2 and pose.has_shear else None
    local = compose(translation, pose.rotation, pose.scale, shear)
    world = local.copy()                       # roots: world = local
    for level, parents, partial, keep_position in plan.levels:
        w = world[..., parents, :, :] @ local[..., level, :, :]
        if partial is not None:
            k, bits = partial
            bones, above = level[k], parents[k]
            # in 3D only flag 1 leaves bits unset: the local linear part is the world one
            w[..., k, :dim, :dim] = local[..., bones, :dim, :dim] if dim == 3 else (
                inherited_linear(bits, world[..., above, :2, :2], local[..., bones, :2, :2],
                                 pose.rotation[..., bones],
                                 None if shear is None else shear[..., bones, :],
                                 pose.scale[..., bones, :],
                                 _parent_turned(skeleton, above, world[..., above, 0, 0],
                                                pose.scale[..., above, 0])))
        if keep_position is not None:
            w[..., :dim, dim] = np.where(keep_position, pose.translation[..., level, :],
                                         w[..., :dim, dim])
        world[..., level, :, :] = w
    return world


def inherited_linear(bits: NDArray[np.int64], parent: NDArray[np.float64],
                     local: NDArray[np.float64], angle: NDArray[np.float64],
                     shear: NDArray[np.float64] | None, scale: NDArray[np.float64],
                     parent_turned: NDArray[np.bool_]) -> NDArray[np.float64]:
    """World linear parts (..., K, 2, 2) of K 2D bones whose inherit bits (K,) are not all
    set, by the formulas of :func:`fk`: parent (..., K, 2, 2) the parents' world linear
    parts, local (..., K, 2, 2) the bones' own (A), angle (..., K), shear (..., K, 2) or
    None, scale (..., K, 2), parent_turned (..., K) where the parent's rotation θ is ρ + π
    (:func:`_parent_turned`)."""
    rot, scl, refl = ((bits & b).astype(bool) for b in (INHERIT_ROTATION, INHERIT_SCALE,
                                                           INHERIT_REFLECTION))
    if not (rot | scl).any():
        return local.copy()
    rho = np.arctan2(parent[..., 1, 0], parent[..., 0, 0])
    flipped = np.linalg.det(parent) < 0
    c2, s2 = np.cos(2 * rho), np.sin(2 * rho)
    mirror = np.stack([np.stack([c2, s2], -1), np.stack([s2, -c2], -1)], -2)
    theta = rho + np.where(refl & ~rot & parent_turned, np.pi, 0.0)
    unturned = np.where((~rot)[:, None, None], parent @ angle_matrix(-theta), parent)
    with_scale = unturned @ local
    with_scale = np.where(((~refl) & flipped)[..., None, None], mirror @ with_scale, with_scale)
    turned_back = sheared_linear(-angle, np.zeros_like(scale) if shear is None else shear, scale)
    rotation_only = angle_matrix(rho) @ np.where(flipped[..., None, None], turned_back, local)
    rotation_only[..., :, 1] *= np.where(refl & flipped, -1.0, 1.0)[..., None]
    return np.where(scl[:, None, None], with_scale,
                    np.where(rot[:, None, None], rotation_only, local))


def _parent_turned(skeleton: Skeleton, parents: NDArray[np.int64],
                   parent_x: NDArray[np.float64], parent_scale_x: NDArray[np.float64]
                   ) -> NDArray[np.bool_]:
    """Where the parents' world rotation, as DragonBones' runtime reads it, is ρ + π
    (see :func:`fk`, bits 4|8): parents (K,) ids, parent_x (..., K) their world P[0, 0],
    parent_scale_x (..., K) their local scale_x."""
    decomposed = ((skeleton.parents[parents] >= 0)
                  & (skeleton.effective_inherit[parents] & INHERIT_SCALE).astype(bool))
    return (parent_scale_x < 0) & (~decomposed | (parent_x < 0))


class _Plan(NamedTuple):
    """What :func:`fk_numpy` needs of a skeleton: the bones whose translation starts at
    their parent's tip (and those parents), and per depth level below the roots the bones,
    their parents, the bones (positions in the level) whose linear part is not the plain
    composition with their bits, and a mask of the bones without INHERIT_TRANSLATION (None
    where there are none)."""

    shifted: NDArray[np.int64]
    shift_from: NDArray[np.int64]
    levels: tuple[tuple[NDArray[np.int64], NDArray[np.int64],
                        tuple[NDArray[np.int64], NDArray[np.int64]] | None,
                        NDArray[np.bool_] | None], ...]


#: Plans of the skeletons seen last (a few; cleared when it grows past 64).
_PLANS: dict[int, tuple[Skeleton, _Plan]] = {}


def _level_plan(skeleton: Skeleton) -> _Plan:
    cached = _PLANS.get(id(skeleton))
    if cached is not None and cached[0] is skeleton:
        return cached[1]
    parents, bits = skeleton.parents, skeleton.effective_inherit
    linear_bits = INHERIT_ROTATION | INHERIT_SCALE | INHERIT_REFLECTION
    shifted = np.flatnonzero((parents >= 0) & (bits & INHERIT_TRANSLATION).astype(bool))
    levels = []
    for level in skeleton.levels:
        p = parents[level]
        if p[0] < 0:
            continue
        partial = np.flatnonzero((bits[level] & linear_bits) != linear_bits)
        position = ~(bits[level] & INHERIT_TRANSLATION).astype(bool)
        levels.append((level, p, (partial, bits[level][partial]) if partial.size else None,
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
        arrays = (pose.translation, pose.rotation, pose.scale, pose.length, pose.given_shear)
        last = self._arrays
        if not (last and arrays[0] is last[0] and arrays[1] is last[1]
                and arrays[2] is last[2] and arrays[3] is last[3] and arrays[4] is last[4]):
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
        got = tuple(np.shape(a) for a in arrays[:4])
        if got != self._shapes:
            raise ValueError(f"pose arrays (translation, rotation, scale, length) have shapes "
                             f"{got}; this FK was prepared for {self._shapes}")
        n = self._out_flat.shape[0]
        self._args = _kernel_args(self.skeleton, pose, n, look=False)
        # Views of the pose's own arrays can be reused while those arrays are the pose's;
        # copies (another dtype or layout) must be made again on the next call.
        shared = all(a.dtype == np.float64 and a.flags.c_contiguous for a in arrays
                     if a is not None)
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

    length: bone lengths (..., J); the skeleton's rest lengths by default. In 3D, world
    matrices must be rotation·scale without shear in each bone's local frame. In 2D, a
    local frame with shear comes back as shear_y (shear_x 0, see
    :func:`bones.math.transform.decompose_sheared`); shear below 1e-12 radians counts as
    none, and a pose without any has no shear array. Every inherit mode is inverted.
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
    bits = np.where(root, 0, skeleton.effective_inherit)
    abs_pos = ~(bits & INHERIT_TRANSLATION).astype(bool)
    inv_lin = np.linalg.inv(frame[..., :dim, :dim])
    rel = np.einsum("...ij,...j->...i", inv_lin, world[..., :dim, dim] - frame[..., :dim, dim])
    trans = np.where(abs_pos[:, None], world[..., :dim, dim], rel)
    if dim == 3:
        abs_angle = (bits & INHERIT_ROTATION) == 0
        lin = np.where(abs_angle[:, None, None], world[..., :dim, :dim],
                       inv_lin @ world[..., :dim, :dim])
        rotation, scale = decompose_linear(lin)
        return Pose(trans, rotation, scale, length)
    angle, shear, scale = _local_linear_2d(skeleton, bits, world[..., :2, :2], inv_lin)
    shear[np.abs(shear) < 1e-12] = 0.0
    return Pose(trans, angle, scale, length, shear if shear.any() else None)


def _local_linear_2d(skeleton: Skeleton, bits: NDArray[np.int64], world: NDArray[np.float64],
                     inv_parent: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Local angle (..., J), shear (..., J, 2) and scale (..., J, 2) of 2D bones from their
    world linear parts (..., J, 2, 2), inverting :func:`inherited_linear`, one depth level at
    a time (a parent's local scale_x decides one mode); inv_parent the inverses of the
    parents' world linear parts (identity for roots)."""
    linear_bits = bits & (INHERIT_ROTATION | INHERIT_SCALE | INHERIT_REFLECTION)
    angle = np.empty(world.shape[:-2])
    shear = np.empty((*world.shape[:-2], 2))
    scale = np.empty((*world.shape[:-2], 2))
    parents = skeleton.parents
    for level in skeleton.levels:
        lb = linear_bits[level]
        w, inv_p = world[..., level, :, :], inv_parent[..., level, :, :]
        parent = np.linalg.inv(inv_p)
        rot = (lb & INHERIT_ROTATION).astype(bool)
        scl = (lb & INHERIT_SCALE).astype(bool)
        refl = (lb & INHERIT_REFLECTION).astype(bool)
        rho = np.arctan2(parent[..., 1, 0], parent[..., 0, 0])
        flipped = np.linalg.det(parent) < 0
        c2, s2 = np.cos(2 * rho), np.sin(2 * rho)
        mirror = np.stack([np.stack([c2, s2], -1), np.stack([s2, -c2], -1)], -2)
        unmirrored = np.where(((~refl) & flipped)[..., None, None], mirror @ w, w)
        safe = np.where(parents[level] >= 0, parents[level], 0)
        turned = _parent_turned(skeleton, safe, parent[..., 0, 0], scale[..., safe, 0])
        theta = rho + np.where(refl & ~rot & turned, np.pi, 0.0)
        with_scale = inv_p @ unmirrored
        with_scale = np.where((~rot)[:, None, None], angle_matrix(theta) @ with_scale,
                              with_scale)
        rotation_only = angle_matrix(-rho) @ w
        rotation_only[..., :, 1] *= np.where(refl & flipped, -1.0, 1.0)[..., None]
        lin = np.where(scl[:, None, None], with_scale,
                       np.where(rot[:, None, None], rotation_only, w))
        a, h, sc = decompose_sheared(lin)
        negated = (rot & ~scl) & flipped
        angle[..., level] = np.where(negated, -a, a)
        shear[..., level, :] = h
        scale[..., level, :] = sc
    return angle, shear, scale
