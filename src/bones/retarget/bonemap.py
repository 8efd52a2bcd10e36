"""Bone maps: which bone of a skeleton plays each part of the canonical humanoid.

:func:`map_bones` finds them from the skeleton's tree and its bone names
(:mod:`bones.retarget.names`):

- 3D: the hips are the bone named so (``Hips``, ``pelvis``) or else the shallowest bone with
  three or more branches. Of the hips' branches the spine is the one whose names say so (or
  the biggest), the legs are the branches that names call legs (or the two longest others).
  The spine runs up to the first bone where three or more branches part (the chest): one is
  the neck and head, two are the arms. Each limb is its main chain (the child with the most
  bones below it, at every step), its bones given their roles by their names where the names
  are consistent, else by the pattern of segment lengths (the upper and lower limb are the
  two longest consecutive segments). Left and right come from the names, or else from the side
  of the body each limb lies on (left = up × forward, forward from the feet to the toes).
- 2D: the limbs are the chains of bones whose names give a side and a limb; the hips are the
  bone named so, or the root.

A bone that plays no part is listed in :attr:`BoneMap.unmapped`, never guessed; overrides
(humanoid name -> bone name) replace what was found.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from bones.retarget.names import NameInfo, read_name
from bones.retarget.profile import (
    ARM_ROLES,
    FINGER_ROLES,
    HUMANOID_PARENTS,
    LEG_ROLES,
    REQUIRED,
    SPINE_ROLES,
    side_name,
)
from bones.skeleton.skeleton import Skeleton


@dataclass(frozen=True)
class BoneMap:
    """The humanoid parts of one skeleton.

    bones: humanoid bone name (see :data:`bones.retarget.profile.HUMANOID_BONES`) -> the
    skeleton's bone name, for every part found; unmapped: the skeleton's bones that play no
    part (chain ends such as BVH End Sites excluded), in skeleton order.
    """

    skeleton: Skeleton = field(repr=False)
    bones: dict[str, str]
    unmapped: tuple[str, ...]

    @property
    def missing(self) -> tuple[str, ...]:
        """The humanoid bones VRM requires that this skeleton has no bone for."""
        return tuple(h for h in HUMANOID_PARENTS if h in REQUIRED and h not in self.bones)

    def __getitem__(self, humanoid: str) -> str:
        return self.bones[humanoid]

    def get(self, humanoid: str) -> str | None:
        return self.bones.get(humanoid)

    def id(self, humanoid: str) -> int | None:
        """The bone id playing `humanoid`, or None."""
        name = self.bones.get(humanoid)
        return None if name is None else self.skeleton.index(name)

    def ids(self) -> dict[str, int]:
        """Humanoid name -> bone id of every mapped part."""
        return {h: self.skeleton.index(b) for h, b in self.bones.items()}

    def report(self) -> str:
        """The map as text: one ``humanoid  bone`` line per part, then what is missing and
        what is unmapped."""
        lines = [f"{h:24s} {self.bones[h]}" for h in HUMANOID_PARENTS if h in self.bones]
        if self.missing:
            lines.append("missing: " + ", ".join(self.missing))
        if self.unmapped:
            lines.append("unmapped: " + ", ".join(self.unmapped))
        return "\n".join(lines)

    def to_dict(self) -> dict[str, str]:
        """Humanoid name -> bone name, in canonical order (what a JSON map file holds)."""
        return {h: self.bones[h] for h in HUMANOID_PARENTS if h in self.bones}


def map_bones(skeleton: Skeleton, overrides: Mapping[str, str | None] | None = None
              ) -> BoneMap:
    """The :class:`BoneMap` of a skeleton, found from its tree and names (see the module).

    overrides: humanoid bone name -> the skeleton's bone name to use for it (None removes
    the part). ValueError for an unknown humanoid name or a bone the skeleton lacks.
    """
    bones = dict(_found(skeleton))
    for humanoid, bone in (overrides or {}).items():
        if humanoid not in HUMANOID_PARENTS:
            raise ValueError(f"bone map: {humanoid!r} is not a humanoid bone name (see "
                             "bones.retarget.HUMANOID_BONES)")
        if bone is None or bone == "":
            bones.pop(humanoid, None)
            continue
        if bone not in skeleton:
            raise ValueError(f"bone map: {humanoid!r} names bone {bone!r}, which the skeleton "
                             "does not have")
        for other in [h for h, b in bones.items() if b == bone]:
            del bones[other]
        bones[humanoid] = bone
    ordered = {h: bones[h] for h in HUMANOID_PARENTS if h in bones}
    used = set(ordered.values())
    ends = _ends(skeleton, [read_name(n) for n in skeleton.names])
    unmapped = tuple(n for i, n in enumerate(skeleton.names) if n not in used and i not in ends)
    return BoneMap(skeleton, ordered, unmapped)


#: The automatic maps of the skeletons seen last: id -> (skeleton, humanoid -> bone name).
#: Skeletons are immutable, so a map found once holds; cleared when it grows past 64.
_FOUND: dict[int, tuple[Skeleton, dict[str, str]]] = {}


def _found(skeleton: Skeleton) -> dict[str, str]:
    """The automatic map of a skeleton (not to be changed: callers copy it)."""
    cached = _FOUND.get(id(skeleton))
    if cached is not None and cached[0] is skeleton:
        return cached[1]
    infos = [read_name(n) for n in skeleton.names]
    found = (_map_3d if skeleton.dim == 3 else _map_2d)(skeleton, infos)
    bones = {h: skeleton.names[i] for h, i in found.items()}
    if len(_FOUND) > 64:
        _FOUND.clear()
    _FOUND[id(skeleton)] = (skeleton, bones)
    return bones


# --------------------------------------------------------------------------- tree helpers
def _ends(skeleton: Skeleton, infos: list[NameInfo]) -> set[int]:
    """Leaves whose names mark a chain's end (BVH End Sites, ``HeadTop_End``)."""
    out: set[int] = set()
    for i in reversed(range(skeleton.n_bones)):     # children before parents
        kids = skeleton.children(i)
        if infos[i].end and all(k in out for k in kids):
            out.add(i)
    return out


