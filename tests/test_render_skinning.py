"""GPU skinning (bone palette texture, up to 8 influences) against the CPU kernel and an
independent linear-blend computation written here."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.math.quaternion import from_axis_angle, normalize
from bones.render import OrbitCamera, project
from bones.render.mesh import influences
from bones.render.scene import Scene
from bones.samples import animated_human
from render_support import difference, headless


def chain_3d(n: int, rng: np.random.Generator) -> bones.Skeleton:
    b = bones.SkeletonBuilder(dim=3)
    parent = None
    for i in range(n):
        q = from_axis_angle(rng.normal(size=3), rng.uniform(-0.4, 0.4))
        offset = rng.uniform(-0.2, 0.2, 3) + np.array([0.0, 0.5, 0.0])
        parent = b.add_bone(f"b{i}", parent, translation=offset, rotation=q)
    return b.build()


def random_pose(skel: bones.Skeleton, rng: np.random.Generator) -> bones.Pose:
    rest = skel.rest_pose()
    q = normalize(rest.rotation + rng.normal(scale=0.2, size=rest.rotation.shape))
    return bones.Pose(rest.translation, q, rest.scale, rest.length)


def blob_skin(skel: bones.Skeleton, k: int, rng: np.random.Generator, v: int = 300
              ) -> bones.Skin:
    """A cloud of triangles around the chain, each vertex with k random influences."""
    rest = bones.fk(skel, skel.rest_pose())
    pos = rest[rng.integers(0, skel.n_bones, v), :3, 3] + rng.normal(scale=0.15, size=(v, 3))
    ids = np.stack([rng.permutation(skel.n_bones)[:k] for _ in range(v)])
    w = rng.uniform(0.05, 1.0, (v, k))
    w /= w.sum(1, keepdims=True)
    normals = rng.normal(size=(v, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    tri = rng.integers(0, v, (v, 3))
    return bones.Skin(pos, ids, w, np.linalg.inv(rest), normals=normals, triangles=tri,
                      colors=rng.uniform(0.2, 1.0, (v, 3)))


def lbs_by_hand(skin: bones.Skin, world: np.ndarray) -> np.ndarray:
    """Linear blend skinning written out: sum_k w_k · world[b_k] · inverse_bind[b_k] · p."""
    m = world @ skin.inverse_bind                                   # (J, 4, 4)
    p = np.concatenate([skin.positions, np.ones((skin.n_vertices, 1))], 1)
    per = np.einsum("vkij,vj->vki", m[np.maximum(skin.bone_ids, 0)], p)[..., :3]
    w = np.where(skin.bone_ids >= 0, skin.weights, 0.0)
    return (per * w[..., None]).sum(1)


def test_gpu_skinned_3d_vertices_match_the_cpu_kernel_and_a_hand_computation():
    rng = np.random.default_rng(7)
    skel = chain_3d(12, rng)
    skin = blob_skin(skel, 8, rng)
    world = bones.fk(skel, random_pose(skel, rng))
    cpu = skin.deform(world)
    assert np.allclose(cpu, lbs_by_hand(skin, world), atol=1e-9)
    r = headless((256, 192))
    cam = OrbitCamera.framing(cpu, 256 / 192)
    r.begin(cam)
    gpu = r.gpu_vertices(skin, world)
    want = project(cam.matrix(256 / 192), cpu, (256, 192))
    assert np.abs(gpu - want).max() < 0.02               # pixels; float32 on the GPU


def test_gpu_skinned_2d_walker_matches_the_cpu_kernel_over_the_clip():
    asset = animated_human()
    scene = Scene(asset, "walk")
    skin = asset.skins[0]
    r = headless((200, 200))
    times = scene.times(10)
    cam = scene.auto_camera(times)
    world, _ = scene.world(times)
    r.begin(cam)
    for w in world:
        gpu = r.gpu_vertices(skin, w)
        assert np.abs(gpu - project(cam.matrix(1.0), skin.deform(w), (200, 200))).max() < 0.01


@pytest.mark.parametrize("stretch", [False, True], ids=["rotated", "stretched"])
def test_gpu_and_cpu_skinning_draw_the_same_lit_picture(stretch):
    rng = np.random.default_rng(3)
    skel = chain_3d(6, rng)
    skin = blob_skin(skel, 4, rng)
    pose = random_pose(skel, rng)
    if stretch:             # non-uniform scales: normals move by the inverse transpose
        pose = pose.replace(scale=rng.uniform(0.6, 1.8, pose.scale.shape))
    world = bones.fk(skel, pose)
    r = headless((160, 160))
    cam = OrbitCamera.framing(skin.deform(world))
    pictures = []
    for gpu in (True, False):
        r.begin(cam, background=(0.1, 0.1, 0.1, 1.0))
        r.draw_skin(skin, world, gpu=gpu)
        pictures.append(r.read())
    lit = (np.abs(pictures[0][..., :3].astype(int) - 26).max(-1) > 10).mean()
    assert lit > 0.05                                    # something was drawn
    mean, frac = difference(*pictures)
    assert mean < 1.5 and frac < 0.01, (mean, frac)     # float32 ties at crossing faces


def test_more_than_eight_influences_fall_back_to_the_exact_cpu_path():
    rng = np.random.default_rng(5)
    skel = chain_3d(12, rng)
    skin = blob_skin(skel, 10, rng, v=120)
    world = bones.fk(skel, random_pose(skel, rng))
    r = headless((128, 128))
    assert not r.mesh(skin).gpu_ok
    cam = OrbitCamera.framing(skin.deform(world))
    r.begin(cam)
    r.draw_skin(skin, world, gpu=True)
    fallback = r.read()
    r.begin(cam)
    r.draw_skin(skin, world, gpu=False)
    assert np.array_equal(fallback, r.read())


def test_influences_keep_the_eight_heaviest_renormalised():
    ids = np.array([[0, 1, 2, 3, 4, 5, 6, 7, 8, 9], [3, -1, -1, -1, -1, -1, -1, -1, -1, -1]])
    w = np.array([[1, 10, 2, 9, 3, 8, 4, 7, 5, 6], [1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]], float)
    got_ids, got_w = influences(ids, w)
    assert got_ids.shape == (2, 8)
    assert set(got_ids[0]) == {1, 3, 5, 7, 9, 8, 6, 4}
    assert np.isclose(got_w[0].sum(), 1.0)
    assert np.isclose(got_w[0][list(got_ids[0]).index(1)], 10 / 52)
    assert got_ids[1, 0] == 3 and got_w[1, 0] == 1.0 and not got_w[1, 1:].any()


def test_a_palette_for_the_wrong_skeleton_is_refused():
    rng = np.random.default_rng(1)
    skel = chain_3d(4, rng)
    skin = blob_skin(skel, 2, rng, v=20)
    r = headless((32, 32))
    r.begin(OrbitCamera())
    with pytest.raises(ValueError, match="3 bones"):
        r.draw_skin(skin, bones.fk(skel, skel.rest_pose())[:3])


def test_dual_quaternion_skinning_draws_on_the_cpu_and_differs_from_linear_blend():
    rng = np.random.default_rng(11)
    skel = chain_3d(8, rng)
    skin = blob_skin(skel, 4, rng, v=200)
    pose = random_pose(skel, rng)
    pose.rotation[:] = normalize(pose.rotation + rng.normal(scale=0.6, size=pose.rotation.shape))
    world = bones.fk(skel, pose)
    r = headless((128, 128))
    cam = OrbitCamera.framing(skin.deform(world))
    shots = {}
    for method, gpu in (("dqs", True), ("dqs", False), ("lbs", True)):
        r.begin(cam)
        r.draw_skin(skin, world, gpu=gpu, method=method)
        shots[method, gpu] = r.read()
    assert np.array_equal(shots["dqs", True], shots["dqs", False])
    assert difference(shots["dqs", True], shots["lbs", True])[0] > 1.0
    with pytest.raises(ValueError, match="'lbs' or 'dqs'"):
        r.draw_skin(skin, world, method="sbs")
