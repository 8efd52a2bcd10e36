"""The native bones JSON format: lossless round trips, every curve, versions, bad input."""

from __future__ import annotations

import contextlib
import json
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.anim import Clip, Track
from bones.io.native import document as native
from bones.skeleton import skeleton as skeleton_module
from growth import profiled_calls

from conftest import data_file

REAL = [("gltf", "Fox.glb"), ("gltf", "InterpolationTest.glb"), ("gltf", "SimpleSkin.gltf"),
        ("gltf", "CesiumMan.glb"), ("bvh", "test_mocapbank.bvh"), ("gpwiki", "humanSkel.txt")]


def _two_d_asset():
    b = bones.SkeletonBuilder(dim=2)
    b.add_bone("Root", translation=[1.0, 2.0], rotation=0.3, length=2.0, flags=3)
    b.add_bone("Arm", "Root", translation=[0.5, 0.0], rotation=-0.2, length=1.5,
               min_angle=-1.0, max_angle=0.75)
    skel = b.build()
    t = [0.0, 0.5, 1.0, 2.0]
    tracks = [
        Track("Arm", "angle", t, [0.0, 1.0, -0.5, 3.0],
              ["bezier", "sine_in_out", "expo_in"], bezier=[[0.1, 0.2, 0.3, 1.2]] * 3,
              shortest=True),
        Track("Root", "translation", t, np.arange(8.0).reshape(4, 2), ["step", "smooth",
                                                                         "expo_out"]),
        Track("Root", "length", t[:2], [2.0, 3.0], "sine_out"),
        Track("Arm", "scale", t, np.ones((4, 2)) + 0.1, ["hermite", "linear", "sine_in"],
              in_tangents=np.full((4, 2), 0.5), out_tangents=np.full((4, 2), -0.25)),
    ]
    clip = Clip("wave", skel, tracks, duration=2.5, events=[(0.5, "hit", {"power": 2})],
                wrap="loop")
    skin = bones.Skin(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
                      [[0, 1], [1, -1], [0, -1]], [[0.5, 0.5], [1.0, 0.0], [1.0, 0.0]],
                      np.linalg.inv(bones.fk(skel, skel.rest_pose())),
                      triangles=[[0, 1, 2]], uv=[[0, 0], [1, 0], [0, 1]],
                      colors=[[1, 0, 0, 1]] * 3,
                      texture=np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4),
                      name="patch")
    return bones.Asset(skel, {"wave": clip}, [skin])


def _assert_same(a, b):
    assert b.skeleton == a.skeleton
    assert list(b.clips) == list(a.clips)
    for name, ca in a.clips.items():
        cb = b.clips[name]
        assert (cb.duration, cb.wrap, cb.events) == (ca.duration, ca.wrap, ca.events)
        for ta, tb in zip(ca.tracks, cb.tracks, strict=True):
            assert (tb.channel, tb.interpolation, tb.shortest, tb.rotation) == (
                ta.channel, ta.interpolation, ta.shortest, ta.rotation)
            for f in ("times", "values", "bezier", "in_tangents", "out_tangents"):
                np.testing.assert_array_equal(getattr(tb, f), getattr(ta, f))
        t = np.linspace(0, ca.duration, 17)
        pa, pb = ca.sample(t), cb.sample(t)
        for f in ("translation", "rotation", "scale", "length"):
            np.testing.assert_array_equal(getattr(pb, f), getattr(pa, f))
    assert len(b.skins) == len(a.skins)
    for sa, sb in zip(a.skins, b.skins, strict=True):
        assert sb.name == sa.name
        for f in native._SKIN_ARRAYS:
            va, vb = getattr(sa, f), getattr(sb, f)
            assert (va is None) == (vb is None)
            if va is not None:
                assert vb.dtype == va.dtype
                np.testing.assert_array_equal(vb, va)