class _Tree:
    """The skeleton's tree without end markers and helper bones, with subtree sizes and rest
    world positions."""

    def __init__(self, skeleton: Skeleton, infos: list[NameInfo]) -> None:
        from bones.pose.fk import fk

        self.skeleton = skeleton
        self.infos = infos
        ends = _ends(skeleton, infos)
        self.skip = ends | {i for i, info in enumerate(infos) if info.extra}
        n = skeleton.n_bones
        self.kids: list[list[int]] = [[] for _ in range(n)]
        for i, p in enumerate(skeleton.parents.tolist()):
            if p >= 0 and i not in self.skip:
                self.kids[p].append(i)
        self.size = np.ones(n, dtype=np.int64)
        for i in reversed(range(n)):
            p = int(skeleton.parents[i])
            if p >= 0 and i not in self.skip:
                self.size[p] += self.size[i]
        world = fk(skeleton, skeleton.rest_pose())
        dim = skeleton.dim
        self.position: NDArray[np.float64] = world[:, :dim, dim]
        # the tip of a bone with a length (2D bones) is where its segment ends
        self.tip = self.position + world[:, :dim, 0] * skeleton.rest_length[:, None]

    def subtree(self, i: int) -> list[int]:
        out, stack = [], [i]
        while stack:
            b = stack.pop()
            out.append(b)
            stack.extend(self.kids[b])
        return out

    def main_chain(self, start: int, stop_at_branch: bool) -> list[int]:
        """From `start` down through the child with the most bones below it, to a leaf or
        (`stop_at_branch`) to the first bone with two or more children that are not helpers
        (a hand with fingers)."""
        chain = [start]
        while self.kids[chain[-1]]:
            kids = self.kids[chain[-1]]
            if stop_at_branch and len(kids) >= 2:
                break
            chain.append(max(kids, key=lambda k: (self.size[k], -k)))
        return chain

    def segments(self, chain: list[int]) -> NDArray[np.float64]:
        """Length of each chain bone's segment: to the next chain bone's head, for the last
        bone to its own tip or its child's head (0 for a bare leaf)."""
        pos = self.position
        out = np.zeros(len(chain))
        for k, b in enumerate(chain):
            if k + 1 < len(chain):
                out[k] = np.linalg.norm(pos[chain[k + 1]] - pos[b])
            else:
                ahead = [c for c in self.skeleton.children(b)]
                ends = [np.linalg.norm(pos[c] - pos[b]) for c in ahead]
                out[k] = max([np.linalg.norm(self.tip[b] - pos[b]), *ends])
        return out


# --------------------------------------------------------------------------- chain roles
def _chain_roles(tree: _Tree, chain: list[int], roles: tuple[str, ...]) -> dict[str, int]:
    """Role -> bone of one limb chain: by names where they are consistent, else by segment
    lengths."""
    by_name = _roles_by_name(tree, chain, roles)
    return by_name if by_name is not None else _roles_by_length(tree, chain, roles)


