"""Materials in the native format: every field kept through glTF -> native -> glTF, images
shared by several textures stored once, bad values named by their JSON place, and a fuzz of
the material object where only FormatError escapes."""

from __future__ import annotations

import json

import numpy as np
import pygltflib
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.skin import Material, TextureRef
from material_support import QUAD, QUAD_TRIANGLES, png, write_gltf

from conftest import data_file

RGBA = np.zeros((2, 3, 4), np.uint8)
RGBA[:, :2] = (255, 0, 0, 255)
RGBA[:, 2:] = (0, 0, 255, 128)
GLOW = np.full((1, 2, 4), 200, np.uint8)
UV = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)

RICH = {"name": "painted",
        "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.5, 0.25, 0.75],
                                 "metallicFactor": 0.3, "roughnessFactor": 0.6,
                                 "baseColorTexture": {"index": 0, "extensions": {
                                     "KHR_texture_transform": {"offset": [0.5, 0.25],
                                                               "rotation": 0.5,
                                                               "scale": [2.0, 3.0]}}}},
        "emissiveFactor": [0.1, 0.2, 0.3],
        "emissiveTexture": {"index": 1, "extensions": {
            "KHR_texture_transform": {"offset": [-0.125, 0.0], "rotation": -1.25,
                                      "scale": [0.5, 4.0]}}},
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}},
        "alphaMode": "MASK", "alphaCutoff": 0.4, "doubleSided": True}
FIELDS = ("base_color", "metallic", "roughness", "emissive", "emissive_strength",
          "alpha_mode", "alpha_cutoff", "double_sided", "name")


def rich_file(tmp_path):
    prim = {"POSITION": QUAD, "TEXCOORD_0": UV, "indices": QUAD_TRIANGLES, "material": 0}
    return write_gltf(tmp_path / "rich.gltf", [prim], [RICH], images=[png(RGBA), png(GLOW)],
                      extensions=("KHR_texture_transform", "KHR_materials_emissive_strength"))


def assert_same_material(a, b):
    for f in FIELDS:
        assert getattr(b, f) == getattr(a, f), f
    for f in ("base_color_texture", "emissive_texture"):
        ta, tb = getattr(a, f), getattr(b, f)
        assert (ta is None) == (tb is None), f
        if ta is not None:
            np.testing.assert_array_equal(tb.image, ta.image)
            assert (tb.texcoord, tb.offset, tb.rotation, tb.scale) == (
                ta.texcoord, ta.offset, ta.rotation, ta.scale), f


def test_every_material_field_survives_gltf_native_gltf(tmp_path):
    first = bones.load(rich_file(tmp_path))
    m = first.skins[0].material
    # the file's own values, read independently of bones
    assert m.base_color == (0.9, 0.5, 0.25, 0.75) and m.emissive_strength == 4.0
    assert m.emissive_texture.rotation == -1.25 and m.emissive_texture.scale == (0.5, 4.0)
    np.testing.assert_array_equal(m.emissive_texture.image, GLOW)
    bones.save(first, tmp_path / "rich.json")
    mid = bones.load(tmp_path / "rich.json")
    assert_same_material(m, mid.skins[0].material)
    bones.save(mid, tmp_path / "again.glb")
    assert_same_material(m, bones.load(tmp_path / "again.glb").skins[0].material)
    raw = pygltflib.GLTF2().load(str(tmp_path / "again.glb")).materials[0]
    assert raw.alphaMode == "MASK" and raw.alphaCutoff == pytest.approx(0.4)
    assert raw.extensions["KHR_materials_emissive_strength"]["emissiveStrength"] == 4.0


@pytest.mark.parametrize("name", ["RiggedSimple.glb", "RiggedFigure.glb"])
def test_khronos_samples_keep_their_materials(tmp_path, name):
    path = data_file("gltf", name)
    first = bones.load(path)
    raw = pygltflib.GLTF2().load(str(path)).materials
    assert all(s.material is not None for s in first.skins)
    bones.save(first, tmp_path / "x.json")
    mid = bones.load(tmp_path / "x.json")
    bones.save(mid, tmp_path / "x.glb")
    last = bones.load(tmp_path / "x.glb")
    for a, b, c in zip(first.skins, mid.skins, last.skins, strict=True):
        assert_same_material(a.material, b.material)
        assert_same_material(a.material, c.material)
    factors = {tuple(np.float64(x) for x in m.pbrMetallicRoughness.baseColorFactor)
               for m in raw}
    assert {s.material.base_color for s in mid.skins} <= factors


def _shared_asset():
    asset = bones.load(data_file("gltf", "RiggedSimple.glb"))
    tex = TextureRef(RGBA, offset=(0.25, 0.5))
    mat = Material(base_color_texture=tex,
                         emissive_texture=TextureRef(tex.image, texcoord=2))
    skins = [asset.skins[0].replace(material=mat), asset.skins[0].replace(name="twin",
                                                                          material=mat)]
    return bones.Asset(asset.skeleton, asset.clips, skins)


