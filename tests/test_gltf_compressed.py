"""Compressed glTF geometry: Draco primitives (DracoPy) and meshopt buffer views (meshopt).

Each test writes its own files: one skinned mesh stored plain, with its primitive in
KHR_draco_mesh_compression (encoded here by DracoPy.encode), and with its buffer views in
EXT_meshopt_compression (encoded here by meshopt.encode_gltf_buffer). The decoded vertices
are compared with the arrays the files were made from, the refusal without the decoder is
checked by hiding the package, and hostile sizes must give a FormatError without the
decoder allocating for them.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import bones
from bones.io.gltf.container import glb_bytes
from hostile import load_capped

DracoPy = pytest.importorskip("DracoPy")
meshopt = pytest.importorskip("meshopt")

DRACO, MESHOPT = "KHR_draco_mesh_compression", "EXT_meshopt_compression"
#: Position quantisation of the Draco files: the error bound is the extent / 2**bits.
BITS = 16


def _mesh() -> dict[str, np.ndarray]:
    """A 7 × 6 grid of vertices (a wavy sheet) with normals, two-joint weights and
    triangles, as glTF stores them (float32, uint16)."""
    rng = np.random.default_rng(5)
    x, y = np.meshgrid(np.linspace(0.0, 2.0, 7), np.linspace(0.0, 1.5, 6))
    pos = np.stack([x.ravel(), y.ravel(), 0.1 * np.sin(3 * x.ravel())], axis=1)
    normals = rng.normal(size=pos.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    t = (pos[:, 0] / 2.0).astype(np.float32)
    weights = np.zeros((len(pos), 4), np.float32)
    weights[:, 0], weights[:, 1] = 1 - t, t
    joints = np.zeros((len(pos), 4), np.uint16)
    joints[:, 1] = 1
    quads = [(r * 7 + c, r * 7 + c + 1, r * 7 + c + 8, r * 7 + c + 7)
             for r in range(5) for c in range(6)]
    faces = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))], np.uint16)
    return {"POSITION": pos.astype(np.float32), "NORMAL": normals.astype(np.float32),
            "JOINTS_0": joints, "WEIGHTS_0": weights, "indices": faces.reshape(-1)}


_TYPES = {"POSITION": ("VEC3", 5126), "NORMAL": ("VEC3", 5126), "JOINTS_0": ("VEC4", 5123),
          "WEIGHTS_0": ("VEC4", 5126), "indices": ("SCALAR", 5123)}
_ORDER = ("POSITION", "NORMAL", "JOINTS_0", "WEIGHTS_0", "indices")


class _File:
    """A glTF document being written: one buffer (the GLB chunk), views and accessors."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, data: bytes, **fields) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.views.append({"buffer": 0, "byteOffset": len(self.blob),
                           "byteLength": len(data), **fields})
        self.blob += data
        return len(self.views) - 1

    def accessor(self, name: str, count: int, view: int | None = None) -> int:
        kind, component = _TYPES[name]
        a = {"componentType": component, "count": count, "type": kind}
        if view is not None:
            a["bufferView"] = view
        self.accessors.append(a)
        return len(self.accessors) - 1

    def write(self, path: Path, primitive: dict, *, used: tuple[str, ...] = (),
              required: tuple[str, ...] = (), buffers: list[dict] | None = None) -> Path:
        ibm = self.view(np.tile(np.eye(4, dtype=np.float32).reshape(1, 16), (2, 1)).tobytes())
        self.accessors.append({"bufferView": ibm, "componentType": 5126, "count": 2,
                               "type": "MAT4"})
        doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 2]}],
               "nodes": [{"name": "root", "children": [1]},
                         {"name": "tip", "translation": [2.0, 0.0, 0.0]},
                         {"name": "sheet", "mesh": 0, "skin": 0}],
               "skins": [{"joints": [0, 1], "inverseBindMatrices": len(self.accessors) - 1}],
               "meshes": [{"name": "sheet", "primitives": [primitive]}],
               "accessors": self.accessors, "bufferViews": self.views,
               "buffers": [{"byteLength": len(self.blob)}, *(buffers or [])]}
        if used:
            doc["extensionsUsed"] = list(used)
        if required:
            doc["extensionsRequired"] = list(required)
        path.write_bytes(glb_bytes(json.dumps(doc), bytes(self.blob)))
        return path


