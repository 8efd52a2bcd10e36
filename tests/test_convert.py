"""Conversions between formats, and `bones convert` / `info` / `pose --json` on every format."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import bones
from bones.cli.app import main

from conftest import data_file

BVH = ["01_01.bvh", "Boxing_Toes.bvh", "test_freebvh.bvh", "test_mocapbank.bvh"]
EVERY = [("bvh", f) for f in BVH] + [("gltf", f) for f in (
    "RiggedSimple.glb", "RiggedFigure.glb", "CesiumMan.glb", "Fox.glb", "SimpleSkin.gltf",
    "RecursiveSkeletons.glb", "InterpolationTest.glb")] + [("gpwiki", "humanSkel.txt")]


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bones.load(path)


@pytest.mark.parametrize("name", BVH)
def test_bvh_to_gltf_to_bvh_keeps_world_positions(name, tmp_path):
    a = _load(data_file("bvh", name))
    notes = bones.save(a, tmp_path / "x.glb")
    assert len(notes) == 1 and "Euler rotation channels" in notes[0]
    g = bones.load(tmp_path / "x.glb")
    assert bones.save(g, tmp_path / "y.bvh") == []
    b = bones.load(tmp_path / "y.bvh")
    assert b.skeleton.names == a.skeleton.names
    assert b.extras["bvh"]["channels"] == a.extras["bvh"]["channels"]
    (clip_a,), (clip_b,) = a.clips.values(), b.clips.values()
    dt = a.extras["bvh"]["frame_time"]
    frames = round(clip_a.duration / dt) + 1
    assert round(clip_b.duration / dt) + 1 == frames
    t = np.arange(frames) * dt
    wa = bones.heads(bones.fk(a.skeleton, clip_a.sample(t)))
    wb = bones.heads(bones.fk(b.skeleton, clip_b.sample(t)))
    # glTF stores float32: positions and key times carry float32 rounding (about 1e-7 of
    # the figure's size per value), so the bound is relative to the figure's extent.
    extent = np.abs(wa).max()
    assert np.abs(wa - wb).max() <= 1e-5 * extent


def test_bvh_to_native_to_bvh_is_exact(tmp_path):
    a = _load(data_file("bvh", "01_01.bvh"))
    bones.save(a, tmp_path / "x.json")
    bones.save(bones.load(tmp_path / "x.json"), tmp_path / "y.bvh")
    b = bones.load(tmp_path / "y.bvh")
    t = np.arange(0, a.clips["01_01"].duration, 0.1)
    np.testing.assert_allclose(bones.fk(b.skeleton, b.clips["y"].sample(t)),
                               bones.fk(a.skeleton, a.clips["01_01"].sample(t)), atol=1e-6)


@pytest.mark.parametrize("target", ["x.json", "x.glb", "x.gltf"])
def test_tutorial_text_converts_keeping_heads(target, tmp_path):
    a = bones.load(data_file("gpwiki", "humanSkel.txt"))
    notes = bones.save(a, tmp_path / target)
    b = bones.load(tmp_path / target)
    ha = bones.heads(bones.fk(a.skeleton, a.skeleton.rest_pose()))
    hb = bones.heads(bones.fk(b.skeleton, b.skeleton.rest_pose()))
    if target.endswith(".json"):
        assert notes == [] and b.skeleton == a.skeleton
    else:
        assert any("z = 0" in n for n in notes) and any("length" in n for n in notes)
        ha = np.concatenate([ha, np.zeros((len(ha), 1))], axis=1)
    np.testing.assert_allclose(hb, ha, atol=1e-5)


def test_convert_command_says_what_is_lost(tmp_path, capsys):
    out = tmp_path / "fox.bvh"
    assert main(["convert", str(data_file("gltf", "Fox.glb")), str(out)]) == 0
    cap = capsys.readouterr()
    assert "one motion" in cap.err and "'Walk'" in cap.err and "no meshes" in cap.err
    assert "wrote" in cap.out and "25 bones" in cap.out
    assert bones.load(out).skeleton.n_bones == 25


def test_convert_command_refuses_what_makes_no_sense(tmp_path, capsys):
    assert main(["convert", str(data_file("gpwiki", "humanSkel.txt")),
                 str(tmp_path / "h.bvh")]) == 2
    assert "BVH holds 3D skeletons" in capsys.readouterr().err
    assert not (tmp_path / "h.bvh").exists()
    assert main(["convert", str(data_file("gltf", "Fox.glb")), str(tmp_path / "f.txt")]) == 2
    assert "2D" in capsys.readouterr().err


def test_load_picks_the_format_by_content_where_the_suffix_lies(tmp_path):
    src = data_file("bvh", "test_freebvh.bvh")
    fake = tmp_path / "really_bvh.glb"
    fake.write_bytes(src.read_bytes())
    assert bones.load(fake).format == "bvh"
    glb = tmp_path / "really_glb.json"
    glb.write_bytes(data_file("gltf", "RiggedSimple.glb").read_bytes())
    assert bones.load(glb).format == "gltf"
    # glTF JSON whose "asset" comes after the first 4 KiB (SimpleSkin's at byte 4093, and
    # bones' own .gltf puts it after the accessors)
    fake = tmp_path / "really_gltf.json"
    fake.write_bytes(data_file("gltf", "SimpleSkin.gltf").read_bytes())
    assert bones.load(fake).format == "gltf"
    bones.save(bones.load(glb), tmp_path / "ours.gltf")
    (tmp_path / "ours.bvh").write_bytes((tmp_path / "ours.gltf").read_bytes())
    assert bones.load(tmp_path / "ours.bvh").format == "gltf"
    native = tmp_path / "really_native.gltf"
    bones.save(bones.load(glb), tmp_path / "n.json")
    native.write_bytes((tmp_path / "n.json").read_bytes())
    assert bones.load(native).format == "native"


@pytest.mark.parametrize(("folder", "name"), EVERY)
def test_info_and_pose_json_work_on_every_format(folder, name, capsys):
    path = str(data_file(folder, name))
    assert main(["info", path]) == 0
    text = capsys.readouterr().out
    asset = _load(path)
    assert f"bones: {asset.skeleton.n_bones}" in text
    assert f"clips: {len(asset.clips)}" in text and f"skins: {len(asset.skins)}" in text
    args = ["pose", path, "--json"] + (["--time", "0.5"] if asset.clips else [])
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["dim"] == asset.skeleton.dim and len(doc["bones"]) == asset.skeleton.n_bones
    assert all(np.all(np.isfinite(b["head"])) for b in doc["bones"])


def test_2d_clip_to_gltf_is_sampled_and_keeps_heads(tmp_path):
    from bones.anim import Clip, Track

    skel = bones.load(data_file("gpwiki", "humanSkel.txt")).skeleton
    arm = skel.names[2]
    clip = Clip("wave", skel, [Track(arm, "angle", [0.0, 1.0], [0.0, 1.2], "sine_in_out"),
                               Track(skel.names[0], "length", [0.0, 1.0], [30.0, 40.0])])
    notes = bones.save(bones.Asset(skel, {"wave": clip}), tmp_path / "h.glb")
    assert any("sampled at 30" in n for n in notes)
    b = bones.load(tmp_path / "h.glb")
    t = np.arange(31) / 30.0
    ha = bones.heads(bones.fk(skel, clip.sample(t)))
    hb = bones.heads(bones.fk(b.skeleton, b.clips["wave"].sample(t)))
    np.testing.assert_allclose(hb[..., :2], ha, atol=1e-4)
    np.testing.assert_allclose(hb[..., 2], 0.0, atol=1e-6)


def test_bvh_joint_without_position_channels_moving_is_noted(tmp_path):
    from bones.anim import Clip, Track

    a = bones.load(data_file("bvh", "test_freebvh.bvh"))
    joint = a.skeleton.names[3]
    a.clips = {"m": Clip("m", a.skeleton, [Track(joint, "translation", [0, 1],
                                                 [[0, 0, 0], [1, 2, 3]])])}
    notes = bones.save(a, tmp_path / "m.bvh")
    assert any(joint in n and "position channels" in n for n in notes)


@pytest.mark.parametrize("name", ["Fox.glb", "RiggedFigure.glb", "CesiumMan.glb"])
def test_gltf_to_bvh_keeps_world_positions(name, tmp_path):
    """Bones not in depth-first order get their columns in the order the hierarchy is
    written; the BVH reader gives them depth-first ids."""
    a = bones.load(data_file("gltf", name))
    clip = next(iter(a.clips.values()))
    bones.save(a, tmp_path / "x.bvh")
    b = bones.load(tmp_path / "x.bvh")
    ids = [b.skeleton.index(n) for n in a.skeleton.names]
    dt = b.extras["bvh"]["frame_time"]
    t = np.arange(0, clip.duration, dt)[:40]
    wa = bones.heads(bones.fk(a.skeleton, clip.sample(t)))
    wb = bones.heads(bones.fk(b.skeleton, b.clips["x"].sample(t)))[:, ids]
    np.testing.assert_allclose(wb, wa, atol=1e-6 * max(1.0, np.abs(wa).max()))


def test_gltf_scales_to_bvh_are_noted(tmp_path):
    a = bones.load(data_file("gltf", "RecursiveSkeletons.glb"))
    notes = bones.save(a, tmp_path / "r.bvh")
    assert any("scale" in n for n in notes) and any("84 skin" in n for n in notes)


@pytest.mark.parametrize("alias", ["same", "dot", "symlink", "hardlink", "link-to-input"])
def test_convert_refuses_an_output_that_is_the_input(alias, tmp_path, capsys):
    src = tmp_path / "h.txt"
    src.write_bytes(data_file("gpwiki", "humanSkel.txt").read_bytes())
    before = src.read_bytes()
    out = {"same": src, "dot": tmp_path / "." / "h.txt", "symlink": tmp_path / "l.txt",
           "hardlink": tmp_path / "hard.txt", "link-to-input": tmp_path / "l.json"}[alias]
    if alias in ("symlink", "link-to-input"):
        out.symlink_to(src)
    elif alias == "hardlink":
        out.hardlink_to(src)
    args = ["convert", str(src), str(out)]
    if alias == "link-to-input":  # the other way round: IN is the link, OUT the file itself
        args = ["convert", str(out), str(src)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is the input file" in err and "nothing was written" in err
    assert src.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if ".bones-tmp-" in p.name]


def test_convert_prints_what_the_written_file_holds(tmp_path, capsys):
    """Fox has 3 clips and a skin; BVH holds one motion and no meshes: the summary counts
    what the BVH holds, and each loss is a note."""
    out = tmp_path / "fox.bvh"
    assert main(["convert", str(data_file("gltf", "Fox.glb")), str(out)]) == 0
    cap = capsys.readouterr()
    assert "wrote" in cap.out and "(bvh)" in cap.out
    assert "1 clip(s), 0 skin(s); 2 note(s) on what was lost" in cap.out
    notes = [ln for ln in cap.err.splitlines() if ln.startswith(f"bones: note: {out}: ")]
    assert len(notes) == 2
    written = bones.load(out)
    assert len(written.clips) == 1 and written.skins == []
