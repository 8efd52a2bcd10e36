"""The 2D ragdoll engine on pymunk (Chipmunk2D): a body per bone, pivots and angle limits.

Every bone is a ``pymunk.Body`` whose frame is the bone's world frame (origin at the head,
angle the bone's world angle) with a capsule (``pymunk.Segment`` with a radius) or a ball
(``pymunk.Circle``) of the bone's density, so its mass is area × density and its centre of
mass the capsule's middle. A bone hangs from its parent by a ``PivotJoint`` at its head (the
parent's tip plus the bone's offset, in the parent's frame) and keeps its local angle within
the skeleton's ``min_angle`` / ``max_angle`` by a ``RotaryLimitJoint`` (against the static
body for a bone whose angle is absolute). Shapes of one ragdoll never collide with each
other; they collide with the world colliders.

Joint motors are Chipmunk ``SimpleMotor`` constraints, velocity servos solved with the
other constraints (so stable for any mass ratio): at every engine step the joint of bone j
is driven at the target's relative angular velocity plus ``2π f`` times its angle error, with
at most ``strength · (2π f)² · I`` of torque (I the inertia of the bone's subtree about its
head in the setup pose), so a hit stronger than that knocks the limb and it comes back. The
roots follow the target through a kinematic anchor body, a ``PivotJoint`` and a
``GearJoint`` limited by ``root_strength`` the same way.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.physics.ragdoll import BodyShapes, WorldShape, require, world_shapes
from bones.skeleton.skeleton import ABSOLUTE_ANGLE, Skeleton

TAU = 2.0 * np.pi


def _angles(world: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.arctan2(world[:, 1, 0], world[:, 0, 0])


def _near(angle: NDArray[np.float64], lo: NDArray[np.float64],
          hi: NDArray[np.float64]) -> NDArray[np.float64]:
    """`angle` plus the whole turns that bring it nearest the interval [lo, hi] (its
    middle where the interval is open): the representation the angle limit reads."""
    has_lo, has_hi = np.isfinite(lo), np.isfinite(hi)
    low, high = np.where(has_lo, lo, 0.0), np.where(has_hi, hi, 0.0)
    mid = np.where(has_lo & has_hi, 0.5 * (low + high), low + high)
    return angle - TAU * np.round((angle - mid) / TAU)


def add_colliders(space: Any, shapes: Sequence[WorldShape], friction: float) -> None:
    """Static pymunk shapes for world colliders: a half-plane is a box of the world's size
    behind its line (``10⁶`` units deep), a capsule a thick ``Segment`` (a ``Circle`` where
    its ends meet), a box a ``Poly``."""
    import pymunk

    static = space.static_body
    far = 1e6
    for c in shapes:
        if c.kind == "plane":
            n = c.normal
            t = np.array([-n[1], n[0]])
            corners = [c.point + far * t, c.point - far * t, c.point - far * t - far * n,
                       c.point + far * t - far * n]
            shape = pymunk.Poly(static, [tuple(map(float, p)) for p in corners])
        elif c.kind == "box":
            signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)
            corners = c.point + (signs * c.half) @ c.axes.T
            shape = pymunk.Poly(static, [tuple(map(float, p)) for p in corners])
        elif np.allclose(c.a, c.b):
            shape = pymunk.Circle(static, max(c.radius, 1e-9), tuple(map(float, c.a)))
        else:
            shape = pymunk.Segment(static, tuple(map(float, c.a)), tuple(map(float, c.b)),
                                   c.radius)
        shape.friction = friction
        space.add(shape)


class PymunkEngine:
    """The pymunk back-end of :class:`bones.physics.Ragdoll` for a 2D skeleton.

    ``space`` is the ``pymunk.Space``, ``bodies`` the body of every bone (bone order).
    """

    def __init__(self, skeleton: Skeleton, shapes: BodyShapes, rest: NDArray[np.float64], *,
                 colliders: Sequence[Any], gravity: NDArray[np.float64], frequency: float,
                 iterations: int, friction: float, joint_damping: float) -> None:
        pymunk = require("pymunk")
        self.skeleton = skeleton
        self.shapes = shapes
        self.space = space = pymunk.Space()
        space.gravity = (float(gravity[0]), float(gravity[1]))
        space.iterations = iterations
        size = float(np.max(np.linalg.norm(shapes.end, axis=-1) + 2 * shapes.radius))
        space.collision_slop = 1e-3 * size
        self.kinematic = shapes.kinematic
        self.free = shapes.joint_parent < 0
        self.parent = shapes.joint_parent
        self.absolute = (skeleton.flags & ABSOLUTE_ANGLE).astype(bool)
        self.lo = np.array(skeleton.min_angle)
        self.hi = np.array(skeleton.max_angle)
        limited = np.isfinite(self.lo) & np.isfinite(self.hi) & (self.hi - self.lo < TAU)
        self.limited = limited & (~self.free | self.absolute) & ~self.kinematic
        self._add_bodies(pymunk, friction)
        self._add_joints(pymunk)
        add_colliders(space, world_shapes(colliders, 2), friction)
        self.mass = np.array([0.0 if k else b.mass
                              for b, k in zip(self.bodies, self.kinematic, strict=True)])
        self.cog = np.array([tuple(b.center_of_gravity) for b in self.bodies])
        self._gains(rest, frequency)
        self._add_motors(pymunk, joint_damping)
        self._add_anchors(pymunk, frequency)
        self.place(rest, None, 1.0)
        self._drive: tuple[NDArray, ...] | None = None

    def _add_bodies(self, pymunk: Any, friction: float) -> None:
        """A body and its capsule (or ball) per bone; one shape filter group for all."""
        own = pymunk.ShapeFilter(group=1)
        shapes = self.shapes
        self.bodies: list[Any] = []
        for i in range(self.skeleton.n_bones):
            body = (pymunk.Body(body_type=pymunk.Body.KINEMATIC) if self.kinematic[i]
                    else pymunk.Body())
            end = (float(shapes.end[i, 0]), float(shapes.end[i, 1]))
            r = float(shapes.radius[i])
            shape = (pymunk.Segment(body, (0.0, 0.0), end, r) if np.hypot(*end) > 0
                     else pymunk.Circle(body, r))
            if not self.kinematic[i]:
                shape.density = float(shapes.density[i])
            shape.friction = friction
            shape.filter = own
            self.space.add(body, shape)
            self.bodies.append(body)

    def _other(self, i: int) -> Any:
        """What bone i's angle limit and motor turn it against: its parent's body, or the
        static body for an absolute angle."""
        return self.space.static_body if self.absolute[i] else self.bodies[int(self.parent[i])]

    def _add_joints(self, pymunk: Any) -> None:
        """The pivots at the heads and the angle limits."""
        s = self.skeleton
        for i in np.flatnonzero(~self.free):
            p = int(self.parent[i])
            if self.kinematic[i] and self.kinematic[p]:
                continue  # both follow the target
            anchor = s.rest_translation[i] + (s.rest_length[p], 0.0)
            self.space.add(pymunk.PivotJoint(self.bodies[p], self.bodies[i],
                                             (float(anchor[0]), float(anchor[1])), (0.0, 0.0)))
        for i in np.flatnonzero(self.limited):
            self.space.add(pymunk.RotaryLimitJoint(self._other(i), self.bodies[i],
                                                   float(self.lo[i]), float(self.hi[i])))

    def _add_motors(self, pymunk: Any, joint_damping: float) -> None:
        """A motor (off until driven) and a damper at every joint that turns."""
        self.motor_bone = np.flatnonzero((~self.free | self.absolute) & ~self.kinematic)
        self.torque_limit = self.limit_torque[self.motor_bone]
        self.motors = []
        for i in self.motor_bone:
            motor = pymunk.SimpleMotor(self._other(i), self.bodies[i], 0.0)
            motor.max_force = 0.0
            damping = joint_damping * self.limit_torque[i] / self.omega ** 2
            self.space.add(motor, pymunk.DampedRotarySpring(motor.a, motor.b, 0.0, 0.0,
                                                            float(damping)))
            self.motors.append(motor)

    def _add_anchors(self, pymunk: Any, frequency: float) -> None:
        """A kinematic anchor per free body, pinned and geared to it (off until driven)."""
        self.anchors = []
        correct = float(np.exp(-TAU * frequency))
        for i in np.flatnonzero(self.free & ~self.kinematic):
            anchor = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            pin = pymunk.PivotJoint(anchor, self.bodies[i], (0.0, 0.0), (0.0, 0.0))
            gear = pymunk.GearJoint(anchor, self.bodies[i], 0.0, 1.0)
            for c in (pin, gear):
                c.max_force = 0.0
                c.error_bias = correct
            self.space.add(anchor, pin, gear)
            self.anchors.append((pin, gear, int(i)))

    # ----------------------------------------------------------------- set-up
    def _gains(self, rest: NDArray[np.float64], frequency: float) -> None:
        """The motors' limits at strength 1, from each bone's subtree in the setup pose: a
        joint motor's torque (2π f)² · I (I the subtree's inertia about the bone's head), a
        root's force (2π f)² · M · S and torque (2π f)² · I (M the subtree's mass, S the
        ragdoll's size)."""
        s = self.skeleton
        cog = np.einsum("jab,jb->ja", rest[:, :2, :2], self.cog) + rest[:, :2, 2]
        moment = np.where(self.kinematic, 0.0, [b.moment for b in self.bodies])
        inertia = np.zeros(s.n_bones)
        mass = np.zeros(s.n_bones)
        for i in range(s.n_bones):
            sub = np.array(s.subtree(i))
            arm = cog[sub] - rest[i, :2, 2]
            inertia[i] = np.sum(moment[sub] + self.mass[sub] * np.einsum("ja,ja->j", arm, arm))
            mass[i] = self.mass[sub].sum()
        self.omega = TAU * frequency
        size = float(np.ptp(cog, axis=0).max()) or 1.0
        self.limit_torque = self.omega ** 2 * inertia
        self.force_limit = self.omega ** 2 * mass * size
        self.torque_limit_root = self.limit_torque

    def _relative(self, angle: NDArray[np.float64]) -> NDArray[np.float64]:
        """Each joint's angle as its limit reads it: the bone's world angle less its
        parent's (its own for a free or absolute-angle bone)."""
        parent_angle = np.where(self.free | self.absolute, 0.0,
                                angle[np.maximum(self.parent, 0)])
        return angle - parent_angle

    def _continuous(self, world: NDArray[np.float64]) -> NDArray[np.float64]:
        """World angles of `world` with whole turns chosen (parents first) so that every
        joint's angle is the representation nearest its limits."""
        raw = _angles(world)
        out = raw.copy()
        for i in range(len(raw)):
            if self.free[i] and not self.absolute[i]:
                continue
            base = 0.0 if self.absolute[i] else out[self.parent[i]]
            out[i] = base + _near(np.array(raw[i] - base), self.lo[i], self.hi[i])
        return out

    def _joint_angles(self, world: NDArray[np.float64]) -> NDArray[np.float64]:
        """Every joint's angle (J,) in `world`, within its limits (a free bone's: its world
        angle): what the motors aim for."""
        rel = self._relative(self._continuous(world))
        return np.where(self.limited, np.clip(rel, self.lo, self.hi), rel)

    # ----------------------------------------------------------------- the Engine protocol
    def _cog_world(self, world: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.einsum("jab,jb->ja", world[:, :2, :2], self.cog) + world[:, :2, 2]

    def place(self, world: NDArray[np.float64], previous: NDArray[np.float64] | None,
              dt: float) -> None:
        angle = self._continuous(world)
        vel = np.zeros((len(angle), 2))
        spin = np.zeros(len(angle))
        if previous is not None:
            vel = (self._cog_world(world) - self._cog_world(previous)) / dt
            turn = _angles(world) - _angles(previous)
            spin = (turn - TAU * np.round(turn / TAU)) / dt
        for i, body in enumerate(self.bodies):
            body.angle = float(angle[i])
            body.position = (float(world[i, 0, 2]), float(world[i, 1, 2]))
            body.velocity = (float(vel[i, 0]), float(vel[i, 1]))
            body.angular_velocity = float(spin[i])
        for body in self.bodies:
            self.space.reindex_shapes_for_body(body)

    def drive(self, target: NDArray[np.float64] | None, previous: NDArray[np.float64] | None,
              dt: float, strength: float, root_strength: float) -> None:
        on = target is not None
        for motor, limit in zip(self.motors, self.torque_limit, strict=True):
            motor.max_force = float(strength * limit) if on else 0.0
        for pin, gear, i in self.anchors:
            m = root_strength if on else 0.0
            pin.max_force = float(m * self.force_limit[i])
            gear.max_force = float(m * self.torque_limit_root[i])
        if not on:
            for i in np.flatnonzero(self.kinematic):
                self.bodies[i].velocity, self.bodies[i].angular_velocity = (0.0, 0.0), 0.0
            self._drive = None
            return
        rel = self._joint_angles(target)
        rel_speed = np.zeros_like(rel)
        head_speed = np.zeros((len(rel), 2))
        if previous is not None:
            turn = rel - self._joint_angles(previous)
            rel_speed = (turn - TAU * np.round(turn / TAU)) / dt
            head_speed = (target[:, :2, 2] - previous[:, :2, 2]) / dt
        angle = self._continuous(target)
        spin = rel_speed  # a free bone's joint angle is its world angle
        self._follow(target, dt)
        for pin, _gear, i in self.anchors:
            anchor = pin.a
            anchor.position = (float(target[i, 0, 2]), float(target[i, 1, 2]))
            anchor.velocity = (float(head_speed[i, 0]), float(head_speed[i, 1]))
            anchor.angle = float(self.bodies[i].angle + _near(
                np.array(angle[i] - self.bodies[i].angle), np.array(0.0), np.array(0.0)))
            anchor.angular_velocity = float(spin[i])
        self._drive = (rel - rel_speed * dt, rel_speed)

    def _follow(self, target: NDArray[np.float64], dt: float) -> None:
        """Kinematic bodies set moving so that they reach `target` in `dt` seconds."""
        angle = self._continuous(target)
        for i in np.flatnonzero(self.kinematic):
            body = self.bodies[i]
            body.velocity = (float((target[i, 0, 2] - body.position.x) / dt),
                             float((target[i, 1, 2] - body.position.y) / dt))
            turn = angle[i] - body.angle
            body.angular_velocity = float((turn - TAU * np.round(turn / TAU)) / dt)

    def advance(self, dt: float) -> None:
        if self._drive is not None:
            rel_t, speed_t = self._drive
            rel_t = rel_t + speed_t * dt
            angle = np.array([b.angle for b in self.bodies])
            err = rel_t - self._relative(angle)
            err -= TAU * np.round(err / TAU)
            rate = speed_t + self.omega * err
            for motor, i in zip(self.motors, self.motor_bone, strict=True):
                motor.rate = -float(rate[i])
            self._drive = (rel_t, speed_t)
        self.space.step(dt)

    def world(self) -> NDArray[np.float64]:
        out = np.zeros((len(self.bodies), 3, 3))
        angle = np.array([b.angle for b in self.bodies])
        pos = np.array([tuple(b.position) for b in self.bodies])
        c, s = np.cos(angle), np.sin(angle)
        out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
        out[:, :2, 2] = pos
        out[:, 2, 2] = 1.0
        return out

    def hit(self, bone: int, impulse: NDArray[np.float64], point: NDArray[np.float64] | None
            ) -> None:
        body = self.bodies[bone]
        at = body.local_to_world(body.center_of_gravity) if point is None else tuple(point)
        body.apply_impulse_at_world_point((float(impulse[0]), float(impulse[1])), at)

    def bad_body(self) -> int | None:
        state = np.array([(*b.position, b.angle, *b.velocity, b.angular_velocity)
                          for b in self.bodies])
        size = np.where(np.isfinite(state), np.abs(state), np.inf).max(axis=1)
        worst = int(np.argmax(size))
        return worst if size[worst] > 1e12 else None
