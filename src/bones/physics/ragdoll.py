"""Ragdolls: a rigid body per bone on a real physics engine, mapped back to poses.

A :class:`Ragdoll` builds one body per bone (a capsule from the bone's head to its tip, or a
ball for a bone of length 0 without children), joins every bone to its parent at its head
with the skeleton's joint limits, and steps the bodies on pymunk (Chipmunk2D) for a 2D
skeleton or MuJoCo for a 3D one. The same calls drive both:

- :meth:`Ragdoll.start` places the bodies at a pose, carrying the velocities of the motion
  from the previous pose (switch a character to ragdoll mid-clip);
- :meth:`Ragdoll.step` advances the simulation and returns the pose; given an animation pose
  and a ``strength`` above 0, joint motors (proportional-derivative torques) pull every
  joint toward it (a powered ragdoll: a :meth:`hit` knocks it, it recovers);
- :meth:`Ragdoll.blend` mixes the simulated pose back into the animation;
- :meth:`Ragdoll.bake` records a simulation as a :class:`bones.Clip`.

Bodies are rigid: each body's frame is its bone's world frame at unit scale (origin at the
head, +x along the bone), so the mapped pose's forward kinematics equals the engine's body
transforms. Units are the skeleton's: lengths in its units, time in seconds, gravity in
units per second squared, density in mass per unit area (2D) or volume (3D).

The engines are optional extras (``pip install "bones[physics]"``), imported when a ragdoll
is made.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.physics import SimulationError
from bones.pose.fk import fk, pose_from_world
from bones.pose.pose import Pose
from bones.skeleton.skeleton import ABSOLUTE_POSITION, Skeleton

if TYPE_CHECKING:
    from bones.anim.clip import Clip

#: The pip extra that installs the engines.
EXTRA = 'pip install "bones[physics]"'


def require(module: str) -> Any:
    """Import an engine package, or ImportError naming the extra that installs it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(f"ragdolls need the {module!r} package: {EXTRA}") from exc


class BodyShapes(NamedTuple):
    """The rigid body of every bone, in the bone's frame (origin at its head, +x along it).

    - ``end`` (J, D): the far end of the capsule's core segment (its start is the head);
      all zero for a ball.
    - ``radius`` (J,): the capsule's (or ball's) radius, skeleton units, > 0.
    - ``density`` (J,): mass per unit area (2D) or volume (3D), > 0.
    - ``joint_parent`` (J,): the bone each body hangs from at its head, -1 for a free body
      (a root, or a bone whose position is absolute).
    - ``kinematic`` (J,) bool: bodies the simulation does not push; they follow the target
      pose (:meth:`Ragdoll.step`), or stay where :meth:`Ragdoll.start` put them.
    """

    end: NDArray[np.float64]
    radius: NDArray[np.float64]
    density: NDArray[np.float64]
    joint_parent: NDArray[np.int64]
    kinematic: NDArray[np.bool_]