def test_2d_asset_with_every_interpolation_round_trips_bit_for_bit(tmp_path):
    a = _two_d_asset()
    p = tmp_path / "a.json"
    assert bones.save(a, p) == []
    b = bones.load(p)
    assert b.format == "native"
    _assert_same(a, b)
    assert np.isinf(b.skeleton.min_angle[0]) and b.skeleton.max_angle[1] == 0.75


def _flipped_hermite_rotation(interpolation) -> Track:
    """A rotation track whose key 2 points away from key 1, so the short way flips it."""
    q = np.array([[1, 0, 0, 0], [0.8, 0.6, 0, 0], [-0.6, -0.8, 0, 0], [-0.6, -0.8, 0, 0]])
    t_in = np.array([[0, 0, 0, 0], [0, 0.1, 0, 0], [0.2, 0.1, 0, 0], [0, 0, 0, 0.0]])
    return Track("a", "rotation", [0, 1, 2, 3], q, interpolation, in_tangents=t_in,
                 out_tangents=-t_in)


@pytest.mark.parametrize(("interpolation", "suffix"), [
    (["hermite", "linear", "hermite"], ".json"),
    (["hermite", "smooth", "hermite"], ".json"),
    ("hermite", ".glb"),  # glTF keeps one curve per track: CUBICSPLINE
])
def test_quaternion_tangents_of_flipped_keys_round_trip(interpolation, suffix, tmp_path):
    track = _flipped_hermite_rotation(interpolation)
    rebuilt = Track("a", "rotation", track.times, track.values, track.interpolation,
                    in_tangents=track.in_tangents, out_tangents=track.out_tangents)
    np.testing.assert_array_equal(rebuilt.in_tangents, track.in_tangents)
    skeleton = bones.Skeleton(["a"], [-1], dim=3)
    a = bones.Asset(skeleton, {"c": Clip("c", skeleton, [track])})
    assert bones.save(a, tmp_path / f"q{suffix}") == []
    back = bones.load(tmp_path / f"q{suffix}").clips["c"]
    times = np.linspace(0, 3, 31)
    for clip in (back, Clip("c", skeleton, [rebuilt])):
        np.testing.assert_allclose(np.abs(np.sum(clip.sample(times).rotation
                                                 * a.clips["c"].sample(times).rotation, -1)),
                                   1.0, atol=1e-6)


