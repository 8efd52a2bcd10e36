"""IK constraints: chains pulled toward targets on a sampled pose, after animation, before FK.

A frame runs ``pose = clip.sample(t)``, then :func:`apply_constraints` (each constraint in the
order given, each seeing the pose the ones before it left), then ``bones.fk``. What a clip
keys comes along in the sampled pose: a target bone's translation track moves the target, and
a mix read from a channel of a control bone (``mix_from=("LegIK", "x")``) keys the mix.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.blend import blend
from bones.anim.clip import Clip
from bones.ik.chain import Chain, IKResult, bone_id, prepared_chain
from bones.pose.fk import fk, heads
from bones.pose.pose import Pose
from bones.skeleton.skeleton import BoneKey, Skeleton

#: Channels a mix can be read from: pose field and component.
MIX_CHANNELS: dict[str, tuple[str, int]] = {"x": ("translation", 0), "y": ("translation", 1),
                                            "z": ("translation", 2), "length": ("length", 0)}


@dataclass(frozen=True)
class IKConstraint:
    """Pull the chain `root` .. `tip` toward a target, blended in by `mix`.

    target: a world point (D,) or (..., D); or target_bone: a bone whose world head is the
    target (one that does not hang from the chain; key its translation to animate it).
    method: ``dls``, ``fabrik``, ``ccd``, ``two_bone`` or ``aim`` (see
    :meth:`bones.ik.Chain.solve`); None (the default) takes the chain's
    :attr:`~bones.ik.Chain.default_method`.
    mix: 0..1, how much of the solved rotations replaces the animated ones (0 leaves the pose
    alone); mix_from: (bone, channel) to read the mix from the sampled pose instead, channel
    one of :data:`MIX_CHANNELS` (so a clip keys it), clipped to 0..1.
    bend (2D two-bone): the bend sign; pole / pole_bone (3D two-bone): the point, or bone
    head, the middle joint bends toward. options: further keywords of ``Chain.solve``
    (tolerance, max_iterations, softness, stretch, aim_axis, up, up_axis).
    """

    root: BoneKey
    tip: BoneKey
    target: ArrayLike | None = None
    target_bone: BoneKey | None = None
    method: str | None = None
    mix: float = 1.0
    mix_from: tuple[BoneKey, str] | None = None
    bend: float | None = None
    pole: ArrayLike | None = None
    pole_bone: BoneKey | None = None
    options: dict[str, Any] = field(default_factory=dict)
    name: str = ""

    def label(self) -> str:
        """The name errors give: `name`, else ``IK root -> tip``."""
        return self.name or f"IK {self.root!r} -> {self.tip!r}"


def _check(skeleton: Skeleton, c: IKConstraint, chain: Chain) -> None:
    where = c.label()
    if (c.target is None) == (c.target_bone is None):
        raise ValueError(f"{where}: give exactly one of target and target_bone")
    inside = set(skeleton.subtree(chain.ids[0]))
    for what, key in (("target_bone", c.target_bone), ("pole_bone", c.pole_bone)):
        if key is not None:
            b = bone_id(skeleton, key, f"{where}: {what}")
            if b in inside:
                raise ValueError(f"{where}: {what} {skeleton.names[b]!r} hangs from the chain, "
                                 "so it would move with it")
    if not (np.isfinite(c.mix) and 0.0 <= c.mix <= 1.0):
        raise ValueError(f"{where}: mix must be within [0, 1], got {c.mix}")
    if c.mix_from is not None:
        if isinstance(c.mix_from, str) or len(c.mix_from) != 2:
            raise ValueError(f"{where}: mix_from must be a (bone, channel) pair, got "
                             f"{c.mix_from!r}")
        bone_id(skeleton, c.mix_from[0], f"{where}: mix_from bone")
        if c.mix_from[1] not in MIX_CHANNELS:
            raise ValueError(f"{where}: mix_from channel {c.mix_from[1]!r} is not one of "
                             f"{', '.join(MIX_CHANNELS)}")


def _mix(skeleton: Skeleton, pose: Pose, c: IKConstraint) -> NDArray[np.float64] | float:
    if c.mix_from is None:
        return float(c.mix)
    b = skeleton.index(c.mix_from[0])
    name, comp = MIX_CHANNELS[c.mix_from[1]]
    if name == "translation":
        if comp >= skeleton.dim:
            raise ValueError(f"{c.label()}: channel {c.mix_from[1]!r} does not exist in 2D")
        values = pose.translation[..., b, comp]
    else:
        values = pose.length[..., b]
    return np.clip(values, 0.0, 1.0)


def apply_constraints(skeleton: Skeleton, pose: Pose, constraints: Sequence[IKConstraint]
                      ) -> tuple[Pose, list[IKResult]]:
    """Apply IK constraints to a pose (batch shape (...)) in the order given; returns the new
    pose and one :class:`IKResult` per constraint. Bone targets and poles are read from the
    pose as the constraints before left it. ValueError names the constraint that is wrong."""
    results = []
    for c in constraints:
        try:
            chain = prepared_chain(skeleton, c.root, c.tip)
        except ValueError as error:
            raise ValueError(f"{c.label()}: {error}") from None
        _check(skeleton, c, chain)
        world = None
        if c.target_bone is not None or c.pole_bone is not None:
            world = heads(fk(skeleton, pose))
        target = (world[..., skeleton.index(c.target_bone), :] if c.target_bone is not None
                  else c.target)
        options = dict(c.options)
        if c.pole_bone is not None:
            options["pole"] = world[..., skeleton.index(c.pole_bone), :]
        elif c.pole is not None:
            options["pole"] = c.pole
        if c.bend is not None:
            options["bend"] = c.bend
        mix = _mix(skeleton, pose, c)
        try:
            solved, result = chain.solve(pose, target, c.method, **options)
        except ValueError as error:
            raise ValueError(f"{c.label()}: {error}") from None
        pose = solved if np.all(np.asarray(mix) == 1.0) else blend(skeleton, pose, solved, mix)
        results.append(result)
    return pose, results


def sample_with_ik(clip: Clip, t: ArrayLike, constraints: Sequence[IKConstraint],
                   **sample_options: Any) -> tuple[Pose, list[IKResult]]:
    """``clip.sample(t, **sample_options)`` (t seconds, a float or an array (...)) followed by
    :func:`apply_constraints` on the clip's skeleton."""
    return apply_constraints(clip.skeleton, clip.sample(t, **sample_options), constraints)
