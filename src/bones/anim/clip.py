"""`Clip`: a named animation of per-bone, per-channel key tracks, sampled by time."""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.packed import PackedClips, buffer_of
from bones.anim.sampler import WRAP_CODES, Sampler
from bones.anim.slot_tracks import DrawOrderTrack, SlotState, SlotTimelines, SlotTrack
from bones.anim.track import CHANNELS, Track
from bones.anim.weights import WeightsTrack
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

if TYPE_CHECKING:
    from bones.anim.deform import DeformTrack

WRAP_MODES = WRAP_CODES


@dataclass(frozen=True)
class Event:
    """A named key on a clip's time line: `time` seconds, a `name` and an optional value."""

    time: float
    name: str
    value: Any = None


def local_time(t: ArrayLike, duration: ArrayLike, wrap: str = "clamp", reverse: bool = False
               ) -> NDArray[np.float64]:
    """Clip-local seconds in [0, duration] for play times t, elementwise (t and duration
    broadcast together; a duration of 0 gives 0).

    wrap: ``clamp`` holds the ends; ``loop`` repeats (t mod duration, so a loop's end time
    shows its start); ``pingpong`` plays forward then backward (period 2 duration).
    reverse plays the clip backwards: the result is duration minus the wrapped time.
    """
    if wrap not in WRAP_MODES:
        raise ValueError(f"unknown wrap mode {wrap!r}; known: {', '.join(WRAP_MODES)}")
    t = np.asarray(t, dtype=np.float64)
    if not np.isfinite(t).all():
        raise ValueError("sample times must be finite")
    if np.ndim(duration) == 0:
        return _local_time_scalar(t, float(duration), wrap, reverse)
    d = np.asarray(duration, dtype=np.float64)
    safe = np.where(d > 0.0, d, 1.0)
    if wrap == "clamp":
        local = np.minimum(np.maximum(t, 0.0), d)
    elif wrap == "loop":
        local = np.mod(t, safe)
    else:
        m = np.mod(t, 2.0 * safe)
        local = np.where(m > safe, 2.0 * safe - m, m)
    local = np.where(d > 0.0, local, 0.0)
    return d - local if reverse else local


def _local_time_scalar(t: NDArray[np.float64], d: float, wrap: str, reverse: bool
                       ) -> NDArray[np.float64]:
    """:func:`local_time` for one duration d seconds (fewer array passes)."""
    if d <= 0.0:
        return np.full_like(t, d if reverse else 0.0)
    if wrap == "clamp":
        local = np.clip(t, 0.0, d)
    elif wrap == "loop":
        local = np.mod(t, d)
    else:
        m = np.mod(t, 2.0 * d)
        local = np.where(m > d, 2.0 * d - m, m)
    return d - local if reverse else local


