"""The VRMC_springBone 1.0 extension of a glTF file as a :class:`bones.physics.vrm.
VrmSprings` description (nodes turned into bone names), kept in
``asset.extras["VRMC_springBone"]`` for :meth:`bones.physics.Springs.from_vrm`.

Every value is checked against the public specification's types and ranges; a wrong one is
a FormatError naming its JSON path (``extensions.VRMC_springBone.springs[0].joints[1]
.stiffness``). Optional values take the specification's defaults.
"""

from __future__ import annotations

import math
from typing import Any

from bones.io.gltf.container import JsonView, fields
from bones.io.gltf.data import is_int
from bones.io.gltf.document import Document
from bones.skeleton.skeleton import Skeleton

#: The extension's name, and the key of ``asset.extras`` the description goes under.
EXTENSION = "VRMC_springBone"
_ROOT = f"extensions.{EXTENSION}"


class _Reader:
    """Checks one extension object, naming JSON paths in its errors."""

    def __init__(self, doc: Document, skeleton: Skeleton, bone_of: dict[int, int]) -> None:
        self.doc = doc
        self.skeleton = skeleton
        self.bone_of = bone_of

    def fail(self, path: str, what: str, value: Any) -> Exception:
        return self.doc.error(f"{path}: {what}, got {value!r}"[:300])

    def obj(self, value: Any, path: str) -> dict[str, Any]:
        if not isinstance(value, JsonView):
            raise self.fail(path, "must be an object", value)
        return fields(value)

    def items(self, value: Any, path: str) -> list[Any]:
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(path, "must be a list", value)
        return value

    def number(self, value: Any, path: str, default: float, lo: float = -math.inf,
               hi: float = math.inf) -> float:
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or not lo <= value <= hi:
            raise self.fail(path, f"must be a number within [{lo}, {hi}]", value)
        return float(value)

    def vector(self, value: Any, path: str, default: tuple[float, float, float]
               ) -> tuple[float, float, float]:
        if value is None:
            return default
        if not isinstance(value, list) or len(value) != 3:
            raise self.fail(path, "must be 3 numbers", value)
        x, y, z = (self.number(v, f"{path}[{i}]", 0.0) for i, v in enumerate(value))
        return (x, y, z)

    def index(self, value: Any, path: str, count: int) -> int:
        if not is_int(value) or not 0 <= value < count:
            raise self.fail(path, f"must be an index in 0..{count - 1}", value)
        return int(value)

    def bone(self, value: Any, path: str) -> str:
        node = self.index(value, path, len(self.doc.nodes))
        if node not in self.bone_of:
            raise self.fail(path, "must be a node of the skeleton (not a mesh-only node)",
                            value)
        return self.skeleton.names[self.bone_of[node]]


