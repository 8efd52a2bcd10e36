"""Morph targets and weight tracks through bones' writers: native and glTF keep targets,
names, default weights and tracks (the written glTF passes the Khronos glTF-Validator);
BVH and the tutorial's format say what they drop; ``bones info`` lists them and stays off
Numba on a small file."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones import Clip, Morphs, Skin, WeightsTrack
from bones.cli import main
from bones.io.asset import Asset
from test_gltf_validator import _validate
from test_morph_gltf import morph_doc, write
from test_startup import KERNELS, heavy, imported_by


def morphed_asset() -> Asset:
    """A skinned quad strip with two targets (position and normal deltas) and clips of
    LINEAR and CUBICSPLINE weights, one also turning a bone."""
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("hip")
    b.add_bone("arm", "hip", translation=[0.0, 1.0, 0.0])
    skeleton = b.build()
    pos = np.array([[x, y, 0.0] for y in (0.0, 1.0, 2.0) for x in (0.0, 1.0)])
    normals = np.tile([0.0, 0.0, 1.0], (6, 1))
    ids = np.array([[0, 1]] * 6)
    w = np.array([[1 - y / 2, y / 2] for y in pos[:, 1]])
    dense = np.zeros((2, 6, 3))
    dense[0, [1, 3, 5]] = [[0.1, 0, 0.5], [0.2, 0, 0.6], [0.3, 0, 0.7]]
    dense[1, [0]] = [[0, -0.5, 0]]
    dn = np.zeros((2, 6, 3))
    dn[0, [1, 3]] = [[0.1, 0.0, -0.1], [0.0, 0.2, -0.1]]
    morphs = Morphs.from_dense(dense, normals=dn, names=["smile", "frown"],
                               weights=[0.25, 0.0])
    skin = Skin.from_rest(skeleton, pos, ids, w, normals=normals,
                          triangles=[[0, 1, 3], [0, 3, 2], [2, 3, 5], [2, 5, 4]],
                          name="face", morphs=morphs)
    turn = bones.Track("arm", "rotation", [0.0, 1.0],
                       [[1, 0, 0, 0], [np.cos(0.3), 0, 0, np.sin(0.3)]])
    talk = Clip("talk", skeleton, [turn], morph_tracks=[
        WeightsTrack("face", [0.0, 0.5, 1.5], [[0, 0], [1, 0.5], [0.2, 1]])])
    cubic = Clip("cubic", skeleton, [], morph_tracks=[WeightsTrack(
        "face", [0.0, 2.0], [[0, 1], [1, 0]], "cubicspline",
        in_tangents=[[0, 0], [0.5, -0.5]], out_tangents=[[1, 0], [0, 0]])])
    return Asset(skeleton, {"talk": talk, "cubic": cubic}, [skin])


def _same_morphs(a: Asset, b: Asset, float32: bool) -> None:
    tol = 1e-6 if float32 else 0.0
    (sa,), (sb,) = a.skins, b.skins
    ma, mb = sa.morphs, sb.morphs
    assert mb.names == ma.names and mb.mesh in ("face", "")
    np.testing.assert_array_equal(mb.weights, ma.weights)
    np.testing.assert_array_equal(mb.offsets, ma.offsets)
    np.testing.assert_array_equal(mb.indices, ma.indices)
    np.testing.assert_allclose(mb.positions, ma.positions, atol=tol)
    np.testing.assert_allclose(mb.normals, ma.normals, atol=tol)
    for name, clip in a.clips.items():
        other = b.clips[name]
        assert other.duration == pytest.approx(clip.duration)
        (ta,), (tb,) = clip.morph_tracks, other.morph_tracks
        assert tb.mesh == "face" and tb.interpolation == ta.interpolation
        times = np.linspace(-0.5, clip.duration + 0.5, 23)
        np.testing.assert_allclose(other.sample_morphs(times)["face"],
                                   clip.sample_morphs(times)["face"], atol=tol)
        world_a = bones.fk(a.skeleton, clip.sample(times))
        world_b = bones.fk(b.skeleton, other.sample(times))
        np.testing.assert_allclose(
            sb.deform(world_b, morph_weights=other.sample_morphs(times)["face"]),
            sa.deform(world_a, morph_weights=clip.sample_morphs(times)["face"]),
            atol=1e-5 if float32 else 1e-12)


def test_native_keeps_targets_names_and_tracks_exactly(tmp_path):
    asset = morphed_asset()
    assert bones.save(asset, tmp_path / "face.json") == []
    _same_morphs(asset, bones.load(tmp_path / "face.json"), float32=False)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_gltf_keeps_targets_names_and_tracks(tmp_path, suffix):
    asset = morphed_asset()
    path = tmp_path / f"face{suffix}"
    notes = bones.save(asset, path)
    assert not any("morph" in n for n in notes), notes
    _same_morphs(asset, bones.load(path), float32=True)


def test_written_morph_files_pass_the_gltf_validator(tmp_path):
    paths = []
    for suffix in (".glb", ".gltf"):
        paths.append(tmp_path / f"face{suffix}")
        bones.save(morphed_asset(), paths[-1])
        read = bones.load(write(tmp_path, morph_doc(targets=2, interpolation="STEP")))
        paths.append(tmp_path / f"grid{suffix}")
        bones.save(read, paths[-1])
    report = _validate(paths)
    errors = {p: [m for m in r["messages"] if m["severity"] == 0] for p, r in report.items()}
    assert errors == {str(p): [] for p in paths}


def test_tangent_deltas_glTF_cannot_write_are_noted(tmp_path):
    asset = morphed_asset()
    (skin,) = asset.skins
    m = skin.morphs
    asset.skins = [skin.replace(morphs=m.replace(tangents=np.ones((m.entries, 3))))]
    notes = bones.save(asset, tmp_path / "t.glb")
    assert any("tangent" in n for n in notes)


def test_bvh_and_the_tutorial_format_say_they_drop_weight_tracks(tmp_path):
    asset = morphed_asset()
    notes = bones.save(asset, tmp_path / "face.bvh")
    assert any("morph weights" in n and "'talk'" in n and "'face'" in n for n in notes)
    b = bones.SkeletonBuilder(dim=2)
    b.add_bone("root", length=1.0)
    flat = b.build()
    clip = Clip("anim", flat, [bones.Track("root", "angle", [0, 1], [0, 1])],
                morph_tracks=[WeightsTrack("face", [0, 1], [[0], [1]])])
    notes = bones.save(Asset(flat, {"anim": clip}), tmp_path / "snake.txt")
    assert any("morph weights" in n and "'anim'" in n for n in notes)


def test_info_lists_targets_and_weight_tracks(tmp_path, capsys):
    bones.save(morphed_asset(), tmp_path / "face.glb")
    assert main(["info", str(tmp_path / "face.glb")]) == 0
    out = capsys.readouterr().out
    assert "morph targets of 'face': 2" in out
    assert "smile: weight 0.25, moves 3 vertices" in out and "frown: weight 0, moves 1" in out
    assert "weights of 'face': 3 keys of 2 targets, linear" in out
    assert "weights of 'face': 2 keys of 2 targets, cubicspline" in out


def test_info_on_a_small_morph_file_does_not_import_numba(tmp_path):
    path = write(tmp_path, morph_doc(targets=2))
    modules, _ = imported_by("info", str(path), cwd=tmp_path)
    assert not heavy(modules, KERNELS)
    assert "bones.io.gltf.targets" in modules       # the report is real


def test_a_weight_track_of_three_targets_reads_back_from_glb(tmp_path):
    """Three targets make weights outputs of 3 scalars per key, still SCALAR accessors."""
    asset = morphed_asset()
    (skin,) = asset.skins
    dense = skin.morphs.dense()
    third = np.zeros((1, 6, 3))
    third[0, [2, 4]] = [[0.0, 0.4, 0.0], [-0.2, 0.0, 0.1]]
    three = Morphs.from_dense(np.concatenate([dense, third]), names=["a", "b", "c"],
                              weights=[0.0, 0.5, 0.25])
    keys = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.25], [0.0, 1.0, 0.75]])
    clip = Clip("three", asset.skeleton, [],
                morph_tracks=[WeightsTrack("face", [0.0, 1.0, 2.0], keys)])
    asset = Asset(asset.skeleton, {"three": clip}, [skin.replace(morphs=three)])
    bones.save(asset, tmp_path / "three.glb")
    back = bones.load(tmp_path / "three.glb")
    (track,) = back.clips["three"].morph_tracks
    assert back.skins[0].morphs.n_targets == 3 and track.n_targets == 3
    np.testing.assert_allclose(back.clips["three"].sample_morphs(0.5)[track.mesh],
                               [0.5, 0.25, 0.125], atol=1e-7)
    np.testing.assert_allclose(back.skins[0].morphs.dense(), three.dense(), atol=1e-7)


def test_skin_command_applies_the_clip_weights(tmp_path, capsys):
    asset = morphed_asset()
    bones.save(asset, tmp_path / "face.glb")
    out = tmp_path / "v.npy"
    assert main(["skin", str(tmp_path / "face.glb"), "--clip", "talk", "--time", "0.25",
                 "-o", str(out)]) == 0
    got = np.load(out)
    (skin,) = asset.skins
    clip = asset.clips["talk"]
    world = bones.fk(asset.skeleton, clip.sample(0.25))
    # talk's weights at 0.25 s are halfway from (0, 0) to (1, 0.5); base plus deltas by hand
    rest = skin.positions + 0.5 * skin.morphs.dense()[0] + 0.25 * skin.morphs.dense()[1]
    by_hand = skin.replace(positions=rest, morphs=None).deform(world)
    np.testing.assert_allclose(got, by_hand, atol=1e-5)
    assert np.abs(got - skin.deform(world, morph_weights=[0.25, 0.0])).max() > 0.05
