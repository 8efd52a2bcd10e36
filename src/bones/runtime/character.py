"""`Character`: one animated 2D character in the game's loop.

Each frame::

    events = hero.update(dt)          # advance clips, IK, FK, slots; the events crossed
    renderer.draw([hero, ...])        # a back-end of bones.runtime draws the characters

A character holds a :class:`bones.Mixer` (``hero.play("walk")``, ``hero.queue``,
``hero.crossfade``, layers through ``hero.mixer``), the asset's IK constraints applied after
the clips, its skin and attachment choices, and where it stands in the game's screen space:
``x``, ``y`` in pixels, ``scale`` pixels per skeleton unit and ``flip_x`` / ``flip_y``
(mirror it to face the other way). What it draws is its slots' draw list
(:func:`bones.skin.slot_geometry.draw_list`); a character without slots (a tutorial
skeleton, a glTF 2D skin) draws its skins' triangles, or its bones where it has no skin.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from bones.anim.mixer import FiredEvent, Mixer
from bones.pose.fk import fk, heads, tails

if TYPE_CHECKING:
    from bones.anim.mixer import Entry
    from bones.io.asset import Asset
    from bones.pose.pose import Pose
    from bones.render.slots import SlotFrame

#: Colours of a bone drawn without slots or skins: red at its head, green at its tail
#: (the tutorial's), and of a skin without vertex colours.
BONE_HEAD_COLOR = (1.0, 0.0, 0.0, 1.0)
BONE_TAIL_COLOR = (0.0, 1.0, 0.0, 1.0)
SKIN_COLOR = (0.8, 0.8, 0.8, 1.0)


class Character:
    """An asset playing in a game: clips through a mixer, IK, slots and a place on screen.

    asset: a 2D :class:`bones.Asset` (from :func:`bones.load`); skin: the slot skin to wear
    (None: the default skin). x, y: the character's origin in the game's screen pixels;
    scale: pixels per skeleton unit; flip_x / flip_y: mirror it left-right / up-down.
    """

    def __init__(self, asset: Asset, skin: str | None = None, *, x: float = 0.0,
                 y: float = 0.0, scale: float = 1.0, flip_x: bool = False,
                 flip_y: bool = False) -> None:
        if asset.skeleton.dim != 2:
            raise ValueError(f"{asset.source or 'asset'}: a runtime character is 2D; this "
                             f"skeleton is {asset.skeleton.dim}D")
        self.asset = asset
        self.skeleton = asset.skeleton
        self.mixer = Mixer(asset.skeleton, asset.clips)
        self.layer = getattr(asset, "slots", None)
        self.atlas = getattr(asset, "atlas", None)
        self.constraints = list(getattr(asset, "constraints", None) or ())
        #: Folder that relative atlas page paths are read from (the asset's).
        self.folder = None if asset.source is None else str(Path(asset.source).parent)
        self.x, self.y, self.scale = float(x), float(y), float(scale)
        self.flip_x, self.flip_y = bool(flip_x), bool(flip_y)
        self.skin = "default"
        self._overrides: dict[int, str | None] = {}
        self._keyed: list[str | None] | None = None
        self.events: list[FiredEvent] = []
        rest = asset.skeleton.rest_pose()
        self._pose: tuple[Pose, int | None] = (rest, None)
        self.world: NDArray[np.float64] = fk(self.skeleton, rest)
        self.slot_state: Any = None
        self._draw_list: Any = None
        if skin is not None:
            self.set_skin(skin)
        self._sample_slots()

    # ---------------------------------------------------------------- clips
    def play(self, clip: str, layer: int = 0, **options: Any) -> Entry:
        """Play a clip now (see :meth:`bones.Mixer.play`: mix, loop, wrap, speed, ...)."""
        return self.mixer.play(clip, layer, **options)

    def queue(self, clip: str, layer: int = 0, **options: Any) -> Entry:
        """Play a clip after what plays on the layer (see :meth:`bones.Mixer.queue`)."""
        return self.mixer.queue(clip, layer, **options)

    def crossfade(self, clip: str, duration: float, layer: int = 0, **options: Any) -> Entry:
        """Fade from what plays on the layer to `clip` over `duration` seconds."""
        return self.mixer.play(clip, layer, mix=duration, **options)

    def stop(self, layer: int = 0, mix: float = 0.0) -> None:
        """Fade the layer out to those below over `mix` seconds."""
        self.mixer.stop(layer, mix)

    @property
    def listeners(self) -> list[Callable[[FiredEvent], None]]:
        """Callables given each event as :meth:`update` crosses it."""
        return self.mixer.listeners

    # ---------------------------------------------------------------- frame
    def update(self, dt: float) -> list[FiredEvent]:
        """Advance the clips by dt seconds, then pose the character: sample and mix, apply
        the asset's IK constraints, FK, the slots' attachments, colours and draw order.
        Returns the events crossed (also kept in :attr:`events`)."""
        self.events = self.mixer.update(dt)
        pose = self.constrained(self.mixer.pose())
        self.posed(pose, fk(self.skeleton, pose))
        return self.events

    def constrained(self, pose: Pose) -> Pose:
        """The pose with the IK constraints applied in order. A constraint the solver
        refuses for this skeleton is dropped with a warning naming it and why (a game loop
        goes on without it)."""
        from bones.ik.constraint import apply_constraints

        for c in list(self.constraints):
            try:
                pose, _ = apply_constraints(self.skeleton, pose, [c])
            except ValueError as e:
                self.constraints.remove(c)
                warnings.warn(f"{self.asset.source or 'asset'}: IK constraint {c.label()} "
                              f"is not applied: {e}", stacklevel=3)
        return pose

    def posed(self, pose: Pose, world: NDArray[np.float64], slot_state: Any = None, *,
              index: int | None = None) -> None:
        """Take a pose computed outside :meth:`update` (as :func:`bones.runtime.update_all`
        does for many characters at once): the pose (with `index`, a batch of poses this
        character's is ``pose[index]`` of, taken out when first read), its world matrices
        (J, 3, 3), and the slots' state where it is known (None: sampled from the mixer
        now)."""
        self._pose = (pose, index)
        self.world = world
        self._sample_slots(slot_state)

    @property
    def pose(self) -> Pose:
        """The local pose shown now (after the clips and IK)."""
        pose, index = self._pose
        if index is not None:
            pose = pose[index]
            self._pose = (pose, None)
        return pose

    def keys_slots(self) -> bool:
        """Whether a clip playing or fading now keys slots (attachments, colours, draw
        order or deform), or an attachment was set by hand: else the slots show their
        setup state."""
        if self._overrides:
            return True
        for lay in self.mixer.layers.values():
            entry = lay.current
            while entry is not None:
                clip = entry.clip
                if clip is not None and (clip.slot_tracks or clip.draw_order is not None
                                         or clip.deform_tracks):
                    return True
                entry = entry.previous
        return False

    def _sample_slots(self, state: Any = None) -> None:
        self._draw_list = None
        if self.layer is None:
            return
        if state is not None:
            self.slot_state, self._keyed = state, list(state.attachments)
            return
        state = self.mixer.slots(self.layer, skin=self.skin)
        keyed = list(state.attachments)
        if self._overrides:
            last = self._keyed
            for slot, name in list(self._overrides.items()):
                if last is not None and keyed[slot] != last[slot]:
                    del self._overrides[slot]       # a clip keyed another attachment
                else:
                    state.attachments[slot] = name
        self._keyed = keyed
        self.slot_state = state

    # ---------------------------------------------------------------- slots
    def _slot(self, slot: int | str) -> int:
        if self.layer is None:
            raise ValueError(f"{self.asset.source or 'asset'} has no slots")
        if isinstance(slot, str):
            names = [s.name for s in self.layer.slots]
            if slot not in names:
                raise ValueError(f"no slot named {slot!r}; slots: {', '.join(names)}")
            return names.index(slot)
        if not 0 <= int(slot) < len(self.layer.slots):
            raise ValueError(f"slot {slot} out of range: {len(self.layer.slots)} slots")
        return int(slot)

    @property
    def skins(self) -> list[str]:
        """The names of the slot skins this character can wear."""
        return [] if self.layer is None else list(self.layer.skins)

    def set_skin(self, name: str) -> None:
        """Wear the slot skin `name`: its attachments replace the default skin's where it
        has them."""
        if name not in self.skins:
            raise ValueError(f"no skin named {name!r}; skins: {', '.join(self.skins) or 'none'}")
        self.skin = name
        self._sample_slots()

    def set_attachment(self, slot: int | str, name: str | None) -> None:
        """Show attachment `name` (None: nothing) in a slot (index or name), until a clip
        keys another attachment there or :meth:`clear_attachment`."""
        s = self._slot(slot)
        if name is not None and self.layer.attachment(s, name, self.skin) is None:
            raise ValueError(f"slot {self.layer.slots[s].name!r} has no attachment {name!r} "
                             f"in skin {self.skin!r} or the default skin")
        self._overrides[s] = name
        if self.slot_state is not None:
            self.slot_state.attachments[s] = name
        self._draw_list = None

    def clear_attachment(self, slot: int | str) -> None:
        """Give a slot back to its clips (or setup attachment)."""
        self._overrides.pop(self._slot(slot), None)
        self._sample_slots()

    @property
    def draw_list(self) -> Any:
        """The slots' :class:`bones.skin.slot_geometry.DrawList` now, in skeleton units (made
        on first use after each update); None for a character without slots."""
        if self.layer is None:
            return None
        if self._draw_list is None:
            from bones.skin.slot_geometry import draw_list

            self._draw_list = draw_list(self.layer, self.asset.skins, self.world,
                                        self.slot_state, self.atlas)
        return self._draw_list

    # ---------------------------------------------------------------- screen
    def placement(self, *, y_down: bool = True) -> NDArray[np.float64]:
        """The 2×3 map from skeleton units (+y up) to the game's screen pixels: scaled,
        flipped, put at (x, y); y_down for a screen whose y grows downwards (pygame)."""
        from bones.runtime.crowd import placements

        return placements([self], y_down=y_down)[0]

    def add_to(self, frame: SlotFrame, *, y_down: bool = True) -> None:
        """Append what the character draws now to a frame's geometry."""
        place = self.placement(y_down=y_down)
        if self.layer is not None:
            frame.add(self.draw_list, self.atlas, place, folder=self.folder)
            return
        positions, colors, triangles = self.triangles()
        frame.add_triangles(positions @ place[:, :2].T + place[:, 2], colors, triangles)

    def triangles(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
        """What a character without slots draws, in skeleton units: its skins' triangles
        deformed by the pose (vertex colours, else grey), or, without skins, each bone as a
        thin wedge from red at its head to green at its tail. Returns positions (V, 2),
        colours (V, 4) and triangles (T, 3)."""
        meshes = [s for s in self.asset.skins if getattr(s, "triangles", None) is not None
                  and len(s.triangles)]
        if meshes:
            return _skin_triangles(meshes, self.world)
        return bone_wedges(self.world, self.pose.length)


def _skin_triangles(skins: list[Any], world: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    pos, col, tri, base = [], [], [], 0
    for skin in skins:
        p = np.asarray(skin.deform(world))[:, :2]
        c = np.empty((len(p), 4))
        if skin.colors is not None:
            c[:, :skin.colors.shape[1]] = skin.colors
            if skin.colors.shape[1] == 3:
                c[:, 3] = 1.0
        else:
            c[:] = SKIN_COLOR
        pos.append(p)
        col.append(c)
        tri.append(np.asarray(skin.triangles, dtype=np.int64) + base)
        base += len(p)
    return np.concatenate(pos), np.concatenate(col), np.concatenate(tri)


def bone_wedges(world: NDArray[np.float64], length: NDArray[np.float64], width: float = 0.12
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Each bone of length > 0 as a wedge: from its head, widening to `width` × its length
    across at a fifth of the way, to a point at its tail. world (J, 3, 3), length (J,).
    Returns positions (4B, 2), colours (4B, 4) (red at heads, green at tails) and
    triangles (2B, 3) for the B bones drawn."""
    h, t = heads(world), tails(world, length)
    keep = np.asarray(length) > 0
    h, t = h[keep], t[keep]
    along = t - h
    across = np.stack([-along[:, 1], along[:, 0]], axis=1) * (width / 2.0)
    waist = h + 0.2 * along
    pos = np.stack([h, waist - across, t, waist + across], axis=1).reshape(-1, 2)
    colors = np.empty((len(h), 4, 4))
    colors[:, 0] = BONE_HEAD_COLOR
    colors[:, 2] = BONE_TAIL_COLOR
    colors[:, 1] = colors[:, 3] = 0.8 * np.asarray(BONE_HEAD_COLOR) + 0.2 * np.asarray(
        BONE_TAIL_COLOR)
    first = np.arange(len(h))[:, None] * 4
    tri = (first + np.array([0, 1, 2, 0, 2, 3])).reshape(-1, 3)
    return pos, colors.reshape(-1, 4), tri