def _plain(path: Path, mesh: dict) -> Path:
    f = _File()
    ids = {name: f.accessor(name, len(mesh[name]), f.view(mesh[name].tobytes()))
           for name in _ORDER}
    return f.write(path, {"attributes": {n: ids[n] for n in _ORDER[:4]},
                          "indices": ids["indices"]})


def _draco_bytes(mesh: dict) -> tuple[bytes, dict[str, int]]:
    """The mesh as DracoPy encodes it (vertex order kept), and the Draco attribute id of
    each glTF attribute."""
    data = DracoPy.encode(mesh["POSITION"].astype(np.float64),
                          mesh["indices"].reshape(-1, 3).astype(np.uint32),
                          quantization_bits=BITS, preserve_order=True,
                          normals=mesh["NORMAL"].astype(np.float64),
                          normal_quantization_bits=None,
                          generic_attributes={20: mesh["JOINTS_0"], 21: mesh["WEIGHTS_0"]})
    by_type = {a["attribute_type"]: a["unique_id"] for a in DracoPy.decode(data).attributes
               if a["unique_id"] not in (20, 21)}
    return data, {"POSITION": by_type[0], "NORMAL": by_type[1], "JOINTS_0": 20,
                  "WEIGHTS_0": 21}


def _draco(path: Path, mesh: dict, *, counts: dict[str, int] | None = None,
           data: bytes | None = None) -> Path:
    encoded, attribute_ids = _draco_bytes(mesh)
    f = _File()
    view = f.view(encoded if data is None else data)
    counts = counts or {}
    ids = {n: f.accessor(n, counts.get(n, len(mesh[n]))) for n in _ORDER}
    return f.write(path, {"attributes": {n: ids[n] for n in _ORDER[:4]},
                          "indices": ids["indices"],
                          "extensions": {DRACO: {"bufferView": view,
                                                 "attributes": attribute_ids}}},
                   used=(DRACO,), required=(DRACO,))


def _meshopt(path: Path, mesh: dict, *, fallback: bool = True, required: bool = True,
             ext: dict | None = None, name: str = MESHOPT) -> Path:
    """Every vertex and index view meshopt-compressed, the uncompressed views pointing into a
    placeholder buffer (fallback) or into real uncompressed data (fallback=False). `ext`
    overrides the POSITION view's extension fields."""
    f = _File()
    ids = {}
    for n in _ORDER:
        rows = mesh[n]
        mode = "TRIANGLES" if n == "indices" else "ATTRIBUTES"
        stride = rows.itemsize * (1 if rows.ndim == 1 else rows.shape[1])
        packed = meshopt.encode_gltf_buffer(rows, mode)
        start = len(f.blob)
        f.blob += packed
        fields = {"buffer": 0, "byteOffset": start, "byteLength": len(packed),
                  "byteStride": stride, "count": len(rows), "mode": mode}
        if n == "POSITION" and ext:
            fields.update(ext)
        if fallback:
            f.views.append({"buffer": 1, "byteOffset": 0, "byteLength": rows.nbytes,
                            "extensions": {name: fields}})
        else:
            v = f.view(rows.tobytes())
            f.views[v]["extensions"] = {name: fields}
        ids[n] = f.accessor(n, len(rows), len(f.views) - 1)
    placeholder = [{"byteLength": max(m.nbytes for m in mesh.values()),
                    "extensions": {name: {"fallback": True}}}] if fallback else []
    return f.write(path, {"attributes": {n: ids[n] for n in _ORDER[:4]},
                          "indices": ids["indices"]},
                   used=(name,), required=(name,) if required else (), buffers=placeholder)


