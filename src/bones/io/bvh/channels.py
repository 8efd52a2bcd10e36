"""BVH channel values to local translations and quaternions, and back.

A joint's rotation is the product of its rotation channels in CHANNELS order, each about the
already rotated axes (intrinsic; degrees in the file): ``Zrotation Yrotation Xrotation`` is
``R = Rz · Ry · Rx``. Its translation is its OFFSET with the axes it has position channels for
replaced by those channels' values.

The Euler to quaternion conversion runs in NumPy (:func:`bones.math.euler.from_axis_sequence`)
below :data:`KERNEL_MIN_ANGLES` angles and in a Numba kernel
(:func:`bones.io.bvh._kernels.rotation_tracks`) above; both agree to 1e-15.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from bones.anim.track import UNIT_SLACK, unit_aligned
from bones.io.buffers import filled_soon
from bones.math import euler
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

Channels = tuple[tuple[str, ...], ...]

_CHANNEL = {f"{a}{kind}": (kind, i) for i, a in enumerate("xyz")
            for kind in ("position", "rotation")}
#: The channel names BVH knows, in lower case.
CHANNEL_NAMES = frozenset(_CHANNEL)
_AXES = "XYZ"
#: Rotation channels over all frames (angles) from which the Numba kernel converts them
#: (about the MOTION block that the Numba scanner reads: 16 KiB of text holds some 2,000).
KERNEL_MIN_ANGLES = 2_048


@functools.lru_cache(maxsize=8)
def layout(channels: Channels) -> list[tuple[int, int, str, int]]:
    """(column, joint, kind, axis) of every channel, in column order; kind is "position" or
    "rotation", axis 0 (x), 1 (y) or 2 (z). Remembered for the last few channel lists (a
    writer asks several times); do not change the list returned."""
    out = []
    col = 0
    for j, chans in enumerate(channels):
        for c in chans:
            kind, axis = _CHANNEL[c.lower()]
            out.append((col, j, kind, axis))
            col += 1
    return out


@functools.lru_cache(maxsize=8)
def _per_joint(channels: Channels, kind: str) -> dict[int, tuple[list[int], list[int]]]:
    """joint -> (axes, columns) of its channels of one kind, in CHANNELS order."""
    out: dict[int, tuple[list[int], list[int]]] = {}
    for col, j, k, axis in layout(channels):
        if k == kind:
            axes, cols = out.setdefault(j, ([], []))
            axes.append(axis)
            cols.append(col)
    return out


def rotation_groups(channels: Channels
                    ) -> dict[tuple[int, ...], tuple[list[int], list[list[int]]]]:
    """Joints grouped by their rotation axis sequence: axes -> (joints, columns per joint)."""
    groups: dict[tuple[int, ...], tuple[list[int], list[list[int]]]] = {}
    for j, (axes, cols) in _per_joint(channels, "rotation").items():
        joints, columns = groups.setdefault(tuple(axes), ([], []))
        joints.append(j)
        columns.append(cols)
    return groups


@functools.lru_cache(maxsize=8)
def _rotation_columns(channels: Channels) -> tuple[NDArray[np.int64], NDArray[np.int64],
                                                  NDArray[np.int64], int]:
    """The joints with rotation channels (R,) in id order, their rotation columns and axes
    (R, 3) in CHANNELS order (-1 padded) and the number of rotation channels; read-only,
    remembered for the last few channel lists."""
    per_joint = _per_joint(channels, "rotation")
    joints = np.array(sorted(per_joint), dtype=np.int64)
    cols = np.full((len(joints), 3), -1, dtype=np.int64)
    axes = np.full((len(joints), 3), -1, dtype=np.int64)
    for r, j in enumerate(joints):
        a, c = per_joint[int(j)]
        axes[r, :len(a)] = a
        cols[r, :len(c)] = c
    for arr in (joints, cols, axes):
        arr.setflags(write=False)
    return joints, cols, axes, sum(len(a) for a, _ in per_joint.values())


def _use_kernel(channels: Channels, frames: int, kernel: bool | None) -> bool:
    if kernel is not None:
        return kernel
    return frames * _rotation_columns(channels)[3] >= KERNEL_MIN_ANGLES


def _kernel_tracks(channels: Channels, values: NDArray[np.float64]
                   ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The Numba path of :func:`rotation_tracks`: joints (R,) and unit keys (R, F, 4)."""
    from bones.io.bvh import _kernels

    joints, cols, axes, _ = _rotation_columns(channels)
    frames = values.shape[0]
    keys = filled_soon((len(joints), frames, 4))
    _kernels.rotation_tracks(frames * len(joints), np.ascontiguousarray(values, dtype=np.float64),
                             cols, axes, UNIT_SLACK, keys)
    return joints, keys


