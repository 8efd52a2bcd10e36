"""Many characters at once: one sampling call, one FK call and one matrix product of
geometry per group of characters that play alike, instead of a chain of small calls each.

:func:`update_all` advances every character's mixer (events fire per character as usual),
then groups the characters that show one clip plainly (a single layer at full weight, no
crossfade, no mask, no IK constraints) by skeleton, clip and wrap: each group is sampled at
all its play times in one :meth:`bones.Clip.sample` and posed by one :func:`bones.fk`. The
others take the ordinary :meth:`Character.update` path. Characters of one slot layer and
skin whose clips key no slot channel share one setup :class:`bones.anim.SlotState`.

:class:`Placer` then draws those sharing a state as one block: a draw list's positions are
an affine function of the bones' world matrices (regions are corners carried by their
bone, meshes linear blends of bones, where no deform offsets apply): each vertex is
``sum_k world[bone_k, :2, :] @ point_k`` for the few bones it follows. For each layout the
placer reads those bones and points once, from ``3 J + 1`` calls of
:func:`bones.skin.slot_geometry.draw_list` on unit matrices, and then places every
character of the group in a few array operations.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from bones.anim.clip import local_time
from bones.anim.mixer import FiredEvent
from bones.pose.fk import fk

if TYPE_CHECKING:
    from bones.render.slots import SlotFrame
    from bones.runtime.character import Character

#: Layout maps kept per Placer (one per distinct set of visible attachments and order).
MAPS_KEPT = 64


def _plain_entry(c: Character) -> Any:
    """The one entry a character shows plainly, or None where it needs its full mixer."""
    if c.constraints or len(c.mixer.layers) != 1:
        return None
    lay = next(iter(c.mixer.layers.values()))
    entry = lay.current
    if (entry is None or entry.clip is None or entry.previous is not None or lay.additive
            or lay.weight != 1.0 or lay.mask is not None):
        return None
    return entry


def update_all(characters: Sequence[Character], dt: float) -> list[list[FiredEvent]]:
    """Advance every character by dt seconds and pose it, as ``[c.update(dt) for c in
    characters]`` does, batching the characters that play alike (see the module
    docstring). Returns each character's events."""
    from bones.anim.slot_tracks import SlotState

    events = [c.mixer.update(dt) for c in characters]
    groups: dict[tuple[Any, ...], list[tuple[Character, float]]] = {}
    for c, fired in zip(characters, events, strict=True):
        c.events = fired
        entry = _plain_entry(c)
        if entry is None:
            pose = c.constrained(c.mixer.pose())
            c.posed(pose, fk(c.skeleton, pose))
            continue
        clip = entry.clip
        key = (id(c.skeleton), id(clip), entry.wrap, entry.reverse)
        groups.setdefault(key, []).append(
            (c, float(local_time(entry.time, clip.duration, entry.wrap, entry.reverse))))
    setups: dict[tuple[int, str], Any] = {}
    for members in groups.values():
        first = members[0][0]
        clip = _plain_entry(first).clip
        pose = clip.sample(np.array([t for _, t in members]), wrap="clamp")
        world = fk(first.skeleton, pose)
        for k, (c, _) in enumerate(members):
            state = None
            if c.layer is not None and not c.keys_slots():
                key = (id(c.layer), c.skin)
                state = setups.get(key)
                if state is None:
                    state = setups[key] = SlotState.setup(c.layer, c.skin)
            c.posed(pose, world[k], state, index=k)
    return events


