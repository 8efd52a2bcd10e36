"""An independent DragonBones evaluator for the tests, in plain Python from the raw JSON.

It follows DragonBones' published runtime rules (DragonBonesJS, MIT: ``ObjectDataParser`` for
the data, ``Bone._updateGlobalTransformMatrix`` for the world transforms, the tween timeline
states for easing) and shares nothing with ``bones.io.dragonbones``: it reads the JSON
itself, samples timelines frame by frame, and composes 3x3 matrices in DragonBones' own y-down
space. The tests compare bones' results, flipped to y-down, against it.
"""

from __future__ import annotations

import math

import numpy as np

DEG = math.pi / 180.0


def norm(a: float) -> float:
    """An angle in (-pi, pi] (DragonBones' normalizeRadian)."""
    a = (a + math.pi) % (2.0 * math.pi)
    return a - math.pi if a > 0.0 else a + math.pi


def transform(raw: dict) -> list[float]:
    """x, y, rotation, skew, scale x, scale y of a transform object (setup: normalised)."""
    r = norm(raw.get("skY", 0.0) * DEG)
    return [raw.get("x", 0.0), raw.get("y", 0.0), r, norm(raw.get("skX", 0.0) * DEG) - r,
            raw.get("scX", 1.0), raw.get("scY", 1.0)]


def matrix(x: float, y: float, r: float, k: float, sx: float, sy: float) -> np.ndarray:
    """DragonBones' Transform.toMatrix: x axis (cos r, sin r) sx, y axis (-sin(r+k),
    cos(r+k)) sy, in y-down space."""
    return np.array([[math.cos(r) * sx, -math.sin(r + k) * sy, x],
                     [math.sin(r) * sx, math.cos(r + k) * sy, y], [0.0, 0.0, 1.0]])


def bezier_y(u: float, x2: float, y2: float, x3: float, y3: float) -> float:
    """y at x = u on the Bézier (0,0) (x2,y2) (x3,y3) (1,1), by bisection."""
    lo, hi = 0.0, 1.0
    for _ in range(100):
        s = 0.5 * (lo + hi)
        x = 3 * (1 - s) ** 2 * s * x2 + 3 * (1 - s) * s * s * x3 + s ** 3
        lo, hi = (s, hi) if x < u else (lo, s)
    s = 0.5 * (lo + hi)
    return 3 * (1 - s) ** 2 * s * y2 + 3 * (1 - s) * s * s * y3 + s ** 3


def eased(frame: dict, u: float) -> float:
    """A frame's eased progress at u (DragonBones' TweenType rules; curve: the exact
    Bézier chain through its joints)."""
    if "curve" in frame:
        c = frame["curve"]
        knots = [(0.0, 0.0)] + [(c[i], c[i + 1]) for i in range(4, len(c), 6)] + [(1.0, 1.0)]
        for i in range(len(knots) - 1):
            (x0, y0), (x1, y1) = knots[i], knots[i + 1]
            if u <= x1 or i == len(knots) - 2:
                x2, y2, x3, y3 = c[6 * i:6 * i + 4]
                span, rise = x1 - x0, y1 - y0
                s = (u - x0) / span if span > 0 else 0.0
                nx2, nx3 = (x2 - x0) / span, (x3 - x0) / span
                ny2 = (y2 - y0) / rise if abs(rise) > 1e-12 else 0.0
                ny3 = (y3 - y0) / rise if abs(rise) > 1e-12 else 0.0
                return y0 + rise * bezier_y(s, nx2, ny2, nx3, ny3)
    e = frame.get("tweenEasing")
    if e is None:
        return 0.0
    if e == 0:
        return u
    if e < 0:
        return u + (u * u - u) * (-e)
    if e <= 1:
        return u + ((1 - (1 - u) ** 2) - u) * e
    return u + (0.5 * (1 - math.cos(u * math.pi)) - u) * (e - 1)


def starts(frames: list[dict]) -> list[int]:
    out, at = [], 0
    for f in frames:
        out.append(at)
        at += f.get("duration", 1)
    return out


