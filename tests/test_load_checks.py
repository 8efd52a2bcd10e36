"""`bones.load`'s checks after every reader: values that make forward kinematics non-finite
are refused with a FormatError naming the file and the bone, clip or skin, in every format."""

from __future__ import annotations

import base64
import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import bones
from bones.anim import Clip, Track
from bones.io import validate

from conftest import REPO, data_file


def _native(tmp_path, skeleton, **arrays):
    """A native file of `skeleton` with some skeleton arrays replaced (base64, so they may
    hold infinities and NaN)."""
    path = tmp_path / "s.json"
    bones.save(bones.Asset(skeleton), path)
    doc = json.loads(path.read_text())
    for name, value in arrays.items():
        a = np.asarray(value, dtype=np.float64)
        doc["skeleton"]["arrays"][name] = {"dtype": "float64", "shape": list(a.shape),
                                           "base64": base64.b64encode(a.tobytes()).decode()}
    path.write_text(json.dumps(doc))
    return path


def _chain(n, dim=2, **kw):
    return bones.Skeleton([f"b{i}" for i in range(n)], np.arange(n) - 1, dim=dim, **kw)


@pytest.mark.parametrize(("field", "value", "bone"), [
    ("max_angle", [np.inf, -np.inf, np.inf], "b1"),
    ("min_angle", [-np.inf, -np.inf, np.inf], "b2"),
    ("min_angle", [np.nan, -np.inf, -np.inf], "b0"),
])
def test_limits_that_clamp_to_infinity_are_refused(tmp_path, field, value, bone):
    path = _native(tmp_path, _chain(3), **{field: value})
    with pytest.raises(bones.FormatError, match=f"bone '{bone}': .*limits") as e:
        bones.load(path)
    assert e.value.path == str(path)


def test_3d_limits_that_clamp_to_infinity_are_refused(tmp_path):
    skel = _chain(2, dim=3, limit_kind=[1, 1])
    path = _native(tmp_path, skel, limit_max=[np.inf, -np.inf], limit_min=[-np.inf, -np.inf])
    with pytest.raises(bones.FormatError, match="bone 'b1': limits"):
        bones.load(path)


def test_unlimited_bones_load(tmp_path):
    path = _native(tmp_path, _chain(3), min_angle=[-np.inf] * 3, max_angle=[np.inf] * 3)
    assert bones.load(path).skeleton.n_bones == 3


def test_offsets_that_overflow_down_a_chain_are_refused_in_every_format(tmp_path):
    """1e300 offsets and scales of 1e3 down a chain: every number is finite, but bone b3's
    origin is its parent's scale (1e3 ** 3) times 1e300, beyond a double's 1.8e308."""
    n = 6
    kw = dict(rest_translation=np.tile([1e300, 0.0], (n, 1)), rest_scale=np.full((n, 2), 1e3))
    path = _native(tmp_path, _chain(n), **kw)
    with pytest.raises(bones.FormatError, match=r"s\.json: bone 'b3': its rest pose's world"):
        bones.load(path)
    text = tmp_path / "chain.txt"  # the tutorial's format has no scale: lengths overflow it
    text.write_text("".join("#" * (i + 1) + f" 0 0 0 1e307 {int(i < 29)} 0 b{i}\n"
                            for i in range(30)))
    with pytest.raises(bones.FormatError, match=r"chain\.txt: bone 'b17': its rest pose"):
        bones.load(text)
    bvh = tmp_path / "chain.bvh"
    joints = "".join(f"{'  ' * i}JOINT j{i}\n{'  ' * i}{{\n{'  ' * i}OFFSET 1e307 0 0\n"
                     f"{'  ' * i}CHANNELS 3 Zrotation Xrotation Yrotation\n" for i in range(30))
    closing = "".join(f"{'  ' * i}}}\n" for i in reversed(range(30)))
    bvh.write_text("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition "
                   "Zposition Zrotation Xrotation Yrotation\n" + joints
                   + "End Site\n{\nOFFSET 1 0 0\n}\n" + closing + "}\nMOTION\nFrames: 1\n"
                   "Frame Time: 0.1\n" + " ".join(["0"] * (6 + 3 * 30)) + "\n")
    with pytest.raises(bones.FormatError, match=r"chain\.bvh: "):
        bones.load(bvh)


def test_a_tip_that_overflows_is_refused(tmp_path):
    """The last bone's origin is finite but its tip, origin + length along x, is not."""
    path = tmp_path / "tip.txt"
    path.write_text("# 1.7e308 0 0 1.7e308 0 0 A\n")
    with pytest.raises(bones.FormatError, match="bone 'A': its rest pose's world"):
        bones.load(path)


def test_derived_tangents_that_overflow_are_refused(tmp_path):
    """Smooth segments derive tangents from neighbouring keys: 1e308 apart in 1e-10 s is
    infinite, though every key is finite."""
    skel = _chain(1)
    with np.errstate(over="ignore"):
        clip = Clip("c", skel, [Track("b0", "translation", [0, 1e-10, 1.0],
                                      [[1e308, 0], [-1e308, 0], [0, 0]], "smooth")])
    path = tmp_path / "c.json"
    bones.save(bones.Asset(skel, {"c": clip}), path)
    with pytest.raises(bones.FormatError, match=r"clip 'c' bone 'b0' translation track: "
                                                r"(in|out)_tangents of key \d is not finite"):
        bones.load(path)


