"""Per-clip motion features for training and analysis: world joint positions, velocities,
foot contacts and clip statistics, as arrays, an Arrow table or an .npz file.

Units are the file's (BVH: usually centimetres) and seconds; +y is up (BVH and glTF).

Contact rule. A joint is a foot when its name holds ``foot``, ``toe``, ``ankle`` or ``heel``
(any case); a skeleton with no such name takes its leaf joints whose rest height is within
:data:`LEAF_FOOT_BAND` × H of its lowest joint, H being the rest pose's height (the span of
the joints' world y). The ground is the lowest height any foot reaches in the clip. A foot is
in contact at a frame when it is within ``height_tol`` × H of the ground and its speed is at
most ``speed_tol`` × H per second.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    import pyarrow as pa

    from bones.anim import Clip
    from bones.io.asset import Asset
    from bones.skeleton.skeleton import Skeleton

#: Names that make a joint a foot for the contact rule.
FOOT_NAME = re.compile(r"foot|toe|ankle|heel", re.IGNORECASE)
#: Without foot names: leaves within this fraction of the rest height of the lowest joint.
LEAF_FOOT_BAND = 0.1
#: Default contact thresholds, as fractions of the rest height H (and H per second).
HEIGHT_TOL = 0.05
SPEED_TOL = 0.5
#: Frames whose count differs from duration / frame time by less than this are whole.
_FRAME_SLACK = 1e-6


@dataclass(frozen=True)
class ClipFeatures:
    """The features of one clip sampled at its frames.

    times (T,) seconds; positions (T, J, 3) world joint origins (z = 0 for 2D files);
    velocities (T, J, 3) per second (central differences, one-sided at the ends, zero for a
    single frame); feet (F,) joint indices of the feet; contacts (T, F) bool; height the rest
    height H; stats the clip's statistics (see :func:`clip_stats`).
    """

    clip: str
    names: tuple[str, ...]
    parents: NDArray[np.int32]
    times: NDArray[np.float64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    feet: NDArray[np.int32]
    contacts: NDArray[np.bool_]
    height: float
    stats: dict[str, Any]


def frame_times(asset: Asset, clip: Clip, fps: float) -> NDArray[np.float64]:
    """The clip's frame times (T,) in seconds: the file's frame time where it has one (BVH),
    else 1 / `fps`; from 0 to the clip's end."""
    step = asset.extras.get("bvh", {}).get("frame_time") or 1.0 / fps
    count = int(np.floor(clip.duration / step + _FRAME_SLACK)) + 1
    return np.arange(count, dtype=np.float64) * step


def world_positions(skeleton: Skeleton, clip: Clip, times: NDArray[np.float64]
                    ) -> NDArray[np.float64]:
    """World joint origins (T, J, 3) of `clip` at `times` (T,) seconds."""
    from bones.pose import fk

    world = fk(skeleton, clip.sample(times))
    d = skeleton.dim
    out = np.zeros((len(times), skeleton.n_bones, 3))
    out[..., :d] = world[..., :d, d]
    return out


def velocities(positions: NDArray[np.float64], times: NDArray[np.float64]
               ) -> NDArray[np.float64]:
    """d positions / dt, (T, J, 3) per second: central differences inside, one-sided at the
    two ends; zeros for a single frame."""
    if len(times) < 2:
        return np.zeros_like(positions)
    return np.gradient(positions, times, axis=0)


def rest_origins(skeleton: Skeleton) -> NDArray[np.float64]:
    """World joint origins (J, D) of the rest pose."""
    from bones.pose import fk

    d = skeleton.dim
    return fk(skeleton, skeleton.rest_pose())[:, :d, d]


def rest_height(origins: NDArray[np.float64]) -> float:
    """H: the span of the rest pose's joint heights (world y) of `origins` (J, D), or the
    largest span over the axes where the skeleton lies flat (never below 1e-9)."""
    spans = origins.max(axis=0) - origins.min(axis=0)
    return float(max(spans[1] if spans[1] > 0 else spans.max(), 1e-9))


def foot_joints(skeleton: Skeleton, origins: NDArray[np.float64], height: float
                ) -> NDArray[np.int32]:
    """The joints the contact rule treats as feet (see the module's docstring); `origins`
    (J, D) the rest pose's joint origins, `height` its H."""
    named = [i for i, n in enumerate(skeleton.names) if FOOT_NAME.search(n)]
    if named:
        return np.asarray(named, dtype=np.int32)
    y = origins[:, 1]
    has_child = np.zeros(skeleton.n_bones, dtype=bool)
    parents = np.asarray(skeleton.parents)
    has_child[parents[parents >= 0]] = True
    low = ~has_child & (y <= y.min() + LEAF_FOOT_BAND * height)
    return np.flatnonzero(low).astype(np.int32)


def contacts(positions: NDArray[np.float64], speeds: NDArray[np.float64],
             feet: NDArray[np.int32], height: float, *, height_tol: float = HEIGHT_TOL,
             speed_tol: float = SPEED_TOL) -> NDArray[np.bool_]:
    """(T, F) whether each foot touches the ground at each frame (the module's rule);
    `speeds` (T, J) per second."""
    if len(feet) == 0:
        return np.zeros((len(positions), 0), dtype=bool)
    y = positions[:, feet, 1]
    ground = y.min()
    return (y - ground <= height_tol * height) & (speeds[:, feet] <= speed_tol * height)