def unwrap(frames: list[dict], values: list[float], turns_key: str) -> list[float]:
    """Rotation keys as DragonBones' parser unwraps them."""
    out, prev, turns = [], 0.0, 0.0
    for k, (f, r) in enumerate(zip(frames, values, strict=True)):
        if k > 0:
            if turns == 0:
                r = prev + norm(r - prev)
            else:
                if (r >= prev) if turns > 0 else (r <= prev):
                    turns = turns - 1 if turns > 0 else turns + 1
                r = r + 2 * math.pi * turns
        turns = f.get(turns_key, 0)
        prev = r
        out.append(r)
    return out


def sample(frames: list[dict], values: list[list[float]], p: float, duration: int,
           loop: bool, angle: int | None = None) -> list[float]:
    """A timeline's value at frame position p."""
    st = starts(frames)
    k = max(i for i, s in enumerate(st) if s <= p)
    v = values[k]
    if k == len(frames) - 1:
        tweens = frames[k].get("tweenEasing") is not None or "curve" in frames[k]
        if not (loop and st[k] < duration and tweens and len(frames) > 1):
            return list(v)
        nxt = list(values[0])
        if angle is not None:
            nxt[angle] = v[angle] + norm(nxt[angle] - v[angle])
        span = duration - st[k]
    else:
        nxt = values[k + 1]
        span = st[k + 1] - st[k]
    w = eased(frames[k], (p - st[k]) / span)
    return [a + (b - a) * w for a, b in zip(v, nxt, strict=True)]


class Armature:
    """One armature of a ske document, evaluated as DragonBones' runtime does."""

    def __init__(self, raw: dict) -> None:
        self.raw = raw
        self.rate = raw.get("frameRate", 24)
        self.bones = raw["bone"]
        self.index = {b["name"]: i for i, b in enumerate(self.bones)}
        self.origin = [transform(b.get("transform", {})) for b in self.bones]

    def animation(self, name: str) -> dict:
        return next(a for a in self.raw["animation"] if a["name"] == name)

    def local(self, name: str | None, t: float) -> list[list[float]]:
        """Every bone's (x, y, rotation, skew, scale x, scale y) at t seconds."""
        out = [list(o) for o in self.origin]
        if name is None:
            return out
        anim = self.animation(name)
        d = anim.get("duration", 1)
        loop = anim.get("playTimes", 1) == 0
        p = (t % (d / self.rate) if loop else min(t, d / self.rate)) * self.rate
        for tl in anim.get("bone", []):
            o = out[self.index[tl["name"]]]
            if "translateFrame" in tl:
                f = tl["translateFrame"]
                dx, dy = sample(f, [[x.get("x", 0), x.get("y", 0)] for x in f], p, d, loop)
                o[0] += dx
                o[1] += dy
            if "rotateFrame" in tl:
                f = tl["rotateFrame"]
                rot = unwrap(f, [x.get("rotate", 0) * DEG for x in f], "clockwise")
                keys = [[r, x.get("skew", 0) * DEG] for r, x in zip(rot, f, strict=True)]
                dr, dk = sample(f, keys, p, d, loop, angle=0)
                o[2] += dr
                o[3] += dk
            if "scaleFrame" in tl:
                f = tl["scaleFrame"]
                sx, sy = sample(f, [[x.get("x", 1), x.get("y", 1)] for x in f], p, d, loop)
                o[4] *= sx
                o[5] *= sy
            if "frame" in tl:
                f = tl["frame"]
                raw_t = [x.get("transform", {}) for x in f]
                rots = []
                for x in raw_t:
                    rots.append(norm(x.get("skY", 0) * DEG))
                rot = unwrap(f, rots, "tweenRotate")
                vals = [[x.get("x", 0), x.get("y", 0), r, norm(x.get("skX", 0) * DEG) - rr,
                         x.get("scX", 1), x.get("scY", 1)]
                        for x, r, rr in zip(raw_t, rot, rots, strict=True)]
                v = sample(f, vals, p, d, loop, angle=2)
                for i in range(4):
                    o[i] += v[i]
                o[4] *= v[4]
                o[5] *= v[5]
        return out

    def world(self, local: list[list[float]]) -> list[np.ndarray]:
        """Each bone's global matrix (y down), by Bone._updateGlobalTransformMatrix without
        flips."""
        mats: list[np.ndarray] = []
        g_rot: list[float] = []
        g_sx: list[float] = []
        for i, b in enumerate(self.bones):
            x, y, r, k, sx, sy = local[i]
            parent = self.index.get(b.get("parent", ""), -1)
            if parent < 0:
                m = matrix(x, y, r, k, sx, sy)
                mats.append(m)
                g_rot.append(r)
                g_sx.append(sx)
                continue
            pm = mats[parent]
            it = b.get("inheritTranslation", True)
            ir = b.get("inheritRotation", True)
            isc = b.get("inheritScale", True)
            irf = b.get("inheritReflection", True)
            if isc:
                if not ir:
                    r = r - g_rot[parent]
                m = pm @ matrix(x, y, r, k, sx, sy)
                if not it:
                    m[0, 2], m[1, 2] = x, y
                mats.append(m)
                g_rot.append(math.atan2(m[1, 0], m[0, 0]))
                g_sx.append(math.hypot(m[0, 0], m[1, 0]))
                continue
            if it:
                x, y = (pm[0, 0] * x + pm[0, 1] * y + pm[0, 2],
                        pm[1, 0] * x + pm[1, 1] * y + pm[1, 2])
            if ir:
                rot = r + g_rot[parent] + (math.pi if g_sx[parent] < 0 else 0.0)
                if pm[0, 0] * pm[1, 1] - pm[1, 0] * pm[0, 1] < 0:
                    rot -= 2 * r
                    if irf:
                        k += math.pi
                r = rot
            mats.append(matrix(x, y, r, k, sx, sy))
            g_rot.append(r)
            g_sx.append(sx)
        return mats