def test_an_image_several_textures_sample_is_stored_once(tmp_path):
    bones.save(_shared_asset(), tmp_path / "shared.json")
    doc = json.loads((tmp_path / "shared.json").read_text())
    assert len(doc["images"]) == 1
    refs = [s["material"][f]["image"] for s in doc["skins"]
            for f in ("base_color_texture", "emissive_texture")]
    assert refs == [0, 0, 0, 0]
    back = bones.load(tmp_path / "shared.json")
    a, b = (s.material for s in back.skins)
    np.testing.assert_array_equal(a.base_color_texture.image, RGBA)
    assert a.emissive_texture.image is a.base_color_texture.image is b.emissive_texture.image
    assert a.emissive_texture.texcoord == 2 and a.base_color_texture.offset == (0.25, 0.5)


def test_a_file_without_materials_has_no_images_key(tmp_path):
    asset = _shared_asset()
    plain = bones.Asset(asset.skeleton, asset.clips,
                        [s.replace(material=None) for s in asset.skins])
    bones.save(plain, tmp_path / "plain.json")
    doc = json.loads((tmp_path / "plain.json").read_text())
    assert "images" not in doc and all("material" not in s for s in doc["skins"])
    assert all(s.material is None for s in bones.load(tmp_path / "plain.json").skins)


def _document(tmp_path):
    bones.save(_shared_asset(), tmp_path / "good.json")
    return json.loads((tmp_path / "good.json").read_text())


@pytest.mark.parametrize("change, place", [
    (lambda m, d: m.update(alpha_mode="SHINY"), r"skins\[0\]\.material\.alpha_mode"),
    (lambda m, d: m.update(metallic=1.5), r"skins\[0\]\.material\.metallic"),
    (lambda m, d: m.update(base_color=[1, 1, 1]), r"skins\[0\]\.material\.base_color"),
    (lambda m, d: m.update(base_color=[1, "1", 1, 1]), r"skins\[0\]\.material\.base_color"),
    (lambda m, d: m.update(emissive_strength=-1), r"skins\[0\]\.material\.emissive_strength"),
    (lambda m, d: m.update(double_sided=1), r"skins\[0\]\.material\.double_sided"),
    (lambda m, d: m.update(name=3), r"skins\[0\]\.material\.name"),
    (lambda m, d: m["base_color_texture"].update(image=5),
     r"skins\[0\]\.material\.base_color_texture\.image"),
    (lambda m, d: m["base_color_texture"].update(image="0"),
     r"skins\[0\]\.material\.base_color_texture"),
    (lambda m, d: m["emissive_texture"].update(texcoord=-1),
     r"skins\[0\]\.material\.emissive_texture\.texcoord"),
    (lambda m, d: m["emissive_texture"].update(scale=[1.0]),
     r"skins\[0\]\.material\.emissive_texture\.scale"),
    (lambda m, d: m["emissive_texture"].update(rotation=True),
     r"skins\[0\]\.material\.emissive_texture\.rotation"),
    (lambda m, d: m.update(emissive_texture=[]), r"skins\[0\]\.material\.emissive_texture"),
    (lambda m, d: d["images"][0].update(shape=[2, 3, 3], data=[0] * 18), r"images\[0\]"),
    (lambda m, d: d["images"][0].update(dtype="float64"), r"images\[0\]"),
    (lambda m, d: d.update(images={}), r"images"),
])
def test_bad_values_are_named_by_their_place(tmp_path, change, place):
    doc = _document(tmp_path)
    change(doc["skins"][0]["material"], doc)
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(bones.FormatError, match=place):
        bones.load(tmp_path / "bad.json")


JSON = st.recursive(st.none() | st.booleans() | st.integers(-10, 10) | st.floats(-2, 2)
                    | st.text(max_size=4),
                    lambda inner: st.lists(inner, max_size=5)
                    | st.dictionaries(st.text(max_size=6), inner, max_size=4), max_leaves=12)
KEYS = st.sampled_from([*FIELDS, "base_color_texture", "emissive_texture", "image",
                        "texcoord", "offset", "rotation", "scale"])


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(st.tuples(st.booleans(), KEYS, JSON), max_size=6))
def test_fuzzed_materials_load_or_raise_format_error(tmp_path, edits):
    doc = _document(tmp_path)
    mat = doc["skins"][0]["material"]
    for in_texture, key, value in edits:
        target = mat.get("emissive_texture") if in_texture else mat
        (target if isinstance(target, dict) else mat)[key] = value
    (tmp_path / "fuzz.json").write_text(json.dumps(doc))
    try:
        skin = bones.load(tmp_path / "fuzz.json").skins[0]
    except bones.FormatError:
        return
    assert skin.material is not None
