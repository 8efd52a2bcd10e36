"""The immutable skeleton: bone names, a parent-first hierarchy and the setup (rest) pose."""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable, Sequence
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.math.transform import rotation_shape

if TYPE_CHECKING:
    from bones.pose.pose import Pose

#: Flag bit: the bone's angle (rotation) is absolute in the world, not added to its parent's.
ABSOLUTE_ANGLE = 0x01
#: Flag bit: the bone's (x, y) is a world position, not an offset from its parent's tip.
ABSOLUTE_POSITION = 0x02
#: Both flags, as the tutorial's ``BONE_ABSOLUTE``.
ABSOLUTE = ABSOLUTE_ANGLE | ABSOLUTE_POSITION

#: Inherit bits (``Skeleton.inherit``, 2D): what a bone takes from its parent's world
#: transform. See :func:`bones.fk` for the world formula of every combination.
INHERIT_TRANSLATION = 1
#: Inherit bit: the parent's world rotation turns the bone.
INHERIT_ROTATION = 2
#: Inherit bit: the parent's world scale (and shear) scales the bone.
INHERIT_SCALE = 4
#: Inherit bit: the parent's world reflection (a negative determinant) mirrors the bone.
INHERIT_REFLECTION = 8
#: Every inherit bit: the plain composition ``world = parent_world · local``.
INHERIT_ALL = 15
#: Spine's ``inherit`` (``transform`` before 4.2) names as inherit bits.
SPINE_INHERIT: dict[str, int] = {
    "normal": INHERIT_ALL,
    "onlyTranslation": INHERIT_TRANSLATION,
    "noRotationOrReflection": INHERIT_TRANSLATION | INHERIT_SCALE,
    "noScale": INHERIT_TRANSLATION | INHERIT_ROTATION | INHERIT_REFLECTION,
    "noScaleOrReflection": INHERIT_TRANSLATION | INHERIT_ROTATION,
}

#: 3D joint limit kinds (``Skeleton.limit_kind``): no limit, a hinge (one axis, a knee) and a
#: ball-and-socket (a swing cone and a twist range, a shoulder).
LIMIT_NONE, LIMIT_HINGE, LIMIT_BALL = 0, 1, 2

BoneKey = int | str | np.integer


def unique_names(names: Iterable[str], taken: Iterable[str] = ()) -> list[str]:
    """The names with white space runs replaced by ``_`` and each repeat of a name (or of one
    in `taken`) given the first free numbered form ``name2``, ``name3``, ..., in order; empty
    names become ``bone``. Linear in the number of names: every base name remembers the last
    number it handed out, so 100,000 copies of one name cost no more than 100,000 names.
    """
    used = set(taken)
    next_number: dict[str, int] = {}
    out = []
    for raw in names:
        base = "_".join(str(raw).split()) or "bone"
        name = base
        if name in used:
            k = next_number.get(base, 2)
            while f"{base}{k}" in used:
                k += 1
            name = f"{base}{k}"
            next_number[base] = k + 1
        used.add(name)
        out.append(name)
    return out


_SPACE = re.compile(r"\s")
_LIMIT_FIELDS = frozenset({"limit_kind", "limit_axis", "limit_min", "limit_max",
                           "limit_swing"})


@functools.lru_cache(maxsize=16)
def _defaults(count: int, dim: int) -> dict[str, NDArray]:
    """The read-only default of every optional field for `count` bones in `dim` D (shared by
    the skeletons of that size: nothing can write to them)."""
    out = {
        "rest_translation": np.zeros((count, dim)),
        "rest_rotation": np.zeros(count) if dim == 2 else np.tile([1.0, 0, 0, 0], (count, 1)),
        "rest_scale": np.ones((count, dim)),
        "rest_length": np.zeros(count),
        "flags": np.zeros(count, dtype=np.uint8),
        "rest_shear": np.zeros((count, 2)),
        "inherit": np.full(count, INHERIT_ALL, dtype=np.uint8),
        "min_angle": np.full(count, -np.inf),
        "max_angle": np.full(count, np.inf),
        "limit_kind": np.zeros(count, dtype=np.uint8),
        "limit_axis": np.tile([1.0, 0.0, 0.0], (count, 1)),
        "limit_min": np.full(count, -np.inf),
        "limit_max": np.full(count, np.inf),
        "limit_swing": np.full(count, np.pi),
    }
    for arr in out.values():
        arr.setflags(write=False)
    return out


