"""Linear blend skinning against the seed's formula v' = Σ wᵢ Mᵢ v, evaluated in the test."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bones
from bones.math import quaternion


def _gl_matrix(x, y, angle):
    """glTranslatef(x, y, 0) · glRotatef(angle): the tutorial's per-bone step, as a 3×3."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def _tutorial_world(lengths, angles):
    """World matrices of a chain the tutorial's getBoneMatrix way: translate to the parent's
    tip along its x axis, then rotate."""
    mats, m = [], np.eye(3)
    for i, a in enumerate(angles):
        m = m @ _gl_matrix(lengths[i - 1] if i else 0.0, 0.0, a)
        mats.append(m)
    return np.array(mats)


def _chain(lengths, angles):
    b = bones.SkeletonBuilder(dim=2)
    for i, (n, a) in enumerate(zip(lengths, angles, strict=True)):
        b.add_bone(f"b{i}", f"b{i - 1}" if i else None, rotation=a, length=n)
    return b.build()


def _random_influences(rng, n_vertices, n_bones, k):
    ids = np.stack([rng.choice(n_bones, k, replace=False) for _ in range(n_vertices)])
    w = rng.random((n_vertices, k)) + 0.05
    return ids, w / w.sum(axis=1, keepdims=True)


LENGTHS = [40.0, 30.0, 25.0, 20.0]
REST = [0.3, -0.4, 0.6, 0.2]
POSED = [1.1, 0.5, -0.9, 1.4]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_linear_blend_is_the_seed_formula(backend, dtype):
    rng = np.random.default_rng(1)
    skeleton = _chain(LENGTHS, REST)
    positions = rng.uniform(-50, 120, (60, 2))
    ids, w = _random_influences(rng, 60, 4, 3)
    skin = bones.Skin.from_rest(skeleton, positions, ids, w)
    world = bones.fk(skeleton, skeleton.rest_pose().replace(rotation=POSED))
    got = skin.deform(world, backend=backend, dtype=dtype)
    rest = _tutorial_world(LENGTHS, REST)
    posed = _tutorial_world(LENGTHS, POSED)
    want = np.zeros((60, 2))
    for v in range(60):
        p = np.array([*positions[v], 1.0])
        for b, wi in zip(ids[v], w[v], strict=True):
            want[v] += wi * (posed[b] @ np.linalg.inv(rest[b]) @ p)[:2]
    assert got.dtype == dtype and got.shape == (60, 2)
    np.testing.assert_allclose(got, want, atol=1e-9 if dtype == np.float64 else 1e-4)


def test_a_vertex_with_one_influence_of_weight_one_moves_exactly_with_its_bone():
    skeleton = _chain(LENGTHS, REST)
    local = np.array([[5.0, 2.0], [-3.0, 7.5], [12.0, -1.0]])   # points in bone 2's frame
    rest = bones.fk(skeleton, skeleton.rest_pose())
    mesh = bones.math.transform_points(rest[2], local)
    skin = bones.Skin.from_rest(skeleton, mesh, [[2], [2], [2]], [[1.0], [1.0], [1.0]])
    for angles in ([0.0, 0.0, 0.0, 0.0], POSED, [3.0, -2.0, 1.0, 0.5]):
        world = bones.fk(skeleton, skeleton.rest_pose().replace(rotation=angles))
        np.testing.assert_allclose(skin.deform(world),
                                   bones.math.transform_points(world[2], local), atol=1e-12)
        np.testing.assert_allclose(skin.deform(world, "dqs"),
                                   bones.math.transform_points(world[2], local), atol=1e-9)


