"""An editable skeleton, in the spirit of the tutorial's ``boneAddChild`` but without its limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bones.skeleton.skeleton import INHERIT_ALL, Skeleton


@dataclass
class BoneSpec:
    """One editable bone: its parent by name, setup pose, flags, 2D angle limits and 3D joint
    limits (radians; see :class:`bones.Skeleton` for the limit fields), and in 2D its setup
    shear (shear_x, shear_y radians) and inherit bits."""

    name: str
    parent: str | None
    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    length: float = 0.0
    flags: int = 0
    min_angle: float = -np.inf
    max_angle: float = np.inf
    limit_kind: int = 0
    limit_axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    limit_min: float = -np.inf
    limit_max: float = np.inf
    limit_swing: float = np.pi
    shear: tuple[float, float] = (0.0, 0.0)
    inherit: int = INHERIT_ALL


class SkeletonBuilder:
    """Add, remove, rename and re-parent bones, then :meth:`build` an immutable Skeleton.

    Any number of children, bones and roots; names of any length (unique, no white space).
    """

    def __init__(self, dim: int = 2) -> None:
        if dim not in (2, 3):
            raise ValueError(f"dimension must be 2 or 3, got {dim}")
        self.dim = dim
        self._bones: dict[str, BoneSpec] = {}

    @classmethod
    def from_skeleton(cls, skeleton: Skeleton) -> SkeletonBuilder:
        """A builder holding a copy of every bone of `skeleton`, in its order."""
        b = cls(skeleton.dim)
        for i, name in enumerate(skeleton.names):
            p = skeleton.parents[i]
            b._bones[name] = BoneSpec(
                name, None if p < 0 else skeleton.names[p],
                skeleton.rest_translation[i].copy(), np.array(skeleton.rest_rotation[i]),
                skeleton.rest_scale[i].copy(), float(skeleton.rest_length[i]),
                int(skeleton.flags[i]), float(skeleton.min_angle[i]),
                float(skeleton.max_angle[i]), int(skeleton.limit_kind[i]),
                tuple(float(v) for v in skeleton.limit_axis[i]), float(skeleton.limit_min[i]),
                float(skeleton.limit_max[i]), float(skeleton.limit_swing[i]),
                (float(skeleton.rest_shear[i, 0]), float(skeleton.rest_shear[i, 1])),
                int(skeleton.inherit[i]))
        return b

    def __len__(self) -> int:
        return len(self._bones)

    def __contains__(self, name: object) -> bool:
        return name in self._bones

    def __getitem__(self, name: str) -> BoneSpec:
        try:
            return self._bones[name]
        except KeyError:
            raise KeyError(f"no bone named {name!r}") from None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._bones)

    def add_bone(
        self,
        name: str,
        parent: str | None = None,
        *,
        translation: ArrayLike | None = None,
        rotation: ArrayLike | None = None,
        scale: ArrayLike | None = None,
        length: float = 0.0,
        flags: int = 0,
        min_angle: float = -np.inf,
        max_angle: float = np.inf,
        limit_kind: int = 0,
        limit_axis: ArrayLike = (1.0, 0.0, 0.0),
        limit_min: float = -np.inf,
        limit_max: float = np.inf,
        limit_swing: float = np.pi,
        shear: ArrayLike = (0.0, 0.0),
        inherit: int = INHERIT_ALL,
    ) -> str:
        """Add a bone under `parent` (None for a new root); returns its name.

        translation: (D,) offset from the parent's tip in the parent's frame (or a world point
        with the absolute-position flag); rotation: radians in 2D, quaternion (w, x, y, z) in 3D.
        limit_*: the 3D joint limit (kind 0 none, 1 hinge, 2 ball-and-socket), checked by
        :meth:`build`.
        shear: 2D (shear_x, shear_y) radians; inherit: 2D inherit bits (see
        :data:`bones.skeleton.skeleton.INHERIT_ALL`), checked by :meth:`build`.
        """
        if not name or any(c.isspace() for c in name):
            raise ValueError(f"bone name {name!r} must be non-empty without white space")
        if name in self._bones:
            raise ValueError(f"duplicate bone name {name!r}")
        if parent is not None and parent not in self._bones:
            raise KeyError(f"bone {name!r}: no parent bone named {parent!r}")
        if length < 0:
            raise ValueError(f"bone {name!r}: length {length} must not be negative")
        if min_angle > max_angle:
            raise ValueError(f"bone {name!r}: angle limits need min <= max, "
                             f"got [{min_angle}, {max_angle}]")
        d = self.dim
        if rotation is None:
            rotation = 0.0 if d == 2 else [1.0, 0.0, 0.0, 0.0]
        self._bones[name] = BoneSpec(
            name, parent,
            np.zeros(d) if translation is None else np.asarray(translation, float).reshape(d),
            np.asarray(rotation, dtype=float),
            np.ones(d) if scale is None else np.asarray(scale, float).reshape(d),
            float(length), int(flags), float(min_angle), float(max_angle), int(limit_kind),
            tuple(float(v) for v in np.asarray(limit_axis, dtype=float).reshape(3)),
            float(limit_min), float(limit_max), float(limit_swing),
            tuple(float(v) for v in np.asarray(shear, dtype=float).reshape(2)), int(inherit))
        return name

    def add_child(self, parent: str | None, x: float, y: float, angle: float, length: float,
                  flags: int = 0, name: str = "Bone") -> str:
        """The tutorial's ``boneAddChild(root, x, y, a, l, flags, name)`` for 2D skeletons."""
        if self.dim != 2:
            raise ValueError("add_child takes the tutorial's 2D fields; use add_bone in 3D")
        return self.add_bone(name, parent, translation=(x, y), rotation=angle, length=length,
                             flags=flags)

    def remove(self, name: str) -> list[str]:
        """Remove a bone and its whole subtree; returns the removed names."""
        self[name]
        children: dict[str, list[str]] = {}
        for b in self._bones.values():
            if b.parent is not None:
                children.setdefault(b.parent, []).append(b.name)
        doomed = {name}
        stack = [name]
        while stack:
            for child in children.get(stack.pop(), ()):
                doomed.add(child)
                stack.append(child)
        removed = [n for n in self._bones if n in doomed]
        for n in removed:
            del self._bones[n]
        return removed

    def rename(self, old: str, new: str) -> None:
        """Give a bone a new unique name, keeping its place and children."""
        if new != old and new in self._bones:
            raise ValueError(f"duplicate bone name {new!r}")
        if not new or any(c.isspace() for c in new):
            raise ValueError(f"bone name {new!r} must be non-empty without white space")
        spec = self[old]
        spec.name = new
        self._bones = {(new if k == old else k): v for k, v in self._bones.items()}
        for b in self._bones.values():
            if b.parent == old:
                b.parent = new

    def reparent(self, name: str, parent: str | None) -> None:
        """Move a bone (with its subtree) under another parent, or make it a root."""
        self[name]
        p = parent
        while p is not None:
            if p == name:
                raise ValueError(f"cannot put {name!r} under its own descendant {parent!r}")
            p = self[p].parent
        self._bones[name].parent = parent

    def build(self) -> Skeleton:
        """The immutable Skeleton; bones keep insertion order where it is parent-first,
        otherwise they are laid out depth-first from the roots."""
        names = list(self._bones)
        index = {n: i for i, n in enumerate(names)}
        parents = [-1 if b.parent is None else index[b.parent] for b in self._bones.values()]
        if any(p >= i for i, p in enumerate(parents)):
            names = self._depth_first(names, parents)
            index = {n: i for i, n in enumerate(names)}
            parents = [-1 if self._bones[n].parent is None else index[self._bones[n].parent]
                       for n in names]
        specs = [self._bones[n] for n in names]
        return Skeleton(
            names, parents, dim=self.dim,
            rest_translation=np.array([s.translation for s in specs]).reshape(len(specs),
                                                                               self.dim),
            rest_rotation=np.array([s.rotation for s in specs]).reshape(
                (len(specs),) + (() if self.dim == 2 else (4,))),
            rest_scale=np.array([s.scale for s in specs]).reshape(len(specs), self.dim),
            rest_length=[s.length for s in specs],
            flags=[s.flags for s in specs],
            min_angle=[s.min_angle for s in specs],
            max_angle=[s.max_angle for s in specs],
            limit_kind=[s.limit_kind for s in specs],
            limit_axis=np.array([s.limit_axis for s in specs], dtype=float).reshape(-1, 3),
            limit_min=[s.limit_min for s in specs],
            limit_max=[s.limit_max for s in specs],
            limit_swing=[s.limit_swing for s in specs],
            rest_shear=np.array([s.shear for s in specs], dtype=float).reshape(-1, 2),
            inherit=np.array([s.inherit for s in specs], dtype=np.int64),
        )

    @staticmethod
    def _depth_first(names: list[str], parents: list[int]) -> list[str]:
        kids: list[list[int]] = [[] for _ in names]
        roots = []
        for i, p in enumerate(parents):
            (roots if p < 0 else kids[p]).append(i)
        order: list[int] = []
        stack = list(reversed(roots))
        while stack:
            i = stack.pop()
            order.append(i)
            stack.extend(reversed(kids[i]))
        return [names[i] for i in order]