def _rotated(triangles: np.ndarray) -> np.ndarray:
    """Each triangle's corners turned to start at its smallest vertex id (winding kept)."""
    t = np.asarray(triangles, dtype=np.int64)
    first = t.argmin(axis=1)[:, None]
    return np.take_along_axis(t, (first + np.arange(3)) % 3, axis=1)


def _extent(mesh: dict) -> float:
    p = mesh["POSITION"]
    return float((p.max(axis=0) - p.min(axis=0)).max())


# ------------------------------------------------------------------------------ Draco
def test_draco_vertices_match_the_originals(tmp_path):
    mesh = _mesh()
    skin = bones.load(_draco(tmp_path / "d.glb", mesh)).skins[0]
    # Positions are quantised to BITS bits of the largest extent; the rest is exact.
    np.testing.assert_allclose(skin.positions, mesh["POSITION"], rtol=0,
                               atol=_extent(mesh) / 2 ** BITS)
    np.testing.assert_allclose(skin.normals, mesh["NORMAL"], rtol=0, atol=1e-7)
    assert np.array_equal(skin.triangles, mesh["indices"].reshape(-1, 3))
    assert np.allclose(skin.weights, mesh["WEIGHTS_0"])
    # JOINTS_0 names skin joints 0 and 1, which are bones 0 and 1 (-1 where the weight is 0).
    want = np.where(mesh["WEIGHTS_0"][:, :2] > 0, [0, 1], -1)
    assert np.array_equal(skin.bone_ids[:, :2], want)


def test_draco_skins_as_the_plain_file_does(tmp_path):
    mesh = _mesh()
    plain = bones.load(_plain(tmp_path / "p.glb", mesh))
    draco = bones.load(_draco(tmp_path / "d.glb", mesh))
    pose = plain.skeleton.rest_pose()
    world = bones.fk(plain.skeleton, pose)
    world[1, :3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]   # the tip turned 90° about z
    np.testing.assert_allclose(draco.skins[0].deform(world), plain.skins[0].deform(world),
                               rtol=0, atol=2 * _extent(mesh) / 2 ** BITS)


def test_draco_counts_that_differ_are_refused(tmp_path):
    mesh = _mesh()
    path = _draco(tmp_path / "d.glb", mesh, counts={"NORMAL": 50})
    with pytest.raises(bones.FormatError, match=r"mesh 0 primitive 0 KHR_draco_mesh_compression: "
                       r"NORMAL decodes to 42 × 3 values, but accessor 1 declares 50 × 3") as e:
        bones.load(path)
    assert e.value.path == str(path)


def test_draco_garbage_is_refused(tmp_path):
    path = _draco(tmp_path / "d.glb", _mesh(), data=b"not draco at all" * 4)
    with pytest.raises(bones.FormatError, match=r"mesh 0 primitive 0 .*does not decode"):
        bones.load(path)


def _draco_points(path: Path, stream: bytes, count: int) -> Path:
    """A primitive of `count` vertices (triangles in order) whose only attribute, POSITION,
    is the Draco point cloud `stream`'s attribute 0."""
    f = _File()
    view = f.view(stream)
    f.accessors.append({"componentType": 5126, "count": count, "type": "VEC3"})
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"name": "n", "mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "extensions": {
               DRACO: {"bufferView": view, "attributes": {"POSITION": 0}}}}]}],
           "accessors": f.accessors, "bufferViews": f.views,
           "buffers": [{"byteLength": len(f.blob)}],
           "extensionsUsed": [DRACO], "extensionsRequired": [DRACO]}
    path.write_bytes(glb_bytes(json.dumps(doc), bytes(f.blob)))
    return path


