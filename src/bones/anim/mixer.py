"""`Mixer`: a player of clips on layers, with crossfades, queues, masks, additive layers,
time scales, pause/seek and events.

Each frame: ``events = mixer.update(dt)`` then ``pose = mixer.pose()``. Layers are applied
in increasing index over the setup pose. On a layer, the playing entry's clip overrides only
the channels it keys: everything else shows the layers below (so an arm-only "wave" on
layer 1 leaves the legs of "walk" on layer 0 alone, and a channel keyed only by a clip that
is fading out returns smoothly to what lies below, on layer 0 the setup pose). A layer's
``weight`` and per-bone ``mask`` (J,) scale how much of it shows; an ``additive`` layer adds
its clip's difference from a reference pose (the setup pose by default) instead.

Morph target weights mix the same way: ``mixer.morphs()`` gives {mesh: weights (T,)},
each layer's clips overriding the meshes they animate over the layers below (the meshes'
default weights, :attr:`Mixer.morph_defaults`, at the bottom), crossfades and layer weights
blending linearly, additive layers adding their difference from the defaults. Bone masks
do not apply to weights.

Time: play times are clocks of compensated sums of the steps, and every pose is sampled from
its clip by time (never by accumulating per-frame offsets), so 10,000 small steps land on
``clip.sample(t)`` for the same t to rounding.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.blend import add_flat, column_weights
from bones.anim.clip import WRAP_MODES, Clip, Event, local_time
from bones.anim.events import crossings
from bones.anim.packed import field_offsets, flatten, pose_view
from bones.anim.sampler import WRAP_CODES, Sampler
from bones.anim.slot_tracks import SlotState, mix_states
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

MIX_CURVES = ("linear", "smooth")
_WRAP = {name: code for code, name in enumerate(WRAP_CODES)}


@dataclass(frozen=True)
class FiredEvent:
    """An event a clip crossed during :meth:`Mixer.update`: the layer, the clip's name, the
    event, and the play time (seconds into the entry's play, unwrapped) of the crossing."""

    layer: int
    clip: str
    event: Event
    time: float


class Clock:
    """Seconds as a compensated (Neumaier) sum of steps, so many small steps do not drift."""

    __slots__ = ("_comp", "_sum")

    def __init__(self, start: float = 0.0) -> None:
        self._sum, self._comp = float(start), 0.0

    def add(self, dt: float) -> None:
        s = self._sum + dt
        if abs(self._sum) >= abs(dt):
            self._comp += (self._sum - s) + dt
        else:
            self._comp += (dt - s) + self._sum
        self._sum = s

    @property
    def value(self) -> float:
        """The sum so far, seconds."""
        return self._sum + self._comp


@dataclass(eq=False)
class Entry:
    """One clip playing (or queued) on a layer; ``clip`` None is the empty entry that
    :meth:`Mixer.stop` fades to.

    time = start + speed × elapsed, elapsed being the layer seconds since the entry began or
    its speed last changed; age counts layer seconds since it began.
    mix: seconds of the crossfade from the entry it replaced; curve ``smooth`` (3a² - 2a³,
    no velocity jump at either end) or ``linear``. delay: layer seconds after the previous
    entry began at which a queued entry begins.
    """

    clip: Clip | None
    wrap: str = "loop"
    reverse: bool = False
    mix: float = 0.0
    curve: str = "smooth"
    delay: float = 0.0
    start: float = 0.0
    _speed: float = 1.0
    elapsed: Clock = field(default_factory=Clock)
    age: Clock = field(default_factory=Clock)
    mix_elapsed: Clock = field(default_factory=Clock)
    previous: Entry | None = None
    fresh: bool = True

    @property
    def speed(self) -> float:
        """Play seconds per layer second (negative plays backwards); setting it changes the
        speed from now on, without a jump in the play time."""
        return self._speed

    @speed.setter
    def speed(self, value: float) -> None:
        self.start, self.elapsed, self._speed = self.time, Clock(), float(value)

    @property
    def time(self) -> float:
        """Play time in seconds (unwrapped; the clip shows :attr:`local`)."""
        return self.start + self._speed * self.elapsed.value

    @property
    def local(self) -> float:
        """The clip-local time shown now, in [0, duration]."""
        if self.clip is None:
            return 0.0
        return float(local_time(self.time, self.clip.duration, self.wrap, self.reverse))

    @property
    def alpha(self) -> float:
        """How far the crossfade into this entry has come, 0..1 (1 without a fade)."""
        if self.previous is None or self.mix <= 0.0:
            return 1.0
        a = min(1.0, self.mix_elapsed.value / self.mix)
        return a * a * (3.0 - 2.0 * a) if self.curve == "smooth" else a


@dataclass(eq=False)
class Layer:
    """A track of the mixer: its playing entry, its queue and how it combines with the
    layers below (weight 0..1, per-bone mask (J,) or None, additive with a reference pose,
    time_scale, paused)."""

    weight: float = 1.0
    mask: NDArray[np.float64] | None = None
    additive: bool = False
    reference: Pose | None = None
    time_scale: float = 1.0
    paused: bool = False
    current: Entry | None = None
    queue: deque[Entry] = field(default_factory=deque)


class Mixer:
    """Plays clips of one skeleton on layers and mixes them into one pose.

    clips: clips to refer to by name (a mapping such as ``asset.clips``, or Clip objects);
    Clip objects may always be passed directly. ``time_scale`` scales every step (0.1 is
    bullet time), ``paused`` stops the clock. ``listeners`` are called with each
    :class:`FiredEvent`, which :meth:`update` also returns.
    """

    def __init__(self, skeleton: Skeleton,
                 clips: Mapping[str, Clip] | Iterable[Clip] = (), *,
                 morph_defaults: Mapping[str, ArrayLike] | None = None) -> None:
        self.skeleton = skeleton
        #: mesh name -> default morph weights (T,), under every layer in :meth:`morphs`
        #: (e.g. ``{s.morph_key: s.morphs.weights for s in asset.skins if
        #: s.morphs}``); a mesh not listed starts from weights 0.
        self.morph_defaults: dict[str, NDArray[np.float64]] = {
            str(k): np.asarray(v, dtype=np.float64) for k, v in (morph_defaults or {}).items()}
        items = clips.values() if isinstance(clips, Mapping) else clips
        self.clips: dict[str, Clip] = {}
        for c in items:
            self.clips[c.name] = self._check(c)
        self.time_scale = 1.0
        self.paused = False
        self.layers: dict[int, Layer] = {}
        self.listeners: list[Callable[[FiredEvent], None]] = []
        self._rest = flatten(skeleton.rest_pose())
        off = field_offsets(skeleton)
        self._rot0, self._rot1 = off["rotation"], off["scale"]
        self._quat = skeleton.dim == 3
        self._samplers: dict[Clip, Sampler] = {}
        self._mask_columns: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

    # ----------------------------------------------------------------- set-up
    def _check(self, clip: Clip) -> Clip:
        if clip.skeleton is not self.skeleton and clip.skeleton != self.skeleton:
            raise ValueError(f"clip {clip.name!r} is bound to another skeleton")
        return clip

    def _clip(self, clip: Clip | str) -> Clip:
        if isinstance(clip, Clip):
            return self._check(clip)
        try:
            return self.clips[clip]
        except KeyError:
            raise ValueError(f"no clip named {clip!r}; clips: {', '.join(self.clips)}") from None

    def layer(self, index: int = 0) -> Layer:
        """The layer at `index` (created on first use)."""
        if index not in self.layers:
            self.layers[index] = Layer()
            self.layers = dict(sorted(self.layers.items()))
        return self.layers[index]

    def set_layer(self, index: int, *, weight: float | None = None,
                  mask: ArrayLike | None = None, additive: bool | None = None,
                  reference: Pose | None = None, time_scale: float | None = None) -> Layer:
        """Configure a layer: weight 0..1, per-bone mask (J,) weights 0..1 (see
        :func:`bones.anim.bone_mask`), additive, its reference pose (one unbatched pose of
        the skeleton), its time scale."""
        lay = self.layer(index)
        if weight is not None:
            if not 0.0 <= weight <= 1.0:
                raise ValueError(f"layer {index}: weight {weight} must lie in [0, 1]")
            lay.weight = float(weight)
        if mask is not None:
            column_weights(self.skeleton, mask)
            lay.mask = np.array(mask, dtype=np.float64)
        if additive is not None:
            lay.additive = bool(additive)
        if reference is not None:
            if (reference.shape != () or reference.dim != self.skeleton.dim
                    or reference.n_bones != self.skeleton.n_bones):
                raise ValueError(f"layer {index}: the reference must be one pose (unbatched) "
                                 f"of {self.skeleton.n_bones} bones in {self.skeleton.dim}D, "
                                 f"got batch {reference.shape}, {reference.n_bones} bones in "
                                 f"{reference.dim}D")
            lay.reference = reference
        if time_scale is not None:
            lay.time_scale = _finite(time_scale, f"layer {index}: time_scale")
        return lay

    def _entry(self, clip: Clip | None, *, mix: float, loop: bool | None, wrap: str | None,
               speed: float, start: float, reverse: bool, curve: str, delay: float = 0.0
               ) -> Entry:
        if mix < 0 or not np.isfinite(mix):
            raise ValueError(f"mix duration {mix} s must be >= 0")
        if curve not in MIX_CURVES:
            raise ValueError(f"unknown mix curve {curve!r}; known: {', '.join(MIX_CURVES)}")
        if wrap is not None:
            mode = wrap
        elif loop is not None:
            mode = "loop" if loop else "clamp"
        else:
            mode = clip.wrap if clip is not None else "clamp"
        if mode not in WRAP_MODES:
            raise ValueError(f"unknown wrap mode {mode!r}; known: {', '.join(WRAP_MODES)}")
        return Entry(clip, wrap=mode, reverse=reverse, mix=float(mix), curve=curve,
                     delay=float(delay), start=_finite(start, "start"),
                     _speed=_finite(speed, "speed"))

    # ----------------------------------------------------------------- control
    def play(self, clip: Clip | str, layer: int = 0, *, mix: float = 0.0,
             loop: bool | None = None, wrap: str | None = None, speed: float = 1.0,
             start: float = 0.0, reverse: bool = False, curve: str = "smooth") -> Entry:
        """Play `clip` on `layer` now, crossfading from what plays there (or from the layers
        below, on an idle layer) over `mix` seconds (0: cut). The layer's queue is cleared.

        The entry plays with the clip's own wrap (a ``clamp`` clip stops at its end, a
        ``pingpong`` one plays back and forth) unless the call says otherwise: wrap names
        the mode, or loop True / False means ``loop`` / ``clamp`` (wrap wins where both are
        given). speed scales this entry's time; start is the first play time."""
        lay = self.layer(layer)
        entry = self._entry(self._clip(clip), mix=mix, loop=loop, wrap=wrap, speed=speed,
                            start=start, reverse=reverse, curve=curve)
        lay.queue.clear()
        self._begin(lay, entry)
        return entry

    def queue(self, clip: Clip | str, layer: int = 0, *, mix: float = 0.0,
              delay: float | None = None, loop: bool | None = None, wrap: str | None = None,
              speed: float = 1.0, start: float = 0.0, reverse: bool = False,
              curve: str = "smooth") -> Entry:
        """Play `clip` on `layer` after what is playing or queued there: `delay` layer
        seconds after the previous entry began, by default when it completes its current
        loop (or its one play, for a clip that does not loop or has not begun); the
        crossfade of `mix` seconds starts then. wrap and loop as in :meth:`play`."""
        lay = self.layer(layer)
        prev = lay.queue[-1] if lay.queue else lay.current
        if prev is None:
            return self.play(clip, layer, mix=mix, loop=loop, wrap=wrap, speed=speed,
                             start=start, reverse=reverse, curve=curve)
        if delay is None:
            delay = _default_delay(prev, started=prev is lay.current)
        elif delay < 0 or not np.isfinite(delay):
            raise ValueError(f"delay {delay} s must be >= 0")
        entry = self._entry(self._clip(clip), mix=mix, loop=loop, wrap=wrap, speed=speed,
                            start=start, reverse=reverse, curve=curve, delay=delay)
        lay.queue.append(entry)
        return entry

    def stop(self, layer: int = 0, mix: float = 0.0) -> None:
        """Fade the layer out over `mix` seconds to the layers below it (its queue cleared)."""
        lay = self.layer(layer)
        lay.queue.clear()
        if lay.current is not None:
            self._begin(lay, self._entry(None, mix=mix, loop=False, wrap=None, speed=1.0,
                                         start=0.0, reverse=False, curve="smooth"))

    def seek(self, layer: int, time: float) -> None:
        """Jump the layer's playing entry to play time `time` seconds (no events between)."""
        entry = self.layer(layer).current
        if entry is None or entry.clip is None:
            raise ValueError(f"layer {layer} plays nothing to seek")
        entry.start, entry.elapsed, entry.fresh = _finite(time, "time"), Clock(), True

    def pause(self, layer: int | None = None, paused: bool = True) -> None:
        """Pause (or resume, paused=False) one layer, or the whole mixer."""
        if layer is None:
            self.paused = paused
        else:
            self.layer(layer).paused = paused

    @staticmethod
    def _begin(lay: Layer, entry: Entry) -> None:
        """Make `entry` the layer's playing entry, fading from what played (or, on a layer
        that played nothing, from the layers below) when it has a mix duration."""
        if entry.mix > 0.0:
            entry.previous = lay.current if lay.current is not None else Entry(None)
        else:
            entry.previous = None
        lay.current = entry

    # ----------------------------------------------------------------- time
    def update(self, dt: float) -> list[FiredEvent]:
        """Advance every layer by dt seconds (times the mixer's and the layer's time scale)
        and return the events crossed, in order per layer."""
        dt = _finite(dt, "dt")
        if dt < 0:
            raise ValueError(f"dt {dt} must be >= 0 (play backwards with a negative speed)")
        fired: list[FiredEvent] = []
        if not self.paused:
            for index, lay in self.layers.items():
                if not lay.paused:
                    self._advance_layer(index, lay, dt * self.time_scale * lay.time_scale,
                                        fired)
        for event in fired:
            for listener in self.listeners:
                listener(event)
        return fired

    def _advance_layer(self, index: int, lay: Layer, dt: float, fired: list[FiredEvent]
                       ) -> None:
        remaining = dt
        while lay.queue and lay.current is not None:
            nxt = lay.queue[0]
            need = max(0.0, nxt.delay - lay.current.age.value)
            if need > remaining:
                break
            self._advance_entry(index, lay.current, need, fired)
            remaining -= need
            lay.queue.popleft()
            self._begin(lay, nxt)
        if lay.current is not None:
            self._advance_entry(index, lay.current, remaining, fired)

    def _advance_entry(self, index: int, entry: Entry, dt: float, fired: list[FiredEvent]
                       ) -> None:
        """Advance the playing entry by dt layer seconds, collecting the events it crosses."""
        t0, fresh = entry.time, entry.fresh
        self._advance_quietly(entry, dt)
        clip = entry.clip
        if clip is not None and clip.events:
            for when, ev in crossings(clip.events, clip.duration, entry.wrap, entry.reverse,
                                      t0, entry.time, include_start=fresh):
                fired.append(FiredEvent(index, clip.name, ev, when))

    def _advance_quietly(self, entry: Entry, dt: float) -> None:
        """Advance an entry and the entries it fades from, without firing events (entries
        fading out keep playing)."""
        if entry.previous is not None:
            self._advance_quietly(entry.previous, dt)
            entry.mix_elapsed.add(dt)
            if entry.mix_elapsed.value >= entry.mix:
                entry.previous = None
        entry.elapsed.add(dt)
        entry.age.add(dt)
        entry.fresh = False

    # ----------------------------------------------------------------- pose
    def _sampler(self, clip: Clip) -> Sampler:
        """The mixer's prepared sampler of a clip (made on first use, kept)."""
        sampler = self._samplers.get(clip)
        if sampler is None:
            sampler = self._samplers[clip] = Sampler(clip)
        return sampler

    def _lerp(self, a: NDArray[np.float64], b: NDArray[np.float64],
              w: float | NDArray[np.float64], out: NDArray[np.float64] | None = None
              ) -> NDArray[np.float64]:
        """:func:`bones.anim.blend.blend_flat` of two rows (F,) by a weight or per-column
        weights (F,), into out (a new row by default; b itself may be out), by its kernel
        directly (one character: no broadcasting to work out)."""
        from bones.anim import _blend_kernels
        if out is None:
            out = np.empty_like(a)
        if isinstance(w, np.ndarray):
            _blend_kernels.lerp_rows(a.reshape(1, -1), b.reshape(1, -1), w.reshape(1, -1),
                                     self._rot0, self._rot1, self._quat, out.reshape(1, -1))
        else:
            _blend_kernels.lerp_row(a, b, w, self._rot0, self._rot1, self._quat, out)
        return out

    def _entry_flat(self, entry: Entry, below: NDArray[np.float64]) -> NDArray[np.float64]:
        """The entry's flat pose (F,) over `below` (the columns its clip does not key are
        below's), crossfaded from the entries it fades out of: a new row, or below itself
        for an entry without a clip."""
        if entry.clip is None:
            cur = below
        else:
            cur = self._sampler(entry.clip).sample_over(entry.time, _WRAP[entry.wrap],
                                                        entry.reverse, below,
                                                        np.empty_like(below))
        alpha = entry.alpha
        if entry.previous is None or alpha >= 1.0:
            return cur
        return self._lerp(self._entry_flat(entry.previous, below), cur, alpha,
                          None if cur is below else cur)

    def _columns(self, lay: Layer) -> float | NDArray[np.float64]:
        """The layer's weight, times its mask spread over the flat columns (kept while the
        mask stays the same array)."""
        if lay.mask is None:
            return lay.weight
        if self._mask_columns.get(id(lay), (None,))[0] is not lay.mask:
            self._mask_columns[id(lay)] = (lay.mask, column_weights(self.skeleton, lay.mask))
        return lay.weight * self._mask_columns[id(lay)][1]

    def pose_flat(self) -> NDArray[np.float64]:
        """The mixed pose as a flat row (F,) (see :mod:`bones.anim.packed`), the caller's to
        keep or change."""
        result = self._rest
        for lay in self.layers.values():
            if lay.current is None or lay.weight == 0.0:
                continue
            w = self._columns(lay)
            if lay.additive:
                ref = self._rest if lay.reference is None else flatten(lay.reference)
                result = add_flat(self.skeleton, result, self._entry_flat(lay.current, ref),
                                  ref, w)
            elif not isinstance(w, np.ndarray) and w == 1.0:  # blending by 1 gives the layer
                result = self._entry_flat(lay.current, result)
            else:
                result = self._lerp(result, self._entry_flat(lay.current, result), w)
        return result.copy() if result is self._rest else result

    def pose(self) -> Pose:
        """The mixed pose now (unbatched)."""
        return pose_view(self.skeleton, self.pose_flat(), ())

    # ----------------------------------------------------------------- morph weights
    def _entry_morphs(self, entry: Entry, below: dict[str, NDArray[np.float64]]
                      ) -> dict[str, NDArray[np.float64]]:
        """The entry's morph weights over `below` (meshes its clip does not animate keep
        below's), crossfaded from the entries it fades out of."""
        cur = dict(below)
        if entry.clip is not None and entry.clip.morph_tracks:
            cur.update(entry.clip.sample_morphs(entry.time, wrap=entry.wrap,
                                                reverse=entry.reverse))
        alpha = entry.alpha
        if entry.previous is None or alpha >= 1.0:
            return cur
        return _lerp_weights(self._entry_morphs(entry.previous, below), cur, alpha)

    def morphs(self) -> dict[str, NDArray[np.float64]]:
        """The mixed morph target weights now: {mesh: (T,)} for every mesh in
        :attr:`morph_defaults` or animated by a playing clip (see the module docstring)."""
        defaults = {k: v.copy() for k, v in self.morph_defaults.items()}
        result = defaults
        for lay in self.layers.values():
            if lay.current is None or lay.weight == 0.0:
                continue
            if lay.additive:
                layer = self._entry_morphs(lay.current, defaults)
                result = {**result, **{
                    k: _zeros_like(result, layer, k) + lay.weight
                    * (v - _zeros_like(defaults, layer, k)) for k, v in layer.items()}}
            else:
                result = _lerp_weights(result, self._entry_morphs(lay.current, result),
                                       lay.weight)
        return result

    # ----------------------------------------------------------------- slots
    def _entry_slots(self, entry: Entry, below: SlotState, layer: Any, threshold: float
                     ) -> SlotState:
        """The entry's slots over `below` (what its clip does not key is below's),
        crossfaded from the entries it fades out of."""
        cur = below if entry.clip is None else entry.clip.sample_slots(
            entry.time, layer, wrap=entry.wrap, reverse=entry.reverse, base=below)
        alpha = entry.alpha
        if entry.previous is None or alpha >= 1.0:
            return cur
        return mix_states(self._entry_slots(entry.previous, below, layer, threshold), cur,
                          alpha, threshold)

    def slots(self, layer: Any, *, skin: str | None = None, threshold: float = 0.5
              ) -> SlotState:
        """The mixed slots of `layer` (a :class:`bones.skin.SlotLayer`) now, over its setup
        pose, with `skin` active (see :meth:`bones.Clip.sample_slots`).

        Layers apply in increasing index, each over the ones below, its clips overriding
        only the slot channels they key. Colours and deform offsets crossfade and blend by
        the layer weight linearly; attachments and draw order switch, not blend: they come
        from the entry (or layer) whose share of the mix is at least `threshold` (during a
        crossfade, the old entry's until the new one's alpha reaches it; a layer under that
        weight leaves the ones below). Additive layers leave slots alone."""
        result = SlotState.setup(layer, skin)
        for lay in self.layers.values():
            if lay.current is None or lay.weight == 0.0 or lay.additive:
                continue
            top = self._entry_slots(lay.current, result, layer, threshold)
            result = mix_states(result, top, lay.weight, threshold)
        return result


def _finite(x: float, what: str) -> float:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{what} must be finite, got {x}")
    return x


def _default_delay(prev: Entry, started: bool) -> float:
    """Layer seconds after `prev` began at which it completes its current loop (or play)."""
    age = prev.age.value if started else 0.0
    rate = abs(prev.speed)
    if prev.clip is None or prev.clip.duration <= 0.0 or rate == 0.0:
        return age
    t = prev.time
    if prev.wrap == "clamp":
        rest = max(prev.clip.duration - t, 0.0) if prev.speed > 0 else max(t, 0.0)
    else:
        cycle = prev.clip.duration * (2.0 if prev.wrap == "pingpong" else 1.0)
        if prev.speed > 0:
            rest = cycle * (np.floor(t / cycle) + 1.0) - t
        else:
            rest = t - cycle * (np.ceil(t / cycle) - 1.0)
    return age + rest / rate


def _zeros_like(weights: dict[str, NDArray[np.float64]], other: dict[str, NDArray[np.float64]],
                mesh: str) -> NDArray[np.float64]:
    """weights[mesh], or zeros of other[mesh]'s shape where weights has no such mesh."""
    found = weights.get(mesh)
    return np.zeros_like(other[mesh]) if found is None else found


def _lerp_weights(a: dict[str, NDArray[np.float64]], b: dict[str, NDArray[np.float64]],
                  alpha: float) -> dict[str, NDArray[np.float64]]:
    """(1 - alpha) a + alpha b per mesh of either (a mesh missing from one weighs 0 there);
    ValueError where one mesh has different numbers of weights in a and b."""
    out = {}
    for mesh in {**a, **b}:
        x, y = _zeros_like(a, b, mesh), _zeros_like(b, a, mesh)
        if x.shape != y.shape:
            raise ValueError(f"mesh {mesh!r}: {x.shape[-1]} morph weights in one clip, "
                             f"{y.shape[-1]} in another")
        out[mesh] = x + (y - x) * alpha
    return out
