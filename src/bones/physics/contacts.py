"""Contacts: bone capsules kept out of world colliders by bending the chain above them.

``Contacts(skeleton, colliders, bones=...)`` gives each listed bone a capsule (its head to its
tip, a radius per bone). :meth:`Contacts.apply` takes an animated pose (after sampling,
mixing and IK, before FK) and, wherever a capsule would penetrate a collider, turns the bones
of the chain above that bone (its ancestors among `bones`) so the deepest point of the
capsule rests on the collider's surface: a contact-projected inverse kinematics solve by
damped least squares that keeps every joint limit. Bones outside the touching chain keep their
animation exactly; an animated kick stops at the wall.

A frame's whole solve (measuring, the chain solves in rounds, the measurement of the result)
is one kernel call, :func:`bones.physics._contact_kernels.solve`, where the contact bones
follow their parents plainly; otherwise (absolute flags, shear or inherit modes on them, an
uneven 3D scale) and for :attr:`Contacts.solver` ``"rounds"`` it runs in Python rounds, each
measuring and solving the characters still penetrating, 3D chains by :class:`bones.ik.Chain`.

Touches that begin or end are events on the clip event path: :class:`bones.anim.mixer.
FiredEvent` values whose ``event.value`` is a :class:`ContactEvent`, returned in
:attr:`Contacts.events` and handed to the contacts' own listeners and to a given mixer's.
"""

from __future__ import annotations

import itertools
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.clip import Event
from bones.anim.mixer import FiredEvent, Mixer
from bones.ik._bundles import pack_limits
from bones.ik.chain import Chain, _limit_arrays
from bones.ik.chain import bone_id as _bone
from bones.physics.colliders import BOX, PLANE, SPHERE, WorldCollider, pack, signed_distance
from bones.physics.springs import flat_pose
from bones.pose.fk import fk
from bones.pose.fk import heads as bone_heads
from bones.pose.fk import tails as bone_tails
from bones.pose.pose import Pose
from bones.skeleton.skeleton import BoneKey, Skeleton

#: A bone's capsule radius where none is given: this fraction of its rest length.
DEFAULT_RADIUS_FRACTION = 0.1
#: The event names of a touch that begins and one that ends.
CONTACT, RELEASE = "contact", "release"
#: At most this many bone-capsule × collider pairs are measured in NumPy (no Numba import)
#: while Numba is not loaded yet.
NUMPY_MAX_PAIRS = 256
#: Golden-section steps of the NumPy reference's search for a capsule's deepest point against
#: a capsule or a box: the bracket shrinks to 0.618**GOLDEN_STEPS (1e-13) of the bone.
GOLDEN_STEPS = 64
#: At most this many rank-1 steps of a 2D chain's contact solve.
LIFT_STEPS = 60
#: At most this many damped least squares iterations of a 3D chain's contact solve.
CHAIN_ITERATIONS = 200
#: ``Skeleton.inherit``'s value of a bone that takes everything from its parent (the bits of
#: translation, rotation, scale and reflection).
INHERIT_ALL = 15


@dataclass(frozen=True)
class ContactEvent:
    """A touch between a bone capsule and a collider that began (``phase`` "contact") or
    ended ("release"): the character's index in the flattened batch, the bone's name, the
    collider's index in :attr:`Contacts.colliders` and its name, the contact point on the
    collider's surface and the collider's outward unit normal there (D,), world units."""

    phase: str
    character: int
    bone: str
    collider: int
    collider_name: str
    point: tuple[float, ...]
    normal: tuple[float, ...]


@dataclass(frozen=True)
class ContactState:
    """What the capsules touch, for a pose of batch shape (...): ``distance`` (..., B, C) the
    signed gap between bone capsule b and collider c (negative: penetration depth), ``param``
    (..., B, C) where along the bone the nearest point lies (0 head, 1 tip), ``point`` (...,
    B, C, D) that point on the collider's surface and ``normal`` (..., B, C, D) the collider's
    outward normal there."""

    distance: NDArray[np.float64]
    param: NDArray[np.float64]
    point: NDArray[np.float64]
    normal: NDArray[np.float64]


