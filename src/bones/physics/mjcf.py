"""An MJCF (MuJoCo XML) model of a 3D skeleton's ragdoll: capsules, hinge and ball joints.

Every bone is a ``<body>`` named as the bone, nested in its parent's body, framed as the
bone's world frame (origin at the head, +x along the bone) in the setup pose. It holds one
``<geom>``: a capsule from the head to the bone's far end (:func:`bones.physics.ragdoll.
body_shapes`) or a sphere, with the bone's density, so MuJoCo computes its mass and inertia.
Its joint sits at the head:

- a root (or a bone whose position is absolute) is a top-level body with a ``<freejoint>``;
- a :data:`~bones.skeleton.skeleton.LIMIT_HINGE` bone a ``hinge`` about its ``limit_axis``
  with ``range`` = [limit_min, limit_max] (radians);
- a :data:`~bones.skeleton.skeleton.LIMIT_BALL` bone a ``ball`` limited to one cone on the
  whole rotation (MuJoCo's ball limit): the largest cone inside both the skeleton's swing
  cone and its twist range, so the simulated joint never leaves the skeleton's limits;
- any other bone an unlimited ``ball``;
- a kinematic bone no joint: a ``mocap`` body at the top level, welded to its parent below.

Bodies of one ragdoll do not collide with each other (``contype`` 2, ``conaffinity`` 1);
they collide with the world's geoms (``contype`` 1, ``conaffinity`` 2).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.math.quaternion import conjugate, from_matrix, multiply
from bones.physics.ragdoll import BodyShapes, WorldShape, body_shapes, world_shapes
from bones.pose.fk import fk
from bones.skeleton.skeleton import LIMIT_BALL, LIMIT_HINGE, Skeleton


def _num(values: ArrayLike) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def ball_cone(skeleton: Skeleton) -> NDArray[np.float64]:
    """Per bone, the half angle (radians) of the cone MuJoCo's ball limit gets: the swing
    limit, capped by the twist range's nearer end (0 where the range excludes the rest)."""
    lo, hi = skeleton.limit_min, skeleton.limit_max
    reach = np.minimum(np.where(lo <= 0, -lo, 0.0), np.where(hi >= 0, hi, 0.0))
    return np.minimum(skeleton.limit_swing, reach)


def unit_world(skeleton: Skeleton) -> NDArray[np.float64]:
    """The setup pose's world matrices (J, 4, 4) with the scale taken out."""
    world = fk(skeleton, skeleton.rest_pose())
    world[:, :3, :3] /= np.linalg.norm(world[:, :3, :3], axis=1, keepdims=True)
    return world


def body_frames(skeleton: Skeleton, shapes: BodyShapes) -> tuple[NDArray, NDArray]:
    """Each body's ``pos`` (J, 3) and ``quat`` (J, 4, w x y z) in its MJCF parent's frame
    (the world for a free body), from the setup pose."""
    world = unit_world(skeleton)
    rot = from_matrix(world[:, :3, :3])
    pos = world[:, :3, 3].copy()
    quat = rot.copy()
    joined = shapes.joint_parent >= 0
    p = np.maximum(shapes.joint_parent, 0)
    inv = np.swapaxes(world[p, :3, :3], -1, -2)
    local = np.einsum("jab,jb->ja", inv, world[:, :3, 3] - world[p, :3, 3])
    pos[joined] = local[joined]
    quat[joined] = multiply(conjugate(rot[p]), rot)[joined]
    return pos, quat


