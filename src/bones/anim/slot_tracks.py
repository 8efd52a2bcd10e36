"""Slot timelines: attachment switches, slot colours, draw order; and the sampled
:class:`SlotState` of a clip's slots at one time.

A :class:`SlotTrack` keys one channel of one slot: ``attachment`` (names, switched stepwise
at the keys), ``rgba``, ``rgb``, ``alpha`` (colour components 0..1) or ``dark`` (the RGB
dark colour of two-colour tint). Colour keys interpolate with the per-segment curves of
bone tracks (:mod:`bones.anim.curves`: ``step``, ``linear``, the easings and ``bezier``),
and Bézier control points may be given per component, as Spine keys colour channels.
A :class:`DrawOrderTrack` keys whole draw orders, stepwise. Before its first key a track
holds its first value, after its last key its last value (as bone tracks do).

Slots are named by index or name in a :class:`bones.skin.SlotLayer`; the layer is only
read here (its ``slots``, ``skins``, ``slot_index``, ``has_attachment``, ``attachment``
and ``skin_of``), so the anim layer stays below the skin layer.
"""

from __future__ import annotations

import bisect
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim import curves
from bones.anim.track import _bezier, _codes, _frozen, checked_times

if TYPE_CHECKING:
    from bones.anim.deform import DeformTrack

#: Slot channels -> the columns they key of a slot's 7 colour numbers (r, g, b, a, then
#: the dark r, g, b); ``attachment`` keys names instead.
SLOT_CHANNELS: dict[str, tuple[int, ...]] = {
    "attachment": (), "rgba": (0, 1, 2, 3), "rgb": (0, 1, 2), "alpha": (3,),
    "dark": (4, 5, 6)}
#: Curves slot and deform tracks take: everything but the two cubic ones, which need
#: tangents.
SLOT_CURVES = tuple(n for n in curves.NAMES if n not in ("smooth", "hermite"))
#: Colour numbers per slot in the packed form: RGBA then the dark RGB.
COLOR_COLUMNS = 7


def check_curves(interpolation: str | Sequence[str], bezier: ArrayLike | None, k: int,
                 width: int, where: str) -> tuple[NDArray[np.int8], NDArray[np.float64] | None]:
    """The per-segment curve codes (K-1,) and Bézier control points (K-1, width, 4) (None
    where no segment is a Bézier) of a slot or deform track, checked as bone tracks check
    them; bezier may be (4,), (K-1, 4) or, one curve per component, (K-1, width, 4)."""
    codes = _codes(interpolation, k, where)
    cubic = (codes == curves.SMOOTH) | (codes == curves.HERMITE)
    if cubic.any():
        raise ValueError(f"{where} key {int(np.flatnonzero(cubic)[0])}: curve "
                         f"{curves.NAMES[codes[cubic][0]]!r} is for bone tracks; slot and "
                         f"deform tracks take {', '.join(SLOT_CURVES)}")
    if bezier is None:
        _bezier(None, codes, where)
        return codes, None
    b = np.array(bezier, dtype=np.float64)
    segments = len(codes)
    if b.ndim == 3:
        if b.shape != (segments, width, 4):
            raise ValueError(f"{where}: bezier must have shape ({segments}, 4), (4,) or, per "
                             f"component, ({segments}, {width}, 4), got {b.shape}")
        per = np.stack([_bezier(b[:, c], codes, f"{where} component {c}")
                        for c in range(width)], axis=1)
    else:
        per = np.repeat(_bezier(b, codes, where)[:, None, :], width, axis=1)
    per.setflags(write=False)
    return codes, per


def ease(codes: NDArray[np.int8], u: NDArray[np.float64], bez: NDArray[np.float64] | None
         ) -> NDArray[np.float64]:
    """Curve weights w(u) (N,) of segments with codes (N,) at normalised times u (N,), bez
    (N, 4) their control points (None where no segment is a Bézier)."""
    if bez is None:
        bez = np.zeros((len(codes), 4))
    return curves.ease_weights(codes, u, bez)