def test_draco_point_cloud_loads(tmp_path):
    points = np.arange(18, dtype=np.float64).reshape(6, 3)
    stream = DracoPy.encode(points, preserve_order=True, quantization_bits=0)
    skin = bones.load(_draco_points(tmp_path / "d.glb", stream, 6)).skins[0]
    np.testing.assert_allclose(skin.positions, points, atol=17 / 2 ** 11)


def test_draco_stream_claiming_more_points_is_refused_before_decoding(tmp_path):
    # A point cloud of n zeros is 58 bytes for any n: its header's int32 point count (bytes
    # 11..15) edited to 10**9 would decode to 12 GB for a 6-vertex accessor.
    stream = bytearray(DracoPy.encode(np.zeros((6, 3)), preserve_order=True))
    assert stream[11:15] == (6).to_bytes(4, "little")
    stream[11:15] = (10 ** 9).to_bytes(4, "little")
    outcome = load_capped(_draco_points(tmp_path / "d.glb", bytes(stream), 6), memory=1 << 30)
    assert outcome.outcome == "FormatError", outcome.output
    assert ("mesh 0 primitive 0 KHR_draco_mesh_compression: the Draco header says "
            "1000000000 points, but the primitive's accessors declare 6") in outcome.message


@pytest.mark.parametrize("field, value, match", [
    (12, 43, "the Draco header says 43 points, but the primitive's accessors declare 42"),
    (11, 61, "the Draco header says 61 triangles, but the indices accessor declares 180"),
])
def test_draco_mesh_header_counts_must_match_the_accessors(tmp_path, field, value, match):
    mesh = _mesh()
    stream = bytearray(_draco_bytes(mesh)[0])
    # The sequential mesh header (bitstream 2.2): varint faces (60), varint points (42).
    assert stream[5:9] == bytes([2, 2, 1, 0]) and stream[11:13] == bytes([60, 42])
    stream[field] = value
    with pytest.raises(bones.FormatError, match=match):
        bones.load(_draco(tmp_path / "d.glb", mesh, data=bytes(stream)))


def test_draco_huge_declared_counts_are_refused_by_the_budget(tmp_path):
    path = _draco(tmp_path / "d.glb", _mesh(), counts={"POSITION": 10 ** 9, "NORMAL": 10 ** 9})
    outcome = load_capped(path, memory=1 << 30)
    assert outcome.outcome == "FormatError", outcome.output
    assert "mesh 0 primitive 0 POSITION" in outcome.message
    assert "budget" in outcome.message


def _edited(path: Path, change) -> Path:
    """The GLB at `path` rewritten with change(doc, blob) applied to its JSON and binary
    chunk (a bytearray it may append to)."""
    raw = path.read_bytes()
    length = int.from_bytes(raw[12:16], "little")
    doc = json.loads(raw[20:20 + length])
    blob = bytearray(raw[28 + length:])
    change(doc, blob)
    doc["buffers"][0]["byteLength"] = len(blob)
    path.write_bytes(glb_bytes(json.dumps(doc), bytes(blob)))
    return path


def _sparse_joints(doc: dict, blob: bytearray) -> None:
    """JOINTS_0 (accessor 2) as uint8, its vertex 0 replaced by joints (1, 0, 0, 0)."""
    blob += b"\0" * (-len(blob) % 4)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": 5})
    blob += bytes([0, 1, 0, 0, 0])
    v = len(doc["bufferViews"]) - 1
    doc["accessors"][2].update(componentType=5121, sparse={
        "count": 1, "indices": {"bufferView": v, "componentType": 5121},
        "values": {"bufferView": v, "byteOffset": 1}})


def test_draco_accessor_with_sparse_values(tmp_path):
    mesh = _mesh()
    path = _edited(_draco(tmp_path / "d.glb", mesh), _sparse_joints)
    skin = bones.load(path).skins[0]
    # Vertex 0 has all its weight in slot 0, now joint 1 (bone 1); the rest are as encoded.
    want = np.where(mesh["WEIGHTS_0"][:, :2] > 0, [0, 1], -1)
    want[0, 0] = 1
    assert np.array_equal(skin.bone_ids[:, :2], want)


