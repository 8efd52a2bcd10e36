"""DragonBones timelines as bones key arrays: times in seconds, values, a curve per segment.

A timeline's frames become keys at their start frames over the frame rate. Each segment gets
the bones curve of its frame's tween (:mod:`bones.io.dragonbones.curves`); a curve of several
Bézier segments adds a key at each joint. A last frame that starts before the animation's end
and tweens (in a looping animation) gains a key at the end with the first frame's value: in
DragonBones it tweens into the first frame. Of frames that start together (a duration of 0)
the last one is kept, as a jump.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bones.io.dragonbones.curves import segment_curve, split_curve
from bones.io.dragonbones.document import Timeline


@dataclass(frozen=True)
class Keys:
    """Key times (K,) seconds, values (K, C), interpolation names (K-1,) and Bézier controls
    (K-1, 4) (rows of segments that are not ``bezier`` hold the linear (0, 0, 1, 1))."""

    times: NDArray[np.float64]
    values: NDArray[np.float64]
    interpolation: tuple[str, ...]
    bezier: NDArray[np.float64]

    @property
    def curved(self) -> bool:
        """Whether any segment is a Bézier (the track then needs `bezier`)."""
        return "bezier" in self.interpolation


def timeline_keys(timeline: Timeline, rate: float, duration: int,
                  end_value: NDArray[np.float64] | None = None) -> Keys:
    """The keys of `timeline` at `rate` frames per second in an animation of `duration`
    frames. end_value: the value of the key a wrapping timeline gains at the end (by default
    its first frame's)."""
    starts, values, tweens = timeline.starts, timeline.values, list(timeline.tweens)
    if timeline.wraps:
        starts = np.append(starts, float(duration))
        values = np.vstack([values, values[:1] if end_value is None else end_value[None]])
        tweens.append(("step",))
    keep = np.append(starts[1:] > starts[:-1], True)
    starts, values = starts[keep], values[keep]
    tweens = [t for t, k in zip(tweens, keep, strict=True) if k]
    times: list[float] = []
    rows: list[NDArray[np.float64]] = []
    names: list[str] = []
    controls: list[tuple[float, ...]] = []
    for k in range(len(starts)):
        times.append(starts[k])
        rows.append(values[k])
        if k == len(starts) - 1:
            break
        tween = tweens[k]
        pieces = _pieces(tween)
        span, change = starts[k + 1] - starts[k], values[k + 1] - values[k]
        for i, (x0, y0, name, ctrl) in enumerate(pieces):
            if i > 0:
                times.append(starts[k] + x0 * span)
                rows.append(values[k] + y0 * change)
            names.append(name)
            controls.append(ctrl if ctrl is not None else (0.0, 0.0, 1.0, 1.0))
    t = np.asarray(times, dtype=np.float64) / rate
    return Keys(t, np.asarray(rows, dtype=np.float64).reshape(len(t), -1), tuple(names),
                np.asarray(controls, dtype=np.float64).reshape(-1, 4))


def _pieces(tween: tuple) -> list[tuple[float, float, str, tuple[float, ...] | None]]:
    """The segments a tween becomes, each with its start (x, y) in the frame (normalised
    time and value), its bones curve name and Bézier controls: one for most tweens; one per
    Bézier of a ``curve`` (joints that do not move time forward are left out); one linear
    segment per step of a ``samples`` tween (the binary format's curve samples, which
    DragonBones' runtime interpolates linearly at (i + 1) / (n + 1))."""
    if tween[0] == "samples":
        n = len(tween[1])
        return [(0.0, 0.0, "linear", None)] + [((i + 1) / (n + 1), y, "linear", None)
                                                for i, y in enumerate(tween[1])]
    if tween[0] != "curve":
        return [(0.0, 0.0, *segment_curve(tween))]
    out: list[tuple[float, float, str, tuple[float, ...] | None]] = []
    for x0, y0, bez in split_curve(tween[1]):
        if not out or out[-1][0] < x0 < 1.0:
            out.append((x0, y0, "bezier", bez))
    return out