def _random_3d(rng, n_bones=6, n_vertices=200, k=4, scale=None):
    parents = [-1] + [int(rng.integers(0, i)) for i in range(1, n_bones)]
    rot = quaternion.normalize(rng.normal(size=(n_bones, 4)))
    sk = bones.Skeleton([f"j{i}" for i in range(n_bones)], parents, dim=3,
                        rest_translation=rng.normal(size=(n_bones, 3)), rest_rotation=rot,
                        rest_length=rng.uniform(0, 2, n_bones))
    ids, w = _random_influences(rng, n_vertices, n_bones, k)
    normals = rng.normal(size=(n_vertices, 3))
    skin = bones.Skin.from_rest(sk, rng.normal(size=(n_vertices, 3)) * 3, ids, w,
                                normals=normals / np.linalg.norm(normals, axis=1)[:, None])
    pose = sk.rest_pose().broadcast_to((2, 3)).replace(
        rotation=quaternion.normalize(rng.normal(size=(2, 3, n_bones, 4))),
        scale=np.ones((2, 3, n_bones, 3)) if scale is None else scale(rng, n_bones))
    return sk, skin, bones.fk(sk, pose)


def test_a_skin_at_the_rest_pose_reproduces_the_bind_mesh():
    sk, skin, _ = _random_3d(np.random.default_rng(2))
    world = bones.fk(sk, sk.rest_pose())
    for method in ("lbs", "dqs"):
        np.testing.assert_allclose(skin.deform(world, method), skin.positions, atol=1e-9)
    np.testing.assert_allclose(skin.deform_normals(world), skin.normals, atol=1e-9)


def test_deform_is_batched_over_characters_and_times():
    _, skin, world = _random_3d(np.random.default_rng(3))
    assert world.shape[:2] == (2, 3)
    for method in ("lbs", "dqs"):
        batched = skin.deform(world, method)
        assert batched.shape == (2, 3, skin.n_vertices, 3)
        for c in range(2):
            for t in range(3):
                np.testing.assert_allclose(batched[c, t], skin.deform(world[c, t], method),
                                           atol=1e-12)


def _nonuniform(rng, n_bones):
    return rng.uniform(0.5, 2.0, (2, 3, n_bones, 3))


