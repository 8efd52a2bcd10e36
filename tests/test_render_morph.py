"""Morph targets on screen: the GPU's morphing (a float texture of deltas read by vertex id)
against the CPU kernel (``skin.deform(world, morph_weights=...)``), alone and under
skinning, a golden image of a morph at full weight, and morph-animated clips through the
scene and the exporter."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.anim import WeightsTrack
from bones.io.asset import Asset
from bones.render import OrbitCamera, project
from bones.render.mesh import morph_texels
from bones.render.scene import Scene, View
from bones.skin.material import Material
from bones.skin.morphs import Morphs
from render_support import assert_golden, difference, headless

N = 12          # grid vertices per side


def arm():
    """Two bones along +x, the second from x = 1."""
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("upper")
    b.add_bone("lower", parent="upper", translation=(1.0, 0.0, 0.0))
    return b.build()


def face(skeleton):
    """A 2 x 1 grid in the z = 0 plane, facing +z, skinned to the two bones (blended in the
    middle), with two targets: a bump raising the middle third along +z (its normals tilted
    by deltas) and a stretch of the top row along +y."""
    x, y = np.meshgrid(np.linspace(0, 2, N), np.linspace(-0.5, 0.5, N))
    pos = np.stack([x.ravel(), y.ravel(), np.zeros(N * N)], 1)
    tri = []
    for r in range(N - 1):
        for c in range(N - 1):
            a = r * N + c
            tri += [[a, a + 1, a + N + 1], [a, a + N + 1, a + N]]
    w_lower = np.clip(pos[:, 0] - 0.5, 0, 1)
    ids = np.stack([np.zeros(N * N, int), np.ones(N * N, int)], 1)
    weights = np.stack([1 - w_lower, w_lower], 1)
    bump = np.zeros((N * N, 3))
    middle = (pos[:, 0] > 0.66) & (pos[:, 0] < 1.34)
    bump[middle, 2] = 0.6 * np.sin((pos[middle, 0] - 0.66) / 0.68 * np.pi)
    bump_n = np.zeros((N * N, 3))
    bump_n[middle, 0] = -0.5 * np.cos((pos[middle, 0] - 0.66) / 0.68 * np.pi)
    stretch = np.zeros((N * N, 3))
    stretch[pos[:, 1] > 0.49, 1] = 0.4
    morphs = Morphs.from_dense(np.stack([bump, stretch]), normals=np.stack(
        [bump_n, np.zeros_like(bump_n)]), names=["bump", "stretch"], weights=[0.0, 0.25],
        mesh="face")
    rest = bones.fk(skeleton, skeleton.rest_pose())
    return bones.Skin(pos, ids, weights, np.linalg.inv(rest), triangles=tri,
                      normals=np.tile([0.0, 0.0, 1.0], (N * N, 1)), morphs=morphs,
                      name="face", material=Material(base_color=(0.9, 0.7, 0.6, 1),
                                                     metallic=0.0, roughness=0.6))


def bent(skeleton):
    pose = skeleton.rest_pose()
    q = bones.math.quaternion.from_axis_angle([0, 1.0, 0.3], 0.7)
    return bones.fk(skeleton, pose.replace(rotation=np.stack([pose.rotation[0], q])))


CAM = OrbitCamera(target=(1.0, 0.0, 0.0), distance=3.5, yaw=0.5, pitch=0.5)
SIZE = (160, 120)


def test_delta_texels_list_each_vertexs_entries_with_their_targets():
    skin = face(arm())
    index, texels, stride = morph_texels(skin.morphs)
    dense, normals = skin.morphs.dense("positions"), skin.morphs.dense("normals")
    assert stride == 2 and index.shape == (N * N, 2)
    assert index[:, 1].sum() == skin.morphs.entries and len(texels) == 2 * skin.morphs.entries
    # rebuilt from the texels: every vertex's deltas per target equal the dense ones
    rebuilt, rebuilt_n = np.zeros_like(dense), np.zeros_like(normals)
    for v in range(N * N):
        first, count = index[v]
        for e in range(first, first + count):
            t = int(texels[2 * e, 3])
            rebuilt[t, v] = texels[2 * e, :3]
            rebuilt_n[t, v] = texels[2 * e + 1, :3]
    np.testing.assert_allclose(rebuilt, dense, atol=1e-7)
    np.testing.assert_allclose(rebuilt_n, normals, atol=1e-7)


@pytest.mark.parametrize("posed", [False, True], ids=["rest", "skinned"])
@pytest.mark.parametrize("weights", [[1.0, 0.0], [0.4, 1.0], None], ids=["full", "mixed",
                                                                           "default"])
def test_gpu_morphing_puts_vertices_where_the_cpu_kernel_does(posed, weights):
    skel = arm()
    skin = face(skel)
    world = bent(skel) if posed else bones.fk(skel, skel.rest_pose())
    r = headless(SIZE)
    r.begin(CAM)
    gpu = r.gpu_vertices(skin, world, morph_weights=weights)
    cpu = skin.deform(world, morph_weights=weights)
    # the CPU kernel against the glTF formula here: base + sum w_t delta_t, then skinning
    w = skin.morphs.weights if weights is None else np.asarray(weights)
    morphed = skin.positions + np.einsum("t,tvd->vd", w, skin.morphs.dense())
    m = world @ skin.inverse_bind
    h = np.concatenate([morphed, np.ones((N * N, 1))], 1)
    by_hand = np.einsum("vk,vkij,vj->vi", skin.weights, m[skin.bone_ids], h)[:, :3]
    np.testing.assert_allclose(cpu, by_hand, atol=1e-9)
    want = project(CAM.matrix(SIZE[0] / SIZE[1]), cpu, SIZE)
    assert np.abs(gpu - want).max() < 0.02          # pixels; float32 on the GPU


def _render(skin, world, gpu, weights):
    r = headless(SIZE)
    r.begin(CAM, background=(0.05, 0.05, 0.05, 1))
    r.draw_skin(skin, world, gpu=gpu, morph_weights=weights)
    return r.read()


def test_a_morph_at_full_weight_draws_the_same_picture_on_gpu_and_cpu():
    skel = arm()
    skin = face(skel)
    world = bent(skel)
    gpu = _render(skin, world, True, [1.0, 1.0])
    cpu = _render(skin, world, False, [1.0, 1.0])
    assert_golden(gpu, "morph_full_weight")
    mean, frac = difference(gpu, cpu)
    assert mean < 1.0 and frac < 0.01, (mean, frac)
    still = _render(skin, world, True, [0.0, 0.0])
    assert difference(gpu, still)[1] > 0.1              # the morph shows


def _morph_asset():
    skel = arm()
    skin = face(skel)
    track = WeightsTrack("face", [0.0, 1.0, 2.0], [[0, 0], [1, 1], [0, 0.5]])
    clip = bones.Clip("smile", skel, [], morph_tracks=[track])
    return Asset(skel, {"smile": clip}, [skin]), skin


def test_a_morph_only_clip_renders_its_whole_duration():
    asset, _ = _morph_asset()
    scene = Scene(asset, "smile")
    assert scene.duration == 2.0 and len(scene.times(10)) == 20


def test_the_automatic_camera_frames_the_morphed_mesh():
    asset, _ = _morph_asset()
    scene = Scene(asset, "smile")
    # the stretch target lifts the top row from y = 0.5 to 0.9 at weight 1 (t = 1 s)
    assert scene.points(scene.times(10))[:, 1].max() == pytest.approx(0.9)
    assert Scene(asset).points([0.0])[:, 1].max() == pytest.approx(0.5 + 0.25 * 0.4)


def test_the_scene_draws_each_frame_with_the_clips_weights():
    asset, skin = _morph_asset()
    scene = Scene(asset, "smile")
    weights = scene.morphs([0.5, 1.0])["face"]
    np.testing.assert_allclose(weights[:, -1], [[0.5, 0.5], [1.0, 1.0]])
    world = bones.fk(asset.skeleton, asset.skeleton.rest_pose())
    r = headless(SIZE)
    scene.draw(r, CAM, 1.0, View(bones=False))
    by_scene = r.read()
    r.begin(CAM)
    r.draw_skin(skin, world, morph_weights=[1.0, 1.0])
    assert difference(by_scene, r.read())[1] < 0.002
    scene.draw(r, CAM, 0.0, View(bones=False))
    assert difference(by_scene, r.read())[1] > 0.05


def test_exported_frames_follow_the_weights(tmp_path):
    from bones.render.frames import render_frames

    asset, skin = _morph_asset()
    scene = Scene(asset, "smile")
    frames = list(render_frames(scene, [0.0, 1.0], SIZE, camera=CAM, samples=0,
                                view=View(bones=False)))
    world = bones.fk(asset.skeleton, asset.skeleton.rest_pose())
    for frame, w in zip(frames, ([0.0, 0.0], [1.0, 1.0]), strict=True):
        assert difference(frame, _render(skin, world, True, w))[1] < 0.02


def test_wrong_morph_weights_are_refused():
    skel = arm()
    skin = face(skel)
    r = headless(SIZE)
    r.begin(CAM)
    with pytest.raises(ValueError, match=r"morph_weights must have shape \(2,\)"):
        r.draw_skin(skin, bones.fk(skel, skel.rest_pose()), morph_weights=[1.0])


@pytest.mark.parametrize("skinned", [False, True], ids=["morphed", "skinned+morphed"])
def test_bones_render_plays_a_morph_animated_gltf_for_its_whole_duration(tmp_path, skinned):
    from PIL import Image

    from bones.cli import main
    from test_morph_gltf import TIMES, morph_doc, write

    headless((8, 8))                    # skip where no context opens
    path = write(tmp_path, morph_doc(skinned=skinned))
    gif = tmp_path / "face.gif"
    assert main(["render", str(path), "--fps", "4", "--size", "96x96", "--no-bones",
                 "-o", str(gif)]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == round(float(TIMES[-1]) * 4)       # 3 s, not one still frame
        im.seek(0)
        first = np.asarray(im.convert("RGBA"))
        im.seek(4)                                               # t = 1 s: weight 1
        later = np.asarray(im.convert("RGBA"))
    assert difference(first, later)[1] > 0.05
    pictures = []
    for extra in ([], ["--cpu-skinning"]):
        png = tmp_path / f"t1{len(extra)}.png"
        assert main(["render", str(path), "--time", "1.0", "--size", "96x96", "--no-bones",
                     *extra, "-o", str(png)]) == 0
        pictures.append(np.asarray(Image.open(png).convert("RGBA")))
    assert difference(*pictures)[1] < 0.01
