"""The glTF reader's fast constructors (``Skeleton.from_checked``, ``Skin.from_checked``,
``Track.from_checked``, ``Clip.from_checked``) build what the checking constructors build
from the same data, on every real glTF file, and the checks they skip are still made by the
reader."""

from __future__ import annotations

import base64

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation

import bones
from bones.anim import Clip, Track
from bones.skeleton.skeleton import Skeleton
from bones.skin import Skin
from test_gltf_bad import _good, _write

from conftest import data_file

FILES = ["RiggedSimple.glb", "SimpleSkin.gltf", "InterpolationTest.glb", "RiggedFigure.glb",
         "CesiumMan.glb", "Fox.glb", "RecursiveSkeletons.glb"]
_TRACK_FIELDS = ("bezier", "bone", "channel", "codes", "eval_values", "in_tangents",
                 "out_tangents", "rotation", "shortest", "times", "values")
_SKIN_FIELDS = ("positions", "bone_ids", "weights", "inverse_bind", "normals", "triangles",
                "uv", "colors", "texture")


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (a is not None and b is not None and a.dtype == b.dtype
                and np.array_equal(a, b))
    return a == b


@pytest.mark.parametrize("name", FILES)
def test_the_fast_constructors_build_what_the_checking_ones_build(name):
    asset = bones.load(data_file("gltf", name))
    sk = asset.skeleton
    again = Skeleton(sk.names, sk.parents, dim=3, rest_translation=sk.rest_translation,
                     rest_rotation=sk.rest_rotation, rest_scale=sk.rest_scale)
    assert again == sk
    for field in ("parents", "rest_translation", "rest_rotation", "rest_scale"):
        assert not getattr(sk, field).flags.writeable
    linear = 0
    for clip in asset.clips.values():
        for track in clip.tracks:
            if set(track.interpolation) - {"linear"}:
                continue   # other curves take the checking constructor itself
            linear += 1
            checked = Track(track.bone, track.channel, track.times, track.values)
            for field in _TRACK_FIELDS:
                assert _same(getattr(track, field), getattr(checked, field)), (track, field)
            assert not track.values.flags.writeable and not track.times.flags.writeable
    assert linear or not asset.clips
    for name, clip in asset.clips.items():
        checked = Clip(name, sk, clip.tracks)
        assert clip.name == checked.name and clip.tracks == checked.tracks
        assert clip.bone_ids.dtype == checked.bone_ids.dtype
        assert clip.bone_ids.tolist() == checked.bone_ids.tolist()
        assert (clip.duration, clip.wrap, clip.events) == (checked.duration, checked.wrap,
                                                           checked.events)
    for skin in asset.skins:
        checked = Skin(skin.positions, skin.bone_ids, skin.weights, skin.inverse_bind,
                       normals=skin.normals, triangles=skin.triangles, uv=skin.uv,
                       colors=skin.colors, texture=skin.texture, name=skin.name)
        for field in _SKIN_FIELDS:
            ours, theirs = getattr(skin, field), getattr(checked, field)
            assert (ours is None and theirs is None) or _same(ours, theirs), field
            assert ours is None or not ours.flags.writeable
        assert checked.name == skin.name


@pytest.mark.parametrize("name", FILES)
def test_rest_transforms_match_pygltflib_and_scipy(name):
    """Each named node's rest transform against its TRS as pygltflib reads it, or its
    matrix decomposed by scipy (columns' lengths as scale, the rotation up to sign)."""
    path = data_file("gltf", name)
    sk = bones.load(path).skeleton
    nodes = pygltflib.GLTF2.load(str(path)).nodes
    index = {n: i for i, n in enumerate(sk.names)}
    raw = ["_".join(n.name.split()) if n.name else f"node{i}" for i, n in enumerate(nodes)]
    compared = 0
    for node, key in zip(nodes, raw, strict=True):
        if raw.count(key) > 1 or key not in index:
            continue
        b = index[key]
        if node.matrix is not None:
            m = np.array(node.matrix, dtype=np.float64).reshape(4, 4).T
            t = m[:3, 3]
            s = np.linalg.norm(m[:3, :3], axis=0)
            if np.linalg.det(m[:3, :3]) < 0:
                s[2] = -s[2]
            xyzw = Rotation.from_matrix(m[:3, :3] / s).as_quat()
        else:
            t = np.array(node.translation or [0.0, 0.0, 0.0])
            s = np.array(node.scale or [1.0, 1.0, 1.0])
            xyzw = np.array(node.rotation or [0.0, 0.0, 0.0, 1.0])
            xyzw = xyzw / np.linalg.norm(xyzw)
        np.testing.assert_allclose(sk.rest_translation[b], t, atol=1e-9)
        np.testing.assert_allclose(sk.rest_scale[b], s, rtol=1e-9)
        wxyz = xyzw[[3, 0, 1, 2]]
        assert abs(float(np.dot(sk.rest_rotation[b], wxyz))) == pytest.approx(1.0, abs=1e-9)
        compared += 1
    assert compared


