"""VRM spring bones (the VRMC_springBone 1.0 glTF extension) as :class:`~bones.physics.
Springs`.

The description here is the extension's content with node indices already turned into bone
names (the glTF reader, :mod:`bones.io.gltf.springs`, builds it and keeps it in
``asset.extras["VRMC_springBone"]``); this module knows nothing of files.

The semantics follow the public specification: each spring is a list of joints from parent
to child; joint i's settings (stiffness, gravityPower, gravityDir, dragForce, hitRadius) move
the segment from joint i to joint i + 1, so the last joint only marks the chain's end; a
spring meets the colliders of its collider groups (spheres and capsules on nodes, offsets in
the node's frame). The particle keeps its world position from frame to frame (full inertia)
or, where the spring names a ``center`` bone, its position in that bone's frame (the
chain is simulated in the center's space), and steps at a fixed rate (60 per second: the
rate VRM content is authored at). dragForce is the share of velocity lost per step at that
rate (so a different ``rate`` changes how fast the motion dies out). The stiffness pulls
each joint toward its rest direction: the parent's simulated world rotation times the
joint's rest local rotation times its rest bone axis, whatever the animation does to the
joint itself.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from bones.skeleton.skeleton import Skeleton

if TYPE_CHECKING:
    from bones.physics.springs import Springs

#: The key of ``asset.extras`` the glTF reader keeps the description under.
EXTRAS_KEY = "VRMC_springBone"
#: VRM's step: its content is tuned at this many steps per second.
VRM_RATE = 60.0


@dataclass(frozen=True)
class VrmJoint:
    """One joint of a spring: its bone and the settings of the segment it starts.
    gravity_dir: a unit 3-vector."""

    bone: str
    hit_radius: float = 0.0
    stiffness: float = 1.0
    gravity_power: float = 0.0
    gravity_dir: tuple[float, float, float] = (0.0, -1.0, 0.0)
    drag_force: float = 0.5


@dataclass(frozen=True)
class VrmCollider:
    """A collider on a bone: shape "sphere" (offset, radius) or "capsule" (offset to tail,
    radius), positions in the bone's local frame."""

    bone: str
    shape: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    tail: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class VrmSpring:
    """A chain of joints (parent first) and the collider groups it meets (indices into
    :attr:`VrmSprings.collider_groups`); center: the bone whose space the spring's inertia
    is measured in (None: the world)."""

    name: str
    joints: tuple[VrmJoint, ...]
    collider_groups: tuple[int, ...] = ()
    center: str | None = None


@dataclass(frozen=True)
class VrmSprings:
    """A file's VRMC_springBone extension: colliders, collider groups (name, collider
    indices) and springs."""

    colliders: tuple[VrmCollider, ...] = ()
    collider_groups: tuple[tuple[str, tuple[int, ...]], ...] = ()
    springs: tuple[VrmSpring, ...] = ()
    spec_version: str = "1.0"


def springs_from_vrm(skeleton: Skeleton, description: VrmSprings, rate: float = VRM_RATE
                     ) -> Springs:
    """:class:`Springs` (model "vrm") playing the description as authored.

    Springs of fewer than two joints move nothing and are left out. ValueError where a
    spring's joints are not a parent-to-child chain of the skeleton, or a value is out of
    range (negative stiffness, radius or gravityPower, dragForce outside 0..1).
    """
    from bones.physics.colliders import BoneCapsule, BoneSphere
    from bones.physics.springs import Springs

    if skeleton.dim != 3:
        raise ValueError("VRM spring bones need a 3D skeleton")
    chains: list[tuple[str, str, str]] = []
    stiffness: dict[str, float] = {}
    drag: dict[str, float] = {}
    hit: dict[str, float] = {}
    gravity: dict[str, Any] = {}
    groups: list[list[int]] = []
    centers: list[str | None] = []
    for s, spring in enumerate(description.springs):
        joints = spring.joints
        if len(joints) < 2:
            continue
        for a, b in itertools.pairwise(joints):
            if a.bone not in skeleton.names or b.bone not in skeleton.names:
                missing = a.bone if a.bone not in skeleton.names else b.bone
                raise ValueError(f"springs[{s}] ({spring.name!r}): unknown bone {missing!r}")
            if skeleton.parents[skeleton.index(b.bone)] != skeleton.index(a.bone):
                raise ValueError(f"springs[{s}] ({spring.name!r}): joint {b.bone!r} is not a "
                                 f"child of {a.bone!r}")
        for joint in joints[:-1]:
            if joint.gravity_power < 0:
                raise ValueError(f"springs[{s}] joint {joint.bone!r}: gravityPower must be "
                                 f">= 0, got {joint.gravity_power}")
            stiffness[joint.bone] = joint.stiffness
            drag[joint.bone] = joint.drag_force
            hit[joint.bone] = joint.hit_radius
            gravity[joint.bone] = tuple(joint.gravity_power * g for g in joint.gravity_dir)
        if spring.center is not None and spring.center not in skeleton.names:
            raise ValueError(f"springs[{s}] ({spring.name!r}): unknown center bone "
                             f"{spring.center!r}")
        chains.append((joints[0].bone, joints[-2].bone, joints[-1].bone))
        centers.append(spring.center)
        members: list[int] = []
        for g in spring.collider_groups:
            if not 0 <= g < len(description.collider_groups):
                raise ValueError(f"springs[{s}] ({spring.name!r}): no collider group {g}")
            members.extend(description.collider_groups[g][1])
        groups.append(sorted(set(members)))
    colliders = []
    for c, col in enumerate(description.colliders):
        name = f"VRM collider {c}"
        if col.shape == "capsule":
            colliders.append(BoneCapsule(col.bone, col.offset, col.tail, col.radius, name))
        elif col.shape == "sphere":
            colliders.append(BoneSphere(col.bone, col.offset, col.radius, name))
        else:
            raise ValueError(f"colliders[{c}]: shape must be sphere or capsule, got "
                             f"{col.shape!r}")
    if not chains:
        raise ValueError("the VRM description has no spring of two joints or more")
    return Springs(skeleton, chains, model="vrm", stiffness=stiffness, drag=drag,
                   hit_radius=hit, gravity=gravity, inertia=1.0, colliders=colliders,
                   collider_groups=groups, centers=centers, rate=rate)
