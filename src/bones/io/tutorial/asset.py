"""The tutorial's text formats as an Asset reader and writer for `bones.load` / `bones.save`.

Keyframes: a skeleton file's keyframe triples ``time(ms) angle length`` load as one clip named
:data:`CLIP_NAME` (``"animation"``), with an ``angle`` and a ``length`` track per keyed bone,
times in seconds (ms / 1000), linear between keys as the tutorial interpolates. Before a bone's
first key it holds that key's values (the tutorial's ``boneAnimate`` would keep the setup pose
until then and only add per-frame offsets), after its last key the last values. Saving writes
the clip's angle and length at every key time of each bone back as triples.

``[FRAME]`` dumps: each frame is a full skeleton; the first frame is the asset's skeleton and
the frames become the clip :data:`CLIP_NAME` at :data:`FRAME_RATE` frames per second (12, the
rate of the tutorial's worked interpolation example); :func:`read_frames_asset` takes another
rate. Only the channels that move get tracks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bones.anim.clip import Clip
from bones.anim.from_poses import clip_from_poses
from bones.anim.track import Track
from bones.anim.weights import WeightsTrack
from bones.errors import excerpt
from bones.io.asset import Asset
from bones.io.files import write_text_atomic
from bones.io.notes import clip_notes, limit_notes, morph_notes
from bones.io.tutorial import text as tutorial
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

#: The name of the clip that holds a tutorial file's keyframes or frames.
CLIP_NAME = "animation"
#: Frames per second of a ``[FRAME]`` dump read by `bones.load`.
FRAME_RATE = 12.0

_KEYED = ("angle", "length")


def clip_from_keys(skeleton: Skeleton, keys: dict[str, np.ndarray], name: str = CLIP_NAME,
                   morph_tracks: tuple[WeightsTrack, ...] = ()) -> Clip:
    """The clip of the tutorial's per-bone keyframes: name -> (K, 3) (time ms, angle, length),
    with `morph_tracks` (the weights a file beyond the tutorial's format animates) beside."""
    tracks = []
    for bone, rows in keys.items():
        seconds = rows[:, 0] / 1000.0
        tracks.append(Track(bone, "angle", seconds, rows[:, 1]))
        tracks.append(Track(bone, "length", seconds, rows[:, 2]))
    return Clip(name, skeleton, tracks, morph_tracks=morph_tracks)


def keys_from_clip(clip: Clip) -> tuple[dict[str, np.ndarray], list[str]]:
    """A 2D clip as the tutorial's keyframe triples, with notes on what they cannot hold.

    Each bone with an angle or length track gets a row (time ms, angle, length) at every key
    time of those tracks, the values sampled from the clip (clamped, whatever the clip's wrap
    mode, so a looping clip's key at its end time keeps its own value).
    """
    if clip.dim != 2:
        raise ValueError(f"clip {clip.name!r} is {clip.dim}D; the tutorial's keyframes are 2D")
    notes = []
    other = sorted({t.channel for t in clip.tracks if t.channel not in _KEYED})
    if other:
        notes.append(f"clip {clip.name!r}: the tutorial's keyframes hold angle and length only; "
                     f"{', '.join(other)} track(s) were not written")
    curved = sorted({n for t in clip.tracks if t.channel in _KEYED for n in t.interpolation
                     if n != "linear"})
    if curved:
        notes.append(f"clip {clip.name!r}: the tutorial interpolates linearly; "
                     f"{', '.join(curved)} segments were written as their keys only")
    notes += clip_notes("the tutorial's format", clip)
    shortest = sorted({clip.skeleton.names[int(clip.bone_ids[i])]
                       for i, t in enumerate(clip.tracks) if t.channel == "angle" and t.shortest})
    if shortest:
        notes.append(f"clip {clip.name!r}: the tutorial interpolates angles as numbers; the "
                     f"shortest-way turns of {', '.join(shortest)} were written as their keys")
    keys: dict[str, np.ndarray] = {}
    rounded = False
    for bone in clip.animated_bones:
        tracks = [clip.track(bone, c) for c in _KEYED]
        times = [t.times for t in tracks if t is not None]
        if not times:
            continue
        seconds = np.unique(np.concatenate(times))
        ms = np.round(seconds * 1000.0)
        if not rounded and np.abs(ms - seconds * 1000.0).max() > 1e-6:
            rounded = True
            notes.append(f"clip {clip.name!r}: key times were rounded to whole milliseconds, "
                         "as the tutorial's keyframes store them")
        if len(np.unique(ms)) != len(ms):
            raise ValueError(f"clip {clip.name!r} bone {bone!r}: key times closer than 1 ms "
                             "cannot be written as the tutorial's integer milliseconds")
        pose = clip.sample(seconds, wrap="clamp")
        j = clip.skeleton.index(bone)
        keys[bone] = np.column_stack([ms, pose.rotation[:, j], pose.length[:, j]])
    last = max((float(k[-1, 0]) / 1000.0 for k in keys.values()), default=0.0)
    if clip.duration > last + 5e-4:
        notes.append(f"clip {clip.name!r}: the tutorial's keyframes hold no duration; the "
                     f"clip's {clip.duration:g} s ends at its last key, {last:g} s")
    if any(_rounds(k[:, 1:]) for k in keys.values()):
        notes.append(f"clip {clip.name!r}: key angles and lengths were rounded to 4 decimals, "
                     "as the tutorial's format writes them")
    return keys, notes


def _rounds(values: np.ndarray) -> bool:
    """Whether writing `values` with the tutorial's ``%4.4f`` changes any of them."""
    return bool(np.any(np.round(values, 4) != values))


def read_frames_asset(path: Path, strict: bool = False, fps: float = FRAME_RATE) -> Asset:
    """A ``[FRAME]`` dump as an Asset: the first frame's skeleton and the frames as the clip
    :data:`CLIP_NAME` at `fps` frames per second (strict: warnings are FormatErrors)."""
    return _frames_asset(*tutorial.read_frame_poses(path, strict), path, fps)


def _frames_asset(first: tutorial.TutorialSkeleton, rows: np.ndarray, path: Path, fps: float
                  ) -> Asset:
    """The asset of a dump's first skeleton and its frames' rows (F, J, 5)."""
    skeleton = first.skeleton
    poses = Pose(rows[..., :2], rows[..., 2], np.ones((*rows.shape[:-1], 2)), rows[..., 3])
    clip = clip_from_poses(CLIP_NAME, skeleton, poses, fps=fps)
    return Asset(skeleton, clips={CLIP_NAME: clip}, warnings=first.warnings, source=str(path),
                 format="tutorial")


def read(path: Path, strict: bool) -> Asset:
    """A skeleton file (keyframes as the clip :data:`CLIP_NAME`), or a ``[FRAME]`` dump (frames
    at :data:`FRAME_RATE` fps)."""
    text = tutorial.read_text(path)
    if text.lstrip().startswith(tutorial.FRAME_HEADER):
        return _frames_asset(*tutorial.parse_frame_poses(text, path, strict), path,
                             FRAME_RATE)
    doc = tutorial.parse_skeleton(text, path, strict)
    clips = {CLIP_NAME: clip_from_keys(doc.skeleton, doc.keys)} if doc.keys else {}
    return Asset(doc.skeleton, clips=clips, warnings=doc.warnings, source=str(path),
                 format="tutorial")


def written_clip_name(asset: Asset) -> str:
    """The clip the tutorial's format keeps of an asset with clips: :data:`CLIP_NAME`, else
    the first."""
    return CLIP_NAME if CLIP_NAME in asset.clips else next(iter(asset.clips))


def asset_keys(asset: Asset) -> tuple[dict[str, np.ndarray], list[str]]:
    """The keyframe triples to write for an asset: its clip :data:`CLIP_NAME`, else its first
    clip, with notes on any clip or track left out."""
    if not asset.clips:
        return {}, []
    name = written_clip_name(asset)
    keys, notes = keys_from_clip(asset.clips[name])
    dropped = [n for n in asset.clips if n != name]
    if dropped:
        notes.append(f"the tutorial's format holds one clip; wrote {name!r}, not "
                     + ", ".join(repr(n) for n in dropped))
    return keys, notes


def skeleton_notes(skeleton: Skeleton) -> list[str]:
    """What of a 2D skeleton the tutorial's skeleton lines cannot hold, as notes."""
    notes = limit_notes("the tutorial's format", skeleton)
    scaled = np.any(skeleton.rest_scale != 1.0, axis=-1)
    if scaled.any():
        notes.append(f"the tutorial's format holds no scale; that of {scaled.sum()} bone(s) "
                     "was not written")
    sheared = np.any(skeleton.rest_shear != 0.0, axis=-1)
    if sheared.any():
        notes.append(f"the tutorial's format holds no shear; that of {sheared.sum()} bone(s) "
                     "was not written")
    linear = skeleton.effective_inherit & 14
    partial = (skeleton.parents >= 0) & (linear != 0) & (linear != 14)
    if partial.any():
        notes.append(f"the tutorial's flags say only absolute angle and absolute position; "
                     f"the inherit modes of {partial.sum()} bone(s) "
                     f"({excerpt([skeleton.names[i] for i in np.flatnonzero(partial)])}) "
                     "were written as inheriting rotation and scale")
    rest = [skeleton.rest_translation, skeleton.rest_rotation[:, None],
            skeleton.rest_length[:, None]]
    if _rounds(np.concatenate(rest, axis=1)):
        notes.append("the tutorial's format writes numbers with 4 decimals; the rest pose "
                     "was rounded to them")
    if skeleton.tree_order != tuple(range(len(skeleton.names))):
        notes.append("bones were written in the tutorial's depth-first tree order, not in "
                     "the skeleton's own order")
    return notes


def write(asset: Asset, path: Path) -> list[str]:
    """The asset's skeleton in the tutorial's format, with one clip's keyframe triples."""
    notes = skeleton_notes(asset.skeleton) if asset.skeleton.dim == 2 else []
    if asset.skins:
        notes.append(f"the tutorial's skeleton format holds no skins; {len(asset.skins)} "
                     "skin(s) were not written")
    if asset.extras:
        notes.append("the tutorial's format holds nothing format-specific; the "
                     f"{', '.join(sorted(map(str, asset.extras)))} extras were not written")
    keys, key_notes = asset_keys(asset)
    if asset.clips:
        written = asset.clips[written_clip_name(asset)]
        key_notes += morph_notes("the tutorial's format", [written])
    write_text_atomic(path, tutorial.format_skeleton(asset.skeleton, keys, path))
    return notes + key_notes
