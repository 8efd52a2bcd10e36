"""Cheap construction of tracks, skeletons and skins: the shortcuts readers take give exactly
the objects the checked constructors build, and the constructors still refuse bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tests.conftest import data_file

import bones
from bones.anim.track import Track, checked_times, unit_aligned
from bones.io.bvh import channels as bvh_channels
from bones.io.bvh import document as bvh
from bones.math import quaternion
from bones.skeleton.skeleton import Skeleton
from bones.skin.skin import Skin

BVH_FILES = ["01_01.bvh", "Boxing_Toes.bvh", "test_freebvh.bvh", "test_mocapbank.bvh"]
GLTF_FILES = ["CesiumMan.glb", "Fox.glb", "InterpolationTest.glb", "RecursiveSkeletons.glb",
              "RiggedFigure.glb", "RiggedSimple.glb", "SimpleSkin.gltf"]
SKELETON_FIELDS = ("parents", "rest_translation", "rest_rotation", "rest_scale", "rest_length",
                   "flags", "min_angle", "max_angle", "limit_kind", "limit_axis", "limit_min",
                   "limit_max", "limit_swing")
SKIN_FIELDS = ("positions", "bone_ids", "weights", "inverse_bind", "normals", "triangles",
               "uv", "colors", "texture")


def _load(path):
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return bones.load(path)


def _same_track(a: Track, b: Track) -> None:
    assert (a.bone, a.channel, a.rotation, a.shortest) == (b.bone, b.channel, b.rotation,
                                                           b.shortest)
    for field in ("times", "values", "eval_values", "codes", "bezier", "in_tangents",
                  "out_tangents"):
        x, y = getattr(a, field), getattr(b, field)
        assert (x is None) == (y is None), field
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, field
            assert np.array_equal(x, y), field  # bit for bit: no tolerance
    assert a.eval_tangents()[0] is None or np.array_equal(a.eval_tangents()[0],
                                                          b.eval_tangents()[0])


# ------------------------------------------------------------------------------ BVH
@pytest.mark.parametrize("name", BVH_FILES)
def test_bvh_clip_equals_checked_tracks(name: str) -> None:
    path = data_file("bvh", name)
    asset = _load(path)
    clip = next(iter(asset.clips.values()))
    # The checked path, built from the document as the public constructor takes it.
    doc = bvh.read_document(path, False)
    names = doc.skeleton.names
    joints, rotations = bvh_channels.rotation_keys(doc.channels, doc.values)
    checked = {(names[j], "rotation"): Track(names[j], "rotation", doc.times, rotations[:, r])
               for r, j in enumerate(joints)}
    joints, positions = bvh_channels.translation_keys(doc.skeleton, doc.channels, doc.values)
    checked.update({(names[j], "translation"): Track(names[j], "translation", doc.times,
                                                     positions[r])
                    for r, j in enumerate(joints)})
    assert len(clip.tracks) == len(checked)
    for track in clip.tracks:
        _same_track(track, checked[(track.bone, track.channel)])
    # One times array for the whole clip, read-only.
    assert len({id(t.times) for t in clip.tracks}) == 1
    assert not clip.tracks[0].times.flags.writeable
    slow = bones.Clip(clip.name, clip.skeleton, [checked[(t.bone, t.channel)]
                                                 for t in clip.tracks],
                      duration=clip.duration)
    times = np.linspace(-0.1, clip.duration + 0.1, 57)
    a, b = clip.sample(times), slow.sample(times)
    for field in ("translation", "rotation", "scale", "length"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


# ------------------------------------------------------------------------------ glTF
@pytest.mark.parametrize("name", GLTF_FILES)
def test_gltf_objects_equal_checked_copies(name: str) -> None:
    asset = _load(data_file("gltf", name))
    sk = asset.skeleton
    # Every field passed explicitly as a fresh writable copy: the fully checked path.
    full = Skeleton(list(sk.names), np.array(sk.parents), dim=sk.dim,
                    **{f: np.array(getattr(sk, f)) for f in SKELETON_FIELDS if f != "parents"})
    assert full == sk
    for field in SKELETON_FIELDS:
        assert np.array_equal(getattr(full, field), getattr(sk, field)), field
        assert getattr(full, field).dtype == getattr(sk, field).dtype, field
    for skin in asset.skins:
        again = Skin(*(np.array(getattr(skin, f)) for f in SKIN_FIELDS[:4]),
                     name=skin.name, **{f: None if getattr(skin, f) is None
                                        else np.array(getattr(skin, f))
                                        for f in SKIN_FIELDS[4:]})
        for field in SKIN_FIELDS:
            x, y = getattr(skin, field), getattr(again, field)
            assert (x is None) == (y is None)
            if x is not None:
                assert x.dtype == y.dtype and np.array_equal(x, y), field
    for clip in asset.clips.values():
        rebuilt = []
        for t in clip.tracks:
            names = list(t.interpolation)
            again = Track(t.bone, t.channel, np.array(t.times, copy=True).tolist(),
                          np.array(t.values).tolist(), names or "linear",
                          bezier=None if t.bezier is None else np.array(t.bezier),
                          in_tangents=None if t.in_tangents is None else np.array(t.in_tangents),
                          out_tangents=None if t.out_tangents is None
                          else np.array(t.out_tangents),
                          shortest=t.shortest, rotation=t.rotation)
            _same_track(t, again)
            rebuilt.append(again)
        slow = bones.Clip(clip.name, clip.skeleton, rebuilt, duration=clip.duration)
        times = np.linspace(0.0, clip.duration, 23)
        a, b = clip.sample(times), slow.sample(times)
        for field in ("translation", "rotation", "scale"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_skeleton_defaults_are_shared_read_only_and_equal_explicit_ones() -> None:
    a = Skeleton(["a", "b"], [-1, 0], dim=3)
    b = Skeleton(["x", "y"], [-1, 0], dim=3)
    assert a.limit_axis is b.limit_axis and not a.limit_axis.flags.writeable
    explicit = Skeleton(["a", "b"], [-1, 0], dim=3, rest_translation=np.zeros((2, 3)),
                        rest_rotation=[[1, 0, 0, 0]] * 2, rest_scale=np.ones((2, 3)),
                        rest_length=[0, 0], flags=[0, 0], min_angle=[-np.inf] * 2,
                        max_angle=[np.inf] * 2, limit_kind=[0, 0], limit_axis=[[2, 0, 0]] * 2,
                        limit_min=[-np.inf] * 2, limit_max=[np.inf] * 2,
                        limit_swing=[np.pi] * 2)
    assert explicit == a


# ------------------------------------------------------------------------------ fast paths
def test_from_checked_equals_track() -> None:
    rng = np.random.default_rng(5)
    q = rng.normal(size=(3, 40, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    times = checked_times(np.arange(40) / 30.0)
    q.setflags(write=False)
    aligned = unit_aligned(q)
    for r in range(3):
        _same_track(Track.from_checked("b", "rotation", times, q[r], aligned[r]),
                    Track("b", "rotation", times, q[r]))
    v = rng.normal(size=(40, 3))
    v.setflags(write=False)
    _same_track(Track.from_checked("b", "translation", times, v),
                Track("b", "translation", times, v))


def test_unit_aligned_matches_a_key_by_key_loop() -> None:
    rng = np.random.default_rng(7)
    q = rng.normal(size=(4, 30, 4)) * rng.uniform(0.5, 2.0, size=(4, 30, 1))
    out = unit_aligned(q.copy())
    for r in range(4):
        prev = None
        for k in range(30):
            key = q[r, k] / np.sqrt(sum(c * c for c in q[r, k]))
            if prev is not None and float(np.dot(key, prev)) < 0:
                key = -key
            np.testing.assert_allclose(out[r, k], key, rtol=0, atol=1e-15)
            prev = key
    unit = np.tile([[[1.0, 0, 0, 0], [0.0, 1, 0, 0]]], (2, 1, 1))
    unit.setflags(write=False)
    assert unit_aligned(unit) is unit  # nothing to change: no copy


def test_read_only_inputs_are_taken_without_copy_but_still_checked() -> None:
    t = np.array([0.0, 0.5, 1.0])
    t.setflags(write=False)
    v = np.array([[0.0, 0, 0], [1, 2, 3], [4, 5, 6]])
    v.setflags(write=False)
    track = Track("b", "translation", t, v)
    assert track.times is t and track.values is v
    w = np.array([0.0, 0.5, 0.5])
    w.setflags(write=False)
    with pytest.raises(ValueError, match=re.escape("key 2: time 0.5 s duplicates key 1's time")):
        Track("b", "translation", w, v)
    bad = np.array([[0.0, 0, 0], [np.nan, 2, 3], [4, 5, 6]])
    bad.setflags(write=False)
    with pytest.raises(ValueError, match=re.escape("key 1: value nan is not finite")):
        Track("b", "translation", t, bad)


@pytest.mark.parametrize(("times", "message"), [
    ([np.nan, 1.0], "key 0: time nan must be a finite number of seconds >= 0"),
    ([0.0, np.inf], "key 1: time inf must be a finite number"),
    ([0.0, np.nan, 2.0], "key 1: time nan must be a finite number"),
    ([-1.0, 0.0], "key 0: time -1.0 must be a finite number of seconds >= 0"),
    ([0.0, 2.0, 1.0], "key 2: time 1.0 s comes before key 1's time 2.0 s"),
])
def test_track_still_refuses_bad_times(times, message) -> None:
    with pytest.raises(ValueError, match=message):
        Track("b", "x", times, np.zeros(len(times)))
    with pytest.raises(ValueError, match=message):
        checked_times(times, "bone 'b' channel 'x'")


def test_plain_curves_still_need_their_extras() -> None:
    with pytest.raises(ValueError, match=re.escape("bezier segment needs control points")):
        Track("b", "x", [0, 1], [0, 1], "bezier")
    with pytest.raises(ValueError, match=re.escape("hermite segment needs in_tangents")):
        Track("b", "x", [0, 1], [0, 1], "hermite")
    smooth = Track("b", "x", [0, 1, 3], [0, 1, 0], "smooth")
    # Catmull-Rom: (v[k+1] - v[k-1]) / (t[k+1] - t[k-1]), one-sided at the ends.
    np.testing.assert_allclose(smooth.out_tangents[:, 0], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(smooth.in_tangents[:, 0], [0.0, 0.0, -0.5])


@pytest.mark.parametrize(("names", "message"), [
    (["a", "a"], "bone 1: duplicate name 'a'"),
    (["a", "b c"], "bone 1: name 'b c' must be non-empty without white space"),
    (["", "b"], "bone 0: name '' must be non-empty"),
    (["a", "b\u2003"], "bone 1: name"),
])
def test_skeleton_still_refuses_bad_names(names, message) -> None:
    with pytest.raises(ValueError, match=message):
        Skeleton(names, [-1, 0])


def test_skeleton_still_refuses_bad_given_fields() -> None:
    with pytest.raises(ValueError, match=re.escape("bone 'b': rest_translation is not finite")):
        Skeleton(["a", "b"], [-1, 0], rest_translation=[[0, 0], [np.nan, 0]])
    with pytest.raises(ValueError,
                       match=re.escape("bone 'a': rest rotation is not a unit quaternion")):
        Skeleton(["a"], [-1], dim=3, rest_rotation=[[2.0, 0, 0, 0]])
    with pytest.raises(ValueError, match=re.escape("limit_swing must be within 0..pi")):
        Skeleton(["a"], [-1], dim=3, limit_swing=[4.0])
    with pytest.raises(ValueError, match=re.escape("angle limits need min <= max")):
        Skeleton(["a"], [-1], min_angle=[1.0], max_angle=[0.0])


def test_skin_still_refuses_bad_influences() -> None:
    ib = np.tile(np.eye(4), (2, 1, 1))
    p = np.zeros((2, 3))
    with pytest.raises(ValueError, match=re.escape("vertex 1: its weights are all zero")):
        Skin(p, [[0], [1]], [[1.0], [0.0]], ib)
    with pytest.raises(ValueError,
                       match=re.escape("vertex 0: weight 0.5 of influence 1 is on a padding")):
        Skin(p, [[0, -1], [1, -1]], [[1.0, 0.5], [1.0, 0.0]], ib)
    with pytest.raises(ValueError,
                       match=re.escape("vertex 1: weight -1.0 of influence 0 is negative")):
        Skin(p, [[0], [1]], [[1.0], [-1.0]], ib)
    bad = ib.copy()
    bad[1, 3, 0] = 1.0
    with pytest.raises(ValueError, match=re.escape("bone 1: inverse bind matrix has last row")):
        Skin(p, [[0], [1]], [[1.0], [1.0]], bad)


# ------------------------------------------------------------------------------ from_matrix
def _against_scipy(rot: Rotation) -> None:
    q = quaternion.from_matrix(rot.as_matrix())
    ref = rot.as_quat()[:, [3, 0, 1, 2]]  # scipy: x, y, z, w
    err = np.minimum(np.abs(q - ref).max(axis=1), np.abs(q + ref).max(axis=1))
    assert err.max() <= 1e-12
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)


def test_from_matrix_agrees_with_scipy_on_random_rotations() -> None:
    _against_scipy(Rotation.random(5000, random_state=11))


def test_from_matrix_agrees_with_scipy_near_half_turns() -> None:
    rng = np.random.default_rng(3)
    axes = rng.normal(size=(600, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.pi - np.concatenate([[0.0], np.logspace(-14, -1, 599)])
    _against_scipy(Rotation.from_rotvec(axes * angles[:, None]))
    # Exact half turns about the frame axes, and tiny turns.
    _against_scipy(Rotation.from_rotvec(np.pi * np.eye(3)))
    _against_scipy(Rotation.from_rotvec(axes * 1e-9))


def test_from_matrix_keeps_batch_shapes() -> None:
    m = Rotation.random(6, random_state=2).as_matrix().reshape(2, 3, 3, 3)
    assert quaternion.from_matrix(m).shape == (2, 3, 4)
    assert quaternion.from_matrix(np.eye(3)).tolist() == [1.0, 0.0, 0.0, 0.0]
