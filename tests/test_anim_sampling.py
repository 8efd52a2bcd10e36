"""Sampling paths against each other and against independent computations: the NumPy path and
the Numba kernel, the segment cursor and a fresh search, slerp against SciPy, Bézier against
a root finder, the prepared Sampler against Clip.sample and bones.fk, the fused crowd frame
against the blend + fk it replaces, and the start-up rule (no kernel module at import)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation, Slerp

import bones
from bones.anim import Clip, ClipBank, Track
from bones.anim.blend import blend_many_flat
from bones.anim.curves import LINEAR
from bones.anim.packed import kernels, unflatten
from bones.anim.sample_numpy import sample_rows
from bones.math import quaternion as quat
from bones.samples import human_skeleton, human_walk

from conftest import data_file

REAL = [("gltf", "CesiumMan.glb"), ("gltf", "Fox.glb"), ("bvh", "01_01.bvh"),
        ("gltf", "InterpolationTest.glb"), ("gltf", "RiggedFigure.glb")]


def both_paths(clip: Clip, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat rows (N, F) of clip-local times by the Numba kernel and by the NumPy path."""
    pk = clip.packed
    ids = np.zeros(len(times), dtype=np.int64)
    kernel = pk.sample_flat(ids, times, parallel=False)
    numpy_rows = np.empty_like(kernel)
    numpy_rows[:] = pk.rest
    sample_rows(pk, ids, times, pk.target, np.full(len(pk.target), kernel.shape[1]),
                numpy_rows.reshape(-1))
    return kernel, numpy_rows


def chain(dim: int, n: int = 4) -> bones.Skeleton:
    return bones.Skeleton([f"b{i}" for i in range(n)], np.arange(n) - 1, dim=dim,
                          rest_length=np.full(n, 1.0))


def every_curve_clip(rng: np.random.Generator) -> Clip:
    """A 3D clip with every curve, both rotation modes, hermite quaternions, uneven and even
    keys, groups of shared and single key times."""
    s = chain(3)
    even = np.linspace(0.0, 2.0, 9)
    uneven = np.sort(np.r_[0.1, rng.uniform(0.2, 1.9, 7), 2.0])
    names = ["step", "linear", "sine_in", "sine_out", "sine_in_out", "expo_in", "expo_out",
             "expo_in_out", "bezier", "smooth"]
    per_segment = [names[k % len(names)] for k in range(8)]
    bez = rng.uniform(0, 1, (8, 4)) * [1, 2, 1, 2] - [0, 0.5, 0, 0.5]
    q = quat.normalize(rng.normal(size=(9, 4)))
    return Clip("all", s, [
        Track("b0", "rotation", even, q, rotation="slerp"),
        Track("b0", "translation", even, rng.normal(size=(9, 3)), per_segment, bezier=bez),
        Track("b1", "rotation", uneven, q, per_segment, bezier=bez, rotation="nlerp"),
        Track("b1", "scale", uneven, 1 + 0.1 * rng.normal(size=(9, 3)), "smooth"),
        Track("b2", "rotation", uneven, q, "hermite", in_tangents=rng.normal(size=(9, 4)),
              out_tangents=rng.normal(size=(9, 4))),
        Track("b2", "length", [0.5], [3.0]),
        Track("b3", "rotation", even, q, per_segment, bezier=bez),
        Track("b3", "x", even, rng.normal(size=9), "bezier", bezier=[0.3, -0.4, 0.7, 1.5]),
    ])


# ----------------------------------------------------------------- NumPy and Numba agree
@pytest.mark.parametrize("folder, name", REAL)
def test_numpy_path_and_kernel_agree_on_real_clips(folder, name):
    asset = bones.load(data_file(folder, name))
    rng = np.random.default_rng(3)
    for clip in asset.clips.values():
        keys = clip.packed.key_t
        times = np.concatenate([rng.uniform(-0.2, clip.duration + 0.2, 40),
                                keys[rng.integers(0, len(keys), 10)], [0.0, clip.duration]])
        kernel, numpy_rows = both_paths(clip, times)
        np.testing.assert_allclose(numpy_rows, kernel, rtol=0, atol=1e-12)


def test_numpy_path_and_kernel_agree_on_every_curve():
    rng = np.random.default_rng(4)
    clip = every_curve_clip(rng)
    times = np.concatenate([rng.uniform(-0.5, 2.5, 300), clip.packed.key_t])
    kernel, numpy_rows = both_paths(clip, times)
    np.testing.assert_allclose(numpy_rows, kernel, rtol=0, atol=1e-12)


