"""An independent evaluator of Spine skeletons for the tests, written from Spine's published
definitions (the JSON format page and the user guide's bone inherit settings), sharing no
code with bones' reader or FK.

A bone's local linear part is [[sx cos(r + shx), -sy sin(r + shy)], [sx sin(r + shx),
sy cos(r + shy)]] (degrees in the file). Its world position is always the parent's world
matrix applied to (x, y) (offsets from the parent's origin). Its world linear part by mode:

- normal: parent linear times local;
- onlyTranslation: the local part alone (rotation, scale and shear in world space);
- noRotationOrReflection: the parent's world scale without its rotation or reflection: the
  parent's linear part as R(a) diag(k0, k1) with a the angle of its x axis, k0 that axis'
  length and k1 = |det| / k0, applied as R(a) diag(k0, k1) R(-a) to the local part;
- noScale / noScaleOrReflection: the bone's x axis points where the parent's linear part takes
  the direction (cos r, sin r), at unit length, its y axis a quarter turn from it (turned the
  other way for noScale when the parent's part reflects), and the bone's own shear and scale
  apply in that frame.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def local_linear(r, sx, sy, shx, shy):
    r, shx, shy = map(math.radians, (r, shx, shy))
    return np.array([[sx * math.cos(r + shx), -sy * math.sin(r + shy)],
                     [sx * math.sin(r + shx), sy * math.cos(r + shy)]])


def world(bones: list[dict]) -> dict[str, np.ndarray]:
    """World 3x3 matrices by bone name of Spine bone dicts (as the JSON holds them)."""
    out: dict[str, np.ndarray] = {}
    for b in bones:
        r, sx, sy = b.get("rotation", 0), b.get("scaleX", 1), b.get("scaleY", 1)
        shx, shy = b.get("shearX", 0), b.get("shearY", 0)
        x, y = b.get("x", 0), b.get("y", 0)
        mode = b.get("inherit", b.get("transform", "normal"))
        m = np.eye(3)
        if "parent" not in b:
            m[:2, :2] = local_linear(r, sx, sy, shx, shy)
            m[:2, 2] = (x, y)
            out[b["name"]] = m
            continue
        p = out[b["parent"]]
        pl = p[:2, :2]
        m[:2, 2] = pl @ (x, y) + p[:2, 2]
        if mode == "normal":
            lin = pl @ local_linear(r, sx, sy, shx, shy)
        elif mode == "onlyTranslation":
            lin = local_linear(r, sx, sy, shx, shy)
        elif mode == "noRotationOrReflection":
            a = math.atan2(pl[1, 0], pl[0, 0])
            k0 = math.hypot(pl[0, 0], pl[1, 0])
            k1 = abs(np.linalg.det(pl)) / k0
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            lin = rot @ np.diag([k0, k1]) @ rot.T @ local_linear(r, sx, sy, shx, shy)
        else:
            d = pl @ (math.cos(math.radians(r)), math.sin(math.radians(r)))
            xa = d / np.linalg.norm(d)
            ya = np.array([-xa[1], xa[0]])
            if mode == "noScale" and np.linalg.det(pl) < 0:
                ya = -ya
            lin = np.column_stack([xa, ya]) @ local_linear(0, sx, sy, shx, shy)
        m[:2, :2] = lin
        out[b["name"]] = m
    return out


def load(path: Path) -> dict:
    return json.loads(path.read_text())


def bezier_at(t, t0, v0, cx1, cy1, cx2, cy2, t1, v1):
    """The value at time t of a Spine 4.x Bézier segment (absolute handles): the root s in
    [0, 1] of the cubic x(s) = t by numpy's polynomial roots, then y(s)."""
    a = -t0 + 3 * cx1 - 3 * cx2 + t1
    b = 3 * t0 - 6 * cx1 + 3 * cx2
    c = -3 * t0 + 3 * cx1
    d = t0 - t
    roots = np.roots([a, b, c, d]) if abs(a) > 1e-12 else np.roots([b, c, d])
    s = min((r.real for r in roots if abs(r.imag) < 1e-9 and -1e-9 <= r.real <= 1 + 1e-9),
            key=lambda r: abs(r - 0.5))
    return ((1 - s) ** 3 * v0 + 3 * (1 - s) ** 2 * s * cy1 + 3 * (1 - s) * s ** 2 * cy2
            + s ** 3 * v1)
