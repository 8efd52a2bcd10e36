"""glTF bad input: a FormatError naming the file and the place, never a crash; fuzzing."""

from __future__ import annotations

import base64
import contextlib
import copy
import json
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.io.gltf import reader as gltf_read

from conftest import data_file


def _good() -> dict:
    """Two joints, a skinned triangle pair and one animation, with a base64 buffer."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    joints = np.array([[0, 1, 0, 0]] * 4, np.uint16)
    weights = np.array([[0.5, 0.5, 0, 0]] * 4, np.float32)
    idx = np.array([0, 1, 2, 1, 3, 2], np.uint16)
    ibm = np.tile(np.eye(4, dtype=np.float32).T.reshape(1, 16), (2, 1))
    times = np.array([0, 1, 2], np.float32)
    rot = np.array([[0, 0, 0, 1], [0, 0, 0.7071068, 0.7071068], [0, 0, 0, 1]], np.float32)
    parts = [pos, joints, weights, idx, ibm, times, rot]
    blob, views, offset = b"", [], 0
    for p in parts:
        data = p.tobytes()
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
        blob += data + b"\0" * ((-len(data)) % 4)
        offset = len(blob)
    acc = [("VEC3", 5126, 4), ("VEC4", 5123, 4), ("VEC4", 5126, 4), ("SCALAR", 5123, 6),
           ("MAT4", 5126, 2), ("SCALAR", 5126, 3), ("VEC4", 5126, 3)]
    return {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0, 2]}],
        "nodes": [{"name": "root", "children": [1]},
                  {"name": "arm", "translation": [0, 1, 0]},
                  {"name": "body", "mesh": 0, "skin": 0}],
        "skins": [{"joints": [0, 1], "inverseBindMatrices": 4}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1,
                                                   "WEIGHTS_0": 2}, "indices": 3}]}],
        "accessors": [{"bufferView": i, "componentType": c, "count": n, "type": t}
                      for i, (t, c, n) in enumerate(acc)],
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(blob).decode()}],
        "animations": [{"name": "turn", "samplers": [{"input": 5, "output": 6}],
                        "channels": [{"sampler": 0, "target": {"node": 1,
                                                               "path": "rotation"}}]}],
    }


def _write(tmp_path, doc, name="x.gltf"):
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


def test_the_good_file_loads(tmp_path):
    a = bones.load(_write(tmp_path, _good()))
    assert a.skeleton.names == ("root", "arm")
    assert len(a.skins) == 1 and a.skins[0].n_vertices == 4
    assert a.clips["turn"].duration == 2.0


def _set(path: str, value):
    def change(doc):
        keys = path.split(".")
        obj = doc
        for k in keys[:-1]:
            obj = obj[int(k)] if k.isdigit() else obj[k]
        last = keys[-1]
        if value is _DELETE:
            del obj[int(last) if last.isdigit() else last]
        else:
            obj[int(last) if last.isdigit() else last] = value
    return change


_DELETE = object()


def _weights_negative(doc):
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",")[1])
    view = doc["bufferViews"][2]
    w = np.frombuffer(blob, np.float32, 16, view["byteOffset"]).copy()
    w[5] = -0.25
    blob = blob[: view["byteOffset"]] + w.tobytes() + blob[view["byteOffset"] + 64:]
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(
        blob).decode()


def _node_count(doc):
    doc["nodes"][0]["children"] = [1, 1]


@pytest.mark.parametrize(("mutate", "match"), [
    (_set("nodes.1.children", [0]), "node 0 is in a cycle|cycle"),
    (_set("nodes.0.children", [1, 0]), "its own child"),
    (_node_count, "node 1 has two parents"),
    (_set("nodes.2.children", [1]), "node 1 has two parents"),
    (_set("nodes.0.children", [7]), "node 0 children: node index 7 is out of range"),
    (_set("meshes.0.primitives.0.attributes.POSITION", 99),
     "mesh 0 primitive 0 POSITION: accessor index 99 is out of range"),
    (_set("accessors.0.bufferView", 42), r"accessor 0 .*bufferView index 42 is out of range"),
    (_set("bufferViews.0.buffer", 3), "bufferView 0: buffer index 3 is out of range"),
    (_set("bufferViews.6.byteLength", 10_000), "bufferView 6: bytes .* run past the end"),
    (_set("buffers.0.byteLength", 10_000), "buffer 0: byteLength is 10000 but only"),
    (_set("accessors.0.count", 10**12), r"accessor 0 .*need .* bytes of bufferView 0"),
    (_set("accessors.0.count", -1), r"accessor 0 .*count must be an integer >= 0"),
    (_set("accessors.0.type", "VEC2"), r"accessor 0 .*type must be VEC3"),
    (_set("accessors.1.componentType", 5126), r"accessor 1 .*componentType must be one of"),
    (_weights_negative, r"WEIGHTS_0 \(accessor 2\) vertex 1: weight -0.25 is negative"),
    (_set("skins.0.joints", [0, 5]), "skin 0 joints: node index 5 is out of range"),
    (_set("skins.0.joints", [0, 0]), "skin 0: a node is listed twice"),
    (_set("skins.0.joints", [0]), "JOINTS_0 vertex 0: joint 1 is out of range"),
    (_set("skins.0.inverseBindMatrices", 0), r"accessor 0 \(skin 0 inverseBindMatrices\): "
     "type must be MAT4"),
    (_set("nodes.2.skin", 4), "node 2: skin index 4 is out of range"),
    (_set("animations.0.samplers.0.interpolation", "CUBIC"), "STEP, LINEAR or CUBICSPLINE"),
    (_set("animations.0.samplers.0.interpolation", "CUBICSPLINE"),
     "output has 3 elements for 3 keys"),
    (_set("animations.0.samplers.0.input", 6), r"accessor 6 .*input\): type must be SCALAR"),
    (_set("animations.0.channels.0.sampler", 2), "sampler index 2 is out of range"),
    (_set("animations.0.channels.0.target.node", 9), "node index 9 is out of range"),
    (_set("animations.0.channels.0.target.path", "color"), "target path must be"),
    (_set("nodes.1.rotation", [0, 0, 0, 2]), "node 1: rotation .* is not a unit quaternion"),
    (_set("nodes.1.translation", [0, "a", 0]), "node 1 translation must be 3 numbers"),
    (_set("nodes.1.matrix", [1] * 16), "node 1: matrix last row"),
    (_set("nodes.1.matrix", [1e308, 0, 0, 0, 0, 1e308, 0, 0, 0, 0, 1e308, 0, 0, 0, 0, 1]),
     "node 1: matrix does not decompose into a finite"),
    (_set("bufferViews.0.byteStride", 4), r"byteStride 4 of bufferView 0 is smaller than one "
     r"element \(12 bytes\)"),
    (_set("bufferViews.0.byteStride", 14), "byteStride must be a multiple of 4"),
    (_set("nodes", {"a": 1}), "nodes must be a list of objects"),
    (_set("asset.version", "1.0"), r"asset.version must be '2.x'"),
    (_set("extensionsRequired", ["KHR_mesh_quantization"]), "requires KHR_mesh_quantization"),
    (_set("buffers.0.uri", "data:application/octet-stream;base64,@@@"), "not valid base64"),
    (_set("buffers.0.uri", "missing.bin"), "cannot read 'missing.bin'"),
    (_set("meshes.0.primitives.0.attributes", 3), "attributes must be an object"),
    (_set("meshes.0.primitives.0.indices", 0), r"accessor 0 .*indices\): type must be SCALAR"),
])
def test_bad_input_names_the_place(tmp_path, mutate, match):
    doc = copy.deepcopy(_good())
    mutate(doc)
    p = _write(tmp_path, doc)
    with pytest.raises(bones.FormatError, match=match) as e:
        bones.load(p)
    assert e.value.path == str(p)


def test_index_past_the_vertices(tmp_path):
    doc = _good()
    blob = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",")[1]))
    off = doc["bufferViews"][3]["byteOffset"]
    blob[off: off + 2] = np.array([9], np.uint16).tobytes()
    doc["buffers"][0]["uri"] = "data:;base64," + base64.b64encode(bytes(blob)).decode()
    with pytest.raises(bones.FormatError, match="index 9 >= vertex count 4"):
        bones.load(_write(tmp_path, doc))


def test_external_buffer(tmp_path):
    doc = _good()
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",")[1])
    (tmp_path / "data file.bin").write_bytes(blob)
    doc["buffers"][0]["uri"] = "data%20file.bin"
    a = bones.load(_write(tmp_path, doc))
    assert a.skins[0].n_vertices == 4


def test_more_than_four_influences_and_quantised_weights(tmp_path):
    doc = _good()
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",")[1])
    extra = np.array([[0, 1, 0, 0]] * 4, np.uint8).tobytes()
    w = np.array([[128, 0, 0, 0]] * 4, np.uint8).tobytes()  # normalised u8
    off = len(blob)
    blob += extra + w
    doc["bufferViews"] += [{"buffer": 0, "byteOffset": off, "byteLength": 16},
                           {"buffer": 0, "byteOffset": off + 16, "byteLength": 16}]
    doc["accessors"] += [{"bufferView": 7, "componentType": 5121, "count": 4, "type": "VEC4"},
                         {"bufferView": 8, "componentType": 5121, "count": 4, "type": "VEC4",
                          "normalized": True}]
    doc["meshes"][0]["primitives"][0]["attributes"].update(JOINTS_1=7, WEIGHTS_1=8)
    doc["buffers"][0] = {"byteLength": len(blob), "uri": "data:;base64,"
                         + base64.b64encode(blob).decode()}
    skin = bones.load(_write(tmp_path, doc)).skins[0]
    assert skin.bone_ids.shape == (4, 8)
    total = 0.5 + 0.5 + 128 / 255
    np.testing.assert_allclose(skin.weights[0, [0, 1, 4]], np.array([0.5, 0.5, 128 / 255])
                               / total)
    np.testing.assert_allclose(skin.weights.sum(axis=1), 1.0)


def test_truncated_glb(tmp_path):
    data = data_file("gltf", "RiggedSimple.glb").read_bytes()
    for cut in (10, 30, len(data) // 2, len(data) - 4):
        p = tmp_path / "cut.glb"
        p.write_bytes(data[:cut])
        with pytest.raises(bones.FormatError) as e:
            bones.load(p)
        assert e.value.path == str(p)


# ------------------------------------------------------------------------------- fuzzing
FUZZ = settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow,
                                                      HealthCheck.function_scoped_fixture])


def _fuzz(path):
    """Read without the reader's last-resort net for unforeseen value types, so the checks
    themselves are what the fuzzing exercises."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        with contextlib.suppress(bones.FormatError):
            gltf_read._read(path, False)