def _frozen(a: ArrayLike, dtype: Any, shape: tuple[int, ...], what: str) -> NDArray:
    arr = np.array(a, dtype=dtype)
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


class Skeleton:
    """A hierarchy of J bones in flat arrays, parent first, with names, ids and a setup pose.

    Bone ids are the indices 0..J-1; ``parents[i] < i`` for every bone and -1 marks a root
    (several roots are allowed). Every bone has a unique name without white space.

    The setup (rest) pose, in each bone's parent frame (see :func:`bones.fk`):
      - ``rest_translation`` (J, D): the tutorial's (x, y): an offset from the parent's tip in
        the parent's frame, or a world position where the bone's flags say so.
      - ``rest_rotation``: radians, shape (J,), counter-clockwise, when D = 2; unit quaternions
        (w, x, y, z), shape (J, 4), when D = 3.
      - ``rest_scale`` (J, D) and ``rest_length`` (J,), the distance from head to tip along the
        bone's local +x axis (0 for a joint).
    ``flags`` (J,) uint8: bit 1 absolute angle, bit 2 absolute position, as in the tutorial.

    2D only (3D skeletons keep the defaults):
      - ``rest_shear`` (J, 2): radians, (shear_x, shear_y) of the setup pose: shear_x turns the
        bone's x axis and shear_y its y axis (Spine's shearX / shearY); zeros by default.
      - ``inherit`` (J,) uint8: the bits :data:`INHERIT_TRANSLATION`,
        :data:`INHERIT_ROTATION`, :data:`INHERIT_SCALE`, :data:`INHERIT_REFLECTION` of what
        the bone takes from its parent (:data:`INHERIT_ALL` by default; :data:`SPINE_INHERIT`
        names Spine's modes). The tutorial's flags still apply on top (see :func:`bones.fk`).
    ``min_angle`` / ``max_angle`` (J,): radians, the 2D degree of freedom of the local angle;
    -inf / +inf where a bone has no limit.

    3D joint limits, on the local rotation relative to the rest one (``delta = rest⁻¹ · q``):
      - ``limit_kind`` (J,) uint8: :data:`LIMIT_NONE`, :data:`LIMIT_HINGE` (delta is a turn
        about ``limit_axis`` by an angle in [limit_min, limit_max]) or :data:`LIMIT_BALL`
        (delta = swing · twist: a twist about ``limit_axis`` in [limit_min, limit_max] and a
        swing of the axis of at most ``limit_swing``).
      - ``limit_axis`` (J, 3): unit hinge / twist axis in the bone's rest frame, default +x.
      - ``limit_min`` / ``limit_max`` (J,): radians, default -inf / +inf.
      - ``limit_swing`` (J,): the swing cone's half angle in radians, 0..pi, default pi.
    2D skeletons have no 3D limits (every kind is LIMIT_NONE).

    Arrays are read-only; edit with :class:`bones.SkeletonBuilder` or :meth:`replace`.
    """

    __slots__ = ("__dict__", "dim", "flags", "inherit", "limit_axis", "limit_kind", "limit_max",
                 "limit_min", "limit_swing", "max_angle", "min_angle", "names", "parents",
                 "rest_length", "rest_rotation", "rest_scale", "rest_shear", "rest_translation")

    def __init__(
        self,
        names: Sequence[str],
        parents: ArrayLike,
        *,
        dim: int = 2,
        rest_translation: ArrayLike | None = None,
        rest_rotation: ArrayLike | None = None,
        rest_scale: ArrayLike | None = None,
        rest_length: ArrayLike | None = None,
        flags: ArrayLike | None = None,
        min_angle: ArrayLike | None = None,
        max_angle: ArrayLike | None = None,
        limit_kind: ArrayLike | None = None,
        limit_axis: ArrayLike | None = None,
        limit_min: ArrayLike | None = None,
        limit_max: ArrayLike | None = None,
        limit_swing: ArrayLike | None = None,
        rest_shear: ArrayLike | None = None,
        inherit: ArrayLike | None = None,
    ) -> None:
        names = tuple(str(n) for n in names)
        count = len(names)
        rot_shape = rotation_shape(dim)
        self.dim = dim
        self.names = names
        self.parents = _frozen(parents, np.int64, (count,), "parents")
        given = {"rest_translation": rest_translation, "rest_rotation": rest_rotation,
                 "rest_scale": rest_scale, "rest_length": rest_length, "flags": flags,
                 "min_angle": min_angle, "max_angle": max_angle, "limit_kind": limit_kind,
                 "limit_axis": limit_axis, "limit_min": limit_min, "limit_max": limit_max,
                 "limit_swing": limit_swing, "rest_shear": rest_shear, "inherit": inherit}
        defaults = _defaults(count, dim)
        shapes = {"rest_rotation": (count, *rot_shape), "limit_axis": (count, 3),
                  "rest_shear": (count, 2)}
        for field, value in given.items():
            if value is None:
                setattr(self, field, defaults[field])
                continue
            if field == "inherit":
                value = _inherit_bits(value, count)
            dtype = np.uint8 if field in ("flags", "limit_kind", "inherit") else np.float64
            shape = shapes.get(field, (count, dim) if field in ("rest_translation",
                                                                "rest_scale") else (count,))
            setattr(self, field, _frozen(value, dtype, shape, field))
        if limit_axis is not None:
            norm = np.linalg.norm(self.limit_axis, axis=-1, keepdims=True)
            safe = np.where(np.isfinite(norm) & (norm > 0), norm, 1.0)
            self.limit_axis = _frozen(self.limit_axis / safe, np.float64, (count, 3),
                                      "limit_axis")
        self._validate({f for f, v in given.items() if v is not None})

    @classmethod
    def from_checked(cls, names: tuple[str, ...], parents: NDArray[np.int64], *, dim: int,
                     rest_translation: NDArray[np.float64], rest_rotation: NDArray[np.float64],
                     rest_scale: NDArray[np.float64]) -> Skeleton:
        """A skeleton from arrays the caller has already checked, taken as they are (no copy,
        no validation; they are made read-only): the path for readers.

        names: unique, non-empty, without white space; parents: int64 (J,), each -1 or an
        earlier bone; rest_translation (J, D), rest_rotation (J, 4) unit quaternions for
        D = 3 or angles (J,) for D = 2, rest_scale (J, D), all float64 and finite. The other
        fields take their defaults. The result equals ``Skeleton(names, parents, dim=dim,
        rest_translation=..., rest_rotation=..., rest_scale=...)``.
        """
        skeleton = cls.__new__(cls)
        skeleton.dim = dim
        skeleton.names = names
        for field, value in _defaults(len(names), dim).items():
            setattr(skeleton, field, value)
        for field, value in (("parents", parents), ("rest_translation", rest_translation),
                             ("rest_rotation", rest_rotation), ("rest_scale", rest_scale)):
            value.setflags(write=False)
            setattr(skeleton, field, value)
        return skeleton

    def _validate(self, given: set[str]) -> None:
        """Check the names, the parents and the fields in `given` (the defaults of the
        others are known good); ValueError naming the first bad bone."""
        names = self.names
        if "" in names or len(set(names)) != len(names) or _SPACE.search("".join(names)):
            seen: set[str] = set()
            for i, name in enumerate(names):
                if not name or any(c.isspace() for c in name):
                    raise ValueError(f"bone {i}: name {name!r} must be non-empty without "
                                     "white space")
                if name in seen:
                    raise ValueError(f"bone {i}: duplicate name {name!r}")
                seen.add(name)
        idx = np.arange(len(names))
        bad = np.flatnonzero((self.parents >= idx) | (self.parents < -1))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"bone {names[i]!r}: parent {int(self.parents[i])} must be -1 "
                             f"or an earlier bone (parents come first)")
        for what in ("rest_translation", "rest_rotation", "rest_scale", "rest_length",
                     "rest_shear"):
            if what not in given:
                continue
            arr = getattr(self, what)
            if not np.isfinite(arr).all():
                i = int(np.argwhere(~np.isfinite(arr))[0, 0])
                raise ValueError(f"bone {names[i]!r}: {what} is not finite")
        if "rest_length" in given:
            neg = np.flatnonzero(self.rest_length < 0)
            if neg.size:
                raise ValueError(f"bone {names[neg[0]]!r}: length {self.rest_length[neg[0]]} "
                                 "must not be negative")
        if self.dim == 3 and "rest_rotation" in given:
            q = self.rest_rotation
            norms = np.sqrt(np.einsum("ij,ij->i", q, q))
            off = np.flatnonzero(np.abs(norms - 1.0) > 1e-6)
            if off.size:
                raise ValueError(f"bone {names[off[0]]!r}: rest rotation is not a unit "
                                 "quaternion")
        if "flags" in given and np.any(self.flags > ABSOLUTE):
            i = int(np.flatnonzero(self.flags > ABSOLUTE)[0])
            raise ValueError(f"bone {names[i]!r}: flags {self.flags[i]} must be 0..3")
        if self.dim != 2 and ("rest_shear" in given or "inherit" in given) and (
                np.any(self.rest_shear != 0) or np.any(self.inherit != INHERIT_ALL)):
            raise ValueError("rest_shear and inherit are 2D; a 3D skeleton keeps their "
                             "defaults")
        if "min_angle" in given or "max_angle" in given:
            wrong = np.flatnonzero(~(self.min_angle <= self.max_angle))  # NaN compares False
            if wrong.size:
                i = int(wrong[0])
                raise ValueError(f"bone {names[i]!r}: angle limits need min <= max, got "
                                 f"[{self.min_angle[i]}, {self.max_angle[i]}]")
        if given & _LIMIT_FIELDS:
            self._validate_joint_limits()

    @cached_property
    def effective_inherit(self) -> NDArray[np.int64]:
        """The inherit bits :func:`bones.fk` applies, (J,) int64: ``inherit`` with the
        tutorial's flags folded in (flag 1, absolute angle, clears rotation, scale and
        reflection; flag 2, absolute position, clears translation)."""
        bits = self.inherit.astype(np.int64)
        bits &= np.where(self.flags & ABSOLUTE_ANGLE, INHERIT_TRANSLATION, INHERIT_ALL)
        bits &= np.where(self.flags & ABSOLUTE_POSITION, INHERIT_ALL - INHERIT_TRANSLATION,
                         INHERIT_ALL)
        bits.setflags(write=False)
        return bits

    @cached_property
    def plain(self) -> bool:
        """Whether every bone has no setup shear and inherits everything (the FK fast path)."""
        return not (np.any(self.rest_shear) or np.any(self.inherit != INHERIT_ALL))

    def _validate_joint_limits(self) -> None:
        def fail(mask: NDArray[np.bool_], what: str) -> None:
            if np.any(mask):
                raise ValueError(f"bone {self.names[int(np.flatnonzero(mask)[0])]!r}: {what}")

        fail(self.limit_kind > LIMIT_BALL, "limit_kind must be 0 (none), 1 (hinge) or 2 (ball)")
        if self.dim == 2:
            fail(self.limit_kind != LIMIT_NONE, "3D joint limits need a 3D skeleton; 2D bones "
                 "use min_angle / max_angle")
        fail(~np.all(np.isfinite(self.limit_axis), axis=-1)
             | (np.linalg.norm(self.limit_axis, axis=-1) < 0.5), "limit_axis must be a finite, "
             "non-zero vector")
        fail(np.isnan(self.limit_min) | np.isnan(self.limit_max)
             | (self.limit_min > self.limit_max), "joint limits need limit_min <= limit_max")
        fail(~((self.limit_swing >= 0) & (self.limit_swing <= np.pi)),
             "limit_swing must be within 0..pi radians")

    # ----------------------------------------------------------------- identity and size
    def __len__(self) -> int:
        return len(self.names)

    @property
    def n_bones(self) -> int:
        """The number of bones J."""
        return len(self.names)

    def __repr__(self) -> str:
        return f"Skeleton(dim={self.dim}, bones={len(self)}, roots={list(self.root_names)})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Skeleton):
            return NotImplemented
        return (self.dim == other.dim and self.names == other.names
                and all(np.array_equal(getattr(self, f), getattr(other, f))
                        for f in _FIELDS))

    __hash__ = None  # type: ignore[assignment]

    def replace(self, **changes: Any) -> Skeleton:
        """A copy with some constructor arguments changed (names, parents, rest_*, limits...)."""
        fields = {"names": self.names, "parents": self.parents, "dim": self.dim,
                  **{f: getattr(self, f) for f in _FIELDS if f != "parents"}}
        fields.update(changes)
        names, parents = fields.pop("names"), fields.pop("parents")
        return Skeleton(names, parents, **fields)

    # ----------------------------------------------------------------- lookup
    @cached_property
    def _index_of(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}

    def index(self, key: BoneKey) -> int:
        """The id of a bone given by name or id; KeyError for an unknown bone."""
        if isinstance(key, str):
            try:
                return self._index_of[key]
            except KeyError:
                raise KeyError(f"no bone named {key!r}") from None
        i = int(key)
        if not 0 <= i < len(self.names):
            raise KeyError(f"no bone with id {i} (ids are 0..{len(self.names) - 1})")
        return i

    def indices(self, keys: Iterable[BoneKey]) -> NDArray[np.int64]:
        """Ids of several bones by name or id, shape (K,)."""
        return np.array([self.index(k) for k in keys], dtype=np.int64)

    def find(self, name: str) -> int | None:
        """The id of the bone called `name`, or None (the tutorial's ``boneFindByName``)."""
        return self._index_of.get(name)

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self._index_of

    # ----------------------------------------------------------------- tree navigation
    def parent(self, key: BoneKey) -> int | None:
        """The parent's id, or None for a root."""
        p = int(self.parents[self.index(key)])
        return None if p < 0 else p

    @cached_property
    def _children(self) -> tuple[tuple[int, ...], ...]:
        kids: list[list[int]] = [[] for _ in self.names]
        for i, p in enumerate(self.parents.tolist()):
            if p >= 0:
                kids[p].append(i)
        return tuple(tuple(k) for k in kids)

    def children(self, key: BoneKey) -> tuple[int, ...]:
        """Ids of the bone's direct children, in id order."""
        return self._children[self.index(key)]

    @cached_property
    def roots(self) -> tuple[int, ...]:
        """Ids of the bones without a parent."""
        return tuple(int(i) for i in np.flatnonzero(self.parents < 0))

    @property
    def root_names(self) -> tuple[str, ...]:
        return tuple(self.names[i] for i in self.roots)

    @cached_property
    def depths(self) -> NDArray[np.int64]:
        """Depth of every bone, shape (J,): 0 for a root, parent's depth + 1 otherwise."""
        depth: list[int] = []
        for p in self.parents.tolist():
            depth.append(depth[p] + 1 if p >= 0 else 0)
        d = np.array(depth, dtype=np.int64)
        d.setflags(write=False)
        return d

    def depth(self, key: BoneKey) -> int:
        """Depth of one bone: 0 for a root."""
        return int(self.depths[self.index(key)])

    @cached_property
    def levels(self) -> tuple[NDArray[np.int64], ...]:
        """Bone ids grouped by depth: levels[d] holds every bone at depth d, in id order
        (one stable sort by depth, so linear-logarithmic in J however deep the tree)."""
        if not self.names:
            return ()
        depths = self.depths
        order = np.argsort(depths, kind="stable")
        edges = np.flatnonzero(np.diff(depths[order])) + 1
        return tuple(np.split(order, edges))

    @cached_property
    def tree_order(self) -> tuple[int, ...]:
        """Ids in depth-first pre-order, roots and children in id order (the tutorial's order)."""
        order: list[int] = []
        stack = list(reversed(self.roots))
        while stack:
            i = stack.pop()
            order.append(i)
            stack.extend(reversed(self._children[i]))
        return tuple(order)

    def names_in_tree_order(self) -> tuple[str, ...]:
        """Bone names in depth-first pre-order (the tutorial's ``boneListNames``)."""
        return tuple(self.names[i] for i in self.tree_order)

    def subtree(self, key: BoneKey) -> tuple[int, ...]:
        """The bone and all its descendants, in id order."""
        start = self.index(key)
        out = [start]
        stack = list(reversed(self._children[start]))
        while stack:
            i = stack.pop()
            out.append(i)
            stack.extend(reversed(self._children[i]))
        return tuple(sorted(out))

    def ancestors(self, key: BoneKey) -> tuple[int, ...]:
        """Ids from the bone's parent up to its root."""
        out: list[int] = []
        parents = self._parent_list
        p = parents[self.index(key)]
        while p >= 0:
            out.append(p)
            p = parents[p]
        return tuple(out)

    @cached_property
    def _parent_list(self) -> list[int]:
        return self.parents.tolist()

    def is_ancestor(self, ancestor: BoneKey, bone: BoneKey) -> bool:
        """Whether `ancestor` is a proper ancestor of `bone`."""
        return self.index(ancestor) in self.ancestors(bone)

    def chain(self, root: BoneKey, tip: BoneKey) -> tuple[int, ...]:
        """Ids from `root` down to `tip` inclusive; ValueError if tip is not below root."""
        r, t = self.index(root), self.index(tip)
        path = [t, *self.ancestors(t)]
        if r not in path:
            raise ValueError(f"bone {self.names[t]!r} is not a descendant of {self.names[r]!r}")
        return tuple(reversed(path[: path.index(r) + 1]))

    # ----------------------------------------------------------------- joint limits
    def with_angle_limits(self, bone: BoneKey, lo: float, hi: float) -> Skeleton:
        """A copy whose 2D bone `bone` turns only within [lo, hi] (its local angle, radians;
        see :func:`bones.pose.edit.clamp_angle` for what "within" means)."""
        b = self._limit_bone(bone)
        if self.dim != 2:
            raise ValueError(f"bone {self.names[b]!r}: angle limits are 2D; use with_hinge")
        return self._with_bone_values(b, min_angle=lo, max_angle=hi)

    def with_hinge(self, bone: BoneKey, axis: ArrayLike, lo: float, hi: float) -> Skeleton:
        """A copy where 3D bone `bone` is a hinge: it turns from its rest rotation only about
        `axis` (a 3-vector in its rest frame), by an angle in [lo, hi] radians (a knee)."""
        b = self._limit_bone(bone)
        return self._with_bone_values(b, limit_kind=LIMIT_HINGE,
                                      limit_axis=self._limit_axis(b, axis), limit_min=lo,
                                      limit_max=hi, limit_swing=np.pi)

    def with_ball_socket(self, bone: BoneKey, swing: float, twist_lo: float, twist_hi: float,
                         axis: ArrayLike = (1.0, 0.0, 0.0)) -> Skeleton:
        """A copy where 3D bone `bone` is a ball-and-socket: `axis` (in its rest frame, the
        bone's +x by default) swings at most `swing` radians away from rest and the bone twists
        about it by an angle in [twist_lo, twist_hi] (a shoulder)."""
        b = self._limit_bone(bone)
        return self._with_bone_values(b, limit_kind=LIMIT_BALL,
                                      limit_axis=self._limit_axis(b, axis),
                                      limit_min=twist_lo, limit_max=twist_hi,
                                      limit_swing=swing)

    def _limit_bone(self, bone: BoneKey) -> int:
        try:
            return self.index(bone)
        except KeyError:
            raise ValueError(f"bone {bone!r}: no such bone in the skeleton") from None

    def _limit_axis(self, b: int, axis: ArrayLike) -> NDArray[np.float64]:
        """A limit axis as a 3-vector (the constructor normalises it and refuses a zero one)."""
        arr = np.asarray(axis, dtype=np.float64)
        if arr.shape != (3,):
            raise ValueError(f"bone {self.names[b]!r}: a limit axis is a 3-vector, got shape "
                             f"{arr.shape}")
        return arr

    def _with_bone_values(self, b: int, **values: Any) -> Skeleton:
        """A copy with bone b's entry of each named field set to its value."""
        changes = {}
        for name, value in values.items():
            arr = np.array(getattr(self, name))
            arr[b] = value
            changes[name] = arr
        return self.replace(**changes)

    # ----------------------------------------------------------------- poses
    def rest_pose(self) -> Pose:
        """The setup pose as an unbatched :class:`bones.Pose` (a fresh, writable copy)."""
        from bones.pose.pose import Pose

        return Pose(self.rest_translation, self.rest_rotation, self.rest_scale,
                    self.rest_length,
                    self.rest_shear if self.dim == 2 and np.any(self.rest_shear) else None)

    def with_rest(self, pose: Pose) -> Skeleton:
        """A copy whose setup pose is `pose` (unbatched), e.g. to save an edited frame."""
        if pose.shape != ():
            raise ValueError(f"the new rest pose must be unbatched, got batch shape {pose.shape}")
        shear = {} if pose.dim != 2 else {"rest_shear": pose.shear}
        return self.replace(rest_translation=pose.translation, rest_rotation=pose.rotation,
                            rest_scale=pose.scale, rest_length=pose.length, **shear)