def test_draco_sparse_accessor_read_twice_is_not_written_in_place(tmp_path):
    # The JOINTS_0 accessor named again, as COLOR_0 of a second mesh: read from the cache
    # (integers, which COLOR_0 refuses by name), not decoded into again.
    def second_mesh(doc, blob):
        _sparse_joints(doc, blob)
        doc["meshes"].append({"primitives": [{"attributes": {"POSITION": 0, "COLOR_0": 2},
                                              "indices": 4}]})
        doc["nodes"].append({"name": "copy", "mesh": 1})
        doc["scenes"][0]["nodes"].append(3)

    path = _edited(_draco(tmp_path / "d.glb", _mesh()), second_mesh)
    with pytest.raises(bones.FormatError, match=r"mesh 1 primitive 0: COLOR_0 must have 42 "
                       "float or normalized elements"):
        bones.load(path)


@pytest.mark.parametrize("edit, match", [
    (lambda doc: doc["accessors"][1].update(componentType=[5126]),
     r"accessor 1 \(mesh 0 primitive 0 NORMAL\): needs an integer count, a componentType"),
    (lambda doc: doc["accessors"][3].update(type=["VEC4"]),
     r"accessor 3 \(mesh 0 primitive 0 WEIGHTS_0\): needs an integer count, a componentType"),
    (lambda doc: doc["meshes"][0]["primitives"][0]["extensions"][DRACO]["attributes"].update(
        NORMAL=1 << 70), r"mesh 0 primitive 0 KHR_draco_mesh_compression: the Draco attribute "
     r"id of NORMAL must be an integer in 0\.\.2\*\*31 - 1, got 1180591620717411303424"),
    (lambda doc: doc["meshes"][0]["primitives"][0]["extensions"][DRACO]["attributes"].update(
        JOINTS_0=-1), r"the Draco attribute id of JOINTS_0 must be an integer .*, got -1"),
])
def test_draco_bad_sibling_accessors_and_attribute_ids_name_the_place(tmp_path, edit, match):
    path = _edited(_draco(tmp_path / "d.glb", _mesh()), lambda doc, blob: edit(doc))
    with pytest.raises(bones.FormatError, match=match):
        bones.load(path)


def test_draco_without_its_package_names_extension_and_install(tmp_path, monkeypatch):
    path = _draco(tmp_path / "d.glb", _mesh())
    monkeypatch.setitem(sys.modules, "DracoPy", None)   # import DracoPy now fails
    with pytest.raises(bones.FormatError, match=r"KHR_draco_mesh_compression.*DracoPy.*"
                       r'pip install "bones\[compressed\]"') as e:
        bones.load(path)
    assert e.value.path == str(path) and "mesh 0 primitive 0" in str(e.value)


# ------------------------------------------------------------------------------ meshopt
@pytest.mark.parametrize("name", [MESHOPT, "KHR_meshopt_compression"])
def test_meshopt_vertices_are_the_originals(tmp_path, name):
    mesh = _mesh()
    skin = bones.load(_meshopt(tmp_path / "m.glb", mesh, name=name)).skins[0]
    # The meshopt codecs are lossless: every value comes back as it was, each triangle
    # with its winding (the triangle codec may start it at another corner).
    assert np.array_equal(skin.positions, mesh["POSITION"])
    assert np.array_equal(skin.normals, mesh["NORMAL"])
    assert np.array_equal(_rotated(skin.triangles), _rotated(mesh["indices"].reshape(-1, 3)))
    assert np.allclose(skin.weights, mesh["WEIGHTS_0"])


