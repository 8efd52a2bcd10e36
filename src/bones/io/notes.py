"""Notes the writers return on what a target format cannot hold, shared between them.

Each function takes the target format's name as the note should spell it ("BVH", "glTF",
"the tutorial's format") and returns a list of notes (empty where nothing is lost), each
naming the clip, bones or tracks concerned.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from bones.anim import Clip, Track
from bones.skeleton.skeleton import LIMIT_BALL, LIMIT_HINGE, Skeleton

if TYPE_CHECKING:
    from bones.io.asset import Asset

#: Notes list at most this many names, then how many more.
NAMES_IN_NOTES = 12
#: A clip ends where the written keys end when its duration is within this (seconds,
#: relative to the larger of 1 s and the duration) of the last written time.
DURATION_TOLERANCE = 1e-9


def listed(names: Sequence[str]) -> str:
    """`names` joined by commas, at most :data:`NAMES_IN_NOTES` of them, then how many more."""
    shown = ", ".join(names[:NAMES_IN_NOTES])
    more = len(names) - NAMES_IN_NOTES
    return shown + (f" and {more} more" if more > 0 else "")


def bone_names(skeleton: Skeleton, mask: NDArray[np.bool_]) -> str:
    """The names of the bones in `mask` (J,), as :func:`listed` gives them."""
    return listed([skeleton.names[j] for j in np.flatnonzero(mask)])


def _bone_of(clip: Clip, track: Track) -> str:
    return clip.skeleton.names[clip.skeleton.index(track.bone)]


def _track_names(clip: Clip, tracks: Sequence[Track]) -> str:
    """Tracks as "bone channel", as :func:`listed` gives them."""
    return listed([f"{_bone_of(clip, t)} {t.channel}" for t in tracks])


def clip_notes(format_name: str, clip: Clip) -> list[str]:
    """What a format without clip events and wrap modes loses of a clip."""
    notes = []
    if clip.events:
        notes.append(f"{format_name} has no clip events: {len(clip.events)} event(s) of clip "
                     f"{clip.name!r} dropped")
    if clip.wrap != "clamp":
        notes.append(f"{format_name} has no wrap modes: clip {clip.name!r} plays "
                     f"{clip.wrap!r} in bones, clamped elsewhere")
    return notes


def limit_notes(format_name: str, skeleton: Skeleton) -> list[str]:
    """What a format without joint limits loses: the 2D angle limits (min_angle /
    max_angle) or the 3D hinge and ball-and-socket limits (limit_*) of the skeleton."""
    if skeleton.dim == 2:
        kinds = [("angle", np.isfinite(skeleton.min_angle) | np.isfinite(skeleton.max_angle))]
    else:
        kinds = [("hinge", skeleton.limit_kind == LIMIT_HINGE),
                 ("ball-and-socket", skeleton.limit_kind == LIMIT_BALL)]
    lost = [f"the {kind} limits of {bone_names(skeleton, mask)}"
            for kind, mask in kinds if np.any(mask)]
    if not lost:
        return []
    return [f"{format_name} has no joint limits: " + " and ".join(lost) + " were dropped"]


def duration_notes(format_name: str, clip: Clip, written_end: float, what: str,
                   slack: float = 0.0) -> list[str]:
    """A clip whose duration runs past the last time written (`written_end`, seconds, the
    last key or frame: `what` says which) by more than `slack` seconds (the writer's own
    rounding, e.g. a small part of a frame) is shortened to it."""
    allowed = max(slack, DURATION_TOLERANCE * max(1.0, clip.duration))
    if clip.duration - written_end <= allowed:
        return []
    return [f"clip {clip.name!r}: {format_name} ends a clip at its last {what}: its duration "
            f"of {clip.duration:.6g} s was shortened to {written_end:.6g} s"]


def nlerp_notes(format_name: str, clip: Clip, between: str) -> list[str]:
    """Rotation tracks interpolated by nlerp that a format plays by slerp between the
    written keys or frames (`between` says which)."""
    tracks = [t for t in clip.tracks if t.channel == "rotation" and t.rotation == "nlerp"
              and np.any(t.codes != 0)]  # code 0 is step: no interpolation to change
    if not tracks:
        return []
    return [f"clip {clip.name!r}: {format_name} interpolates rotations by slerp: the nlerp "
            f"rotation of {listed([_bone_of(clip, t) for t in tracks])} plays slerp "
            f"between {between}"]


def sampled_curve_notes(format_name: str, clip: Clip, kept: Sequence[str], fps: float
                        ) -> list[str]:
    """Tracks with segments whose curve (bezier, step, smooth, ...) is not one of `kept`
    and which were therefore sampled `fps` times a second."""
    curves: set[str] = set()
    tracks = []
    for t in clip.tracks:
        lost = set(t.interpolation) - set(kept)
        if lost:
            curves |= lost
            tracks.append(t)
    if not tracks:
        return []
    return [f"clip {clip.name!r}: {format_name} holds one value per frame: the "
            f"{', '.join(sorted(curves))} segments of {_track_names(clip, tracks)} were "
            f"sampled at {fps:.6g} frames per second"]


def euler_notes(format_name: str, skeleton: Skeleton,
                channels: dict[str, Sequence[str]]) -> list[str]:
    """What a format of quaternion rotations loses of the Euler rotation channels of joints
    read from BVH (`channels`: joint name -> its BVH channel names, in file order)."""
    orders: dict[str, list[str]] = {}
    for name in skeleton.names:
        turns = [c for c in channels.get(name, ()) if c.lower().endswith("rotation")]
        if turns:
            orders.setdefault("".join(c[0].upper() for c in turns), []).append(name)
    if not orders:
        return []
    spelt = "; ".join(f"{order} on {listed(names)}" for order, names in orders.items())
    return [f"{format_name} holds rotations as quaternions: the Euler rotation channels of "
            f"{sum(len(n) for n in orders.values())} BVH joint(s) ({spelt}) and the file's "
            "own angle values are not kept (the rotations they make are); the channel "
            "lists are kept only in bones' extras"]


def morph_notes(format_name: str, clips: Sequence[Clip]) -> list[str]:
    """What a format without morph targets loses of clips: their weight tracks."""
    return [f"{format_name} has no morph weights: clip {clip.name!r} lost the weight tracks "
            "of " + listed([repr(t.mesh) for t in clip.morph_tracks])
            for clip in clips if clip.morph_tracks]


def slot_layer_notes(format_name: str, asset: Asset) -> list[str]:
    """What a format without bones' 2D slot layer loses of `asset`: its slots and the skins
    of their attachments, its atlas, its IK constraints and its clips' slot, draw order and
    deform tracks (the registry adds these for every format that does not declare
    ``KEEPS_SLOT_LAYER``)."""
    notes = []
    dropped = []
    if asset.slots is not None and asset.slots.slots:
        layer = asset.slots
        attachments = sum(len(table) for table in layer.skins.values())
        dropped.append(f"2D slots ({len(layer.slots)}: {listed([s.name for s in layer.slots])})"
                       f", the skins of their attachments ({listed(list(layer.skins))}: "
                       f"{attachments} attachment(s))")
    if asset.atlas is not None:
        dropped.append(f"the atlas ({len(asset.atlas.pages)} page(s), "
                       f"{len(asset.atlas.regions)} region(s))")
    if dropped:
        notes.append(" and ".join(dropped) + f" are not kept by {format_name}")
    if asset.constraints:
        labels = [c.label() for c in asset.constraints]
        notes.append(f"IK constraints are not kept by {format_name}: {len(labels)} "
                     f"constraint(s) ({listed(labels)}) dropped")
    for name, clip in asset.clips.items():
        kinds = [kind for kind, held in (("slot", clip.slot_tracks),
                                         ("draw order", clip.draw_order is not None),
                                         ("deform", clip.deform_tracks)) if held]
        if kinds:
            notes.append(f"clip {name!r}: its {', '.join(kinds)} tracks are not kept by "
                         f"{format_name}")
    return notes
