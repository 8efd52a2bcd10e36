"""Writing BVH keeps the figure: world positions against independent FK, scales and rest
rotations baked, the file's own Euler values kept (byte-stable round trips), leaf names."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import bones
from bones.anim import Clip, Track
from bones.io.bvh import document as bvh
from test_bvh import _independent, _world_positions

from conftest import DATA, data_file

BVH_FILES = sorted(p.name for p in (DATA / "bvh").glob("*.bvh"))


def _quiet_load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bones.load(path)


def _bvh_heads(path, frames):
    """World heads of every joint of a BVH file at some frames, by the test's own parser and
    SciPy (independent of bones), keyed by joint name (End Sites as <parent>_End)."""
    joints, rows = _independent(path)
    names = []
    for j in joints:
        names.append(j["name"] if j["name"] is not None else names[j["parent"]] + "_End")
    return names, np.array([_world_positions(joints, rows[f]) for f in frames])


def _trs(t, q_wxyz, s):
    """A 4x4 matrix T · R · S from translation, a (w, x, y, z) quaternion and scale."""
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(q_wxyz, scalar_first=True).as_matrix() * np.asarray(s)
    m[:3, 3] = t
    return m


def _world_heads(parents, locals_):
    """World heads from local 4x4 matrices (J, 4, 4), parents first: plain products."""
    world = []
    for j, p in enumerate(parents):
        world.append(locals_[j] if p < 0 else world[p] @ locals_[j])
    return np.array([w[:3, 3] for w in world])


# ------------------------------------------------------------------------------ BVH -> BVH
@pytest.mark.parametrize("name", BVH_FILES)
def test_bvh_round_trip_keeps_the_numbers_and_is_byte_stable(name, tmp_path):
    path = data_file("bvh", name)
    bones.save(_quiet_load(path), tmp_path / "one.bvh")
    first = bvh.read_document(tmp_path / "one.bvh")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        original = bvh.read_document(path)
    # every value of the file, Euler angles beyond +-180 degrees included, comes back as is
    np.testing.assert_array_equal(first.values, original.values)
    np.testing.assert_array_equal(first.skeleton.rest_translation,
                                  original.skeleton.rest_translation)
    bones.save(bones.load(tmp_path / "one.bvh"), tmp_path / "two.bvh")
    bones.save(bones.load(tmp_path / "two.bvh"), tmp_path / "three.bvh")
    assert (tmp_path / "two.bvh").read_bytes() == (tmp_path / "one.bvh").read_bytes()
    assert (tmp_path / "three.bvh").read_bytes() == (tmp_path / "two.bvh").read_bytes()


def test_a_changed_rotation_is_written_from_the_clip(tmp_path):
    """Where the clip no longer has the file's rotation, the file's angles are not reused."""
    path = data_file("bvh", "test_freebvh.bvh")
    a = bones.load(path)
    clip = a.clips["test_freebvh"]
    joint = a.skeleton.names[5]
    turned = Rotation.from_euler("ZYX", [[10, 20, 30]] * 69, degrees=True)
    tracks = [t if not (t.bone == joint and t.channel == "rotation") else
              Track(joint, "rotation", t.times, turned.as_quat(scalar_first=True))
              for t in clip.tracks]
    a.clips = {"m": Clip("m", a.skeleton, tracks)}
    bones.save(a, tmp_path / "m.bvh")
    b = bones.load(tmp_path / "m.bvh")
    got = b.clips["m"].sample(np.arange(69) * b.extras["bvh"]["frame_time"])
    want = turned.as_quat(scalar_first=True)
    assert np.allclose(np.abs(np.sum(got.rotation[:, b.skeleton.index(joint)] * want,
                                     axis=-1)), 1.0, atol=1e-12)


# ------------------------------------------------------------------------------ leaves
_HIPS = "HIERARCHY\nROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n"


def _load_text(tmp_path, name: str, text: str):
    (tmp_path / name).write_text(text)
    return bones.load(tmp_path / name)


def test_leaf_names_are_kept(tmp_path):
    text = (_HIPS + " JOINT head\n {\n  OFFSET 0 1 0\n  CHANNELS 0\n }\n"
            " JOINT arm\n {\n  OFFSET 1 0 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n"
            "  End Site\n  {\n   OFFSET 1 0 0\n  }\n  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n"
            "}\nMOTION\nFrames: 1\nFrame Time: 0.1\n1 2 3 4 5 6\n")
    a = _load_text(tmp_path, "l.bvh", text)
    assert a.skeleton.names == ("hips", "head", "arm", "arm_End", "arm_End2")
    bones.save(a, tmp_path / "again.bvh")
    out = (tmp_path / "again.bvh").read_text()
    assert "JOINT head" in out and out.count("End Site") == 2
    assert bones.load(tmp_path / "again.bvh").skeleton.names == a.skeleton.names


def test_only_leaves_the_reader_would_name_so_become_end_sites(tmp_path):
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("a")
    b.add_bone("b", "a", translation=[0, 1, 0])
    b.add_bone("b_End", "b", translation=[0, 1, 0])  # End Site
    b.add_bone("b_End2", "b", translation=[0, 2, 0])  # End Site: the reader numbers it so
    b.add_bone("c", "a", translation=[1, 0, 0])
    b.add_bone("c_End7", "c", translation=[1, 0, 0])  # would come back as c_End: a JOINT
    b.add_bone("b_End3", "a", translation=[2, 0, 0])  # not a child of b: a JOINT
    skel = b.build()
    bones.save(bones.Asset(skel), tmp_path / "s.bvh")
    text = (tmp_path / "s.bvh").read_text()
    assert text.count("End Site") == 2
    assert "JOINT c_End7\n" in text and "JOINT b_End3\n" in text
    assert set(bones.load(tmp_path / "s.bvh").skeleton.names) == set(skel.names)


# ------------------------------------------------------------------------------ glTF -> BVH
def test_fox_setup_pose_does_not_move(tmp_path):
    fox = bones.load(data_file("gltf", "Fox.glb"))
    assert np.any(np.abs(fox.skeleton.rest_rotation[:, 0]) < 0.999)  # it has rest rotations
    fox.clips = {}
    bones.save(fox, tmp_path / "fox.bvh")
    back = bones.load(tmp_path / "fox.bvh")
    ids = [back.skeleton.index(n) for n in fox.skeleton.names]
    want = bones.heads(bones.fk(fox.skeleton, fox.skeleton.rest_pose()))
    size = np.abs(want).max()
    # the BVH's own zero pose (its setup pose) and its one frame both stand where Fox stands
    names, heads = _bvh_heads(tmp_path / "fox.bvh", [0])
    order = [names.index(n) for n in fox.skeleton.names]
    np.testing.assert_allclose(heads[0][order], want, atol=1e-9 * size)
    rest = bones.heads(bones.fk(back.skeleton, back.skeleton.rest_pose()))[ids]
    np.testing.assert_allclose(rest, want, atol=1e-9 * size)


def _scaled_armature():
    """An armature as FBX2glTF and Blender write one: a root node turned -90 degrees about x
    and scaled 0.01 above the hips (centimetres to metres), a spine with a non-uniform rest
    scale, a rest rotation on the chest, a leaf that keeps its own name, and a clip that
    moves the hips, turns the spine and chest and animates one bone's scale."""
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("Armature", translation=[0.5, 0, -0.25],
               rotation=Rotation.from_euler("x", -90, degrees=True).as_quat(scalar_first=True),
               scale=[0.01, 0.01, 0.01])
    b.add_bone("Hips", "Armature", translation=[0, 0, 95])
    b.add_bone("Spine", "Hips", translation=[0, 0, 10], scale=[1.0, 2.0, 0.5])
    b.add_bone("Chest", "Spine", translation=[0, 3, 12],
               rotation=Rotation.from_euler("y", 25, degrees=True).as_quat(scalar_first=True))
    b.add_bone("Head", "Chest", translation=[0, 0, 20], scale=[1.5, 1.5, 1.5])
    b.add_bone("Head_top", "Head", translation=[0, 2, 15])
    b.add_bone("Leg", "Hips", translation=[10, 0, -5])
    b.add_bone("Foot", "Leg", translation=[0, 0, -40])
    skel = b.build()
    times = np.arange(6) / 5.0
    spin = Rotation.from_euler("zyx", np.stack([np.linspace(0, 70, 6), np.linspace(0, -30, 6),
                                                np.linspace(0, 20, 6)], 1), degrees=True)
    chest = Rotation.from_euler("y", 25, degrees=True) * Rotation.from_euler(
        "x", np.linspace(0, 40, 6)[:, None], degrees=True)
    clip = Clip("wave", skel, [
        Track("Hips", "translation", times, [[0, 5 * k, 95 + k] for k in range(6)]),
        Track("Spine", "rotation", times, spin.as_quat(scalar_first=True)),
        Track("Chest", "rotation", times, chest.as_quat(scalar_first=True)),
        Track("Leg", "rotation", times, Rotation.from_euler(
            "x", np.linspace(0, -60, 6)[:, None], degrees=True).as_quat(scalar_first=True)),
        Track("Foot", "scale", times, [[1, 1, 1 + 0.1 * k] for k in range(6)]),
    ])
    return skel, clip, times


