"""Materials: the Material data, glTF materials read (with KHR_texture_transform and
KHR_materials_emissive_strength), written back (glTF-Validator clean), bad values refused."""

from __future__ import annotations

import json

import numpy as np
import pygltflib
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.skin.material import Material, TextureRef
from material_support import QUAD, QUAD_TRIANGLES, png, write_gltf

from conftest import data_file

RGBA = np.zeros((2, 4, 4), np.uint8)
RGBA[:, :2] = (255, 0, 0, 255)
RGBA[:, 2:] = (0, 0, 255, 128)
UV0 = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
UV1 = UV0 * 0.5 + 0.25

FULL = {"name": "painted",
        "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.5, 0.25, 0.75],
                                 "metallicFactor": 0.3, "roughnessFactor": 0.6,
                                 "baseColorTexture": {"index": 0, "texCoord": 1, "extensions": {
                                     "KHR_texture_transform": {"offset": [0.5, 0.25],
                                                               "rotation": 0.5,
                                                               "scale": [2.0, 3.0]}}}},
        "emissiveFactor": [0.1, 0.2, 0.3],
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}},
        "alphaMode": "MASK", "alphaCutoff": 0.4, "doubleSided": True}


def quad_file(tmp_path, material, name="quad.gltf"):
    prim = {"POSITION": QUAD, "TEXCOORD_0": UV0, "TEXCOORD_1": UV1,
            "indices": QUAD_TRIANGLES, "material": 0}
    return write_gltf(tmp_path / name, [prim], [material], images=[png(RGBA)],
                      extensions=("KHR_texture_transform", "KHR_materials_emissive_strength"))


def test_every_field_of_a_gltf_material_is_read(tmp_path):
    skin = bones.load(quad_file(tmp_path, FULL)).skins[0]
    m = skin.material
    assert m.name == "painted"
    assert m.base_color == pytest.approx((0.9, 0.5, 0.25, 0.75))
    assert (m.metallic, m.roughness) == pytest.approx((0.3, 0.6))
    assert m.emissive == pytest.approx((0.1, 0.2, 0.3)) and m.emissive_strength == 4.0
    assert m.emission == pytest.approx((0.4, 0.8, 1.2))
    assert (m.alpha_mode, m.alpha_cutoff, m.double_sided) == ("MASK", pytest.approx(0.4), True)
    tex = m.base_color_texture
    np.testing.assert_array_equal(tex.image, RGBA)
    assert tex.texcoord == 1 and tex.offset == (0.5, 0.25) and tex.rotation == 0.5
    assert tex.scale == (2.0, 3.0)
    # the skin's uv is the set the texture samples, and its texture the same image
    np.testing.assert_allclose(skin.uv, UV1)
    np.testing.assert_array_equal(skin.texture, RGBA)


def test_textures_on_two_coordinate_sets_are_drawn_with_the_base_colours_and_said(tmp_path):
    mat = json.loads(json.dumps(FULL))
    mat["emissiveTexture"] = {"index": 0, "texCoord": 0}
    with pytest.warns(bones.FormatWarning, match="material 0: its textures sample different "
                      "texture coordinate sets .TEXCOORD_0, TEXCOORD_1.; both are drawn "
                      "with TEXCOORD_1"):
        skin = bones.load(quad_file(tmp_path, mat)).skins[0]
    np.testing.assert_allclose(skin.uv, UV1)
    assert skin.material.emissive_texture.texcoord == 0


def test_defaults_are_gltfs():
    m = Material()
    assert m.base_color == (1, 1, 1, 1) and (m.metallic, m.roughness) == (1, 1)
    assert m.alpha_mode == "OPAQUE" and m.alpha_cutoff == 0.5 and not m.double_sided
    assert m.emission == (0, 0, 0)


def test_texture_transform_is_translation_rotation_scale_as_the_extension_defines():
    # KHR_texture_transform's reference: uv' = T R S uv with
    # R = [[cos r, sin r], [-sin r, cos r]] (column vector convention).
    tex = TextureRef(RGBA, offset=(0.5, 0.0), rotation=np.pi / 2, scale=(2.0, 1.0))
    # (1, 0) -> scale (2, 0) -> rotate (2 cos, -2 sin) = (0, -2) -> translate (0.5, -2)
    np.testing.assert_allclose(tex.transform([1.0, 0.0]), [0.5, -2.0], atol=1e-12)
    np.testing.assert_allclose(tex.transform([0.0, 1.0]), [1.5, 0.0], atol=1e-12)
    assert not TextureRef(RGBA).transformed and tex.transformed


def test_a_factor_only_khronos_sample_keeps_the_colour_its_file_gives():
    path = data_file("gltf", "RiggedSimple.glb")
    raw = pygltflib.GLTF2().load(str(path)).materials[0]
    m = bones.load(path).skins[0].material
    assert m.base_color == pytest.approx(tuple(raw.pbrMetallicRoughness.baseColorFactor))
    assert m.metallic == pytest.approx(raw.pbrMetallicRoughness.metallicFactor)
    assert m.double_sided == raw.doubleSided and m.alpha_mode == raw.alphaMode


def test_a_primitive_without_material_has_none(tmp_path):
    path = write_gltf(tmp_path / "bare.gltf", [{"POSITION": QUAD, "indices": QUAD_TRIANGLES}],
                      [])
    assert bones.load(path).skins[0].material is None