def test_meshopt_exponential_filter(tmp_path):
    mesh = _mesh()
    bits = 14
    filtered = meshopt.encode_filter_exp(mesh["POSITION"], bits)
    f = _File()
    packed = meshopt.encode_gltf_buffer(filtered, "ATTRIBUTES")
    f.blob += packed
    f.views.append({"buffer": 1, "byteLength": 42 * 12, "extensions": {MESHOPT: {
        "buffer": 0, "byteLength": len(packed), "byteStride": 12, "count": 42,
        "mode": "ATTRIBUTES", "filter": "EXPONENTIAL"}}})
    ids = {"POSITION": f.accessor("POSITION", 42, 0)}
    for n in _ORDER[1:]:
        ids[n] = f.accessor(n, len(mesh[n]), f.view(mesh[n].tobytes()))
    path = f.write(tmp_path / "e.glb", {"attributes": {n: ids[n] for n in _ORDER[:4]},
                                        "indices": ids["indices"]},
                   used=(MESHOPT,), required=(MESHOPT,),
                   buffers=[{"byteLength": 42 * 12, "extensions": {MESHOPT: {"fallback": True}}}])
    skin = bones.load(path).skins[0]
    # A shared exponent per vertex and a mantissa of `bits` bits: relative to the row's
    # largest component.
    scale = np.abs(mesh["POSITION"]).max(axis=1, keepdims=True)
    assert np.all(np.abs(skin.positions - mesh["POSITION"]) <= scale * 2.0 ** (1 - bits))


def test_meshopt_missing_package_reads_real_fallback_data(tmp_path, monkeypatch):
    mesh = _mesh()
    path = _meshopt(tmp_path / "m.glb", mesh, fallback=False, required=False)
    monkeypatch.setitem(sys.modules, "meshopt", None)
    tried = []
    real = importlib.import_module
    monkeypatch.setattr(importlib, "import_module", lambda name: tried.append(name) or real(name))
    skin = bones.load(path).skins[0]
    assert np.array_equal(skin.positions, mesh["POSITION"])
    assert tried.count("meshopt") == 1   # once for the file, not once for each of its 5 views


def test_meshopt_without_its_package_names_extension_and_install(tmp_path, monkeypatch):
    path = _meshopt(tmp_path / "m.glb", _mesh())
    monkeypatch.setitem(sys.modules, "meshopt", None)
    with pytest.raises(bones.FormatError, match=r"EXT_meshopt_compression.*meshopt.*"
                       r'pip install "bones\[compressed\]"') as e:
        bones.load(path)
    assert e.value.path == str(path) and "mesh 0 primitive 0 POSITION" in str(e.value)


@pytest.mark.parametrize("ext, match", [
    ({"count": 43}, r"count 43 × byteStride 12 = 516 bytes, but the bufferView's byteLength "
                    "is 504"),
    ({"byteStride": 10}, "byteStride of ATTRIBUTES must be a multiple of 4"),
    ({"mode": "ZIP"}, "mode must be one of ATTRIBUTES, TRIANGLES, INDICES"),
    ({"filter": "COLOR"}, "filter must be one of NONE, OCTAHEDRAL"),
    ({"byteLength": 10}, "does not decode"),
    ({"byteOffset": 1 << 30}, "run past the end of buffer 0"),
])
def test_meshopt_bad_extensions_name_view_and_mesh(tmp_path, ext, match):
    path = _meshopt(tmp_path / "m.glb", _mesh(), ext=ext)
    with pytest.raises(bones.FormatError, match=match) as e:
        bones.load(path)
    assert "mesh 0 primitive 0 POSITION" in str(e.value) and "bufferView 0" in str(e.value)


def test_meshopt_huge_declared_size_is_refused_before_decoding(tmp_path):
    mesh = _mesh()
    count = 1 << 34   # 192 GiB of float32 positions, declared consistently
    path = tmp_path / "m.glb"
    _meshopt(path, mesh, ext={"count": count})
    doc_bytes = path.read_bytes()
    length = int.from_bytes(doc_bytes[12:16], "little")
    doc = json.loads(doc_bytes[20:20 + length])
    doc["bufferViews"][0]["byteLength"] = count * 12
    doc["accessors"][0]["count"] = count
    path.write_bytes(glb_bytes(json.dumps(doc), doc_bytes[28 + length:]))
    outcome = load_capped(path, memory=1 << 30)
    assert outcome.outcome == "FormatError", outcome.output
    assert "bufferView 0 EXT_meshopt_compression" in outcome.message
    assert "budget" in outcome.message


