"""Foot planting: feet that rest on the ground in the source clip held still on the target.

Contacts are found on the source, where a foot's head is near the lowest height any foot
reaches in the clip and moves slowly (:func:`find_contacts`). On the target, each run of
contact frames gets one planted point, the mean of where the retargeted foot is over the run,
and the leg (upper leg, lower leg) is turned by the analytic two-bone solver of
:mod:`bones.ik` so the foot's head lies there in every frame of the run; the foot keeps the
world rotation the transfer gave it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from bones.anim.track import unit_aligned
from bones.math import quaternion as quat
from bones.pose.fk import fk
from bones.pose.pose import Pose
from bones.retarget.reference import world_rotations

if TYPE_CHECKING:
    from bones.retarget.transfer import _Reference

#: Contact thresholds (the defaults of :func:`bones.retarget.retarget` too): a foot head
#: within this fraction of the leg length above the lowest foot height of the clip ...
CONTACT_HEIGHT = 0.08
#: ... moving slower than this many leg lengths per second.
CONTACT_SPEED = 0.4


def find_contacts(heads: NDArray[np.float64], times: NDArray[np.float64],
                  up: NDArray[np.float64], leg: float, contact_height: float = CONTACT_HEIGHT,
                  contact_speed: float = CONTACT_SPEED, min_frames: int = 2
                  ) -> NDArray[np.bool_]:
    """Which frames each foot rests on the ground: heads (F, N, 3) world positions of N feet
    at times (F,) seconds, `up` the unit up axis (3,), `leg` the leg length. A contact is a
    head within ``contact_height * leg`` of the lowest head height of the clip and moving
    slower than ``contact_speed * leg`` per second; runs shorter than `min_frames` frames are
    dropped. Returns (F, N) booleans."""
    heads = np.asarray(heads, dtype=np.float64)
    frames = heads.shape[0]
    height = heads @ up
    if frames < 2:
        return np.zeros(height.shape, dtype=bool)
    velocity = np.gradient(heads, times, axis=0)
    speed = np.linalg.norm(velocity, axis=-1)
    contact = (height - height.min() <= contact_height * leg) & (speed <= contact_speed * leg)
    for n in range(contact.shape[1]):
        for start, end in runs(contact[:, n]):
            if end - start < min_frames:
                contact[start:end, n] = False
    return contact


def runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, end) of every run of True in a 1D mask, end exclusive."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(),
                    strict=True))


def plant_feet(source: _Reference, target: _Reference, poses: Pose, times: NDArray[np.float64],
               rotation: NDArray[np.float64], hips_local: NDArray[np.float64], *,
               contact_height: float = CONTACT_HEIGHT, contact_speed: float = CONTACT_SPEED
               ) -> NDArray[np.float64]:
    """The retargeted rotations (Jt, F, 4) with the legs turned to hold the feet still while
    they rest on the ground in the source `poses` (batch (F,)); the hips (F, 3) stay as
    given. The feet's goals come from one FK of the frames before any leg turns (turning
    one leg moves neither the hips nor the other foot)."""
    from bones.ik.chain import Chain

    src, tgt = source.skeleton, target.skeleton
    sides = ("left", "right")
    s_feet = [source.map.id(s + "Foot") for s in sides]
    contact = find_contacts(fk(src, poses)[:, s_feet][..., :3, 3], times, source.frame[:, 1],
                            source.leg, contact_height, contact_speed)
    local = _target_poses(target, rotation, hips_local)
    world = None
    for n, side in enumerate(sides):
        upper, lower, foot = (target.map.id(side + r) for r in ("UpperLeg", "LowerLeg", "Foot"))
        frames = np.flatnonzero(contact[:, n])
        if frames.size == 0:
            continue
        if world is None:
            world = fk(tgt, local)
        goal = world[:, foot, :3, 3].copy()
        for start, end in runs(contact[:, n]):
            goal[start:end] = goal[start:end].mean(axis=0)
        before = world_rotations(tgt, local.rotation[frames])
        solved, _ = Chain(tgt, upper, foot).solve(local[frames], goal[frames], "two_bone")
        after = world_rotations(tgt, solved.rotation)
        keep = quat.multiply(quat.conjugate(after[:, lower]), before[:, foot])
        new_rotation = solved.rotation
        new_rotation[:, foot] = keep / np.linalg.norm(keep, axis=-1, keepdims=True)
        local.rotation[frames] = new_rotation
    out = np.ascontiguousarray(np.moveaxis(local.rotation, 1, 0))
    return np.array(unit_aligned(out))


def _target_poses(target: _Reference, rotation: NDArray[np.float64],
                  hips_local: NDArray[np.float64]) -> Pose:
    """The retargeted frames as a Pose of batch (F,) on the target."""
    ref = target.pose
    frames = rotation.shape[1]
    translation = np.broadcast_to(ref.translation, (frames, *ref.translation.shape)).copy()
    translation[:, target.map.id("hips")] = hips_local
    return Pose(translation, np.moveaxis(rotation, 1, 0), ref.scale, ref.length)
