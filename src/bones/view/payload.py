"""What the viewer plays: an asset as GLB bytes and the figure facts glTF does not keep."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bones.io.asset import Asset

#: Frames per second at which each clip is sampled to find the space the figure moves in.
BOUNDS_FPS = 10.0


@dataclass(frozen=True)
class Payload:
    """An asset ready for the viewer.

    glb: bones' glTF export (binary glTF) of the asset; its nodes 0..J-1 are the bones in
    skeleton order. meta: ``{"dim", "names", "parents", "lengths", "clips": [[name,
    duration_s]...], "bounds": [[x, y, z], [x, y, z]], "notes", "source"}``: the skeleton's
    dimension (2 is shown orthographic), bone lengths (glTF has none; the overlay draws tips
    with them) and the box every bone head reaches in any clip.
    """

    glb: bytes
    meta: dict[str, Any] = field(default_factory=dict)


def payload_of(asset_or_path: Asset | str | os.PathLike, **load_options: Any) -> Payload:
    """The :class:`Payload` of an asset, or of the file at a path (read with
    :func:`bones.load` and `load_options`; a file that does not load raises its
    :class:`bones.FormatError`)."""
    from bones.io import load
    from bones.io.gltf.container import glb_bytes
    from bones.io.gltf.writer import build

    asset = asset_or_path if isinstance(asset_or_path, Asset) else load(asset_or_path,
                                                                           **load_options)
    doc, blob, notes = build(asset)
    s = asset.skeleton
    source = asset.source if isinstance(asset_or_path, Asset) else Path(asset_or_path).name
    meta = {"dim": s.dim, "names": list(s.names), "parents": [int(p) for p in s.parents],
            "lengths": [float(v) for v in s.rest_length],
            "clips": [[c.name, float(c.duration)] for c in asset.clips.values() if c.tracks],
            "bounds": bounds(asset), "notes": list(notes), "source": str(source or "")}
    return Payload(glb_bytes(doc.to_json(), blob), meta)


def bounds(asset: Asset) -> list[list[float]]:
    """The box [[x, y, z] low, [x, y, z] high] of every bone head and tip in the rest pose,
    every clip sampled at :data:`BOUNDS_FPS`, and every skin's vertices at rest (2D: z = 0)."""
    from bones.pose.fk import fk

    s = asset.skeleton
    pose = s.rest_pose()
    points = [_heads_and_tips(s, fk(s, pose), pose.length)]
    for clip in asset.clips.values():
        if clip.tracks:
            times = np.linspace(0.0, clip.duration, int(clip.duration * BOUNDS_FPS) + 2)
            sampled = clip.sample(times)
            points.append(_heads_and_tips(s, fk(s, sampled), sampled.length))
    for skin in asset.skins:
        points.append(np.asarray(skin.positions, dtype=np.float64).reshape(-1, s.dim))
    p = np.concatenate([q.reshape(-1, s.dim) for q in points])
    p = p[np.isfinite(p).all(axis=1)]
    if s.dim == 2:
        p = np.concatenate([p, np.zeros((len(p), 1))], axis=1)
    if not len(p):
        return [[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]
    return [[float(v) for v in p.min(axis=0)], [float(v) for v in p.max(axis=0)]]


def _heads_and_tips(skeleton: Any, world: np.ndarray, length: np.ndarray) -> np.ndarray:
    """World heads and tips (..., 2J, D) from world matrices (..., J, D+1, D+1) and bone
    lengths (..., J)."""
    d = skeleton.dim
    heads = world[..., :d, d]
    tips = heads + world[..., :d, 0] * np.asarray(length)[..., None]
    return np.concatenate([heads, tips], axis=-2)