def test_meshopt_decoded_views_are_counted_against_the_budget(tmp_path):
    # One 256 KiB compressed range of zeros decodes to 16 MiB; 40 views name it, each read
    # by a 1-vertex primitive: 640 MiB decoded from a file of a quarter of a megabyte.
    rows, stride = 1 << 20, 16
    packed = meshopt.encode_gltf_buffer(np.zeros((rows, stride), np.uint8), "ATTRIBUTES")
    f = _File()
    f.blob += packed
    n = 40
    for k in range(n):
        f.views.append({"buffer": 1, "byteLength": rows * stride, "byteStride": stride,
                        "extensions": {MESHOPT: {"buffer": 0, "byteLength": len(packed),
                                                 "byteStride": stride, "count": rows,
                                                 "mode": "ATTRIBUTES"}}})
        f.accessors.append({"bufferView": k, "componentType": 5126, "count": 1,
                            "type": "VEC3"})
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"name": "n", "mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": k}} for k in range(n)]}],
           "accessors": f.accessors, "bufferViews": f.views,
           "buffers": [{"byteLength": len(f.blob)},
                       {"byteLength": rows * stride, "extensions": {MESHOPT: {"fallback": True}}}],
           "extensionsUsed": [MESHOPT], "extensionsRequired": [MESHOPT]}
    path = tmp_path / "many.glb"
    path.write_bytes(glb_bytes(json.dumps(doc), bytes(f.blob)))
    assert path.stat().st_size < 300_000
    outcome = load_capped(path, memory=1 << 30)
    assert outcome.outcome == "FormatError", outcome.output
    assert "EXT_meshopt_compression" in outcome.message and "budget" in outcome.message
    # The first views fit: the budget is 16 × the bytes read plus max_unbacked_bytes.
    assert "bufferView 0 " not in outcome.message


@pytest.mark.parametrize("stride", [6, 256])
def test_meshopt_view_byte_stride_follows_the_buffer_view_rule(tmp_path, stride):
    path = _meshopt(tmp_path / "m.glb", _mesh(), ext={"byteStride": stride})
    doc_bytes = path.read_bytes()
    length = int.from_bytes(doc_bytes[12:16], "little")
    doc = json.loads(doc_bytes[20:20 + length])
    doc["bufferViews"][0]["byteStride"] = stride
    path.write_bytes(glb_bytes(json.dumps(doc), doc_bytes[28 + length:]))
    with pytest.raises(bones.FormatError, match=r"bufferView 0: byteStride must be a multiple "
                       rf"of 4 in 4\.\.252, got {stride}"):
        bones.load(path)


def _one_view(rows: np.ndarray, mode: str, accessor: dict, *, name: str = MESHOPT,
              filt: str | None = None, version: int = 0, view_stride: bool = True):
    """The reader's data of a file with one meshopt view of `rows` (n, bytes per row) and one
    accessor over it; the reader's array of that accessor."""
    from bones.io.gltf.container import view as json_view
    from bones.io.gltf.data import BinaryData

    packed = meshopt.encode_gltf_buffer(rows, mode, version)
    stride = rows.itemsize * (1 if rows.ndim == 1 else rows.shape[1])
    ext = {"buffer": 0, "byteLength": len(packed), "byteStride": stride, "count": len(rows),
           "mode": mode, **({"filter": filt} if filt else {})}
    bv = {"buffer": 1, "byteLength": rows.nbytes, "extensions": {name: ext}}
    if view_stride:
        bv["byteStride"] = stride
    doc = {"asset": {"version": "2.0"}, "bufferViews": [bv],
           "accessors": [{"bufferView": 0, "count": len(rows), **accessor}],
           "buffers": [{"byteLength": len(packed)},
                       {"byteLength": rows.nbytes, "extensions": {name: {"fallback": True}}}],
           "extensionsUsed": [name], "extensionsRequired": [name]}
    data = BinaryData(None, json.loads(json.dumps(doc), object_hook=json_view), packed)
    return data.accessor(0, "test", types=(accessor["type"],))