@FUZZ
@given(st.data())
def test_fuzz_json_mutations(tmp_path, data):
    text = list(data_file("gltf", "SimpleSkin.gltf").read_text())
    for _ in range(data.draw(st.integers(1, 5))):
        i = data.draw(st.integers(0, len(text) - 1))
        text[i] = data.draw(st.sampled_from(list('0123456789-.,:{}[]"e ')))
    p = tmp_path / "f.gltf"
    p.write_text("".join(text))
    _fuzz(p)


@FUZZ
@given(st.data())
def test_fuzz_structure_mutations(tmp_path, data):
    """Values swapped for others of any JSON type, anywhere in the document."""
    doc = _good()
    paths = []

    def walk(obj, prefix):
        items = obj.items() if isinstance(obj, dict) else enumerate(obj)
        for k, v in items:
            if k == "uri":
                continue
            paths.append((*prefix, k))
            if isinstance(v, (dict, list)):
                walk(v, (*prefix, k))
    walk(doc, ())
    for _ in range(data.draw(st.integers(1, 3))):
        where = data.draw(st.sampled_from(paths))
        obj = doc
        try:
            for k in where[:-1]:
                obj = obj[k]
            obj[where[-1]] = data.draw(st.one_of(
                st.integers(-3, 12), st.floats(allow_nan=True), st.text(max_size=3),
                st.none(), st.booleans(), st.lists(st.integers(-1, 5), max_size=4),
                st.just({}), st.just(10**15)))
        except (KeyError, IndexError, TypeError):
            continue
    _fuzz(_write(tmp_path, doc, "s.gltf"))