def flip(m: np.ndarray) -> np.ndarray:
    """A 3x3 matrix moved between y-down and y-up space (F m F, F = diag(1, -1, 1))."""
    f = np.diag([1.0, -1.0, 1.0])
    return f @ m @ f


def mesh_vertices(arm: Armature, skin_slot: dict, display: dict, mats: list[np.ndarray],
                  offsets: list[float] | None = None) -> np.ndarray:
    """A mesh display's vertices (V, 2) in y-down armature space: weighted meshes as
    DragonBones' runtime deforms them (slotPose, then each bone's inverted bonePose, weighted
    sum of the bones' globals), with free-form offsets (slot space) added first; unweighted
    ones placed by the slot's bone."""
    v = np.asarray(display["vertices"], dtype=float).reshape(-1, 2)
    d = np.zeros_like(v) if offsets is None else np.asarray(offsets, float).reshape(-1, 2)
    if "weights" not in display:
        bone = arm.index[skin_slot["parent"]]
        m = mats[bone]
        return (m[:2, :2] @ (v + d).T).T + m[:2, 2]
    sp = display["slotPose"]
    slot_m = np.array([[sp[0], sp[2], sp[4]], [sp[1], sp[3], sp[5]], [0, 0, 1.0]])
    poses = {}
    bp = display["bonePose"]
    for i in range(0, len(bp), 7):
        poses[int(bp[i])] = np.linalg.inv(np.array([[bp[i + 1], bp[i + 3], bp[i + 5]],
                                                    [bp[i + 2], bp[i + 4], bp[i + 6]],
                                                    [0, 0, 1.0]]))
    w = display["weights"]
    out = np.zeros_like(v)
    k = 0
    for i in range(len(v)):
        p = slot_m @ [v[i, 0], v[i, 1], 1.0]
        p[:2] += slot_m[:2, :2] @ d[i]
        n = int(w[k])
        k += 1
        for _ in range(n):
            b, weight = int(w[k]), w[k + 1]
            k += 2
            out[i] += weight * (mats[b] @ poses[b] @ p)[:2]
    return out