class SlotTrack:
    """Keys of one channel of one slot.

    slot: the slot's index or name in the layer it is sampled with. channel: one of
    :data:`SLOT_CHANNELS`. times: (K,) seconds, >= 0, strictly increasing.
    values: ``attachment``: K names (str, or None for no attachment); ``rgba`` (K, 4),
    ``rgb`` (K, 3), ``dark`` (K, 3), ``alpha`` (K,) or (K, 1): numbers in 0..1.
    interpolation: one curve name of :data:`SLOT_CURVES`, or K-1 of them (one per segment;
    K accepted, the last unused); attachments always step. bezier: control points (cx1,
    cy1, cx2, cy2) of the ``bezier`` segments: (4,), (K-1, 4), or per component (K-1, C,
    4); kept as ``bezier`` (K-1, C, 4) or None.
    Bad input raises ValueError naming the slot, the channel and the key.
    """

    __slots__ = ("bezier", "channel", "codes", "slot", "times", "values")

    def __init__(self, slot: str | int, channel: str, times: ArrayLike,
                 values: ArrayLike | Sequence[str | None],
                 interpolation: str | Sequence[str] = "linear", *,
                 bezier: ArrayLike | None = None) -> None:
        self.slot = slot
        self.channel = channel
        where = f"slot {slot!r} channel {channel!r}"
        if channel not in SLOT_CHANNELS:
            raise ValueError(f"{where}: unknown slot channel; known: "
                             + ", ".join(SLOT_CHANNELS))
        self.times = checked_times(times, where)
        k = len(self.times)
        if channel == "attachment":
            names = list(values)  # type: ignore[arg-type]
            if len(names) != k:
                raise ValueError(f"{where}: {len(names)} attachment names for {k} keys")
            bad = next((i for i, n in enumerate(names) if n is not None
                        and not isinstance(n, str)), None)
            if bad is not None:
                raise ValueError(f"{where} key {bad}: an attachment name is a string or "
                                 f"None, got {names[bad]!r}")
            self.values: Any = tuple(names)
            self.codes = np.full(max(k - 1, 0), curves.STEP, dtype=np.int8)
            self.bezier = None
            return
        width = len(SLOT_CHANNELS[channel])
        v = _frozen(values)
        if v.ndim == 1 and width == 1:
            v = v[:, None]
        if v.shape != (k, width):
            raise ValueError(f"{where}: values must have shape ({k}, {width}) for {k} key(s), "
                             f"got {v.shape}")
        outside = ~(np.isfinite(v) & (v >= 0.0) & (v <= 1.0))
        if outside.any():
            key = int(np.argwhere(outside)[0, 0])
            raise ValueError(f"{where} key {key}: colour {v[key].tolist()} must lie in 0..1")
        v.setflags(write=False)
        self.values = v
        self.codes, self.bezier = check_curves(interpolation, bezier, k, width, where)

    @property
    def width(self) -> int:
        """C, the numbers per key (0 for attachment names)."""
        return len(SLOT_CHANNELS[self.channel])

    @property
    def key_count(self) -> int:
        """K, the number of keys."""
        return len(self.times)

    @property
    def end(self) -> float:
        """The time of the last key, seconds."""
        return float(self.times[-1])

    @property
    def interpolation(self) -> tuple[str, ...]:
        """The curve name of every segment, (K-1,)."""
        return tuple(curves.NAMES[c] for c in self.codes)

    @property
    def nbytes(self) -> int:
        """Bytes of the track's arrays."""
        arrays = [self.times, self.codes, self.bezier]
        if self.channel != "attachment":
            arrays.append(self.values)
        return sum(a.nbytes for a in arrays if a is not None)

    def __repr__(self) -> str:
        return f"SlotTrack({self.slot!r}, {self.channel!r}, keys={self.key_count})"