def _per_bone(skeleton: Skeleton, value: float | ArrayLike | Mapping[str, float],
              default: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    """A per-bone array (J,) from a number, an array or a ``{bone: value}`` mapping (the
    other bones keep `default`); ValueError naming `name` for unknown bones or values that
    are not finite and positive."""
    if isinstance(value, Mapping):
        out = default.copy()
        for bone, v in value.items():
            if bone not in skeleton:
                raise ValueError(f"{name}: no bone named {bone!r} in the skeleton")
            out[skeleton.index(bone)] = float(v)
    else:
        out = np.array(np.broadcast_to(np.asarray(value, dtype=np.float64),
                                       (skeleton.n_bones,)))
    bad = np.flatnonzero(~(np.isfinite(out) & (out > 0)))
    if bad.size:
        raise ValueError(f"{name} of bone {skeleton.names[bad[0]]!r} must be a finite "
                         f"number above 0, got {out[bad[0]]}")
    return out


def body_shapes(skeleton: Skeleton, radius: float | ArrayLike | Mapping[str, float] | None,
                density: float | ArrayLike | Mapping[str, float],
                kinematic: Sequence[str | int] = ()) -> BodyShapes:
    """The capsule of every bone of `skeleton` (see :class:`BodyShapes`).

    A bone with a length runs to its tip; a joint of length 0 (BVH, glTF) runs to its first
    child's head, or is a ball where it has no child. `radius` defaults to a tenth of the
    capsule's length; a ball's to its children's largest radius (the middle capsule's
    without children; 1 where every bone is a ball), so a null root is not a feather-light
    body.
    """
    j, d = skeleton.n_bones, skeleton.dim
    end = np.zeros((j, d))
    end[:, 0] = skeleton.rest_length
    for i in np.flatnonzero(skeleton.rest_length <= 0):
        kids = [c for c in skeleton.children(int(i))
                if not skeleton.flags[c] & ABSOLUTE_POSITION]
        if kids:
            end[i] = skeleton.rest_translation[kids[0]]
    size = np.linalg.norm(end, axis=-1)
    ball = size <= 0
    default = np.where(ball, 1.0, 0.1 * size)
    given = set() if not isinstance(radius, Mapping) else {skeleton.find(b) for b in radius}
    radii = default if radius is None else _per_bone(skeleton, radius, default, "radius")
    if radius is None or isinstance(radius, Mapping):
        # a ball nobody sized: as thick as its children's capsules, so a null root is not a
        # feather-light body between heavy ones
        for i in np.flatnonzero(ball & ~ball.all()):
            if int(i) in given:
                continue
            kids = [c for c in skeleton.children(int(i)) if not ball[c]]
            radii[i] = max(radii[kids]) if kids else np.median(radii[~ball])
    dens = _per_bone(skeleton, density, np.ones(j), "density")
    free = (skeleton.parents < 0) | (skeleton.flags & ABSOLUTE_POSITION).astype(bool)
    joint_parent = np.where(free, -1, skeleton.parents).astype(np.int64)
    moved = np.zeros(j, dtype=bool)
    for bone in kinematic:
        try:
            moved[skeleton.index(bone)] = True
        except KeyError:
            raise ValueError(f"kinematic: no bone {bone!r} in the skeleton") from None
    return BodyShapes(end, radii, dens, joint_parent, moved)


class WorldShape(NamedTuple):
    """A static collider as the engines take it, in world units (D = 2 or 3).

    kind ``"plane"``: the solid side is behind `normal` (D,) at `point` (D,) (a half-plane
    in 2D, a floor or wall). ``"capsule"``: the segment `a`–`b` (D,) swept by `radius`
    (a segment of radius 0 in 2D, a sphere or circle where a == b). ``"box"``: centre
    `point`, half sizes `half` (D,), axes the columns of `axes` (D, D).
    """

    kind: str
    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    radius: float
    half: NDArray[np.float64]
    axes: NDArray[np.float64]


def world_shapes(colliders: Sequence[Any], dim: int) -> list[WorldShape]:
    """The engine form (see :class:`WorldShape`) of world colliders of
    :mod:`bones.physics.colliders`: ``Plane``, ``Sphere``, ``Capsule`` (``Segment``) and
    ``Box``, each of dimension `dim`; ValueError naming ``colliders[k]`` otherwise."""
    from bones.math.quaternion import to_matrix
    from bones.physics.colliders import Box, Capsule, Plane, Sphere

    zero = np.zeros(dim)
    eye = np.eye(dim)
    out = []
    for k, c in enumerate(colliders):
        if not isinstance(c, Plane | Sphere | Capsule | Box):
            raise ValueError(f"colliders[{k}]: a ragdoll collides with Plane, Sphere, Capsule, "
                             f"Segment and Box colliders, not {type(c).__name__}")
        if c.dim != dim:
            raise ValueError(f"colliders[{k}]: a {c.dim}D {type(c).__name__} in a {dim}D "
                             "ragdoll")
        if isinstance(c, Plane):
            out.append(WorldShape("plane", c.point, c.normal, zero, zero, 0.0, zero, eye))
        elif isinstance(c, Box):
            axes = to_matrix(np.asarray(c.rotation))[:dim, :dim]
            out.append(WorldShape("box", c.center, zero, zero, zero, 0.0, c.half_size, axes))
        elif isinstance(c, Capsule):
            out.append(WorldShape("capsule", zero, zero, c.a, c.b, float(c.radius), zero, eye))
        else:
            out.append(WorldShape("capsule", zero, zero, c.center, c.center, float(c.radius),
                                  zero, eye))
    return out


class Engine(Protocol):
    """What a physics back-end does for :class:`Ragdoll` (pymunk in 2D, MuJoCo in 3D).
    Matrices are world transforms (J, D+1, D+1) of the bodies at unit scale."""

    def place(self, world: NDArray, previous: NDArray | None, dt: float) -> None: ...
    def drive(self, target: NDArray | None, previous: NDArray | None, dt: float,
              strength: float, root_strength: float) -> None: ...
    def advance(self, dt: float) -> None: ...
    def world(self) -> NDArray: ...
    def hit(self, bone: int, impulse: NDArray, point: NDArray | None) -> None: ...
    def bad_body(self) -> int | None: ...


def _check_dt(dt: float, name: str = "dt") -> float:
    dt = float(dt)
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"{name} must be a finite number of seconds above 0, got {dt}")
    return dt