def _independent_heads(skel, clip, times):
    """World heads of the armature at key times: scipy rotations and 4x4 products, reading the
    skeleton's arrays and the tracks' keys (sampled at their own key times)."""
    out = []
    for k in range(len(times)):
        t = skel.rest_translation.copy()
        q = skel.rest_rotation.copy()
        s = skel.rest_scale.copy()
        for track in clip.tracks:
            j = skel.index(track.bone)
            {"translation": t, "rotation": q, "scale": s}[track.channel][j] = track.values[k]
        out.append(_world_heads(skel.parents, [_trs(t[j], q[j], s[j])
                                               for j in range(skel.n_bones)]))
    return np.array(out)


def test_scaled_armature_gltf_to_bvh_to_gltf_keeps_world_positions(tmp_path):
    skel, clip, times = _scaled_armature()
    want = _independent_heads(skel, clip, times)
    size = np.abs(want).max()
    bones.save(bones.Asset(skel, {"wave": clip}), tmp_path / "a.glb")
    source = bones.load(tmp_path / "a.glb")
    notes = bones.save(source, tmp_path / "a.bvh")
    # only the animated scale is lost, and the note says whose
    assert any("animated scale of Foot" in n for n in notes)
    assert not any("Spine" in n and "dropped" in n for n in notes)
    # the BVH file, read by the test's own parser: every joint where the armature has it
    # (the foot's animated scale moves no joint: it is the last bone of its chain)
    names, heads = _bvh_heads(tmp_path / "a.bvh", range(len(times)))
    order = [names.index(n) for n in skel.names]
    assert np.abs(heads[:, order] - want).max() <= 1e-5 * size
    # the figure is its size: hips about 0.95 m above the ground, not 95 or 0.0095
    assert 0.9 < heads[0, names.index("Hips"), 1] < 1.0
    # and on to glTF again, through bones' own FK
    bones.save(bones.load(tmp_path / "a.bvh"), tmp_path / "b.glb")
    again = bones.load(tmp_path / "b.glb")
    ids = [again.skeleton.index(n) for n in skel.names]
    got = bones.heads(bones.fk(again.skeleton,
                               next(iter(again.clips.values())).sample(times)))[:, ids]
    assert np.abs(got - want).max() <= 1e-5 * size