@FUZZ
@given(st.data())
def test_fuzz_glb_byte_mutations(tmp_path, data):
    buf = bytearray(data_file("gltf", "RiggedSimple.glb").read_bytes())
    for _ in range(data.draw(st.integers(1, 8))):
        i = data.draw(st.integers(0, len(buf) - 1))
        buf[i] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        del buf[data.draw(st.integers(0, len(buf) - 1)):]
    p = tmp_path / "f.glb"
    p.write_bytes(bytes(buf))
    _fuzz(p)


def test_sparse_accessor_overrides_elements(tmp_path):
    doc = _good()
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",")[1])
    off = len(blob)
    blob += np.array([2, 0], np.uint16).tobytes() + np.array(
        [[5, 6, 7], [8, 9, 10]], np.float32).tobytes()
    doc["bufferViews"] += [{"buffer": 0, "byteOffset": off, "byteLength": 4},
                           {"buffer": 0, "byteOffset": off + 4, "byteLength": 24}]
    doc["accessors"][0]["sparse"] = {"count": 2, "indices": {"bufferView": 7,
                                                             "componentType": 5123},
                                     "values": {"bufferView": 8}}
    doc["buffers"][0] = {"byteLength": len(blob), "uri": "data:;base64,"
                         + base64.b64encode(blob).decode()}
    skin = bones.load(_write(tmp_path, doc)).skins[0]
    np.testing.assert_array_equal(skin.positions, [[8, 9, 10], [1, 0, 0], [5, 6, 7], [1, 1, 0]])
    doc["accessors"][0]["sparse"]["count"] = 9
    with pytest.raises(bones.FormatError, match=r"sparse count must be 1\.\.4"):
        bones.load(_write(tmp_path, doc))
    doc["accessors"][0]["sparse"]["count"] = 2
    doc["bufferViews"][8]["byteLength"] = 12
    with pytest.raises(bones.FormatError, match="sparse values: needs 24 bytes"):
        bones.load(_write(tmp_path, doc))
    doc["bufferViews"][8]["byteLength"] = 24
    doc["accessors"][0]["sparse"]["values"]["byteOffset"] = "4"
    with pytest.raises(bones.FormatError, match="sparse values: byteOffset must be an integer"):
        bones.load(_write(tmp_path, doc))