def _per_bone(value: float | ArrayLike | Mapping[BoneKey, float] | None, names: list[str],
              skeleton: Skeleton, default: NDArray[np.float64], what: str
              ) -> NDArray[np.float64]:
    """A per-bone parameter (B,) from a scalar, a sequence of B values, or a mapping bone ->
    value (the others keep `default`)."""
    if value is None:
        out = default.copy()
    elif isinstance(value, Mapping):
        out = default.copy()
        for key, v in value.items():
            name = skeleton.names[_bone(skeleton, key, what)]
            if name not in names:
                raise ValueError(f"{what}: bone {name!r} is not one of the contact bones")
            out[names.index(name)] = float(v)
    else:
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim == 0:
            out = np.full(len(names), float(arr))
        elif arr.shape == (len(names),):
            out = arr.copy()
        else:
            raise ValueError(f"{what} must be a number, {len(names)} numbers or a mapping "
                             f"bone -> number, got shape {arr.shape}")
    return out


class Contacts:
    """Bone capsules of `skeleton` kept out of world `colliders` (see the module docstring).

    bones: the bones that carry capsules (names or ids); by default every bone of non-zero
    rest length. A touch on bone b bends the chain from b up through its ancestors that are
    also in `bones` (at most `reach` bones where given): list a leg's thigh, shin and foot
    and a kick bends the leg alone.
    radius: capsule radius per bone, >= 0 (a number, B numbers or a mapping bone -> radius);
    by default :data:`DEFAULT_RADIUS_FRACTION` of each bone's rest length.
    iterations: rounds of measure-and-solve per :meth:`apply` (a round fixes the deepest
    touch of each chain; several colliders or bones touching need several), >= 1.
    tolerance: how far a capsule may stay inside a collider, as a fraction of its chain's
    length (default 1e-9), in (0, 1).

    ValueError names the parameter: an unknown bone, a negative or non-finite radius, a
    collider of another dimension or of no size, iterations < 1, a tolerance outside (0, 1).
    """

    def __init__(self, skeleton: Skeleton, colliders: Sequence[WorldCollider],
                 bones: Sequence[BoneKey] | None = None, *,
                 radius: float | ArrayLike | Mapping[BoneKey, float] | None = None,
                 reach: int | None = None, iterations: int = 8, tolerance: float = 1e-9
                 ) -> None:
        self.skeleton = skeleton
        if bones is None:
            ids = [i for i in range(skeleton.n_bones) if skeleton.rest_length[i] > 0]
        else:
            ids = sorted({_bone(skeleton, b, "bones") for b in bones})
        if not ids:
            raise ValueError("bones: no bone to give a capsule (pass bones=[...])")
        self.bone_ids = np.array(ids, dtype=np.int64)
        self.bone_names = tuple(skeleton.names[i] for i in ids)
        names = list(self.bone_names)
        default = DEFAULT_RADIUS_FRACTION * skeleton.rest_length[self.bone_ids]
        self.radius = _per_bone(radius, names, skeleton, default, "radius")
        bad = np.flatnonzero(~np.isfinite(self.radius) | (self.radius < 0))
        if bad.size:
            raise ValueError(f"radius of bone {names[bad[0]]!r} must be finite and >= 0, got "
                             f"{self.radius[bad[0]]}")
        if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) \
                or iterations < 1:
            raise ValueError(f"iterations must be a whole number >= 1, got {iterations!r}")
        if not (isinstance(tolerance, (int, float)) and 0 < tolerance < 1):
            raise ValueError(f"tolerance must be a number in (0, 1), got {tolerance!r}")
        if reach is not None and (isinstance(reach, bool) or not isinstance(reach, int)
                                  or reach < 1):
            raise ValueError(f"reach must be a whole number >= 1 or None, got {reach!r}")
        self.iterations = int(iterations)
        self.tolerance = float(tolerance)
        self.colliders: tuple[WorldCollider, ...] = ()
        self._packed = np.zeros((0, 12))
        self.set_colliders(colliders)
        inside = set(ids)
        self._roots: dict[int, int] = {}
        for b in ids:
            r, n = b, 1
            while skeleton.parents[r] in inside and (reach is None or n < reach):
                r = int(skeleton.parents[r])
                n += 1
            self._roots[b] = r
        self._chains: dict[tuple[int, int], Chain] = {}
        self._plans: dict[tuple[int, int], tuple | None] = {}
        #: The parents of the chain roots, whose world matrices the 2D chain solve starts from.
        self._frame_bones = sorted({int(skeleton.parents[r]) for r in self._roots.values()
                                    if skeleton.parents[r] >= 0})
        #: Per chain root, the contact bones (their positions in bone_ids) below it.
        roots = sorted(set(self._roots.values()))
        self._groups = [np.array([k for k, b in enumerate(ids) if self._roots[b] == r])
                        for r in roots]
        self._scale = {b: float(sum(skeleton.rest_length[list(skeleton.chain(self._roots[b],
                                                                              b))]))
                       for b in ids}
        #: Per contact bone, the distance it may stay inside a collider (tolerance times its
        #: chain's length).
        self._tol = self.tolerance * np.maximum([self._scale[b] for b in ids], 1e-300)
        #: Events of the last :meth:`apply`, in order.
        self.events: list[FiredEvent] = []
        #: Called with each event of :meth:`apply`.
        self.listeners: list[Callable[[FiredEvent], None]] = []
        self._touching: NDArray[np.bool_] | None = None
        #: "auto" (NumPy for small work while Numba is not loaded, else the kernel),
        #: "numpy" (the reference) or "numba": where capsules are measured.
        self.backend = "auto"
        #: "auto" (the one-call kernel where it applies, see the module docstring) or
        #: "rounds" (Python rounds, 3D chains by bones.ik.Chain): how :meth:`apply` solves.
        self.solver = "auto"
        self._plan = self._kernel_plan()
        self._buffers: tuple = ()

    def set_colliders(self, colliders: Sequence[WorldCollider]) -> None:
        """Replace the world colliders (a wall dragged to a new place); touches are measured
        against the new ones from the next :meth:`apply`."""
        colliders = tuple(colliders)
        self._packed = pack(colliders, self.skeleton.dim)
        if self.colliders and len(colliders) != len(self.colliders):
            self._touching = None
        self.colliders = colliders

    def reset(self) -> None:
        """Forget which capsules touch (the next :meth:`apply` reports every touch as new)."""
        self._touching = None

    # ----------------------------------------------------------------- measuring
    def query(self, pose: Pose) -> ContactState:
        """What each bone capsule of `pose` (batch shape (...)) touches, without solving."""
        flat, shape = flat_pose(self.skeleton, pose)
        dist, param, normal, heads, tails, _ = self._measure(flat, np.inf)
        return self._state(dist, param, normal, heads, tails, shape)

    def _measure(self, pose: Pose, cutoff: float | None = None) -> tuple[NDArray, ...]:
        """(distance, param, normal, heads, tails, frames) of every capsule against every
        collider (frames: the world matrices (N, F, D+1, D+1) of the chain roots' parents,
        :attr:`_frame_bones`);
        cutoff: where bounds show a pair further apart than this, a lower bound of its
        distance is enough (by default: the touching distance of the contacts' tolerance)."""
        if cutoff is None:
            cutoff = 2.5 * float(self._tol.max())
        world = fk(self.skeleton, pose)
        n = pose.translation.shape[0]
        ids = self.bone_ids
        dim = self.skeleton.dim
        heads = np.zeros((n, len(ids), 3))
        tails = np.zeros((n, len(ids), 3))
        w = world[:, ids]
        heads[..., :dim] = bone_heads(w)
        tails[..., :dim] = bone_tails(w, pose.length[:, ids])
        if self._numpy_measuring(n):
            dist, param, normal = query_numpy(heads, tails, self.radius, self._packed, cutoff)
        else:
            dist, param, normal = query_kernel(heads, tails, self.radius, self._packed, cutoff)
        return dist, param, normal, heads, tails, world[:, self._frame_bones]

    def _numpy_measuring(self, n: int) -> bool:
        """Whether `n` characters are measured by the NumPy reference (:attr:`backend`)."""
        if self.backend not in ("auto", "numpy", "numba"):
            raise ValueError(f"backend must be auto, numpy or numba, got {self.backend!r}")
        pairs = n * len(self.bone_ids) * len(self._packed)
        return self.backend == "numpy" or (self.backend == "auto" and pairs <= NUMPY_MAX_PAIRS
                                           and "numba" not in sys.modules)

    def _state(self, dist: NDArray, param: NDArray, normal: NDArray, heads: NDArray,
               tails: NDArray, shape: tuple[int, ...]) -> ContactState:
        dim = self.skeleton.dim
        axis = heads[:, :, None] + param[..., None] * (tails - heads)[:, :, None]
        surface = axis - normal * (dist + self.radius[None, :, None])[..., None]
        b, c = len(self.bone_ids), len(self._packed)
        return ContactState(dist.reshape(*shape, b, c), param.reshape(*shape, b, c),
                            surface[..., :dim].reshape(*shape, b, c, dim),
                            normal[..., :dim].reshape(*shape, b, c, dim))

    # ----------------------------------------------------------------- solving
    def apply(self, pose: Pose, time: float = 0.0, mixer: Mixer | None = None) -> Pose:
        """The pose (batch shape (...)) with every penetrating bone capsule moved onto the
        collider's surface by bending its chain, within the joint limits; the other bones keep
        the input exactly. time: the play time (seconds) the events carry; mixer: a
        :class:`bones.Mixer` whose listeners also hear the events. Touches that began or
        ended since the last call are in :attr:`events`.

        A touch the chain cannot undo within its limits (a wall beyond its reach of
        movement) is left as near the surface as the limits allow.
        """
        flat, shape = flat_pose(self.skeleton, pose)
        current = flat
        measured = None
        if len(self._packed) and self._fits_kernel(pose, flat):
            measured = self._solve_kernel(pose, flat)
        if measured is None and len(self._packed):
            measured = self._rounds(current, deepest_first=True)
            worst = self._worst(measured[0])
            left = np.flatnonzero(worst < -1.0)
            if left.size:   # some chains still inside: try the other order on those
                # the input rotations of those rows (fancy indexing copies them)
                shear = flat.given_shear
                other = Pose(flat.translation[left],
                             np.reshape(pose.rotation, flat.rotation.shape)[left],
                             flat.scale[left], flat.length[left],
                             None if shear is None else shear[left])
                remeasured = self._rounds(other, deepest_first=False)
                better = self._worst(remeasured[0]) > worst[left]
                current.rotation[left[better]] = other.rotation[better]
                for whole, part in zip(measured, remeasured, strict=True):
                    whole[left[better]] = part[better]
        self._fire(current, time, mixer, measured)
        if shape == flat.shape:
            return current
        shear = current.given_shear
        return Pose(current.translation.reshape(*shape, *flat.translation.shape[1:]),
                    current.rotation.reshape(*shape, *flat.rotation.shape[1:]),
                    current.scale.reshape(*shape, *flat.scale.shape[1:]),
                    current.length.reshape(*shape, *flat.length.shape[1:]),
                    None if shear is None else shear.reshape(*shape, *shear.shape[1:]))

    def _kernel_plan(self) -> tuple | None:
        """The skeleton's part of :func:`bones.physics._contact_kernels.solve`'s plan (its
        walk, groups, paths, limits, radii, tolerances); None where the kernel does not apply:
        a walked bone with an absolute flag or an inherit mode other than
        :data:`INHERIT_ALL`."""
        sk = self.skeleton
        ids = [int(b) for b in self.bone_ids]
        contact = set(ids)
        below = np.zeros(sk.n_bones, dtype=np.bool_)   # a contact bone above it
        for j in range(sk.n_bones):
            p = int(sk.parents[j])
            below[j] = p >= 0 and (p in contact or below[p])
        walked = set(ids)
        for b in ids:   # the bones between a contact bone and the contact bones above it
            a = int(sk.parents[b])
            while a >= 0 and below[a]:
                walked.add(a)
                a = int(sk.parents[a])
        order = sorted(walked)   # parents first (parents[i] < i)
        if not self._plain(order):
            return None
        row = {j: w for w, j in enumerate(order)}
        walk = np.array([[j, row.get(int(sk.parents[j]), -1), sk.parents[j]] for j in order],
                        dtype=np.int64).reshape(-1, 3)
        on_walk = np.array([row[b] for b in ids], dtype=np.int64)
        members = np.concatenate(self._groups).astype(np.int64)
        starts = np.cumsum([0] + [len(g) for g in self._groups]).astype(np.int64)
        position = {b: k for k, b in enumerate(ids)}
        chains = [[position[j] for j in sk.chain(self._roots[b], b)] for b in ids]
        path_len = np.array([len(c) for c in chains], dtype=np.int64)
        paths = np.zeros((len(ids), int(path_len.max())), dtype=np.int64)
        for k, c in enumerate(chains):
            paths[k, :len(c)] = c
        limits = pack_limits(*_limit_arrays(sk, self.bone_ids))
        scale = np.array([self._scale[b] for b in ids])
        return (walk, on_walk, members, starts, paths, path_len, limits,
                np.ascontiguousarray(self.radius), np.ascontiguousarray(self._tol), scale,
                LIFT_STEPS, CHAIN_ITERATIONS)

    def _plain(self, ids: list[int]) -> bool:
        """Whether bones `ids` follow their parents plainly: no absolute flag, every inherit
        bit (``Skeleton.inherit`` where the skeleton has it)."""
        inherit = getattr(self.skeleton, "inherit", None)
        return not self.skeleton.flags[ids].any() and (
            inherit is None or not np.any(np.asarray(inherit)[ids] != INHERIT_ALL))

    def _fits_kernel(self, pose: Pose, flat: Pose) -> bool:
        """Whether :meth:`apply` takes the one-call kernel for this pose (see
        :attr:`solver`): the plan exists, the capsules are not measured in NumPy, no walked
        bone is sheared, and in 3D the walked bones scale evenly (as :class:`bones.ik.Chain`
        needs; the frames they hang in are checked by :meth:`_solve_kernel`)."""
        if self.solver not in ("auto", "rounds"):
            raise ValueError(f"solver must be auto or rounds, got {self.solver!r}")
        plan = self._plan
        if self.solver == "rounds" or plan is None \
                or self._numpy_measuring(len(flat.translation)):
            return False
        walked = plan[0][:, 0]
        if getattr(pose, "has_shear", False) and np.any(pose.shear[..., walked, :] != 0):
            return False
        if self.skeleton.dim == 2:
            return True
        scale = flat.scale[:, walked]
        return bool(np.all(scale > 0) and np.all(np.abs(scale - scale[..., :1])
                                                 <= 1e-9 * scale[..., :1]))

    def _even_frames(self, world: NDArray[np.float64]) -> bool:
        """Whether the 3D frames the walked bones hang in (world (N, J, 4, 4) from FK) are
        rotations times uniform positive scales."""
        hung = self._plan[0][self._plan[0][:, 1] < 0, 2]
        hung = hung[hung >= 0]
        if not hung.size:
            return True
        frames = world[:, hung, :3, :3]
        gram = np.swapaxes(frames, -1, -2) @ frames
        size = gram[..., :1, :1]
        return bool(np.all(size > 0) and np.all(np.abs(gram - size * np.eye(3))
                                                <= 1e-9 * size)
                    and np.all(np.linalg.det(frames) > 0))

    def _solve_kernel(self, pose: Pose, flat: Pose) -> tuple[NDArray, ...] | None:
        """Solve `flat` (rotations turned in place) by the one-call kernel; the measurement
        of the result as :meth:`_measure` gives it (frames None), or None (nothing done)
        where a 3D frame is not evenly scaled. The kernel's buffers are kept for the next
        call of the same batch size."""
        from bones.physics import _contact_kernels

        sk = self.skeleton
        n, j, dim = flat.translation.shape
        if not self._buffers or self._buffers[0] != n:
            b, c = len(self.bone_ids), len(self._packed)
            self._buffers = (n, np.empty((n, j, dim + 1, dim + 1)), np.empty((n, b, c)),
                             np.empty((n, b, c)), np.empty((n, b, c, 3)), np.empty((n, b, 3)),
                             np.empty((n, b, 3)))
        world = fk(sk, flat, out=self._buffers[1])
        if dim == 3 and not self._even_frames(world):
            return None
        state = self._buffers[2:]
        rows = (n, j, 1 if dim == 2 else 4)
        given = np.ascontiguousarray(np.reshape(pose.rotation, rows), dtype=np.float64)
        _contact_kernels.solve(n, (given, flat.rotation.reshape(rows), flat.translation,
                                   flat.scale, flat.length, world),
                               (*self._plan, self.iterations), self._packed,
                               2.5 * float(self._tol.max()), state)
        return (*state, None)

    def _rounds(self, pose: Pose, deepest_first: bool) -> tuple[NDArray, ...]:
        """Rounds of :meth:`_solve_round` on `pose` (in place) until nothing penetrates or
        :attr:`iterations` are spent, each round on the characters still penetrating (a
        character's solve reads its own rows alone); the measurement of the result."""
        measured = self._measure(pose)
        active = np.flatnonzero(self._worst(measured[0]) < -1.0)
        for _ in range(self.iterations):
            if not active.size:
                break
            part = pose if active.size == len(measured[0]) else pose[active]
            self._solve_round(part, *(m[active] for m in measured), deepest_first)
            if part is not pose:
                pose.rotation[active] = part.rotation
            remeasured = self._measure(part)
            for whole, rows in zip(measured, remeasured, strict=True):
                whole[active] = rows
            active = active[self._worst(remeasured[0]) < -1.0]
        return measured

    def _worst(self, dist: NDArray) -> NDArray[np.float64]:
        """Per character, the deepest penetration in units of its bone's tolerance (below -1:
        inside by more than the tolerance)."""
        return (dist / self._tol[None, :, None]).reshape(len(dist), -1).min(axis=1)

    def _chain(self, root: int, bone: int) -> Chain:
        chain = self._chains.get((root, bone))
        if chain is None:
            chain = self._chains[(root, bone)] = Chain(self.skeleton, root, bone)
        return chain

    def _solve_round(self, pose: Pose, dist: NDArray, param: NDArray, normal: NDArray,
                     heads: NDArray, tails: NDArray, frames: NDArray, deepest_first: bool
                     ) -> None:
        """One round over every chain of every character (rotations of `pose` updated in
        place). deepest_first: the chain's deepest touch is moved
        onto the surface by the whole chain above it; else its highest penetrating bone is,
        by the bones below the lowest one already touching (so a touch made in an earlier
        round is kept; the whole chain where those cannot)."""
        touching = dist.min(axis=2) <= 2.5 * self._tol   # (N, B), before the round
        for group in self._groups:
            d = dist[:, group, :]
            col = np.argmin(d, axis=2)
            deepest = np.take_along_axis(d, col[..., None], 2)[..., 0]
            tol = self._tol[group]
            inside = deepest < -tol
            if not inside.any():
                continue
            chars = np.flatnonzero(inside.any(axis=1))
            first = np.argmin(deepest[chars], axis=1) if deepest_first else \
                np.argmax(inside[chars], axis=1)
            for g in np.unique(first):
                sel = chars[first == g]
                k = int(group[g])
                top = self._roots[int(self.bone_ids[k])]
                roots = np.full(len(sel), top) if deepest_first else \
                    self._chain_roots(k, touching[sel], param[sel, k, col[sel, g]])
                for root in np.unique(roots):
                    these = sel[roots == root]
                    short = self._lift(pose, int(root), k, these, col[these, g],
                                       deepest[these, g], param, normal, heads, tails,
                                       frames, float(tol[g]), keep_short=root == top)
                    if root != top and short.any():   # the shorter chain could not: all of it
                        these = these[short]
                        self._lift(pose, top, k, these, col[these, g], deepest[these, g],
                                   param, normal, heads, tails, frames, float(tol[g]), True)

    def _chain_roots(self, k: int, touching: NDArray, s: NDArray) -> NDArray[np.int64]:
        """Per character, the first bone of the chain that lifts contact bone k (position k in
        bone_ids): the one below the lowest touching ancestor in its chain (touching (M, B):
        per contact bone), or the chain's root; never bone k alone where its touch is at its
        head (turning it would not move it)."""
        b = int(self.bone_ids[k])
        path = self.skeleton.chain(self._roots[b], b)
        position = {int(m): i for i, m in enumerate(self.bone_ids)}
        roots = np.full(len(touching), path[0], dtype=np.int64)
        for above, below in itertools.pairwise(path):
            roots = np.where(touching[:, position[above]], below, roots)
        return np.where((roots == b) & (s <= 0.0), path[0], roots)

    def _lift(self, pose: Pose, root: int, k: int, sel: NDArray, col: NDArray,
              depth: NDArray, param: NDArray, normal: NDArray, heads: NDArray,
              tails: NDArray, frames: NDArray, tol: float, keep_short: bool
              ) -> NDArray[np.bool_]:
        """Turn the chain root..bone k of characters `sel` so bone k's deepest point (against
        collider `col`) moves out along the normal onto the surface, within the joint limits;
        per character, whether the chain fell short (its nearest approach is taken where
        `keep_short`, else the input kept): damped least squares toward the point that far
        out, in 2D by :func:`bones.physics._contact_kernels.lift2d`, in 3D by
        :class:`bones.ik.Chain`."""
        dim = self.skeleton.dim
        b = int(self.bone_ids[k])
        s = param[sel, k, col]
        h, t = heads[sel, k], tails[sel, k]
        effector = h + s[:, None] * (t - h)
        n = normal[sel, k, col]
        target = (effector + (-depth + 2.0 * tol)[:, None] * n)[:, :dim]
        plan = self._plan2d(root, b)
        if plan is not None:
            short, angles = self._lift2d(pose, root, b, sel, s, target, frames, tol)
            taken = np.ones_like(short) if keep_short else ~short
            rows = sel[taken]
            pose.rotation[rows[:, None], plan[0]] = angles[taken]
            return short
        sub = pose[sel]
        sub.length[:, b] *= s   # the effector: the deepest point along the bone
        solved, result = self._chain(root, b).solve(sub, target, "dls", tolerance=tol,
                                                    max_iterations=200)
        short = np.atleast_1d(result.error) > tol
        taken = np.ones_like(short) if keep_short else ~short
        pose.rotation[sel[taken]] = solved.rotation[taken]
        return short

    def _plan2d(self, root: int, bone: int) -> tuple | None:
        """For the 2D chain solve of root..bone, (ids, parents, which have a parent, the
        column of the root's parent in the measured frames or -1, min angles, max angles),
        kept; None where the chain does not take it: a 3D skeleton, bones that do not follow
        their parents plainly (:meth:`_plain`), or a root whose parent another chain turns."""
        key = (root, bone)
        if key in self._plans:
            return self._plans[key]
        sk = self.skeleton
        ids = list(sk.chain(root, bone))
        parent = int(sk.parents[root])
        plan = None
        if sk.dim == 2 and self._plain(ids) and (parent < 0 or parent not in self._roots):
            parents = sk.parents[ids]
            plan = (ids, parents, parents >= 0,
                    self._frame_bones.index(parent) if parent >= 0 else -1,
                    np.ascontiguousarray(sk.min_angle[ids], dtype=np.float64),
                    np.ascontiguousarray(sk.max_angle[ids], dtype=np.float64))
        self._plans[key] = plan
        return plan

    def _lift2d(self, pose: Pose, root: int, bone: int, sel: NDArray, s: NDArray,
                target: NDArray, frames: NDArray, tol: float
                ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """(short (M,), the chain's angles (M, K)) of :func:`~bones.physics._contact_kernels.
        lift2d` moving the point at `s` (M,) along `bone` to `target` (M, 2)."""
        from bones.physics import _contact_kernels

        ids, parents, has_parent, column, lo, hi = self._plan2d(root, bone)
        offset = pose.translation[sel[:, None], ids]
        offset[:, has_parent, 0] += pose.length[sel[:, None], parents[has_parent]]
        frame = frames[sel, column] if column >= 0 else \
            np.broadcast_to(np.eye(3), (len(sel), 3, 3))
        angles = np.empty((len(sel), len(ids)))
        short = np.empty(len(sel), dtype=np.bool_)
        scale = self._scale[bone]
        _contact_kernels.lift2d(len(sel) * 32, pose.rotation[sel[:, None], ids],
                                offset, pose.scale[sel[:, None], ids],
                                np.ascontiguousarray(frame),
                                np.ascontiguousarray(s * pose.length[sel, bone]),
                                np.ascontiguousarray(target),
                                lo, hi, tol, 1e-3 * scale, LIFT_STEPS, angles, short)
        return short, angles

    # ----------------------------------------------------------------- events
    def _fire(self, pose: Pose, time: float, mixer: Mixer | None,
              measured: tuple[NDArray, ...] | None = None) -> None:
        """Compare what touches in `pose` (`measured`: its :meth:`_measure`, where already
        taken) with the last call's and fire the changes."""
        dist, param, normal, heads, tails, _ = self._measure(pose) if measured is None \
            else measured
        touching = dist <= 2.5 * self._tol[None, :, None]
        before = self._touching
        if before is None or before.shape != touching.shape:
            before = np.zeros_like(touching)
        self._touching = touching
        changed = np.argwhere(touching != before)
        self.events = []
        if not changed.size:
            return
        if (before & ~touching).any():   # a release: the nearest points of pairs now apart
            dist, param, normal, heads, tails, _ = self._measure(pose, np.inf)
        state = self._state(dist, param, normal, heads, tails, (len(dist),))
        for i, k, c in changed:
            value = ContactEvent(CONTACT if touching[i, k, c] else RELEASE, int(i),
                                 self.bone_names[k], int(c), self.colliders[c].name,
                                 tuple(state.point[i, k, c].tolist()),
                                 tuple(state.normal[i, k, c].tolist()))
            self.events.append(FiredEvent(-1, "contacts", Event(float(time), value.phase,
                                                                value), float(time)))
        hearers = list(self.listeners) + (list(mixer.listeners) if mixer is not None else [])
        for fired in self.events:
            for listener in hearers:
                listener(fired)


def query_kernel(heads: NDArray[np.float64], tails: NDArray[np.float64],
                 radii: NDArray[np.float64], colliders: NDArray[np.float64],
                 cutoff: float = np.inf
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The Numba kernel of :func:`query_numpy` (same arguments and results)."""
    from bones.physics import _contact_kernels

    n, b = heads.shape[:2]
    c = colliders.shape[0]
    dist, param, normal = np.empty((n, b, c)), np.empty((n, b, c)), np.empty((n, b, c, 3))
    _contact_kernels.query(n * b * c, np.ascontiguousarray(heads), np.ascontiguousarray(tails),
                           np.ascontiguousarray(radii, dtype=np.float64),
                           np.ascontiguousarray(colliders), float(cutoff), dist, param, normal)
    return dist, param, normal


def query_numpy(heads: NDArray[np.float64], tails: NDArray[np.float64],
                radii: NDArray[np.float64], colliders: NDArray[np.float64],
                cutoff: float = np.inf
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Bone capsules (heads, tails (N, B, 3), radii (B,)) against packed colliders (C, 12), in
    NumPy: distance (N, B, C) (negative: penetration depth), param (N, B, C) the deepest
    point's place along the bone, normal (N, B, C, 3). The reference of the kernel, found
    independently of its closed forms: exact for planes and spheres, a golden-section search
    of the convex distance along the bone for capsules and boxes, and the kernel's lower bound
    for those whose bounding spheres lie more than `cutoff` + the bone's radius apart."""
    n, b = heads.shape[:2]
    seg = tails - heads
    out_d = np.empty((n, b, len(colliders)))
    out_s = np.empty_like(out_d)
    out_n = np.empty((n, b, len(colliders), 3))

    def at(row: NDArray, s: NDArray) -> tuple[NDArray, NDArray]:
        return signed_distance(row, heads + s[..., None] * seg)

    for c, row in enumerate(colliders):
        kind = int(row[0])
        if kind == PLANE:
            dh, nrm = at(row, np.zeros((n, b)))
            dt, _ = at(row, np.ones((n, b)))
            s = np.where(dt < dh, 1.0, 0.0)
            d = np.minimum(dt, dh)
        elif kind == SPHERE:
            s = np.clip(np.einsum("nbi,nbi->nb", row[1:4] - heads, seg)
                        / np.maximum(np.einsum("nbi,nbi->nb", seg, seg), 1e-300), 0.0, 1.0)
            d, nrm = at(row, s)
        else:
            s, d, nrm = _golden(at, row, (n, b), GOLDEN_STEPS)
            centre = row[1:4] if kind == BOX else 0.5 * (row[1:4] + row[4:7])
            reach = np.linalg.norm(row[4:7]) if kind == BOX else \
                0.5 * np.linalg.norm(row[4:7] - row[1:4]) + row[7]
            between = heads + 0.5 * seg - centre
            gap = np.linalg.norm(between, axis=-1)
            bound = gap - 0.5 * np.linalg.norm(seg, axis=-1) - reach
            far = bound > cutoff + radii
            s = np.where(far, 0.5, s)
            d = np.where(far, bound, d)
            away = between / np.where(gap > 1e-300, gap, 1.0)[..., None]
            away = np.where((gap > 1e-300)[..., None], away, [0.0, 1.0, 0.0])
            nrm = np.where(far[..., None], away, nrm)
        out_d[:, :, c] = d - radii
        out_s[:, :, c] = s
        out_n[:, :, c] = nrm
    return out_d, out_s, out_n


def _golden(at: Callable[[NDArray, NDArray], tuple[NDArray, NDArray]], row: NDArray,
            shape: tuple[int, ...], steps: int) -> tuple[NDArray, NDArray, NDArray]:
    """The golden-section search of the kernel's ``deepest``, elementwise."""
    inv_phi = (np.sqrt(5.0) - 1.0) / 2.0
    lo, hi = np.zeros(shape), np.ones(shape)
    x1 = hi - inv_phi * (hi - lo)
    x2 = lo + inv_phi * (hi - lo)
    f1, _ = at(row, x1)
    f2, _ = at(row, x2)
    for _ in range(steps):
        left = f1 <= f2
        new_hi = np.where(left, x2, hi)
        new_lo = np.where(left, lo, x1)
        nx1 = np.where(left, new_hi - inv_phi * (new_hi - new_lo), x2)
        nx2 = np.where(left, x1, new_lo + inv_phi * (new_hi - new_lo))
        probe = np.where(left, nx1, nx2)
        fp, _ = at(row, probe)
        f1, f2 = np.where(left, fp, f2), np.where(left, f1, fp)
        lo, hi, x1, x2 = new_lo, new_hi, nx1, nx2
    s = 0.5 * (lo + hi)
    d, nrm = at(row, s)
    for end in (0.0, 1.0):
        de, ne = at(row, np.full(shape, end))
        better = de < d
        d = np.where(better, de, d)
        s = np.where(better, end, s)
        nrm = np.where(better[..., None], ne, nrm)
    return s, d, nrm
