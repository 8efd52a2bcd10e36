"""`bones.skin.Morphs` and morph-then-skin deformation: the sparse Numba kernels and the
NumPy reference against dense formulas written here (base + weights @ deltas, then
Σ_k w_k M_k v), batched, in float64 and float32, 2D and 3D, LBS and DQS, with normals."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bones.skin import Morphs, Skin

RNG = np.random.default_rng(7)


def random_targets(v: int, t: int, share: float = 0.1, dim: int = 3, normals: bool = False,
                   seed: int = 0) -> tuple[Morphs, np.ndarray, np.ndarray | None]:
    """Morphs of t targets each moving a random `share` of v vertices, with its dense
    deltas (t, v, dim) (and normal deltas)."""
    rng = np.random.default_rng(seed)
    dense = np.zeros((t, v, dim))
    dn = np.zeros((t, v, 3)) if normals else None
    for k in range(t):
        sel = rng.choice(v, max(1, int(share * v)), replace=False)
        dense[k, sel] = rng.normal(size=(len(sel), dim))
        if normals:
            dn[k, sel] = 0.3 * rng.normal(size=(len(sel), 3))
    m = Morphs.from_dense(dense, normals=dn, names=[f"t{k}" for k in range(t)],
                          weights=rng.random(t))
    return m, dense, dn


def random_skin(v: int, j: int, morphs: Morphs | None, dim: int = 3, normals: bool = False,
                seed: int = 1) -> Skin:
    rng = np.random.default_rng(seed)
    ids = rng.integers(0, j, size=(v, 4))
    w = rng.random((v, 4))
    w /= w.sum(axis=1, keepdims=True)
    ib = np.tile(np.eye(dim + 1), (j, 1, 1))
    ib[:, :dim, dim] = rng.normal(size=(j, dim))
    n = None
    if normals:
        n = rng.normal(size=(v, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
    return Skin(rng.normal(size=(v, dim)), ids, w, ib, normals=n, morphs=morphs)


def random_world(n: int, j: int, dim: int = 3, rigid: bool = False, seed: int = 2
                 ) -> np.ndarray:
    rng = np.random.default_rng(seed)
    world = np.tile(np.eye(dim + 1), (n, j, 1, 1))
    if dim == 3:
        world[..., :3, :3] = Rotation.random(n * j, random_state=seed).as_matrix().reshape(
            n, j, 3, 3)
        if not rigid:
            world[..., :3, :3] *= rng.uniform(0.5, 1.5, size=(n, j, 1, 3))
    else:
        a = rng.uniform(-3, 3, size=(n, j))
        world[..., 0, 0], world[..., 0, 1] = np.cos(a), -np.sin(a)
        world[..., 1, 0], world[..., 1, 1] = np.sin(a), np.cos(a)
    world[..., :dim, dim] = rng.normal(size=(n, j, dim))
    return world


def dense_lbs(skin: Skin, world: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Σ_k w_k (world · inverse_bind)[id_k] applied to points (N, V, D): the formula."""
    mats = world @ skin.inverse_bind
    blended = np.einsum("vk,nvkab->nvab", skin.weights, mats[:, skin.bone_ids])
    d = skin.dim
    return np.einsum("nvab,nvb->nva", blended[..., :d, :d], points) + blended[..., :d, d]


# ------------------------------------------------------------------ Morphs itself
def test_from_dense_keeps_only_moved_vertices_and_gives_them_back():
    m, dense, _ = random_targets(500, 6, share=0.1)
    assert m.entries == 6 * 50
    assert all(np.all(np.diff(m.moved(t)) > 0) for t in range(6))
    np.testing.assert_array_equal(m.dense(), dense)


@pytest.mark.parametrize("backend", ["numpy", "numba", "auto"])
@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_apply_is_base_plus_weights_times_deltas(backend, batch):
    m, dense, _ = random_targets(3000, 8, share=0.2)
    base = RNG.normal(size=(3000, 3))
    w = RNG.normal(size=(*batch, 8))
    want = base + np.einsum("...t,tvd->...vd", w, dense)
    np.testing.assert_allclose(m.apply(base, w, backend=backend), want, atol=1e-12)