def test_an_image_too_large_to_decode_is_a_format_error(tmp_path):
    import struct
    import zlib

    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data)))

    # a PNG header declaring 20000 × 20000 RGBA pixels, with no pixel data
    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 20000, 20000, 8, 6,
                                                            0, 0, 0))
           + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b""))
    doc = _good()
    doc["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(png).decode()}]
    doc["textures"] = [{"source": 0}]
    doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
    doc["meshes"][0]["primitives"][0]["material"] = 0
    with pytest.raises(bones.FormatError, match="image 0: cannot decode"):
        bones.load(_write(tmp_path, doc))


def test_morph_weights_animated_on_a_skinned_mesh_node_are_kept(tmp_path):
    doc = _good()
    prim = doc["meshes"][0]["primitives"][0]
    prim["targets"] = [{"POSITION": 0}]
    doc["meshes"][0]["name"] = "blob"
    doc["meshes"][0]["weights"] = [0.5]
    anim = doc["animations"][0]
    anim["samplers"].append({"input": 5, "output": 5})  # weights 0, 1, 2 at t = 0, 1, 2
    anim["channels"].append({"sampler": 1, "target": {"node": 2, "path": "weights"}})
    a = bones.load(_write(tmp_path, doc))
    assert a.skeleton.names == ("root", "arm")  # the mesh node stays outside the skeleton
    track = a.clips["turn"].morph_track("blob")
    np.testing.assert_array_equal(track.times, [0, 1, 2])
    np.testing.assert_array_equal(track.values, [[0], [1], [2]])
    assert track.interpolation == "linear"


def test_interleaved_integer_and_float_attributes_read_as_packed(tmp_path):
    """JOINTS_0 (u16 VEC4, 8 bytes) and POSITION (f32 VEC3, 12 bytes) interleaved in one
    buffer view of stride 20: each reads back as written, as a packed read-only array."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    joints = np.array([[0, 1, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0]], np.uint16)
    rows = b"".join(j.tobytes() + p.tobytes() for j, p in zip(joints, pos, strict=True))
    doc = _good()
    head, _, payload = doc["buffers"][0]["uri"].partition(",")
    blob = base64.b64decode(payload)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(rows),
                               "byteStride": 20})
    blob += rows
    doc["buffers"][0].update(byteLength=len(blob),
                             uri=head + "," + base64.b64encode(blob).decode())
    view = len(doc["bufferViews"]) - 1
    doc["accessors"][1].update(bufferView=view, byteOffset=0)
    doc["accessors"][0].update(bufferView=view, byteOffset=8)
    skin = bones.load(_write(tmp_path, doc)).skins[0]
    np.testing.assert_array_equal(skin.positions, pos.astype(np.float64))
    expected_ids = np.where(np.array([[0.5, 0.5, 0, 0]] * 4) > 0, joints.astype(np.int64), -1)
    np.testing.assert_array_equal(skin.bone_ids, expected_ids)
    assert skin.positions.flags.c_contiguous and skin.bone_ids.flags.c_contiguous