def _roles_by_name(tree: _Tree, chain: list[int], roles: tuple[str, ...]
                   ) -> dict[str, int] | None:
    """Roles from the bones' names, or None where the names do not settle the upper and lower
    limb and the hand or foot. A role named twice in a row moves the second bone on to the
    next role (``LeftCollar`` then ``LeftShoulder``: shoulder, upper arm), except a Rigify
    segment copy (``thigh.L.001`` after ``thigh.L``), which plays no part; a side-worded hip
    (``LHipJoint``) yields to a bone named as the thigh."""
    names = tree.skeleton.names
    infos = tree.infos
    given: list[int | None] = []
    upper = _upper_index(roles)
    strong_upper = any(infos[b].role == roles[upper] and infos[b].words != ("hip",)
                       and infos[b].words != ("hips",) for b in chain)
    for b in chain:
        role = infos[b].role
        if role not in roles or (strong_upper and infos[b].words in (("hip",), ("hips",))):
            given.append(None)
        else:
            given.append(roles.index(role))
    if sum(g is not None for g in given) < 2:
        return None
    slots: list[int | None] = list(given)
    for k in range(1, len(chain)):
        prev = slots[k - 1]
        if slots[k] is not None and prev is not None and slots[k] <= prev:
            if names[chain[k]].startswith(names[chain[k - 1]].split(".")[0]) and "." in names[
                    chain[k]][len(names[chain[k - 1]].split(".")[0]):]:
                slots[k] = -1                   # a segment copy: plays no part
                continue
            slots[k] = prev + 1
    # one unnamed bone between two named ones, with one role between them, takes it
    known = [(k, s) for k, s in enumerate(slots) if s is not None and s >= 0]
    for (k0, s0), (k1, s1) in itertools.pairwise(known):
        if k1 - k0 == 2 and s1 - s0 == 2:
            slots[k0 + 1] = s0 + 1
    known = [(k, s) for k, s in enumerate(slots) if s is not None and s >= 0]
    order = [s for _, s in known]
    if order != sorted(set(order)) or max(order) >= len(roles):
        return None
    out = {roles[s]: chain[k] for k, s in known}
    if not all(r in out for r in roles[upper:upper + 2]):
        return None
    if roles is LEG_ROLES and "Foot" not in out:
        return None
    if roles is ARM_ROLES and "Hand" not in out and chain[-1] != out["LowerArm"]:
        return None
    return out


def _roles_by_length(tree: _Tree, chain: list[int], roles: tuple[str, ...]) -> dict[str, int]:
    """Roles from segment lengths: the upper and lower limb are the two consecutive bones of
    the longest summed segments; for an arm the bone before them is the shoulder and the one
    after the hand; for a leg the two after are the foot and the toes."""
    if len(chain) < 2:
        return {}
    seg = tree.segments(chain)
    pairs = seg[:-1] + seg[1:]
    k = int(np.argmax(pairs))
    upper = _upper_index(roles)
    out = {roles[upper]: chain[k], roles[upper + 1]: chain[k + 1]}
    if roles is ARM_ROLES:
        if k >= 1:
            out["Shoulder"] = chain[k - 1]
        if k + 2 < len(chain):
            out["Hand"] = chain[k + 2]
    else:
        for extra, role in ((2, "Foot"), (3, "Toes")):
            if k + extra < len(chain):
                out[role] = chain[k + extra]
    return out


def _upper_index(roles: tuple[str, ...]) -> int:
    """Where the upper limb sits in a limb's roles (after the shoulder of an arm)."""
    return 1 if roles is ARM_ROLES else 0


def _spine_roles(chain: list[int]) -> dict[str, int]:
    """spine, chest, upperChest of the bones from above the hips up to the chest."""
    n = len(chain)
    if n == 0:
        return {}
    if n <= 3:
        return {SPINE_ROLES[k]: chain[k] for k in range(n)}
    return {"spine": chain[0], "chest": chain[-2], "upperChest": chain[-1]}


