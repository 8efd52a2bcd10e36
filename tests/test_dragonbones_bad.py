"""Bad DragonBones input: FormatErrors naming the file, the armature and the JSON path; a
missing atlas image only warns; the reader fuzzed with Hypothesis."""

from __future__ import annotations

import contextlib
import copy
import json
import struct
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones

from conftest import data_file


def _doc(**armature) -> dict:
    """A small valid ske document: a root, a child with a slot showing an image, one
    animation; `armature` entries replace the armature's."""
    arm = {"name": "hero", "frameRate": 24,
           "bone": [{"name": "root"},
                    {"name": "arm", "parent": "root", "length": 10,
                     "transform": {"x": 5, "y": 2, "skX": 30, "skY": 30}}],
           "slot": [{"name": "arm", "parent": "arm"}],
           "skin": [{"slot": [{"name": "arm", "display": [{"name": "arm_img"}]}]}],
           "animation": [{"name": "wave", "duration": 10, "playTimes": 0, "bone": [
               {"name": "arm", "rotateFrame": [{"duration": 10, "tweenEasing": 0},
                                               {"duration": 0, "rotate": 45}]}]}]}
    arm.update(armature)
    return {"version": "5.5", "name": "hero", "frameRate": 24, "armature": [arm]}


def _write(folder, doc, name="hero_ske.json", atlas=True):
    path = folder / name
    path.write_text(json.dumps(doc))
    if atlas:
        (folder / "hero_tex.json").write_text(json.dumps({
            "name": "hero", "imagePath": "hero_tex.png", "width": 64, "height": 64,
            "SubTexture": [{"name": "arm_img", "x": 0, "y": 0, "width": 20, "height": 8}]}))
        (folder / "hero_tex.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(32))
    return path


def _error(path, *parts, **options):
    with pytest.raises(bones.FormatError) as info:
        bones.load(path, **options)
    text = str(info.value)
    assert str(path) in text
    for part in parts:
        assert part in text, text
    return text


def test_the_small_document_loads(tmp_path):
    asset = bones.load(_write(tmp_path, _doc()))
    assert asset.skeleton.names == ("root", "arm")
    assert asset.slots.slots[0].attachment == "arm_img"
    assert asset.atlas is not None and asset.atlas.region("arm_img").width == 20
    assert asset.clips["wave"].wrap == "loop"


@pytest.mark.parametrize("version", ["4.0", "6.0", "5.8", "five", 5.5])
def test_unknown_versions_are_refused_naming_them(tmp_path, version):
    doc = _doc()
    doc["version"] = version
    _error(_write(tmp_path, doc), "version", "4.5", "5.7")


def test_versions_inside_the_range_load(tmp_path):
    for version in ("4.5", "5.0", "5.6", "5.7"):
        doc = _doc()
        doc["version"] = version
        assert bones.load(_write(tmp_path, doc)).skeleton.names == ("root", "arm")


def test_a_parent_after_its_child(tmp_path):
    doc = _doc(bone=[{"name": "arm", "parent": "root"}, {"name": "root"}])
    _error(_write(tmp_path, doc), "armature 'hero'", "bone[0].parent", "listed after")


def test_a_missing_parent(tmp_path):
    doc = _doc(bone=[{"name": "root"}, {"name": "arm", "parent": "ghost"}])
    _error(_write(tmp_path, doc), "armature 'hero'", "bone[1].parent", "'ghost'")


def test_a_missing_atlas_region(tmp_path):
    doc = _doc(skin=[{"slot": [{"name": "arm", "display": [{"name": "nowhere"}]}]}])
    _error(_write(tmp_path, doc), "armature 'hero'", "no region 'nowhere'")


def test_weights_naming_missing_bones(tmp_path):
    mesh = {"type": "mesh", "name": "arm_img", "vertices": [0, 0, 1, 0, 0, 1],
            "uvs": [0, 0, 1, 0, 0, 1], "triangles": [0, 1, 2],
            "weights": [1, 7, 1, 1, 1, 1, 1, 1, 1], "slotPose": [1, 0, 0, 1, 0, 0],
            "bonePose": [1, 1, 0, 0, 1, 0, 0]}
    doc = _doc(skin=[{"slot": [{"name": "arm", "display": [mesh]}]}])
    _error(_write(tmp_path, doc), "armature 'hero'", "weights[1]", "bone index 7")
    mesh["bonePose"] = [9, 1, 0, 0, 1, 0, 0]
    _error(_write(tmp_path, doc), "bonePose", "names no bone")


def test_a_curve_of_the_wrong_length(tmp_path):
    doc = _doc()
    doc["armature"][0]["animation"][0]["bone"][0]["rotateFrame"][0]["curve"] = [0.2, 0, 1]
    _error(_write(tmp_path, doc), "armature 'hero'", "rotateFrame[0].curve", "4 + 6n")


def test_frames_whose_durations_do_not_add_up(tmp_path):
    doc = _doc()
    doc["armature"][0]["animation"][0]["bone"][0]["rotateFrame"][0]["duration"] = 14
    _error(_write(tmp_path, doc), "armature 'hero'", "animation[0].bone[0].rotateFrame",
           "add up to 14")


@pytest.mark.parametrize(("where", "value", "expect"), [
    ("x", "left", "transform.x"), ("skX", [1], "transform.skX"), ("scY", 1e400, "scY")])
def test_values_of_the_wrong_type(tmp_path, where, value, expect):
    doc = _doc()
    doc["armature"][0]["bone"][1]["transform"][where] = value
    text = json.dumps(doc).replace("Infinity", "1e400")
    path = tmp_path / "hero_ske.json"
    _write(tmp_path, doc)
    path.write_text(text)
    _error(path, "armature 'hero'", expect)


def test_a_missing_png_warns_and_keeps_the_page_and_regions(tmp_path):
    path = _write(tmp_path, _doc())
    (tmp_path / "hero_tex.png").unlink()
    with pytest.warns(bones.FormatWarning, match="missing"):
        asset = bones.load(path)
    page = asset.atlas.pages[0]
    assert (page.image_path, page.width, page.height) == ("hero_tex.png", 64, 64)
    region = asset.atlas.region("arm_img")
    assert (region.page, region.width, region.height) == (page, 20, 8)
    attachment = asset.slots.attachment(0, "arm_img")
    assert (attachment.width, attachment.height) == (20, 8)
    _error(path, "missing", strict=True)


def test_a_missing_png_without_a_page_size_takes_the_regions_extent(tmp_path):
    path = _write(tmp_path, _doc())
    (tmp_path / "hero_tex.png").unlink()
    tex = json.loads((tmp_path / "hero_tex.json").read_text())
    del tex["width"], tex["height"]
    tex["SubTexture"].append({"name": "leg", "x": 30, "y": 10, "width": 6, "height": 40})
    (tmp_path / "hero_tex.json").write_text(json.dumps(tex))
    with pytest.warns(bones.FormatWarning, match="missing"):
        page = bones.load(path).atlas.pages[0]
    assert (page.width, page.height) == (36, 50)


def test_choosing_an_armature(tmp_path):
    doc = _doc()
    other = copy.deepcopy(doc["armature"][0])
    other["name"] = "sidekick"
    other["bone"] = [{"name": "hip"}]
    other["slot"], other["skin"], other["animation"] = [], [], []
    doc["armature"].append(other)
    path = _write(tmp_path, doc)
    first = bones.load(path)
    assert first.extras["dragonbones"]["armatures"] == ["sidekick"]
    chosen = bones.load(path, armature="sidekick")
    assert chosen.skeleton.names == ("hip",)
    _error(path, "no armature named 'ghost'", armature="ghost")


def test_global_transforms_are_refused(tmp_path):
    doc = _doc()
    doc["isGlobal"] = 1
    _error(_write(tmp_path, doc), "isGlobal")


def test_a_truncated_dbbin(tmp_path):
    data = data_file("dragonbones", "mecha_1406_ske.dbbin").read_bytes()
    for cut in (6, 100, 7476, len(data) - 10):
        path = tmp_path / "cut_ske.dbbin"
        path.write_bytes(data[:cut])
        with pytest.raises(bones.FormatError):
            bones.load(path)
    bad = bytearray(data)
    struct.pack_into("<I", bad, 8, 10**9)
    path.write_bytes(bytes(bad))
    _error(path, "JSON block")


def _mutations():
    seeds = [json.dumps(_doc()).encode()]
    return st.sampled_from(seeds).flatmap(lambda s: st.tuples(
        st.just(s), st.lists(st.tuples(st.integers(0, len(s) - 1), st.binary(max_size=4)),
                             max_size=6)))


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(_mutations())
def test_fuzzed_documents_raise_only_format_errors(tmp_path_factory, case):
    seed, edits = case
    data = bytearray(seed)
    for at, chunk in edits:
        data[at:at + len(chunk)] = chunk
    folder = tmp_path_factory.mktemp("fuzz")
    path = _write(folder, _doc())
    path.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        with contextlib.suppress(bones.FormatError):
            bones.load(path, format="dragonbones")


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.recursive(st.none() | st.booleans() | st.integers(-3, 40) | st.floats(-1e3, 1e3)
                    | st.text(max_size=4),
                    lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(st.sampled_from(
                        ["name", "parent", "bone", "slot", "skin", "display", "transform",
                         "animation", "duration", "rotateFrame", "translateFrame", "curve",
                         "tweenEasing", "type", "vertices", "weights", "x", "skX", "ik",
                         "target", "chain", "displayFrame", "zOrder", "ffd", "frame"]),
                        inner, max_size=5), max_leaves=30))
