"""Keyframes as the tutorial keeps them: per bone, rows of (time in ms, angle, length).

Pure functions from a keys dict to a new keys dict (the inputs are never changed), and the
tutorial's linear interpolation of them. Times are whole milliseconds, as the tutorial's
files store them, so what the editor keys is exactly what a saved file reloads.
"""

from __future__ import annotations

import numpy as np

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


def key_times(keys: Keys, name: str | None = None) -> np.ndarray:
    """Sorted distinct key times in ms, of one bone or (name None) of all bones, shape (K,)."""
    chosen = list(keys.values()) if name is None else [k for n, k in keys.items() if n == name]
    if not chosen:
        return np.empty(0)
    return np.unique(np.concatenate([k[:, 0] for k in chosen]))


def duration_ms(keys: Keys) -> float:
    """The time of the last key of any bone, in ms (0 without keys)."""
    return max((float(k[-1, 0]) for k in keys.values()), default=0.0)


def sample(skeleton: Skeleton, pose: Pose, keys: Keys, time_ms: float | np.ndarray) -> Pose:
    """`pose` with every keyed bone's angle and length interpolated linearly, as the
    tutorial does, at `time_ms` (a float, or an array of times for a batched pose), held at
    the first / last key outside their range; bones without keys keep `pose`'s values."""
    sampled = clip_from_keys(skeleton, keys).sample(np.asarray(time_ms, dtype=np.float64) / 1000.0)
    ids = skeleton.indices(keys)
    out = pose.broadcast_to(sampled.shape)
    rotation, length = out.rotation, out.length
    rotation[..., ids] = sampled.rotation[..., ids]
    length[..., ids] = sampled.length[..., ids]
    return out.replace(rotation=rotation, length=length)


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
