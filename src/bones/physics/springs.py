"""Spring chains: secondary motion of hair, tails, capes and ears on top of the animation.

``springs = Springs(skeleton, chains, ...)`` then, every frame, ``pose = springs.step(pose,
dt)`` with the animated pose of that frame (after sampling, mixing, IK and contacts, before
FK). Each simulated bone has a particle at the end of its segment (its tip, or the head of
the next bone of the chain); the particle lags behind the character's movement (inertia),
is pulled back toward where the animation puts it (stiffness), slows down (damping), and
feels gravity and wind; it stays at the segment's length from the bone's head and outside
colliders. The bones turn toward their particles; mix blends animation and simulation.

Two force laws, chosen per chain:

- ``"spine"``, the parameters of Spine 4.2's physics constraints: ``stiffness`` (1/s², the
  spring toward the animated place, per unit mass), ``damping`` (1/s: the velocity decays as
  exp(-damping t)), ``mass`` (> 0; stiffness and wind are forces divided by it), ``gravity``
  (an acceleration vector, units/s²), ``wind`` (a force vector), ``inertia`` (0..1: how much
  of the character's movement the particle resists; 0 follows it rigidly), ``limit`` (units/s:
  movement faster than this is carried along without lag, so a fast dash or a jump cut
  cannot whip the hair) and ``mix`` (0..1).
- ``"vrm"``, VRMC_springBone 1.0's joint settings: ``stiffness`` (the push toward the
  rest direction: parent world rotation · rest local rotation · rest bone axis, units/s),
  ``drag`` (dragForce, 0..1, the share of velocity lost per step at ``rate``), ``gravity``
  (gravityDir × gravityPower, units/s), ``hit_radius`` (hitRadius), ``centers`` and the
  sphere and capsule colliders; :func:`bones.physics.vrm.springs_from_vrm` builds them from
  a glTF file's extension as authored.

Time: the simulation runs at a fixed ``rate`` (steps per second, default 60) and the output
is interpolated between the last two steps, so the same motion at 30, 60 or 144 frames per
second, or slowed by a time scale (bullet time), gives the same result. Between frames the
animated input is interpolated too (heads linearly, segment directions at a constant turn).

State lives in the object: :meth:`reset` starts again from the next pose, :meth:`teleport`
moves the state with the character at the next step (no whip after a jump cut).
"""

from __future__ import annotations

import copy
import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.ik.chain import bone_id as _bone
from bones.math import quaternion as quat
from bones.physics import SimulationError
from bones.physics.colliders import (
    CAPSULE,
    COLUMNS,
    SPHERE,
    BoneCapsule,
    BoneCollider,
    BoneSphere,
    WorldCollider,
    pack,
    signed_distance,
)
from bones.pose.fk import fk
from bones.pose.pose import Pose
from bones.skeleton.skeleton import BoneKey, Skeleton

#: Force laws (see the module docstring).
MODELS = ("spine", "vrm")
#: Per-bone parameter columns of the kernels' rows; the last ones are derived once:
#: exp(-damping / rate), stiffness / mass, wind / mass (3) and the share of the carry frame's
#: movement the particles are carried with (1 - inertia, or 1 in a chain's center frame).
STIFFNESS, DAMPING, MASS, INERTIA, LIMIT, HIT_RADIUS, DRAG, VRM = range(8)
GRAVITY, WIND, MIX = 8, 11, 14
DECAY, STIFF_PER_MASS, WIND_PER_MASS, CARRY = 15, 16, 17, 20
PARAM_COLUMNS = 21
#: Columns of a frame's animated inputs per simulated bone (N, K, INPUT_COLUMNS): the head,
#: the segment (to the particle's place), the segment's length, the VRM stiffness direction
#: (parent world rotation · rest local rotation · rest bone axis, unit), and the frame the
#: chain's particles are carried with (an anchor's: pivot point and rotation).
HEAD, SEGMENT, LENGTH, STIFF_DIR, PIVOT, FRAME_TURN = 0, 3, 6, 7, 10, 13
INPUT_COLUMNS = 17
#: Rounds of sliding a particle out of colliders along its bone's length (a curved collider
#: or a second one can leave it inside after one); fewer where one moves nothing.
COLLIDE_ROUNDS = 4
#: At most this many steps run in one :meth:`Springs.step` (a frame longer than
#: MAX_STEPS / rate seconds, a hitch, drops the rest of its time rather than stalling).
MAX_STEPS = 120
#: The largest stiffness · step² / mass of the "spine" law (its Verlet steps stay stable
#: and within 1e-3 of the exact spring's phase well under this).
MAX_STIFF_STEP = 1.0
#: The runs of consecutive characters the kernels' parallel loops hand out (at most one per
#: character; each has its own row of scratch) and the characters a run steps together.
SCRATCH_BLOCKS, SCRATCH_LANES = 16, 8
#: At most this many particle steps (characters × bones × steps) run in NumPy while Numba is
#: not loaded.
NUMPY_MAX_WORK = 2048

ChainSpec = BoneKey | tuple[BoneKey, BoneKey] | tuple[BoneKey, BoneKey, BoneKey]
PerBone = float | ArrayLike | Mapping[BoneKey, Any]