@pytest.mark.parametrize(("folder", "name"), REAL)
def test_real_files_round_trip(folder, name, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        a = bones.load(data_file(folder, name))
    p = tmp_path / "x.json"
    assert bones.save(a, p) == []
    b = bones.load(p)
    _assert_same(a, b)
    p2 = tmp_path / "y.json"
    bones.save(b, p2)
    assert p2.read_text() == p.read_text()


def test_every_skeleton_array_field_is_stored(tmp_path):
    a = _two_d_asset()
    doc, _ = native.document(a)
    assert set(doc["skeleton"]["arrays"]) == set(skeleton_module._ARRAY_FIELDS)


def test_a_field_added_to_the_skeleton_survives(tmp_path, monkeypatch):
    """A new Skeleton array field is stored through _ARRAY_FIELDS, with no format change."""
    a = _two_d_asset()
    doc, _ = native.document(a)
    monkeypatch.setattr(skeleton_module, "_ARRAY_FIELDS",
                        (*skeleton_module._ARRAY_FIELDS, "rest_scale_copy"))
    monkeypatch.setattr(bones.Skeleton, "rest_scale_copy", property(lambda s: s.rest_scale),
                        raising=False)
    doc2, _ = native.document(a)
    assert doc2["skeleton"]["arrays"]["rest_scale_copy"] == doc["skeleton"]["arrays"][
        "rest_scale"]


def test_a_newer_version_is_refused_clearly(tmp_path):
    p = tmp_path / "new.json"
    bones.save(_two_d_asset(), p)
    doc = json.loads(p.read_text())
    doc["version"] = native.VERSION + 1
    p.write_text(json.dumps(doc))
    with pytest.raises(bones.FormatError, match=r"newer bones.*version 3.*up to 2"):
        bones.load(p)


def test_version_1_is_migrated(tmp_path):
    v1 = {"format": "bones", "version": 1,
          "skeleton": {"dim": 2, "names": ["a", "b"], "parents": [-1, 0],
                       "rest_translation": [[0, 0], [1, 0]], "rest_rotation": [0, 0.5],
                       "rest_scale": [[1, 1], [1, 1]], "rest_length": [1, 2],
                       "flags": [0, 0], "min_angle": [None, -1], "max_angle": [None, 1]},
          "clips": [{"name": "c", "duration": 1.0, "tracks": [
              {"bone": "b", "channel": "angle", "times": [0, 1], "values": [[0], [1]],
               "interpolation": ["linear"]}]}],
          "skins": []}
    p = tmp_path / "old.json"
    p.write_text(json.dumps(v1))
    a = bones.load(p)
    assert a.skeleton.names == ("a", "b")
    assert a.skeleton.min_angle[0] == -np.inf and a.skeleton.max_angle[1] == 1.0
    assert a.clips["c"].sample(0.5).rotation[1] == pytest.approx(0.5)


@pytest.mark.parametrize(("mutate", "match"), [
    (lambda d: d.update(format="other"), "not a bones file"),
    (lambda d: d.update(version="2"), "version must be an integer"),
    (lambda d: d["skeleton"].pop("names"), "skeleton: missing 'names'"),
    (lambda d: d["skeleton"]["arrays"].update(extra={"dtype": "float64", "shape": [2],
                                                     "data": [1, 2]}), "unknown skeleton"),
    (lambda d: d["skeleton"]["arrays"]["rest_length"].update(shape=[5]),
     "skeleton.arrays.rest_length: data must be 5"),
    (lambda d: d["skeleton"]["arrays"]["parents"].update(data=[0, 0]), "parent"),
    (lambda d: d["clips"][0]["tracks"][0].update(bone="nobody"), r"clips\[0\].*nobody"),
    (lambda d: d["clips"][0]["tracks"][0]["times"].update(data=[0, 2, 1, 3]),
     r"clips\[0\]\.tracks\[0\].*time"),
    (lambda d: d["skins"][0]["weights"].update(base64="AAAA"), r"skins\[0\]\.weights.*bytes"),
    (lambda d: d["skins"][0].pop("inverse_bind"), "missing 'inverse_bind'"),
    (lambda d: d["skins"][0]["weights"].update(shape=[2 ** 32, 2 ** 32]),
     r"skins\[0\]\.weights: data must be 18446744073709551616 numbers"),
    (lambda d: d["skeleton"]["arrays"]["rest_length"].update(shape=[2 ** 70]),
     "skeleton.arrays.rest_length: data must be"),
    (lambda d: d["skeleton"]["arrays"]["flags"].update(data=[300, 0]),
     "skeleton.arrays.flags: data holds a value out of the range of uint8"),
    (lambda d: d["skeleton"]["arrays"]["parents"].update(data=[-1, 0.5]),
     "skeleton.arrays.parents: data must be 2 integers"),
    (lambda d: d["skeleton"]["arrays"]["parents"].update(dtype=["int64"]),
     "skeleton.arrays.parents: expected an array object with dtype"),
    (lambda d: d.update(clips=5), "'clips' must be a list"),
    (lambda d: d.update(skins={"a": 1}), "'skins' must be a list"),
    (lambda d: d["clips"][0].update(events=3), r"clips\[0\]: 'events' must be a list"),
    (lambda d: d.update(version=1, clips=5, skins=[]), "skeleton"),
    (lambda d: d["skeleton"]["arrays"]["rest_length"].update(shape=[0, 1e20]),
     r"skeleton.arrays.rest_length: shape must be a list of at most 8 sizes, got \[0, 1e\+20\]"),
    (lambda d: d["skeleton"]["arrays"]["rest_length"].update(shape=[0] * 40, data=[]),
     "skeleton.arrays.rest_length: shape must be a list of at most 8"),
    (lambda d: d["skeleton"]["arrays"]["rest_length"].update(shape=[2 ** 40], base64="AAAA"),
     r"shape \[1099511627776\] needs 8796093022208 bytes, the data has 3"),
    (lambda d: d["skeleton"]["arrays"]["rest_length"].update(base64=["AAAA"]),
     "skeleton.arrays.rest_length: base64 must be a string"),
    (lambda d: d["skeleton"]["arrays"]["parents"].update(dtype="float64", data=[-1, 0.0]),
     r"skeleton.arrays.parents: expected integers \(int64\), got float64"),
    (lambda d: d["skeleton"]["arrays"]["flags"].update(dtype="int64", data=[259, 0]),
     r"skeleton.arrays.flags: data holds a value out of the range of uint8 \(259\)"),
    (lambda d: d["skeleton"]["arrays"]["parents"].update(data=[-1, 2 ** 64]),
     "skeleton.arrays.parents: data holds a value out of the range of int64"),
    (lambda d: d["skeleton"]["arrays"]["rest_length"].update(data=[1, 10 ** 400]),
     "skeleton.arrays.rest_length: data holds a value out of the range of float64"),
    (lambda d: d["skeleton"].update(names=["Root", 7]),
     r"skeleton.names\[1\]: expected a string, got 7"),
    (lambda d: d["clips"][0]["tracks"][0].update(interpolation=[1, 2, 3]),
     r"clips\[0\].tracks\[0\].interpolation\[0\]: expected a string"),
    (lambda d: d["clips"][0]["tracks"][0].update(shortest="yes"),
     r"clips\[0\].tracks\[0\]: 'shortest' has the wrong type \(str\)"),
    (lambda d: d["clips"][0]["tracks"][0].update(rotation=["nlerp"]),
     r"clips\[0\].tracks\[0\]: 'rotation' has the wrong type \(list\)"),
    (lambda d: d["clips"][0]["tracks"].append(None), r"clips\[0\].tracks\[4\]: expected a track"),
    (lambda d: d["clips"][0].update(wrap=["loop"]), r"clips\[0\]: 'wrap' has the wrong type"),
    (lambda d: d["clips"][0].update(duration=1e400),
     r"clips\[0\]: 'duration' must be a finite number"),
    (lambda d: d["clips"][0]["events"][0].update(time=None), r"clips\[0\].events\[0\]: "),
    (lambda d: d["skins"][0].update(name=["patch"]), r"skins\[0\]: 'name' has the wrong type"),
    (lambda d: d["skins"][0]["texture"].update(data=[256] * 24),
     r"skins\[0\].texture: data holds a value out of the range of uint8 \(256\)"),
])
def test_bad_input_names_the_place(tmp_path, mutate, match):
    p = tmp_path / "bad.json"
    bones.save(_two_d_asset(), p)
    doc = json.loads(p.read_text())
    mutate(doc)
    p.write_text(json.dumps(doc))
    with pytest.raises(bones.FormatError, match=match) as e:
        bones.load(p)
    assert e.value.path == str(p)


def test_not_json(tmp_path):
    p = tmp_path / "x.json"
    p.write_text('{"format": "bones", "version": 2, ')
    with pytest.raises(bones.FormatError, match="not bones JSON"):
        bones.load(p)


@pytest.fixture(scope="module")
def good_text(tmp_path_factory):
    p = tmp_path_factory.mktemp("n") / "a.json"
    bones.save(_two_d_asset(), p)
    return p.read_text()


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow,
                                                  HealthCheck.function_scoped_fixture])