def test_apply_without_weights_uses_the_default_weights():
    m, dense, _ = random_targets(200, 3)
    base = RNG.normal(size=(200, 3))
    np.testing.assert_allclose(m.apply(base), base + np.einsum("t,tvd->vd", m.weights, dense),
                               atol=1e-12)


def test_from_targets_joins_each_targets_vertices():
    m = Morphs.from_targets(6, [{"indices": [1, 4], "positions": [[1, 0, 0], [0, 2, 0]]},
                                {"indices": [], "positions": np.zeros((0, 3))},
                                {"indices": [0], "positions": [[0, 0, 3]]}],
                            names=["a", "b", "c"])
    np.testing.assert_array_equal(m.offsets, [0, 2, 2, 3])
    dense = m.dense()
    assert dense[0, 4, 1] == 2 and not dense[1].any() and dense[2, 0, 2] == 3


@pytest.mark.parametrize("bad, message", [
    (dict(indices=[2, 1]), "strictly increasing"),
    (dict(indices=[1, 9]), "moves vertex 9"),
    (dict(positions=[[0, 0, np.nan], [0, 0, 0]]), "not finite"),
    (dict(weights=[0.1, 0.2]), "one per target"),
    (dict(offsets=[0, 3]), "indices must have shape"),
])
def test_bad_targets_are_refused_naming_what_is_wrong(bad, message):
    args = dict(vertex_count=5, offsets=[0, 2], indices=[1, 3],
                positions=[[0, 0, 1], [0, 1, 0]], names=["smile"])
    args.update(bad)
    with pytest.raises(ValueError, match=message):
        Morphs(**args)


def test_a_skin_refuses_targets_of_another_vertex_count():
    m, _, _ = random_targets(10, 2)
    with pytest.raises(ValueError, match="10 vertices, the mesh has 12"):
        random_skin(12, 3, m)


def test_weights_for_a_skin_without_targets_are_refused():
    skin = random_skin(10, 3, None)
    with pytest.raises(ValueError, match="no morph targets"):
        skin.deform(random_world(1, 3)[0], morph_weights=[1.0])


def test_weights_of_the_wrong_count_are_refused():
    m, _, _ = random_targets(10, 2)
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        random_skin(10, 3, m).deform(random_world(1, 3)[0], morph_weights=[1.0, 2.0, 3.0])


# ------------------------------------------------------------------ morph, then skin
@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("dim", [3, 2])
def test_lbs_of_morphed_vertices_matches_the_formula(backend, dim):
    m, dense, _ = random_targets(2000, 5, share=0.15, dim=dim)
    skin = random_skin(2000, 6, m, dim=dim)
    world = random_world(4, 6, dim=dim)
    w = RNG.normal(size=(4, 5))
    want = dense_lbs(skin, world, skin.positions + np.einsum("nt,tvd->nvd", w, dense))
    got = skin.deform(world, morph_weights=w, backend=backend)
    np.testing.assert_allclose(got, want, atol=1e-10)


def test_float32_lbs_of_morphed_vertices_is_within_float32_rounding():
    m, dense, _ = random_targets(5000, 10, share=0.1)
    skin = random_skin(5000, 8, m)
    world = random_world(3, 8)
    w = RNG.random((3, 10))
    want = dense_lbs(skin, world, skin.positions + np.einsum("nt,tvd->nvd", w, dense))
    got = skin.deform(world, morph_weights=w, dtype=np.float32)
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, want, atol=2e-5 * np.abs(want).max())


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_dqs_of_morphed_vertices_is_dqs_of_the_morphed_mesh(backend):
    """DQS is affine in the point per vertex: skinning the morphed mesh directly (a skin
    whose positions are the morphed ones) gives the same vertices."""
    m, dense, _ = random_targets(800, 4, share=0.2)
    skin = random_skin(800, 5, m)
    world = random_world(3, 5, rigid=True)
    w = RNG.normal(size=(3, 4))
    got = skin.deform(world, "dqs", morph_weights=w, backend=backend)
    for n in range(3):
        moved = skin.replace(positions=skin.positions + np.einsum("t,tvd->vd", w[n], dense),
                             morphs=None)
        np.testing.assert_allclose(got[n], moved.deform(world[n], "dqs", backend="numpy"),
                                   atol=1e-10)


