"""`Sampler`: one clip prepared for sampling one character at one time, over and over (the
game loop's and the editor's case), with its buffers kept between calls."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from bones.anim.packed import kernels
from bones.pose.pose import Pose

if TYPE_CHECKING:
    from bones.anim.clip import Clip

#: Wrap mode names in the kernels' code order.
WRAP_CODES = ("clamp", "loop", "pingpong")


class Sampler:
    """A clip prepared for one character at one time: ``sampler.sample(t)`` is
    ``clip.sample(t)`` and ``sampler.world(t)`` is ``bones.fk(skeleton, clip.sample(t))``,
    each one kernel call into buffers the sampler keeps, with no argument checks and no
    allocation per call.

    The arrays returned (:attr:`pose`'s fields, :attr:`world_matrices`) are the sampler's
    own and are overwritten by the next call: copy them to keep them. A per-group segment
    cursor (as ozz-animation's sampling context) makes times that move forward find their
    key segment without a search; any time order gives the same result.

    wrap: ``clamp``, ``loop`` or ``pingpong`` (default: the clip's); reverse plays the clip
    backwards. t must be finite seconds (it is not checked: NaN gives a NaN pose).
    Rotation tracks interpolate as their Track says (slerp by default: the glTF rule, at the
    cost of nlerp, since each segment's arc is precomputed when the clip is packed).
    Building a sampler loads the Numba kernels (compiled once, then from Numba's cache).
    """

    __slots__ = ("_buf", "_cursor", "_duration", "_floats", "_ints", "_kernel", "_rest",
                 "_reverse", "_world", "_wrap", "clip", "pose", "world_matrices")

    def __init__(self, clip: Clip, *, wrap: str | None = None, reverse: bool = False) -> None:
        mode = clip.wrap if wrap is None else wrap
        if mode not in WRAP_CODES:
            raise ValueError(f"unknown wrap mode {mode!r}; known: {', '.join(WRAP_CODES)}")
        pk = clip.packed
        s = clip.skeleton
        self.clip = clip
        self._wrap = WRAP_CODES.index(mode)
        self._reverse = bool(reverse)
        self._duration = float(clip.duration)
        self._ints, self._floats = pk.ints, pk.floats
        self._cursor = pk.new_cursor()
        self._rest = pk.rest
        self._buf = pk.rest.copy()
        #: The sampled pose (unbatched), a view of the sampler's buffer.
        self.pose: Pose = pk.pose_view(self._buf, ())
        self._world = np.zeros((1, s.n_bones, s.dim + 1, s.dim + 1))
        #: The world matrices (J, D+1, D+1) of the last :meth:`world`.
        self.world_matrices: NDArray[np.float64] = self._world[0]
        self._kernel = kernels().sample_one

    @property
    def flat(self) -> NDArray[np.float64]:
        """The sampled pose as one flat row (F,) (layout of :mod:`bones.anim.packed`)."""
        return self._buf

    def sample(self, t: float) -> Pose:
        """The pose at play time t seconds (the sampler's :attr:`pose`, overwritten by the
        next call)."""
        self._kernel(t, self._wrap, self._reverse, self._duration, self._ints, self._floats,
                     self._cursor, self._rest, self._buf, self._world, False)
        return self.pose

    def sample_over(self, t: float, wrap: int, reverse: bool, base: NDArray[np.float64],
                    out: NDArray[np.float64]) -> NDArray[np.float64]:
        """The flat pose row (F,) at play time t into out (F,), with wrap given as an index of
        :data:`WRAP_CODES` (the mixer's per-entry wrap): the columns the clip keys sampled,
        the others base's (F,) (the pose below, for a mixer)."""
        self._kernel(t, wrap, reverse, self._duration, self._ints, self._floats, self._cursor,
                     base, out, self._world, False)
        return out

    def sample_into(self, t: float, pose: Pose) -> Pose:
        """The pose at play time t copied into `pose` (an unbatched Pose of the skeleton)."""
        p = self.sample(t)
        pose.translation[...] = p.translation
        pose.rotation[...] = p.rotation
        pose.scale[...] = p.scale
        pose.length[...] = p.length
        if p.given_shear is not None:
            pose.shear = p.given_shear
        return pose

    def world(self, t: float) -> NDArray[np.float64]:
        """World matrices (J, D+1, D+1) of the pose at play time t (:func:`bones.fk`'s rule:
        the pose package's kernel, called from the sampling kernel); :attr:`pose` holds the
        local pose. Both are overwritten by the next call."""
        self._kernel(t, self._wrap, self._reverse, self._duration, self._ints, self._floats,
                     self._cursor, self._rest, self._buf, self._world, True)
        return self.world_matrices