def _check_strength(value: float, name: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value}")
    return value


class Ragdoll:
    """A ragdoll of `skeleton`, stepped by the caller.

    skeleton: 2D (pymunk) or 3D (MuJoCo). colliders: the static world (colliders of
    :mod:`bones.physics.colliders`: planes / half-planes, boxes / segments, spheres /
    circles, capsules). radius, density: per bone (a number, an array (J,) or a ``{bone:
    value}`` mapping; see :func:`body_shapes`). gravity: (D,) units/s², default 9.81 down
    the -y axis. strength: joint motor strength (0 a limp ragdoll, 1 tracks the animation
    with a time constant of 1 / (2π `frequency`) s); root_strength: the same for the root bodies'
    world position and angle. rate: engine steps per second (each :meth:`step` takes the
    whole number of equal steps nearest this rate, at least one); iterations: the
    engine's constraint solver iterations per step. friction: the bodies' friction
    coefficient. joint_damping: 1/s, how fast a joint's spin relative to its parent decays
    (the inertia of the subtree it carries times this is the damper's torque per rad/s).
    kinematic: bones whose bodies move only as the target pose says (a pinned root from
    which the rest hangs, a wall or a prop on the skeleton); in 3D a kinematic bone below
    another is welded to it.

    The ragdoll starts at the skeleton's setup pose at rest; :meth:`start` moves it.
    """

    def __init__(self, skeleton: Skeleton, *, colliders: Sequence[Any] = (),
                 radius: float | ArrayLike | Mapping[str, float] | None = None,
                 density: float | ArrayLike | Mapping[str, float] = 1000.0,
                 gravity: ArrayLike | None = None, strength: float = 0.0,
                 root_strength: float = 0.0, frequency: float = 4.0, rate: float = 960.0,
                 iterations: int = 100, friction: float = 0.8,
                 joint_damping: float = 2.0, kinematic: Sequence[str | int] = ()) -> None:
        if not isinstance(skeleton, Skeleton):
            raise TypeError(f"skeleton must be a bones.Skeleton, got {type(skeleton).__name__}")
        if skeleton.n_bones == 0:
            raise ValueError("skeleton: a ragdoll needs at least one bone")
        d = skeleton.dim
        g = np.zeros(d)
        g[1] = -9.81
        if gravity is not None:
            g = np.asarray(gravity, dtype=np.float64)
            if g.shape != (d,) or not np.isfinite(g).all():
                raise ValueError(f"gravity must be {d} finite numbers, got {gravity!r}")
        self.skeleton = skeleton
        self.shapes = body_shapes(skeleton, radius, density, kinematic)
        self.strength = _check_strength(strength, "strength")
        self.root_strength = _check_strength(root_strength, "root_strength")
        frequency = _check_dt(frequency, "frequency")
        if not isinstance(iterations, int | np.integer) or iterations < 1:
            raise ValueError(f"iterations must be a whole number >= 1, got {iterations!r}")
        self.rate = _check_dt(rate, "rate")
        friction = _check_strength(friction, "friction")
        joint_damping = _check_strength(joint_damping, "joint_damping")
        self.time = 0.0
        self._length = np.array(skeleton.rest_length)
        self._target: NDArray | None = None
        rest = fk(skeleton, skeleton.rest_pose())
        settings = {"colliders": tuple(colliders), "gravity": g, "frequency": frequency,
                    "iterations": int(iterations), "friction": friction,
                    "joint_damping": joint_damping}
        if d == 2:
            from bones.physics.ragdoll2d import PymunkEngine

            self._engine: Engine = PymunkEngine(skeleton, self.shapes, rest, **settings)
        else:
            from bones.physics.ragdoll3d import MujocoEngine

            self._engine = MujocoEngine(skeleton, self.shapes, rest, **settings)

    @property
    def engine(self) -> Any:
        """The back-end (``PymunkEngine`` or ``MujocoEngine``), for reading the engine's own
        state (its ``space`` or ``model`` / ``data``)."""
        return self._engine

    def _world_of(self, pose: Pose, name: str) -> NDArray[np.float64]:
        if not isinstance(pose, Pose):
            raise TypeError(f"{name} must be a bones.Pose, got {type(pose).__name__}")
        s = self.skeleton
        if pose.dim != s.dim or pose.n_bones != s.n_bones or pose.shape != ():
            raise ValueError(f"{name} must be one unbatched {s.dim}D pose of {s.n_bones} "
                             f"bones, got {pose!r}")
        world = fk(s, pose)
        if not np.isfinite(world).all():
            bad = int(np.argwhere(~np.isfinite(world))[0, 0])
            raise ValueError(f"{name}: bone {s.names[bad]!r} is not finite")
        d = s.dim
        lin = world[:, :d, :d]
        scale = np.linalg.norm(lin, axis=1, keepdims=True)
        world[:, :d, :d] = lin / scale
        return world

    def start(self, pose: Pose, previous: Pose | None = None, dt: float | None = None) -> None:
        """Switch to ragdoll at `pose` (unbatched): every body at its bone, moving as the
        motion from `previous` (the pose `dt` seconds earlier) to `pose` does; at rest
        without `previous`. Bone lengths are kept from `pose`."""
        world = self._world_of(pose, "pose")
        before = None
        step = 1.0
        if previous is not None:
            if dt is None:
                raise ValueError("dt: give the seconds between previous and pose")
            step = _check_dt(dt)
            before = self._world_of(previous, "previous")
        self._length = np.array(pose.length)
        self._target = None
        self._engine.place(world, before, step)
        self._check()

    def step(self, dt: float, target: Pose | None = None) -> Pose:
        """Advance the simulation by `dt` seconds (in engine steps of about 1 / :attr:`rate` s) and
        return the pose. With `target` (the animation's pose now) and a :attr:`strength` or
        :attr:`root_strength` above 0, joint motors pull the bodies toward it."""
        dt = _check_dt(dt)
        goal = None if target is None else self._world_of(target, "target")
        self._engine.drive(goal, self._target, dt, self.strength, self.root_strength)
        self._target = goal
        steps = max(1, round(dt * self.rate))
        h = dt / steps
        for _ in range(steps):
            self._engine.advance(h)
        self._check()
        self.time += dt
        return self.pose()

    def _check(self) -> None:
        bad = self._engine.bad_body()
        if bad is not None:
            raise SimulationError(f"the simulation blew up: body {self.skeleton.names[bad]!r} "
                               f"left the finite range at t = {self.time:.6g} s (try a smaller "
                               "dt, a higher rate or a lower strength)")

    def world(self) -> NDArray[np.float64]:
        """The engine's body transforms (J, D+1, D+1), read from the engine now."""
        return self._engine.world()

    def pose(self) -> Pose:
        """The pose whose forward kinematics is the bodies' transforms (unbatched)."""
        return pose_from_world(self.skeleton, self._engine.world(), self._length)

    def hit(self, bone: str | int, impulse: ArrayLike, point: ArrayLike | None = None) -> None:
        """Knock body `bone` with `impulse` (D,) (mass·units/s) at world `point` (D,),
        default its centre of mass."""
        s = self.skeleton
        try:
            b = s.index(bone)
        except KeyError:
            raise ValueError(f"bone: no bone {bone!r} in the skeleton") from None
        imp = np.asarray(impulse, dtype=np.float64)
        if imp.shape != (s.dim,) or not np.isfinite(imp).all():
            raise ValueError(f"impulse must be {s.dim} finite numbers, got {impulse!r}")
        at = None
        if point is not None:
            at = np.asarray(point, dtype=np.float64)
            if at.shape != (s.dim,) or not np.isfinite(at).all():
                raise ValueError(f"point must be {s.dim} finite numbers, got {point!r}")
        self._engine.hit(b, imp, at)
        self._check()

    def blend(self, animation: Pose, weight: ArrayLike) -> Pose:
        """The ragdoll's pose blended toward `animation` by `weight` (0 the ragdoll, 1 the
        animation): ramp the weight from 0 to 1 over a few frames to hand the character back
        to its animation (blend ragdoll → animation)."""
        from bones.anim.blend import blend

        w = np.asarray(weight, dtype=np.float64)
        if not np.isfinite(w).all() or np.any((w < 0) | (w > 1)):
            raise ValueError(f"weight must be within 0..1, got {weight!r}")
        return blend(self.skeleton, self.pose(), animation, w)

    def bake(self, duration: float, fps: float, *, name: str = "ragdoll",
             clip: Clip | None = None, start_time: float = 0.0) -> Clip:
        """Simulate `duration` seconds and record them as a clip of keys at `fps`, the first
        key the pose now. With `clip`, the motors track it sampled from `start_time`."""
        from bones.anim.from_poses import clip_from_poses

        duration = _check_dt(duration, "duration")
        fps = _check_dt(fps, "fps")
        frames = round(duration * fps)
        dt = 1.0 / fps
        poses = [self.pose()]
        for f in range(1, frames + 1):
            target = None if clip is None else clip.sample(start_time + f * dt)
            poses.append(self.step(dt, target))
        return clip_from_poses(name, self.skeleton, Pose.stack(poses), fps=fps)