class DrawOrderTrack:
    """Keys of the whole draw order, switched stepwise: times (K,) seconds, orders (K, S)
    int, row k the slot index drawn at each place from key k on (a permutation of
    0..S-1; S must be the layer's slot count)."""

    __slots__ = ("orders", "times")

    def __init__(self, times: ArrayLike, orders: ArrayLike) -> None:
        where = "draw order"
        self.times = checked_times(times, where)
        try:
            o = np.array(orders, dtype=np.int64)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"{where}: orders must be slot indices (K, S)") from None
        if o.ndim != 2 or len(o) != len(self.times):
            raise ValueError(f"{where}: orders must have shape ({len(self.times)}, S), got "
                             f"{o.shape}")
        expect = np.arange(o.shape[1])
        bad = np.flatnonzero((np.sort(o, axis=1) != expect).any(axis=1))
        if bad.size:
            raise ValueError(f"{where} key {int(bad[0])}: {o[bad[0]].tolist()} is not a "
                             f"permutation of the slots 0..{o.shape[1] - 1}")
        o.setflags(write=False)
        self.orders = o

    @property
    def n_slots(self) -> int:
        """S, the slots each order places."""
        return self.orders.shape[1]

    @property
    def key_count(self) -> int:
        return len(self.times)

    @property
    def end(self) -> float:
        return float(self.times[-1])

    @property
    def nbytes(self) -> int:
        return self.times.nbytes + self.orders.nbytes

    def __repr__(self) -> str:
        return f"DrawOrderTrack(keys={self.key_count}, slots={self.n_slots})"


@dataclass
class SlotState:
    """The slots of a layer at one time.

    attachments: (S,) the attachment name each slot shows, or None; colors (S, 4) RGBA
    0..1; dark (S, 3) the two-colour tint's dark RGB (0 for slots without one, which is
    plain tinting); order (S,) int, the slot index drawn at each place (first drawn
    first); deform {(slot index, attachment name): offsets (V, 2)} added to a mesh's
    bind positions before skinning; skin: the skin attachments are looked up in (None:
    the default skin).
    """

    attachments: list[str | None]
    colors: NDArray[np.float64]
    dark: NDArray[np.float64]
    order: NDArray[np.int64]
    deform: dict[tuple[int, str], NDArray[np.float64]] = field(default_factory=dict)
    skin: str | None = None

    @classmethod
    def setup(cls, layer: Any, skin: str | None = None) -> SlotState:
        """The setup pose of a :class:`bones.skin.SlotLayer`'s slots (a new state, made
        from one kept per layer)."""
        kept = _SETUP.get(layer)
        if kept is None:
            slots = layer.slots
            colors = np.array([s.color for s in slots], dtype=np.float64).reshape(-1, 4)
            dark = np.array([s.dark or (0.0, 0.0, 0.0) for s in slots],
                            dtype=np.float64).reshape(-1, 3)
            kept = _SETUP[layer] = cls([s.attachment for s in slots], colors, dark,
                                       np.arange(len(slots), dtype=np.int64), {})
        out = kept.copy()
        out.skin = skin
        return out

    def copy(self) -> SlotState:
        """A copy whose arrays and containers may be changed freely."""
        return SlotState(list(self.attachments), self.colors.copy(), self.dark.copy(),
                         self.order.copy(), dict(self.deform), self.skin)


#: The setup state of each layer, copied by :meth:`SlotState.setup`.
_SETUP: weakref.WeakKeyDictionary[Any, SlotState] = weakref.WeakKeyDictionary()


# ------------------------------------------------------------------------- sampling
class _Keys:
    """The key times of many tracks in one flat array: track i's keys are
    ``flat[start[i] : start[i] + count[i]]``."""

    def __init__(self, times: Sequence[NDArray[np.float64]]) -> None:
        self.count = np.array([len(t) for t in times], dtype=np.int64)
        self.start = np.cumsum(self.count) - self.count
        self.flat = np.concatenate(times) if times else np.zeros(0)

    def keys_at(self, t: float) -> NDArray[np.int64]:
        """Per track, the flat index of the last key at or before t (the first key before
        it): the key a stepped track shows."""
        passed = np.add.reduceat(self.flat <= t, self.start)
        return self.start + np.maximum(passed - 1, 0)


