"""Clips packed into flat arrays for the sampling kernel, and the flat pose layout.

A pose of J bones in D dimensions is laid out flat as F = J (2D + R + 1) numbers:
``[translation (J, D) | rotation (J, R) | scale (J, D) | length (J,)]`` with R = 1 in 2D
(angle) and 4 in 3D (quaternion). Each track writes its C components to consecutive columns.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from bones.anim import _kernels
from bones.anim.track import CHANNELS, Track
from bones.math.transform import rotation_shape
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

if TYPE_CHECKING:
    from bones.anim.clip import Clip

#: Batches of at least this many track samples (rows x tracks) use the threaded kernel.
PARALLEL_SAMPLES = 2_000_000


def _rot_width(dim: int) -> int:
    return 4 if rotation_shape(dim) else 1


FIELDS = ("translation", "rotation", "scale", "length")


def field_widths(skeleton: Skeleton) -> dict[str, int]:
    """Numbers per pose of each field: J D, J R, J D and J."""
    j, d = skeleton.n_bones, skeleton.dim
    return {"translation": j * d, "rotation": j * _rot_width(d), "scale": j * d, "length": j}


def field_offsets(skeleton: Skeleton) -> dict[str, int]:
    """First flat column of each pose field, plus the total width F under ``"size"``."""
    offsets, column = {}, 0
    for f, width in field_widths(skeleton).items():
        offsets[f] = column
        column += width
    return {**offsets, "size": column}


def track_column(skeleton: Skeleton, bone: int, track: Track) -> tuple[str, int]:
    """The pose field a track of `bone` writes and its first column within a pose's row of
    that field."""
    field, first, _, _ = CHANNELS[track.channel]
    per_bone = {"translation": skeleton.dim, "rotation": _rot_width(skeleton.dim),
                "scale": skeleton.dim, "length": 1}[field]
    return field, bone * per_bone + first


def _pose_of(translation: NDArray[np.float64], rotation: NDArray[np.float64],
             scale: NDArray[np.float64], length: NDArray[np.float64]) -> Pose:
    """A Pose around fresh C-contiguous float64 arrays of matching shapes, without the copy
    ``Pose(...)`` makes (the arrays were just written by the sampling kernel)."""
    pose = Pose.__new__(Pose)
    pose.translation, pose.rotation, pose.scale, pose.length = (translation, rotation, scale,
                                                                length)
    return pose


def flatten(pose: Pose) -> NDArray[np.float64]:
    """A pose as flat rows (..., F) (see the module docstring)."""
    sh = pose.shape
    return np.concatenate([pose.translation.reshape(*sh, -1), pose.rotation.reshape(*sh, -1),
                           pose.scale.reshape(*sh, -1), pose.length.reshape(*sh, -1)], axis=-1)


def unflatten(skeleton: Skeleton, flat: NDArray[np.float64]) -> Pose:
    """Flat rows (..., F) as a Pose of batch shape (...)."""
    j, d = skeleton.n_bones, skeleton.dim
    off = field_offsets(skeleton)
    sh = flat.shape[:-1]
    rot = flat[..., off["rotation"]: off["scale"]]
    return Pose(flat[..., : off["rotation"]].reshape(*sh, j, d),
                rot.reshape(*sh, j, *rotation_shape(d)),
                flat[..., off["scale"]: off["length"]].reshape(*sh, j, d),
                flat[..., off["length"]:].reshape(*sh, j))


class PackedClips:
    """Clips of one skeleton packed into the flat arrays :func:`_kernels.sample` reads.

    Within a clip, tracks with identical key times form one time group (a bone's channels
    usually share keys; baked and mocap clips share them across bones), so the kernel finds
    the key segment once per group and time.

    Per clip: ``clip_group0`` (C+1,) group ranges. Per group: ``key0`` (G+1,) ranges into
    ``key_t`` (seconds), ``inv_step`` (G,) 1 / key spacing for evenly keyed groups (else 0),
    ``group_track0`` (G+1,) track ranges. Per track (in group order): ``seg0`` into
    ``seg_code``/``seg_bez`` (its curve per key segment, stored at the segment's first key),
    ``val0`` into the flat ``vals``/``tan_in``/``tan_out``, ``width``, ``kind`` (VECTOR,
    SLERP, NLERP), ``target`` (first flat pose column), and ``field`` / ``column`` (the
    Pose field, as an index of :data:`FIELDS`, and first column in its row).
    """

    def __init__(self, skeleton: Skeleton, clips: Sequence[Clip]) -> None:
        self.skeleton = skeleton
        tracks: list[tuple[int, Track]] = []
        groups: list[NDArray[np.float64]] = []
        clip_group0, group_track0 = [0], [0]
        for clip in clips:
            if clip.skeleton is not skeleton and clip.skeleton != skeleton:
                raise ValueError(f"clip {clip.name!r} is bound to another skeleton")
            by_times: dict[bytes, list[tuple[int, Track]]] = {}
            for bone, track in zip(clip.bone_ids, clip.tracks, strict=True):
                by_times.setdefault(track.times.tobytes(), []).append((int(bone), track))
            for members in by_times.values():
                groups.append(members[0][1].times)
                tracks.extend(members)
                group_track0.append(len(tracks))
            clip_group0.append(len(groups))
        self.clip_group0 = np.array(clip_group0, dtype=np.int64)
        self.group_track0 = np.array(group_track0, dtype=np.int64)
        self.key0 = np.concatenate([[0], np.cumsum([len(g) for g in groups])]).astype(np.int64)
        self.inv_step = np.array([_inverse_step(g) for g in groups], dtype=np.float64)
        counts = np.array([t.key_count for _, t in tracks], dtype=np.int64)
        widths = np.array([t.width for _, t in tracks], dtype=np.int64)
        self.seg0 = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64) \
            if tracks else np.zeros(0, dtype=np.int64)
        self.val0 = np.concatenate([[0], np.cumsum(counts * widths)[:-1]]).astype(np.int64) \
            if tracks else np.zeros(0, dtype=np.int64)
        self.width = widths
        self.kind = np.array([0 if not t.is_quaternion else
                              (_kernels.SLERP if t.rotation == "slerp" else _kernels.NLERP)
                              for _, t in tracks], dtype=np.int8)
        columns = [track_column(skeleton, b, t) for b, t in tracks]
        self.field = np.array([FIELDS.index(f) for f, _ in columns], dtype=np.int64)
        self.column = np.array([c for _, c in columns], dtype=np.int64)
        offsets = field_offsets(skeleton)
        self.target = np.array([offsets[f] + c for f, c in columns], dtype=np.int64)

        def cat(parts: list[NDArray], shape: tuple[int, ...], dtype: type) -> NDArray:
            return np.ascontiguousarray(np.concatenate(parts) if parts else np.zeros(shape),
                                        dtype=dtype)

        self.key_t = cat(groups, (0,), np.float64)
        # A track's last key gets a dummy segment so that seg0 + key index stays in range.
        self.seg_code = cat([np.append(t.codes, 0) for _, t in tracks], (0,), np.int8)
        self.seg_bez = cat([np.vstack([_or_zeros(t.bezier, (t.key_count - 1, 4)),
                                       np.zeros((1, 4))]) for _, t in tracks], (0, 4),
                           np.float64)
        self.vals = cat([t.eval_values.ravel() for _, t in tracks], (0,), np.float64)
        tangents = [t.eval_tangents() for _, t in tracks]
        self.tan_in = cat([_or_zeros(a, t.values.shape).ravel()
                           for (_, t), (a, _) in zip(tracks, tangents, strict=True)],
                          (0,), np.float64)
        self.tan_out = cat([_or_zeros(b, t.values.shape).ravel()
                            for (_, t), (_, b) in zip(tracks, tangents, strict=True)],
                           (0,), np.float64)
        self.rest = flatten(skeleton.rest_pose())

    def _run(self, clip_ids: NDArray[np.int64], local_times: NDArray[np.float64],
             tbase: NDArray[np.int64], tstride: NDArray[np.int64], out: NDArray[np.float64],
             parallel: bool | None) -> None:
        if parallel is None:
            parallel = local_times.shape[0] * len(self.width) >= PARALLEL_SAMPLES
        kernel = _kernels.sample_parallel if parallel else _kernels.sample
        kernel(np.ascontiguousarray(clip_ids, dtype=np.int64),
               np.ascontiguousarray(local_times, dtype=np.float64), self.clip_group0,
               self.key0, self.key_t, self.inv_step, self.group_track0, self.seg0,
               self.seg_code, self.seg_bez, self.val0, self.width, self.kind, tbase, tstride,
               self.vals, self.tan_in, self.tan_out, out)

    def sample_flat(self, clip_ids: NDArray[np.int64], local_times: NDArray[np.float64],
                    out: NDArray[np.float64] | None = None, *, parallel: bool | None = None
                    ) -> NDArray[np.float64]:
        """Flat poses (N, F) of clips clip_ids (N,) at clip-local seconds local_times (N,).

        out: an optional C-contiguous float64 (N, F) array to write into.
        parallel: spread the rows over Numba's threads; by default only for batches of at
        least :data:`PARALLEL_SAMPLES` track samples (threads cost more than they give on
        small batches and on a busy machine).
        """
        n, width = local_times.shape[0], self.rest.shape[0]
        if out is None:
            out = np.empty((n, width))
        elif out.shape != (n, width) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous float64 array of shape {(n, width)}")
        out[:] = self.rest
        self._run(clip_ids, local_times, self.target, np.full(len(self.target), width),
                  out.reshape(-1), parallel)
        return out

    def sample_pose(self, clip_ids: NDArray[np.int64], local_times: NDArray[np.float64],
                    shape: tuple[int, ...], *, parallel: bool | None = None) -> Pose:
        """Poses of batch `shape` (N = prod(shape) samples): the kernel writes each Pose field
        in place, so nothing is copied after sampling."""
        s = self.skeleton
        n = local_times.shape[0]
        widths = field_widths(s)
        sizes = np.array([widths[f] for f in FIELDS], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(sizes * n)])
        buffer = np.empty(int(starts[-1]))
        off = field_offsets(s)
        rest = {f: self.rest[off[f]: off[f] + widths[f]] for f in FIELDS}
        blocks = {f: buffer[starts[k]: starts[k + 1]].reshape(n, widths[f])
                  for k, f in enumerate(FIELDS)}
        for f in FIELDS:
            blocks[f][:] = rest[f]
        self._run(clip_ids, local_times, starts[self.field] + self.column, sizes[self.field],
                  buffer, parallel)
        j, d = s.n_bones, s.dim
        return _pose_of(blocks["translation"].reshape(*shape, j, d),
                        blocks["rotation"].reshape(*shape, j, *rotation_shape(d)),
                        blocks["scale"].reshape(*shape, j, d),
                        blocks["length"].reshape(*shape, j))


def _or_zeros(a: NDArray[np.float64] | None, shape: tuple[int, ...]) -> NDArray[np.float64]:
    return np.zeros(shape) if a is None else a


def _inverse_step(times: NDArray[np.float64]) -> float:
    """1 / spacing for keys evenly spaced (baked clips: every key within 1e-6 spacings of
    first + k spacing, so division finds the segment to within one), else 0."""
    if len(times) < 2:
        return 0.0
    mean = (times[-1] - times[0]) / (len(times) - 1)
    grid = times[0] + np.arange(len(times)) * mean
    return 1.0 / mean if np.all(np.abs(times - grid) <= 1e-6 * mean) else 0.0