@pytest.mark.parametrize("scale", [None, _nonuniform])
@pytest.mark.parametrize("method", ["lbs", "dqs"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_numba_kernels_agree_with_the_numpy_reference(scale, method, dtype):
    _, skin, world = _random_3d(np.random.default_rng(4), scale=scale)
    # float64 to 1e-12; float32 to 1e-5 of the mesh's size (its own rounding is ~1e-7)
    tol = 1e-12 if dtype == np.float64 else 1e-5
    fast = skin.deform(world, method, dtype=dtype)
    ref = skin.deform(world, method, backend="numpy", dtype=np.float64)
    np.testing.assert_allclose(fast, ref, atol=tol * max(1.0, np.abs(ref).max()), rtol=0)
    fast_n = skin.deform_normals(world, method, dtype=dtype)
    ref_n = skin.deform_normals(world, method, backend="numpy", dtype=np.float64)
    np.testing.assert_allclose(fast_n, ref_n, atol=tol, rtol=0)
    np.testing.assert_allclose(np.linalg.norm(fast_n, axis=-1), 1.0, atol=1e-5)


def test_normals_use_the_inverse_transpose_under_non_uniform_scale():
    # one bone, rotated and stretched 3× along its x axis: a surface's tangent stretches,
    # and the deformed normal must stay perpendicular to the deformed tangent
    sk = bones.Skeleton(["b"], [-1], dim=3)
    n = np.array([[1.0, 1.0, 0.0]]) / np.sqrt(2)
    tangent = np.array([1.0, -1.0, 0.0])
    skin = bones.Skin([[0.0, 0.0, 0.0]], [[0]], [[1.0]], np.eye(4)[None], normals=n)
    q = quaternion.from_axis_angle([0.3, 1.0, 0.2], 0.8)
    pose = sk.rest_pose().replace(rotation=q[None], scale=[[3.0, 1.0, 1.0]])
    world = bones.fk(sk, pose)
    lin = world[0, :3, :3]
    for method in ("lbs", "dqs"):
        got = skin.deform_normals(world, method)[0]
        assert abs(got @ (lin @ tangent)) < 1e-12
        assert abs(np.linalg.norm(got) - 1.0) < 1e-12
        # naive transport by the linear part itself would not be perpendicular
        naive = lin @ n[0]
        assert abs(naive @ (lin @ tangent)) > 0.5
    # uniform scale turns normals by the rotation only
    pose = sk.rest_pose().replace(rotation=q[None], scale=[[2.5, 2.5, 2.5]])
    got = skin.deform_normals(bones.fk(sk, pose))[0]
    np.testing.assert_allclose(got, quaternion.rotate_vectors(q, n[0]), atol=1e-12)


def test_float32_world_gives_float32_and_out_is_filled_in_place():
    _, skin, world = _random_3d(np.random.default_rng(5))
    got = skin.deform(world.astype(np.float32))
    assert got.dtype == np.float32
    out = np.empty((2, 3, skin.n_vertices, 3))
    assert skin.deform(world, out=out) is out
    np.testing.assert_allclose(out, skin.deform(world), atol=1e-12)
    with pytest.raises(ValueError, match="out must be"):
        skin.deform(world, out=np.empty((3, skin.n_vertices, 3)))


def test_2d_out_and_dqs_of_a_2d_skin():
    skeleton = _chain(LENGTHS, REST)
    rng = np.random.default_rng(6)
    ids, w = _random_influences(rng, 30, 4, 2)
    skin = bones.Skin.from_rest(skeleton, rng.uniform(-40, 80, (30, 2)), ids, w)
    world = bones.fk(skeleton, skeleton.rest_pose().replace(rotation=POSED))
    out = np.empty((30, 2))
    assert skin.deform(world, "dqs", out=out) is out
    np.testing.assert_allclose(out, skin.deform(world, "dqs", backend="numpy"), atol=1e-9)
    assert out.shape == (30, 2) and np.all(np.isfinite(out))


@given(st.integers(1, 40), st.integers(1, 6), st.integers(1, 9), st.sampled_from([2, 3]),
       st.integers(1, 3), st.integers(0, 2**31))
@settings(max_examples=30)
def test_kernels_match_the_reference_for_any_shape(n_vertices, k, n_bones, dim, batch, seed):
    rng = np.random.default_rng(seed)
    ids = rng.integers(-1, n_bones, (n_vertices, k))
    ids[:, 0] = rng.integers(0, n_bones, n_vertices)
    w = np.where(ids >= 0, rng.random((n_vertices, k)) + 0.01, 0.0)
    inverse_bind = np.tile(np.eye(dim + 1), (n_bones, 1, 1))
    inverse_bind[:, :dim, :dim] += 0.3 * rng.normal(size=(n_bones, dim, dim))
    skin = bones.Skin(rng.normal(size=(n_vertices, dim)), ids, w, inverse_bind)
    world = np.tile(np.eye(dim + 1), (batch, n_bones, 1, 1))
    world[..., :dim, :] += rng.normal(size=(batch, n_bones, dim, dim + 1))
    for method in ("lbs", "dqs"):
        fast = skin.deform(world, method)
        ref = skin.deform(world, method, backend="numpy")
        assert fast.shape == (batch, n_vertices, dim)
        np.testing.assert_allclose(fast, ref, atol=1e-9 * max(1.0, np.abs(ref).max()))


def test_normals_survive_a_bone_scaled_to_zero():
    # hiding a part by scaling its bone to zero must not break the normals of the rest
    sk = bones.Skeleton(["keep", "hide"], [-1, -1], dim=3)
    n = np.array([[0.0, 0, 1], [0, 0, 1], [0, 1, 0]])
    skin = bones.Skin(np.zeros((3, 3)), [[0, 1], [1, -1], [0, -1]],
                      [[0.5, 0.5], [1.0, 0.0], [1.0, 0.0]], np.tile(np.eye(4), (2, 1, 1)),
                      normals=n)
    pose = sk.rest_pose().replace(scale=[[1.0, 1, 1], [0.0, 0, 0]])
    world = bones.fk(sk, pose)
    for method in ("lbs", "dqs"):
        got = skin.deform_normals(world, method)
        assert np.all(np.isfinite(got))
        np.testing.assert_allclose(got[[0, 2]], n[[0, 2]], atol=1e-12)
    # the Deformer scales its normals in the kernel: the hidden vertex's stays zero
    for dtype in (np.float64, np.float32):
        deformer = skin.deformer(normals=True, dtype=dtype)
        deformer(world)
        np.testing.assert_allclose(deformer.normals, [n[0], [0.0, 0, 0], n[2]], atol=1e-6)


@pytest.mark.parametrize("method", ["lbs", "dqs"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_serial_and_parallel_skinning_agree_and_reuse_out(method, dtype):
    from bones._threads import set_threads

    # 40,000 vertices x 4 influences x 6 poses: enough work for the parallel kernel
    _, skin, world = _random_3d(np.random.default_rng(11), n_vertices=40_000,
                                scale=_nonuniform)
    ref = skin.deform(world, method, backend="numpy", dtype=np.float64)
    tol = (1e-12 if dtype == np.float64 else 1e-5) * max(1.0, np.abs(ref).max())
    out = np.empty(ref.shape, dtype=dtype)
    try:
        for threads in (1, 2):
            set_threads(threads)
            got = skin.deform(world, method, dtype=dtype, out=out)
            assert got is out
            np.testing.assert_allclose(out, ref, atol=tol, rtol=0)
    finally:
        set_threads(None)


def test_lbs_blends_the_matrices_before_transforming_the_point():
    # with weights summing to 1, (Σ wᵢ Mᵢ) p and Σ wᵢ (Mᵢ p) are equal: check the kernel
    # against the blended-matrix form written out here, for weights that do not sum to 1 too
    rng = np.random.default_rng(12)
    n_bones, n_vertices = 5, 300
    ids = np.stack([rng.choice(n_bones, 3, replace=False) for _ in range(n_vertices)])
    w = rng.uniform(0.1, 1.0, (n_vertices, 3))               # not normalised
    skin = bones.Skin(rng.normal(size=(n_vertices, 3)), ids, w, np.tile(np.eye(4), (5, 1, 1)))
    world = np.tile(np.eye(4), (n_bones, 1, 1))
    world[:, :3, :] += rng.normal(size=(n_bones, 3, 4))
    blended = np.einsum("vk,vkij->vij", w, world[ids])
    want = np.einsum("vij,vj->vi", blended[:, :3, :3], skin.positions) + blended[:, :3, 3]
    np.testing.assert_allclose(skin.deform(world), want, atol=1e-12)


@pytest.mark.parametrize("world_dtype", [np.float32, np.float64, np.int64])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_prepared_deformer_blends_world_times_inverse_bind(world_dtype, dtype):
    """The prepared LBS path (its matrices made from world and inverse bind in one pass)
    against v' = Σ_k w_k (W_j · B_j) (p, 1), evaluated here."""
    rng = np.random.default_rng(11)
    n_bones, n_vertices = 7, 50
    ids, w = _random_influences(rng, n_vertices, n_bones, 3)
    bind = np.tile(np.eye(4), (n_bones, 1, 1))
    bind[:, :3, :3] = quaternion.to_matrix(quaternion.normalize(rng.normal(size=(n_bones, 4))))
    bind[:, :3, 3] = rng.normal(size=(n_bones, 3))
    points = rng.normal(size=(n_vertices, 3))
    skin = bones.Skin(points, ids, w, bind)
    world = np.tile(np.eye(4), (2, n_bones, 1, 1))
    world[..., :3, :3] = rng.integers(-3, 4, size=(2, n_bones, 3, 3))
    world[..., :3, 3] = rng.integers(-5, 6, size=(2, n_bones, 3))
    world = world.astype(world_dtype)
    skinning = world.astype(np.float64) @ bind
    homogeneous = np.append(points, np.ones((n_vertices, 1)), axis=1)
    want = np.einsum("vk,nvkij,vj->nvi", w, skinning[:, ids], homogeneous)[..., :3]
    deformer = skin.deformer(shape=(2,), dtype=dtype)
    got = deformer(world)
    assert got is deformer.positions and got.dtype == dtype
    tol = 1e-4 * np.abs(want).max() if dtype == np.float32 else 1e-10
    np.testing.assert_allclose(got, want, rtol=0, atol=tol)
    out = np.empty_like(got)
    assert deformer(world, out=out) is out
    np.testing.assert_array_equal(out, got)