@given(st.data())
def test_fuzz_mutations(good_text, tmp_path, data):
    text = list(good_text)
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(text) - 1))
        text[i] = data.draw(st.sampled_from(list('0123456789-.,:{}[]"eanu ')))
    p = tmp_path / "f.json"
    p.write_text("".join(text))
    with contextlib.suppress(bones.FormatError):
        bones.load(p)


@pytest.mark.parametrize("value", [object(), float("nan"), {"power": float("inf")}])
def test_an_event_value_json_cannot_hold_is_refused_naming_it(value, tmp_path):
    asset = _two_d_asset()
    clip = asset.clips["wave"]
    asset.clips["wave"] = Clip("wave", clip.skeleton, clip.tracks, duration=clip.duration,
                               events=[(0.5, "hit", value)])
    with pytest.raises(ValueError, match="clip 'wave' event 'hit': its value cannot be stored"):
        bones.save(asset, tmp_path / "e.json")
    assert not (tmp_path / "e.json").exists()


V1_FLAGS = ('{"format": "bones", "version": 1, "skeleton": {"dim": 2, "names": ["a"], '
            '"parents": [-1], "flags": [%s]}}')


@pytest.mark.parametrize(("text", "match"), [
    (V1_FLAGS % "300", "skeleton.arrays.flags: data holds a value out of the range of uint8"),
    (V1_FLAGS % "1.5", "skeleton.arrays.flags: data must be 1 integers"),
    (V1_FLAGS % "[0, [1]]", "skeleton.flags: expected a list of numbers"),
    (V1_FLAGS.replace('"parents": [-1]', '"parents": [[[-1], [0, 1]]]') % "0",
     "skeleton.parents: expected a list of numbers"),
    (V1_FLAGS.replace('"parents": [-1]', '"parents": %s' % ("[" * 100 + "]" * 100)) % "0",
     "skeleton.parents: expected a list of numbers"),
    (V1_FLAGS.replace("[-1]", "[1" + "0" * 30 + "]") % "0",
     "skeleton.arrays.parents: data holds a value out of the range of int64"),
])
def test_version_1_bad_input_names_the_place(tmp_path, text, match):
    p = tmp_path / "v1.json"
    p.write_text(text)
    with pytest.raises(bones.FormatError, match=match):
        bones.load(p)


