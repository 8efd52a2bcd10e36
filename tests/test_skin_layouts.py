"""Every skinning path (Numba serial and parallel, the prepared Deformer with and without
normals, NumPy) against v' = Σ wᵢ Mᵢ v written out here, for the awkward meshes: 1 to 8
influences, zero weights, unsorted and repeated ids, padding, one vertex, no vertices, and
sizes around the kernels' blocks of vertices. Also the real glTF skins through the Deformer."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones._threads import set_threads
from bones.skin import _kernels
from test_skin_gltf import CASES, Gltf, ours_from_arrays

from conftest import data_file


def blend_by_hand(world, inverse_bind, ids, weights, points):
    """Σ_k w_k (world[id_k] · inverse_bind[id_k]) · (p, 1), one influence at a time, float64.
    world (N, J, 4, 4); ids (V, K) with -1 for padding; points (V, 3) -> (N, V, 3)."""
    mats = np.asarray(world, dtype=np.float64) @ inverse_bind
    out = np.zeros((len(mats), len(points), 3))
    homo = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    for k in range(ids.shape[1]):
        used = ids[:, k] >= 0
        m = mats[:, ids[used, k]]                                   # (N, U, 4, 4)
        out[:, used] += weights[used, k, None] * np.einsum("nuij,uj->nui", m, homo[used])[..., :3]
    return out


def normals_by_hand(world, inverse_bind, ids, weights, normals):
    """Unit Σ_k w_k N_k n with N_k the inverse transpose of bone k's linear part times
    |det|, scaled to Frobenius norm √3 (the Skin's rule), computed with np.linalg.inv."""
    lin = (np.asarray(world, dtype=np.float64) @ inverse_bind)[..., :3, :3]
    det = np.linalg.det(lin)
    n_mats = np.swapaxes(np.linalg.inv(lin), -1, -2) * np.abs(det)[..., None, None]
    n_mats /= (np.linalg.norm(n_mats, axis=(-2, -1)) / np.sqrt(3.0))[..., None, None]
    out = np.zeros((len(lin), len(normals), 3))
    for k in range(ids.shape[1]):
        used = ids[:, k] >= 0
        out[:, used] += weights[used, k, None] * np.einsum("nuij,uj->nui",
                                                           n_mats[:, ids[used, k]],
                                                           normals[used])
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def awkward_mesh(rng, n_vertices, k, n_bones=9, zero_weights=True):
    """Unsorted ids (repeats allowed), some padding (-1), some real influences of weight 0;
    every vertex keeps one influence of weight > 0."""
    ids = rng.integers(0, n_bones, (n_vertices, k))
    w = rng.uniform(0.05, 1.0, (n_vertices, k))
    if k > 1:
        pad = rng.random((n_vertices, k)) < 0.25
        pad[:, 0] = False
        ids[pad] = -1
        w[pad] = 0.0
        if zero_weights:
            zero = (rng.random((n_vertices, k)) < 0.2) & ~pad
            zero[:, 0] = False
            w[zero] = 0.0
    order = np.argsort(rng.random((n_vertices, k)), axis=1)      # first slot not special
    ids, w = np.take_along_axis(ids, order, 1), np.take_along_axis(w, order, 1)
    normals = rng.normal(size=(n_vertices, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    inverse_bind = np.tile(np.eye(4), (n_bones, 1, 1))
    inverse_bind[:, :3, :] += 0.3 * rng.normal(size=(n_bones, 3, 4))
    skin = bones.Skin(rng.normal(size=(n_vertices, 3)) * 2, ids, w, inverse_bind,
                      normals=normals)
    world = np.tile(np.eye(4), (2, n_bones, 1, 1))
    world[..., :3, :] += rng.normal(size=(2, n_bones, 3, 4))
    return skin, world


def _tolerance(dtype, ref):
    return (1e-10 if dtype == np.float64 else 2e-5) * max(1.0, float(np.abs(ref).max()))


@pytest.mark.parametrize("k", range(1, 9))
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_every_path_is_the_weighted_sum_for_1_to_8_influences(k, dtype):
    rng = np.random.default_rng(100 + k)
    skin, world = awkward_mesh(rng, 333, k)
    want = blend_by_hand(world, skin.inverse_bind, skin.bone_ids, skin.weights, skin.positions)
    tol = _tolerance(dtype, want)
    w32 = world.astype(dtype)
    np.testing.assert_allclose(skin.deform(w32, dtype=dtype), want, atol=tol, rtol=0)
    np.testing.assert_allclose(skin.deform(w32, dtype=dtype, backend="numpy"), want,
                               atol=tol, rtol=0)
    deformer = skin.deformer(shape=(2,), dtype=dtype, normals=True)
    np.testing.assert_allclose(deformer(w32), want, atol=tol, rtol=0)
    n_want = normals_by_hand(world, skin.inverse_bind, skin.bone_ids, skin.weights,
                             skin.normals)
    n_tol = 1e-4 if dtype == np.float32 else 1e-10
    np.testing.assert_allclose(deformer.normals, n_want, atol=n_tol, rtol=0)
    np.testing.assert_allclose(skin.deform_normals(w32, dtype=dtype), n_want, atol=n_tol,
                               rtol=0)
    # dual quaternions: the kernel and the Deformer against the NumPy reference
    dqs_want = skin.deform(world, "dqs", backend="numpy")
    np.testing.assert_allclose(skin.deform(w32, "dqs", dtype=dtype), dqs_want,
                               atol=_tolerance(dtype, dqs_want), rtol=0)
    np.testing.assert_allclose(skin.deformer("dqs", shape=(2,), dtype=dtype)(w32), dqs_want,
                               atol=_tolerance(dtype, dqs_want), rtol=0)


@pytest.mark.parametrize("n_vertices", [_kernels.BLOCK - 1, _kernels.BLOCK, _kernels.BLOCK + 1,
                                        2 * _kernels.BLOCK + 3])
@pytest.mark.parametrize("threads", [1, 2])
def test_block_edges_and_poses_never_overwrite_each_other(n_vertices, threads):
    # each vertex's 4-wide store spills onto the next vertex; the last vertex of a block
    # (and of a pose) must not spill into the next block, the next pose or past the array
    rng = np.random.default_rng(n_vertices)
    skin, world = awkward_mesh(rng, n_vertices, 4)
    world = np.stack([world, world[::-1]])                       # (2, 2, J, 4, 4): 4 poses
    want = blend_by_hand(world.reshape(4, *world.shape[2:]), skin.inverse_bind, skin.bone_ids,
                         skin.weights, skin.positions).reshape(2, 2, n_vertices, 3)
    size = want.size
    sentinel = np.float32(12345.0)
    buffer = np.full(size + 8, sentinel, dtype=np.float32)
    out = buffer[4:4 + size].reshape(want.shape)
    try:
        set_threads(threads)
        for work in (skin.deform, skin.deformer(shape=(2, 2))):
            out[...] = sentinel
            got = work(world.astype(np.float32), out=out)
            assert got is out
            np.testing.assert_allclose(out, want, atol=_tolerance(np.float32, want), rtol=0)
            assert np.all(buffer[:4] == sentinel) and np.all(buffer[4 + size:] == sentinel)
    finally:
        set_threads(None)


def test_a_parallel_call_agrees_with_the_serial_one_on_a_large_mesh():
    rng = np.random.default_rng(7)
    skin, world = awkward_mesh(rng, 50_000, 4, n_bones=40)
    deformer = skin.deformer(shape=(2,), normals=True)
    results = []
    try:
        for threads in (1, 2):
            set_threads(threads)
            results.append((deformer(world.astype(np.float32)).copy(), deformer.normals.copy()))
    finally:
        set_threads(None)
    np.testing.assert_allclose(results[0][0], results[1][0], atol=1e-6, rtol=0)
    np.testing.assert_allclose(results[0][1], results[1][1], atol=1e-6, rtol=0)


def test_a_single_vertex_and_an_empty_mesh():
    rng = np.random.default_rng(8)
    skin, world = awkward_mesh(rng, 1, 3)
    want = blend_by_hand(world, skin.inverse_bind, skin.bone_ids, skin.weights, skin.positions)
    for dtype in (np.float32, np.float64):
        np.testing.assert_allclose(skin.deformer(shape=(2,), dtype=dtype)(world), want,
                                   atol=_tolerance(dtype, want), rtol=0)
        np.testing.assert_allclose(skin.deform(world, dtype=dtype), want,
                                   atol=_tolerance(dtype, want), rtol=0)
    empty = bones.Skin(np.zeros((0, 3)), np.zeros((0, 2), dtype=int), np.zeros((0, 2)),
                       skin.inverse_bind, normals=np.zeros((0, 3)))
    for method in ("lbs", "dqs"):
        assert empty.deform(world, method).shape == (2, 0, 3)
        deformer = empty.deformer(method, shape=(2,), normals=True)
        assert deformer(world).shape == (2, 0, 3) and deformer.normals.shape == (2, 0, 3)


def test_zero_weight_columns_are_left_out_of_the_kernel_layout():
    from bones.skin.skin import kernel_inputs

    ids = np.array([[3, 1, 0, 2], [2, -1, 1, -1], [0, 1, 2, -1]])
    w = np.array([[0.2, 0.8, 0.0, 0.0], [0.5, 0.0, 0.5, 0.0], [0.0, 1.0, 0.0, 0.0]])
    skin = bones.Skin(np.eye(3), ids, w, np.tile(np.eye(4), (4, 1, 1)))
    inputs = kernel_inputs(skin, np.dtype(np.float32), normals=False)
    assert inputs.ids.shape == (3, 2)                          # at most two weights > 0
    np.testing.assert_array_equal(inputs.weights,
                                  np.float32([[0.8, 0.2], [0.5, 0.5], [1.0, 0.0]]))
    np.testing.assert_array_equal(inputs.ids[:, 0], [1, 2, 1])


def test_the_deformer_keeps_its_buffers_and_checks_shapes():
    rng = np.random.default_rng(9)
    skin, world = awkward_mesh(rng, 50, 3)
    deformer = skin.deformer(shape=(2,))
    first = deformer(world)
    assert first is deformer.positions and first.dtype == np.float32
    second = deformer(world[::-1].copy())
    assert second is first
    np.testing.assert_allclose(second[0], skin.deform(world[1], dtype=np.float32), atol=1e-4)
    with pytest.raises(ValueError, match="world must have shape"):
        deformer(world[0])
    with pytest.raises(ValueError, match="out must be"):
        deformer(world, out=np.empty((2, 50, 3)))              # float64, deformer is float32
    with pytest.raises(ValueError, match="no normals"):
        skin.replace(normals=None).deformer(normals=True)
    with pytest.raises(ValueError, match="method"):
        skin.deformer("slerp")


@pytest.mark.parametrize("method", ["lbs", "dqs"])
def test_deformer_of_a_2d_skin_and_under_dqs_matches_deform(method):
    b = bones.SkeletonBuilder(dim=2)
    for i in range(4):
        b.add_bone(f"b{i}", f"b{i - 1}" if i else None, rotation=0.3 * i, length=10.0)
    skeleton = b.build()
    rng = np.random.default_rng(10)
    ids = np.stack([rng.choice(4, 2, replace=False) for _ in range(40)])
    w = rng.random((40, 2)) + 0.1
    skin = bones.Skin.from_rest(skeleton, rng.uniform(-5, 30, (40, 2)), ids, w)
    pose = skeleton.rest_pose().broadcast_to((3,)).replace(rotation=rng.uniform(-1, 1, (3, 4)))
    world = bones.fk(skeleton, pose)
    got = skin.deformer(method, shape=(3,), dtype=np.float64)(world)
    np.testing.assert_allclose(got, skin.deform(world, method, backend="numpy"), atol=1e-9)
    if method == "lbs":
        homo = np.concatenate([skin.positions, np.zeros((40, 1))], axis=1)
        world3 = np.tile(np.eye(4), (3, 4, 1, 1))
        world3[..., :2, :2], world3[..., :2, 3] = world[..., :2, :2], world[..., :2, 2]
        bind3 = np.tile(np.eye(4), (4, 1, 1))
        ib = skin.inverse_bind
        bind3[:, :2, :2], bind3[:, :2, 3] = ib[:, :2, :2], ib[:, :2, 2]
        want = blend_by_hand(world3, bind3, ids, w, homo)[..., :2]
        np.testing.assert_allclose(got, want, atol=1e-9)


@pytest.mark.parametrize(("name", "animation", "times"), CASES)
def test_the_deformer_on_real_gltf_skins_matches_the_spec_evaluation(name, animation, times):
    gl = Gltf(data_file("gltf", name))
    skin, world = ours_from_arrays(gl, animation, times)
    deformer = skin.deformer(shape=(len(times),), dtype=np.float32)
    got = deformer(world.astype(np.float32))
    for k, t in enumerate(times):
        want = gl.reference_vertices(animation, t)
        np.testing.assert_allclose(got[k], want, atol=1e-5 * max(1.0, np.abs(want).max()),
                                   rtol=0)
