"""Compressed glTF geometry: Draco primitives (DracoPy) and meshopt buffer views (meshopt).

Each test writes its own files: one skinned mesh stored plain, with its primitive in
KHR_draco_mesh_compression (encoded here by DracoPy.encode), and with its buffer views in
EXT_meshopt_compression (encoded here by meshopt.encode_gltf_buffer). The decoded vertices
are compared with the arrays the files were made from, the refusal without the decoder is
checked by hiding the package, and hostile sizes must give a FormatError without the
decoder allocating for them.
"""

from __future__ import annotations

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
    path = _draco(tmp_path / "d.glb", mesh, counts={"POSITION": 50})
    with pytest.raises(bones.FormatError, match=r"mesh 0 primitive 0 KHR_draco_mesh_compression: "
                       r"POSITION decodes to 42 × 3 values, but accessor 0 declares 50 × 3") as e:
        bones.load(path)
    assert e.value.path == str(path)


def test_draco_garbage_is_refused(tmp_path):
    path = _draco(tmp_path / "d.glb", _mesh(), data=b"not draco at all" * 4)
    with pytest.raises(bones.FormatError, match=r"mesh 0 primitive 0 .*does not decode"):
        bones.load(path)


def test_draco_huge_declared_counts_are_refused_before_decoding(tmp_path):
    path = _draco(tmp_path / "d.glb", _mesh(), counts={"POSITION": 10 ** 9, "NORMAL": 10 ** 9})
    outcome = load_capped(path, memory=1 << 30)
    assert outcome.outcome == "FormatError", outcome.output
    assert "mesh 0 primitive 0 POSITION" in outcome.message
    assert "budget" in outcome.message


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
    skin = bones.load(path).skins[0]
    assert np.array_equal(skin.positions, mesh["POSITION"])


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