def _patched(doc: dict, view: int, at: int, data: bytes) -> dict:
    """The document with `data` written into buffer view `view` at byte `at`."""
    uri = doc["buffers"][0]["uri"]
    head, _, payload = uri.partition(",")
    blob = bytearray(base64.b64decode(payload))
    start = doc["bufferViews"][view]["byteOffset"] + at
    blob[start: start + len(data)] = data
    doc["buffers"][0]["uri"] = head + "," + base64.b64encode(bytes(blob)).decode()
    return doc


def test_two_channels_on_one_bone_property_are_refused_naming_the_overlap(tmp_path):
    doc = _good()
    doc["animations"][0]["channels"].append(dict(doc["animations"][0]["channels"][0]))
    with pytest.raises(bones.FormatError, match=r"animation 0: clip 'turn' bone .* channel "
                                                r"'rotation': animates the same component"):
        bones.load(_write(tmp_path, doc))


def test_a_zero_rotation_key_is_refused_naming_the_channel_and_key(tmp_path):
    doc = _patched(_good(), 6, 16, np.zeros(4, np.float32).tobytes())   # key 1
    with pytest.raises(bones.FormatError, match=r"animation 0 channel 0: .*key 1: zero "
                                                r"quaternion"):
        bones.load(_write(tmp_path, doc))


def test_a_tiny_rotation_key_is_normalised_as_the_track_does(tmp_path):
    tiny = np.array([0, 0, 1e-9, 1e-9], np.float32)
    asset = bones.load(_write(tmp_path, _patched(_good(), 6, 16, tiny.tobytes())))
    track = asset.clips["turn"].tracks[0]
    checked = Track(track.bone, "rotation", track.times, track.values)
    assert np.array_equal(track.eval_values, checked.eval_values)
    np.testing.assert_allclose(np.linalg.norm(track.eval_values, axis=1), 1.0, rtol=1e-12)


_BIND = "mesh 0 primitive 0: bone 1: inverse bind matrix "


@pytest.mark.parametrize("matrix, match", [
    (np.zeros(16, np.float32), _BIND + "has last row"),
    (np.diag([1.0, 1.0, 0.0, 1.0]).astype(np.float32).T.reshape(16),
     _BIND + "cannot be inverted"),
    (np.array([np.inf] + [0.0] * 14 + [1.0], np.float32),
     r"accessor 4 \(skin 0 inverseBindMatrices\): element 1 is not finite"),
])
def test_inverse_bind_matrices_are_still_checked(tmp_path, matrix, match):
    doc = _patched(_good(), 4, 64, matrix.tobytes())   # joint 1's matrix
    with pytest.raises(bones.FormatError, match=match):
        bones.load(_write(tmp_path, doc))


def test_an_infinite_lower_limit_is_still_refused_by_the_load_checks():
    from bones.io.validate import check_skeleton

    sk = Skeleton(["a", "b"], [-1, 0], dim=3, limit_min=[0.0, np.inf],
                  limit_max=[1.0, np.inf])
    with pytest.raises(bones.FormatError, match="bone 'b': limits"):
        check_skeleton(sk, "x.gltf")
    ok = Skeleton(["a", "b"], [-1, 0], dim=3, limit_min=[-np.inf, 0.0],
                  limit_max=[np.inf, 1.0])
    check_skeleton(ok, "x.gltf")
