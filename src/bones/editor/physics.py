"""The editor's physics toggle: a wall the user drags, bones that stop at it, touches shown.

:class:`EditorPhysics` keeps a :class:`bones.physics.Contacts` of every bone with a length
against one wall (a vertical half-plane, solid to the right of ``wall_x``), plus the colliders
of the file's own physics settings (a bones file's ``extras.physics``). The controller shows
``apply(pose)`` instead of the pose while physics is on: any bone that would cross the wall
bends the chain above it to rest on it, as a kick stops at a wall; ``touches`` are the
points where capsules meet a collider.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

#: How close a capsule counts as touching: this fraction of the skeleton's summed bone lengths.
TOUCH = 1e-6


class EditorPhysics:
    """Contacts of `skeleton`'s bones with a wall at `wall_x` and the `colliders` given.

    enabled: whether the controller applies it; touches (K, 2): where capsules met a collider
    in the last :meth:`apply`.
    """

    def __init__(self, skeleton: Skeleton, wall_x: float, colliders: Sequence[Any] = ()
                 ) -> None:
        from bones.physics.contacts import Contacts

        self.skeleton = skeleton
        self.extra = tuple(colliders)
        self.wall_x = float(wall_x)
        self.enabled = False
        self.touches: NDArray[np.float64] = np.zeros((0, 2))
        self.contacts = Contacts(skeleton, self._colliders())

    def _colliders(self) -> list[Any]:
        from bones.physics.colliders import Plane

        return [Plane((self.wall_x, 0.0), (-1.0, 0.0), name="wall"), *self.extra]

    def move_wall(self, x: float) -> None:
        """Put the wall's face at world x."""
        if not np.isfinite(x):
            raise ValueError(f"the wall needs a finite x, got {x}")
        self.wall_x = float(x)
        self.contacts.set_colliders(self._colliders())

    def apply(self, pose: Pose) -> Pose:
        """`pose` with every bone kept out of the colliders; :attr:`touches` updated."""
        out = self.contacts.apply(pose)
        state = self.contacts.query(out)
        touching = state.distance <= TOUCH * max(1.0, float(self.skeleton.rest_length.sum()))
        self.touches = np.asarray(state.point[touching])[:, :2]
        return out