def test_small_work_takes_the_numpy_path_before_the_kernels_load():
    code = ("import sys, numpy as np; from bones.samples import human_walk\n"
            "from bones.anim.packed import NUMPY_SAMPLES\n"
            "c = human_walk(); n = NUMPY_SAMPLES // (2 * c.packed.n_tracks)\n"
            "few = np.linspace(0, c.duration, n); a = c.sample(few)\n"
            "loaded = 'bones.anim._kernels' in sys.modules\n"
            "b = c.sample(np.resize(few, NUMPY_SAMPLES))\n"
            "print(n > 1, loaded, 'bones.anim._kernels' in sys.modules,"
            " a.allclose(b[:n], atol=1e-12))")
    assert run_python(code).split() == ["True", "False", "True", "True"]


# ----------------------------------------------------------------- cursor
def linear_vector_clip(rng: np.random.Generator, even: bool) -> Clip:
    """Linear vector tracks only, so both paths compute the same operations exactly."""
    s = chain(3)
    t = np.linspace(0, 3, 31) if even else np.sort(np.r_[0.0, rng.uniform(0, 3, 29), 3.0])
    return Clip("v", s, [Track(b, "translation", t, rng.normal(size=(len(t), 3)))
                         for b in s.names] + [Track("b0", "length", t[::3], rng.random(11))])


@pytest.mark.parametrize("even", [True, False])
def test_cursor_gives_the_searched_segment_in_any_time_order(even):
    rng = np.random.default_rng(5)
    clip = linear_vector_clip(rng, even)
    pk = clip.packed
    keys = pk.key_t
    forward = np.sort(rng.uniform(-0.1, 3.1, 200))
    orders = {"forward": forward, "reversed": forward[::-1],
              "random": rng.uniform(0, 3, 200), "repeated": np.repeat(forward[::10], 5),
              "on keys": np.r_[keys, keys[::-1]],
              "wrapped": np.mod(np.linspace(0, 12, 400), 3.0)}
    k = kernels()
    width = pk.rest.shape[0]
    for label, times in orders.items():
        # one cursor kept over the whole sequence, one time per call (as a game loop)
        kept = pk.new_cursor()
        rows = np.empty((len(times), width))
        for n, t in enumerate(times):
            one = pk.rest.copy()
            k.sample(np.zeros(1, dtype=np.int64), np.array([t]), pk.ints, pk.floats,
                     pk.target, np.full(len(pk.target), width), np.zeros((0, 5), dtype=np.int64),
                     kept, one)
            rows[n] = one
        # against a fresh cursor per time (search), and NumPy's searchsorted
        fresh = np.stack([pk.sample_flat(np.zeros(1, dtype=np.int64), np.array([t]),
                                         parallel=False)[0] for t in times])
        _, searched = both_paths(clip, times)
        np.testing.assert_array_equal(rows, fresh, err_msg=label)
        np.testing.assert_array_equal(rows, searched, err_msg=label)


# ----------------------------------------------------------------- independent maths
def test_slerp_matches_scipy_on_wide_and_narrow_arcs():
    rng = np.random.default_rng(6)
    s = chain(3, 1)
    times = np.arange(12) * 0.25
    q = [quat.normalize(rng.normal(size=4))]
    for k in range(11):  # arcs from 1e-9 rad to nearly a half turn between keys
        angle = [1e-9, 1e-5, 0.01, 0.3, 1.0, 2.0, 2.9, 3.1, 0.5, 1.5, 2.5][k]
        axis = rng.normal(size=3)
        q.append(quat.multiply(q[-1], quat.from_axis_angle(axis / np.linalg.norm(axis),
                                                           angle)))
    keys = np.array(q) * rng.choice([-1.0, 1.0], size=(12, 1))  # signs as a file may store
    clip = Clip("r", s, [Track("b0", "rotation", times, keys)])
    t = np.linspace(0, times[-1], 2000)
    want = Slerp(times, Rotation.from_quat(keys[:, [1, 2, 3, 0]]))(t).as_quat()[:, [3, 0, 1, 2]]
    for got in (clip.sample(t).rotation[:, 0], clip.sample(t[:5]).rotation[:, 0]):
        n = len(got)
        np.testing.assert_allclose(np.abs(np.sum(got * want[:n], axis=-1)), 1.0, atol=1e-13)
        np.testing.assert_allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-14)


