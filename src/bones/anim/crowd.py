"""Crowds: many characters, each with its own clips, times and weights, in one call."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.blend import blend_many_flat, column_weights
from bones.anim.clip import Clip, local_time
from bones.anim.packed import PackedClips, kernels, unflatten
from bones.anim.sampler import WRAP_CODES
from bones.pose.pose import Pose

#: Crowds of at least this many bones (characters x joints) run forward kinematics on
#: Numba's threads in :meth:`ClipBank.world` (as :func:`bones.fk` does); fewer, serially.
PARALLEL_FK_BONES = 4096


class ClipBank:
    """Several clips of one skeleton packed together, sampled for many characters at once.

    clips: Clip objects, or a mapping name -> Clip (as ``asset.clips``). A clip is chosen
    by its index in the bank (or its name).
    """

    def __init__(self, clips: Iterable[Clip] | Mapping[str, Clip]) -> None:
        items = list(clips.values()) if isinstance(clips, Mapping) else list(clips)
        if not items:
            raise ValueError("a clip bank needs at least one clip")
        self.clips: tuple[Clip, ...] = tuple(items)
        self.skeleton = items[0].skeleton
        self.names = tuple(c.name for c in items)
        self.durations = np.array([c.duration for c in items])
        self.packed = PackedClips(self.skeleton, items)

    def __len__(self) -> int:
        return len(self.clips)

    def ids(self, clips: ArrayLike) -> NDArray[np.int64]:
        """Clip indices for indices or names (any shape); ValueError for an unknown one."""
        arr = np.asarray(clips)
        if arr.dtype.kind in "US":
            lookup = {n: i for i, n in enumerate(self.names)}
            unknown = sorted({str(n) for n in arr.ravel()} - set(lookup))
            if unknown:
                raise ValueError(f"no clip named {unknown[0]!r} in the bank; clips: "
                                 + ", ".join(self.names))
            return np.vectorize(lookup.__getitem__, otypes=[np.int64])(arr)
        if arr.dtype.kind not in "iu" and not (arr.dtype.kind == "f"
                                                and np.all(arr == np.round(arr))):
            raise ValueError(f"clips must be clip indices or names, got {arr.dtype} values")
        ids = arr.astype(np.int64)
        if ids.size and (ids.min() < 0 or ids.max() >= len(self.clips)):
            raise ValueError(f"clip index out of range 0..{len(self.clips) - 1}")
        return ids

    def _local(self, clips: ArrayLike, times: ArrayLike, wrap: str, reverse: bool
               ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Clip ids and clip-local seconds, broadcast together to one shape (...)."""
        ids, t = np.broadcast_arrays(self.ids(clips), np.asarray(times, dtype=np.float64))
        return ids, local_time(t, self.durations[ids], wrap, reverse)

    def sample_flat(self, clips: ArrayLike, times: ArrayLike, wrap: str = "loop",
                    reverse: bool = False) -> NDArray[np.float64]:
        """Flat pose rows (..., F) of clips (...) at play times (...) seconds (broadcast)."""
        ids, local = self._local(clips, times, wrap, reverse)
        return self.packed.sample_flat(ids.ravel(), local.ravel()).reshape(*local.shape, -1)

    def sample(self, clips: ArrayLike, times: ArrayLike, wrap: str = "loop",
               reverse: bool = False) -> Pose:
        """Poses of batch shape (...) for clips (...) (indices or names) at times (...)
        seconds (broadcast)."""
        ids, local = self._local(clips, times, wrap, reverse)
        return self.packed.sample_pose(ids.ravel(), local.ravel(), local.shape)

    def blend(self, clips: ArrayLike, times: ArrayLike, weights: ArrayLike,
              wrap: str = "loop", masks: ArrayLike | None = None) -> Pose:
        """N characters each blending L clips: clips, times and weights of shape (N, L)
        (broadcast); each character's weights are normalised. Returns a Pose of batch (N,).
        A crossfade is L = 2 with weights (1 - a, a).

        masks: per-bone weights (L, J) or (N, L, J) in [0, 1] scaling each clip's weight per
        bone (see :func:`bones.anim.bone_mask`), e.g. arms from "wave", the rest from "walk";
        a bone that every mask leaves out keeps the first clip's pose.

        Without masks, sampling and blending run in one kernel pass per character (no
        intermediate rows of every clip; :func:`bones.anim.blend.blend_many_flat`'s rule).
        """
        if masks is None:
            return self._fused(clips, times, weights, wrap, with_world=False)[0]
        rows = self.sample_flat(clips, times, wrap)
        w = np.broadcast_to(np.asarray(weights, dtype=np.float64), rows.shape[:-1])
        cols = column_weights(self.skeleton, masks)
        w = w[..., None] * np.broadcast_to(cols, rows.shape)
        return unflatten(self.skeleton, blend_many_flat(self.skeleton, rows, w))

    def world(self, clips: ArrayLike, times: ArrayLike, weights: ArrayLike,
              wrap: str = "loop", *, parallel: bool | None = None
              ) -> tuple[Pose, NDArray[np.float64]]:
        """A crowd frame in one call: :meth:`blend` (without masks) and the world matrices of
        each character, ``(pose, bones.fk(skeleton, pose))`` with world of shape
        (N, J, D+1, D+1): the sampling and blending kernel, then the pose package's FK
        kernel straight on the blended pose's buffer (no copies, no checks between).
        parallel: forward kinematics on Numba's threads; by default from
        :data:`PARALLEL_FK_BONES` bones."""
        return self._fused(clips, times, weights, wrap, with_world=True, parallel=parallel)

    def _fused(self, clips: ArrayLike, times: ArrayLike, weights: ArrayLike, wrap: str,
               with_world: bool, parallel: bool | None = None
               ) -> tuple[Pose, NDArray[np.float64]]:
        if wrap not in WRAP_CODES:
            raise ValueError(f"unknown wrap mode {wrap!r}; known: {', '.join(WRAP_CODES)}")
        ids = self.ids(clips) if _needs_lookup(clips) else np.asarray(clips)
        t = np.asarray(times, dtype=np.float64)
        w = np.asarray(weights, dtype=np.float64)
        shape = np.broadcast_shapes(ids.shape, t.shape, w.shape)
        if len(shape) == 0:
            raise ValueError("clips, times and weights need a last axis of clips (..., L)")
        batch = shape[:-1]
        ids, t, w = (np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1, shape[-1]),
                                          dtype=dtype)
                     for a, dtype in ((ids, np.int64), (t, np.float64), (w, np.float64)))
        s = self.skeleton
        n = ids.shape[0]
        pk = self.packed
        buffer = np.empty(pk.pose_size(n))
        k = kernels()
        status = k.crowd(ids, t, w, self.durations, WRAP_CODES.index(wrap), pk.ints, pk.floats,
                         buffer)
        if status != k.CROWD_OK:
            raise ValueError(_CROWD_ERRORS[status].format(last=len(self.clips) - 1))
        pose = pk.pose_view(buffer, (n,))
        world = np.empty((n if with_world else 0, s.n_bones, s.dim + 1, s.dim + 1))
        if with_world:
            if parallel is None:
                parallel = n * s.n_bones >= PARALLEL_FK_BONES
            from bones.pose import _kernels as fk
            from bones.pose.fk import kernel_shear
            pair = fk.FK2D if s.dim == 2 else fk.FK3D
            kernel = pair.parallel if parallel else pair.serial
            rotation = ((pose.rotation, kernel_shear(pose, n)) if s.dim == 2
                        else (pose.rotation,))
            kernel(*rotation, pose.translation, pose.scale, pose.length, pk.parents,
                   pk.fk_bits, world)
            world = world.reshape(*batch, *world.shape[1:])
        return pk.pose_view(buffer, batch), world


#: The crowd kernel's complaints (see :func:`bones.anim._kernels.crowd_checks`), by status.
_CROWD_ERRORS = {1: "sample times must be finite",
                 2: "blend weights must be finite and >= 0",
                 3: "blend weights must not all be 0 for a character",
                 4: "clip index out of range 0..{last}"}


def _needs_lookup(clips: ArrayLike) -> bool:
    """Whether clip ids need :meth:`ClipBank.ids` (names, floats, lists): an int64 array is
    checked by the crowd kernel itself."""
    return not (isinstance(clips, np.ndarray) and clips.dtype == np.int64)