def _gltf_rest_heads(path):
    """World heads of every node of a glTF file at rest: the nodes' TRS (or matrix) as read
    by pygltflib, multiplied down the node tree (4x4 products)."""
    import pygltflib

    g = pygltflib.GLTF2().load(str(path))
    local = []
    for n in g.nodes:
        if n.matrix:
            local.append(np.array(n.matrix, dtype=float).reshape(4, 4).T)
        else:
            q = n.rotation or [0, 0, 0, 1]
            local.append(_trs(n.translation or [0, 0, 0], [q[3], q[0], q[1], q[2]],
                              n.scale or [1, 1, 1]))
    parent = {c: i for i, n in enumerate(g.nodes) for c in (n.children or [])}
    heads = {}

    def world(i):
        chain = []
        while i is not None and i not in heads:
            chain.append(i)
            i = parent.get(i)
        m = heads[i][1] if i is not None else np.eye(4)
        for k in reversed(chain):
            m = m @ local[k]
            heads[k] = (m[:3, 3], m)
        return heads[chain[0]][0] if chain else heads[i][0]

    return {f"node{i}": world(i) for i in range(len(g.nodes))}


def test_recursive_skeletons_gltf_to_bvh_to_gltf(tmp_path):
    path = data_file("gltf", "RecursiveSkeletons.glb")
    source = bones.load(path)
    s = source.skeleton
    assert np.any(np.abs(s.rest_scale - 1) > 0.1)  # scaled nodes above the joints
    notes = bones.save(source, tmp_path / "r.bvh")
    assert not any("dropped" in n for n in notes)
    # rest: independent glTF node FK against the BVH's OFFSETs (its zero pose)
    rest_want = _gltf_rest_heads(path)
    back = bones.load(tmp_path / "r.bvh")
    rest_got = bones.heads(bones.fk(back.skeleton, back.skeleton.rest_pose()))
    want = np.array([rest_want[n] for n in s.names])
    size = np.abs(want).max()
    got = rest_got[[back.skeleton.index(n) for n in s.names]]
    assert np.abs(got - want).max() <= 1e-5 * size
    # motion: the BVH text by the test's parser against bones' FK of the source glTF
    clip = next(iter(source.clips.values()))
    dt = back.extras["bvh"]["frame_time"]
    last = round(next(iter(back.clips.values())).duration / dt)
    frames = sorted({0, last // 2, last})
    names, heads = _bvh_heads(tmp_path / "r.bvh", frames)
    order = [names.index(n) for n in s.names]
    motion = bones.heads(bones.fk(s, clip.sample(np.array(frames) * dt)))
    assert np.abs(heads[:, order] - motion).max() <= 1e-5 * size
    # and back to glTF
    bones.save(back, tmp_path / "r.glb")
    again = bones.load(tmp_path / "r.glb")
    ids = [again.skeleton.index(n) for n in s.names]
    got = bones.heads(bones.fk(again.skeleton, next(iter(again.clips.values())).sample(
        np.array(frames) * dt)))[:, ids]
    assert np.abs(got - motion).max() <= 1e-5 * size


# ------------------------------------------------------------------------------ notes
def test_what_bvh_cannot_hold_is_noted_by_bone(tmp_path):
    """A turned End Site, a one-axis joint turned about another axis and a joint moved
    without position channels: each note names the joint; the figure is kept where it can be."""
    text = (_HIPS + " JOINT knee\n {\n  OFFSET 0 -1 0\n  CHANNELS 1 Xrotation\n"
            "  JOINT foot\n  {\n   OFFSET 0 -1 0\n   CHANNELS 1 Xrotation\n"
            "   End Site\n   {\n    OFFSET 0 0 1\n   }\n  }\n }\n}\n"
            "MOTION\nFrames: 2\nFrame Time: 0.5\n0 0 0 10 20\n0 0 0 30 40\n")
    a = _load_text(tmp_path, "k.bvh", text)
    s = a.skeleton
    times = [0.0, 0.5]
    turn = Rotation.from_euler("ZX", [[0, 0], [35, 10]], degrees=True).as_quat(scalar_first=True)
    tracks = [t for t in a.clips["k"].tracks if t.bone != "knee"] + [
        Track("knee", "rotation", times, turn), Track("foot", "translation", times,
                                                      [[0, -1, 0], [0, -1.5, 0]]),
        Track("foot_End", "rotation", times, turn)]
    a.clips = {"k": Clip("k", s, tracks)}
    notes = bones.save(a, tmp_path / "out.bvh")
    assert any("rotation of foot_End was not written" in n for n in notes)
    assert any("cannot hold their turn" in n and "knee" in n for n in notes)
    assert any("position channels were added to foot" in n for n in notes)
    back = bones.load(tmp_path / "out.bvh")
    assert back.extras["bvh"]["channels"]["knee"] == ("Zrotation", "Yrotation", "Xrotation")
    want = bones.heads(bones.fk(s, a.clips["k"].sample(np.array(times))))
    got = bones.heads(bones.fk(back.skeleton, back.clips["out"].sample(np.array(times))))
    np.testing.assert_allclose(got, want, atol=1e-9)