class Placer:
    """Appends characters to a :class:`bones.render.slots.SlotFrame`, placing those that
    share one slot state (see :func:`update_all`) as one block."""

    def __init__(self) -> None:
        from bones.render.slots import SlotFrame

        #: The frame :meth:`gather` fills (its buffers kept from frame to frame).
        self.frame = SlotFrame()
        self._maps: dict[tuple[Any, ...], tuple[NDArray[np.int64], NDArray[np.float64],
                                                Any]] = {}

    def gather(self, characters: Iterable[Character], *, y_down: bool) -> SlotFrame:
        """:attr:`frame` emptied and filled with the characters, in order (the first drawn
        under the later ones), placed in screen pixels whose y runs down (pygame) or up
        (arcade, pyglet)."""
        self.frame.clear()
        self.add(self.frame, list(characters), y_down=y_down)
        return self.frame

    def _map(self, c: Character) -> tuple[NDArray[np.int64], NDArray[np.float64], Any]:
        """The layout's map from the bones' world matrices to the draw list's positions,
        as each vertex's K bones (N, K) and the homogeneous point (N, K, 3) each carries
        (vertex = sum over k of world[bone[k], :2, :] @ point[k]), and the draw list."""
        from bones.skin.slot_geometry import draw_list

        state = c.slot_state
        key = (id(c.layer), id(c.asset.skins), id(c.atlas), state.skin,
               tuple(state.attachments), state.order.tobytes(), state.colors.tobytes(),
               state.dark.tobytes())
        found = self._maps.get(key)
        if found is None:
            j = c.skeleton.n_bones
            world = np.zeros((j, 3, 3))
            world[:, 2, 2] = 1.0
            base = draw_list(c.layer, c.asset.skins, world, state, c.atlas)
            zero = base.positions[:, 0].astype(np.float64)
            # d x / d world[b, 0, col]: the point bone b carries, component col
            carried = np.empty((len(zero), j, 3))
            for b in range(j):
                for col in range(3):
                    world[b, 0, col] = 1.0
                    carried[:, b, col] = draw_list(c.layer, c.asset.skins, world, state,
                                                   c.atlas).positions[:, 0] - zero
                    world[b, 0, col] = 0.0
            used = np.abs(carried).max(axis=2) > 0                      # (N, J)
            k = max(int(used.sum(axis=1).max(initial=0)), 1)
            order = np.argsort(~used, axis=1, kind="stable")[:, :k]    # used bones first
            points = np.take_along_axis(carried, order[..., None], axis=1)
            if len(self._maps) >= MAPS_KEPT:
                self._maps.pop(next(iter(self._maps)))
            found = self._maps[key] = (order, points, base)
        return found

    def add(self, frame: SlotFrame, characters: Sequence[Character], *,
            y_down: bool = True) -> None:
        """Append the characters in order; runs of neighbours sharing a slot state with
        no deform offsets go as one block."""
        k, n = 0, len(characters)
        while k < n:
            c = characters[k]
            state = c.slot_state
            end = k + 1
            if c.layer is not None and state is not None and not state.deform:
                while end < n and characters[end].slot_state is state \
                        and characters[end].layer is c.layer:
                    end += 1
            if end - k < 2:
                c.add_to(frame, y_down=y_down)
            else:
                self._add_block(frame, characters[k:end], y_down)
            k = end

    def _add_block(self, frame: SlotFrame, block: Sequence[Character], y_down: bool) -> None:
        first = block[0]
        bones, points, base = self._map(first)
        world = np.stack([c.world[:, :2, :] for c in block])             # (C, J, 2, 3)
        place = placements(block, y_down=y_down)                          # (C, 2, 3)
        screen = place[:, None, :, :2] @ world                            # bones on screen
        screen[..., 2] += place[:, None, :, 2]
        positions = np.einsum("cnij,nj->cni", screen[:, bones[:, 0]], points[:, 0])
        for k in range(1, bones.shape[1]):
            positions += np.einsum("cnij,nj->cni", screen[:, bones[:, k]], points[:, k])
        frame.add_many(base, positions, first.atlas, folder=first.folder)


def placements(characters: Sequence[Character], *, y_down: bool) -> NDArray[np.float64]:
    """Each character's :meth:`Character.placement`, (C, 2, 3), in one go."""
    x, y, scale, fx, fy = np.array([(c.x, c.y, c.scale, c.flip_x, c.flip_y)
                                    for c in characters], dtype=np.float64).T
    out = np.zeros((len(characters), 2, 3))
    out[:, 0, 0] = np.where(fx > 0, -scale, scale)
    out[:, 1, 1] = np.where(fy > 0, -scale, scale) * (-1.0 if y_down else 1.0)
    out[:, 0, 2], out[:, 1, 2] = x, y
    return out