def test_nlerp_is_the_normalised_lerp_of_short_way_keys():
    rng = np.random.default_rng(7)
    a, b = quat.normalize(rng.normal(size=4)), quat.normalize(rng.normal(size=4))
    clip = Clip("n", chain(3, 1), [Track("b0", "rotation", [0, 1], [a, b], rotation="nlerp")])
    u = np.linspace(0, 1, 1001)
    bs = b if a @ b >= 0 else -b
    want = (1 - u)[:, None] * a + u[:, None] * bs
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    np.testing.assert_allclose(clip.sample(u).rotation[:, 0], want, atol=1e-14)


def bezier_by_root(ctrl, u):
    cx1, cy1, cx2, cy2 = ctrl

    def bez(p1, p2, s):
        return 3 * (1 - s) ** 2 * s * p1 + 3 * (1 - s) * s * s * p2 + s ** 3

    s = np.array([0.0 if x <= 0 else 1.0 if x >= 1 else
                  brentq(lambda s, x=x: bez(cx1, cx2, s) - x, 0.0, 1.0, xtol=1e-16)
                  for x in u])
    return bez(cy1, cy2, s)


def test_bezier_tracks_sharing_keys_keep_their_own_curves():
    """Tracks of one time group reuse the eased weight only where the curve is the same."""
    s = chain(2, 1)
    ctrl = [(0.25, 0.1, 0.25, 1.0), (0.42, 0.0, 0.58, 1.0), (0.25, 0.1, 0.25, 1.0),
            (0.9, -0.3, 0.1, 1.3)]
    tracks = [Track("b0", ch, [0, 1], [0.0, 1.0], "bezier", bezier=c)
              for ch, c in zip(["angle", "length", "x", "y"], ctrl, strict=True)]
    clip = Clip("b", s, tracks)
    u = np.linspace(0, 1, 257)
    p = clip.sample(u)
    got = [p.rotation[:, 0], p.length[:, 0], p.translation[:, 0, 0], p.translation[:, 0, 1]]
    for values, c in zip(got, ctrl, strict=True):
        np.testing.assert_allclose(values, bezier_by_root(c, u), atol=1e-12)


def test_bezier_table_start_matches_full_solver_to_1e_9():
    """Solving from the packed per-segment table of curve parameters gives the solver's
    value from the full bracket, on random curves and on the steep ends (control x 0 or 1),
    and the table holds x(s) = k / steps."""
    from bones.anim.packed import BEZIER_STEPS, bezier_table
    rng = np.random.default_rng(11)
    ctrl = np.column_stack([rng.uniform(0, 1, 400), rng.uniform(-1, 2, 400),
                            rng.uniform(0, 1, 400), rng.uniform(-1, 2, 400)])
    ctrl[:40, 0], ctrl[40:80, 2], ctrl[80:100, [0, 2]] = 0.0, 1.0, [1.0, 0.0]
    table = bezier_table(ctrl)
    cx1, cx2, s = ctrl[:, :1], ctrl[:, 2:3], table
    x = 3 * (1 - s) ** 2 * s * cx1 + 3 * (1 - s) * s * s * cx2 + s ** 3
    np.testing.assert_allclose(x, np.broadcast_to(np.linspace(0, 1, BEZIER_STEPS + 1),
                                                  x.shape), atol=1e-15)
    u = np.concatenate([rng.uniform(0, 1, 400), np.full(400, 1e-7),
                        np.linspace(0, 1, 400) ** 3])
    rows = np.tile(np.arange(400), 3)
    k = kernels()
    flat = table.ravel()
    got = np.array([k.bezier_weight_tabled(x, *ctrl[r], flat, r * (BEZIER_STEPS + 1),
                                           BEZIER_STEPS) for x, r in zip(u, rows, strict=True)])
    want = np.array([k.bezier_weight(x, *ctrl[r]) for x, r in zip(u, rows, strict=True)])
    np.testing.assert_allclose(got, want, atol=1e-9)
    np.testing.assert_allclose(got[:50], [bezier_by_root(ctrl[r], [x])[0]
                                          for x, r in zip(u[:50], rows[:50], strict=True)],
                               atol=1e-9)


