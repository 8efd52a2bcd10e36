"""Which clip events a stretch of play time crosses: exactly once per crossing."""

from __future__ import annotations

import math
from collections.abc import Sequence

from bones.anim.clip import Event, local_time


def _base_points(e: float, duration: float, wrap: str, reverse: bool
                 ) -> tuple[list[float], float | None]:
    """Play times (within one period) where clip-local time equals e, and the period."""
    if duration <= 0.0 or wrap == "clamp":
        return [duration - e if reverse else e], None
    if wrap == "loop":
        return [duration - e if reverse else e], duration
    points = [duration - e, duration + e] if reverse else [e, 2.0 * duration - e]
    if points[0] == points[1] or abs(points[1] - points[0]) == 2.0 * duration:
        points = points[:1]
    return points, 2.0 * duration


def crossings(events: Sequence[Event], duration: float, wrap: str, reverse: bool,
              t0: float, t1: float, include_start: bool = False) -> list[tuple[float, Event]]:
    """The (play time, event) pairs crossed going from play time t0 to t1, in play order.

    Forward (t1 > t0) counts points in (t0, t1], backward in [t1, t0); include_start also
    counts a point at t0 itself where the clip shows the event's time there (the first update
    of a clip fires the events at its start; a looping clip's event at its end time fires at
    the end of each loop, not at the start).
    A looping clip crosses each event once per loop, so a step over n loops fires it n times.
    """
    if t1 == t0 and not include_start:
        return []
    lo, hi = min(t0, t1), max(t0, t1)
    forward = t1 >= t0
    shown = float(local_time(t0, duration, wrap, reverse)) if include_start else None
    found: list[tuple[float, int, Event]] = []
    for order, ev in enumerate(events):
        points, period = _base_points(ev.time, duration, wrap, reverse)
        for b in points:
            if period is None:
                candidates = [b]
            else:
                first = math.floor((lo - b) / period) - 1
                last = math.floor((hi - b) / period) + 1
                candidates = [b + n * period for n in range(first, last + 1)]
            for p in candidates:
                inside = lo < p < hi or (p == t1 and t1 != t0)
                if inside or (p == t0 and shown == ev.time):
                    found.append((p, order, ev))
    found.sort(key=lambda x: (x[0] if forward else -x[0], x[1]))
    return [(p, ev) for p, _, ev in found]
