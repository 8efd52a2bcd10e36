"""Undo and redo: every edit is a command holding the document state before and after it.

A state is an immutable :class:`Snapshot` (skeleton, working pose, keyframes), so undoing a
command puts back exactly the arrays that were there before, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

Keys = dict[str, np.ndarray]


def _frozen_copy(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=np.float64, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Snapshot:
    """One document state: the skeleton, the working pose (unbatched, its shear (J, 2)
    radians included) and the keyframes.

    keys maps a bone name to a (K, 3) array of rows (time in ms, angle in radians, length),
    in time order, as :class:`bones.io.tutorial.text.TutorialSkeleton` holds them. Arrays are
    private read-only copies.
    """

    skeleton: Skeleton
    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    length: np.ndarray
    keys: tuple[tuple[str, np.ndarray], ...]
    shear: np.ndarray

    @staticmethod
    def of(skeleton: Skeleton, pose: Pose, keys: Keys) -> Snapshot:
        """The state of `skeleton`, an unbatched `pose` and `keys` (bone name -> (K, 3)),
        as read-only copies; ValueError for a batched pose."""
        if pose.shape != ():
            raise ValueError(f"the editor holds an unbatched pose, got batch shape {pose.shape}")
        return Snapshot(skeleton, _frozen_copy(pose.translation), _frozen_copy(pose.rotation),
                        _frozen_copy(pose.scale), _frozen_copy(pose.length),
                        tuple((name, _frozen_copy(k)) for name, k in sorted(keys.items())),
                        _frozen_copy(pose.shear))

    def evolve(self, skeleton: Skeleton | None = None, pose: Pose | None = None,
               keys: Keys | None = None) -> Snapshot:
        """This state with the parts given replaced (as read-only copies); the parts not
        given are shared with this state, not copied."""
        new = Snapshot.of(self.skeleton if skeleton is None else skeleton,
                          self.pose() if pose is None else pose, {} if keys is None else keys)
        return new if keys is not None else replace(new, keys=self.keys)

    def pose(self) -> Pose:
        """A fresh, writable Pose of this state."""
        return Pose(self.translation, self.rotation, self.scale, self.length,
                    self.shear if self.shear.any() else None)

    def key_dict(self) -> Keys:
        """Fresh, writable copies of the keyframes."""
        return {name: np.array(k) for name, k in self.keys}

    def same_as(self, other: Snapshot) -> bool:
        """Whether two states hold exactly the same values."""
        if self is other:
            return True
        return (self.skeleton == other.skeleton
                and all(np.array_equal(getattr(self, f), getattr(other, f))
                        for f in ("translation", "rotation", "scale", "length", "shear"))
                and (self.keys is other.keys
                     or (len(self.keys) == len(other.keys)
                         and all(a[0] == b[0] and np.array_equal(a[1], b[1])
                                 for a, b in zip(self.keys, other.keys, strict=True)))))


@dataclass(frozen=True)
class Command:
    """One undoable edit: its label for the status line and the states around it."""

    label: str
    before: Snapshot
    after: Snapshot


class History:
    """Undo and redo stacks of commands, at most `limit` deep."""

    def __init__(self, limit: int = 1000) -> None:
        self.limit = limit
        self._done: list[Command] = []
        self._undone: list[Command] = []

    def push(self, command: Command) -> None:
        """Record a command just applied; it clears the redo stack."""
        self._done.append(command)
        del self._done[: max(0, len(self._done) - self.limit)]
        self._undone.clear()

    def undo(self) -> Command | None:
        """The command to revert (its `before` is the state to restore), or None."""
        if not self._done:
            return None
        command = self._done.pop()
        self._undone.append(command)
        return command

    def redo(self) -> Command | None:
        """The command to apply again (its `after` is the state to restore), or None."""
        if not self._undone:
            return None
        command = self._undone.pop()
        self._done.append(command)
        return command

    @property
    def can_undo(self) -> bool:
        return bool(self._done)

    @property
    def can_redo(self) -> bool:
        return bool(self._undone)
