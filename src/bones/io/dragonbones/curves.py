"""DragonBones' tweens between key frames as bones interpolation names and Bézier controls.

DragonBones eases a frame's progress u in 0..1 by its ``tweenEasing`` e: 0 is linear, null a
step, and otherwise ``w = u + (f(u) - u) * |e|`` with f the quadratic ease in (``u²``, e < 0),
out (``1 - (1-u)²``, 0 < e <= 1) or the sine ease in-out (``(1 - cos(pi u)) / 2``, e > 1,
by e - 1). A frame's ``curve`` is a chain of cubic Bézier segments in normalised time and
value from (0, 0) to (1, 1).

The quadratic blends are exact cubic Béziers (:func:`quad_bezier`); the in-out blend is
bones' ``sine_in_out`` at full strength, and a Bézier fitted to it otherwise (within
:data:`IN_OUT_ERROR` of DragonBones' value over the segment). Curves of several segments
become several bones keys, one Bézier each (:func:`split_curve`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: The largest difference (in normalised value) between DragonBones' in-out blend at part
#: strength and the Bézier that stands for it.
IN_OUT_ERROR = 0.006


def quad_bezier(kind: str, easing: float) -> tuple[float, float, float, float]:
    """The cubic Bézier (cx1, cy1, cx2, cy2) equal to DragonBones' ``quad_in`` (w = u +
    e (u² - u)) or ``quad_out`` (w = u + e (u - u²)) blend: x(s) = s with controls at 1/3 and
    2/3, and the quadratic in u written in the Bernstein basis."""
    e = -easing if kind == "quad_in" else easing
    return (1.0 / 3.0, (1.0 + e) / 3.0, 2.0 / 3.0, (2.0 + e) / 3.0)


def _in_out_fit() -> float:
    """The c of the cubic u + c u (1-u) (2u-1) closest (least squares) to the sine ease
    in-out (1 - cos(pi u)) / 2."""
    u = np.linspace(0.0, 1.0, 2001)
    g = u * (1.0 - u) * (2.0 * u - 1.0)
    return float(np.sum(((1.0 - np.cos(np.pi * u)) / 2.0 - u) * g) / np.sum(g * g))


_IN_OUT_C = _in_out_fit()


def in_out_bezier(easing: float) -> tuple[float, float, float, float]:
    """A cubic Bézier for DragonBones' in-out blend at strength e in 0..1: the cubic
    u + e c u (1-u) (2u-1) (c fitted to the sine ease) in the Bernstein basis."""
    k = easing * _IN_OUT_C
    a1, a2 = 1.0 - k, 3.0 * k  # u + k (-u + 3u² - 2u³): coefficients of u and u²
    return (1.0 / 3.0, a1 / 3.0, 2.0 / 3.0, (2.0 * a1 + a2) / 3.0)


def segment_curve(tween: tuple[Any, ...]) -> tuple[str, tuple[float, float, float, float] | None]:
    """The bones interpolation name (and Bézier controls) of one DragonBones tween of one
    segment (a ``curve`` tween must have one Bézier segment: see :func:`split_curve`)."""
    kind = tween[0]
    if kind in ("step", "linear"):
        return kind, None
    if kind in ("quad_in", "quad_out"):
        return "bezier", quad_bezier(kind, tween[1])
    if kind == "quad_in_out":
        return ("sine_in_out", None) if tween[1] == 1.0 else ("bezier", in_out_bezier(tween[1]))
    x2, y2, x3, y3 = tween[1]
    return "bezier", (x2, y2, x3, y3)


def split_curve(curve: tuple[float, ...]) -> list[tuple[float, float, tuple[float, ...]]]:
    """A DragonBones curve (x2, y2, x3, y3, then x4, y4, x2, y2, x3, y3 per further segment)
    as its segments: (start x, start y, (cx1, cy1, cx2, cy2) normalised to the segment).
    A segment whose value does not change keeps the controls' y as 0 (a flat segment)."""
    knots = [(0.0, 0.0)]
    controls = []
    i = 0
    while True:
        controls.append(curve[i:i + 4])
        if i + 4 >= len(curve):
            break
        knots.append((curve[i + 4], curve[i + 5]))
        i += 6
    knots.append((1.0, 1.0))
    out = []
    for (x0, y0), (x1, y1), (cx1, cy1, cx2, cy2) in zip(knots[:-1], knots[1:], controls,
                                                         strict=True):
        dx, dy = x1 - x0, y1 - y0
        out.append((x0, y0, (_unit(cx1, x0, dx), _unit(cy1, y0, dy), _unit(cx2, x0, dx),
                             _unit(cy2, y0, dy))))
    return out


def _unit(v: float, start: float, span: float) -> float:
    """`v` as a fraction of the span from `start` (0 where the span is nil)."""
    return (v - start) / span if abs(span) > 1e-12 else 0.0