def test_morphed_normals_follow_the_normal_formula():
    m, _, dn = random_targets(600, 3, share=0.3, normals=True)
    skin = random_skin(600, 4, m, normals=True)
    world = random_world(2, 4)
    w = RNG.random((2, 3))
    normals = skin.normals + np.einsum("nt,tvd->nvd", w, dn)
    mats = (world @ skin.inverse_bind)[..., :3, :3]
    inv_t = np.linalg.inv(mats).swapaxes(-1, -2)
    inv_t /= (np.linalg.norm(inv_t, axis=(-2, -1)) / np.sqrt(3.0))[..., None, None]
    blended = np.einsum("vk,nvkab->nvab", skin.weights, inv_t[:, skin.bone_ids])
    want = np.einsum("nvab,nvb->nva", blended, normals)
    want /= np.linalg.norm(want, axis=-1, keepdims=True)
    got = skin.deform_normals(world, morph_weights=w)
    np.testing.assert_allclose(got, want, atol=1e-9)


@pytest.mark.parametrize("world_batch, weight_batch, out", [
    ((), (), ()), ((5,), (), (5,)), ((), (5,), (5,)), ((5,), (5,), (5,)),
    ((4, 1), (3,), (4, 3)),
])
def test_weights_broadcast_against_the_pose_batch(world_batch, weight_batch, out):
    m, dense, _ = random_targets(300, 2)
    skin = random_skin(300, 3, m)
    world = random_world(int(np.prod(world_batch)), 3).reshape(*world_batch, 3, 4, 4)
    w = RNG.random((*weight_batch, 2))
    got = skin.deform(world, morph_weights=w)
    assert got.shape == (*out, 300, 3)
    wb = np.broadcast_to(w, (*out, 2)).reshape(-1, 2)
    mats = np.broadcast_to(world, (*out, 3, 4, 4)).reshape(-1, 3, 4, 4)
    want = dense_lbs(skin, mats, skin.positions + np.einsum("nt,tvd->nvd", wb, dense))
    np.testing.assert_allclose(got.reshape(-1, 300, 3), want, atol=1e-10)


def test_default_weights_are_used_when_none_are_given_and_zero_weights_leave_the_mesh():
    m, dense, _ = random_targets(100, 3)
    skin = random_skin(100, 2, m)
    world = random_world(1, 2)[0]
    base_only = skin.replace(morphs=None).deform(world)
    want = dense_lbs(skin, world[None], (skin.positions + np.einsum(
        "t,tvd->vd", m.weights, dense))[None])[0]
    np.testing.assert_allclose(skin.deform(world), want, atol=1e-10)
    np.testing.assert_allclose(skin.deform(world, morph_weights=np.zeros(3)), base_only,
                               atol=1e-12)


def test_out_receives_the_morphed_result():
    m, _, _ = random_targets(400, 2)
    skin = random_skin(400, 3, m)
    world = random_world(2, 3)
    out = np.empty((2, 400, 3))
    got = skin.deform(world, morph_weights=[0.5, 1.0], out=out)
    assert got is out
    np.testing.assert_allclose(out, skin.deform(world, morph_weights=[0.5, 1.0],
                                                backend="numpy"), atol=1e-10)


def test_read_only_arrays_of_the_right_dtype_are_kept_and_others_copied():
    offsets, indices = np.array([0, 2], dtype=np.int64), np.array([1, 3], dtype=np.int64)
    positions = np.ones((2, 3))
    for a in (offsets, indices, positions):
        a.setflags(write=False)
    m = Morphs(4, offsets, indices, positions)
    assert m.offsets is offsets and m.indices is indices and m.positions is positions
    writable = np.ones((2, 3))
    copied = Morphs(4, offsets, indices.astype(np.int32), writable)
    assert copied.positions is not writable and not copied.positions.flags.writeable
    assert copied.indices.dtype == np.int64 and not np.shares_memory(copied.positions, writable)