class Springs:
    """Spring chains on `skeleton` (see the module docstring for the parameters' meaning).

    chains: each a bone (a chain of one), ``(root, tip)`` (the bones from root down to tip),
    or ``(root, tip, end)`` where the tip's segment ends at bone `end`'s head rather than at
    its own tip (glTF and VRM joints have no length: the chain's last joint only marks the
    end). Chains may not share bones.
    Per-bone parameters (stiffness, damping, mass, inertia, limit, drag, hit_radius, mix: a
    number, one value per simulated bone in :attr:`bone_names` order, or a mapping bone ->
    value for some bones, the others keeping the default); gravity and wind: a D-vector, or a
    mapping bone -> D-vector. model: "spine" or "vrm", or a mapping bone -> model.
    colliders: world colliders (:class:`~bones.physics.colliders.Plane`, ``Sphere``,
    ``Capsule``, ``Box``) and bone colliders (``BoneSphere``, ``BoneCapsule``); collider_groups:
    per chain, the indices of the colliders it meets (default: all).
    centers: per chain, None or a bone (VRM's ``center``) whose frame the chain is simulated
    in: its particles move rigidly with that bone's head and rotation, so inertia is
    measured in its space (default: each chain's inertia resists the movement and turn of
    its first bone's head and parent frame).
    rate: steps per second (> 0).

    In 2D the simulated bones' turns are added to their local angles: exact under parents
    whose world linear part is a rotation times a uniform scale, approximate under sheared or
    non-uniformly scaled parents (see :meth:`_output`). Shear passes through unchanged.

    ValueError names the parameter: unknown bones, a negative mass, radius or damping,
    stiffness < 0 or too stiff for the step (stiffness / mass / rate² > MAX_STIFF_STEP),
    inertia, mix or drag outside 0..1, a rate <= 0, colliders of no size or of the wrong
    dimension.
    """

    def __init__(self, skeleton: Skeleton, chains: Sequence[ChainSpec], *,
                 stiffness: PerBone = 100.0, damping: PerBone = 4.0, mass: PerBone = 1.0,
                 inertia: PerBone = 1.0, limit: PerBone = math.inf, drag: PerBone = 0.0,
                 hit_radius: PerBone = 0.0, mix: PerBone = 1.0,
                 gravity: ArrayLike | Mapping[BoneKey, ArrayLike] | None = None,
                 wind: ArrayLike | Mapping[BoneKey, ArrayLike] | None = None,
                 model: str | Mapping[BoneKey, str] = "spine",
                 colliders: Sequence[WorldCollider | BoneCollider] = (),
                 collider_groups: Sequence[Sequence[int]] | None = None,
                 centers: Sequence[BoneKey | None] | None = None,
                 rate: float = 60.0) -> None:
        self.skeleton = skeleton
        self.dim = skeleton.dim
        self._layout(chains)
        self.rate = _positive(rate, "rate")
        self.h = 1.0 / self.rate
        k = len(self.bone_ids)
        params = np.zeros((k, PARAM_COLUMNS))
        for column, value, name, lo, hi, default in (
                (STIFFNESS, stiffness, "stiffness", 0.0, math.inf, 100.0),
                (DAMPING, damping, "damping", 0.0, math.inf, 4.0),
                (MASS, mass, "mass", 0.0, math.inf, 1.0),
                (INERTIA, inertia, "inertia", 0.0, 1.0, 1.0),
                (LIMIT, limit, "limit", 0.0, math.inf, math.inf),
                (HIT_RADIUS, hit_radius, "hit_radius", 0.0, math.inf, 0.0),
                (DRAG, drag, "drag", 0.0, 1.0, 0.0),
                (MIX, mix, "mix", 0.0, 1.0, 1.0)):
            params[:, column] = self._per_bone(value, name, default, lo, hi)
        if (params[:, MASS] <= 0).any():
            i = int(np.flatnonzero(params[:, MASS] <= 0)[0])
            raise ValueError(f"mass of bone {self.bone_names[i]!r} must be > 0, got "
                             f"{params[i, MASS]}")
        params[:, GRAVITY:GRAVITY + 3] = self._vectors(gravity, "gravity")
        params[:, WIND:WIND + 3] = self._vectors(wind, "wind")
        params[:, VRM] = self._models(model)
        spine = params[:, VRM] == 0
        stiff = params[:, STIFFNESS] * self.h ** 2 / params[:, MASS]
        too = np.flatnonzero(spine & (stiff > MAX_STIFF_STEP))
        if too.size:
            i = int(too[0])
            raise ValueError(f"stiffness of bone {self.bone_names[i]!r} ({params[i, STIFFNESS]}) "
                             f"is too stiff for {self.rate} steps per second (stiffness / mass "
                             f"/ rate² must be <= {MAX_STIFF_STEP}): raise rate or lower it")
        params[:, DECAY] = np.exp(-params[:, DAMPING] * self.h)
        with np.errstate(over="ignore"):   # a tiny mass blows up, as it says, when stepped
            params[:, STIFF_PER_MASS] = params[:, STIFFNESS] / params[:, MASS]
            params[:, WIND_PER_MASS:WIND_PER_MASS + 3] = (params[:, WIND:WIND + 3]
                                                          / params[:, MASS, None])
        self._carry_frames(centers, params)
        self.params = params
        self._colliders(colliders, collider_groups)
        self._fused_layout()
        self._mix_default = params[:, MIX].copy()
        self._state: dict[str, Any] | None = None
        self._teleport: bool | tuple[NDArray, NDArray] = False
        self._spare: dict[str, NDArray] | None = None
        self._scratches: dict[str, NDArray] = {}
        #: "auto" (NumPy for small work while Numba is not loaded, else the kernels),
        #: "numpy" (the reference) or "numba".
        self.backend = "auto"

    @classmethod
    def from_vrm(cls, asset: Any, rate: float = 60.0) -> Springs:
        """The VRM spring bones an asset read from a glTF file carries (its
        ``extras["VRMC_springBone"]``, see :mod:`bones.physics.vrm`), as authored; ValueError
        where it carries none."""
        from bones.physics.vrm import EXTRAS_KEY, springs_from_vrm

        description = getattr(asset, "extras", {}).get(EXTRAS_KEY)
        if description is None:
            raise ValueError(f"the asset carries no {EXTRAS_KEY} spring bones")
        return springs_from_vrm(asset.skeleton, description, rate)

    # ----------------------------------------------------------------- set-up
    def _layout(self, chains: Sequence[ChainSpec]) -> None:
        sk = self.skeleton
        if isinstance(chains, (str, int, np.integer)) or not len(chains):
            raise ValueError("chains must be a non-empty list of bones, (root, tip) or "
                             "(root, tip, end) tuples")
        bones: dict[int, tuple[int, int]] = {}   # bone -> (chain, end)
        for c, spec in enumerate(chains):
            if isinstance(spec, (str, int, np.integer)):
                spec = (spec, spec)
            if not isinstance(spec, (tuple, list)) or len(spec) not in (2, 3):
                raise ValueError(f"chains[{c}] must be a bone, (root, tip) or (root, tip, end), "
                                 f"got {spec!r}")
            root = _bone(sk, spec[0], f"chains[{c}] root")
            tip = _bone(sk, spec[1], f"chains[{c}] tip")
            try:
                ids = list(sk.chain(root, tip))
            except ValueError as e:
                raise ValueError(f"chains[{c}]: {e}") from None
            end = -1
            if len(spec) == 3:
                end = _bone(sk, spec[2], f"chains[{c}] end")
                if sk.parents[end] != tip:
                    raise ValueError(f"chains[{c}] end {sk.names[end]!r} must be a child of "
                                     f"the tip {sk.names[tip]!r}")
            for n, b in enumerate(ids):
                if b in bones:
                    raise ValueError(f"chains[{c}]: bone {sk.names[b]!r} is in another chain")
                bones[b] = (c, ids[n + 1] if n + 1 < len(ids) else end)
        order = sorted(bones)
        self.bone_ids = np.array(order, dtype=np.int64)
        self.bone_names = tuple(sk.names[b] for b in order)
        self.n_chains = len(chains)
        self.chain_of = np.array([bones[b][0] for b in order], dtype=np.int64)
        self.ends = np.array([bones[b][1] for b in order], dtype=np.int64)
        position = {b: k for k, b in enumerate(order)}
        self.parents = np.array([position.get(int(sk.parents[b]), -1) for b in order],
                                dtype=np.int64)
        anchors = np.arange(len(order))
        for k in range(len(order)):
            if self.parents[k] >= 0:
                anchors[k] = anchors[self.parents[k]]
        self.anchors = anchors.astype(np.int64)
        self.frames = np.array([int(sk.parents[b]) for b in order], dtype=np.int64)

    def _carry_frames(self, centers: Sequence[BoneKey | None] | None, params: NDArray) -> None:
        """Per simulated bone: the bones whose head (pivots) and world rotation (carriers,
        -1 the identity) its chain is carried with, the CARRY share, and the rest direction
        of its segment in its parent's frame (rest_dirs (K, 3), unit)."""
        sk = self.skeleton
        self.pivots = self.bone_ids.copy()
        self.carriers = self.frames.copy()
        params[:, CARRY] = 1.0 - params[:, INERTIA]
        if centers is not None:
            if len(centers) != self.n_chains:
                raise ValueError(f"centers must have one entry per chain ({self.n_chains}), "
                                 f"got {len(centers)}")
            for c, center in enumerate(centers):
                if center is None:
                    continue
                b = _bone(sk, center, f"centers[{c}]")
                mine = self.chain_of == c
                self.pivots[mine] = b
                self.carriers[mine] = b
                params[mine, CARRY] = 1.0
        offsets = np.zeros((len(self.bone_ids), 3))
        offsets[:, 0] = 1.0
        d = self.dim
        has = self.ends >= 0
        ends = self.ends[has]
        offsets[has, :d] = sk.rest_translation[ends]
        offsets[has, 0] += sk.rest_length[self.bone_ids[has]]
        offsets[:, :d] *= sk.rest_scale[self.bone_ids]
        if d == 3:
            offsets = quat.rotate_vectors(sk.rest_rotation[self.bone_ids], offsets)
        else:
            a = sk.rest_rotation[self.bone_ids]
            c, s_ = np.cos(a), np.sin(a)
            offsets[:, :2] = np.stack([c * offsets[:, 0] - s_ * offsets[:, 1],
                                       s_ * offsets[:, 0] + c * offsets[:, 1]], -1)
        size = np.linalg.norm(offsets, axis=-1, keepdims=True)
        self.rest_dirs = np.where(size > 1e-300, offsets / np.where(size > 1e-300, size, 1.0),
                                  [1.0, 0.0, 0.0])

    def _per_bone(self, value: PerBone, name: str, default: float, lo: float, hi: float
                  ) -> NDArray[np.float64]:
        k = len(self.bone_ids)
        if isinstance(value, Mapping):
            out = np.full(k, default)
            for key, v in value.items():
                out[self._position(key, name)] = _number(v, name)
        else:
            arr = np.asarray(value, dtype=np.float64) if not isinstance(value, str) else None
            if arr is None or arr.shape not in ((), (k,)):
                raise ValueError(f"{name} must be a number, {k} numbers or a mapping bone -> "
                                 f"number, got {value!r}"[:200])
            out = np.broadcast_to(arr, (k,)).copy()
        bad = np.flatnonzero(np.isnan(out) | (out < lo) | (out > hi)
                             | (np.isinf(out) & (name != "limit")))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"{name} of bone {self.bone_names[i]!r} must be within "
                             f"[{lo}, {hi}], got {out[i]}")
        return out

    def _position(self, key: BoneKey, what: str) -> int:
        b = _bone(self.skeleton, key, what)
        hits = np.flatnonzero(self.bone_ids == b)
        if not hits.size:
            raise ValueError(f"{what}: bone {self.skeleton.names[b]!r} is not in a chain")
        return int(hits[0])

    def _vectors(self, value: ArrayLike | Mapping[BoneKey, ArrayLike] | None, name: str
                 ) -> NDArray[np.float64]:
        k, d = len(self.bone_ids), self.dim
        out = np.zeros((k, 3))
        items: list[tuple[slice | int, Any]]
        if value is None:
            items = []
        elif isinstance(value, Mapping):
            items = [(self._position(key, name), v) for key, v in value.items()]
        else:
            items = [(slice(None), value)]
        for where, v in items:
            arr = np.asarray(v, dtype=np.float64)
            if arr.shape != (d,) or not np.isfinite(arr).all():
                raise ValueError(f"{name} must be a finite {d}-vector, got {v!r}"[:200])
            out[where, :d] = arr
        return out

    def _models(self, model: str | Mapping[BoneKey, str]) -> NDArray[np.float64]:
        out = np.zeros(len(self.bone_ids))
        items = model.items() if isinstance(model, Mapping) else [(None, model)]
        for key, m in items:
            if m not in MODELS:
                raise ValueError(f"model must be one of {', '.join(MODELS)}, got {m!r}")
            where = slice(None) if key is None else self._position(key, "model")
            out[where] = MODELS.index(m)
        return out

    def _colliders(self, colliders: Sequence[WorldCollider | BoneCollider],
                   groups: Sequence[Sequence[int]] | None) -> None:
        colliders = tuple(colliders)
        world = [c for c in colliders if not isinstance(c, (BoneSphere, BoneCapsule))]
        self._world_rows = pack(world, self.dim) if world else np.zeros((0, COLUMNS))
        self._world_at = [i for i, c in enumerate(colliders)
                          if not isinstance(c, (BoneSphere, BoneCapsule))]
        bone_colliders = [(i, c) for i, c in enumerate(colliders)
                          if isinstance(c, (BoneSphere, BoneCapsule))]
        self._bone_at = [i for i, _ in bone_colliders]
        rows = []
        for i, c in bone_colliders:
            b = _bone(self.skeleton, c.bone, f"colliders[{i}] bone")
            for what, v in (("offset", c.offset), ("tail", getattr(c, "tail", c.offset))):
                if len(v) != self.dim:
                    raise ValueError(f"colliders[{i}] {what} must be a {self.dim}-vector")
            tail = c.tail if isinstance(c, BoneCapsule) else c.offset
            rows.append((b, c.offset, tail, c.radius, isinstance(c, BoneCapsule)))
        self._bone_rows = rows
        self.colliders = colliders
        order = self._world_at + self._bone_at    # packed column order -> collider index
        mask = np.ones((self.n_chains, len(colliders)), dtype=np.bool_)
        if groups is not None:
            if len(groups) != self.n_chains:
                raise ValueError(f"collider_groups must have one list per chain "
                                 f"({self.n_chains}), got {len(groups)}")
            mask[:] = False
            for c, group in enumerate(groups):
                for g in group:
                    if isinstance(g, bool) or not isinstance(g, (int, np.integer)) \
                            or not 0 <= g < len(colliders):
                        raise ValueError(f"collider_groups[{c}]: {g!r} is not a collider index")
                    mask[c, g] = True
        self._mask = np.ascontiguousarray(mask[:, order]) if order else \
            np.zeros((self.n_chains, 0), dtype=np.bool_)

    def _fused_layout(self) -> None:
        """What the one-pass kernel ``frame`` reads: the bones whose world transforms the
        springs need (the chains, their segments' ends, frames, pivots, carriers and collider
        bones, and every bone above them), parents first, as _need = (need (M,), their
        parents' places in it (-1 a root), their flags, slots (K, 5): the places of each
        simulated bone, its end, frame, pivot and carrier (-1 none)); _bone_shapes =
        (places (B,), rows (B, 8): kind, offset (3), tail (3), radius) of the bone
        colliders; _moving (C,) the packed colliders that move (the bone ones)."""
        sk = self.skeleton
        used = [self.bone_ids, self.ends, self.frames, self.pivots, self.carriers,
                np.array([b for b, *_ in self._bone_rows], dtype=np.int64)]
        wanted = set(int(b) for a in used for b in a if b >= 0)
        for b in list(wanted):
            p = int(sk.parents[b])
            while p >= 0 and p not in wanted:
                wanted.add(p)
                p = int(sk.parents[p])
        need = np.array(sorted(wanted), dtype=np.int64)
        place = np.full(sk.n_bones + 1, -1, dtype=np.int64)    # place[-1] stays -1
        place[need] = np.arange(len(need))
        if (place[sk.parents[need]] >= np.arange(len(need))).any():
            raise AssertionError("skeleton bones must come after their parents")
        slots = np.stack([place[a] for a in used[:5]], axis=1)
        shapes = np.zeros((len(self._bone_rows), 8))
        for c, (_, offset, tail, radius, capsule) in enumerate(self._bone_rows):
            shapes[c, 0] = CAPSULE if capsule else SPHERE
            shapes[c, 1:1 + self.dim] = offset
            shapes[c, 4:4 + self.dim] = tail
            shapes[c, 7] = radius
        self._need = (need, place[sk.parents[need]], np.ascontiguousarray(
            sk.flags[need], dtype=np.int64), np.ascontiguousarray(slots))
        self._bone_shapes = (place[used[5]], shapes)
        self._moving = np.arange(len(self._world_rows) + len(self._bone_rows)) >= len(
            self._world_rows)

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Start again: the next :meth:`step` puts every particle where the animation puts
        it, at rest."""
        self._state = None

    def teleport(self, offset: ArrayLike | None = None,
                 rotation: float | ArrayLike | None = None) -> None:
        """The character jumps between the last frame and the next: the next :meth:`step`
        carries the springs' state (particles, velocities, the frames it interpolates from)
        with the jump instead of simulating it, so nothing whips.

        offset: the jump, a world D-vector, and rotation (radians in 2D, a unit quaternion in
        3D) a turn about the world origin applied before it (p -> rotation p + offset); the
        same for every character of the batch. Without them each chain is carried rigidly
        with its first bone's head and parent frame from the last frame to the next (the
        jump then also drops that frame's own movement).
        """
        if offset is None and rotation is None:
            self._teleport = True
            return
        d = self.dim
        t = np.zeros(3)
        if offset is not None:
            v = np.asarray(offset, dtype=np.float64)
            if v.shape != (d,) or not np.isfinite(v).all():
                raise ValueError(f"offset must be a finite {d}-vector, got {offset!r}"[:200])
            t[:d] = v
        q = np.array([1.0, 0.0, 0.0, 0.0])
        if rotation is not None:
            if d == 2:
                a = _number(rotation, "rotation")
                q = np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)])
            else:
                q = np.asarray(rotation, dtype=np.float64)
                if q.shape != (4,) or not np.isfinite(q).all() or np.linalg.norm(q) < 1e-12:
                    raise ValueError(f"rotation must be a non-zero quaternion, got {rotation!r}")
                q = q / np.linalg.norm(q)
        self._teleport = (q, t)

    @property
    def particles(self) -> NDArray[np.float64] | None:
        """The particles at the last step, (N, K, D) world points (None before the first
        step)."""
        return None if self._state is None else self._state["x"][..., :self.dim].copy()

    # ----------------------------------------------------------------- stepping
    def step(self, pose: Pose, dt: float, *, time_scale: float = 1.0,
             mix: float | ArrayLike | None = None, mixer: Any = None) -> Pose:
        """The pose of this frame with the chains' rotations simulated.

        pose: the animated pose of the frame, batch shape (...) (the same for every call
        until :meth:`reset`); dt: seconds since the last frame (> 0); time_scale (>= 0) or a
        :class:`bones.Mixer` whose ``time_scale`` (0 while paused) multiplies dt: bullet time
        slows the simulation exactly as the animation. mix: 0..1, a number or (...) or
        (..., K) values keyed per frame, replacing the bones' mix for this call.

        The simulation advances by dt · time_scale in steps of 1 / rate; the result is
        interpolated between the last two steps. SimulationError (naming the bone) where a
        particle leaves the finite numbers; the pose is then not returned. ValueError where
        a number the springs read (their chains' bones and those above them) is not finite;
        the springs are then reset.

        The result's rotation is a new array; in 3D (on the Numba kernels) its other fields
        are `pose`'s own arrays, not copies (copy them before changing them in place).
        """
        dt = _positive(dt, "dt")
        scale = _number(time_scale, "time_scale")
        if scale < 0 or not math.isfinite(scale):
            raise ValueError(f"time_scale must be finite and >= 0, got {time_scale!r}")
        if mixer is not None:
            scale *= 0.0 if mixer.paused else float(mixer.time_scale)
        _check_fits(self.skeleton, pose)
        n = int(np.prod(pose.shape, dtype=np.int64))
        if self.dim == 3 and not self._numpy(n * len(self.bone_ids)):
            return self._step_fused(pose, dt * scale, mix)
        flat, shape = flat_pose(self.skeleton, pose)
        world = fk(self.skeleton, flat)
        frame = self._frame_inputs(world, flat)
        state = self._state
        if state is None:
            state = self._state = self._initial(frame)
            self._teleport = False
            return self._output(flat, self._corrections(state, frame, self._mixes(mix, n, shape)),
                                shape)
        self._check_batch(n)
        if self._teleport is not False:
            self._move_with(state, frame, self._teleport)
        self._teleport = False
        weights = self._schedule(state, dt * scale)
        if len(weights):
            self._advance(state, frame, weights)
        self._keep(state, frame, dt * scale)
        mixes = self._mixes(mix, n, shape)
        corr = self._corrections(state, frame, mixes)
        return self._output(flat, corr, shape)

    def _check_batch(self, n: int) -> None:
        """ValueError where a batch of n characters follows steps of another batch size."""
        state = self._state
        if state is not None and state["x"].shape[0] != n:
            raise ValueError(f"pose batch of {n} after steps of {state['x'].shape[0]}: "
                             "call reset() first")

    def _schedule(self, state: dict[str, Any], span: float) -> NDArray[np.float64]:
        """The steps a frame of `span` seconds runs: their weights (S, 4) (see
        :func:`_weights`; S may be 0), with the state's time left over updated."""
        elapsed = state["acc"] + span
        steps = min(int(elapsed // self.h), MAX_STEPS)
        first = self.h - state["acc"]
        if steps < MAX_STEPS:
            state["acc"] = elapsed - steps * self.h
            ends = np.minimum((first + self.h * np.arange(steps)) / span, 1.0) if steps \
                else np.zeros(0)
        else:   # a hitch: the steps it runs spread over the frame, ending at its end
            state["acc"] = 0.0
            ends = np.arange(1, steps + 1) / steps
        return _weights(ends, state["span"] / span if steps and state["older"] is not None
                        else 0.0)

    def _keep(self, state: dict[str, Any], frame: dict[str, NDArray], span: float) -> None:
        """After a frame's steps: it becomes the state's last frame, the one before its
        second last, and the dropped one's buffers the next frame's."""
        dropped = state["older"]
        self._spare = dropped if dropped is not state["frame"] else None
        state["older"], state["span"] = state["frame"], span
        state["frame"] = frame

    def _step_fused(self, pose: Pose, span: float, mix: float | ArrayLike | None) -> Pose:
        """:meth:`step` of a 3D pose in one kernel pass per character (the chains' world
        transforms computed from the local pose, no FK of the rest, no copies): the output
        shares every field but rotation with `pose`."""
        from bones.physics import _spring_kernels

        sk, shape = self.skeleton, pose.shape
        n, j, k = int(np.prod(shape, dtype=np.int64)), sk.n_bones, len(self.bone_ids)
        local = [np.ascontiguousarray(a.reshape(n, *a.shape[len(shape):]), dtype=np.float64)
                 for a in (pose.translation, pose.rotation, pose.scale, pose.length)]
        self._check_batch(n)
        frame = self._frame_buffers(n, k)
        out = np.empty((n, j, 4))
        mixes = self._mixes(mix, n, shape)
        failed = self._scratch("failed", (n,), np.int64)
        state = self._state
        none = np.zeros((0, 4))

        def run(read: bool, weights: NDArray, write: bool) -> None:
            st = state if state is not None else self._initial(frame)
            before = st["frame"]
            older = st["older"] or before
            alpha = st["acc"] / self.h
            _spring_kernels.frame(
                n * k * max(len(weights), 1), read, write, *local, *self._need,
                self.bone_ids, self.rest_dirs, *self._bone_shapes, len(self._world_rows),
                older["inputs"], before["inputs"], frame["inputs"], frame["frame_rotation"],
                before["colliders"], frame["colliders"], self._moving, self._mask,
                self.chain_of, self.parents, self.anchors, self.params, weights, self.h,
                st["x"], st["xp"], st["last"], st["last_turn"], st["d_prev"], st["d_cur"],
                alpha, mixes, out, *self._thread_scratch(n, k), failed)
            self._failures(failed, pose)

        first = state is None
        if first or self._teleport is not False:
            run(True, none, False)
            if state is None:
                state = self._state = self._initial(frame)
                weights = none
            else:
                self._move_with(state, frame, self._teleport)
                weights = self._schedule(state, span)
            self._teleport = False
            run(False, weights, True)
        else:
            run(True, self._schedule(state, span), True)
        if not first:
            self._keep(state, frame, span)
        result = copy.copy(pose)      # the other fields shared, not copied
        result.rotation = out.reshape(*shape, j, 4)
        return result

    def _failures(self, failed: NDArray[np.int64], pose: Pose) -> None:
        """The errors a kernel pass left in `failed` (see the kernel ``frame``), raised."""
        worst = failed.min()
        bad = failed[failed >= 0]
        if worst >= -1 and not bad.size:
            return
        self._state = None
        if worst == -2:
            for field in ("translation", "rotation", "scale", "length"):
                if not np.isfinite(getattr(pose, field)).all():
                    raise ValueError(f"pose {field} is not finite; the springs were reset")
            raise ValueError("pose transforms overflow the finite numbers; the springs were "
                             "reset")
        character = int(np.flatnonzero(failed >= 0)[0])
        raise SimulationError(f"spring bone {self.bone_names[int(bad[0])]!r} of character "
                              f"{character} blew up (its particle is not finite); the "
                              "springs were reset")

    def _mixes(self, mix: float | ArrayLike | None, n: int, shape: tuple[int, ...]
               ) -> NDArray[np.float64]:
        k = len(self.bone_ids)
        if mix is None:
            return np.broadcast_to(self._mix_default, (n, k))
        m = np.asarray(mix, dtype=np.float64)
        if m.shape == (*shape, k):
            m = m.reshape(n, k)
        elif m.shape in ((), shape):
            m = np.broadcast_to(m.reshape(-1, 1) if m.ndim else m, (n, k))
        else:
            raise ValueError(f"mix must be a number, shape {shape} or {(*shape, k)}, got "
                             f"{m.shape}")
        if not ((m >= 0) & (m <= 1)).all():
            raise ValueError("mix must be within [0, 1]")
        return np.ascontiguousarray(m)

    def _frame_buffers(self, n: int, k: int) -> dict[str, NDArray[np.float64]]:
        """Arrays for a frame's inputs, frame rotations and packed colliders (the world
        ones filled in): those of the frame the last step let go of where they fit (fresh
        large buffers cost a page fault per page), else new ones."""
        spare, self._spare = self._spare, None
        if spare is not None and spare["inputs"].shape == (n, k, INPUT_COLUMNS):
            return spare
        rows = np.empty((n, len(self._world_rows) + len(self._bone_rows), COLUMNS))
        rows[:, :len(self._world_rows)] = self._world_rows
        return {"inputs": np.empty((n, k, INPUT_COLUMNS)),
                "frame_rotation": np.empty((n, k, 4)), "colliders": rows}

    def _scratch(self, name: str, shape: tuple[int, ...], dtype: type = np.float64
                 ) -> NDArray[Any]:
        """A scratch array kept between steps (the kernels overwrite it before reading)."""
        a = self._scratches.get(name)
        if a is None or a.shape != shape:
            a = self._scratches[name] = np.empty(shape, dtype=dtype)
        return a

    def _thread_scratch(self, n: int, k: int) -> tuple[NDArray[np.float64], ...]:
        """Scratch of the kernels ``frame`` and ``advance`` for n characters, one row per
        block of characters (see the kernels' module): wpos, wrot, wscale, waxis, wlin,
        work, rows, corr."""
        t, b, m = min(n, SCRATCH_BLOCKS), SCRATCH_LANES, len(self._need[0])
        return (self._scratch("wpos", (t, b, m, 3)), self._scratch("wrot", (t, b, m, 4)),
                self._scratch("wscale", (t, b, m)), self._scratch("waxis", (t, b, m, 3)),
                self._scratch("wlin", (t, b, m, 3, 3)), self._scratch("work", (t, b, k, 16)),
                self._scratch("rows", (t, 12)), self._scratch("corr", (t, b, k, 4)))

    def _frame_inputs(self, world: NDArray[np.float64], local: Pose
                      ) -> dict[str, NDArray[np.float64]]:
        """A frame's animated inputs: "inputs" (N, K, INPUT_COLUMNS), "frame_rotation"
        (N, K, 4) and the packed "colliders" (N, C, 12), from the world matrices and the flat
        local pose."""
        n = world.shape[0]
        length = local.length
        k = len(self.bone_ids)
        if self._numpy(n * k):
            packed, frame_rotation = inputs_numpy(world, length, self.bone_ids, self.ends,
                                                  self.frames, self.pivots, self.carriers,
                                                  self.rest_dirs)
        else:
            from bones.physics import _spring_kernels

            spare = self._frame_buffers(n, k)
            packed, frame_rotation = spare["inputs"], spare["frame_rotation"]
            _spring_kernels.inputs(n * k, world, np.ascontiguousarray(length), self.bone_ids,
                                   self.ends, self.frames, self.pivots, self.carriers,
                                   self.rest_dirs, packed, frame_rotation)
        return {"inputs": packed, "frame_rotation": frame_rotation,
                "colliders": self._collider_rows(world)}

    def _numpy(self, work: int) -> bool:
        """Whether `work` particle steps run on the NumPy reference (see :attr:`backend`)."""
        if self.backend == "auto":
            return work <= NUMPY_MAX_WORK and "numba" not in sys.modules
        if self.backend not in ("numpy", "numba"):
            raise ValueError(f"backend must be auto, numpy or numba, got {self.backend!r}")
        return self.backend == "numpy"

    def _collider_rows(self, world: NDArray[np.float64]) -> NDArray[np.float64]:
        """Packed colliders (N, C, 12) at this frame: world ones as given, bone ones placed
        by their bones' world matrices."""
        n, dim = world.shape[0], self.dim
        c_world = len(self._world_rows)
        out = np.empty((n, c_world + len(self._bone_rows), COLUMNS))
        out[:, :c_world] = self._world_rows
        for c, (b, offset, tail, radius, capsule) in enumerate(self._bone_rows):
            m = world[:, b]
            a = np.zeros((n, 3))
            t = np.zeros((n, 3))
            a[:, :dim] = m[:, :dim, :dim] @ np.asarray(offset) + m[:, :dim, dim]
            t[:, :dim] = m[:, :dim, :dim] @ np.asarray(tail) + m[:, :dim, dim]
            row = out[:, c_world + c]
            row[:, 0] = 2 if capsule else 1
            row[:, 1:4] = a
            row[:, 4:7] = t
            row[:, 7] = radius
            row[:, 8:12] = (1.0, 0.0, 0.0, 0.0)
        return out

    def _initial(self, frame: dict[str, NDArray]) -> dict[str, Any]:
        inputs = frame["inputs"]
        n, k = inputs.shape[:2]
        tips = inputs[..., HEAD:HEAD + 3] + inputs[..., SEGMENT:SEGMENT + 3]
        ident = np.zeros((n, k, 4))
        ident[..., 0] = 1.0
        return {"x": tips.copy(), "xp": tips.copy(),
                "last": inputs[..., PIVOT:PIVOT + 3].copy(),
                "last_turn": inputs[..., FRAME_TURN:FRAME_TURN + 4].copy(),
                "d_prev": ident.copy(), "d_cur": ident, "acc": 0.0, "frame": frame,
                "older": None, "span": 0.0}

    def _move_with(self, state: dict[str, Any], frame: dict[str, NDArray],
                   jump: bool | tuple[NDArray, NDArray]) -> None:
        """Carry the state over a jump: by the given (rotation, offset), or rigidly with each
        chain's anchor from the last frame to this one."""
        if jump is True:
            before = state["frame"]["inputs"][:, self.anchors]
            after = frame["inputs"][:, self.anchors]
            rel = quat.multiply(after[..., FRAME_TURN:FRAME_TURN + 4],
                                quat.conjugate(before[..., FRAME_TURN:FRAME_TURN + 4]))
            shift = after[..., PIVOT:PIVOT + 3] - quat.rotate_vectors(
                rel, before[..., PIVOT:PIVOT + 3])
            state["older"] = None
            state["frame"] = frame
        else:
            rel, shift = jump
            for key in ("frame", "older"):
                if state[key] is not None:
                    state[key] = self._moved_inputs(state[key], rel, shift)
        for key in ("x", "xp", "last"):
            state[key] = quat.rotate_vectors(rel, state[key]) + shift
        for key in ("d_prev", "d_cur"):
            state[key] = quat.multiply(quat.multiply(rel, state[key]), quat.conjugate(rel))
        state["last_turn"] = quat.multiply(rel, state["last_turn"])
        if jump is True:
            state["last"] = frame["inputs"][..., PIVOT:PIVOT + 3].copy()
            state["last_turn"] = frame["inputs"][..., FRAME_TURN:FRAME_TURN + 4].copy()

    def _moved_inputs(self, inputs: dict[str, NDArray], rel: NDArray, shift: NDArray
                      ) -> dict[str, NDArray]:
        """A frame's inputs as if the character had stood moved by (rel, shift) then: heads,
        segments, directions, carry frames, parent frames and the bone colliders (world
        colliders stay)."""
        packed = inputs["inputs"].copy()
        for c in (HEAD, PIVOT):
            packed[..., c:c + 3] = quat.rotate_vectors(rel, packed[..., c:c + 3]) + shift
        for c in (SEGMENT, STIFF_DIR):
            packed[..., c:c + 3] = quat.rotate_vectors(rel, packed[..., c:c + 3])
        packed[..., FRAME_TURN:FRAME_TURN + 4] = quat.multiply(
            rel, packed[..., FRAME_TURN:FRAME_TURN + 4])
        out = {"inputs": packed, "frame_rotation": quat.multiply(rel, inputs["frame_rotation"])}
        rows = inputs["colliders"].copy()
        bone = slice(len(self._world_rows), None)
        for a in (slice(1, 4), slice(4, 7)):
            rows[:, bone, a] = quat.rotate_vectors(rel, rows[:, bone, a]) + shift
        out["colliders"] = rows
        return out

    def _advance(self, state: dict[str, Any], frame: dict[str, NDArray],
                 weights: NDArray[np.float64]) -> None:
        before = state["frame"]
        older = state["older"] or before
        n, k = frame["inputs"].shape[:2]
        failed = np.full(n, -1, dtype=np.int64)
        args = (older["inputs"], before["inputs"], frame["inputs"],
                before["colliders"], frame["colliders"],
                np.any(before["colliders"] != frame["colliders"], axis=(0, 2)), self._mask,
                self.chain_of,
                self.parents, self.anchors, self.params, weights, self.h, state["x"],
                state["xp"], state["last"], state["last_turn"], state["d_prev"],
                state["d_cur"])
        if self._numpy(n * k * len(weights)):
            advance_numpy(*args, failed)
        else:
            from bones.physics import _spring_kernels

            scratch = self._thread_scratch(n, k)
            _spring_kernels.advance(n * k * len(weights), *args, scratch[5], scratch[6], failed)
        bad = failed[failed >= 0]
        if bad.size:
            character = int(np.flatnonzero(failed >= 0)[0])
            self._state = None
            raise SimulationError(f"spring bone {self.bone_names[int(bad[0])]!r} of character "
                                  f"{character} blew up (its particle is not finite); the "
                                  "springs were reset")

    def _corrections(self, state: dict[str, Any], frame: dict[str, NDArray],
                     mixes: NDArray[np.float64]) -> NDArray[np.float64]:
        n, k = frame["inputs"].shape[:2]
        alpha = state["acc"] / self.h
        out = self._scratch("corrections", (n, k, 4))
        args = (state["d_prev"], state["d_cur"], self.parents, frame["frame_rotation"],
                alpha, np.ascontiguousarray(mixes), out)
        if self._numpy(n * k):
            corrections_numpy(*args)
        else:
            from bones.physics import _spring_kernels

            _spring_kernels.corrections(n * k, *args, np.full(n, -1, dtype=np.int64))
        return out

    def _output(self, flat: Pose, corr: NDArray[np.float64], shape: tuple[int, ...]) -> Pose:
        """The output pose: the corrections (..., B, 4) turned onto the simulated bones' local
        rotations, every other field (shear included) as in `flat`. In 2D the correction's
        angle is added to the local angle, which turns the bone's world direction by that
        angle exactly where its parent's world linear part is a rotation times a uniform
        scale; under a non-uniformly scaled or sheared parent (or a sheared simulated bone)
        the turn is approximate: the simulated direction is met to first order in the
        parent's anisotropy, not exactly."""
        ids = self.bone_ids
        rotation = flat.rotation
        if self.dim == 2:
            rotation[:, ids] += 2.0 * np.arctan2(corr[..., 3], corr[..., 0])
        else:
            turned = quat.multiply(corr, rotation[:, ids])
            rotation[:, ids] = quat.align_signs(rotation[:, ids], turned)
        j, d = self.skeleton.n_bones, self.dim
        rot = (*shape, j) if d == 2 else (*shape, j, 4)
        out = Pose.__new__(Pose)
        out.translation = flat.translation.reshape(*shape, j, d)
        out.rotation = rotation.reshape(rot)
        out.scale = flat.scale.reshape(*shape, j, d)
        out.length = flat.length.reshape(*shape, j)
        shear = getattr(flat, "given_shear", None)
        if shear is not None:
            out.shear = shear.reshape(*shape, j, 2)
        return out


def _weights(ends: NDArray[np.float64], back: float) -> NDArray[np.float64]:
    """Per step (S, 4): where in the frame it ends (fraction f of the frame) and the weights
    of the inputs one frame back, at the frame's start and at its end there: the quadratic
    through the three frames (the one before lying `back` frame lengths before the start),
    or the straight line between the last two where `back` is 0 (no frame before)."""
    f = np.asarray(ends, dtype=np.float64)
    out = np.zeros((len(f), 4))
    out[:, 0] = f
    if back <= 0.0:
        out[:, 2], out[:, 3] = 1.0 - f, f
        return out
    t0, t1, t2 = -back, 0.0, 1.0
    out[:, 1] = (f - t1) * (f - t2) / ((t0 - t1) * (t0 - t2))
    out[:, 2] = (f - t0) * (f - t2) / ((t1 - t0) * (t1 - t2))
    out[:, 3] = (f - t0) * (f - t1) / ((t2 - t0) * (t2 - t1))
    return out


def _number(value: Any, name: str) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def _positive(value: Any, name: str) -> float:
    v = _number(value, name)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


def _check_fits(skeleton: Skeleton, pose: Pose) -> None:
    if pose.dim != skeleton.dim or pose.n_bones != skeleton.n_bones:
        raise ValueError(f"pose ({pose.dim}D, {pose.n_bones} bones) does not fit the skeleton "
                         f"({skeleton.dim}D, {skeleton.n_bones} bones)")


def flat_pose(skeleton: Skeleton, pose: Pose) -> tuple[Pose, tuple[int, ...]]:
    """A copy of the pose as a batch of N, and its batch shape; ValueError where it does not
    fit the skeleton or is not finite."""
    _check_fits(skeleton, pose)
    shape = pose.shape
    n = int(np.prod(shape, dtype=np.int64))
    j, d = skeleton.n_bones, skeleton.dim
    for field in ("translation", "rotation", "scale", "length"):
        if not np.isfinite(getattr(pose, field)).all():
            raise ValueError(f"pose {field} is not finite")
    out = Pose.__new__(Pose)
    out.translation = pose.translation.reshape(n, j, d).copy()
    out.rotation = pose.rotation.reshape((n, j) if d == 2 else (n, j, 4)).copy()
    out.scale = pose.scale.reshape(n, j, d).copy()
    out.length = pose.length.reshape(n, j).copy()
    shear = getattr(pose, "given_shear", None)     # 2D shear, where poses carry one
    if shear is not None:
        out.shear = shear.reshape(n, j, 2).copy()
    return out, shape


# --------------------------------------------------------------------- NumPy references
def _arc(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The shortest turns taking directions a to b (..., 3) -> (..., 4), as the kernels'
    ``arc``."""
    na = np.linalg.norm(a, axis=-1)
    nb = np.linalg.norm(b, axis=-1)
    safe = np.where((na > 1e-300) & (nb > 1e-300), na * nb, 1.0)
    d = np.einsum("...i,...i->...", a, b) / safe
    c = np.cross(a, b) / safe[..., None]
    q = np.concatenate([(1.0 + d)[..., None], c], axis=-1)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    q = q / np.where(norm > 0, norm, 1.0)
    # opposite directions: a half turn about the perpendicular nearest +z (else +x)
    ref = np.where((np.abs(a[..., 2]) < 0.9 * na)[..., None], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    p = ref - a * (np.einsum("...i,...i->...", ref, a) / np.where(na > 0, na * na, 1.0))[
        ..., None]
    p = p / np.maximum(np.linalg.norm(p, axis=-1, keepdims=True), 1e-300)
    half = np.concatenate([np.zeros((*p.shape[:-1], 1)), p], axis=-1)
    q = np.where((d < -1.0 + 1e-12)[..., None], half, q)
    ident = np.zeros(q.shape)
    ident[..., 0] = 1.0
    return np.where(((na < 1e-300) | (nb < 1e-300))[..., None], ident, q)


def _on_sphere_np(x: NDArray, centre: NDArray, fallback: NDArray, length: NDArray) -> NDArray:
    v = x - centre
    n = np.linalg.norm(v, axis=-1)
    v = np.where((n < 1e-300)[..., None], fallback, v)
    n = np.linalg.norm(v, axis=-1)
    return centre + v * (length / np.where(n < 1e-300, 1.0, n))[..., None]


def _rotations_np(world: NDArray[np.float64], bones: NDArray[np.int64]) -> NDArray[np.float64]:
    """The unit world rotations (N, len(bones), 4) of the bones (columns normalised), the
    identity where a bone is < 0."""
    dim = world.shape[-1] - 1
    lin = world[:, np.maximum(bones, 0)][..., :dim, :dim]
    if dim == 2:
        a = np.arctan2(lin[..., 1, 0], lin[..., 0, 0])
        rot = np.stack([np.cos(0.5 * a), 0 * a, 0 * a, np.sin(0.5 * a)], -1)
    else:
        cols = np.linalg.norm(lin, axis=-2, keepdims=True)
        rot = quat.from_matrix(lin / np.where(cols > 1e-300, cols, 1.0))
    rot[:, bones < 0] = (1.0, 0.0, 0.0, 0.0)
    return rot


def inputs_numpy(world: NDArray[np.float64], length: NDArray[np.float64],
                 ids: NDArray[np.int64], ends: NDArray[np.int64], frames: NDArray[np.int64],
                 pivots: NDArray[np.int64], carriers: NDArray[np.int64],
                 rest_dirs: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The NumPy reference of the kernel ``inputs``: (inputs, frame_rotation)."""
    n, dim = world.shape[0], world.shape[-1] - 1
    out = np.zeros((n, len(ids), INPUT_COLUMNS))
    w = world[:, ids]
    heads = np.zeros((n, len(ids), 3))
    heads[..., :dim] = w[..., :dim, dim]
    tips = heads.copy()
    tips[..., :dim] += w[..., :dim, 0] * length[:, ids, None]
    nxt = np.zeros_like(heads)
    nxt[..., :dim] = world[:, np.maximum(ends, 0)][..., :dim, dim]
    segments = np.where((ends >= 0)[None, :, None], nxt, tips) - heads
    rot = _rotations_np(world, frames)
    out[..., HEAD:HEAD + 3] = heads
    out[..., SEGMENT:SEGMENT + 3] = segments
    out[..., LENGTH] = np.linalg.norm(segments, axis=-1)
    out[..., STIFF_DIR:STIFF_DIR + 3] = quat.rotate_vectors(rot, np.broadcast_to(
        rest_dirs, (*rot.shape[:-1], 3)))
    out[..., PIVOT:PIVOT + dim] = world[:, pivots][..., :dim, dim]
    out[..., FRAME_TURN:FRAME_TURN + 4] = _rotations_np(world, carriers)
    return out, rot


def _blend_np(fm: NDArray, f0: NDArray, f1: NDArray, k: int, c: slice | int, wm: float,
              w0: float, w1: float) -> NDArray:
    return fm[:, k, c] * wm + f0[:, k, c] * w0 + f1[:, k, c] * w1


def advance_numpy(fm: NDArray, f0: NDArray, f1: NDArray, coll0: NDArray, coll1: NDArray,
                  moving: NDArray, mask: NDArray, chain_of: NDArray, parents: NDArray,
                  anchors: NDArray, params: NDArray, weights: NDArray, h: float,
                  x: NDArray, xp: NDArray, last: NDArray, last_turn: NDArray, d_prev: NDArray,
                  d_cur: NDArray, failed: NDArray) -> None:
    """The NumPy reference of the kernel ``advance`` (same arguments but its scratch, same
    updates), one bone at a time over every character at once (every collider
    interpolated; `moving` only spares the kernel that work). Written from the parameters
    as given (damping, stiffness, mass, wind, inertia), not the kernel's derived columns,
    but for the CARRY share that a chain's center sets."""
    n, k_bones = f0.shape[:2]
    head = np.zeros((n, k_bones, 3))
    anim = np.zeros((n, k_bones, 3))
    moved = np.zeros((n, k_bones, 3))
    pivot_old = np.zeros((n, k_bones, 3))
    spin = np.zeros((n, k_bones, 4))
    ident = np.zeros((n, 4))
    ident[:, 0] = 1.0
    seg = slice(SEGMENT, SEGMENT + 3)
    for f, wm, w0, w1 in weights:
        for k in range(k_bones):
            p = params[k]
            a = _blend_np(fm, f0, f1, k, slice(HEAD, HEAD + 3), wm, w0, w1)
            w = _blend_np(fm, f0, f1, k, seg, wm, w0, w1)
            length = _blend_np(fm, f0, f1, k, LENGTH, wm, w0, w1)
            size = np.linalg.norm(w, axis=-1)
            w = w * np.where(size > 1e-300, length / np.where(size > 1e-300, size, 1.0),
                             1.0)[:, None]
            parent = parents[k]
            if parent < 0:
                hd, turn = a, ident
            else:
                turn = d_cur[:, parent]
                hd = head[:, parent] + quat.rotate_vectors(turn, a - anim[:, parent])
            head[:, k], anim[:, k] = hd, a
            if anchors[k] == k:
                pivot = _blend_np(fm, f0, f1, k, slice(PIVOT, PIVOT + 3), wm, w0, w1)
                delta = pivot - last[:, k]
                pivot_old[:, k] = last[:, k]
                last[:, k] = pivot
                size = np.linalg.norm(delta, axis=-1, keepdims=True)
                most = p[LIMIT] * h
                fed = delta * np.where(size > most, most / np.where(size > 0, size, 1.0),
                                       1.0)
                moved[:, k] = delta - fed * (1.0 - p[CARRY])
                q = [quat.align_signs(f0[:, k, FRAME_TURN:FRAME_TURN + 4],
                                      g[:, k, FRAME_TURN:FRAME_TURN + 4]) for g in (fm, f0, f1)]
                now = quat.normalize(q[0] * wm + q[1] * w0 + q[2] * w1)
                rel = quat.multiply(now, quat.conjugate(last_turn[:, k]))
                if p[CARRY] > 0.0:
                    last_turn[:, k] = now
                spin[:, k] = quat.slerp(ident, rel, p[CARRY]) if p[CARRY] > 0.0 else ident
            anchor = anchors[k]
            centre = pivot_old[:, anchor]
            carry = moved[:, anchor]
            xk = centre + carry + quat.rotate_vectors(spin[:, anchor], x[:, k] - centre)
            xpk = centre + carry + quat.rotate_vectors(spin[:, anchor], xp[:, k] - centre)
            rest_dir = quat.rotate_vectors(turn, w)
            velocity = xk - xpk
            if p[VRM] != 0.0:
                pull = quat.rotate_vectors(turn, _blend_np(fm, f0, f1, k, slice(
                    STIFF_DIR, STIFF_DIR + 3), wm, w0, w1))
                n_pull = np.linalg.norm(pull, axis=-1)
                unit = pull / np.where(n_pull > 1e-300, n_pull, 1.0)[:, None]
                step = velocity * (1.0 - p[DRAG]) + (unit * p[STIFFNESS]
                                                     + p[GRAVITY:GRAVITY + 3]) * h
            else:
                force = (hd + rest_dir - xk) * p[STIFFNESS] + p[WIND:WIND + 3]
                accel = force / p[MASS] + p[GRAVITY:GRAVITY + 3]
                step = velocity * math.exp(-p[DAMPING] * h) + accel * (h * h)
            nxt = _on_sphere_np(xk + step, hd, rest_dir, length)
            active = np.ones(n, dtype=np.bool_)
            vrm = p[VRM] != 0.0
            for _ in range((1 if vrm else COLLIDE_ROUNDS) if coll0.shape[1] else 0):
                pushed = np.zeros(n, dtype=np.bool_)
                for c in range(coll0.shape[1]):
                    if not mask[chain_of[k], c]:
                        continue
                    row = coll0[:, c] + (coll1[:, c] - coll0[:, c]) * f
                    row[:, 8:12] /= np.linalg.norm(row[:, 8:12], axis=-1, keepdims=True)
                    dist, normal = signed_distance(row, nxt)
                    inside = active & (dist < p[HIT_RADIUS])
                    gap = p[HIT_RADIUS] - dist
                    slid = _on_sphere_np(nxt + normal * gap[:, None], hd, normal, length) \
                        if vrm else _slide_np(nxt, hd, length, normal, gap)
                    nxt = np.where(inside[:, None], slid, nxt)
                    pushed |= inside
                active &= pushed
                if not active.any():
                    break
            bad = ~np.isfinite(nxt).all(axis=-1) & (failed < 0)
            failed[bad] = k
            xp[:, k] = xk
            x[:, k] = nxt
            d_prev[:, k] = d_cur[:, k]
            d_cur[:, k] = quat.normalize(quat.multiply(_arc(rest_dir, nxt - hd), turn))


def _slide_np(x: NDArray, head: NDArray, length: NDArray, n: NDArray, gap: NDArray
              ) -> NDArray:
    """The kernels' ``_slide``, elementwise."""
    q = x + n * gap[:, None]
    offset = np.einsum("ij,ij->i", q - head, n)
    rest = length * length - offset * offset
    centre = head + n * offset[:, None]
    v = x - centre
    v = v - n * np.einsum("ij,ij->i", v, n)[:, None]
    size = np.linalg.norm(v, axis=-1)
    on = centre + v * (np.sqrt(np.maximum(rest, 0.0)) / np.where(size < 1e-300, 1.0, size))[
        :, None]
    return np.where(((rest <= 0.0) | (size < 1e-300))[:, None], q, on)


def corrections_numpy(d_prev: NDArray, d_cur: NDArray, parents: NDArray,
                      frame_rotation: NDArray, alpha: float, mix: NDArray, out: NDArray
                      ) -> None:
    """The NumPy reference of the kernel ``corrections``."""
    d = quat.nlerp(d_prev, d_cur, alpha)
    has = parents >= 0
    dp = d[:, np.maximum(parents, 0)]
    d = np.where(has[None, :, None], quat.multiply(quat.conjugate(dp), d), d)
    c = quat.multiply(quat.conjugate(frame_rotation), quat.multiply(d, frame_rotation))
    ident = np.zeros(c.shape)
    ident[..., 0] = 1.0
    out[...] = np.where((mix >= 1.0)[..., None], c, quat.slerp(ident, c, mix))