def test_bezier_per_track_curves_kernel_matches_numpy_path():
    """A clip with a different Bézier curve per segment and track (the tabled solve in the
    kernel) against the NumPy path (the full-bracket solver) and the root by brentq."""
    s = chain(2, 3)
    rng = np.random.default_rng(12)
    times = np.linspace(0, 2, 7)
    tracks = [Track(b, ch, times, rng.normal(size=7), "bezier",
                    bezier=rng.uniform(0, 1, (6, 4))) for b in s.names
              for ch in ("angle", "length", "x")]
    clip = Clip("b", s, tracks)
    pk = clip.packed
    t = rng.uniform(-0.1, 2.1, 300)
    ids = np.zeros(len(t), dtype=np.int64)
    kern = pk.sample_flat(ids, t, parallel=False)
    ref = np.empty_like(kern)
    ref[:] = pk.rest
    sample_rows(pk, ids, t, pk.target, np.full(len(pk.target), ref.shape[1]), ref.reshape(-1))
    np.testing.assert_allclose(kern, ref, atol=1e-12)
    tr = tracks[4]
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, 5)
    u = np.clip((t - times[i]) / (times[1] - times[0]), 0, 1)
    f = np.array([bezier_by_root(tr.bezier[k], [x])[0] for k, x in zip(i, u, strict=True)])
    v = tr.values.reshape(-1)
    want = v[i] + (v[np.minimum(i + 1, 6)] - v[i]) * f
    np.testing.assert_allclose(unflatten(s, kern).length[:, 1], want, atol=1e-9)


def test_bezier_solver_numpy_twin_matches_kernel_to_1e_12():
    from bones.anim.curves import bezier_weights
    rng = np.random.default_rng(8)
    ctrl = np.column_stack([rng.uniform(0, 1, 500), rng.uniform(-1, 2, 500),
                            rng.uniform(0, 1, 500), rng.uniform(-1, 2, 500)])
    u = rng.uniform(0, 1, 500)
    k = kernels()
    want = np.array([k.bezier_weight(x, *c) for x, c in zip(u, ctrl, strict=True)])
    np.testing.assert_allclose(bezier_weights(u, ctrl), want, atol=1e-12)
    np.testing.assert_allclose(want[:40], [bezier_by_root(c, [x])[0]
                                           for x, c in zip(u[:40], ctrl[:40], strict=True)],
                               atol=1e-9)


# ----------------------------------------------------------------- prepared sampler
@pytest.mark.parametrize("folder, name", [("gltf", "Fox.glb"), ("gltf", "CesiumMan.glb")])
def test_sampler_equals_clip_sample_and_fk(folder, name):
    asset = bones.load(data_file(folder, name))
    for clip in asset.clips.values():
        for wrap, reverse in (("loop", False), ("clamp", True), ("pingpong", False)):
            sampler = clip.sampler(wrap=wrap, reverse=reverse)
            times = np.r_[np.linspace(-1, 2.5 * clip.duration, 23), 0.3, 0.3, 0.1]
            for t in times:  # forward, then repeated and backward
                want = clip.sample(np.array([t]), wrap=wrap, reverse=reverse)[0]
                world = sampler.world(float(t))
                assert sampler.pose.allclose(want, atol=1e-12)
                np.testing.assert_allclose(world, bones.fk(asset.skeleton, want), atol=1e-12)
                assert sampler.sample(float(t)).allclose(want, atol=1e-12)


def test_sampler_on_a_2d_tutorial_clip_and_sample_into():
    clip = human_walk()
    sampler = clip.sampler()
    pose = clip.skeleton.rest_pose()
    for t in np.linspace(0, 3, 31):
        want = clip.sample(t)
        assert sampler.sample_into(t, pose) is pose
        assert pose.allclose(want, atol=1e-12)
        np.testing.assert_allclose(sampler.world(t), bones.fk(clip.skeleton, want), atol=1e-12)


# ----------------------------------------------------------------- crowd
def test_crowd_world_equals_blend_then_fk():
    skel = human_skeleton()
    walk = human_walk()
    run = Clip("run", skel, [Track(t.bone, t.channel, t.times * 0.6, t.values * 1.3,
                                   "smooth") for t in walk.tracks], wrap="loop")
    bank = ClipBank([walk, run])
    rng = np.random.default_rng(9)
    times = rng.uniform(0, 3, (300, 2))
    w = rng.uniform(0, 1, (300, 2))
    pose, world = bank.world(np.array([[0, 1]]), times, w)
    rows = bank.sample_flat(np.array([[0, 1]]), times)
    old = unflatten(skel, blend_many_flat(skel, rows, w))
    assert pose.allclose(old, atol=0)
    np.testing.assert_array_equal(world, bones.fk(skel, old))
    np.testing.assert_allclose(bank.world(np.array([[0, 1]]), times, w, parallel=True)[1],
                               world, atol=1e-12)


# ----------------------------------------------------------------- start-up
def run_python(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=120).stdout


def test_import_bones_anim_loads_no_kernel_module():
    out = run_python("import sys, bones.anim; print(sorted(m for m in sys.modules "
                     "if m.startswith('bones.anim._')))")
    assert out.strip() == "[]"


