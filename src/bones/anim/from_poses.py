"""Clips from sequences of poses (frames), keeping only the channels that move."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from bones.anim.clip import Clip
from bones.anim.track import Track
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton


def clip_from_poses(name: str, skeleton: Skeleton, poses: Pose, *, fps: float | None = None,
                    times: ArrayLike | None = None, interpolation: str = "linear") -> Clip:
    """A clip whose keys are the frames of `poses` (batch shape (F,)).

    Frame f is keyed at f / fps seconds, or at times[f] (seconds, increasing) when given.
    Only the (bone, channel) pairs that differ from the skeleton's setup pose in some frame
    get a track (the tutorial's bone-related keyframes); such a track has a key per frame.
    2D channels: angle, length, translation, scale, shear; 3D: rotation, translation, scale,
    length.
    """
    if poses.dim != skeleton.dim or poses.n_bones != skeleton.n_bones:
        raise ValueError(f"poses ({poses.dim}D, {poses.n_bones} bones) do not fit the "
                         f"skeleton ({skeleton.dim}D, {skeleton.n_bones} bones)")
    if len(poses.shape) != 1 or poses.shape[0] == 0:
        raise ValueError(f"poses need one batch axis of frames, got batch shape {poses.shape}")
    frames = poses.shape[0]
    if (fps is None) == (times is None):
        raise ValueError("give exactly one of fps and times")
    if times is None:
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive number, got {fps}")
        t = np.arange(frames) / float(fps)
    else:
        t = np.asarray(times, dtype=np.float64)
        if t.shape != (frames,):
            raise ValueError(f"times must have shape ({frames},), got {t.shape}")
    rest = skeleton.rest_pose()
    rot_channel = "angle" if skeleton.dim == 2 else "rotation"
    fields = [(rot_channel, poses.rotation, rest.rotation), ("length", poses.length, rest.length),
              ("translation", poses.translation, rest.translation),
              ("scale", poses.scale, rest.scale)]
    if skeleton.dim == 2 and (poses.has_shear or rest.has_shear):
        fields.append(("shear", poses.shear, rest.shear))
    tracks = []
    for j, bone in enumerate(skeleton.names):
        for channel, values, setup in fields:
            v = values[:, j].reshape(frames, -1)
            if np.any(v != setup[j].reshape(1, -1)):
                tracks.append(Track(bone, channel, t, v, interpolation))
    return Clip(name, skeleton, tracks, duration=float(t[-1]))