def test_meshopt_octahedral_filter_gives_the_unit_vectors():
    rng = np.random.default_rng(21)
    n = rng.normal(size=(40, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    bits = 12
    rows = meshopt.encode_filter_oct(np.c_[n, np.ones(40)].astype(np.float32), 8, bits)
    got = _one_view(rows, "ATTRIBUTES", {"componentType": 5122, "normalized": True,
                                         "type": "VEC3"}, filt="OCTAHEDRAL")
    # One quantisation step of the octahedral coordinates (bits bits, signed).
    np.testing.assert_allclose(got, n, rtol=0, atol=2 / (2 ** (bits - 1) - 1))


def test_meshopt_quaternion_filter_gives_the_rotations():
    rng = np.random.default_rng(22)
    q = rng.normal(size=(40, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    bits = 12
    rows = meshopt.encode_filter_quat(q.astype(np.float32), 8, bits)
    got = _one_view(rows, "ATTRIBUTES", {"componentType": 5122, "normalized": True,
                                         "type": "VEC4"}, filt="QUATERNION")
    # q and -q are the same rotation; the three stored components are quantised to `bits`.
    error = np.minimum(np.abs(got - q).max(axis=1), np.abs(got + q).max(axis=1))
    assert error.max() <= 2.0 ** (1 - bits)


def test_khr_meshopt_color_filter_and_version_1_codec():
    rng = np.random.default_rng(23)
    colours = rng.random((40, 4)).astype(np.float32)
    rows = meshopt.encode_filter_color(colours, 4, 8)
    got = _one_view(rows, "ATTRIBUTES", {"componentType": 5121, "normalized": True,
                                         "type": "VEC4"},
                    name="KHR_meshopt_compression", filt="COLOR", version=1)
    # YCoCg of 8-bit channels and back: within a few steps of 1/255 (four here).
    np.testing.assert_allclose(got, colours, rtol=0, atol=4 / 255)


def test_khr_meshopt_version_1_codec_is_lossless():
    mesh = _mesh()
    rows = mesh["POSITION"]
    got = _one_view(rows, "ATTRIBUTES", {"componentType": 5126, "type": "VEC3"},
                    name="KHR_meshopt_compression", version=1)
    assert np.array_equal(got, rows)


def test_meshopt_indices_mode():
    indices = np.random.default_rng(24).integers(0, 5000, 300).astype(np.uint32)
    got = _one_view(indices, "INDICES", {"componentType": 5125, "type": "SCALAR"},
                    view_stride=False)
    assert np.array_equal(got[:, 0], indices)


def test_draco_normalized_attribute(tmp_path):
    mesh = _mesh()
    t = mesh["POSITION"][:, 0] / 2.0
    w16 = np.zeros((len(t), 4), np.uint16)
    w16[:, 1] = np.rint(t * 65535)
    w16[:, 0] = 65535 - w16[:, 1]
    mesh["WEIGHTS_0"] = w16

    def normalized(doc, blob):
        doc["accessors"][3].update(componentType=5123, normalized=True)

    skin = bones.load(_edited(_draco(tmp_path / "d.glb", mesh), normalized)).skins[0]
    # uint16 normalised: value / 65535, for the slots the skin keeps (weight > 0).
    want = w16 / 65535.0
    for v in range(len(t)):
        kept = want[v][want[v] > 0]
        np.testing.assert_allclose(np.sort(skin.weights[v][skin.weights[v] > 0]),
                                   np.sort(kept), rtol=0, atol=1e-12)