def test_sampling_a_small_clip_loads_no_sampling_kernel():
    out = run_python("import sys, bones; from bones.samples import human_walk\n"
                     "c = human_walk(); c.sample([0.0, 0.25, 0.5]); c.sample(0.7)\n"
                     "print('bones.anim._kernels' in sys.modules)")
    assert out.strip() == "False"


def test_import_bones_anim_imports_no_numba_of_its_own():
    below = run_python("import sys, bones.pose, bones.skeleton, bones.math; "
                       "print('numba' in sys.modules)")
    if below.strip() == "True":
        pytest.skip("bones.pose or bones.math imports numba at import time (not this package)")
    assert run_python("import sys, bones.anim; print('numba' in sys.modules)").strip() \
        == "False"


# ----------------------------------------------------------------- key-row layouts
def segment_values(tr: Track, t: np.ndarray, weight) -> np.ndarray:
    """A vector track's values (N, C) at times t inside its keys, segment by segment: the
    key values lerped by weight(segment, u) (u the normalised time)."""
    i = np.clip(np.searchsorted(tr.times, t, side="right") - 1, 0, tr.key_count - 2)
    u = (t - tr.times[i]) / (tr.times[i + 1] - tr.times[i])
    f = np.array([weight(k, x) for k, x in zip(i, u, strict=True)])[:, None]
    return tr.values[i] + (tr.values[i + 1] - tr.values[i]) * f


def test_groups_take_the_key_row_layout_their_curves_allow():
    from bones.anim.packed import BEZIER_ROWS, HERMITE_ROWS, LINEAR_ROWS
    s = chain(2, 2)
    t3, t4, t5, t6 = (np.linspace(0, 1, k) for k in (3, 4, 5, 6))
    clip = Clip("k", s, [
        Track("b0", "angle", t3, [0, 1, 0]), Track("b1", "angle", t3, [1, 0, 1]),
        Track("b0", "x", t4, [0, 1, 0, 2], ["smooth", "linear", "smooth"]),
        Track("b0", "y", t5, [0, 1, 0, 2, 1], "bezier", bezier=[0.2, 0.0, 0.8, 1.0]),
        Track("b1", "x", t6, [0, 1, 0, 2, 1, 0], ["bezier", "linear", "step", "linear",
                                                  "linear"], bezier=[0.2, 0.0, 0.8, 1.0]),
        Track("b1", "y", [0, 1], [0, 1], "sine_in"),
    ])
    pk = clip.packed
    by_keys = {int(pk.key0[g + 1] - pk.key0[g]): int(pk.soa_kind[g])
               for g in range(len(pk.soa_kind))}
    assert by_keys == {3: LINEAR_ROWS, 4: HERMITE_ROWS, 5: BEZIER_ROWS, 6: -1, 2: -1}


def test_hermite_rows_match_scipy_cubic_hermite_and_linear_segments():
    """Smooth, hermite and linear segments of one time group (Hermite key rows) against
    SciPy's CubicHermiteSpline of each segment and the straight line of linear ones."""
    from scipy.interpolate import CubicHermiteSpline
    rng = np.random.default_rng(21)
    s = chain(2, 3)
    times = np.sort(rng.uniform(0, 3, 8))
    codes = ["smooth", "linear", "smooth", "smooth", "linear", "smooth", "smooth"]
    tracks = [Track(b, "angle", times, rng.normal(size=8), codes) for b in s.names]
    tracks.append(Track("b1", "x", times, rng.normal(size=8), "hermite",
                        in_tangents=rng.normal(size=8), out_tangents=rng.normal(size=8)))
    tracks.append(Track("b2", "translation", times, rng.normal(size=(8, 2)), "smooth"))
    clip = Clip("h", s, tracks)
    from bones.anim.packed import HERMITE_ROWS
    assert clip.packed.soa_kind.tolist() == [HERMITE_ROWS]
    t = np.sort(rng.uniform(times[0], times[-1], 500))
    pose = clip.sample(t)
    got = [pose.rotation[:, 0], pose.rotation[:, 1], pose.rotation[:, 2],
           pose.translation[:, 1, 0], pose.translation[:, 2]]
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, 6)
    for tr, values in zip(tracks, got, strict=True):
        v = tr.values.reshape(8, -1)
        if tr.in_tangents is not None:
            m_in, m_out = tr.in_tangents.reshape(8, -1), tr.out_tangents.reshape(8, -1)
        else:  # Catmull-Rom for uneven keys, one-sided at the ends (bones.anim.curves)
            m = np.empty_like(v)
            m[1:-1] = (v[2:] - v[:-2]) / (times[2:] - times[:-2])[:, None]
            m[0] = (v[1] - v[0]) / (times[1] - times[0])
            m[-1] = (v[-1] - v[-2]) / (times[-1] - times[-2])
            m_in = m_out = m
        want = np.empty((len(t), v.shape[1]))
        for k in range(7):
            at = i == k
            seg = tr.interpolation[k] if len(tr.interpolation) > 1 else tr.interpolation[0]
            if seg == "linear":
                u = (t[at] - times[k]) / (times[k + 1] - times[k])
                want[at] = v[k] + (v[k + 1] - v[k]) * u[:, None]
            else:
                spline = CubicHermiteSpline(times[k: k + 2], v[k: k + 2],
                                            np.stack([m_out[k], m_in[k + 1]]))
                want[at] = spline(t[at])
        np.testing.assert_allclose(values.reshape(len(t), -1), want, atol=1e-12)
    kernel, numpy_rows = both_paths(clip, np.concatenate([t, times, [-1.0, 9.0]]))
    np.testing.assert_allclose(kernel, numpy_rows, rtol=0, atol=1e-12)