def test_non_finite_skin_data_names_the_skin_and_vertex():
    skin = SimpleNamespace(name="patch", positions=np.zeros((3, 2)), weights=np.ones((3, 1)),
                           inverse_bind=np.tile(np.eye(3), (1, 1, 1)), normals=None,
                           uv=np.array([[0, 0], [0, np.nan], [1, 1.0]]), colors=None)
    with pytest.raises(bones.FormatError, match=r"f\.x: skin 0 \('patch'\): uv of vertex 1"):
        validate.check_skin(skin, 0, "f.x")


# --------------------------------------------------------------------------- the NumPy FK
@st.composite
def skeletons(draw, dim):
    n = draw(st.integers(1, 12))
    parents = [-1] + [draw(st.integers(-1, i - 1)) for i in range(1, n)]
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    rotation = rng.normal(size=n) if dim == 2 else rng.normal(size=(n, 4))
    if dim == 3:
        rotation /= np.linalg.norm(rotation, axis=1, keepdims=True)
    return bones.Skeleton([f"b{i}" for i in range(n)], parents, dim=dim,
                          rest_translation=rng.normal(size=(n, dim)) * 3,
                          rest_rotation=rotation,
                          rest_scale=rng.uniform(0.5, 2.0, size=(n, dim)),
                          rest_length=rng.uniform(0, 2, size=n),
                          flags=draw(st.lists(st.integers(0, 3), min_size=n, max_size=n)))


def _fk_by_hand(skel):
    """The tutorial's rule bone by bone, in plain matrices (an independent evaluation)."""
    dim = skel.dim
    world = []
    for i in range(skel.n_bones):
        if dim == 2:
            c, s = np.cos(skel.rest_rotation[i]), np.sin(skel.rest_rotation[i])
            rot = np.array([[c, -s], [s, c]])
        else:
            w, x, y, z = skel.rest_rotation[i]
            rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        lin = rot @ np.diag(skel.rest_scale[i])
        m = np.eye(dim + 1)
        p = skel.parents[i]
        if p < 0:
            m[:dim, :dim], m[:dim, dim] = lin, skel.rest_translation[i]
        else:
            pw = world[p]
            tip = np.zeros(dim)
            tip[0] = skel.rest_length[p]
            origin = pw[:dim, :dim] @ (tip + skel.rest_translation[i]) + pw[:dim, dim]
            m[:dim, dim] = skel.rest_translation[i] if skel.flags[i] & 2 else origin
            m[:dim, :dim] = lin if skel.flags[i] & 1 else pw[:dim, :dim] @ lin
        world.append(m)
    return np.array(world)


@pytest.mark.parametrize("dim", [2, 3])
@given(data=st.data())
def test_rest_world_agrees_with_a_hand_evaluation_and_fk(dim, data):
    skel = data.draw(skeletons(dim))
    by_level = validate.rest_world(skel)
    np.testing.assert_allclose(by_level, _fk_by_hand(skel), rtol=0, atol=1e-12)
    np.testing.assert_allclose(by_level, bones.fk(skel, skel.rest_pose()), rtol=0, atol=1e-12)


def test_rest_world_agrees_on_both_sides_of_the_size_threshold(monkeypatch):
    skel = bones.load(data_file("gltf", "RecursiveSkeletons.glb")).skeleton
    small = validate.rest_world(skel)
    monkeypatch.setattr(validate, "NUMPY_FK_MAX_BONES", 10)
    np.testing.assert_allclose(validate.rest_world(skel), small, rtol=0, atol=1e-12)


def test_checking_a_small_skeleton_does_not_import_numba():
    """The checks add no Numba import to a small file's load (readers and clips may have
    their own)."""
    code = ("import sys; from bones.skeleton import Skeleton; "
            "from bones.io.validate import check_skeleton; "
            "check_skeleton(Skeleton(['a', 'b'], [-1, 0], rest_length=[1, 2]), 'x'); "
            "print(sorted(m for m in ('numba', 'bones.pose._kernels') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PYTHONPATH": str(REPO / "src")})
    assert out.stdout.strip() == "[]", out.stderr


# ------------------------------------------------------- the bound that spares FK, and keys
@st.composite
def large_skeletons(draw):
    """3D chains and trees whose offsets, scales and lengths span many orders of magnitude,
    some of them close to overflowing."""
    n = draw(st.integers(1, 8))
    parents = [-1] + [draw(st.integers(-1, i - 1)) for i in range(1, n)]
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    offset_exp = draw(st.floats(0, 308))
    scale_exp = draw(st.floats(-2, 80))
    rotation = rng.normal(size=(n, 4))
    rotation /= np.linalg.norm(rotation, axis=1, keepdims=True)
    return bones.Skeleton([f"b{i}" for i in range(n)], parents, dim=3,
                          rest_translation=rng.uniform(-1, 1, (n, 3)) * 10.0 ** offset_exp,
                          rest_rotation=rotation,
                          rest_scale=rng.uniform(0.1, 1, (n, 3)) * 10.0 ** scale_exp,
                          rest_length=rng.uniform(0, 1, n) * 10.0 ** offset_exp)