def test_fuzzed_structures_raise_only_format_errors(tmp_path_factory, junk):
    """Random JSON grafted into the armature: only FormatErrors."""
    doc = _doc()
    if isinstance(junk, dict):
        doc["armature"][0].update(junk)
    else:
        doc["armature"][0]["bone"].append(junk)
    folder = tmp_path_factory.mktemp("fuzz")
    path = _write(folder, doc)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        with contextlib.suppress(bones.FormatError):
            bones.load(path)


def test_a_singular_bind_pose(tmp_path):
    mesh = {"type": "mesh", "name": "arm_img", "vertices": [0, 0, 1, 0, 0, 1],
            "uvs": [0, 0, 1, 0, 0, 1], "triangles": [0, 1, 2],
            "weights": [1, 1, 1, 1, 1, 1, 1, 1, 1], "slotPose": [1, 0, 0, 1, 0, 0],
            "bonePose": [1, 0, 0, 0, 0, 0, 0]}
    doc = _doc(skin=[{"slot": [{"name": "arm", "display": [mesh]}]}])
    _error(_write(tmp_path, doc), "armature 'hero'", "slots and skins")


def test_draw_order_keys_that_would_expand_past_the_budget(tmp_path):
    """200,000 empty draw order frames over 200 slots would be 40 million numbers from 600 kB
    of JSON: refused before anything is allocated."""
    slots = [{"name": f"s{i}", "parent": "root"} for i in range(200)]
    frames = [{"duration": 0}] * 200_000
    doc = _doc(slot=slots, skin=[], animation=[{"name": "bomb", "duration": 1,
                                                 "zOrder": {"frame": frames}}])
    _error(_write(tmp_path, doc), "armature 'hero'", "zOrder.frame", "more than bones reads")
