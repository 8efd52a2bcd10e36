"""Cameras: a 2D orthographic view and a 3D perspective orbit camera, each able to frame points.

A camera gives a 4×4 view-projection matrix (row-major NumPy, float64) that maps world points
(x, y[, z], 1) to OpenGL clip space. 2D worlds use +x right, +y up; 3D worlds are right-handed
with +y up (glTF).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray


def ortho(left: float, right: float, bottom: float, top: float, near: float = -1.0,
          far: float = 1.0) -> NDArray[np.float64]:
    """The 4×4 matrix of OpenGL's ``glOrtho``."""
    m = np.eye(4)
    m[0, 0] = 2.0 / (right - left)
    m[1, 1] = 2.0 / (top - bottom)
    m[2, 2] = -2.0 / (far - near)
    m[:3, 3] = (-(right + left) / (right - left), -(top + bottom) / (top - bottom),
                -(far + near) / (far - near))
    return m


def perspective(fov_y: float, aspect: float, near: float, far: float) -> NDArray[np.float64]:
    """The 4×4 matrix of ``gluPerspective``; fov_y in radians, aspect = width / height."""
    f = 1.0 / np.tan(fov_y / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def _bounds(points: ArrayLike, dim: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim < 1 or p.shape[-1] < dim or p.size == 0:
        raise ValueError(f"points to frame must have shape (..., {dim}) and not be empty, "
                         f"got {p.shape}")
    p = p.reshape(-1, p.shape[-1])[:, :dim]
    p = p[np.isfinite(p).all(axis=1)]
    if not len(p):
        raise ValueError("points to frame are all NaN or infinite")
    return p.min(axis=0), p.max(axis=0)


def _least_extent(centre: NDArray[np.float64]) -> float:
    """Half-size of the view around a single point (or a line): a thousandth of its distance
    from the origin, at least 1e-3 units."""
    return 1e-3 * max(1.0, float(np.abs(centre).max()))


@dataclass(frozen=True)
class Camera2D:
    """An orthographic 2D view of the rectangle [left, right] × [bottom, top] in world units.

    The default is the tutorial's ``glOrtho(-200, 200, -200, 200, -1, 1)``.
    """

    left: float = -200.0
    right: float = 200.0
    bottom: float = -200.0
    top: float = 200.0

    dim = 2

    @classmethod
    def framing(cls, points: ArrayLike, aspect: float = 1.0, margin: float = 0.08
                ) -> Camera2D:
        """The smallest view with the given aspect (width / height) holding every point
        (..., ≥2) (e.g. every bone head and tail of a whole clip), plus `margin` of its size
        on each side."""
        lo, hi = _bounds(points, 2)
        centre = (lo + hi) / 2.0
        half = np.maximum((hi - lo) / 2.0, _least_extent(centre))
        half = half * (1.0 + 2.0 * margin)
        half = np.maximum(half, (half[1] * aspect, half[0] / aspect))
        return cls(centre[0] - half[0], centre[0] + half[0], centre[1] - half[1],
                   centre[1] + half[1])

    def matrix(self, aspect: float | None = None) -> NDArray[np.float64]:
        """4×4 view-projection. With `aspect` (width / height) the view widens along one axis
        so that world units stay square on screen."""
        left, right, bottom, top = self.left, self.right, self.bottom, self.top
        if aspect is not None:
            w, h = right - left, top - bottom
            cx, cy = (left + right) / 2.0, (bottom + top) / 2.0
            if w / h < aspect:
                w = h * aspect
            else:
                h = w / aspect
            left, right, bottom, top = cx - w / 2, cx + w / 2, cy - h / 2, cy + h / 2
        return ortho(left, right, bottom, top, -1.0, 1.0)

    def to_world(self, pixel: ArrayLike, size: tuple[int, int]) -> NDArray[np.float64]:
        """World points (..., 2) under window pixels (..., 2) (x right, y down from the
        top-left corner) of a viewport `size` = (width, height)."""
        return pixel_to_world(self.matrix(size[0] / size[1]), pixel, size)

    def panned(self, dx: float, dy: float) -> Camera2D:
        """The view moved by (dx, dy) world units."""
        return replace(self, left=self.left + dx, right=self.right + dx,
                       bottom=self.bottom + dy, top=self.top + dy)

    def zoomed(self, factor: float, about: ArrayLike | None = None) -> Camera2D:
        """The view scaled by 1 / factor about a world point (the centre by default)."""
        c = (np.array([(self.left + self.right) / 2, (self.bottom + self.top) / 2])
             if about is None else np.asarray(about, dtype=np.float64))
        s = 1.0 / factor
        return Camera2D(c[0] + (self.left - c[0]) * s, c[0] + (self.right - c[0]) * s,
                        c[1] + (self.bottom - c[1]) * s, c[1] + (self.top - c[1]) * s)


@dataclass(frozen=True)
class OrbitCamera:
    """A perspective camera orbiting `target` at `distance`, turned by `yaw` about +y and
    raised by `pitch` (radians); `fov` is the vertical field of view in radians."""

    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distance: float = 5.0
    yaw: float = 0.6
    pitch: float = 0.35
    fov: float = np.deg2rad(40.0)

    dim = 3

    @classmethod
    def framing(cls, points: ArrayLike, aspect: float = 1.0, yaw: float = 0.6,
                pitch: float = 0.35, fov: float = np.deg2rad(40.0), margin: float = 0.08
                ) -> OrbitCamera:
        """An orbit camera at (yaw, pitch) looking at the centre of the points' (..., 3)
        bounding box, from the least distance that keeps every point in view (with `margin`
        of the picture to spare on each side) and in front of the near plane."""
        lo, hi = _bounds(points, 3)
        centre = (lo + hi) / 2.0
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        q = p[np.isfinite(p).all(axis=1)] - centre
        probe = cls(tuple(float(v) for v in centre), 1.0, yaw, pitch, fov)
        view = probe.view()[:3, :3]               # rows: camera right, up, back (+z)
        x, y, back = q @ view[0], q @ view[1], q @ view[2]
        ty = np.tan(fov / 2.0) / (1.0 + 2.0 * margin)
        tx = ty * aspect
        # a point is in view when |x| <= tx·depth and |y| <= ty·depth, depth = d - back
        need = np.maximum(np.abs(x) / tx, np.abs(y) / ty) + back
        d = max(float(need.max()), float(back.max()) / 0.9, _least_extent(centre) / ty)
        return replace(probe, distance=d)

    @property
    def eye(self) -> NDArray[np.float64]:
        """The camera's world position (3,)."""
        cp = np.cos(self.pitch)
        d = np.array([cp * np.sin(self.yaw), np.sin(self.pitch), cp * np.cos(self.yaw)])
        return np.asarray(self.target, dtype=np.float64) + self.distance * d

    def view(self) -> NDArray[np.float64]:
        """4×4 world-to-camera matrix (camera looks down its -z, +y up)."""
        eye, target = self.eye, np.asarray(self.target, dtype=np.float64)
        f = target - eye
        f /= np.linalg.norm(f)
        s = np.cross(f, (0.0, 1.0, 0.0))
        s = s / np.linalg.norm(s) if np.linalg.norm(s) > 1e-9 else np.array([1.0, 0.0, 0.0])
        u = np.cross(s, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = -m[:3, :3] @ eye
        return m

    def matrix(self, aspect: float | None = None) -> NDArray[np.float64]:
        """4×4 view-projection for a viewport of `aspect` = width / height (1 by default)."""
        near, far = self.distance * 0.05, self.distance * 20.0
        return perspective(self.fov, aspect or 1.0, near, far) @ self.view()

    def orbited(self, dyaw: float, dpitch: float) -> OrbitCamera:
        """The camera turned by dyaw and raised by dpitch radians (pitch kept within ±89°)."""
        lim = np.deg2rad(89.0)
        return replace(self, yaw=self.yaw + dyaw,
                       pitch=float(np.clip(self.pitch + dpitch, -lim, lim)))

    def zoomed(self, factor: float) -> OrbitCamera:
        """The camera `factor` times closer to its target."""
        return replace(self, distance=self.distance / factor)


Camera = Camera2D | OrbitCamera


def project(matrix: NDArray[np.float64], points: ArrayLike, size: tuple[int, int]
            ) -> NDArray[np.float64]:
    """Window pixel coordinates (..., 2) (x right, y down from the top-left, pixel centres at
    +0.5) of world points (..., 2|3) under a 4×4 view-projection, for a viewport (width,
    height). The reference the GPU's rasterised positions are tested against."""
    p = np.asarray(points, dtype=np.float64)
    h = np.concatenate([p, np.zeros((*p.shape[:-1], 3 - p.shape[-1])),
                        np.ones((*p.shape[:-1], 1))], axis=-1)
    clip = h @ matrix.T
    ndc = clip[..., :2] / clip[..., 3:4]
    w, hgt = size
    return np.stack([(ndc[..., 0] + 1.0) * 0.5 * w, (1.0 - ndc[..., 1]) * 0.5 * hgt], axis=-1)


def pixel_to_world(matrix: NDArray[np.float64], pixel: ArrayLike, size: tuple[int, int]
                   ) -> NDArray[np.float64]:
    """The inverse of :func:`project` for a 2D (orthographic) matrix: world (..., 2)."""
    px = np.asarray(pixel, dtype=np.float64)
    w, h = size
    ndc = np.stack([px[..., 0] / w * 2.0 - 1.0, 1.0 - px[..., 1] / h * 2.0,
                    np.zeros(px.shape[:-1]), np.ones(px.shape[:-1])], axis=-1)
    world = ndc @ np.linalg.inv(matrix).T
    return world[..., :2] / world[..., 3:4]