def test_materials_survive_a_gltf_round_trip(tmp_path):
    skin = bones.load(quad_file(tmp_path, FULL)).skins[0]
    for suffix in (".glb", ".gltf"):
        out = tmp_path / f"again{suffix}"
        bones.save(bones.load(quad_file(tmp_path, FULL)), out)
        again = bones.load(out).skins[0]
        a, b = skin.material, again.material
        for field in ("base_color", "metallic", "roughness", "emissive", "emissive_strength",
                      "alpha_mode", "alpha_cutoff", "double_sided", "name"):
            assert getattr(b, field) == pytest.approx(getattr(a, field)), field
        t = b.base_color_texture
        np.testing.assert_array_equal(t.image, RGBA)
        assert t.texcoord == 0          # the skin's uv is written as TEXCOORD_0
        np.testing.assert_allclose(t.uv_matrix(), a.base_color_texture.uv_matrix())
        np.testing.assert_allclose(again.uv, UV1)


def test_written_materials_pass_the_gltf_validator(tmp_path):
    from test_gltf_validator import _validate

    outs = []
    for k, mat in enumerate([FULL, {"pbrMetallicRoughness": {"baseColorFactor":
                                                             [0.2, 0.4, 0.6, 0.5]},
                                    "alphaMode": "BLEND"}]):
        out = tmp_path / f"out{k}.glb"
        bones.save(bones.load(quad_file(tmp_path, mat, f"in{k}.gltf")), out)
        outs.append(out)
    reports = _validate(outs)
    for out in outs:
        report = reports[str(out)]
        assert report["errors"] == 0, report["messages"]
        codes = {m["code"] for m in report["messages"]}
        assert "UNSUPPORTED_EXTENSION" not in codes and "UNUSED_EXTENSION" not in codes, codes
    used = json.loads(pygltflib.GLTF2().load(str(outs[0])).to_json())["extensionsUsed"]
    assert set(used) >= {"KHR_texture_transform", "KHR_materials_emissive_strength"}


@pytest.mark.parametrize(("change", "match"), [
    (lambda m: m["pbrMetallicRoughness"].update(baseColorFactor=[1, 0, 0]),
     "material 0 pbrMetallicRoughness baseColorFactor must be 4 numbers"),
    (lambda m: m["pbrMetallicRoughness"].update(baseColorFactor=[2, 0, 0, 1]),
     "baseColorFactor must be 4 numbers in 0..1"),
    (lambda m: m["pbrMetallicRoughness"].update(metallicFactor="1"),
     "metallicFactor must be a number in 0..1"),
    (lambda m: m.update(alphaMode="CUTOUT"), "material 0 alphaMode must be one of"),
    (lambda m: m.update(alphaCutoff=-1), "alphaCutoff must be a number"),
    (lambda m: m.update(doubleSided=1), "doubleSided must be true or false"),
    (lambda m: m.update(emissiveFactor=[0, 0, 1e400]), "emissiveFactor must be 3 numbers"),
    (lambda m: m["extensions"]["KHR_materials_emissive_strength"].update(
        emissiveStrength=-2), "emissiveStrength must be a number"),
    (lambda m: m["pbrMetallicRoughness"]["baseColorTexture"].update(index=7),
     "texture index 7 is out of range"),
    (lambda m: m["pbrMetallicRoughness"]["baseColorTexture"].update(texCoord=-1),
     "texCoord must be a set number"),
    (lambda m: m["pbrMetallicRoughness"]["baseColorTexture"]["extensions"][
        "KHR_texture_transform"].update(scale=["2", 1]), "scale must be 2 numbers"),
    (lambda m: m.update(pbrMetallicRoughness=[]), "pbrMetallicRoughness must be an object"),
])
def test_bad_material_values_are_refused_naming_the_material(tmp_path, change, match):
    mat = json.loads(json.dumps(FULL))
    change(mat)
    with pytest.raises(bones.FormatError, match=match):
        bones.load(quad_file(tmp_path, mat))


_JSON = st.recursive(st.none() | st.booleans() | st.integers(-3, 3) | st.floats(-2, 2)
                     | st.text(max_size=3), lambda c: st.lists(c, max_size=4)
                     | st.dictionaries(st.sampled_from(["index", "texCoord", "scale"]), c,
                                       max_size=3), max_leaves=8)
_FIELDS = ["baseColorFactor", "metallicFactor", "roughnessFactor", "baseColorTexture"]


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pbr=st.dictionaries(st.sampled_from(_FIELDS), _JSON, max_size=4),
       top=st.dictionaries(st.sampled_from(["alphaMode", "alphaCutoff", "doubleSided",
                                            "emissiveFactor", "emissiveTexture",
                                            "extensions"]), _JSON, max_size=3))
def test_any_material_json_loads_or_is_a_format_error(tmp_path, pbr, top):
    mat = {"pbrMetallicRoughness": pbr, **top}
    try:
        m = bones.load(quad_file(tmp_path, mat)).skins[0].material
    except bones.FormatError:
        return
    assert isinstance(m, Material) and all(0 <= c <= 1 for c in m.base_color)


def test_material_values_are_checked_when_made_in_code():
    with pytest.raises(ValueError, match="alpha_mode must be one of"):
        Material(alpha_mode="blend")
    with pytest.raises(ValueError, match="base_color"):
        Material(base_color=(1, 1, 1))
    with pytest.raises(ValueError, match="a texture image must be"):
        TextureRef(np.zeros((2, 2, 3), np.uint8))
    assert "mask < 0.3" in Material(alpha_mode="MASK", alpha_cutoff=0.3).describe()
