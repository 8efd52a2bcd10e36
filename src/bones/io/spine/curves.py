"""Spine's key curves as bones' per-segment curves: stepped, linear and Bézier.

Spine 4.x writes a key's ``curve`` (the curve from that key to the next) as ``"stepped"``,
absent (linear), or an array of four numbers per value of the timeline, ``cx1, cy1, cx2,
cy2``: the two Bézier handles in ABSOLUTE time (seconds) and value (the timeline's own
units). bones' Bézier segments are normalised (time and value of the segment mapped to
[0, 1]), so each handle becomes ``((cx - t0) / (t1 - t0), (cy - v0) / (v1 - v0))``: the same
cubic, exactly (up to rounding). A segment whose two keys hold the same value but whose
handles do not (a bump that returns) has no normalised form; it is split with de
Casteljau's construction at a parameter where the value differs into two Bézier segments
that are, together, the same curve exactly (one key is added).

Spine 3.8 writes ``"curve": "stepped"`` or ``"curve": cx1`` with ``c2``, ``c3``, ``c4`` (cy1,
cx2, cy2; defaults 0, 1, 1), already normalised, one curve for every value of the key.

Handles outside their segment's time span (which Spine's editor does not make) are clamped
into it with a warning.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.anim.curves import BEZIER, LINEAR, NAMES, STEP
from bones.io.spine.document import Document


@dataclass(frozen=True)
class Curves:
    """Keys of one value with bones' segment curves: times (K,), values (K,), codes (K-1,)
    of :mod:`bones.anim.curves`, bezier (K-1, 4) normalised control points (zeros where the
    segment is not Bézier)."""

    times: NDArray[np.float64]
    values: NDArray[np.float64]
    codes: NDArray[np.int8]
    bezier: NDArray[np.float64]

    @property
    def interpolation(self) -> list[str]:
        """The curve name of every segment."""
        return [NAMES[c] for c in self.codes.tolist()]

    def same_curves(self, other: Curves) -> bool:
        """Whether `other` has the same key times and segment curves."""
        return (np.array_equal(self.times, other.times)
                and np.array_equal(self.codes, other.codes)
                and np.array_equal(self.bezier, other.bezier))


def key_curves(doc: Document, keys: list[dict[str, Any]], where: str, width: int,
               ) -> tuple[NDArray[np.int8], NDArray[np.float64], bool]:
    """The curve of every segment between `keys` (K JSON objects) of a timeline of `width`
    values: codes (K-1,), handles (K-1, width, 4) and whether they are absolute (4.x) or
    normalised (3.8). FormatError names the key for a curve of the wrong kind or length."""
    segments = max(len(keys) - 1, 0)
    codes = np.full(segments, LINEAR, dtype=np.int8)
    handles = np.zeros((segments, width, 4))
    for k in range(segments):
        key = keys[k]
        curve = key.get("curve")
        at = f"{where}[{k}].curve"
        if curve is None:
            continue
        if curve == "stepped":
            codes[k] = STEP
        elif doc.v4:
            if not isinstance(curve, list):
                raise doc.error(at, f"expected \"stepped\" or {4 * width} numbers (cx1, cy1, "
                                f"cx2, cy2 per value), got {str(curve)[:40]!r}")
            handles[k] = doc.numbers(curve, at, 4 * width).reshape(width, 4)
            codes[k] = BEZIER
        elif type(curve) in (int, float) and not isinstance(curve, bool):
            c = [doc.num(key, "curve", 0.0, f"{where}[{k}]"),
                 doc.num(key, "c2", 0.0, f"{where}[{k}]"),
                 doc.num(key, "c3", 1.0, f"{where}[{k}]"),
                 doc.num(key, "c4", 1.0, f"{where}[{k}]")]
            handles[k] = c
            codes[k] = BEZIER
        else:
            raise doc.error(at, "expected \"stepped\" or a number (Spine 3.8's cx1, with c2, "
                            f"c3, c4), got {str(curve)[:40]!r}")
    return codes, handles, doc.v4


def normalised(doc: Document, times: NDArray[np.float64], values: NDArray[np.float64],
               codes: NDArray[np.int8], handles: NDArray[np.float64], absolute: bool,
               where: str, split: bool = True) -> Curves:
    """One value's keys (times (K,), values (K,) in the file's units) and segment curves
    (codes (K-1,), handles (K-1, 4) as :func:`key_curves` gives them) as bones' curves.

    split: split the Bézier segments between equal values that rise and return (a key is
    added); where False (a value sharing its key times with others: a colour), such a
    segment becomes linear, with a warning."""
    if not absolute:
        return Curves(times, values, codes, np.where((codes == BEZIER)[:, None], handles,
                                                     0.0))
    t0, t1, v0, v1 = times[:-1], times[1:], values[:-1], values[1:]
    bez = codes == BEZIER
    h = handles.copy()
    span = t1 - t0
    outside = bez & ((h[:, 0] < t0) | (h[:, 0] > t1) | (h[:, 2] < t0) | (h[:, 2] > t1))
    if outside.any():
        doc.warn(f"{where}[{int(np.flatnonzero(outside)[0])}].curve", "Bézier handles outside "
                 "the segment's time span were clamped into it")
        h[:, 0] = np.clip(h[:, 0], t0, t1)
        h[:, 2] = np.clip(h[:, 2], t0, t1)
    flat = bez & (v1 == v0)
    straight = flat & (h[:, 1] == v0) & (h[:, 3] == v0)
    codes = np.where(straight, LINEAR, codes).astype(np.int8)
    bump = flat & ~straight
    if bump.any() and not split:
        doc.warn(f"{where}[{int(np.flatnonzero(bump)[0])}].curve", "a Bézier curve that "
                 "leaves and returns to one value between two keys of a colour cannot be "
                 "kept; it was made linear")
        codes = np.where(bump, LINEAR, codes).astype(np.int8)
    elif bump.any():
        times, values, codes, h, span = _split(times, values, codes, h, bump)
        t0, v0, v1 = times[:-1], values[:-1], values[1:]
    bez = codes == BEZIER
    safe_span = np.where(bez, span, 1.0)
    rise = np.where(bez, v1 - v0, 1.0)
    out = np.zeros((len(codes), 4))
    out[:, 0] = (h[:, 0] - t0) / safe_span
    out[:, 1] = (h[:, 1] - v0) / rise
    out[:, 2] = (h[:, 2] - t0) / safe_span
    out[:, 3] = (h[:, 3] - v0) / rise
    out = np.where(bez[:, None], out, 0.0)
    out[:, 0::2] = np.clip(out[:, 0::2], 0.0, 1.0)  # rounding at the ends of the span
    return Curves(times, values, codes, out)


def _split(times: NDArray[np.float64], values: NDArray[np.float64], codes: NDArray[np.int8],
           h: NDArray[np.float64], split: NDArray[np.bool_]) -> tuple[NDArray, ...]:
    """Split each segment in `split` (whose keys hold one value) in two by de Casteljau at
    s = 1/2 (or 1/3 where the value at 1/2 equals the keys'): new keys, codes, handles."""
    k = np.flatnonzero(split)
    p0 = np.stack([times[k], values[k]], axis=-1)
    p1 = h[k, 0:2]
    p2 = h[k, 2:4]
    p3 = np.stack([times[k + 1], values[k + 1]], axis=-1)
    half = 0.125 * (p0 + 3 * p1 + 3 * p2 + p3)[:, 1]
    s = np.where(half == values[k], 1.0 / 3.0, 0.5)[:, None]
    a, b, c = p0 + s * (p1 - p0), p1 + s * (p2 - p1), p2 + s * (p3 - p2)
    d, e = a + s * (b - a), b + s * (c - b)
    mid = d + s * (e - d)
    left = np.concatenate([a, d], axis=1)
    right = np.concatenate([e, c], axis=1)
    h = h.copy()
    h[k] = left
    h = np.insert(h, k + 1, right, axis=0)
    codes = np.insert(codes, k + 1, BEZIER)
    times = np.insert(times, k + 1, mid[:, 0])
    values = np.insert(values, k + 1, mid[:, 1])
    return times, values, codes, h, times[1:] - times[:-1]