_ARRAY_FIELDS = ("parents", "rest_translation", "rest_rotation", "rest_scale", "rest_length",
                 "flags", "min_angle", "max_angle", "limit_kind", "limit_axis", "limit_min",
                 "limit_max", "limit_swing")
#: The 2D array fields that files store only where they are not at their defaults (0 shear,
#: INHERIT_ALL): every other array field is in :data:`_ARRAY_FIELDS`.
DEFAULTED_FIELDS: dict[str, int] = {"rest_shear": 0, "inherit": INHERIT_ALL}
_FIELDS = (*_ARRAY_FIELDS, *DEFAULTED_FIELDS)


def _inherit_bits(value: ArrayLike, count: int) -> NDArray[np.uint8]:
    """Inherit bits as uint8 (J,); ValueError naming ``inherit`` for another shape, a
    fraction or a value outside 0..INHERIT_ALL."""
    arr = np.asarray(value)
    if arr.shape != (count,):
        raise ValueError(f"inherit must have shape ({count},), got {arr.shape}")
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"inherit must hold integer bits, got dtype {arr.dtype}")
    bad = ~np.isin(arr, np.arange(INHERIT_ALL + 1))
    if np.any(bad):
        raise ValueError(f"inherit must hold bits 0..{INHERIT_ALL} (INHERIT_TRANSLATION 1, "
                         f"ROTATION 2, SCALE 4, REFLECTION 8), got {arr[bad][0].item()!r}")
    return arr.astype(np.uint8)