def read(doc: Document, skeleton: Skeleton, bone_of: dict[int, int]) -> dict[str, Any]:
    """``{"VRMC_springBone": VrmSprings}`` where the document carries the extension, else
    ``{}``. bone_of: node index -> bone id, as :func:`bones.io.gltf.nodes.skeleton` gives."""
    extensions = fields(doc.gltf).get("extensions")
    if extensions is None:
        return {}
    r = _Reader(doc, skeleton, bone_of)
    top = r.obj(extensions, "extensions")
    if top.get(EXTENSION) is None:
        return {}
    from bones.physics.vrm import VrmCollider, VrmJoint, VrmSpring, VrmSprings

    ext = r.obj(top[EXTENSION], _ROOT)
    colliders = []
    for c, raw in enumerate(r.items(ext.get("colliders"), f"{_ROOT}.colliders")):
        path = f"{_ROOT}.colliders[{c}]"
        col = r.obj(raw, path)
        bone = r.bone(col.get("node"), f"{path}.node")
        shape = r.obj(col.get("shape"), f"{path}.shape")
        kinds = [k for k in ("sphere", "capsule") if shape.get(k) is not None]
        if len(kinds) != 1:
            raise r.fail(f"{path}.shape", "must hold exactly one of sphere, capsule",
                         sorted(shape))
        kind = kinds[0]
        body = r.obj(shape[kind], f"{path}.shape.{kind}")
        where = f"{path}.shape.{kind}"
        colliders.append(VrmCollider(
            bone, kind, r.vector(body.get("offset"), f"{where}.offset", (0.0, 0.0, 0.0)),
            r.number(body.get("radius"), f"{where}.radius", 0.0, 0.0),
            r.vector(body.get("tail"), f"{where}.tail", (0.0, 0.0, 0.0))))
    groups = []
    for g, raw in enumerate(r.items(ext.get("colliderGroups"), f"{_ROOT}.colliderGroups")):
        path = f"{_ROOT}.colliderGroups[{g}]"
        group = r.obj(raw, path)
        members = tuple(r.index(v, f"{path}.colliders[{i}]", len(colliders))
                        for i, v in enumerate(r.items(group.get("colliders"),
                                                      f"{path}.colliders")))
        name = group.get("name")
        groups.append((name if isinstance(name, str) else f"group{g}", members))
    springs = []
    for s, raw in enumerate(r.items(ext.get("springs"), f"{_ROOT}.springs")):
        path = f"{_ROOT}.springs[{s}]"
        spring = r.obj(raw, path)
        joints = []
        for j, jraw in enumerate(r.items(spring.get("joints"), f"{path}.joints")):
            jp = f"{path}.joints[{j}]"
            joint = r.obj(jraw, jp)
            direction = r.vector(joint.get("gravityDir"), f"{jp}.gravityDir", (0.0, -1.0, 0.0))
            size = math.sqrt(sum(v * v for v in direction))
            if size < 1e-12:
                raise r.fail(f"{jp}.gravityDir", "must be a non-zero vector", list(direction))
            joints.append(VrmJoint(
                r.bone(joint.get("node"), f"{jp}.node"),
                r.number(joint.get("hitRadius"), f"{jp}.hitRadius", 0.0, 0.0),
                r.number(joint.get("stiffness"), f"{jp}.stiffness", 1.0, 0.0),
                r.number(joint.get("gravityPower"), f"{jp}.gravityPower", 0.0, 0.0),
                (direction[0] / size, direction[1] / size, direction[2] / size),
                r.number(joint.get("dragForce"), f"{jp}.dragForce", 0.5, 0.0, 1.0)))
        used = tuple(r.index(v, f"{path}.colliderGroups[{i}]", len(groups))
                     for i, v in enumerate(r.items(spring.get("colliderGroups"),
                                                   f"{path}.colliderGroups")))
        center = spring.get("center")
        name = spring.get("name")
        springs.append(VrmSpring(name if isinstance(name, str) else f"spring{s}",
                                 tuple(joints), used,
                                 None if center is None else r.bone(center, f"{path}.center")))
    version = ext.get("specVersion")
    return {EXTENSION: VrmSprings(tuple(colliders), tuple(groups), tuple(springs),
                                  version if isinstance(version, str) else "1.0")}


def write(doc: Any, asset: Any) -> list[str]:
    """Put the asset's VRM spring bones (``asset.extras["VRMC_springBone"]``, a
    :class:`bones.physics.vrm.VrmSprings`) into the pygltflib document as the extension:
    colliders, collider groups and springs with every joint's settings, nodes by bone (the
    writer gives bone j node j), the extension listed in ``extensionsUsed``. Notes naming
    what could not be written (a description that names bones the skeleton lacks)."""
    description = asset.extras.get(EXTENSION)
    if description is None:
        return []
    skeleton = asset.skeleton
    names = set(skeleton.names)
    bones_named = ([c.bone for c in description.colliders]
                   + [j.bone for s in description.springs for j in s.joints]
                   + [s.center for s in description.springs if s.center is not None])
    missing = sorted(set(bones_named) - names)
    if missing:
        return [f"{EXTENSION}: names bones the skeleton lacks ({', '.join(missing[:5])}); "
                "not written"]
    node = skeleton.index
    colliders = []
    for c in description.colliders:
        body: dict[str, Any] = {"offset": list(c.offset), "radius": c.radius}
        if c.shape == "capsule":
            body["tail"] = list(c.tail)
        colliders.append({"node": node(c.bone), "shape": {c.shape: body}})
    groups = [{"name": name, "colliders": list(members)}
              for name, members in description.collider_groups]
    springs = []
    for s in description.springs:
        spring: dict[str, Any] = {"name": s.name, "joints": [
            {"node": node(j.bone), "hitRadius": j.hit_radius, "stiffness": j.stiffness,
             "gravityPower": j.gravity_power, "gravityDir": list(j.gravity_dir),
             "dragForce": j.drag_force} for j in s.joints]}
        if s.collider_groups:
            spring["colliderGroups"] = list(s.collider_groups)
        if s.center is not None:
            spring["center"] = node(s.center)
        springs.append(spring)
    ext: dict[str, Any] = {"specVersion": description.spec_version}
    for key, value in (("colliders", colliders), ("colliderGroups", groups),
                       ("springs", springs)):
        if value:
            ext[key] = value
    doc.extensions = {**(doc.extensions or {}), EXTENSION: ext}
    doc.extensionsUsed = [*(doc.extensionsUsed or []), EXTENSION]
    return []
