"""Helpers for the retarget tests: a humanoid built from world joint positions under any naming
scheme, clips of smooth random motion, and forward kinematics written independently of bones
(SciPy rotations composed bone by bone)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

import bones
from bones.anim import Track

#: A T-pose humanoid, Y up, facing +z, its left at +x: role -> (parent role, world head).
#: Arms lie exactly along x and legs exactly along -y.
TEMPLATE: dict[str, tuple[str | None, tuple[float, float, float]]] = {
    "root": (None, (0.0, 0.0, 0.0)),
    "hips": ("root", (0.0, 1.0, 0.0)),
    "spine": ("hips", (0.0, 1.1, -0.01)),
    "chest": ("spine", (0.0, 1.3, -0.02)),
    "neck": ("chest", (0.0, 1.5, 0.0)),
    "head": ("neck", (0.0, 1.6, 0.02)),
    "headEnd": ("head", (0.0, 1.8, 0.02)),
}
for _s, _x in (("L", 1.0), ("R", -1.0)):
    TEMPLATE.update({
        f"shoulder{_s}": ("chest", (0.05 * _x, 1.45, 0.0)),
        f"upperArm{_s}": (f"shoulder{_s}", (0.2 * _x, 1.45, 0.0)),
        f"upperArmB{_s}": (f"upperArm{_s}", (0.35 * _x, 1.45, 0.0)),
        f"lowerArm{_s}": (f"upperArmB{_s}", (0.5 * _x, 1.45, 0.0)),
        f"lowerArmB{_s}": (f"lowerArm{_s}", (0.62 * _x, 1.45, 0.0)),
        f"hand{_s}": (f"lowerArmB{_s}", (0.75 * _x, 1.45, 0.0)),
        f"index1{_s}": (f"hand{_s}", (0.82 * _x, 1.45, 0.02)),
        f"index2{_s}": (f"index1{_s}", (0.86 * _x, 1.45, 0.02)),
        f"index3{_s}": (f"index2{_s}", (0.89 * _x, 1.45, 0.02)),
        f"thumb1{_s}": (f"hand{_s}", (0.78 * _x, 1.44, 0.04)),
        f"thumb2{_s}": (f"thumb1{_s}", (0.8 * _x, 1.44, 0.07)),
        f"thumb3{_s}": (f"thumb2{_s}", (0.82 * _x, 1.44, 0.09)),
        f"upperLeg{_s}": ("hips", (0.1 * _x, 0.95, 0.0)),
        f"upperLegB{_s}": (f"upperLeg{_s}", (0.1 * _x, 0.72, 0.0)),
        f"lowerLeg{_s}": (f"upperLegB{_s}", (0.1 * _x, 0.5, 0.0)),
        f"lowerLegB{_s}": (f"lowerLeg{_s}", (0.1 * _x, 0.3, 0.0)),
        f"foot{_s}": (f"lowerLegB{_s}", (0.1 * _x, 0.08, 0.0)),
        f"toes{_s}": (f"foot{_s}", (0.1 * _x, 0.0, 0.12)),
        f"toesEnd{_s}": (f"toes{_s}", (0.1 * _x, 0.0, 0.2)),
    })


def _both_sides(fmt: dict[str, str]) -> dict[str, str]:
    return {role + s: name.format(side=side) for s, side in (("L", "Left"), ("R", "Right"))
            for role, name in fmt.items()}


#: The template named as Mixamo names its bones (without the namespace), split segments left
#: out: a T-pose rig.
T_RIG = {"root": "Root", "hips": "Hips", "spine": "Spine", "chest": "Spine1", "neck": "Neck",
         "head": "Head",
         **_both_sides({"shoulder": "{side}Shoulder", "upperArm": "{side}Arm",
                        "lowerArm": "{side}ForeArm", "hand": "{side}Hand",
                        "index1": "{side}HandIndex1", "index2": "{side}HandIndex2",
                        "index3": "{side}HandIndex3", "thumb1": "{side}HandThumb1",
                        "thumb2": "{side}HandThumb2", "thumb3": "{side}HandThumb3",
                        "upperLeg": "{side}UpLeg", "lowerLeg": "{side}Leg",
                        "foot": "{side}Foot", "toes": "{side}ToeBase"})}


def humanoid(names: dict[str, str], extra: tuple[tuple[str, str, tuple], ...] = ()
             ) -> bones.Skeleton:
    """The template with each role in `names` given that bone name (roles not named are left
    out; a bone hangs from its nearest named ancestor), plus `extra` bones (name, parent
    name, world head)."""
    order, parents, heads = [], [], []
    index: dict[str, int] = {}
    for role, (parent, head) in TEMPLATE.items():
        if role not in names:
            continue
        up = parent
        while up is not None and up not in names:
            up = TEMPLATE[up][0]
        index[names[role]] = len(order)
        order.append(names[role])
        parents.append(-1 if up is None else index[names[up]])
        heads.append(head)
    for name, parent, head in extra:
        index[name] = len(order)
        order.append(name)
        parents.append(index[parent])
        heads.append(head)
    heads = np.array(heads, dtype=np.float64)
    parents = np.array(parents)
    offsets = heads - np.where(parents[:, None] >= 0, heads[np.maximum(parents, 0)], 0.0)
    return bones.Skeleton(order, parents, dim=3, rest_translation=offsets)


def wiggle(skeleton: bones.Skeleton, frames: int = 40, fps: float = 30.0, seed: int = 3,
           amplitude: float = 0.5, walk: float = 0.0, mover: str = "Hips") -> bones.Clip:
    """A clip turning every bone by smooth random rotations (up to `amplitude` radians) from
    its rest rotation, the bone `mover` (the root where there is none so named) moving along
    +z at `walk` units per second and swaying."""
    moving = skeleton.find(mover)
    moving = skeleton.roots[0] if moving is None else moving
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / fps
    tracks = []
    for j, name in enumerate(skeleton.names):
        phase = rng.uniform(0, 2 * np.pi, 3)
        speed = rng.uniform(0.5, 2.0, 3)
        rotvec = amplitude * np.sin(speed * t[:, None] * 2 * np.pi + phase) / np.sqrt(3)
        q = Rotation.from_rotvec(rotvec) * Rotation.from_quat(
            skeleton.rest_rotation[j, [1, 2, 3, 0]])
        xyzw = q.as_quat()
        tracks.append(Track(name, "rotation", t, xyzw[:, [3, 0, 1, 2]]))
        if j == moving:
            path = skeleton.rest_translation[j] + np.stack(
                [0.05 * np.sin(3 * t), 0.03 * np.sin(5 * t), walk * t], axis=1)
            tracks.append(Track(name, "translation", t, path))
    return bones.Clip("wiggle", skeleton, tracks)


def world(skeleton: bones.Skeleton, pose: bones.Pose) -> tuple[list[Rotation], np.ndarray]:
    """Independent forward kinematics of a 3D pose of batch (F,): per bone its world rotation
    (a SciPy Rotation of F) and the world heads (F, J, 3), from translations and rotations
    (every bone follows its parent; lengths 0, unit scale)."""
    frames = pose.shape[0]
    rot: list[Rotation] = []
    heads = np.zeros((frames, skeleton.n_bones, 3))
    for j in range(skeleton.n_bones):
        local = Rotation.from_quat(pose.rotation[:, j][:, [1, 2, 3, 0]])
        p = int(skeleton.parents[j])
        if p < 0:
            rot.append(local)
            heads[:, j] = pose.translation[:, j]
        else:
            rot.append(rot[p] * local)
            heads[:, j] = heads[:, p] + rot[p].apply(pose.translation[:, j])
    return rot, heads


def direction(heads: np.ndarray, a: int, b: int) -> np.ndarray:
    """Unit vectors (F, 3) from joint a to joint b."""
    d = heads[:, b] - heads[:, a]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def angle_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angles in radians between vectors (..., 3), accurate near 0 (atan2 of sine and
    cosine, not the arc cosine)."""
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, axis=-1))
