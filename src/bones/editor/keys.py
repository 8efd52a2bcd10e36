"""Keyframes as the tutorial keeps them: per bone, rows of (time in ms, angle, length).

Pure functions from a keys dict to a new keys dict (the inputs are never changed), and the
tutorial's linear interpolation of them. Times are whole milliseconds, as the tutorial's
files store them, so what the editor keys is exactly what a saved file reloads.
:class:`Playback` is the keys made ready to play (their clip, key times and duration), built
once per edit of the keys rather than once per frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bones.anim.clip import Clip
from bones.anim.weights import WeightsTrack
from bones.io.tutorial.asset import clip_from_keys
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

Keys = dict[str, np.ndarray]


def _rows(keys: Keys, name: str) -> np.ndarray:
    return keys.get(name, np.empty((0, 3)))


def _with(keys: Keys, name: str, rows: np.ndarray) -> Keys:
    out = {n: k for n, k in keys.items() if n != name}
    if len(rows):
        out[name] = rows[np.argsort(rows[:, 0], kind="stable")]
    return out


def insert_key(keys: Keys, name: str, time_ms: int, angle: float, length: float) -> Keys:
    """Keys with bone `name` keyed at `time_ms` (replacing a key already at that time)."""
    if time_ms < 0:
        raise ValueError(f"bone {name!r}: key time {time_ms} ms must be >= 0")
    if length < 0:
        raise ValueError(f"bone {name!r}: key length {length} must be >= 0")
    rows = _rows(keys, name)
    rows = rows[rows[:, 0] != time_ms]
    return _with(keys, name, np.vstack([rows, [[float(time_ms), angle, length]]]))


def delete_key(keys: Keys, name: str, time_ms: int) -> Keys:
    """Keys without bone `name`'s key at `time_ms` (unchanged if it has none there)."""
    rows = _rows(keys, name)
    return _with(keys, name, rows[rows[:, 0] != time_ms])


def move_key(keys: Keys, name: str, time_ms: int, new_time_ms: int) -> Keys:
    """Keys with bone `name`'s key at `time_ms` moved to `new_time_ms`.

    ValueError when the bone has no key at `time_ms`, the new time is negative, or another
    of its keys already sits at the new time.
    """
    rows = _rows(keys, name)
    hit = rows[:, 0] == time_ms
    if not hit.any():
        raise ValueError(f"bone {name!r} has no key at {time_ms} ms")
    if new_time_ms < 0:
        raise ValueError(f"bone {name!r}: key time {new_time_ms} ms must be >= 0")
    if new_time_ms != time_ms and (rows[:, 0] == new_time_ms).any():
        raise ValueError(f"bone {name!r} already has a key at {new_time_ms} ms")
    rows = rows.copy()
    rows[hit, 0] = float(new_time_ms)
    return _with(keys, name, rows)


def has_key(keys: Keys, name: str, time_ms: int) -> bool:
    """Whether bone `name` has a key at exactly `time_ms`."""
    return bool((_rows(keys, name)[:, 0] == time_ms).any())


def key_times(keys: Mapping[str, np.ndarray], name: str | None = None) -> np.ndarray:
    """Sorted distinct key times in ms, of one bone or (name None) of all bones, shape (K,)."""
    chosen = list(keys.values()) if name is None else [k for n, k in keys.items() if n == name]
    if not chosen:
        return np.empty(0)
    return np.unique(np.concatenate([k[:, 0] for k in chosen]))


def duration_ms(keys: Mapping[str, np.ndarray]) -> float:
    """The time of the last key of any bone, in ms (0 without keys)."""
    return max((float(k[-1, 0]) for k in keys.values()), default=0.0)


@dataclass(frozen=True)
class Playback:
    """Keyframes made ready to play: built once from a keys dict and reused for every frame
    until the keys (or the skeleton) change.

    clip: the keys as a linear :class:`bones.Clip` (times in seconds); ids: the keyed bones'
    ids, shape (B,); times: every distinct key time in ms, sorted, shape (K,); duration_ms:
    the last key time in ms of the keys and the clip's morph weight tracks (0 without any).
    """

    clip: Clip
    ids: np.ndarray
    times: np.ndarray
    duration_ms: float

    @staticmethod
    def of(skeleton: Skeleton, keys: Mapping[str, np.ndarray],
           morph_tracks: tuple[WeightsTrack, ...] = ()) -> Playback:
        """The playback of `keys` (bone name -> (K, 3) rows (ms, angle, length)) and of the
        file's morph weight tracks (their last key counts towards the duration)."""
        keys = dict(keys)
        weights_end = max((t.end for t in morph_tracks), default=0.0) * 1000.0
        return Playback(clip_from_keys(skeleton, keys, morph_tracks=morph_tracks),
                        skeleton.indices(keys), key_times(keys),
                        max(duration_ms(keys), weights_end))

    def pose_at(self, pose: Pose, time_ms: float | np.ndarray) -> Pose:
        """`pose` with every keyed bone's angle and length interpolated linearly, as the
        tutorial does, at `time_ms` (a float, or an array of times for a batched pose), held
        at the first / last key outside their range; bones without keys keep `pose`'s
        values."""
        sampled = self.clip.sample(np.asarray(time_ms, dtype=np.float64) / 1000.0)
        out = pose.broadcast_to(sampled.shape)
        rotation, length = out.rotation, out.length
        rotation[..., self.ids] = sampled.rotation[..., self.ids]
        length[..., self.ids] = sampled.length[..., self.ids]
        return out.replace(rotation=rotation, length=length)


def sample(skeleton: Skeleton, pose: Pose, keys: Keys, time_ms: float | np.ndarray) -> Pose:
    """:meth:`Playback.pose_at` of `keys` built for this one call (a document keeps its
    :class:`Playback` between frames instead)."""
    return Playback.of(skeleton, keys).pose_at(pose, time_ms)


def check_keys(skeleton: Skeleton, keys: Keys) -> None:
    """ValueError naming the bone where keys name an unknown bone or are not (K, 3) rows in
    strictly increasing time order."""
    for name, rows in keys.items():
        if name not in skeleton:
            raise ValueError(f"keys for unknown bone {name!r}")
        rows = np.asarray(rows)
        if rows.ndim != 2 or rows.shape[1] != 3 or not len(rows):
            raise ValueError(f"bone {name!r}: keys must be (K, 3) rows, got {rows.shape}")
        if np.any(np.diff(rows[:, 0]) <= 0):
            raise ValueError(f"bone {name!r}: key times must increase")
