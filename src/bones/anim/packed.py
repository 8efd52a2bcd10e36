"""Clips packed into flat arrays for the sampling kernel, and the flat pose layout.

A pose of J bones in D dimensions is laid out flat as F numbers:
``[translation (J, D) | rotation (J, R) | scale (J, D) | length (J,) | shear (J, H)]`` with
R = 1 and H = 2 in 2D (angle; shear_x, shear_y) and R = 4, H = 0 in 3D (quaternion; no
shear). Each track writes its C components to consecutive columns.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from bones.anim import curves
from bones.anim.track import CHANNELS, Track
from bones.math.transform import rotation_shape
from bones.pose.fk import kernel_bits
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

if TYPE_CHECKING:
    from bones.anim.clip import Clip

#: Batches of at least this many track samples (rows x tracks) use the threaded kernel.
PARALLEL_SAMPLES = 2_000_000
#: Batches of fewer track samples (rows x tracks) run the NumPy path
#: (:mod:`bones.anim.sample_numpy`), which needs no Numba, while the kernels are not loaded
#: yet: a command that samples a small clip a few times starts without importing Numba or
#: loading the kernels; once something larger has loaded them they take every batch.
NUMPY_SAMPLES = 512

#: Steps of the table of Bézier curve parameters per segment (see :func:`bezier_table`).
BEZIER_STEPS = 16

#: How a track's values interpolate: component-wise, or as unit quaternions (slerp, nlerp).
VECTOR, SLERP, NLERP = 0, 1, 2

#: Key-row layouts of a time group (``soa_kind``; see :class:`PackedClips`).
LINEAR_ROWS, HERMITE_ROWS, BEZIER_ROWS = 0, 1, 2

#: The arrays of the int64 blob, in order (see :class:`PackedClips`).
INT_ARRAYS = ("clip_group0", "key0", "group_track0", "seg0", "val0", "width", "kind",
              "seg_code", "meta", "parents", "fk_bits", "target", "soa0", "soa_c0", "soa_q0",
              "soa_track", "soa_c", "soa_quat", "seg_tab", "soa_kind")
#: The arrays of the float64 blob, in order.
FLOAT_ARRAYS = ("key_t", "inv_step", "seg_bez", "vals", "tan_in", "tan_out", "seg_theta",
                "seg_isin", "rest", "soa_vals", "bez_tab")


_KERNELS = "bones.anim._kernels"


def kernels():
    """The sampling kernels' module, imported (and compiled or loaded from Numba's cache) on
    first use."""
    from bones.anim import _kernels
    return _kernels


def _rot_width(dim: int) -> int:
    return 4 if rotation_shape(dim) else 1


FIELDS = ("translation", "rotation", "scale", "length", "shear")


def _shear_width(dim: int) -> int:
    return 2 if dim == 2 else 0


def field_widths(skeleton: Skeleton) -> dict[str, int]:
    """Numbers per pose of each field: J D, J R, J D, J and J H."""
    j, d = skeleton.n_bones, skeleton.dim
    return {"translation": j * d, "rotation": j * _rot_width(d), "scale": j * d, "length": j,
            "shear": j * _shear_width(d)}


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
                "scale": skeleton.dim, "length": 1, "shear": _shear_width(skeleton.dim)}[field]
    return field, bone * per_bone + first


def _pose_of(translation: NDArray[np.float64], rotation: NDArray[np.float64],
             scale: NDArray[np.float64], length: NDArray[np.float64],
             shear: NDArray[np.float64] | None) -> Pose:
    """A Pose around fresh C-contiguous float64 arrays of matching shapes, without the copy
    ``Pose(...)`` makes (the arrays were just written by the sampling kernel)."""
    pose = Pose.__new__(Pose)
    pose.translation, pose.rotation, pose.scale, pose.length = (translation, rotation, scale,
                                                                length)
    pose._shear = shear
    return pose


def flatten(pose: Pose) -> NDArray[np.float64]:
    """A pose as flat rows (..., F) (see the module docstring)."""
    sh = pose.shape
    parts = [pose.translation.reshape(*sh, -1), pose.rotation.reshape(*sh, -1),
             pose.scale.reshape(*sh, -1), pose.length.reshape(*sh, -1)]
    if pose.dim == 2:
        shear = pose.given_shear
        parts.append(np.zeros((*sh, 2 * pose.n_bones)) if shear is None
                     else shear.reshape(*sh, -1))
    return np.concatenate(parts, axis=-1)


def unflatten(skeleton: Skeleton, flat: NDArray[np.float64]) -> Pose:
    """Flat rows (..., F) as a Pose of batch shape (...); in 2D its shear is only kept
    where a column of it is not zero (a pose without shear keeps FK's shear-free path)."""
    j, d = skeleton.n_bones, skeleton.dim
    off = field_offsets(skeleton)
    sh = flat.shape[:-1]
    rot = flat[..., off["rotation"]: off["scale"]]
    shear = flat[..., off["shear"]: off["size"]]
    return Pose(flat[..., : off["rotation"]].reshape(*sh, j, d),
                rot.reshape(*sh, j, *rotation_shape(d)),
                flat[..., off["scale"]: off["length"]].reshape(*sh, j, d),
                flat[..., off["length"]: off["shear"]].reshape(*sh, j),
                shear.reshape(*sh, j, 2) if shear.size and shear.any() else None)


class PackedClips:
    """Clips of one skeleton packed into the flat arrays the sampling kernels read.

    Within a clip, tracks with identical key times form one time group (a bone's channels
    usually share keys; baked and mocap clips share them across bones), so the kernel finds
    the key segment once per group and time (and, for times that move forward, from the
    segment it found last: a cursor per group, as ozz-animation's sampling context keeps).

    Per clip: ``clip_group0`` (C+1,) group ranges. Per group: ``key0`` (G+1,) ranges into
    ``key_t`` (seconds), ``inv_step`` (G,) 1 / key spacing for evenly keyed groups (else 0),
    ``group_track0`` (G+1,) track ranges. Per track (in group order): ``seg0`` into the
    per-segment arrays (stored at the segment's first key): ``seg_code`` (its curve),
    ``seg_bez`` (S, 4) (Bézier control points), ``seg_theta`` and ``seg_isin`` (a quaternion
    segment's arc θ between its short-way keys, as 4-vectors, and 1 / sin θ, or 0 where the
    keys are equal: slerp needs no acos or division per sample); ``val0`` into the flat
    ``vals``/``tan_in``/``tan_out``, ``width``, ``kind`` (VECTOR, SLERP, NLERP), ``target``
    (first flat pose column), ``seg_tab``/``bez_tab`` (Bézier segments' tables of curve
    parameters, see :meth:`_bezier_tables`), and ``field`` / ``column`` (the Pose field,
    as an index of :data:`FIELDS`, and first column in its row). ``rest``: the flat setup pose (F,).

    Key rows (SoA): a time group whose curves allow it also keeps its keys as rows, one per
    key, of all its components side by side, in one of three layouts (``soa_kind``, per
    group): :data:`LINEAR_ROWS` for all-linear groups (glTF LINEAR, BVH, baked clips), of
    vector and quaternion tracks, ``[vector components (V) | quaternion w (R) | x (R) | y
    (R) | z (R) | θ (R) | 1/sin θ (R)]`` (V + 6R numbers per key, θ and 1/sin θ of the
    segment from that key, :data:`TINY_ARC` for nlerp tracks and equal keys, so slerp and
    nlerp are one formula); for groups of vector tracks only, :data:`HERMITE_ROWS` where
    every segment is linear, smooth or hermite, ``[values (V) | h m_out (V) | h m_in of
    the next key (V)]`` (see :meth:`_cubic_block`), and :data:`BEZIER_ROWS` where every
    segment is linear or a monotone Bézier, ``[values (V) | cx1 | cy1 | cx2 | cy2 (V each) |
    the table of curve parameters, steps + 1 columns of V]`` (see :meth:`_bezier_block`).
    The vector components are in pose column order. Group g's rows start at
    ``soa_vals[soa0[g]]`` (``soa0`` -1 for groups without). The kernel interpolates a row
    straight into its pose columns: ``soa_track``/``soa_c`` (track and component of each
    vector component, per group from ``soa_c0``) and ``soa_quat`` (the track of each
    quaternion, per group from ``soa_q0``).

    ``ints`` and ``floats`` hold the arrays of :data:`INT_ARRAYS` and :data:`FLOAT_ARRAYS`
    back to back behind a header of offsets, the form in which the kernels take them (a
    call then passes two arrays, not twenty).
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
        self.n_tracks = len(tracks)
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
        self.kind = np.array([VECTOR if not t.is_quaternion else
                              (SLERP if t.rotation == "slerp" else NLERP)
                              for _, t in tracks], dtype=np.int64)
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
        self.seg_code = cat([np.append(t.codes, 0) for _, t in tracks], (0,), np.int64)
        self.seg_bez = cat([np.vstack([_or_zeros(t.bezier, (t.key_count - 1, 4)),
                                       np.zeros((1, 4))]) for _, t in tracks], (0, 4),
                           np.float64)
        self._bezier_tables(tracks)
        arcs = [_arcs(t) for _, t in tracks]
        self.seg_theta = cat([a for a, _ in arcs], (0,), np.float64)
        self.seg_isin = cat([b for _, b in arcs], (0,), np.float64)
        self.vals = cat([t.eval_values.ravel() for _, t in tracks], (0,), np.float64)
        tangents = [t.eval_tangents() for _, t in tracks]
        self.tan_in = cat([_or_zeros(a, t.values.shape).ravel()
                           for (_, t), (a, _) in zip(tracks, tangents, strict=True)],
                          (0,), np.float64)
        self.tan_out = cat([_or_zeros(b, t.values.shape).ravel()
                            for (_, t), (_, b) in zip(tracks, tangents, strict=True)],
                           (0,), np.float64)
        self.rest = flatten(skeleton.rest_pose())
        self.always_keyed = self._always_keyed()
        self._key_rows(tracks, groups)
        #: Whether poses carry shear: a 2D skeleton with setup shear or a shear track.
        self.sheared = skeleton.dim == 2 and bool(
            np.any(skeleton.rest_shear) or np.any(self.field == FIELDS.index("shear")))
        self.meta = np.array([skeleton.n_bones, skeleton.dim, BEZIER_STEPS, self.sheared],
                             dtype=np.int64)
        self.parents = np.asarray(skeleton.parents, dtype=np.int64)
        self.fk_bits = kernel_bits(skeleton)
        self.ints, self.floats = _blobs(self)

    def _always_keyed(self) -> NDArray[np.bool_]:
        """(F,) True for the flat pose columns that every clip's tracks write (the kernels
        write each track at every time, so these need no setup pose underneath)."""
        keyed = np.ones(self.rest.shape[0], dtype=bool)
        track_clip = np.repeat(np.arange(len(self.clip_group0) - 1),
                               np.diff(self.group_track0[self.clip_group0]))
        for clip in range(len(self.clip_group0) - 1):
            mask = np.zeros_like(keyed)
            for tr in np.flatnonzero(track_clip == clip):
                mask[self.target[tr]: self.target[tr] + self.width[tr]] = True
            keyed &= mask
        return keyed

    def _bezier_tables(self, tracks: list[tuple[int, Track]]) -> None:
        """``seg_tab`` (S,): each segment's first entry in ``bez_tab``, the tables of
        :func:`bezier_table` of the Bézier segments whose curve x(s) is monotone (control
        x in [0, 1]), -1 for the others."""
        bez = self.seg_bez.reshape(-1, 4)
        tabled = ((self.seg_code == curves.BEZIER) & (bez[:, 0] >= 0.0) & (bez[:, 0] <= 1.0)
                  & (bez[:, 2] >= 0.0) & (bez[:, 2] <= 1.0))
        rows = np.flatnonzero(tabled)
        self.seg_tab = np.full(len(self.seg_code), -1, dtype=np.int64)
        self.seg_tab[rows] = np.arange(len(rows)) * (BEZIER_STEPS + 1)
        self.bez_tab = bezier_table(bez[rows]).ravel()

    def _key_rows(self, tracks: list[tuple[int, Track]], groups: list[NDArray[np.float64]]
                  ) -> None:
        """The key rows of the time groups whose curves allow them (see the class
        docstring)."""
        soa0, kinds, c0, q0 = [], [], [0], [0]
        comp_track: list[int] = []
        comp_c: list[int] = []
        quat_track: list[int] = []
        blocks: list[NDArray[np.float64]] = []
        start = 0
        for g, times in enumerate(groups):
            members = range(self.group_track0[g], self.group_track0[g + 1])
            kind = self._row_kind(tracks, members, len(times))
            if kind < 0:
                soa0.append(-1)
                kinds.append(-1)
                c0.append(len(comp_track))
                q0.append(len(quat_track))
                continue
            # in pose column order, so that neighbouring components write side by side
            vec = sorted((tr for tr in members if self.kind[tr] == VECTOR),
                         key=lambda tr: int(self.target[tr]))
            rot = [tr for tr in members if self.kind[tr] != VECTOR]
            block = (self._linear_block(tracks, vec, rot, len(times)) if kind == LINEAR_ROWS
                     else self._cubic_block(vec, times) if kind == HERMITE_ROWS
                     else self._bezier_block(vec, len(times)))
            soa0.append(start)
            kinds.append(kind)
            start += block.size
            blocks.append(block.ravel())
            for tr in vec:
                comp_track.extend([tr] * int(self.width[tr]))
                comp_c.extend(range(int(self.width[tr])))
            quat_track.extend(rot)
            c0.append(len(comp_track))
            q0.append(len(quat_track))
        self.soa0 = np.array(soa0, dtype=np.int64)
        self.soa_kind = np.array(kinds, dtype=np.int64)
        self.soa_c0 = np.array(c0, dtype=np.int64)
        self.soa_q0 = np.array(q0, dtype=np.int64)
        self.soa_track = np.array(comp_track, dtype=np.int64)
        self.soa_c = np.array(comp_c, dtype=np.int64)
        self.soa_quat = np.array(quat_track, dtype=np.int64)
        self.soa_vals = np.concatenate(blocks) if blocks else np.zeros(0)

    def _row_kind(self, tracks: list[tuple[int, Track]], members: range, keys: int) -> int:
        """The key-row layout of a time group (:data:`LINEAR_ROWS`, :data:`HERMITE_ROWS`,
        :data:`BEZIER_ROWS`), -1 for none: linear rows for all-linear groups, the other two
        for groups of vector tracks only whose segments are linear or cubic Hermite
        (smooth, hermite), or linear or monotone Bézier."""
        if keys < 2:
            return -1
        codes = set()
        for tr in members:
            codes.update(np.unique(tracks[tr][1].codes).tolist())
        if codes == {curves.LINEAR}:
            return LINEAR_ROWS
        if any(self.kind[tr] != VECTOR for tr in members):
            return -1
        if codes <= {curves.LINEAR, curves.SMOOTH, curves.HERMITE}:
            return HERMITE_ROWS
        if codes <= {curves.LINEAR, curves.BEZIER}:
            segs = np.concatenate([self.seg0[tr] + np.arange(keys - 1) for tr in members])
            bez = segs[self.seg_code[segs] == curves.BEZIER]
            if np.all(self.seg_tab[bez] >= 0):
                return BEZIER_ROWS
        return -1

    def _linear_block(self, tracks: list[tuple[int, Track]], vec: list[int], rot: list[int],
                      k: int) -> NDArray[np.float64]:
        """Linear key rows (k, V + 6R): vector components, quaternion w, x, y, z, θ, 1/sin θ."""
        cols = [tracks[tr][1].eval_values for tr in vec]
        quats = [tracks[tr][1].eval_values for tr in rot]
        arcs = [_row_arcs(self.seg_theta[self.seg0[tr]: self.seg0[tr] + k],
                          self.seg_isin[self.seg0[tr]: self.seg0[tr] + k],
                          self.kind[tr] == SLERP) for tr in rot]
        row = [np.hstack(cols) if cols else np.zeros((k, 0))]
        for c in range(4):
            row.append(np.column_stack([q[:, c] for q in quats]) if quats
                       else np.zeros((k, 0)))
        for part in (0, 1):
            row.append(np.column_stack([a[part] for a in arcs]) if arcs
                       else np.zeros((k, 0)))
        return np.hstack(row)

    def _columns(self, vec: list[int], flat: NDArray[np.float64], k: int
                 ) -> NDArray[np.float64]:
        """Per-key values (k, V) of the vector tracks `vec` from a flat per-key array laid out
        as ``vals`` (val0, width)."""
        return np.hstack([flat[self.val0[tr]: self.val0[tr] + k * self.width[tr]]
                          .reshape(k, -1) for tr in vec])

    def _segment_codes(self, vec: list[int], k: int) -> NDArray[np.int64]:
        """Each segment's curve code per component (k - 1, V)."""
        return np.hstack([np.repeat(self.seg_code[self.seg0[tr]: self.seg0[tr] + k - 1, None],
                                    self.width[tr], axis=1) for tr in vec])

    def _cubic_block(self, vec: list[int], times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Hermite key rows (k, 3V): values, then the segment from each key's end and start
        tangents times the segment's length (h m_out[k], h m_in[k + 1]); linear segments as
        the tangents (v[k+1] - v[k]) / h, which make the cubic a straight line."""
        k = len(times)
        v = self._columns(vec, self.vals, k)
        h = np.diff(times)[:, None]
        out_t = self._columns(vec, self.tan_out, k)[:-1] * h
        in_t = self._columns(vec, self.tan_in, k)[1:] * h
        linear = self._segment_codes(vec, k) == curves.LINEAR
        step = v[1:] - v[:-1]
        out_t = np.where(linear, step, out_t)
        in_t = np.where(linear, step, in_t)
        pad = np.zeros((1, v.shape[1]))
        return np.hstack([v, np.vstack([out_t, pad]), np.vstack([in_t, pad])])

    def _bezier_block(self, vec: list[int], k: int) -> NDArray[np.float64]:
        """Bézier key rows (k, (5 + steps + 1) V): values, the segment from each key's
        control points cx1, cy1, cx2, cy2 and its table of curve parameters (see
        :func:`bezier_table`) per component; linear segments as the Bézier (1/3, 1/3, 2/3,
        2/3), whose x(s) and y(s) are s."""
        v = self._columns(vec, self.vals, k)
        parts = [v]
        segs = np.hstack([np.repeat(self.seg0[tr] + np.arange(k - 1)[:, None],
                                    self.width[tr], axis=1) for tr in vec])
        bez = self.seg_bez.reshape(-1, 4)[segs]  # (k - 1, V, 4)
        linear = (self.seg_code[segs] == curves.LINEAR)[..., None]
        bez = np.where(linear, np.array([1.0, 1.0, 2.0, 2.0]) / 3.0, bez)
        table = bezier_table(bez)  # (k - 1, V, steps + 1)
        pad = np.zeros((1, v.shape[1]))
        for c in range(4):
            parts.append(np.vstack([bez[..., c], pad]))
        for step in range(BEZIER_STEPS + 1):
            parts.append(np.vstack([table[..., step], pad]))
        return np.hstack(parts)

    def new_cursor(self) -> NDArray[np.int64]:
        """A segment cache for the kernels: (G,) int64, -1 (unknown) per time group."""
        return np.full(len(self.inv_step), -1, dtype=np.int64)

    def _run(self, clip_ids: NDArray[np.int64], local_times: NDArray[np.float64],
             tbase: NDArray[np.int64], tstride: NDArray[np.int64], fill: NDArray[np.int64],
             out: NDArray[np.float64], parallel: bool | None) -> None:
        """Sample into out (1D, N poses): the setup pose's runs of `fill` (see
        :func:`bones.anim._kernels.sample`), then every track by (tbase, tstride)."""
        clip_ids = np.ascontiguousarray(clip_ids, dtype=np.int64)
        local_times = np.ascontiguousarray(local_times, dtype=np.float64)
        work = local_times.shape[0] * self.n_tracks
        if work < NUMPY_SAMPLES and parallel is None and _KERNELS not in sys.modules:
            from bones.anim.sample_numpy import fill_rows, sample_rows
            fill_rows(self.rest, fill, out)
            sample_rows(self, clip_ids, local_times, tbase, tstride, out)
            return
        if parallel is None:
            parallel = work >= PARALLEL_SAMPLES
        k = kernels()
        kernel = k.sample_parallel if parallel else k.sample
        kernel(clip_ids, local_times, self.ints, self.floats, tbase, tstride, fill,
               self.new_cursor(), out)

    def sample_flat(self, clip_ids: NDArray[np.int64], local_times: NDArray[np.float64],
                    out: NDArray[np.float64] | None = None, *, parallel: bool | None = None
                    ) -> NDArray[np.float64]:
        """Flat poses (N, F) of clips clip_ids (N,) at clip-local seconds local_times (N,).

        out: an optional C-contiguous float64 (N, F) array to write into.
        parallel: spread the rows over Numba's threads (True), one thread (False), or by
        size (None, the default): the NumPy path under :data:`NUMPY_SAMPLES` track samples,
        threads only from :data:`PARALLEL_SAMPLES` (threads cost more than they give on
        small batches and on a busy machine).
        """
        n, width = local_times.shape[0], self.rest.shape[0]
        if out is None:
            out = np.empty((n, width))
        elif out.shape != (n, width) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous float64 array of shape {(n, width)}")
        self._run(clip_ids, local_times, self.target, np.full(len(self.target), width),
                  self.flat_fill, out.reshape(-1), parallel)
        return out

    def sample_pose(self, clip_ids: NDArray[np.int64], local_times: NDArray[np.float64],
                    shape: tuple[int, ...], *, parallel: bool | None = None,
                    out: NDArray[np.float64] | None = None) -> Pose:
        """Poses of batch `shape` (N = prod(shape) samples): the kernel writes each Pose field
        in place, so nothing is copied after sampling. out: an optional C-contiguous float64
        buffer of :meth:`pose_size` (N) numbers to write into (the Pose's fields are views
        of it)."""
        n = local_times.shape[0]
        size = self.pose_size(n)
        if out is None:
            out = np.empty(size)
        elif out.shape != (size,) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous float64 array of shape {(size,)}")
        tbase, tstride = self.pose_targets(n)
        self._run(clip_ids, local_times, tbase, tstride, self.pose_fill, out, parallel)
        return self.pose_view(out, shape)

    def pose_size(self, n: int) -> int:
        """Numbers in a buffer of n poses: n F."""
        return n * int(self.rest.shape[0])

    def pose_targets(self, n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The kernels' (tbase, tstride) that write each track into a buffer of n poses as
        field-major Pose blocks (translation (n, J, D), rotation, scale, length, back to
        back)."""
        prefix, stride = self._field_prefix
        return prefix[self.field] * n + self.column, stride

    @cached_property
    def _field_prefix(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The Pose fields' first numbers per pose (5,) in a field-major buffer (times the
        poses, their blocks' starts), and each track's row stride (its field's width)."""
        widths = field_widths(self.skeleton)
        sizes = np.array([widths[f] for f in FIELDS], dtype=np.int64)
        prefix = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        return prefix, sizes[self.field]

    @property
    def flat_fill(self) -> NDArray[np.int64]:
        """The kernels' fill (R, 5) of the setup pose into flat rows (N, F): the runs of
        columns that not every clip keys (see :func:`bones.anim._kernels.sample`)."""
        return self._fill_plans[0]

    @property
    def pose_fill(self) -> NDArray[np.int64]:
        """The kernels' fill (R, 5) of the setup pose into field-major Pose buffers (see
        :meth:`pose_targets`): the runs, within one field, of columns that not every clip
        keys."""
        return self._fill_plans[1]

    @cached_property
    def _fill_plans(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The runs of side-by-side pose columns that not every clip keys, as the kernels'
        fill (R, 5) int64 (block, stride, column, first, count; see
        :func:`bones.anim._kernels.sample`): for flat rows (N, F), and for field-major Pose
        buffers (a run within one field)."""
        width = self.rest.shape[0]
        prefix, _ = self._field_prefix
        flat, fields = [], []
        off = field_offsets(self.skeleton)
        widths = field_widths(self.skeleton)
        for k, f in enumerate(FIELDS):
            cols = np.flatnonzero(~self.always_keyed[off[f]: off[f] + widths[f]])
            starts = np.flatnonzero(np.diff(cols, prepend=-2) != 1)
            ends = np.append(starts[1:], len(cols)) if len(cols) else starts
            for a, b in zip(starts, ends, strict=True):
                first, count = int(cols[a]), int(cols[b - 1]) + 1 - int(cols[a])
                fields.append((int(prefix[k]), widths[f], first, off[f] + first, count))
                flat.append((0, width, off[f] + first, off[f] + first, count))
        return (np.array(flat, dtype=np.int64).reshape(-1, 5),
                np.array(fields, dtype=np.int64).reshape(-1, 5))

    def pose_view(self, buffer: NDArray[np.float64], shape: tuple[int, ...]) -> Pose:
        """The Pose of batch `shape` over a buffer of :meth:`pose_size` numbers laid out as
        :meth:`pose_targets` writes them (with a shear view where :attr:`sheared`)."""
        return pose_view(self.skeleton, buffer, shape, self.sheared)


def pose_view(skeleton: Skeleton, buffer: NDArray[np.float64], shape: tuple[int, ...],
              sheared: bool | None = None) -> Pose:
    """The Pose of batch `shape` over a buffer of N = prod(shape) poses as field-major
    blocks (translation (N, J, D), rotation, scale, length, shear, back to back; for one
    pose this is the flat row), as views: no copy. sheared: whether the pose's shear is a
    view of the buffer's shear block (else the pose has no shear array and the block is
    the setup's zeros); by default where the skeleton has setup shear."""
    j, d = skeleton.n_bones, skeleton.dim
    n = math.prod(shape)
    r = _rot_width(d)
    e, rot = n * j * d, n * j * r
    end = 2 * e + rot + n * j
    if sheared is None:
        sheared = d == 2 and bool(buffer[end: end + 2 * n * j].any())
    return _pose_of(buffer[:e].reshape(*shape, j, d),
                    buffer[e: e + rot].reshape(*shape, j, *rotation_shape(d)),
                    buffer[e + rot: 2 * e + rot].reshape(*shape, j, d),
                    buffer[2 * e + rot: end].reshape(*shape, j),
                    buffer[end: end + 2 * n * j].reshape(*shape, j, 2) if sheared else None)


def buffer_of(skeleton: Skeleton, pose: Pose, shape: tuple[int, ...]
              ) -> NDArray[np.float64] | None:
    """The writable 1D buffer whose :func:`pose_view` of batch `shape` `pose` is (a Pose that
    sampling returned, of that shape), or None where its fields are anything else."""
    base = pose.translation
    while isinstance(base.base, np.ndarray):
        base = base.base
    size = math.prod(shape) * int(sum(field_widths(skeleton).values()))
    if (base.ndim != 1 or base.dtype != np.float64 or not base.flags.c_contiguous
            or not base.flags.writeable or base.size != size):
        return None
    want = pose_view(skeleton, base, shape, pose.given_shear is not None)
    for f in FIELDS:
        if f == "shear" and pose.given_shear is None:
            continue
        a, b = getattr(pose, f), getattr(want, f)
        if (a.shape != b.shape or a.strides != b.strides
                or a.__array_interface__["data"][0] != b.__array_interface__["data"][0]):
            return None
    return base


def _blobs(pk: PackedClips) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The int64 and float64 blobs: ints = [offsets of the int arrays (19 + 1) | offsets of
    the float arrays (11 + 1) | the int arrays], floats = the float arrays."""
    int_parts = [np.asarray(getattr(pk, n), dtype=np.int64).ravel() for n in INT_ARRAYS]
    float_parts = [np.asarray(getattr(pk, n), dtype=np.float64).ravel() for n in FLOAT_ARRAYS]
    header = len(INT_ARRAYS) + 1 + len(FLOAT_ARRAYS) + 1
    int0 = header + np.concatenate([[0], np.cumsum([len(a) for a in int_parts])])
    float0 = np.concatenate([[0], np.cumsum([len(a) for a in float_parts])])
    ints = np.concatenate([int0, float0, *int_parts]).astype(np.int64)
    floats = np.ascontiguousarray(np.concatenate(float_parts), dtype=np.float64)
    return ints, floats


def _arcs(track: Track) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(θ, 1/sin θ) per key (K,) of a quaternion track: the arc from each key to the next one
    taken the short way (as 4-vectors of the normalised keys, 2 atan2(|a - b|, |a + b|),
    exact near 0 where acos is not), 1/sin θ 0 where the keys are equal; zeros for the last
    key and for other channels."""
    k = track.key_count
    theta, isin = np.zeros(k), np.zeros(k)
    if not track.is_quaternion or k < 2:
        return theta, isin
    v = track.eval_values / np.linalg.norm(track.eval_values, axis=1, keepdims=True)
    a, b = v[:-1], v[1:]
    sign = np.where(np.einsum("ij,ij->i", track.eval_values[:-1], track.eval_values[1:]) < 0,
                    -1.0, 1.0)[:, None]
    b = b * sign
    theta[:-1] = 2.0 * np.arctan2(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1))
    with np.errstate(divide="ignore"):
        isin[:-1] = np.where(theta[:-1] > 1e-150, 1.0 / np.sin(theta[:-1]), 0.0)
    return theta, isin


#: The arc (radians) that key rows give nlerp segments and equal keys: its slerp weights
#: sin(v θ) / sin θ are v to rounding, so one branch-free formula serves every quaternion.
TINY_ARC = 1e-100


def _row_arcs(theta: NDArray[np.float64], isin: NDArray[np.float64], slerp: bool
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(θ, 1/sin θ) of a quaternion track's key rows: its arcs for slerp, with
    :data:`TINY_ARC` where the keys are equal (1/sin θ 0) and for nlerp."""
    plain = (isin == 0.0) | (not slerp)
    return np.where(plain, TINY_ARC, theta), np.where(plain, 1.0 / TINY_ARC, isin)


def bezier_table(bez: NDArray[np.float64]) -> NDArray[np.float64]:
    """The curve parameter s (..., BEZIER_STEPS + 1) where x(s) = k / BEZIER_STEPS on the
    normalised cubic Bézier of each row of bez (..., 4) (cx1, cy1, cx2, cy2, control x in
    [0, 1] so that x is monotone), by bisection to within 2^-56."""
    u = np.linspace(0.0, 1.0, BEZIER_STEPS + 1)
    cx1, cx2 = bez[..., 0:1], bez[..., 2:3]
    a = 1.0 + 3.0 * cx1 - 3.0 * cx2
    b = 3.0 * cx2 - 6.0 * cx1
    c = 3.0 * cx1
    lo = np.zeros(bez.shape[:-1] + u.shape)
    hi = np.ones_like(lo)
    for _ in range(56):
        mid = 0.5 * (lo + hi)
        below = ((a * mid + b) * mid + c) * mid < u
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    s = 0.5 * (lo + hi)
    s[..., 0], s[..., -1] = 0.0, 1.0
    return s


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
