"""The 2D view: window pixels to world units and back, and picking bones under the mouse.

As in the tutorial, +x is right and +y up with the origin in the middle of the window and one
world unit per pixel at zoom 1; pixel rows count down from the top, as pygame gives them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from bones.pose.fk import heads, tails

if TYPE_CHECKING:
    from bones.render.camera import Camera2D


@dataclass
class View:
    """A window of `width` × `height` pixels looking at world point `center` with `zoom`
    pixels per world unit."""

    width: int = 640
    height: int = 480
    center: tuple[float, float] = (0.0, 0.0)
    zoom: float = 1.0

    def to_world(self, px: float, py: float) -> tuple[float, float]:
        """The world point under window pixel (px, py) (pygame coordinates); arrays of
        pixel coordinates give arrays of world coordinates."""
        return (self.center[0] + (px - self.width / 2) / self.zoom,
                self.center[1] + (self.height / 2 - py) / self.zoom)

    def to_screen(self, points: np.ndarray) -> np.ndarray:
        """Window pixel coordinates (x right, y down) of world points (..., 2)."""
        p = np.asarray(points, dtype=np.float64)
        return np.stack([self.width / 2 + (p[..., 0] - self.center[0]) * self.zoom,
                         self.height / 2 - (p[..., 1] - self.center[1]) * self.zoom], axis=-1)

    def camera(self) -> Camera2D:
        """The renderer's camera showing exactly this view (imports the renderer, and so
        OpenGL, on first use: only the window needs it)."""
        from bones.render.camera import Camera2D

        hw, hh = self.width / (2 * self.zoom), self.height / (2 * self.zoom)
        cx, cy = self.center
        return Camera2D(cx - hw, cx + hw, cy - hh, cy + hh)

    def resize(self, width: int, height: int) -> None:
        """Take the window's new size in pixels (at least 1 × 1)."""
        self.width, self.height = max(int(width), 1), max(int(height), 1)

    def zoom_by(self, factor: float) -> None:
        """Multiply the zoom by `factor`, kept within 0.05 to 50 pixels per world unit."""
        self.zoom = min(max(self.zoom * factor, 0.05), 50.0)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from point p (2,) to segments a→b (J, 2) each."""
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.where(denom > 0, np.einsum("ij,ij->i", p - a, ab) / np.where(denom > 0, denom, 1),
                 0.0)
    closest = a + np.clip(t, 0, 1)[:, None] * ab
    return np.linalg.norm(closest - p, axis=1)


def pick(world: np.ndarray, length: np.ndarray, point: tuple[float, float],
         tolerance: float, prefer: int | None = None) -> tuple[str, int] | None:
    """What is under world `point`: ("tip", bone) for a bone's tip within `tolerance` world
    units, else ("bone", bone) for the nearest bone within it, else None.

    world (J, 3, 3) and length (J,) of the pose shown; `prefer` wins ties (the selection).
    Bones of length 0 have no tip and are picked by their head.
    """
    p = np.asarray(point, dtype=np.float64)
    h, t = heads(world), tails(world, length)
    tip_d = np.where(length > 0, np.linalg.norm(t - p, axis=1), np.inf)
    body_d = _segment_distance(p, h, t)
    for kind, d in (("tip", tip_d), ("bone", body_d)):
        near = np.flatnonzero(d <= tolerance)
        if near.size:
            if prefer is not None and prefer in near:
                return kind, int(prefer)
            return kind, int(near[np.argmin(d[near])])
    return None
