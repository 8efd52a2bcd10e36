"""glTF 2.0: real files against an independent evaluation, interpolation, skins, round trips."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import bones
from gltf_reference import Reference

from conftest import data_file

FILES = ["RiggedSimple.glb", "RiggedFigure.glb", "CesiumMan.glb", "Fox.glb",
         "SimpleSkin.gltf", "RecursiveSkeletons.glb", "InterpolationTest.glb"]


def _bone_of_node(asset, ref):
    """Skeleton bone id of every glTF node that is a bone (by the reader's naming rule)."""
    names = asset.skeleton.names
    out = {}
    for i, n in enumerate(ref.g.nodes):
        for candidate in (n.name, f"node{i}", f"{n.name}_node{i}"):
            if candidate and candidate.replace(" ", "_") in names:
                out[i] = names.index(candidate.replace(" ", "_"))
                break
    return out


@pytest.mark.parametrize("name", ["RiggedSimple.glb", "RiggedFigure.glb", "CesiumMan.glb",
                                  "Fox.glb", "SimpleSkin.gltf"])
def test_joint_world_matrices_match_an_independent_evaluation(name):
    path = data_file("gltf", name)
    asset = bones.load(path)
    ref = Reference(path)
    bone_of = _bone_of_node(asset, ref)
    joints = sorted({j for s in ref.g.skins for j in s.joints})
    assert joints and all(j in bone_of for j in joints)
    for a, anim in enumerate(ref.g.animations):
        clip = asset.clips[anim.name or f"animation{a}"]
        times = np.array([-0.5, 0.0, 0.137, clip.duration * 0.5, clip.duration * 0.77,
                          clip.duration, clip.duration + 1.0])
        world = bones.fk(asset.skeleton, clip.sample(times))
        for k, t in enumerate(times):
            for j in joints:
                np.testing.assert_allclose(world[k, bone_of[j]], ref.world(j, anim, t),
                                           atol=2e-5)


def test_fox_clips_are_named_as_in_the_file():
    asset = bones.load(data_file("gltf", "Fox.glb"))
    assert list(asset.clips) == ["Survey", "Walk", "Run"]
    assert asset.skins[0].texture.shape == (1024, 1024, 4)
    assert asset.skins[0].uv.shape == (1728, 2)


def test_skinned_vertices_match_the_specification():
    path = data_file("gltf", "CesiumMan.glb")
    asset = bones.load(path)
    ref = Reference(path)
    skin = asset.skins[0]
    clip = asset.clips["animation0"]
    world = bones.fk(asset.skeleton, clip.sample(0.8))
    got = skin.deform(world)
    prim = ref.g.meshes[0].primitives[0]
    pos = ref.accessor(prim.attributes.POSITION)
    joints = ref.accessor(prim.attributes.JOINTS_0).astype(int)
    weights = ref.accessor(prim.attributes.WEIGHTS_0)
    weights /= weights.sum(axis=1, keepdims=True)
    gskin = ref.g.skins[0]
    ibm = ref.accessor(gskin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    anim = ref.g.animations[0]
    jw = np.array([ref.world(j, anim, 0.8) for j in gskin.joints]) @ ibm
    mats = np.einsum("vk,vkij->vij", weights, jw[joints])
    expected = np.einsum("vij,vj->vi", mats[:, :3, :3], pos) + mats[:, :3, 3]
    np.testing.assert_allclose(got, expected, atol=1e-4)


def test_weights_renormalised_and_joint_ids_mapped():
    asset = bones.load(data_file("gltf", "RiggedFigure.glb"))
    skin = asset.skins[0]
    np.testing.assert_allclose(skin.weights.sum(axis=1), 1.0, atol=1e-12)
    ref = Reference(data_file("gltf", "RiggedFigure.glb"))
    bone_of = _bone_of_node(asset, ref)
    used = {bone_of[j] for j in ref.g.skins[0].joints}
    assert set(skin.used_bones().tolist()) <= used
    for b in range(asset.skeleton.n_bones):
        if b not in used:
            np.testing.assert_array_equal(skin.inverse_bind[b], np.eye(4))


def test_recursive_skeletons():
    asset = bones.load(data_file("gltf", "RecursiveSkeletons.glb"))
    assert len(asset.skins) == 84
    assert asset.skeleton.n_bones == 924 - 84
    assert int(asset.skeleton.depths.max()) >= 28
    assert all(s.n_influences == 1 or s.weights[:, 1:].max() == 0 for s in asset.skins)
    clip = asset.clips["Track0"]
    assert clip.key_count > 0
    world = bones.fk(asset.skeleton, clip.sample(1.0))
    verts = asset.skins[40].deform(world)
    assert np.all(np.isfinite(verts))


# ------------------------------------------------------------------------------- interpolation
def _interp_node(asset, clip_name):
    clip = asset.clips[clip_name]
    (track,) = clip.tracks
    return clip, track, asset.skeleton.index(track.bone)


@pytest.mark.parametrize("path", ["Scale", "Rotation", "Translation"])
@pytest.mark.parametrize("kind", ["Step", "Linear", "CubicSpline"])
def test_interpolation_test_clips_follow_the_spec(kind, path):
    file = data_file("gltf", "InterpolationTest.glb")
    asset = bones.load(file)
    ref = Reference(file)
    name = f"{kind} {path}"
    anim = next(a for a in ref.g.animations if a.name == name)
    sampler = anim.samplers[anim.channels[0].sampler]
    assert sampler.interpolation == {"Step": "STEP", "Linear": "LINEAR",
                                     "CubicSpline": "CUBICSPLINE"}[kind]
    key_t = ref.accessor(sampler.input)[:, 0]
    out = ref.accessor(sampler.output)
    values = out[1::3] if kind == "CubicSpline" else out
    clip, _track, bone = _interp_node(asset, name)
    field = {"Scale": "scale", "Rotation": "rotation", "Translation": "translation"}[path]
    between = (key_t[:-1] + key_t[1:]) / 2
    quarter = key_t[:-1] + (key_t[1:] - key_t[:-1]) * 0.25
    for times in (key_t, between, quarter, np.array([key_t[0] - 1, key_t[-1] + 1])):
        pose = clip.sample(times)
        got = getattr(pose, field)[:, bone]
        for t, g in zip(times, got, strict=True):
            exp = ref.sample(sampler, field, t)
            if field == "rotation":
                exp = np.roll(exp, 1)
                assert abs(abs(np.dot(g, exp)) - 1) < 1e-6, (name, t)
            else:
                np.testing.assert_allclose(g, exp, atol=1e-6, err_msg=f"{name} t={t}")
    # at the keys, every interpolation gives the key value
    at_keys = getattr(clip.sample(key_t), field)[:, bone]
    if field == "rotation":
        assert np.allclose(np.abs(np.sum(at_keys * np.roll(values, 1, axis=1), axis=1)), 1,
                           atol=1e-6)
    else:
        np.testing.assert_allclose(at_keys, values, atol=1e-6)
    if kind == "Step":
        mid = getattr(clip.sample(between), field)[:, bone]
        first = np.roll(values[:-1], 1, axis=1) if field == "rotation" else values[:-1]
        np.testing.assert_allclose(np.abs(mid), np.abs(first), atol=1e-6)


def test_linear_rotation_is_slerp():
    file = data_file("gltf", "InterpolationTest.glb")
    asset = bones.load(file)
    clip, track, bone = _interp_node(asset, "Linear Rotation")
    t0, t1 = track.times[1], track.times[2]
    q0 = Rotation.from_quat(np.roll(track.values[1], -1))
    q1 = Rotation.from_quat(np.roll(track.values[2], -1))
    for u in (0.1, 0.5, 0.9):
        got = clip.sample(t0 + u * (t1 - t0)).rotation[bone]
        angle = (q0.inv() * Rotation.from_quat(np.roll(got, -1))).magnitude()
        assert angle == pytest.approx(u * (q0.inv() * q1).magnitude(), abs=1e-9)


# ------------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("name", FILES)
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_round_trip(name, suffix, tmp_path):
    a = bones.load(data_file("gltf", name))
    out = tmp_path / f"again{suffix}"
    assert bones.save(a, out) == []
    b = bones.load(out)
    assert b.skeleton == a.skeleton
    assert list(b.clips) == list(a.clips)
    for clip_name, ca in a.clips.items():
        cb = b.clips[clip_name]
        assert cb.key_count == ca.key_count
        t = np.linspace(-0.2, ca.duration + 0.2, 23)
        assert cb.sample(t).allclose(ca.sample(t), atol=1e-6)
    assert len(b.skins) == len(a.skins)
    for sa, sb in zip(a.skins, b.skins, strict=True):
        for f in ("positions", "bone_ids", "weights", "inverse_bind", "normals", "uv",
                  "colors", "triangles", "texture"):
            va, vb = getattr(sa, f), getattr(sb, f)
            assert (va is None) == (vb is None), f
            if va is not None:
                np.testing.assert_allclose(vb, va, atol=1e-6, err_msg=f)


def test_simple_skin_base64_and_scenes():
    a = bones.load(data_file("gltf", "SimpleSkin.gltf"))
    assert a.format == "gltf"
    assert a.skeleton.n_bones == 3
    skin = a.skins[0]
    assert skin.n_vertices == 10 and skin.triangles.shape == (8, 3)
    assert a.extras["gltf"].scenes[0][1] == ("node0",)
    assert a.skeleton.names[a.skeleton.parents[2]] == "node1"


def test_morph_weights_are_read_and_kept(tmp_path):
    import json

    from gltf_reference import Reference
    src = data_file("gltf", "SimpleSkin.gltf")
    doc = json.loads(src.read_text())
    prim = doc["meshes"][0]["primitives"][0]
    prim["targets"] = [{"POSITION": prim["attributes"]["POSITION"]}]
    doc["meshes"][0]["weights"] = [0.25]
    doc["meshes"][0]["name"] = "blob"
    doc["animations"][0]["channels"].append({"sampler": 1, "target": {"node": 0,
                                                                       "path": "weights"}})
    doc["animations"][0]["samplers"].append({"input": doc["animations"][0]["samplers"][0][
        "input"], "output": doc["animations"][0]["samplers"][0]["input"],
        "interpolation": "LINEAR"})
    p = tmp_path / "morph.gltf"
    p.write_text(json.dumps(doc))
    a = bones.load(p)
    np.testing.assert_array_equal(a.skins[0].morphs.weights, [0.25])
    # the weights channel of node 0 drives its mesh's targets, keyed by the mesh's name
    track = a.clips["animation0"].morph_track("blob")
    assert track.interpolation == "linear" and track.values.shape == (len(track.times), 1)
    bones.save(a, tmp_path / "out.glb")
    assert Reference(tmp_path / "out.glb").g.meshes[0].weights == [0.25]


def test_weighted_2d_skin_is_laid_in_the_z0_plane(tmp_path):
    b = bones.SkeletonBuilder(dim=2)
    b.add_bone("Root", translation=[1.0, 2.0], rotation=0.3, length=2.0)
    b.add_bone("Arm", "Root", rotation=-0.7, length=1.5)
    skel = b.build()
    pos = np.array([[1.0, 2.0], [2.5, 2.8], [3.0, 4.0]])
    skin = bones.Skin.from_rest(skel, pos, [[0, 1], [1, -1], [0, 1]],
                                [[0.5, 0.5], [1.0, 0.0], [0.25, 0.75]])
    bones.save(bones.Asset(skel, skins=[skin]), tmp_path / "w.glb")
    back = bones.load(tmp_path / "w.glb")
    (got,) = back.skins
    assert got.dim == 3 and got.inverse_bind.shape == (back.skeleton.n_bones, 4, 4)
    pose = back.skeleton.rest_pose()
    np.testing.assert_allclose(got.deform(bones.fk(back.skeleton, pose)),
                               np.c_[pos, np.zeros(3)], atol=1e-5)
    # Turning the arm about +z moves the vertices as the 2D skin moves them.
    turned = skel.rest_pose().replace(rotation=skel.rest_rotation + np.array([0.0, 0.9]))
    want = skin.deform(bones.fk(skel, turned))
    r = pose.rotation.copy()
    r[back.skeleton.index("Arm")] = bones.math.quaternion.from_axis_angle([0, 0, 1], -0.7 + 0.9)
    moved = got.deform(bones.fk(back.skeleton, pose.replace(rotation=r)))
    np.testing.assert_allclose(moved, np.c_[want, np.zeros(3)], atol=1e-5)


def test_an_empty_skin_is_left_out_with_a_note(tmp_path):
    skel = bones.Skeleton(["a", "b"], [-1, 0], dim=3)
    empty = bones.Skin(np.zeros((0, 3)), np.zeros((0, 1), int), np.zeros((0, 1)),
                       np.tile(np.eye(4), (2, 1, 1)), name="nothing")
    rigid = bones.Skin(np.eye(3), [[1]] * 3, [[1.0]] * 3, np.tile(np.eye(4), (2, 1, 1)),
                       triangles=[[0, 1, 2]], name="tri")
    notes = bones.save(bones.Asset(skel, skins=[empty, rigid]), tmp_path / "e.glb")
    assert any("'nothing' (0 vertices) not written" in n for n in notes)
    back = bones.load(tmp_path / "e.glb")
    assert [s.name for s in back.skins] == ["tri"]
    np.testing.assert_allclose(back.skins[0].positions, np.eye(3), atol=1e-7)


def test_a_clip_without_tracks_is_left_out_with_a_note(tmp_path):
    from bones.anim import Clip, Track

    skel = bones.Skeleton(["a", "b"], [-1, 0], dim=3)
    clips = {"still": Clip("still", skel, [], duration=1.0),
             "nod": Clip("nod", skel, [Track("b", "translation", [0.0, 1.0],
                                             [[0.0, 0, 0], [0.0, 1, 0]])])}
    notes = bones.save(bones.Asset(skel, clips), tmp_path / "c.gltf")
    assert any("clip 'still' has no tracks" in n for n in notes)
    doc = json.loads((tmp_path / "c.gltf").read_text())
    assert [a["name"] for a in doc["animations"]] == ["nod"]
    assert all(a["channels"] and a["samplers"] for a in doc["animations"])
    assert list(bones.load(tmp_path / "c.gltf").clips) == ["nod"]


@pytest.mark.parametrize(("scenes", "default"), [
    (5, 0), ([["s", ["nope"]]], 0), ([[1, 2, 3]], 0), ([["s", ["b"]]], 0),
    ([["s", ["a"]]], 7), ([["s", ["a"]]], "x"),
])
def test_scene_extras_that_do_not_fit_fall_back_to_one_scene_of_the_roots(scenes, default,
                                                                         tmp_path):
    skel = bones.Skeleton(["a", "b"], [-1, 0], dim=3)
    asset = bones.Asset(skel, extras={"gltf": {"scenes": scenes, "default_scene": default}})
    bones.save(asset, tmp_path / "s.gltf")
    doc = json.loads((tmp_path / "s.gltf").read_text())
    assert all(set(sc.get("nodes", [])) <= {0} for sc in doc["scenes"])
    assert doc.get("scene") is None or 0 <= doc["scene"] < len(doc["scenes"])
    assert bones.load(tmp_path / "s.gltf").skeleton.names == ("a", "b")


def test_weights_that_do_not_sum_to_one_are_normalised_with_a_note(tmp_path):
    skel = bones.Skeleton(["a", "b"], [-1, 0], dim=3, rest_translation=[[0, 0, 0], [1.0, 0, 0]])
    skin = bones.Skin.from_rest(skel, np.eye(3), [[0, 1], [1, -1], [0, 1]],
                                [[1.0, 1.0], [0.5, 0.0], [0.25, 0.25]], name="loose")
    notes = bones.save(bones.Asset(skel, skins=[skin]), tmp_path / "w.gltf")
    assert any("skin 'loose' were normalised" in n for n in notes)
    doc = json.loads((tmp_path / "w.gltf").read_text())
    back = Reference(tmp_path / "w.gltf")
    weights = back.accessor(doc["meshes"][0]["primitives"][0]["attributes"]["WEIGHTS_0"])
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-6)
    assert not bones.save(bones.Asset(skel, skins=[skin.normalized()]), tmp_path / "n.gltf")


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_extras_json_cannot_hold_are_noted_not_fatal(suffix, tmp_path):
    skel = bones.Skeleton(["a"], [-1], dim=3)
    extras = {"odd": {"x": object()}, "nan": [float("nan")], "kept": {"n": [1, 2]}}
    notes = bones.save(bones.Asset(skel, extras=extras), tmp_path / f"x{suffix}")
    assert sorted(n.split("-")[0] for n in notes if "could not be stored" in n) == ["nan",
                                                                                   "odd"]
    back = bones.load(tmp_path / f"x{suffix}")
    assert back.extras["kept"] == {"n": [1, 2]} and "odd" not in back.extras