@given(large_skeletons())
def test_the_bound_only_spares_fk_where_the_rest_pose_is_finite(skel):
    """Where rest_stays_finite says so, FK's world matrices and bone tips are finite: the
    bound never lets an overflowing skeleton through without FK."""
    if validate.rest_stays_finite(skel):
        world = validate.rest_world(skel)
        assert np.isfinite(world).all()
        with np.errstate(all="ignore"):
            tips = world[:, :3, 3] + world[:, :3, 0] * skel.rest_length[:, None]
        assert np.isfinite(tips).all()


@pytest.mark.parametrize("path", [("bvh", "01_01.bvh"), ("gltf", "Fox.glb"),
                                  ("gltf", "CesiumMan.glb"), ("gltf", "RiggedSimple.glb"),
                                  ("gltf", "RecursiveSkeletons.glb")])
def test_real_skeletons_need_no_fk_to_be_checked(path):
    assert validate.rest_stays_finite(bones.load(data_file(*path)).skeleton)


def test_a_skeleton_the_bound_cannot_clear_is_checked_by_fk():
    """1e150 offsets scaled 1e100 twice: the bound cannot rule out overflow, FK finds the
    pose finite (the scales shrink again below), so the skeleton is accepted."""
    skel = _chain(3, dim=3, rest_translation=[[1e150, 0, 0]] * 3,
                  rest_scale=[[1e100] * 3, [1e-100] * 3, [1.0] * 3])
    assert not validate.rest_stays_finite(skel)
    validate.check_skeleton(skel, "x")


def _block_clip(block):
    """A clip whose three translation tracks are views of rows 0, 2 and 4 of `block` (6, K, 3)."""
    skel = _chain(3, dim=3)
    times = np.arange(block.shape[1], dtype=np.float64)
    times.setflags(write=False)
    block.setflags(write=False)
    tracks = [Track.from_checked(f"b{i}", "translation", times, block[2 * i]) for i in range(3)]
    return Clip("c", skel, tracks)


def test_keys_are_checked_once_per_block_without_blaming_what_no_track_holds():
    block = np.zeros((6, 4, 3))
    block[1, 2, 0] = np.nan          # outside every track: the clip is fine
    validate.check_clip(_block_clip(block), "x")
    block = np.zeros((6, 4, 3))
    block[4, 3, 1] = np.inf          # in bone b2's track, key 3
    with pytest.raises(bones.FormatError, match=r"bone 'b2' translation track: values of "
                                                r"key 3 is not finite"):
        validate.check_clip(_block_clip(block), "x")


def test_keys_of_a_small_view_of_a_large_block_are_checked_alone():
    block = np.zeros((100, 4, 3))
    block[50] = np.nan
    skel = _chain(1, dim=3)
    times = np.arange(4.0)
    times.setflags(write=False)
    block.setflags(write=False)
    validate.check_clip(Clip("c", skel, [Track.from_checked("b0", "translation", times,
                                                            block[3])]), "x")
    with pytest.raises(bones.FormatError, match="key 0 is not finite"):
        validate.check_clip(Clip("c", skel, [Track.from_checked("b0", "translation", times,
                                                                block[50])]), "x")


def test_the_checks_a_reader_makes_itself_are_left_out_only_for_it(monkeypatch):
    """glTF declares the skeleton's values and finite clips and skins as checked when read:
    bones.load leaves those checks out for glTF files (and every real file passes them all
    the same), and makes them for every other format."""
    from bones.io import registry

    assert registry.format_named("gltf").checked_at_read == {"skeleton values", "clips",
                                                            "skins"}
    assert all(not f.checked_at_read for f in registry.FORMATS if f.name != "gltf")
    made: list[str] = []
    monkeypatch.setattr(validate, "_skeleton_values_sound",
                        lambda skeleton: made.append("skeleton") or True)
    monkeypatch.setattr(validate, "check_clip", lambda clip, path: made.append("clip"))
    monkeypatch.setattr(validate, "check_skin", lambda skin, k, path: made.append("skin"))
    asset = bones.load(data_file("gltf", "RiggedSimple.glb"))
    assert asset.clips and asset.skins and made == []
    validate.check_asset(asset, "RiggedSimple.glb")
    assert made == (["skeleton"] + ["clip"] * len(asset.clips)
                    + ["skin"] * len(asset.skins))
    monkeypatch.undo()
    for name in ("RiggedSimple.glb", "CesiumMan.glb", "Fox.glb", "InterpolationTest.glb"):
        path = data_file("gltf", name)
        validate.check_asset(bones.load(path), path)
    native = bones.load(data_file("bvh", "01_01.bvh"))
    made.clear()
    monkeypatch.setattr(validate, "check_clip", lambda clip, path: made.append("clip"))
    bones.load(data_file("bvh", "01_01.bvh"))
    assert made == ["clip"] * len(native.clips)
