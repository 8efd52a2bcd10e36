"""A parsed DragonBones armature as bones data: skeleton, clips, skins and IK constraints.

DragonBones is y down with angles turning clockwise; bones is y up, counter-clockwise. A
DragonBones transform (x, y, rotation r, skew k, scale sx, sy) is the bones local transform
translation (x, -y), rotation -r, shear (0, -k) (skew turns the y axis only), scale (sx,
sy): every matrix M becomes F M F with F = diag(1, -1). DragonBones places a child from its
parent's origin and bones from its parent's tip, so a child's translation x loses the
parent's length. Timeline values are DragonBones' offsets added to (scale: multiplied
with) the setup values; the tracks hold the sums, in bones' units.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bones.anim.clip import Clip, Event
from bones.anim.track import Track
from bones.io.dragonbones.document import Animation, Armature, Timeline
from bones.io.dragonbones.keys import Keys, timeline_keys
from bones.skeleton.skeleton import (
    INHERIT_REFLECTION,
    INHERIT_ROTATION,
    INHERIT_SCALE,
    INHERIT_TRANSLATION,
    Skeleton,
)

_INHERIT_BITS = (INHERIT_TRANSLATION, INHERIT_ROTATION, INHERIT_SCALE, INHERIT_REFLECTION)
#: y down to y up, and back.
FLIP = np.diag([1.0, -1.0, 1.0])


def skeleton_of(armature: Armature) -> Skeleton:
    """The armature's bones as a 2D Skeleton (file order, which is parent first)."""
    bones = armature.bones
    parents = np.array([b.parent for b in bones], dtype=np.int64)
    lengths = np.array([b.length for b in bones])
    parent_length = np.where(parents >= 0, lengths[np.maximum(parents, 0)], 0.0)
    t = [b.transform for b in bones]
    translation = np.array([[x.x, -x.y] for x in t]).reshape(-1, 2)
    translation[:, 0] -= parent_length
    inherit = np.array([sum(bit for bit, on in zip(_INHERIT_BITS, b.inherit, strict=True)
                            if on) for b in bones], dtype=np.uint8)
    return Skeleton([b.name for b in bones], parents, dim=2, rest_translation=translation,
                    rest_rotation=np.array([-x.rotation for x in t]),
                    rest_scale=np.array([[x.scale_x, x.scale_y] for x in t]).reshape(-1, 2),
                    rest_length=lengths,
                    rest_shear=np.array([[0.0, -x.skew] for x in t]).reshape(-1, 2),
                    inherit=inherit)


def _track(bone: str, channel: str, keys: Keys, values: NDArray[np.float64]) -> Track:
    return Track(bone, channel, keys.times, values, keys.interpolation,
                 bezier=keys.bezier if keys.curved else None)


def bone_tracks(armature: Armature, skeleton: Skeleton, anim: Animation) -> list[Track]:
    """The bone tracks of one animation (translation, angle, shear_y where it skews, scale)."""
    rate = armature.frame_rate
    tracks: list[Track] = []
    for b, timelines in anim.bones.items():
        bone = armature.bones[b]
        name, rest = bone.name, bone.transform
        shift = skeleton.rest_length[bone.parent] if bone.parent >= 0 else 0.0
        for kind, tl in timelines.items():
            keys = timeline_keys(tl, rate, anim.duration, _wrap_end(kind, tl))
            v = keys.values
            if kind in ("translate", "all"):
                xy = np.column_stack([rest.x + v[:, 0] - shift, -(rest.y + v[:, 1])])
                tracks.append(_track(name, "translation", keys, xy))
            if kind in ("rotate", "all"):
                r = 0 if kind == "rotate" else 2
                tracks.append(_track(name, "angle", keys, -(rest.rotation + v[:, r])))
                if np.any(v[:, r + 1] != 0.0):
                    tracks.append(_track(name, "shear_y", keys, -(rest.skew + v[:, r + 1])))
            if kind in ("scale", "all"):
                s = 0 if kind == "scale" else 4
                scale = np.column_stack([rest.scale_x * v[:, s], rest.scale_y * v[:, s + 1]])
                tracks.append(_track(name, "scale", keys, scale))
    return tracks


def _wrap_end(kind: str, tl: Timeline) -> NDArray[np.float64] | None:
    """The value a wrapping rotation timeline ends on: its first frame's turn, taken the short
    way from its last frame's (DragonBones tweens into the first frame's angle)."""
    if not tl.wraps or kind not in ("rotate", "all"):
        return None
    r = 0 if kind == "rotate" else 2
    end = tl.values[0].copy()
    delta = end[r] - tl.values[-1, r]
    end[r] = tl.values[-1, r] + (delta + np.pi) % (2.0 * np.pi) - np.pi
    return end


def clip_events(armature: Armature, anim: Animation) -> list[Event]:
    """The animation's events, sounds and play actions as clip events in time order; each
    value is a dict with ``kind`` (event, sound, play) and the bone, slot and numbers or
    strings the file gives."""
    rate = armature.frame_rate
    out = [Event(a.frame / rate, a.name, {"kind": a.kind, **a.data}) for a in anim.actions]
    return sorted(out, key=lambda e: e.time)


def clip_of(armature: Armature, skeleton: Skeleton, anim: Animation, **slot_parts: object
            ) -> Clip:
    """One animation as a Clip: its bone tracks, events, duration (frames over the frame
    rate) and wrap (``loop`` for playTimes 0, else ``clamp``)."""
    return Clip(anim.name, skeleton, bone_tracks(armature, skeleton, anim),
                duration=anim.duration / armature.frame_rate,
                events=clip_events(armature, anim),
                wrap="loop" if anim.play_times == 0 else "clamp", **slot_parts)