class SlotTimelines:
    """A clip's slot, draw-order and deform tracks, packed for sampling at one time.

    Colour tracks: every key's numbers in one (N, 4) array, every segment's curve code and
    per-component control points in flat arrays; one call evaluates all of them. Slot
    names are resolved (and the tracks checked) once per layer.
    """

    def __init__(self, name: str, slot_tracks: Sequence[SlotTrack],
                 draw_order: DrawOrderTrack | None, deform_tracks: Sequence[DeformTrack]
                 ) -> None:
        self.name = name
        self.color_tracks = [t for t in slot_tracks if t.channel != "attachment"]
        self.attachment_tracks = [t for t in slot_tracks if t.channel == "attachment"]
        self.draw_order = draw_order
        self.deform_tracks = tuple(deform_tracks)
        ct = self.color_tracks
        self._keys = _Keys([t.times for t in ct])
        self._att_keys = _Keys([t.times for t in self.attachment_tracks])
        self._att_names = [n for t in self.attachment_tracks for n in t.values]
        n = len(self._keys.flat)
        #: per flat key: its numbers (padded to 4), and the curve code and per-component
        #: control points of the segment it starts (step for a track's last key)
        self._vals = np.zeros((n, 4))
        self._code = np.full(n, curves.STEP, dtype=np.int8)
        self._bez = np.zeros((n, 4, 4))
        for i, t in enumerate(ct):
            k0, segs = int(self._keys.start[i]), len(t.codes)
            self._vals[k0: k0 + t.key_count, : t.width] = t.values
            self._code[k0: k0 + segs] = t.codes
            if t.bezier is not None:
                self._bez[k0: k0 + segs, : t.width] = t.bezier
        self._order_times = [] if draw_order is None else draw_order.times.tolist()
        self._plans: weakref.WeakKeyDictionary[Any, _Plan] = weakref.WeakKeyDictionary()

    def plan(self, layer: Any) -> _Plan:
        """The tracks resolved against `layer` (checked once; kept while the layer lives)."""
        p = self._plans.get(layer)
        if p is None:
            p = self._plans[layer] = _Plan(self, layer)
        return p

    def sample_over(self, t: float, layer: Any, base: SlotState) -> SlotState:
        """The state at clip-local time t seconds: what the tracks key, over `base` (which
        is left as it is) for everything they do not."""
        plan = self.plan(layer)
        out = base.copy()
        if self.color_tracks:
            from bones.anim._slot_kernels import sample_colors

            k = self._keys
            sample_colors(t, k.flat, k.start, k.count, self._vals, self._code, self._bez,
                          plan.color_dst, plan.dark_dst, out.colors.reshape(-1),
                          out.dark.reshape(-1))
        if self.attachment_tracks:
            index = self._att_keys.keys_at(t)
            for slot, k in zip(plan.attachment_slots.tolist(), index.tolist(), strict=True):
                out.attachments[slot] = self._att_names[k]
        if self.draw_order is not None:
            k = max(bisect.bisect_right(self._order_times, t) - 1, 0)
            out.order = self.draw_order.orders[k].copy()
        for key, track in plan.deforms(layer, base.skin):
            out.deform[key] = track.sample(t)
        return out

