"""An independent glTF evaluator for the tests: pygltflib, NumPy and SciPy, nothing of bones.

Node world matrices at a time, straight from the specification's formulas.
"""

from __future__ import annotations

import base64

import numpy as np
import pygltflib
from scipy.spatial.transform import Rotation, Slerp

_DT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
       5126: np.float32}
_N = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class Reference:
    def __init__(self, path):
        self.g = pygltflib.GLTF2().load(str(path))
        self.buffers = []
        for b in self.g.buffers:
            if b.uri is None:
                self.buffers.append(self.g.binary_blob())
            else:
                self.buffers.append(base64.b64decode(b.uri.split(",", 1)[1]))
        self.parent = {c: i for i, n in enumerate(self.g.nodes) for c in (n.children or [])}

    def accessor(self, i):
        a = self.g.accessors[i]
        v = self.g.bufferViews[a.bufferView]
        dt = np.dtype(_DT[a.componentType])
        n = _N[a.type]
        stride = v.byteStride or dt.itemsize * n
        start = (v.byteOffset or 0) + (a.byteOffset or 0)
        rows = np.ndarray((a.count, n), dtype=dt, buffer=self.buffers[v.buffer],
                          offset=start, strides=(stride, dt.itemsize))
        out = rows.astype(np.float64)
        if a.normalized:
            out = out / np.iinfo(dt).max
        return out

    def local(self, i, anim=None, t=0.0):
        n = self.g.nodes[i]
        base = np.array(n.matrix).reshape(4, 4).T if n.matrix is not None else None
        trs = {"translation": np.array(n.translation or [0, 0, 0], float),
               "rotation": np.array(n.rotation or [0, 0, 0, 1], float),
               "scale": np.array(n.scale or [1, 1, 1], float)}
        animated = False
        if anim is not None:
            for ch in anim.channels:
                if ch.target.node == i and ch.target.path in trs:
                    s = anim.samplers[ch.sampler]
                    trs[ch.target.path] = self.sample(s, ch.target.path, t)
                    animated = True
        if base is not None and not animated:
            return base
        m = np.eye(4)
        m[:3, :3] = Rotation.from_quat(trs["rotation"]).as_matrix() * trs["scale"]
        m[:3, 3] = trs["translation"]
        return m

    def sample(self, s, path, t):
        times = self.accessor(s.input)[:, 0]
        out = self.accessor(s.output)
        interp = s.interpolation or "LINEAR"
        if interp == "CUBICSPLINE":
            a, v, b = out[0::3], out[1::3], out[2::3]
        else:
            v = out
        if t <= times[0]:
            r = v[0]
        elif t >= times[-1]:
            r = v[-1]
        else:
            k = int(np.searchsorted(times, t, side="right") - 1)
            td = times[k + 1] - times[k]
            u = (t - times[k]) / td
            if interp == "STEP":
                r = v[k]
            elif interp == "LINEAR":
                if path == "rotation":
                    r = Slerp([0, 1], Rotation.from_quat(v[k: k + 2]))(u).as_quat()
                else:
                    r = (1 - u) * v[k] + u * v[k + 1]
            else:
                u2, u3 = u * u, u * u * u
                r = ((2 * u3 - 3 * u2 + 1) * v[k] + td * (u3 - 2 * u2 + u) * b[k]
                     + (-2 * u3 + 3 * u2) * v[k + 1] + td * (u3 - u2) * a[k + 1])
        if path == "rotation":
            r = r / np.linalg.norm(r)
        return r

    def world(self, i, anim=None, t=0.0):
        m = self.local(i, anim, t)
        while i in self.parent:
            i = self.parent[i]
            m = self.local(i, anim, t) @ m
        return m