# --------------------------------------------------------------------------- 3D
def _map_3d(skeleton: Skeleton, infos: list[NameInfo]) -> dict[str, int]:
    tree = _Tree(skeleton, infos)
    hips = _find_hips(tree)
    if hips is None:
        return {}
    out = {"hips": hips}
    kids = tree.kids[hips]
    spine_child = _pick_spine(tree, kids)
    legs = _pick_legs(tree, [k for k in kids if k != spine_child])
    chest = None
    if spine_child is not None:
        spine = tree.main_chain(spine_child, stop_at_branch=False)
        branch = next((k for k, b in enumerate(spine) if len(tree.kids[b]) >= 3), None)
        if branch is None:
            branch = next((k for k, b in enumerate(spine) if len(tree.kids[b]) >= 2),
                          len(spine) - 1)
        chest = spine[branch]
        out.update(_spine_roles(spine[: branch + 1]))
    up = _up(tree, hips, chest)
    limbs: list[tuple[str, list[int], tuple[str, ...]]] = []
    for leg in legs:
        limbs.append(("leg", tree.main_chain(leg, stop_at_branch=True), LEG_ROLES))
    neck_chain: list[int] = []
    if chest is not None:
        neck, arms = _pick_neck_and_arms(tree, chest, up)
        if neck is not None:
            neck_chain = tree.main_chain(neck, stop_at_branch=True)
        for arm in arms:
            limbs.append(("arm", tree.main_chain(arm, stop_at_branch=True), ARM_ROLES))
    if neck_chain:
        head = next((b for b in neck_chain if infos[b].kind == "head"), neck_chain[-1])
        out["head"] = head
        if neck_chain[0] != head:
            out["neck"] = neck_chain[0]
        _map_face(tree, head, out)
    roles = [(kind, chain, _chain_roles(tree, chain, r)) for kind, chain, r in limbs]
    left = _left_axis(tree, up, roles, hips)
    sides = _sides(tree, roles, left, hips)
    for (kind, _chain, found), side in zip(roles, sides, strict=True):
        if side is None:
            continue
        for role, bone in found.items():
            out.setdefault(side_name(side, role), bone)
        if kind == "arm" and "Hand" in found:
            _map_fingers(tree, found["Hand"], side, out)
    return out


def _find_hips(tree: _Tree) -> int | None:
    named = [i for i, info in enumerate(tree.infos)
             if info.kind == "hips" and info.side is None and i not in tree.skip]
    if named:
        return min(named, key=lambda i: (tree.skeleton.depths[i], i))
    branching = [i for i in range(tree.skeleton.n_bones) if len(tree.kids[i]) >= 3]
    if not branching:
        return None
    return min(branching, key=lambda i: (tree.skeleton.depths[i], i))


def _kinds(tree: _Tree, root: int) -> set[str]:
    return {tree.infos[b].kind for b in tree.subtree(root)} - {None}


def _pick_spine(tree: _Tree, kids: list[int]) -> int | None:
    if not kids:
        return None
    upper = [k for k in kids if {"spine", "neck", "head", "arm"} & _kinds(tree, k)
             and not ({"leg"} & {tree.infos[k].kind})]
    pool = upper or kids
    return max(pool, key=lambda k: (tree.size[k], -k))


def _pick_legs(tree: _Tree, kids: list[int]) -> list[int]:
    named = [k for k in kids if tree.infos[k].kind == "leg" or "leg" in {
        tree.infos[b].kind for b in tree.main_chain(k, stop_at_branch=True)}]
    if len(named) >= 2 or (named and len(kids) < 2):
        return named[:2]
    unnamed = [k for k in kids if not _kinds(tree, k) - {"leg"}]
    pool = sorted(unnamed, key=lambda k: (-len(tree.main_chain(k, True)), k))
    return pool[:2]


def _up(tree: _Tree, hips: int, chest: int | None) -> NDArray[np.float64]:
    dim = tree.skeleton.dim
    up = np.zeros(dim)
    up[1] = 1.0
    if chest is not None:
        d = tree.position[chest] - tree.position[hips]
        if np.linalg.norm(d) > 0:
            up = d / np.linalg.norm(d)
    return up


def _pick_neck_and_arms(tree: _Tree, chest: int, up: NDArray[np.float64]
                        ) -> tuple[int | None, list[int]]:
    kids = tree.kids[chest]
    neck = next((k for k in kids if {"neck", "head"} & _kinds(tree, k)
                 and "arm" not in _kinds(tree, k)), None)
    if neck is None:
        def rise(k: int) -> float:
            chain = tree.main_chain(k, stop_at_branch=False)
            d = tree.position[chain[-1]] - tree.position[chest]
            n = np.linalg.norm(d)
            return float(d @ up / n) if n > 0 else -1.0
        neck = max(kids, key=rise) if len(kids) >= 3 else None
    rest = [k for k in kids if k != neck]
    named = [k for k in rest if tree.infos[k].kind == "arm" or "arm" in _kinds(tree, k)]
    if len(named) >= 2:
        return neck, named[:2]

    def reach(k: int) -> float:
        return float(tree.segments(tree.main_chain(k, True)).sum())
    return neck, sorted(rest, key=lambda k: (-reach(k), k))[:2]