def test_bezier_rows_solve_flat_slopes_and_linear_segments():
    """Bézier key rows with curves whose x(s) has a vanishing slope (at an end, or inside:
    cx1 = 1, cx2 = 0), where the vectorised Halley steps hand over to the bracketed solver,
    and linear segments in the same group, against brentq's root and the NumPy path."""
    from bones.anim.packed import BEZIER_ROWS
    s = chain(2, 2)
    times = np.array([0.0, 0.4, 1.0, 1.3, 2.0])
    ctrl = np.array([[0.0, 0.0, 1.0, 1.0], [1.0, 0.2, 0.0, 0.8], [0.0, 0.5, 0.0, 0.5],
                     [1.0, 1.3, 1.0, -0.3]])
    rng = np.random.default_rng(22)
    codes = ["bezier", "linear", "bezier", "bezier"]
    tracks = [Track(b, ch, times, rng.normal(size=5), codes, bezier=np.roll(ctrl, k, axis=0))
              for k, (b, ch) in enumerate((b, ch) for b in s.names for ch in ("angle", "x"))]
    clip = Clip("z", s, tracks)
    assert clip.packed.soa_kind.tolist() == [BEZIER_ROWS]
    t = np.concatenate([np.sort(rng.uniform(0, 2, 400)), times[:-1] + 1e-9])
    pose = clip.sample(t)
    got = [pose.rotation[:, 0], pose.translation[:, 0, 0], pose.rotation[:, 1],
           pose.translation[:, 1, 0]]
    for tr, values in zip(tracks, got, strict=True):
        def weight(k, u, tr=tr):
            return u if codes[k] == "linear" else bezier_by_root(tr.bezier[k], [u])[0]
        np.testing.assert_allclose(values, segment_values(tr, t, weight)[:, 0], atol=1e-9)
    # where x'(s) vanishes the root moves by about the square root of rounding, so two
    # solvers that both meet |x(s) - u| < 1e-15 may differ there by ~1e-10; elsewhere 1e-12
    kernel, numpy_rows = both_paths(clip, t)
    np.testing.assert_allclose(kernel, numpy_rows, rtol=0, atol=1e-9)
    assert np.mean(np.abs(kernel - numpy_rows) <= 1e-12) > 0.99


def test_a_bank_keeps_the_setup_pose_where_only_other_clips_key():
    s = chain(2, 3)
    a = Clip("a", s, [Track("b0", "angle", [0, 1], [0.5, 1.5]),
                      Track("b1", "length", [0, 1], [2.0, 3.0])])
    b = Clip("b", s, [Track("b1", "angle", [0, 1], [-1.0, 1.0]),
                      Track("b1", "length", [0, 1], [4.0, 5.0])])
    bank = ClipBank([a, b])
    assert bank.packed.always_keyed.sum() == 1  # b1's length, keyed by both
    rest = s.rest_pose()
    pose = bank.sample([0, 1, 0, 1], [0.5, 0.5, 0.25, 0.75])
    np.testing.assert_allclose(pose.rotation[:, 1], [rest.rotation[1], 0.0, rest.rotation[1],
                                                     0.5])
    np.testing.assert_allclose(pose.rotation[:, 0], [1.0, rest.rotation[0], 0.75,
                                                     rest.rotation[0]])
    np.testing.assert_allclose(pose.length[:, 1], [2.5, 4.5, 2.25, 4.75])
    np.testing.assert_allclose(pose.length[:, 0], rest.length[0])
    np.testing.assert_allclose(pose.translation, np.broadcast_to(rest.translation, (4, 3, 2)))