class _Plan:
    """A clip's slot timelines resolved against one layer: slot ids, the flat indices of
    the colour numbers each colour track writes, and the deform tracks' keys."""

    def __init__(self, tl: SlotTimelines, layer: Any) -> None:
        n = len(layer.slots)
        where = f"clip {tl.name!r}"
        seen: dict[tuple[int, int], str] = {}
        index, valid = [], []
        for i, track in enumerate(tl.color_tracks):
            slot = _slot(layer, track.slot, f"{where} slot track {i}")
            for c, col in enumerate(SLOT_CHANNELS[track.channel]):
                other = seen.get((slot, col))
                if other is not None:
                    raise ValueError(f"{where} slot {layer.slots[slot].name!r} channel "
                                     f"{track.channel!r}: keys the same colour component as "
                                     f"its {other!r} track")
                seen[(slot, col)] = track.channel
                index.append((slot, col))
                valid.append((i, c))
        #: (T, 4) the flat index into the (S, 4) colours and the (S, 3) dark colours each
        #: component of each colour track is written to, -1 where it is not
        self.color_dst = np.full((len(tl.color_tracks), 4), -1, dtype=np.int64)
        self.dark_dst = np.full((len(tl.color_tracks), 4), -1, dtype=np.int64)
        for (slot, col), (track, c) in zip(index, valid, strict=True):
            if col < 4:
                self.color_dst[track, c] = slot * 4 + col
            else:
                self.dark_dst[track, c] = slot * 3 + col - 4
        slots = []
        for i, track in enumerate(tl.attachment_tracks):
            slot = _slot(layer, track.slot, f"{where} attachment track {i}")
            if slot in slots:
                raise ValueError(f"{where} slot {layer.slots[slot].name!r}: two attachment "
                                 "tracks")
            for k, name in enumerate(track.values):
                if name is not None and not layer.has_attachment(slot, name):
                    raise ValueError(f"{where} slot {layer.slots[slot].name!r} channel "
                                     f"'attachment' key {k}: attachment {name!r} is in no "
                                     "skin")
            slots.append(slot)
        self.attachment_slots = np.array(slots, dtype=np.int64)
        if tl.draw_order is not None and tl.draw_order.n_slots != n:
            raise ValueError(f"{where}: draw order keys place {tl.draw_order.n_slots} slots, "
                             f"the layer has {n}")
        #: (slot, attachment) -> {skin name: its deform track}
        self.deform_tracks: dict[tuple[int, str], dict[str, DeformTrack]] = {}
        for i, track in enumerate(tl.deform_tracks):
            slot = _slot(layer, track.slot, f"{where} deform track {i}")
            label = (f"{where} deform of slot {layer.slots[slot].name!r} attachment "
                     f"{track.attachment!r} skin {track.skin!r}")
            if track.skin not in layer.skins:
                raise ValueError(f"{label}: no such skin")
            att = layer.skins[track.skin].get((slot, track.attachment))
            if att is None or type(att).__name__ != "MeshAttachment":
                raise ValueError(f"{label}: the skin has no mesh attachment of that name")
            tracks = self.deform_tracks.setdefault((slot, track.attachment), {})
            if track.skin in tracks:
                raise ValueError(f"{label}: two deform tracks")
            tracks[track.skin] = track
        self._by_skin: dict[str | None, list[tuple[tuple[int, str], DeformTrack]]] = {}

    def deforms(self, layer: Any, skin: str | None
                ) -> list[tuple[tuple[int, str], DeformTrack]]:
        """((slot, attachment), track) of each deformed attachment under active skin `skin`:
        the track of the skin the attachment resolves to (the skin's own where it has the
        attachment, else the default skin's)."""
        found = self._by_skin.get(skin)
        if found is None:
            found = self._by_skin[skin] = [
                (key, tracks[owner]) for key, tracks in self.deform_tracks.items()
                if (owner := layer.skin_of(key[0], key[1], skin)) in tracks]
        return found


def _slot(layer: Any, slot: str | int, where: str) -> int:
    try:
        return layer.slot_index(slot)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def mix_states(a: SlotState, b: SlotState, weight: float, threshold: float = 0.5
               ) -> SlotState:
    """`b` shown over `a` by `weight` 0..1: colours and deform offsets interpolate
    linearly (an attachment deformed in only one of them counts zero offsets in the other);
    attachments and the draw order are `b`'s where weight >= threshold, else `a`'s (the
    entry that dominates the mix decides, as Spine's attachment and draw-order mix
    thresholds do)."""
    if weight >= 1.0:
        return b
    out = a.copy()
    out.colors = a.colors + (b.colors - a.colors) * weight
    out.dark = a.dark + (b.dark - a.dark) * weight
    for key in {**a.deform, **b.deform}:
        x, y = a.deform.get(key), b.deform.get(key)
        if x is None:
            x = np.zeros_like(y)
        if y is None:
            y = np.zeros_like(x)
        out.deform[key] = x + (y - x) * weight
    if weight >= threshold:
        out.attachments, out.order = list(b.attachments), b.order.copy()
    out.skin = b.skin
    return out