def _left_axis(tree: _Tree, up: NDArray[np.float64], roles: list, hips: int
               ) -> NDArray[np.float64]:
    """The body's left: up × forward, forward from the feet to the toes (else +z, the glTF and
    BVH facing), made perpendicular to up."""
    pos = tree.position
    forward = np.zeros(3)
    for kind, _, found in roles:
        if kind == "leg" and "Foot" in found and "Toes" in found:
            forward += pos[found["Toes"]] - pos[found["Foot"]]
    forward -= up * (forward @ up)
    if np.linalg.norm(forward) < 1e-9:
        forward = np.array([0.0, 0.0, 1.0]) if abs(up[2]) < 0.9 else np.array([0.0, -1.0, 0.0])
        forward -= up * (forward @ up)
    left = np.cross(up, forward)
    return left / np.linalg.norm(left)


def _sides(tree: _Tree, roles: list, left: NDArray[np.float64], hips: int
           ) -> list[str | None]:
    """"L" / "R" of each limb: from its names, else from the side of the body it lies on
    (within each kind, the limb further to the left is the left one)."""
    out: list[str | None] = []
    for _, chain, _ in roles:
        said = {tree.infos[b].side for b in chain} - {None}
        out.append(said.pop() if len(said) == 1 else None)
    pos = tree.position
    for kind in ("leg", "arm"):
        idx = [k for k, r in enumerate(roles) if r[0] == kind]
        if not idx:
            continue
        lateral = {k: float(np.mean(pos[roles[k][1]] - pos[hips], axis=0) @ left) for k in idx}
        open_ = [k for k in idx if out[k] is None]
        taken = {out[k] for k in idx} - {None}
        if len(open_) == 2:
            a, b = sorted(open_, key=lambda k: -lateral[k])
            out[a], out[b] = "L", "R"
        elif len(open_) == 1:
            k = open_[0]
            out[k] = ("R" if "L" in taken else "L") if taken else (
                "L" if lateral[k] > 0 else "R")
    return out


def _map_fingers(tree: _Tree, hand: int, side: str, out: dict[str, int]) -> None:
    for child in tree.kids[hand]:
        chain = tree.main_chain(child, stop_at_branch=True)
        fingers = {tree.infos[b].finger for b in chain} - {None}
        if len(fingers) != 1:
            continue
        finger = fingers.pop()
        parts = FINGER_ROLES[finger]
        bones = [b for b in chain if tree.infos[b].finger == finger][-len(parts):]
        for part, bone in zip(parts, bones, strict=False):
            out.setdefault(side_name(side, finger + part), bone)


def _map_face(tree: _Tree, head: int, out: dict[str, int]) -> None:
    for child in tree.kids[head]:
        info = tree.infos[child]
        if info.kind == "eye" and info.side is not None:
            out.setdefault(("left" if info.side == "L" else "right") + "Eye", child)
        elif info.kind == "jaw":
            out.setdefault("jaw", child)


# --------------------------------------------------------------------------- 2D
def _map_2d(skeleton: Skeleton, infos: list[NameInfo]) -> dict[str, int]:
    """2D skeletons (the tutorial's fighters): limbs are the chains of bones named with a
    side and a limb, in tree order; the hips are the bone named so, else the root."""
    tree = _Tree(skeleton, infos)
    out: dict[str, int] = {}
    unsided = [i for i, info in enumerate(infos) if info.side is None]
    hips = next((i for i in unsided if infos[i].kind == "hips"), None)
    if hips is None and skeleton.roots:
        hips = skeleton.roots[0]
    if hips is None:
        return out
    out["hips"] = hips
    spine = [i for i in skeleton.tree_order if i in unsided and infos[i].kind == "spine"]
    out.update(_spine_roles(spine))
    for kind, name in (("neck", "neck"), ("head", "head")):
        bone = next((i for i in skeleton.tree_order if i in unsided and infos[i].kind == kind),
                    None)
        if bone is not None:
            out[name] = bone
    for side in ("L", "R"):
        for kind, roles in (("leg", LEG_ROLES), ("arm", ARM_ROLES)):
            chain = [i for i in skeleton.tree_order
                     if infos[i].side == side and infos[i].kind == kind]
            if not chain:
                continue
            found = _chain_roles(tree, chain, roles)
            for role, bone in found.items():
                out.setdefault(side_name(side, role), bone)
    return out