# ----------------------------------------------------------------- batches through clip.sample
def scipy_poses(clip: Clip, times: np.ndarray) -> bones.Pose:
    """The clip's poses at clip-local times, written here: SciPy's Slerp per (linear) rotation
    track, np.interp per component of the others, the setup pose elsewhere."""
    skel = clip.skeleton
    n = len(times)
    rest = skel.rest_pose()
    fields = {f: np.broadcast_to(getattr(rest, f), (n, *getattr(rest, f).shape)).copy()
              for f in ("translation", "rotation", "scale", "length")}
    for bone, tr in zip(clip.bone_ids, clip.tracks, strict=True):
        t = np.clip(times, tr.times[0], tr.times[-1])
        if tr.is_quaternion:
            wxyz = tr.eval_values
            if tr.key_count == 1:
                got = np.broadcast_to(wxyz[0], (n, 4))
            else:
                xyzw = Slerp(tr.times, Rotation.from_quat(wxyz[:, [1, 2, 3, 0]]))(t).as_quat()
                got = xyzw[:, [3, 0, 1, 2]]
                # SciPy's sign is its own: take the one nearer the segment's start key
                seg = np.clip(np.searchsorted(tr.times, t, side="right") - 1, 0,
                              tr.key_count - 1)
                got = got * np.sign(np.einsum("ij,ij->i", got, wxyz[seg]))[:, None]
            fields["rotation"][:, bone] = got
            continue
        cols = [np.interp(t, tr.times, tr.values[:, c]) for c in range(tr.width)]
        field = {"translation": "translation", "scale": "scale", "length": "length"}[
            tr.channel]
        if field == "length":
            fields["length"][:, bone] = cols[0]
        else:
            fields[field][:, bone] = np.column_stack(cols)
    return bones.Pose(**fields)


@pytest.mark.parametrize("folder, name", REAL[:3])
@pytest.mark.parametrize("count", [7, 1000])
def test_real_clips_at_sorted_times_match_scipy_slerp_and_interp(folder, name, count):
    """The public batch call (the kernel's vectorised key-row loops, its setup-pose fill) at
    sorted and unsorted times against SciPy; every rotation unit."""
    asset = bones.load(data_file(folder, name))
    clip = max(asset.clips.values(), key=lambda c: c.key_count)
    assert all(np.all(t.codes == LINEAR) for t in clip.tracks)
    rng = np.random.default_rng(count)
    times = np.sort(rng.uniform(-0.1, clip.duration + 0.1, count))
    want = scipy_poses(clip, np.clip(times, 0.0, clip.duration))
    for order in (np.arange(count), rng.permutation(count)):
        got = clip.sample(times[order])
        assert got.shape == (count,)
        for f in ("translation", "rotation", "scale", "length"):
            np.testing.assert_allclose(getattr(got, f), getattr(want, f)[order], rtol=0,
                                       atol=1e-12, err_msg=f)
        np.testing.assert_allclose(np.linalg.norm(got.rotation, axis=-1), 1.0, atol=1e-14)
    flat = clip.packed.sample_flat(np.zeros(count, dtype=np.int64), np.clip(times, 0.0,
                                                                            clip.duration))
    assert unflatten(clip.skeleton, flat).allclose(clip.sample(times), atol=0)


@pytest.mark.parametrize("bones_animated", [1, 3, 5, 6, 9, 13])
def test_key_rows_of_any_width_match_hand_slerp_and_lerp(bones_animated):
    """Groups of 1 to 13 quaternions and translation runs broken by unanimated bones (the
    vectorised loops' remainders and short runs) against slerp and lerp written here."""
    rng = np.random.default_rng(bones_animated)
    s = chain(3, 16)
    moving = np.sort(rng.choice(16, bones_animated, replace=False))
    times = np.linspace(0.0, 1.0, 6)
    keys = {b: quat.normalize(rng.normal(size=(6, 4))) for b in moving}
    steps = {b: rng.normal(size=(6, 3)) for b in moving}
    tracks = [Track(f"b{b}", "rotation", times, keys[b]) for b in moving]
    tracks += [Track(f"b{b}", "translation", times, steps[b]) for b in moving[::2]]
    clip = Clip("c", s, tracks)
    t = rng.uniform(0.0, 1.0, 300)
    pose = clip.sample(t)
    seg = np.minimum((t * 5).astype(int), 4)
    u = t * 5 - seg
    for b in moving:
        q = clip.track(f"b{b}", "rotation").eval_values
        a, c = q[seg], q[seg + 1]
        theta = np.arccos(np.clip(np.einsum("ij,ij->i", a, c), -1.0, 1.0))
        wa = np.where(theta > 1e-9, np.sin((1 - u) * theta) / np.sin(theta), 1 - u)
        wb = np.where(theta > 1e-9, np.sin(u * theta) / np.sin(theta), u)
        want = wa[:, None] * a + wb[:, None] * c
        np.testing.assert_allclose(pose.rotation[:, b], want, atol=1e-9)
    for b in moving[::2]:
        v = steps[b]
        np.testing.assert_allclose(pose.translation[:, b],
                                   v[seg] + (v[seg + 1] - v[seg]) * u[:, None], atol=1e-12)
    still = np.setdiff1d(np.arange(16), moving)
    np.testing.assert_array_equal(pose.rotation[:, still],
                                  np.broadcast_to(s.rest_pose().rotation[still],
                                                  (300, len(still), 4)))