def clip_stats(ft: ClipFeatures) -> dict[str, Any]:
    """One clip's statistics: joints, frames, fps, duration (s), height H, root_distance
    (the path length of joint 0), root_speed_mean, joint_speed_max (per second), feet and
    contact_fraction (of foot-frames in contact; NaN without feet)."""
    speeds = np.linalg.norm(ft.velocities, axis=-1)
    steps = np.diff(ft.positions[:, 0], axis=0)
    duration = float(ft.times[-1]) if len(ft.times) else 0.0
    return {"clip": ft.clip, "joints": len(ft.names), "frames": len(ft.times),
            "fps": (len(ft.times) - 1) / duration if duration > 0 else float("nan"),
            "duration": duration, "height": ft.height,
            "root_distance": float(np.linalg.norm(steps, axis=-1).sum()),
            "root_speed_mean": float(speeds[:, 0].mean()),
            "joint_speed_max": float(speeds.max()), "feet": len(ft.feet),
            "contact_fraction": float(ft.contacts.mean()) if ft.contacts.size
            else float("nan")}


def clip_features(asset: Asset, clip_name: str, *, fps: float = 30.0,
                  height_tol: float = HEIGHT_TOL, speed_tol: float = SPEED_TOL
                  ) -> ClipFeatures:
    """The features of the asset's clip `clip_name` at its frames (see :func:`frame_times`)."""
    skeleton, clip = asset.skeleton, asset.clips[clip_name]
    times = frame_times(asset, clip, fps)
    pos = world_positions(skeleton, clip, times)
    vel = velocities(pos, times)
    origins = rest_origins(skeleton)
    height = rest_height(origins)
    feet = foot_joints(skeleton, origins, height)
    touch = contacts(pos, np.linalg.norm(vel, axis=-1), feet, height,
                     height_tol=height_tol, speed_tol=speed_tol)
    ft = ClipFeatures(clip_name, tuple(skeleton.names),
                      np.asarray(skeleton.parents, dtype=np.int32), times, pos, vel, feet,
                      touch, height, {})
    ft.stats.update(clip_stats(ft))
    return ft


def arrow_table(file: str, features: list[ClipFeatures]) -> pa.Table:
    """One row per (clip, frame, joint): file, clip, frame, time, joint, joint_index, parent
    (-1 for a root), x, y, z, vx, vy, vz, speed (float32), foot, contact (bool)."""
    import pyarrow as pa

    parts = [_columns(file, ft) for ft in features]
    columns = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return pa.table({k: (pa.array(v).dictionary_encode() if v.dtype == object else v)
                     for k, v in columns.items()})


def _columns(file: str, ft: ClipFeatures) -> dict[str, NDArray]:
    t, j = ft.positions.shape[:2]
    foot = np.zeros(j, dtype=bool)
    foot[ft.feet] = True
    touch = np.zeros((t, j), dtype=bool)
    touch[:, ft.feet] = ft.contacts
    f32 = np.float32
    pos, vel = ft.positions.reshape(-1, 3).astype(f32), ft.velocities.reshape(-1, 3).astype(f32)
    return {"file": np.full(t * j, file, dtype=object),
            "clip": np.full(t * j, ft.clip, dtype=object),
            "frame": np.repeat(np.arange(t, dtype=np.int32), j),
            "time": np.repeat(ft.times, j),
            "joint": np.tile(np.asarray(ft.names, dtype=object), t),
            "joint_index": np.tile(np.arange(j, dtype=np.int32), t),
            "parent": np.tile(ft.parents, t),
            "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2],
            "vx": vel[:, 0], "vy": vel[:, 1], "vz": vel[:, 2],
            "speed": np.linalg.norm(vel, axis=-1).astype(f32),
            "foot": np.tile(foot, t), "contact": touch.reshape(-1)}


def parquet_bytes(table: pa.Table) -> bytes:
    """`table` as the bytes of a Parquet file (zstd), for an atomic write."""
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


def npz_bytes(features: list[ClipFeatures]) -> bytes:
    """The features as the bytes of an .npz: per clip k, ``clipK_times`` (T,),
    ``clipK_positions`` / ``clipK_velocities`` (T, J, 3), ``clipK_contacts`` (T, F); and
    ``names`` (J,), ``parents`` (J,), ``feet`` (F,), ``clips`` (K,)."""
    first = features[0]
    arrays: dict[str, NDArray] = {"names": np.asarray(first.names), "parents": first.parents,
                                  "feet": first.feet,
                                  "clips": np.asarray([ft.clip for ft in features])}
    for k, ft in enumerate(features):
        arrays.update({f"clip{k}_times": ft.times, f"clip{k}_positions": ft.positions,
                       f"clip{k}_velocities": ft.velocities, f"clip{k}_contacts": ft.contacts})
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()
