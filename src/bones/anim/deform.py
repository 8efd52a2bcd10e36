"""`DeformTrack`: free-form deformation keys of one mesh attachment.

Each key holds an offset (V, 2) for every vertex of the mesh, in the mesh's bind
coordinates (the positions of its :class:`bones.Skin`); the sampled offset is added to the
bind positions before skinning. Readers of formats that key offsets per bone influence
convert them to this. Offsets interpolate with the per-segment curves of bone tracks
(:mod:`bones.anim.curves`, one curve per segment for all vertices).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim import curves
from bones.anim.slot_tracks import check_curves, ease
from bones.anim.track import _frozen, checked_times


class DeformTrack:
    """Keys of the vertex offsets of one mesh attachment.

    slot: the slot's index or name; attachment: the mesh attachment's name; skin: the skin
    holding that attachment (``default`` by default). times: (K,) seconds, >= 0, strictly
    increasing. offsets: (K, V, 2) finite. interpolation and bezier as for
    :class:`bones.anim.slot_tracks.SlotTrack` (bezier (4,) or (K-1, 4); kept as (K-1, 1, 4)
    or None).
    Bad input raises ValueError naming the slot, the attachment and the key.
    """

    __slots__ = ("attachment", "bezier", "codes", "offsets", "skin", "slot", "times")

    def __init__(self, slot: str | int, attachment: str, times: ArrayLike,
                 offsets: ArrayLike, interpolation: str | Sequence[str] = "linear", *,
                 skin: str = "default", bezier: ArrayLike | None = None) -> None:
        self.slot = slot
        self.attachment = str(attachment)
        self.skin = str(skin)
        where = f"deform of slot {slot!r} attachment {self.attachment!r}"
        self.times = checked_times(times, where)
        k = len(self.times)
        off = _frozen(offsets)
        if off.ndim != 3 or off.shape[0] != k or off.shape[2] != 2:
            raise ValueError(f"{where}: offsets must have shape ({k}, V, 2) for {k} key(s), "
                             f"got {off.shape}")
        bad = ~np.isfinite(off)
        if bad.any():
            key, vertex = (int(i) for i in np.argwhere(bad)[0, :2])
            raise ValueError(f"{where} key {key}: offset of vertex {vertex} is not finite")
        off.setflags(write=False)
        self.offsets = off
        self.codes, self.bezier = check_curves(interpolation, bezier, k, 1, where)

    @property
    def n_vertices(self) -> int:
        """V, the mesh's vertex count."""
        return self.offsets.shape[1]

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
        return sum(a.nbytes for a in (self.times, self.offsets, self.codes, self.bezier)
                   if a is not None)

    def __repr__(self) -> str:
        return (f"DeformTrack({self.slot!r}, {self.attachment!r}, skin={self.skin!r}, "
                f"keys={self.key_count}, vertices={self.n_vertices})")

    def sample(self, t: float) -> NDArray[np.float64]:
        """The offsets (V, 2) at time t seconds (held before the first and after the last
        key)."""
        times = self.times
        k = len(times)
        passed = int(np.searchsorted(times, t, side="right"))
        if k == 1 or passed == 0 or passed >= k:
            return self.offsets[0 if passed == 0 else -1].copy()
        seg = passed - 1
        u = (t - times[seg]) / (times[seg + 1] - times[seg])
        code = self.codes[seg]
        if code == curves.LINEAR:
            w = u
        elif code == curves.STEP:
            w = 0.0
        else:
            bez = None if self.bezier is None else self.bezier[seg: seg + 1, 0]
            w = float(ease(self.codes[seg: seg + 1], np.array([u]), bez)[0])
        a, b = self.offsets[seg], self.offsets[seg + 1]
        return a + (b - a) * w
