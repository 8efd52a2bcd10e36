"""The moving state of a skeleton: batched local transforms of every bone."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.math.transform import rotation_shape


class Pose:
    """Local transforms of J bones, batched over any leading shape (...).

    - ``translation`` (..., J, D): offset from the parent's tip in the parent's frame (or a world
      position for a bone with the absolute-position flag), in the skeleton's units.
    - ``rotation``: radians, shape (..., J), when D = 2; unit quaternions (w, x, y, z),
      shape (..., J, 4), when D = 3.
    - ``scale`` (..., J, D): factors along the bone's local axes.
    - ``length`` (..., J): distance from head to tip along the bone's local +x axis.
    - ``shear`` (..., J, 2), 2D only: radians (shear_x, shear_y); shear_x turns the bone's x
      axis and shear_y its y axis, so the local linear part is
      ``[[sx cos(r + shx), -sy sin(r + shy)], [sx sin(r + shx), sy cos(r + shy)]]``
      (Spine's shearX / shearY; DragonBones' skew is shear_y with shear_x 0). Zeros when not
      given: the array is made on first read, and :attr:`has_shear` tells without making it.
      None in 3D.

    One Pose can hold one character at one time (batch shape ()), a clip sampled at T times
    (T,), N characters at T times (N, T), and so on. Arrays are C-contiguous float64 copies,
    writable; methods that change a pose return a new one.
    """

    __slots__ = ("_shear", "length", "rotation", "scale", "translation")

    def __init__(self, translation: ArrayLike, rotation: ArrayLike, scale: ArrayLike,
                 length: ArrayLike, shear: ArrayLike | None = None) -> None:
        t = np.asarray(translation, dtype=np.float64)
        if t.ndim < 2 or t.shape[-1] not in (2, 3):
            raise ValueError(f"translation must have shape (..., J, 2|3), got {t.shape}")
        dim = t.shape[-1]
        r = np.asarray(rotation, dtype=np.float64)
        s = np.asarray(scale, dtype=np.float64)
        n = np.asarray(length, dtype=np.float64)
        tail = rotation_shape(dim)
        if r.shape[r.ndim - len(tail):] != tail or r.ndim < 1 + len(tail):
            raise ValueError(f"rotation must have shape (..., J{', 4' if tail else ''}) "
                             f"for D={dim}, got {r.shape}")
        if s.shape[-1:] != (dim,):
            raise ValueError(f"scale must have shape (..., J, {dim}), got {s.shape}")
        bones = t.shape[-2]
        sizes = {"translation": t.shape[-2], "rotation": r.shape[r.ndim - len(tail) - 1],
                 "scale": s.shape[-2] if s.ndim >= 2 else -1,
                 "length": n.shape[-1] if n.ndim else -1}
        wrong = [k for k, v in sizes.items() if v != bones]
        if wrong:
            raise ValueError(f"{wrong[0]} has {sizes[wrong[0]]} bones, translation has {bones}")
        batch = np.broadcast_shapes(t.shape[:-2], r.shape[: r.ndim - len(tail) - 1],
                                    s.shape[:-2], n.shape[:-1])
        self._shear = None
        if shear is not None:
            h = _checked_shear(shear, dim, bones)
            batch = np.broadcast_shapes(batch, h.shape[:-2])
            self._shear = np.array(np.broadcast_to(h, (*batch, bones, 2)), order="C")
        self.translation = np.array(np.broadcast_to(t, (*batch, bones, dim)), order="C")
        self.rotation = np.array(np.broadcast_to(r, (*batch, bones, *tail)), order="C")
        self.scale = np.array(np.broadcast_to(s, (*batch, bones, dim)), order="C")
        self.length = np.array(np.broadcast_to(n, (*batch, bones)), order="C")

    # ----------------------------------------------------------------- shear
    @property
    def given_shear(self) -> NDArray[np.float64] | None:
        """The shear array if one was given, set or read, else None (no zeros are made)."""
        # A pose made by Pose.__new__ with its fields set one by one has no _shear slot yet.
        return getattr(self, "_shear", None)

    @property
    def shear(self) -> NDArray[np.float64] | None:
        """2D: (..., J, 2) radians (shear_x, shear_y), zeros unless given; None in 3D."""
        if self.given_shear is None and self.dim == 2:
            self._shear = np.zeros((*self.shape, self.n_bones, 2))
        return self.given_shear

    @shear.setter
    def shear(self, value: ArrayLike | None) -> None:
        if value is None:
            self._shear = None
            return
        h = _checked_shear(value, self.dim, self.n_bones)
        self._shear = np.array(np.broadcast_to(h, (*self.shape, self.n_bones, 2)), order="C")

    @property
    def has_shear(self) -> bool:
        """Whether any shear is non-zero (without making the zeros of a pose given none)."""
        h = self.given_shear
        return h is not None and bool(np.any(h))

    # ----------------------------------------------------------------- shape
    @property
    def dim(self) -> int:
        """D: 2 or 3."""
        return self.translation.shape[-1]

    @property
    def n_bones(self) -> int:
        """J, the number of bones."""
        return self.translation.shape[-2]

    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape (...) in front of the bone axis."""
        return self.translation.shape[:-2]

    @property
    def angle(self) -> NDArray[np.float64]:
        """2D only: the local angles in radians, shape (..., J) (the same array as rotation)."""
        if self.dim != 2:
            raise AttributeError("angle is the 2D rotation; a 3D pose has quaternions")
        return self.rotation

    def __repr__(self) -> str:
        return f"Pose(dim={self.dim}, bones={self.n_bones}, batch={self.shape})"

    def __getitem__(self, index: Any) -> Pose:
        """Index the batch dimensions, e.g. ``pose[3]`` or ``pose[:, -1]``."""
        if not isinstance(index, tuple):
            index = (index,)
        if len(index) > len(self.shape) or any(i is Ellipsis for i in index):
            raise IndexError(f"a pose of batch shape {self.shape} takes at most "
                             f"{len(self.shape)} indices, without Ellipsis")
        h = self.given_shear
        return Pose(self.translation[index], self.rotation[index], self.scale[index],
                    self.length[index], None if h is None else h[index])

    def copy(self) -> Pose:
        return Pose(self.translation, self.rotation, self.scale, self.length, self.given_shear)

    def replace(self, **arrays: ArrayLike) -> Pose:
        """A new pose with some of translation, rotation, scale, length, shear replaced."""
        fields = {"translation": self.translation, "rotation": self.rotation,
                  "scale": self.scale, "length": self.length, "shear": self.given_shear}
        unknown = set(arrays) - set(fields)
        if unknown:
            raise TypeError(f"unknown pose field(s): {sorted(unknown)}")
        fields.update(arrays)
        return Pose(**fields)

    def broadcast_to(self, shape: tuple[int, ...]) -> Pose:
        """The pose repeated over a batch shape."""
        j, d = self.n_bones, self.dim
        tail = rotation_shape(d)
        h = self.given_shear
        return Pose(np.broadcast_to(self.translation, (*shape, j, d)),
                    np.broadcast_to(self.rotation, (*shape, j, *tail)),
                    np.broadcast_to(self.scale, (*shape, j, d)),
                    np.broadcast_to(self.length, (*shape, j)),
                    None if h is None else np.broadcast_to(h, (*shape, j, 2)))

    @staticmethod
    def stack(poses: Sequence[Pose], axis: int = 0) -> Pose:
        """Poses of equal shape stacked along a new batch axis."""
        if not poses:
            raise ValueError("need at least one pose to stack")
        if axis < 0:
            axis += len(poses[0].shape) + 1
        sheared = any(p.given_shear is not None for p in poses)
        return Pose(np.stack([p.translation for p in poses], axis),
                    np.stack([p.rotation for p in poses], axis),
                    np.stack([p.scale for p in poses], axis),
                    np.stack([p.length for p in poses], axis),
                    np.stack([p.shear for p in poses], axis) if sheared else None)

    def allclose(self, other: Pose, atol: float = 1e-9) -> bool:
        """Whether two poses match to `atol` (quaternions compared up to sign)."""
        if self.dim != other.dim or self.translation.shape != other.translation.shape:
            return False
        if self.dim == 3:
            dot = np.abs(np.sum(self.rotation * other.rotation, axis=-1))
            rot_ok = np.allclose(dot, 1.0, atol=atol)
        else:
            rot_ok = np.allclose(self.rotation, other.rotation, atol=atol)
        if (self.has_shear or other.has_shear) and not np.allclose(self.shear, other.shear,
                                                                    atol=atol):
            return False
        return rot_ok and all(np.allclose(getattr(self, f), getattr(other, f), atol=atol)
                              for f in ("translation", "scale", "length"))


def _checked_shear(shear: ArrayLike, dim: int, bones: int) -> NDArray[np.float64]:
    """Shear as float64 (..., J, 2), finite; ValueError naming ``shear`` otherwise."""
    if dim != 2:
        raise ValueError("shear is 2D; a 3D pose has none")
    h = np.asarray(shear, dtype=np.float64)
    if h.ndim < 2 or h.shape[-2:] != (bones, 2):
        raise ValueError(f"shear must have shape (..., {bones}, 2), got {h.shape}")
    if not np.all(np.isfinite(h)):
        raise ValueError("shear must be finite radians")
    return h
