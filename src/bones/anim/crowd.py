"""Crowds: many characters, each with its own clips, times and weights, in one call."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.blend import blend_many_flat, column_weights
from bones.anim.clip import Clip, local_time
from bones.anim.packed import PackedClips, unflatten
from bones.pose.pose import Pose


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
        """
        rows = self.sample_flat(clips, times, wrap)
        w = np.broadcast_to(np.asarray(weights, dtype=np.float64), rows.shape[:-1])
        if masks is not None:
            cols = column_weights(self.skeleton, masks)
            w = w[..., None] * np.broadcast_to(cols, rows.shape)
        return unflatten(self.skeleton, blend_many_flat(self.skeleton, rows, w))