class Clip:
    """A named animation bound to a skeleton: per-bone, per-channel key tracks.

    Build one from :class:`bones.anim.Track` objects, one per (bone, channel) that moves;
    bones and channels without a track keep the skeleton's setup pose (the tutorial's
    bone-related keyframes: fingers that do not move have no keys)::

        walk = bones.Clip("walk", skeleton, [
            # 2D: an angle track in radians, linear between keys (times in seconds)
            Track("LArm", "angle", [0.0, 0.5, 1.0], [0.0, 1.2, 0.0]),
            # per-segment curves: one name per segment (K-1 names)
            Track("Head", "angle", [0, 1, 2], [0, .3, 0], ["sine_in_out", "bezier"],
                  bezier=[[0, 0, 1, 1], [0.25, 0.1, 0.25, 1.0]]),
            # a vector track: values (K, C); translation has C = D, x and y have C = 1
            Track("Root", "translation", [0, 1], [[0, 0], [10, 0]], "smooth"),
        ])
        # 3D: unit quaternions (w, x, y, z), slerp (or rotation="nlerp"); keys are sign-
        # aligned so each segment takes the short way. glTF CUBICSPLINE: "hermite" with
        # in_tangents/out_tangents (K, C) in value units per second.
        Track("Hips", "rotation", times, quats, "hermite", in_tangents=a, out_tangents=b)

    See :class:`Track` for every channel and argument, and :mod:`bones.anim.curves` for the
    formula of each interpolation.

    morph_tracks: :class:`bones.anim.WeightsTrack` objects, at most one per mesh: the morph
    target weights the clip animates (:meth:`sample_morphs`).

    slot_tracks: :class:`bones.anim.SlotTrack` objects (attachment switches and slot
    colours), draw_order: a :class:`bones.anim.DrawOrderTrack` or None, deform_tracks:
    :class:`bones.anim.DeformTrack` objects: the 2D slot timelines (:meth:`sample_slots`).

    duration: seconds; by default the last key time over all tracks, bone, morph weight and
    slot tracks alike (0 for a clip of single keys). events: :class:`Event` (or (time, name[,
    value]) tuples) in time order within [0, duration]. wrap: the default wrap mode of
    :meth:`sample` (``clamp``, ``loop``, ``pingpong``).

    Bad input raises ValueError naming the bone, the channel and the key; nothing is
    reordered.
    """

    def __init__(self, name: str, skeleton: Skeleton, tracks: Iterable[Track], *,
                 duration: float | None = None, events: Iterable[Event | Sequence] = (),
                 wrap: str = "clamp", morph_tracks: Iterable[WeightsTrack] = (),
                 slot_tracks: Iterable[SlotTrack] = (),
                 draw_order: DrawOrderTrack | None = None,
                 deform_tracks: Iterable[DeformTrack] = ()) -> None:
        self.name = str(name)
        self.skeleton = skeleton
        self.tracks: tuple[Track, ...] = tuple(tracks)
        self.morph_tracks = self._morph_tracks(morph_tracks)
        self._take_slots(slot_tracks, draw_order, deform_tracks)
        ids: list[int] = []
        seen: dict[tuple[int, str], int] = {}
        for i, track in enumerate(self.tracks):
            if not isinstance(track, Track):
                raise TypeError(f"clip {self.name!r}: track {i} is a {type(track).__name__}, "
                                "not a Track")
            where = f"clip {self.name!r} bone {track.bone!r} channel {track.channel!r}"
            try:
                bone = skeleton.index(track.bone)
            except KeyError:
                raise ValueError(f"{where}: no such bone in the skeleton") from None
            width = CHANNELS[track.channel][2 if skeleton.dim == 2 else 3]
            if width == 0:
                raise ValueError(f"{where}: the channel does not exist in {skeleton.dim}D")
            if track.width != width:
                raise ValueError(f"{where}: values need {width} component(s), got "
                                 f"{track.width}")
            self._check_overlap(seen, bone, track, i, where)
            ids.append(bone)
        self.bone_ids = np.array(ids, dtype=np.int64)
        end = self._last_key()
        if duration is None:
            duration = end
        duration = float(duration)
        if not np.isfinite(duration) or duration < end:
            raise ValueError(f"clip {self.name!r}: duration {duration} s must be finite and "
                             f"at least the last key time {end} s")
        self.duration = duration
        if wrap not in WRAP_MODES:
            raise ValueError(f"clip {self.name!r}: unknown wrap mode {wrap!r}; known: "
                             + ", ".join(WRAP_MODES))
        self.wrap = wrap
        self.events = self._events(events)

    @classmethod
    def from_checked(cls, name: str, skeleton: Skeleton, tracks: tuple[Track, ...],
                     bone_ids: NDArray[np.int64],
                     morph_tracks: tuple[WeightsTrack, ...] = ()) -> Clip:
        """A clip of tracks the caller has already checked, taken as they are (no copy, no
        validation): the path for readers.

        tracks: :class:`Track` objects of channels that exist in the skeleton's dimension,
        with the channel's width, no two animating the same component of a bone;
        bone_ids: int64 (T,), the skeleton's id of each track's bone; morph_tracks:
        :class:`WeightsTrack` objects of distinct meshes. The duration is the last key
        time, the wrap mode ``clamp``, and there are no events. The result equals
        ``Clip(name, skeleton, tracks, morph_tracks=morph_tracks)``.
        """
        clip = cls.__new__(cls)
        clip.name = name
        clip.skeleton = skeleton
        clip.tracks = tracks
        clip.bone_ids = bone_ids
        clip.morph_tracks = morph_tracks
        clip._take_slots((), None, ())
        clip.duration = clip._last_key()
        clip.wrap = "clamp"
        clip.events = ()
        return clip

    def _morph_tracks(self, morph_tracks: Iterable[WeightsTrack]) -> tuple[WeightsTrack, ...]:
        out = tuple(morph_tracks)
        meshes: set[str] = set()
        for i, track in enumerate(out):
            if not isinstance(track, WeightsTrack):
                raise TypeError(f"clip {self.name!r}: morph track {i} is a "
                                f"{type(track).__name__}, not a WeightsTrack")
            if track.mesh in meshes:
                raise ValueError(f"clip {self.name!r}: two weight tracks for mesh "
                                 f"{track.mesh!r}")
            meshes.add(track.mesh)
        return out

    def _take_slots(self, slot_tracks: Iterable[SlotTrack], draw_order: DrawOrderTrack | None,
                    deform_tracks: Iterable[DeformTrack]) -> None:
        """Keep the slot timelines, type-checked (the layer they are sampled with checks
        their slots and attachments)."""
        from bones.anim.deform import DeformTrack

        self.slot_tracks: tuple[SlotTrack, ...] = tuple(slot_tracks)
        self.deform_tracks: tuple[DeformTrack, ...] = tuple(deform_tracks)
        self.draw_order = draw_order
        for label, items, kind in (("slot track", self.slot_tracks, SlotTrack),
                                   ("deform track", self.deform_tracks, DeformTrack)):
            for i, track in enumerate(items):
                if not isinstance(track, kind):
                    raise TypeError(f"clip {self.name!r}: {label} {i} is a "
                                    f"{type(track).__name__}, not a {kind.__name__}")
        if draw_order is not None and not isinstance(draw_order, DrawOrderTrack):
            raise TypeError(f"clip {self.name!r}: draw_order is a {type(draw_order).__name__}, "
                            "not a DrawOrderTrack")

    def with_slots(self, slot_tracks: Iterable[SlotTrack] = (),
                   draw_order: DrawOrderTrack | None = None,
                   deform_tracks: Iterable[DeformTrack] = ()) -> Clip:
        """A copy of this clip (sharing its bone and weight tracks) with these slot
        timelines instead of its own; the duration grows to their last key where that is
        later."""
        clip = copy.copy(self)
        clip.__dict__.pop("slot_timelines", None)
        clip.__dict__.pop("packed", None)
        clip._take_slots(slot_tracks, draw_order, deform_tracks)
        clip.duration = max(self.duration, clip._last_key())
        return clip

    def _slot_items(self) -> tuple[Any, ...]:
        order = () if self.draw_order is None else (self.draw_order,)
        return (*self.slot_tracks, *order, *self.deform_tracks)

    def _last_key(self) -> float:
        """The last key time over bone, morph weight and slot tracks, seconds (0 without
        keys)."""
        return max((t.end for t in (*self.tracks, *self.morph_tracks, *self._slot_items())),
                   default=0.0)

    def _check_overlap(self, seen: dict[tuple[int, str], int], bone: int, track: Track,
                       i: int, where: str) -> None:
        field, first, w2, w3 = CHANNELS[track.channel]
        width = w2 if self.skeleton.dim == 2 else w3
        for c in range(first, first + width):
            other = seen.get((bone, f"{field}{c}"))
            if other is not None:
                raise ValueError(f"{where}: animates the same component as track {other} "
                                 f"({self.tracks[other].channel!r})")
            seen[(bone, f"{field}{c}")] = i

    def _events(self, events: Iterable[Event | Sequence]) -> tuple[Event, ...]:
        out: list[Event] = []
        for k, e in enumerate(events):
            if not isinstance(e, Event):
                if isinstance(e, str) or not isinstance(e, Sequence) or not 2 <= len(e) <= 3:
                    raise ValueError(f"clip {self.name!r} event {k}: an Event or a (time, "
                                     f"name[, value]) tuple, got {e!r}")
                e = Event(*e)
            ev = Event(float(e.time), str(e.name), e.value)
            if not 0.0 <= ev.time <= self.duration:
                raise ValueError(f"clip {self.name!r} event {k} ({ev.name!r}): time {ev.time} s "
                                 f"must lie in [0, {self.duration}]")
            if out and ev.time < out[-1].time:
                raise ValueError(f"clip {self.name!r} event {k} ({ev.name!r}): time {ev.time} s "
                                 f"comes before event {k - 1}'s {out[-1].time} s (events in "
                                 "time order)")
            out.append(ev)
        return tuple(out)

    # ----------------------------------------------------------------- description
    @property
    def key_count(self) -> int:
        """The number of keys over all tracks, weight tracks included (each channel's keys
        counted; a weights key counted once for its T weights)."""
        return sum(t.key_count for t in (*self.tracks, *self.morph_tracks,
                                         *self._slot_items()))

    @property
    def nbytes(self) -> int:
        """Bytes of all the clip's track arrays, weight tracks included."""
        return sum(t.nbytes for t in (*self.tracks, *self.morph_tracks, *self._slot_items()))

    @property
    def dim(self) -> int:
        """The skeleton's dimension, 2 or 3."""
        return self.skeleton.dim

    def __repr__(self) -> str:
        morphs = f", morph_tracks={len(self.morph_tracks)}" if self.morph_tracks else ""
        return (f"Clip({self.name!r}, {self.duration:.4g} s, tracks={len(self.tracks)}, "
                f"keys={self.key_count}{morphs})")

    def track(self, bone: str | int, channel: str) -> Track | None:
        """The track of a bone's (name or id) channel, or None where it has none (KeyError
        for a bone the skeleton does not have)."""
        b = self.skeleton.index(bone)
        return next((t for i, t in zip(self.bone_ids, self.tracks, strict=True)
                     if i == b and t.channel == channel), None)

    @property
    def animated_bones(self) -> tuple[str, ...]:
        """Names of the bones with at least one track, in skeleton order."""
        return tuple(self.skeleton.names[i] for i in sorted(set(self.bone_ids.tolist())))

    @cached_property
    def packed(self) -> PackedClips:
        """The clip's tracks in the flat layout of the sampling kernel."""
        return PackedClips(self.skeleton, [self])

    # ----------------------------------------------------------------- sampling
    def sample(self, t: ArrayLike, *, wrap: str | None = None, reverse: bool = False,
               out: Pose | None = None) -> Pose:
        """The pose at time t seconds: a float gives an unbatched Pose, an array of times of
        shape (...) a Pose of batch shape (...).

        Sampling is a pure function of time (no state, no accumulation), so 50 fps and
        100 fps agree exactly at the times they share. wrap (default: the clip's ``wrap``)
        maps t into [0, duration]: ``clamp``, ``loop`` or ``pingpong``; reverse plays the
        clip backwards (see :func:`local_time`).

        Rotation tracks interpolate as their Track says: slerp by default (constant angular
        speed, the glTF rule), as fast as nlerp here because each key segment's arc is
        computed once when the clip is packed (and slerp of unit keys needs no normalising);
        nlerp (as ozz-animation samples) on request.
        Few samples of a small clip (under :data:`bones.anim.packed.NUMPY_SAMPLES` track
        samples) run a NumPy path that needs no Numba; more run the Numba kernel, which
        keeps a segment cursor per key group so that sorted times find their keys without
        searching. For one time over and over (a game loop, an editor) see :meth:`sampler`.

        out: a Pose that an earlier ``sample`` of this clip's skeleton returned for the same
        shape of times, to be overwritten and returned (no new output per call, for a loop
        over batches); ValueError for any other Pose.
        """
        times = local_time(t, self.duration, self.wrap if wrap is None else wrap, reverse)
        buffer = None
        if out is not None:
            buffer = buffer_of(self.skeleton, out, times.shape)
            if buffer is None:
                raise ValueError(f"clip {self.name!r}: out must be a Pose that sample() "
                                 f"returned for times of shape {times.shape}")
        pose = self.packed.sample_pose(np.zeros(times.size, dtype=np.int64), times.ravel(),
                                       times.shape, out=buffer)
        return pose if out is None else out

    def sample_morphs(self, t: ArrayLike, *, wrap: str | None = None, reverse: bool = False
                      ) -> dict[str, NDArray[np.float64]]:
        """The morph target weights at time t seconds, per mesh the clip animates:
        {mesh name: (..., T)} for times of shape (...) (a float gives (T,)). Meshes the
        clip does not animate are not in the result (they keep their default weights,
        :attr:`bones.skin.Morphs.weights`). wrap and reverse as for :meth:`sample`."""
        times = local_time(t, self.duration, self.wrap if wrap is None else wrap, reverse)
        return {track.mesh: track.sample(times) for track in self.morph_tracks}

    @cached_property
    def slot_timelines(self) -> SlotTimelines:
        """The clip's slot, draw-order and deform tracks packed for sampling."""
        return SlotTimelines(self.name, self.slot_tracks, self.draw_order, self.deform_tracks)

    def sample_slots(self, t: float, layer: Any, *, skin: str | None = None,
                     wrap: str | None = None, reverse: bool = False,
                     base: SlotState | None = None) -> SlotState:
        """The slots of `layer` (a :class:`bones.skin.SlotLayer`) at time t seconds (one
        time): attachments switched stepwise at their keys, colours interpolated with their
        curves, the draw order of the last key passed, deform offsets of the meshes keyed
        (those of the active `skin`'s attachments: the skin's own where it has one, else
        the default skin's). Slots and channels the clip does not key show `base` (default:
        the layer's setup pose). wrap and reverse as for :meth:`sample`.

        ValueError naming the slot, the attachment or the key where the clip's slot tracks
        do not fit the layer (checked on the first call per layer)."""
        mode = self.wrap if wrap is None else wrap
        if isinstance(t, float) and 0.0 <= t < self.duration and mode in WRAP_MODES \
                and not reverse:
            local = t          # inside the clip every wrap mode shows t itself
        else:
            local = float(local_time(t, self.duration, mode, reverse))
        if base is None:
            base = SlotState.setup(layer, skin)
        elif skin is not None:
            base = dataclasses.replace(base, skin=skin)
        return self.slot_timelines.sample_over(local, layer, base)

    def morph_track(self, mesh: str) -> WeightsTrack | None:
        """The weight track of a mesh, or None where the clip does not animate it."""
        return next((t for t in self.morph_tracks if t.mesh == mesh), None)

    def sampler(self, *, wrap: str | None = None, reverse: bool = False) -> Sampler:
        """A :class:`bones.anim.Sampler` of this clip: one character at one time per call,
        ``sample(t)`` (the pose) or ``world(t)`` (its world matrices), into buffers it keeps."""
        return Sampler(self, wrap=wrap, reverse=reverse)