def mjcf_model(skeleton: Skeleton, shapes: BodyShapes, colliders: Sequence[WorldShape], *,
               gravity: ArrayLike, timestep: float, iterations: int, friction: float,
               model: str = "bones_ragdoll") -> str:
    """The MJCF text of a ragdoll (see the module's docstring); bodies named as the bones.
    timestep: seconds; iterations: the solver's iterations per step."""
    if skeleton.dim != 3:
        raise ValueError(f"skeleton: an MJCF ragdoll needs a 3D skeleton, got {skeleton.dim}D")
    root = ET.Element("mujoco", model=model)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep=repr(float(timestep)), gravity=_num(gravity),
                  iterations=str(int(iterations)), integrator="implicitfast")
    world = ET.SubElement(root, "worldbody")
    for c in colliders:
        ET.SubElement(world, "geom", **_world_geom(c), contype="1", conaffinity="2",
                      friction=_num((friction, 0.005, 0.0001)))
    pos, quat = body_frames(skeleton, shapes)
    cone = ball_cone(skeleton)
    element: list[ET.Element] = []
    for i, name in enumerate(skeleton.names):
        p = int(shapes.joint_parent[i])
        parent = world if p < 0 else element[p]
        mocap = {"mocap": "true"} if shapes.kinematic[i] and p < 0 else {}
        body = ET.SubElement(parent, "body", name=name, pos=_num(pos[i]), quat=_num(quat[i]),
                             **mocap)
        element.append(body)
        if shapes.kinematic[i]:
            pass  # a mocap body follows the target; a nested one is welded to its parent
        elif p < 0:
            ET.SubElement(body, "freejoint", name=name)
        else:
            ET.SubElement(body, "joint", name=name, **_joint(skeleton, i, cone[i]))
        end, r = shapes.end[i], float(shapes.radius[i])
        geom = ({"type": "capsule", "fromto": _num((0.0, 0.0, 0.0, *end))}
                if np.linalg.norm(end) > 0 else {"type": "sphere"})
        ET.SubElement(body, "geom", **geom, size=repr(r), density=repr(float(shapes.density[i])),
                      contype="2", conaffinity="1", friction=_num((friction, 0.005, 0.0001)))
    return ET.tostring(root, encoding="unicode")


def _joint(skeleton: Skeleton, i: int, cone: float) -> dict[str, str]:
    kind = int(skeleton.limit_kind[i])
    if kind == LIMIT_HINGE:
        out = {"type": "hinge", "axis": _num(skeleton.limit_axis[i])}
        lo, hi = float(skeleton.limit_min[i]), float(skeleton.limit_max[i])
        if np.isfinite(lo) and np.isfinite(hi):
            out.update(limited="true", range=_num((lo, hi)))
        return out
    if kind == LIMIT_BALL and cone < np.pi:
        return {"type": "ball", "limited": "true", "range": _num((0.0, max(cone, 1e-6)))}
    return {"type": "ball"}


def _world_geom(c: WorldShape) -> dict[str, str]:
    if c.kind == "plane":
        return {"type": "plane", "pos": _num(c.point), "zaxis": _num(c.normal),
                "size": "0 0 1"}
    if c.kind == "box":
        q = from_matrix(c.axes)
        return {"type": "box", "pos": _num(c.point), "size": _num(c.half), "quat": _num(q)}
    if np.allclose(c.a, c.b):
        return {"type": "sphere", "pos": _num(c.a), "size": repr(max(c.radius, 1e-9))}
    return {"type": "capsule", "fromto": _num((*c.a, *c.b)), "size": repr(max(c.radius, 1e-9))}


def skeleton_mjcf(skeleton: Skeleton, *, colliders: Sequence[Any] = (),
                  radius: float | ArrayLike | Mapping[str, float] | None = None,
                  density: float | ArrayLike | Mapping[str, float] = 1000.0,
                  gravity: ArrayLike = (0.0, -9.81, 0.0), timestep: float = 0.002,
                  iterations: int = 100, friction: float = 0.8,
                  kinematic: Sequence[str | int] = ()) -> str:
    """The MJCF text of `skeleton`'s ragdoll with world `colliders` (see
    :class:`bones.physics.Ragdoll` for the arguments), to load with
    ``mujoco.MjModel.from_xml_string`` or save for MuJoCo's own viewer."""
    shapes = body_shapes(skeleton, radius, density, kinematic)
    return mjcf_model(skeleton, shapes, world_shapes(colliders, 3), gravity=gravity,
                      timestep=timestep, iterations=iterations, friction=friction)