def _numpy_keys(channels: Channels, values: NDArray[np.float64]
                ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The NumPy path of :func:`rotation_keys`: joints (R,) and quaternions (F, R, 4)."""
    joints = _rotation_columns(channels)[0]
    out = np.empty((values.shape[0], len(joints), 4))
    row = {int(j): r for r, j in enumerate(joints)}
    for axes_seq, (members, columns) in rotation_groups(channels).items():
        radians = np.deg2rad(values[:, np.array(columns)])  # (F, G, n)
        out[:, [row[j] for j in members]] = euler.from_axis_sequence(axes_seq, radians)
    return joints, out


def rotation_keys(channels: Channels, values: NDArray[np.float64], kernel: bool | None = None
                  ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The joints with rotation channels (R,), in id order, and their unit quaternions
    (F, R, 4) (w, x, y, z) over the F frames of `values` (F, C).

    kernel: force the Numba kernel (True) or NumPy (False); by default the number of angles
    chooses (:data:`KERNEL_MIN_ANGLES`). The kernel's result is a view of (R, F, 4) keys.
    """
    if _use_kernel(channels, values.shape[0], kernel):
        joints, keys = _kernel_tracks(channels, values)
        return joints, keys.transpose(1, 0, 2)
    return _numpy_keys(channels, values)


def rotation_tracks(channels: Channels, values: NDArray[np.float64],
                    kernel: bool | None = None
                    ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """The joints with rotation channels (R,), in id order, their unit quaternions as track
    keys (R, F, 4) and those keys as :func:`bones.anim.track.unit_aligned` gives them (the
    same array where no key changes), both read-only: what ``Track.from_checked`` takes.

    The kernel (chosen as in :func:`rotation_keys`) writes each joint's keys in place,
    divided by their lengths where those are more than ``UNIT_SLACK`` from 1, and makes
    the aligned copy only where a key flips; NumPy
    transposes :func:`rotation_keys` and aligns with ``unit_aligned``.
    """
    if not _use_kernel(channels, values.shape[0], kernel):
        joints, keys = _numpy_keys(channels, values)
        keys = np.ascontiguousarray(keys.transpose(1, 0, 2))
        keys.setflags(write=False)
        return joints, keys, unit_aligned(keys)
    from bones.io.bvh import _kernels

    joints, keys = _kernel_tracks(channels, values)
    keys.setflags(write=False)
    if not _kernels.any_flip(keys):
        return joints, keys, keys
    aligned = filled_soon(keys.shape)
    _kernels.sign_aligned(keys, aligned)
    aligned.setflags(write=False)
    return joints, keys, aligned


def translation_keys(skeleton: Skeleton, channels: Channels, values: NDArray[np.float64]
                     ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The joints with position channels (P,), in id order, and their translations
    (P, F, 3): the OFFSET with the channels' axes replaced by their values."""
    per_joint = _per_joint(channels, "position")
    joints = np.array(sorted(per_joint), dtype=np.int64)
    out = np.empty((len(joints), values.shape[0], 3))
    out[:] = skeleton.rest_translation[joints][:, None, :]
    for r, j in enumerate(joints):
        axes, cols = per_joint[int(j)]
        out[r][:, axes] = values[:, cols]
    return joints, out


def channels_to_arrays(skeleton: Skeleton, channels: Channels, values: NDArray[np.float64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Local translations (F, J, 3) and unit quaternions (F, J, 4) from raw channel values
    (F, C): identity rotations and the OFFSETs where a joint has no such channels."""
    frames = values.shape[0]
    translation = np.empty((frames, skeleton.n_bones, 3))
    translation[:] = skeleton.rest_translation
    rotation = np.empty((frames, skeleton.n_bones, 4))
    rotation[:] = (1.0, 0.0, 0.0, 0.0)
    joints, keys = translation_keys(skeleton, channels, values)
    translation[:, joints] = keys.transpose(1, 0, 2)
    joints, keys = rotation_keys(channels, values)
    rotation[:, joints] = keys
    return translation, rotation


def channels_to_pose(skeleton: Skeleton, channels: Channels, values: NDArray[np.float64]
                     ) -> Pose:
    """Local poses (batch (F,)) from raw channel values (F, C): see channels_to_arrays."""
    translation, rotation = channels_to_arrays(skeleton, channels, values)
    frames, j = translation.shape[:2]
    return Pose(translation, rotation, np.ones((frames, j, 3)), np.zeros((frames, j)))


def pose_to_channels(channels: Channels, translation: NDArray[np.float64],
                     rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    """Raw channel values (F, C) of local translations (F, J, 3) and unit quaternions
    (F, J, 4): the inverse of channels_to_arrays.

    Rotations go back to each joint's own order; a joint with fewer than three rotation
    channels gets the angles of the full order with the missing axes last (exact when its
    rotation has no part about them). Each angle is unwrapped over frames.
    """
    frames = translation.shape[0]
    cols = layout(channels)
    out = np.empty((frames, len(cols)))
    for col, j, kind, axis in cols:
        if kind == "position":
            out[:, col] = translation[:, j, axis]
    for axes, (joints, columns) in rotation_groups(channels).items():
        full = list(axes) + [a for a in range(3) if a not in axes]
        order = "".join(_AXES[a] for a in full)
        angles = np.rad2deg(np.unwrap(euler.to_euler(rotation[:, joints], order), axis=0))
        out[:, np.array(columns)] = angles[..., : len(axes)]
    return out
