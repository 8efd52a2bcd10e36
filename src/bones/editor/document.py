"""The editor's document: what is being edited, what is selected, and its undo history.

Every change to the skeleton, the working pose or the keyframes goes through
:meth:`Document.apply` (or a gesture, which records one command for a whole mouse drag), so
each can be undone and redone exactly. Selection, the file path and the timeline are not
part of the undoable state.

Playback reads the keys through a :class:`bones.editor.keys.Playback` (their clip, built once)
that the document keeps until the keys or the skeleton change: :attr:`Document.keys_revision`
counts those changes, so a frame of playback samples the clip and builds nothing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bones.editor import keys as keyops
from bones.editor.history import Command, History, Keys, Snapshot
from bones.editor.timeline import Timeline
from bones.pose import edit
from bones.pose.fk import fk, heads
from bones.pose.pose import Pose
from bones.skeleton.skeleton import SPINE_INHERIT, Skeleton


class Document:
    """A 2D skeleton being edited.

    - state: the current :class:`Snapshot` (skeleton, working pose, keyframes);
    - selected: the selected bone's id (the first bone in tree order to begin with);
    - path: the file it came from / is saved to (None for the built-in human), format: the
      format name it is saved in ("tutorial" or "native");
    - dirty: whether the state differs from what was last opened or saved;
    - timeline: the playback clock over the keyframes;
    - skins: :class:`bones.Skin` meshes bound to the skeleton, drawn over the bones;
    - warnings: what the reader warned about when the file was opened;
    - keys_revision: a count that goes up whenever the keyframes or the skeleton change
      (an edit, an undo, a redo), and only then.
    """

    def __init__(self, skeleton: Skeleton, pose: Pose | None = None, keys: Keys | None = None,
                 path: str | Path | None = None, format: str = "tutorial",
                 skins: list[Any] | None = None) -> None:
        if skeleton.dim != 2:
            raise ValueError(f"the editor edits 2D skeletons; this one is {skeleton.dim}D")
        if not len(skeleton):
            raise ValueError("the skeleton has no bones to edit")
        keys = dict(keys or {})
        keyops.check_keys(skeleton, keys)
        self.keys_revision = 0
        self._playback: tuple[int, keyops.Playback] | None = None
        self.state = Snapshot.of(skeleton, skeleton.rest_pose() if pose is None else pose, keys)
        self._saved = self.state
        self.history = History()
        self.path = None if path is None else Path(path)
        self.format = format
        self.selected = skeleton.tree_order[0]
        self.timeline = Timeline()
        self.skins = list(skins or [])
        self.warnings: list[str] = []
        #: The file's physics settings (:class:`bones.physics.settings.PhysicsSettings`),
        #: kept for saving and for the physics toggle's colliders; None when it has none.
        self.physics_settings = None
        #: The file's morph target weight tracks (:class:`bones.WeightsTrack`), played with
        #: the keyframes and saved with them; the editor does not edit them.
        self.morph_tracks: tuple[Any, ...] = ()
        #: The file's slot layer, texture atlas and IK constraints (see :class:`bones.Asset`),
        #: kept as read for saving; the editor does not edit them.
        self.slots: Any = None
        self.atlas: Any = None
        self.constraints: list[Any] = []
        self._gesture: tuple[str, Snapshot] | None = None

    # ----------------------------------------------------------------- reading
    @property
    def state(self) -> Snapshot:
        """The current state (skeleton, working pose, keyframes)."""
        return self._state

    @state.setter
    def state(self, new: Snapshot) -> None:
        old = getattr(self, "_state", None)
        if old is None or new.keys is not old.keys or new.skeleton is not old.skeleton:
            self.keys_revision += 1
        self._state = new

    @property
    def skeleton(self) -> Skeleton:
        return self.state.skeleton

    @property
    def pose(self) -> Pose:
        """A fresh copy of the working pose."""
        return self.state.pose()

    @property
    def keys(self) -> Keys:
        """Fresh copies of the keyframes: bone name -> (K, 3) rows (ms, angle, length)."""
        return self.state.key_dict()

    @property
    def key_view(self) -> Mapping[str, np.ndarray]:
        """The keyframes without copying them: bone name -> read-only (K, 3) rows."""
        return dict(self.state.keys)

    def playback(self) -> keyops.Playback:
        """The keyframes ready to play; built again only after the keys or the skeleton
        changed (see :attr:`keys_revision`)."""
        if self._playback is None or self._playback[0] != self.keys_revision:
            self._playback = (self.keys_revision,
                              keyops.Playback.of(self.skeleton, self.key_view,
                                                 self.morph_tracks))
        return self._playback[1]

    @property
    def selected_name(self) -> str:
        return self.skeleton.names[self.selected]

    @property
    def dirty(self) -> bool:
        return not self.state.same_as(self._saved)

    @property
    def duration(self) -> float:
        """Seconds from 0 to the last key of any bone."""
        return self.playback().duration_ms / 1000.0

    def world(self) -> np.ndarray:
        """World matrices of the working pose, (J, 3, 3)."""
        return fk(self.skeleton, self.state.pose())

    def mark_saved(self, path: Path | None = None, format: str | None = None) -> None:
        """Record that the current state is what the file now holds."""
        self._saved = self.state
        if path is not None:
            self.path = Path(path)
        if format is not None:
            self.format = format

    # ----------------------------------------------------------------- commands
    def apply(self, label: str, *, skeleton: Skeleton | None = None, pose: Pose | None = None,
              keys: Keys | None = None) -> bool:
        """Replace parts of the state as one undoable command; False (nothing recorded) when
        nothing changes."""
        new = self._next(skeleton, pose, keys)
        if new.same_as(self.state):
            return False
        if self._gesture is None:
            self.history.push(Command(label, self.state, new))
        self.state = new
        return True

    def _next(self, skeleton: Skeleton | None, pose: Pose | None, keys: Keys | None
              ) -> Snapshot:
        if skeleton is not None or keys is not None:
            keyops.check_keys(self.skeleton if skeleton is None else skeleton,
                              self.key_view if keys is None else keys)
        return self.state.evolve(skeleton, pose, keys)

    def begin_gesture(self, label: str) -> None:
        """Start a drag: the changes until :meth:`end_gesture` are recorded as one command."""
        self.end_gesture()
        self._gesture = (label, self.state)

    def end_gesture(self) -> None:
        """Finish a drag, recording it as one command if it changed anything."""
        if self._gesture is None:
            return
        label, before = self._gesture
        self._gesture = None
        if not before.same_as(self.state):
            self.history.push(Command(label, before, self.state))

    def undo(self) -> str | None:
        """Revert the last command exactly; its label, or None when there is nothing."""
        self.end_gesture()
        command = self.history.undo()
        if command is None:
            return None
        self.state = command.before
        return command.label

    def redo(self) -> str | None:
        """Apply the last undone command again; its label, or None."""
        self.end_gesture()
        command = self.history.redo()
        if command is None:
            return None
        self.state = command.after
        return command.label

    # ----------------------------------------------------------------- selection
    def select(self, bone: int | str) -> None:
        """Select a bone by name or id (KeyError for an unknown one)."""
        self.selected = self.skeleton.index(bone)

    def select_step(self, step: int) -> None:
        """Select the next (step 1) or previous (-1) bone in tree order, wrapping around."""
        order = self.skeleton.tree_order
        self.selected = order[(order.index(self.selected) + step) % len(order)]

    # ----------------------------------------------------------------- posing
    def move_puppet(self, point: tuple[float, float]) -> bool:
        """Move the first root, and so the puppet, so its head lands on `point`."""
        return self.apply("move puppet", pose=edit.move_to(self.skeleton, self.pose, point))

    def rotate_selected(self, delta: float) -> bool:
        """Turn the selected bone by `delta` radians (counter-clockwise), within its limits."""
        return self.apply("rotate", pose=edit.rotate(self.skeleton, self.pose, self.selected,
                                                     delta))

    def set_angle(self, angle: float) -> bool:
        """Set the selected bone's local angle (radians), clamped into its limits."""
        return self.apply("rotate", pose=edit.set_angle(self.skeleton, self.pose,
                                                        self.selected, angle))

    def swept_angle(self, start: tuple[float, float], end: tuple[float, float]) -> float:
        """The angle in radians (in (-pi, pi], counter-clockwise positive) that the line from
        the selected bone's head sweeps going from world point `start` to `end`: how far a
        mouse drag from `start` to `end` turns the bone."""
        head = heads(self.world())[self.selected]
        a, b = np.asarray(start) - head, np.asarray(end) - head
        if not np.any(a) or not np.any(b):
            return 0.0
        return math.remainder(math.atan2(b[1], b[0]) - math.atan2(a[1], a[0]), math.tau)

    def change_length(self, delta: float) -> bool:
        """Lengthen the selected bone by `delta` (never below 0)."""
        current = float(self.state.length[self.selected])
        return self.apply("length", pose=edit.set_length(self.skeleton, self.pose,
                                                         self.selected,
                                                         max(0.0, current + delta)))

    def set_pose(self, pose: Pose, label: str) -> bool:
        """Replace the working pose (an IK solve, say), angles clamped into their limits."""
        return self.apply(label, pose=edit.clamp_angles(self.skeleton, pose))

    def change_shear(self, axis: int, delta: float) -> bool:
        """Add `delta` radians to the selected bone's shear_x (axis 0) or shear_y (axis 1)."""
        if axis not in (0, 1):
            raise ValueError(f"shear axis must be 0 (x) or 1 (y), got {axis}")
        pose = self.pose
        shear = pose.shear.copy()
        shear[self.selected, axis] += delta
        return self.apply("shear", pose=pose.replace(shear=shear))

    # ----------------------------------------------------------------- inherit
    def set_inherit(self, bits: int) -> bool:
        """Set the selected bone's inherit bits (0..15, see :data:`bones.INHERIT_ALL`)."""
        inherit = self.skeleton.inherit.copy()
        inherit[self.selected] = bits
        return self.apply("inherit", skeleton=self.skeleton.replace(inherit=inherit))

    def cycle_inherit(self) -> bool:
        """Give the selected bone the next of Spine's inherit modes (normal, onlyTranslation,
        noRotationOrReflection, noScale, noScaleOrReflection, then normal again)."""
        modes = list(SPINE_INHERIT.values())
        now = int(self.skeleton.inherit[self.selected])
        return self.set_inherit(modes[(modes.index(now) + 1) % len(modes)]
                                if now in modes else modes[0])

    def toggle_inherit_bit(self, bit: int) -> bool:
        """Flip one inherit bit (1, 2, 4 or 8) of the selected bone."""
        if bit not in (1, 2, 4, 8):
            raise ValueError(f"an inherit bit is 1, 2, 4 or 8, got {bit}")
        return self.set_inherit(int(self.skeleton.inherit[self.selected]) ^ bit)

    # ----------------------------------------------------------------- limits
    def set_limits(self, low: float, high: float) -> bool:
        """Set the selected bone's angle limits (radians; ±inf for none), clamping its angle."""
        b = self.selected
        if not low <= high:
            raise ValueError(f"bone {self.selected_name!r}: limits need min <= max, got "
                             f"[{low}, {high}]")
        lo = self.skeleton.min_angle.copy()
        hi = self.skeleton.max_angle.copy()
        lo[b], hi[b] = low, high
        skeleton = self.skeleton.replace(min_angle=lo, max_angle=hi)
        return self.apply("limits", skeleton=skeleton,
                          pose=edit.clamp_angles(skeleton, self.pose))

    def limit_here(self, which: str) -> bool:
        """Set the selected bone's "min" or "max" limit to its current angle (the other limit
        moves with it where they would cross)."""
        b = self.selected
        angle = float(self.state.rotation[b])
        lo, hi = float(self.skeleton.min_angle[b]), float(self.skeleton.max_angle[b])
        if which == "min":
            return self.set_limits(angle, max(hi, angle))
        if which == "max":
            return self.set_limits(min(lo, angle), angle)
        raise ValueError(f"which must be 'min' or 'max', got {which!r}")

    def clear_limits(self) -> bool:
        return self.set_limits(-math.inf, math.inf)

    # ----------------------------------------------------------------- keyframes
    def _bones(self, all_bones: bool) -> list[str]:
        return list(self.skeleton.names) if all_bones else [self.selected_name]

    def insert_key(self, all_bones: bool = False) -> bool:
        """Key the selected bone (or every bone) at the current time with its angle and
        length."""
        t = self.timeline.time_ms
        k = self.keys
        for name in self._bones(all_bones):
            b = self.skeleton.index(name)
            k = keyops.insert_key(k, name, t, float(self.state.rotation[b]),
                                  float(self.state.length[b]))
        return self.apply("insert key" + (" (all bones)" if all_bones else ""), keys=k)

    def delete_key(self, all_bones: bool = False) -> bool:
        """Delete the key at the current time of the selected bone (or every bone)."""
        t = self.timeline.time_ms
        k = self.keys
        for name in self._bones(all_bones):
            k = keyops.delete_key(k, name, t)
        return self.apply("delete key" + (" (all bones)" if all_bones else ""), keys=k)

    def move_key(self, delta_ms: int, all_bones: bool = False) -> bool:
        """Move the key at the current time of the selected bone (or of every bone that has
        one there) by `delta_ms`; the time follows it. ValueError where it cannot move."""
        t = self.timeline.time_ms
        k = self.keys
        names = [n for n in self._bones(all_bones) if keyops.has_key(k, n, t)]
        if not names:
            raise ValueError(f"no key at {t} ms to move")
        for name in names:
            k = keyops.move_key(k, name, t, t + delta_ms)
        changed = self.apply("move key", keys=k)
        self.timeline.scrub((t + delta_ms) / 1000.0, self.duration)
        return changed

    def show_time(self) -> None:
        """Pose the keyed bones as the keyframes say at the timeline's time. This follows the
        clock and is not recorded as an edit; playing a document with no unsaved changes
        leaves it without unsaved changes."""
        if not self.state.keys:
            return
        clean = not self.dirty
        pose = self.playback().pose_at(self.pose, self.timeline.time * 1000.0)
        self.state = self.state.evolve(pose=pose)
        if clean:
            self._saved = self.state

    def tick(self, dt: float) -> None:
        """Advance playback by `dt` wall-clock seconds and pose the puppet there."""
        if self.timeline.playing:
            self.timeline.advance(dt, self.duration)
            self.show_time()

    def onion_poses(self) -> list[Pose]:
        """Poses at the keys just before and just after the current time (onion skins)."""
        playback = self.playback()
        times = playback.times
        now = self.timeline.time * 1000.0
        before, after = times[times < now - 0.5], times[times > now + 0.5]
        chosen = ([before[-1]] if before.size else []) + ([after[0]] if after.size else [])
        return [playback.pose_at(self.pose, t) for t in chosen]