@pytest.mark.parametrize(("text", "match", "line"), [
    ('{"format": "bones", "version": 2, "n": ' + "9" * 5000 + "}", "number of 5000 digits", 1),
    ('{"format": "bones",\n"bones": 1, "x": ' + "[" * 100_000 + "]" * 100_000 + "}",
     "nested deeper than 200", None),
])
def test_long_numbers_and_deep_json_are_format_errors(tmp_path, text, match, line):
    p = tmp_path / "x.json"
    p.write_text(text)
    with pytest.raises(bones.FormatError, match=match) as e:
        bones.load(p)
    assert e.value.line == line and len(str(e.value)) < 300


def test_a_utf8_byte_order_mark_is_skipped(tmp_path):
    p = tmp_path / "bom.json"
    bones.save(_two_d_asset(), p)
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    _assert_same(_two_d_asset(), bones.load(p))


def test_a_100000_level_chain_loads_and_saves_in_linear_time(tmp_path):
    """Counted, not timed: the work that could grow with depth (the Python-level loops over
    bones in loading and saving) is measured by the calls profiled at two sizes."""
    def calls(n):
        skel = bones.Skeleton([f"b{i}" for i in range(n)], np.arange(n) - 1, dim=2,
                              rest_length=np.ones(n))
        path = tmp_path / f"chain{n}.json"
        loaded = []

        def round_trip():
            bones.save(bones.Asset(skel), path)
            loaded.append(bones.load(path))

        count = profiled_calls(round_trip)
        assert loaded[0].skeleton == skel
        return count

    small, large = calls(10_000), calls(100_000)
    assert large < 12 * small  # linear: about 10x; quadratic would be about 100x
