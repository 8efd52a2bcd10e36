"""Interpolation curves of a key segment: names, codes and the easing formulas.

A segment from key k (time t_k, value v_k) to key k+1 is evaluated at the normalised time
u = (t - t_k) / (t_{k+1} - t_k) in [0, 1). Every curve except the two cubic ones maps u to a
weight w and the value is v_k + (v_{k+1} - v_k) * w (or slerp/nlerp by w for a quaternion):

=============== ===================================================================
name            weight w(u)
=============== ===================================================================
``step``        0 (the value holds v_k until the next key)
``linear``      u
``sine_in``     1 - cos(u pi / 2)
``sine_out``    sin(u pi / 2)
``sine_in_out`` (1 - cos(u pi)) / 2
``expo_in``     (2^(10 u) - 1) / 1023 (exponential, exactly 0 at u=0 and 1 at u=1)
``expo_out``    1 - expo_in(1 - u)
``expo_in_out`` expo_in(2u) / 2 for u < 1/2, else 1 - expo_in(2 - 2u) / 2
``bezier``      y(s) where x(s) = u on the cubic Bézier (0,0) (cx1,cy1) (cx2,cy2) (1,1),
                control points in normalised time/value as animation tools write them
                (cx1, cx2 in [0, 1]; cy may leave [0, 1] to overshoot)
=============== ===================================================================

The two cubic curves use Hermite basis functions with h = t_{k+1} - t_k and tangents m in
value units per second: v(u) = h00 v_k + h10 h m_out[k] + h01 v_{k+1} + h11 h m_in[k+1], with
h00 = 2u³-3u²+1, h10 = u³-2u²+u, h01 = -2u³+3u², h11 = u³-u².

``hermite``  explicit in/out tangents per key (glTF CUBICSPLINE: a_k in, b_k out).
``smooth``   a smooth cubic through the keys (Catmull-Rom for uneven key spacing):
             m_k = (v_{k+1} - v_{k-1}) / (t_{k+1} - t_{k-1}); at the first and last key of the
             track the one-sided difference (v_1 - v_0) / (t_1 - t_0) and
             (v_{K-1} - v_{K-2}) / (t_{K-1} - t_{K-2}).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

STEP, LINEAR, SINE_IN, SINE_OUT, SINE_IN_OUT, EXPO_IN, EXPO_OUT, EXPO_IN_OUT, BEZIER, \
    SMOOTH, HERMITE = range(11)

#: Interpolation names and their codes, in code order.
INTERPOLATIONS: dict[str, int] = {
    "step": STEP, "linear": LINEAR, "sine_in": SINE_IN, "sine_out": SINE_OUT,
    "sine_in_out": SINE_IN_OUT, "expo_in": EXPO_IN, "expo_out": EXPO_OUT,
    "expo_in_out": EXPO_IN_OUT, "bezier": BEZIER, "smooth": SMOOTH, "hermite": HERMITE,
}
NAMES: tuple[str, ...] = tuple(INTERPOLATIONS)

_EXPO_SCALE = 1.0 / 1023.0


def _expo_in(u: NDArray[np.float64]) -> NDArray[np.float64]:
    return (2.0 ** (10.0 * u) - 1.0) * _EXPO_SCALE


def bezier_weights(u: NDArray[np.float64], bez: NDArray[np.float64]) -> NDArray[np.float64]:
    """y(s) where x(s) = u on the normalised cubic Bézier of each row of bez (..., 4)
    (cx1, cy1, cx2, cy2), for u (...): the NumPy twin of the kernel's solver (Halley steps
    inside a bisection bracket until |x(s) - u| < 1e-15 or the step is under 1e-14), step for
    step, so both agree to rounding."""
    u = np.asarray(u, dtype=np.float64)
    cx1, cy1, cx2, cy2 = np.moveaxis(np.asarray(bez, dtype=np.float64), -1, 0)
    a = 1.0 + 3.0 * cx1 - 3.0 * cx2
    b = 3.0 * cx2 - 6.0 * cx1
    c = 3.0 * cx1
    lo, hi = np.zeros_like(u), np.ones_like(u)
    s = u.copy()
    active = (u > 0.0) & (u < 1.0)
    for _ in range(60):
        if not active.any():
            break
        x = ((a * s + b) * s + c) * s - u
        active &= ~(np.abs(x) < 1e-15)
        hi = np.where(active & (x > 0.0), s, hi)
        lo = np.where(active & ~(x > 0.0), s, lo)
        dx = (3.0 * a * s + 2.0 * b) * s + c
        den = dx * dx - 0.5 * x * (6.0 * a * s + 2.0 * b)
        newton = (dx > 1e-12) & (den > 1e-300)
        with np.errstate(divide="ignore", invalid="ignore"):
            nxt = np.where(newton, s - x * dx / np.where(newton, den, 1.0), 0.5 * (lo + hi))
        small = active & (np.abs(nxt - s) < 1e-14)
        s = np.where(small, nxt, s)
        active &= ~small
        nxt = np.where((nxt <= lo) | (nxt >= hi), 0.5 * (lo + hi), nxt)
        s = np.where(active, nxt, s)
    y = ((1.0 + 3.0 * cy1 - 3.0 * cy2) * s + 3.0 * cy2 - 6.0 * cy1) * s * s + 3.0 * cy1 * s
    return np.where(u <= 0.0, 0.0, np.where(u >= 1.0, 1.0, y))


def ease_weights(codes: NDArray[np.int8], u: NDArray[np.float64], bez: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
    """The weights w(u) of easing curves (every code but smooth/hermite, which give u):
    codes and u (N,), bez (N, 4) control points of the bezier segments."""
    out = np.array(u, dtype=np.float64)
    formulas = {
        STEP: lambda v: np.zeros_like(v),
        SINE_IN: lambda v: 1.0 - np.cos(0.5 * np.pi * v),
        SINE_OUT: lambda v: np.sin(0.5 * np.pi * v),
        SINE_IN_OUT: lambda v: 0.5 * (1.0 - np.cos(np.pi * v)),
        EXPO_IN: _expo_in,
        EXPO_OUT: lambda v: 1.0 - _expo_in(1.0 - v),
        EXPO_IN_OUT: lambda v: np.where(v < 0.5, 0.5 * _expo_in(2.0 * v),
                                        1.0 - 0.5 * _expo_in(2.0 - 2.0 * v)),
    }
    for code in np.unique(codes).tolist():
        sel = codes == code
        if code == BEZIER:
            out[sel] = bezier_weights(out[sel], bez[sel])
        elif code in formulas:
            out[sel] = formulas[code](out[sel])
    return out


def code_of(name: str, where: str) -> int:
    """The code of an interpolation name; ValueError naming `where` and the known names."""
    try:
        return INTERPOLATIONS[name]
    except (KeyError, TypeError):
        raise ValueError(f"{where}: unknown interpolation {name!r}; known: "
                         + ", ".join(NAMES)) from None
