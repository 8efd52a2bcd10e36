"""Sampling the STEP / LINEAR / CUBICSPLINE channels of Khronos' InterpolationTest.glb,
read here with pygltflib, against the glTF specification's formulas and SciPy's Slerp."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation, Slerp

import bones
from bones.anim import Clip, Track

from conftest import data_file

COMPONENTS = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}
INTERP = {"STEP": "step", "LINEAR": "linear", "CUBICSPLINE": "hermite"}


@pytest.fixture(scope="module")
def gltf():
    return pygltflib.GLTF2().load(str(data_file("gltf", "InterpolationTest.glb")))


def accessor(g: pygltflib.GLTF2, index: int) -> np.ndarray:
    acc = g.accessors[index]
    assert acc.componentType == pygltflib.FLOAT
    view = g.bufferViews[acc.bufferView]
    width = COMPONENTS[acc.type]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    raw = np.frombuffer(g.binary_blob(), dtype=np.float32, count=acc.count * width,
                        offset=start)
    return raw.reshape(acc.count, width).astype(np.float64)


def channel(g, name):
    anim = next(a for a in g.animations if a.name == name)
    (ch,) = anim.channels
    sampler = anim.samplers[ch.sampler]
    return (ch.target.path, sampler.interpolation, accessor(g, sampler.input)[:, 0],
            accessor(g, sampler.output))


def wxyz(q):
    return q[..., [3, 0, 1, 2]]


def hermite(v0, b0, v1, a1, h, u):
    u = u[:, None]
    return ((2 * u**3 - 3 * u**2 + 1) * v0 + h * (u**3 - 2 * u**2 + u) * b0
            + (-2 * u**3 + 3 * u**2) * v1 + h * (u**3 - u**2) * a1)


def sample_track(path, interp, times, out):
    skel = bones.Skeleton(["node"], [-1], dim=3)
    kw = {}
    if interp == "CUBICSPLINE":
        a, v, b = out[0::3], out[1::3], out[2::3]
        if path == "rotation":
            a, v, b = wxyz(a), wxyz(v), wxyz(b)
        kw = dict(in_tangents=a, out_tangents=b)
    else:
        v = wxyz(out) if path == "rotation" else out
    clip = Clip("c", skel, [Track("node", path, times, v, INTERP[interp], **kw)])
    return clip, v


@pytest.mark.parametrize("name", ["Step Scale", "Step Rotation", "Step Translation"])
def test_step_holds_each_key(gltf, name):
    path, interp, times, out = channel(gltf, name)
    clip, v = sample_track(path, interp, times, out)
    t = np.linspace(times[0], times[-1], 97)
    k = np.searchsorted(times, t, side="right") - 1
    got = getattr(clip.sample(t), path)[:, 0]
    want = v[np.minimum(k, len(times) - 1)]
    if path == "rotation":
        want = want / np.linalg.norm(want, axis=-1, keepdims=True)
    np.testing.assert_allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("name", ["Linear Scale", "Linear Translation"])
def test_linear_vectors_match_np_interp(gltf, name):
    path, interp, times, out = channel(gltf, name)
    clip, _ = sample_track(path, interp, times, out)
    t = np.linspace(times[0] - 0.5, times[-1] + 0.5, 97)
    want = np.stack([np.interp(t, times, out[:, c]) for c in range(3)], axis=-1)
    np.testing.assert_allclose(getattr(clip.sample(t), path)[:, 0], want, atol=1e-12)


def test_linear_rotation_matches_scipy_slerp(gltf):
    path, interp, times, out = channel(gltf, "Linear Rotation")
    clip, _ = sample_track(path, interp, times, out)
    t = np.linspace(times[0], times[-1], 97)
    want = wxyz(Slerp(times, Rotation.from_quat(out))(t).as_quat())
    got = clip.sample(t).rotation[:, 0]
    np.testing.assert_allclose(np.abs(np.sum(got * want, axis=-1)), 1.0, atol=1e-9)


@pytest.mark.parametrize("name", ["CubicSpline Scale", "CubicSpline Translation",
                                  "CubicSpline Rotation"])
def test_cubicspline_matches_the_gltf_formula(gltf, name):
    path, interp, times, out = channel(gltf, name)
    clip, _ = sample_track(path, interp, times, out)
    a, v, b = out[0::3], out[1::3], out[2::3]
    for k in range(len(times) - 1):
        h = times[k + 1] - times[k]
        u = np.linspace(0, 1, 11)[:-1]
        want = hermite(v[k], b[k], v[k + 1], a[k + 1], h, u)
        got = getattr(clip.sample(times[k] + u * h), path)[:, 0]
        if path == "rotation":
            want = wxyz(want / np.linalg.norm(want, axis=-1, keepdims=True))
        np.testing.assert_allclose(got, want, atol=1e-9)