def test_crowd_wraps_play_times_and_names_bad_input():
    walk = human_walk()
    bank = ClipBank([walk])
    t = np.linspace(-3.0, 7.0, 41)
    for wrap in ("clamp", "loop", "pingpong"):
        got = bank.blend(np.zeros((41, 1), dtype=np.int64), t[:, None], np.ones((41, 1)),
                         wrap=wrap)
        assert got.allclose(walk.sample(t, wrap=wrap), atol=1e-12), wrap
    ids = np.zeros((2, 1), dtype=np.int64)
    bad = {"sample times must be finite": dict(times=[[0.5], [np.nan]]),
           "finite and >= 0": dict(weights=[[1.0], [-1.0]]),
           "must be finite": dict(weights=[[np.inf], [1.0]]),
           "out of range 0..0": dict(clips=np.array([[0], [1]], dtype=np.int64)),
           "unknown wrap mode": dict(wrap="bounce")}
    for message, change in bad.items():
        args = dict(clips=ids, times=[[0.5], [0.5]], weights=[[1.0], [1.0]], wrap="loop")
        args.update(change)
        with pytest.raises(ValueError, match=message):
            bank.world(args["clips"], args["times"], args["weights"], args["wrap"])
    with pytest.raises(ValueError, match="out of range"):
        bank.blend(np.array([[-1]], dtype=np.int64), [[0.0]], [[1.0]])


@pytest.mark.parametrize("count", [3, 1000])
def test_sample_into_an_earlier_result_overwrites_it_with_the_fresh_poses(count):
    asset = bones.load(data_file("gltf", "Fox.glb"))
    walk, run = asset.clips["Walk"], asset.clips["Run"]
    rng = np.random.default_rng(count)
    first, second = rng.uniform(0, 1, (2, count))
    out = walk.sample(first)
    rotation = out.rotation
    again = walk.sample(second, out=out)
    assert again is out and again.rotation is rotation
    assert again.allclose(walk.sample(second), atol=0)
    assert run.sample(first, out=out).allclose(run.sample(first), atol=0)  # same skeleton
    want = scipy_poses(run, np.clip(first, 0, run.duration))
    np.testing.assert_allclose(out.rotation, want.rotation, atol=1e-12)
    grid_times = rng.uniform(0, 1, (2, 3, count))
    grid = walk.sample(grid_times[0])
    assert walk.sample(grid_times[1], out=grid).allclose(walk.sample(grid_times[1]), atol=0)
    for wrong in (walk.sample(first[:-1]), asset.skeleton.rest_pose().broadcast_to((count,)),
                  walk.sample(first).copy()):
        with pytest.raises(ValueError, match="out must be a Pose that sample"):
            walk.sample(first, out=wrong)


def test_threaded_kernel_writes_what_the_serial_one_does():
    """sample_parallel (blocks of rows on Numba's threads, the setup-pose fill per row) gives
    the serial kernel's bits, in Pose buffers and in flat rows."""
    asset = bones.load(data_file("gltf", "Fox.glb"))
    pk = asset.clips["Walk"].packed
    rng = np.random.default_rng(12)
    times = np.sort(rng.uniform(0, asset.clips["Walk"].duration, 1000))
    ids = np.zeros(1000, dtype=np.int64)
    serial = pk.sample_pose(ids, times, (1000,), parallel=False)
    threaded = pk.sample_pose(ids, times, (1000,), parallel=True)
    assert threaded.allclose(serial, atol=0)
    np.testing.assert_array_equal(pk.sample_flat(ids, times, parallel=True),
                                  pk.sample_flat(ids, times, parallel=False))
    assert serial.allclose(scipy_poses(asset.clips["Walk"], times), atol=1e-12)
