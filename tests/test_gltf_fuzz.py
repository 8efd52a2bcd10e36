"""Hypothesis fuzzing of the glTF reader: mutated real files and random JSON structures give
an Asset or a FormatError (with FormatWarnings along the way), never another exception.
(Character mutations of a real .gltf are fuzzed in ``test_gltf_bad.py``.)

The reader runs without its last-resort net for value types its checks did not foresee
(``reader._read``), so the checks themselves are what is exercised.
"""

from __future__ import annotations

import json
import struct
import warnings

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.io import validate
from bones.io.gltf import reader
from bones.io.validate import check_clip, check_skin
from test_gltf_bad import _good

from conftest import data_file

FUZZ = settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow,
                                                      HealthCheck.function_scoped_fixture])


def _only_format_errors(path) -> None:
    """Read `path`: only FormatError may escape, and only FormatWarning be warned. What
    reads passes the load checks that the reader declares it makes itself (the skeleton's
    values, finite clips and skins: :data:`bones.io.gltf.CHECKED_AT_READ`)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            asset = reader._read(path, False)
        except bones.FormatError as e:
            assert e.path == str(path)
        else:
            assert not asset.skeleton.names or validate._skeleton_values_sound(asset.skeleton)
            for clip in asset.clips.values():
                check_clip(clip, path)
            for k, skin in enumerate(asset.skins):
                check_skin(skin, k, path)
    others = [w for w in caught if not issubclass(w.category, bones.FormatWarning)]
    assert others == [], [str(w.message) for w in others]


_KEYS = ("asset", "version", "nodes", "children", "mesh", "skin", "matrix", "translation",
         "rotation", "scale", "weights", "name", "scenes", "scene", "skins", "joints",
         "inverseBindMatrices", "skeleton", "meshes", "primitives", "attributes", "POSITION",
         "JOINTS_0", "WEIGHTS_0", "NORMAL", "TEXCOORD_0", "indices", "mode", "material",
         "targets", "accessors", "bufferView", "byteOffset", "componentType", "count",
         "type", "normalized", "sparse", "values", "bufferViews", "buffer", "byteLength",
         "byteStride", "buffers", "uri", "animations", "samplers", "input", "output",
         "interpolation", "channels", "sampler", "target", "node", "path", "materials",
         "pbrMetallicRoughness", "baseColorTexture", "index", "textures", "source",
         "images", "mimeType", "extras", "extensionsRequired")
_SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-2, 6), st.integers(), st.floats(),
    st.sampled_from(["2.0", "VEC3", "VEC4", "SCALAR", "MAT4", "LINEAR", "CUBICSPLINE",
                     "rotation", "translation", "weights", "../x.bin", "/dev/zero",
                     "data:;base64,AAAA", "x\0y", "image/png"]),
    st.sampled_from([5120, 5121, 5123, 5125, 5126, 10**30, 1e300]))
_JSON = st.recursive(_SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.sampled_from(_KEYS), inner, max_size=5)), max_leaves=40)


@FUZZ
@given(st.dictionaries(st.sampled_from(_KEYS), _JSON, max_size=12))
def test_fuzz_random_documents(tmp_path, doc):
    doc["asset"] = {"version": "2.0"}
    path = tmp_path / "r.gltf"
    path.write_text(json.dumps(doc))
    _only_format_errors(path)


@FUZZ
@given(st.data())
def test_fuzz_random_values_in_a_good_document(tmp_path, data):
    """Any value of the good document replaced by random JSON, or random JSON added."""
    doc = _good()
    for _ in range(data.draw(st.integers(1, 4))):
        obj = doc
        while isinstance(obj, (dict, list)) and obj and data.draw(st.booleans()):
            key = data.draw(st.sampled_from(sorted(obj) if isinstance(obj, dict)
                                            else list(range(len(obj)))))
            if not isinstance(obj[key], (dict, list)):
                break
            obj = obj[key]
        if isinstance(obj, dict):
            obj[data.draw(st.sampled_from(_KEYS))] = data.draw(_JSON)
        elif obj:
            obj[data.draw(st.integers(0, len(obj) - 1))] = data.draw(_JSON)
    path = tmp_path / "v.gltf"
    path.write_text(json.dumps(doc))
    _only_format_errors(path)


@FUZZ
@given(st.data(), st.sampled_from(["RiggedSimple.glb", "RiggedFigure.glb",
                                   "InterpolationTest.glb"]))
def test_fuzz_mutated_real_glb_files(tmp_path, data, name):
    """Bytes changed, chunks cut or lengths rewritten in real GLB files."""
    buf = bytearray(data_file("gltf", name).read_bytes())
    json_length = struct.unpack_from("<I", buf, 12)[0]
    for _ in range(data.draw(st.integers(1, 6))):
        where = data.draw(st.sampled_from(["json", "bin", "header"]))
        if where == "json":
            i = data.draw(st.integers(20, 19 + json_length))
            buf[i] = data.draw(st.sampled_from(list(b'0123456789-.,:{}[]"e ')))
        elif where == "bin":
            i = data.draw(st.integers(20 + json_length, len(buf) - 1))
            buf[i] = data.draw(st.integers(0, 255))
        else:
            offset = data.draw(st.sampled_from([8, 12, 20 + json_length]))
            if offset + 4 <= len(buf):
                struct.pack_into("<I", buf, offset, data.draw(st.integers(0, 2**32 - 1)))
    path = tmp_path / "m.glb"
    path.write_bytes(bytes(buf))
    _only_format_errors(path)
