"""Reference poses and body frames: what retargeting compares two skeletons through.

- :func:`world_rotations`: world rotations of 3D poses (rotation only, scale left out).
- :func:`body_frame`: a skeleton's left, up and forward axes in a pose, from its hips, head
  and legs, snapped to the world axes they lie nearest (so a Y-up and a Z-up rig differ by an
  exact quarter turn).
- :func:`tpose`: a pose with the arms straight out to the sides and the legs straight down.
- :func:`leg_length`: thigh plus shin, the measure that scales root motion.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bones.math import quaternion as quat
from bones.pose.fk import fk_numpy
from bones.pose.pose import Pose
from bones.retarget.bonemap import BoneMap, map_bones
from bones.skeleton.skeleton import ABSOLUTE_ANGLE, Skeleton


def world_rotations(skeleton: Skeleton, rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    """World rotations (..., J, 4) of local rotations (..., J, 4) of a 3D skeleton: each
    bone's rotation after its parent's (absolute-angle bones and roots keep their own); one
    batched product per depth level. Scale is not part of it."""
    world = np.array(rotation, dtype=np.float64)
    absolute = (skeleton.flags & ABSOLUTE_ANGLE).astype(bool)
    for level in skeleton.levels:
        parents = skeleton.parents[level]
        keep = (parents < 0) | absolute[level]
        if keep.all():
            continue
        moving, their_parents = level[~keep], parents[~keep]
        world[..., moving, :] = quat.multiply(world[..., their_parents, :],
                                              world[..., moving, :])
    return world


def positions(skeleton: Skeleton, pose: Pose) -> NDArray[np.float64]:
    """World heads (..., J, D) of a pose."""
    dim = skeleton.dim
    return fk_numpy(skeleton, pose)[..., :dim, dim]


def body_frame(bone_map: BoneMap, heads: NDArray[np.float64], snap: bool = True
               ) -> NDArray[np.float64]:
    """The body's axes as the columns (left, up, forward) of a rotation matrix (3, 3), from
    the world heads (J, 3) of a pose: up from the hips to the head (or the highest spine bone
    mapped), left from the right thigh to the left one (or the right upper arm to the left),
    forward = left × up. snap: each axis replaced by the signed world axis nearest it (where
    the three stay distinct), so rigs built along the world axes compare exactly.

    ValueError naming the humanoid bones missing for up or for left, or the bones that lie
    where no up or left direction can be told."""
    ids = bone_map.ids()
    top = next((ids[h] for h in ("head", "neck", "upperChest", "chest", "spine") if h in ids),
               None)
    if "hips" not in ids or top is None:
        raise ValueError("body frame: the skeleton needs 'hips' and one of head, neck, "
                         "upperChest, chest, spine mapped")
    up = heads[top] - heads[ids["hips"]]
    pair = next(((ids["left" + p], ids["right" + p]) for p in ("UpperLeg", "UpperArm", "Foot",
                                                               "Hand")
                 if "left" + p in ids and "right" + p in ids), None)
    if pair is None:
        raise ValueError("body frame: the skeleton needs a left and a right leg or arm mapped")
    left = heads[pair[0]] - heads[pair[1]]
    size = float(np.linalg.norm(up))
    if not size > 0.0:
        raise ValueError(f"body frame: bone {bone_map.skeleton.names[top]!r} lies on the hips "
                         f"{bone_map['hips']!r}, so the body has no up direction")
    up = up / size
    left = left - up * (left @ up)
    if not float(np.linalg.norm(left)) > 1e-9 * size:
        raise ValueError(f"body frame: the left and right bones "
                         f"{bone_map.skeleton.names[pair[0]]!r} and "
                         f"{bone_map.skeleton.names[pair[1]]!r} do not lie side by side")
    left = left / np.linalg.norm(left)
    frame = np.stack([left, up, np.cross(left, up)], axis=1)
    if not snap:
        return frame
    snapped = np.zeros((3, 3))
    axes = np.argmax(np.abs(frame), axis=0)
    if len(set(axes.tolist())) < 3:
        return frame
    for c, a in enumerate(axes):
        snapped[a, c] = np.sign(frame[a, c])
    return snapped if np.linalg.det(snapped) > 0 else frame


def leg_length(bone_map: BoneMap, heads: NDArray[np.float64],
               lengths: NDArray[np.float64] | None = None) -> float:
    """Thigh plus shin, averaged over the legs mapped, in skeleton units: the distances from
    the upper leg's head to the lower leg's and on to the foot's (to the lower leg's tip,
    its `lengths` entry (J,), where no foot is mapped: the tutorial's 2D fighters). ValueError
    where no leg is mapped."""
    ids = bone_map.ids()
    out = []
    for side in ("left", "right"):
        upper, lower, foot = (ids.get(side + r) for r in ("UpperLeg", "LowerLeg", "Foot"))
        if upper is None or lower is None:
            continue
        thigh = float(np.linalg.norm(heads[lower] - heads[upper]))
        if foot is not None:
            out.append(thigh + float(np.linalg.norm(heads[foot] - heads[lower])))
        elif lengths is not None:
            out.append(thigh + float(lengths[lower]))
    if not out or min(out) <= 0.0:
        raise ValueError("leg length: the skeleton needs a leg of non-zero length mapped "
                         "(leftUpperLeg, leftLowerLeg, leftFoot)")
    return float(np.mean(out))


#: The limb segments a T-pose straightens: (bone, the bone its segment ends at, direction in
#: the body frame: 0 left, 1 up, with its sign for the left side).
_TPOSE_SEGMENTS = (
    ("UpperArm", ("LowerArm",), (0, 1.0)),
    ("LowerArm", ("Hand",), (0, 1.0)),
    ("Hand", ("MiddleProximal",), (0, 1.0)),
    ("UpperLeg", ("LowerLeg",), (1, -1.0)),
    ("LowerLeg", ("Foot",), (1, -1.0)),
)


def tpose(skeleton: Skeleton, bone_map: BoneMap | None = None, pose: Pose | None = None
          ) -> Pose:
    """The skeleton in a T-pose: from `pose` (the rest pose by default), each upper arm,
    forearm and hand turned by the smallest rotation that points it straight out to its side
    along the body's left axis, each thigh and shin straight down (see :func:`body_frame`);
    every other bone keeps its local rotation, so twist and the spine stay as they were.

    A segment runs from a bone's head to the head of the next bone of its limb (for a hand,
    its middle finger; a hand without one mapped keeps its rotation). 3D only.
    """
    if skeleton.dim != 3:
        raise ValueError("tpose: a T-pose is defined for 3D skeletons")
    bone_map = map_bones(skeleton) if bone_map is None else bone_map
    if pose is None:
        key = (id(skeleton), tuple(bone_map.bones.items()))
        cached = _TPOSES.get(key)
        if cached is None or cached[0] is not skeleton:
            if len(_TPOSES) > 64:
                _TPOSES.clear()
            cached = _TPOSES[key] = (skeleton, _tpose(skeleton, bone_map,
                                                      skeleton.rest_pose()))
        return cached[1].copy()
    if pose.shape != ():
        raise ValueError(f"tpose: one pose, not a batch of shape {pose.shape}")
    return _tpose(skeleton, bone_map, pose.copy())


#: T-poses from the rest poses of the skeletons seen last: (id, bone map items) ->
#: (skeleton, pose). Skeletons are immutable; cleared when it grows past 64.
_TPOSES: dict[tuple, tuple[Skeleton, Pose]] = {}


def _tpose(skeleton: Skeleton, bone_map: BoneMap, pose: Pose) -> Pose:
    """:func:`tpose` of an unbatched pose of one's own (it is changed)."""
    ids = bone_map.ids()
    heads = positions(skeleton, pose)
    frame = body_frame(bone_map, heads)
    world = world_rotations(skeleton, pose.rotation)
    turned: list[int] = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for role, ends, (axis, direction) in _TPOSE_SEGMENTS:
            bone = ids.get(side + role)
            end = next((ids[side + e] for e in ends if side + e in ids), None)
            if bone is None or end is None:
                continue
            have = heads[end] - heads[bone]
            if np.linalg.norm(have) < 1e-12:
                continue
            want = frame[:, axis] * (direction * (sign if axis == 0 else 1.0))
            turn = arc(have, want)
            below = np.array(skeleton.subtree(bone))
            world[below] = quat.multiply(turn, world[below])
            heads[below] = heads[bone] + (heads[below] - heads[bone]) @ quat.to_matrix(turn).T
            turned.append(bone)
    rotation = pose.rotation
    for bone in turned:
        parent = int(skeleton.parents[bone])
        local = world[bone]
        if parent >= 0 and not skeleton.flags[bone] & ABSOLUTE_ANGLE:
            local = quat.multiply(quat.conjugate(world[parent]), local)
        rotation[bone] = local / np.linalg.norm(local)
    return Pose(pose.translation, rotation, pose.scale, pose.length)


def arc(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The smallest rotation (4,) taking direction a (3,) to direction b (3,); a half turn
    about a perpendicular axis where they are opposite."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    d = float(a @ b)
    if d < -1.0 + 1e-12:
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        perp /= np.linalg.norm(perp)
        return np.array([0.0, *perp])
    q = np.array([1.0 + d, *np.cross(a, b)])
    return q / np.linalg.norm(q)
