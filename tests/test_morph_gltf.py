"""Morph targets and weight animations read from glTF, checked against the glTF
specification's formula evaluated here, independently of bones.

The files are written by :func:`morph_doc`: a 3 × 3 grid of vertices 2 units wide on a node
(or skinned to two joints), one target moving four of its vertices (a sparse accessor), and
optionally a second target stored dense. Expected vertices: v = base + Σ_t w_t(t) δ_t with
the weights sampled by hand-written STEP / LINEAR / CUBICSPLINE rules, then the node's world
matrix (from :mod:`gltf_reference`, pygltflib and SciPy) or, skinned, Σ_j w_j W_j(t) IBM_j v.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import bones
from bones import FormatError
from gltf_reference import Reference

from conftest import data_file

MESH_SIZE = 2.0
TOL = 1e-6 * MESH_SIZE
#: The grid's vertices (9, 3), float32 as stored.
BASE = np.array([[x, y, 0.0] for y in (0.0, 1.0, 2.0) for x in (0.0, 1.0, 2.0)],
                dtype=np.float32)
TRIANGLES = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [3, 4, 7], [3, 7, 6],
                      [4, 5, 8], [4, 8, 7]], dtype=np.uint16)
#: Target 0 moves four vertices (sparse); target 1 two (dense).
MOVED = np.array([1, 4, 5, 7], dtype=np.uint32)
DELTAS = np.array([[0.0, 0.0, 0.5], [0.1, 0.0, 1.0], [0.0, -0.2, 0.3], [0.05, 0.05, 0.8]],
                  dtype=np.float32)
DENSE_1 = np.zeros((9, 3), dtype=np.float32)
DENSE_1[[0, 8]] = [[-0.3, 0.0, 0.0], [0.0, 0.4, -0.6]]
TIMES = np.array([0.0, 1.0, 3.0], dtype=np.float32)


class Blob:
    """A binary buffer and its views, accessors appended to a glTF dict."""

    def __init__(self, doc: dict) -> None:
        self.doc, self.data = doc, b""

    def view(self, array: np.ndarray) -> int:
        self.data += b"\0" * (-len(self.data) % 4)
        raw = np.ascontiguousarray(array).tobytes()
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.data),
                                        "byteLength": len(raw)})
        self.data += raw
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array: np.ndarray, kind: str, component: int = 5126, **more) -> int:
        count = len(array)
        self.doc["accessors"].append({"bufferView": self.view(array), "componentType": component,
                                      "count": count, "type": kind, **more})
        return len(self.doc["accessors"]) - 1

    def sparse(self, count: int, ids: np.ndarray, values: np.ndarray) -> int:
        v = np.asarray(values, np.float32)
        self.doc["accessors"].append({
            "componentType": 5126, "count": count, "type": "VEC3",
            "min": np.minimum(v.min(axis=0), 0).tolist(),
            "max": np.maximum(v.max(axis=0), 0).tolist(),
            "sparse": {"count": len(ids),
                       "indices": {"bufferView": self.view(np.asarray(ids, np.uint32)),
                                   "componentType": 5125},
                       "values": {"bufferView": self.view(v)}}})
        return len(self.doc["accessors"]) - 1

    def finish(self) -> dict:
        self.doc["buffers"] = [{"byteLength": len(self.data), "uri":
                                "data:application/octet-stream;base64,"
                                + base64.b64encode(self.data).decode()}]
        return self.doc


def weights_output(values: np.ndarray, interpolation: str, a: np.ndarray | None = None,
                   b: np.ndarray | None = None) -> np.ndarray:
    """A weights sampler's output (K·T or 3·K·T scalars, key-major)."""
    if interpolation == "CUBICSPLINE":
        return np.stack([a, values, b], axis=1).reshape(-1).astype(np.float32)
    return np.asarray(values, np.float32).reshape(-1)


def morph_doc(*, targets: int = 1, interpolation: str = "LINEAR",
              values: np.ndarray | None = None, tangents: tuple | None = None,
              skinned: bool = False, default_weights: list | None = None,
              animate: bool = True) -> dict:
    """The glTF dict of the grid with its targets and (where `animate`) a weights channel
    with keys at :data:`TIMES`; `values` (K, T), `tangents` (in, out) for CUBICSPLINE."""
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [],
           "meshes": [], "accessors": [], "bufferViews": []}
    blob = Blob(doc)
    attrs = {"POSITION": blob.accessor(BASE, "VEC3", min=BASE.min(0).tolist(),
                                       max=BASE.max(0).tolist())}
    target_list = [{"POSITION": blob.sparse(9, MOVED, DELTAS)}]
    if targets == 2:
        target_list.append({"POSITION": blob.accessor(DENSE_1, "VEC3",
                                                      min=DENSE_1.min(0).tolist(),
                                                      max=DENSE_1.max(0).tolist())})
    names = ["lift", "pinch"][:targets]
    weights = default_weights if default_weights is not None else [0.25, 0.5][:targets]
    mesh_node = {"name": "grid", "mesh": 0, "translation": [1.0, 2.0, 3.0]}
    if skinned:
        joints = np.array([[0, 1, 0, 0]] * 9, np.uint16)
        w = np.array([[1 - y / 2, y / 2, 0, 0] for y in BASE[:, 1]], np.float32)
        attrs["JOINTS_0"] = blob.accessor(joints, "VEC4", 5123)
        attrs["WEIGHTS_0"] = blob.accessor(w, "VEC4")
        ibm = np.stack([np.eye(4), np.eye(4)]).astype(np.float32)
        ibm[1, :3, 3] = [0.0, -1.0, 0.0]          # joint 1 sits at (0, 1, 0)
        ibm_acc = blob.accessor(ibm.transpose(0, 2, 1).reshape(2, 16), "MAT4")
        doc["nodes"] = [{"name": "hip", "children": [1], "translation": [0.5, 0.0, 0.0]},
                        {"name": "arm", "translation": [0.0, 1.0, 0.0]},
                        {"name": "grid", "mesh": 0, "skin": 0}]
        doc["skins"] = [{"joints": [0, 1], "inverseBindMatrices": ibm_acc}]
        doc["scenes"] = [{"nodes": [0, 2]}]
    else:
        doc["nodes"] = [mesh_node]
    attrs_prim = {"attributes": attrs, "indices": blob.accessor(TRIANGLES.reshape(-1),
                                                                "SCALAR", 5123),
                  "targets": target_list}
    doc["meshes"] = [{"name": "grid", "primitives": [attrs_prim], "weights": weights,
                      "extras": {"targetNames": names}}]
    if animate:
        if values is None:
            values = np.array([[0.0], [1.0], [0.5]] if targets == 1 else
                              [[0.0, 1.0], [1.0, 0.0], [0.5, 0.25]])
        a, b = tangents if tangents is not None else (None, None)
        time_acc = blob.accessor(TIMES, "SCALAR", min=[0.0], max=[float(TIMES[-1])])
        out_acc = blob.accessor(weights_output(values, interpolation, a, b), "SCALAR")
        mesh_node_index = 2 if skinned else 0
        samplers = [{"input": time_acc, "output": out_acc, "interpolation": interpolation}]
        channels = [{"sampler": 0, "target": {"node": mesh_node_index, "path": "weights"}}]
        if skinned:
            turn = Rotation.from_euler("z", [[0.0], [0.6], [-0.4]]).as_quat().astype(np.float32)
            samplers.append({"input": time_acc, "output": blob.accessor(turn, "VEC4")})
            channels.append({"sampler": 1, "target": {"node": 1, "path": "rotation"}})
        doc["animations"] = [{"name": "face", "samplers": samplers, "channels": channels}]
    return blob.finish()


def write(tmp_path: Path, doc: dict, name: str = "morph.gltf") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


# ------------------------------------------------------------------ the spec, by hand
def spec_weights(t: float, values: np.ndarray, interpolation: str, a=None, b=None,
                 times: np.ndarray = TIMES) -> np.ndarray:
    """glTF weights at time t from keys at `times` (clamped outside them); a, b the
    CUBICSPLINE in- and out-tangents."""
    times = np.asarray(times, np.float64)
    values = np.asarray(values, np.float64)
    if t <= times[0] or len(times) == 1:
        return values[0]
    if t >= times[-1]:
        return values[-1]
    k = int(np.searchsorted(times, t, side="right")) - 1
    h = times[k + 1] - times[k]
    u = (t - times[k]) / h
    if interpolation == "STEP":
        return values[k]
    if interpolation == "LINEAR":
        return (1 - u) * values[k] + u * values[k + 1]
    return ((2 * u**3 - 3 * u**2 + 1) * values[k] + h * (u**3 - 2 * u**2 + u) * b[k]
            + (-2 * u**3 + 3 * u**2) * values[k + 1] + h * (u**3 - u**2) * a[k + 1])


def spec_morphed(w: np.ndarray) -> np.ndarray:
    """base + Σ w_t δ_t of the grid, (9, 3)."""
    out = BASE.astype(np.float64)
    out[MOVED] += w[0] * DELTAS.astype(np.float64)
    if len(w) > 1:
        out += w[1] * DENSE_1.astype(np.float64)
    return out


def bones_vertices(asset: bones.Asset, t: float) -> np.ndarray:
    clip = asset.clips["face"]
    skin = asset.skins[0]
    world = bones.fk(asset.skeleton, clip.sample(t))
    weights = clip.sample_morphs(t).get(skin.morphs.mesh)
    return skin.deform(world, morph_weights=weights)


SAMPLE_TIMES = [0.0, 0.3, 1.0, 1.7, 2.2, 3.0, 4.5]


# ------------------------------------------------------------------ reading
def test_the_target_is_read_sparse_with_its_name_and_default_weight(tmp_path):
    asset = bones.load(write(tmp_path, morph_doc()))
    m = asset.skins[0].morphs
    assert m.names == ("lift",) and m.mesh == "grid" and m.vertex_count == 9
    np.testing.assert_array_equal(m.weights, [0.25])
    np.testing.assert_array_equal(m.indices, MOVED)          # only the moved vertices
    np.testing.assert_array_equal(m.offsets, [0, 4])
    np.testing.assert_array_equal(m.positions, DELTAS.astype(np.float64))
    dense = m.dense()
    assert dense.shape == (1, 9, 3) and np.count_nonzero(dense.any(axis=2)) == 4


def test_a_clip_that_animates_only_weights_has_its_real_duration(tmp_path):
    asset = bones.load(write(tmp_path, morph_doc()))
    clip = asset.clips["face"]
    assert clip.tracks == () and clip.duration == pytest.approx(3.0)
    (track,) = clip.morph_tracks
    assert track.mesh == "grid" and track.interpolation == "linear"


@pytest.mark.parametrize("interpolation", ["LINEAR", "STEP"])
@pytest.mark.parametrize("t", SAMPLE_TIMES)
def test_vertices_at_and_between_keys_follow_the_spec(tmp_path, interpolation, t):
    values = np.array([[0.0], [1.0], [0.5]])
    asset = bones.load(write(tmp_path, morph_doc(interpolation=interpolation)))
    node = Reference(tmp_path / "morph.gltf").world(0)
    morphed = spec_morphed(spec_weights(t, values, interpolation))
    want = morphed @ node[:3, :3].T + node[:3, 3]
    np.testing.assert_allclose(bones_vertices(asset, t), want, atol=TOL, rtol=0)


@pytest.mark.parametrize("t", SAMPLE_TIMES)
def test_cubicspline_weights_of_two_targets_follow_the_spec(tmp_path, t):
    """Two targets (one sparse, one dense), so the in/value/out triples of T = 2 weights
    per key must be taken apart in the spec's key-major order."""
    values = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.25]])
    a = np.array([[0.0, 0.0], [0.4, -1.0], [2.0, 0.5]])
    b = np.array([[1.5, -0.5], [-0.3, 0.2], [0.0, 0.0]])
    doc = morph_doc(targets=2, interpolation="CUBICSPLINE", values=values, tangents=(a, b))
    asset = bones.load(write(tmp_path, doc))
    track = asset.clips["face"].morph_tracks[0]
    assert track.interpolation == "cubicspline" and track.n_targets == 2
    w = spec_weights(t, values, "CUBICSPLINE", a, b)
    np.testing.assert_allclose(asset.clips["face"].sample_morphs(t)["grid"], w, atol=1e-6)
    node = Reference(tmp_path / "morph.gltf").world(0)
    want = spec_morphed(w) @ node[:3, :3].T + node[:3, 3]
    np.testing.assert_allclose(bones_vertices(asset, t), want, atol=TOL, rtol=0)


@pytest.mark.parametrize("t", [0.0, 0.5, 1.0, 2.5])
def test_morphs_come_before_skinning(tmp_path, t):
    """A skinned grid whose arm joint turns: v' = Σ_j w_j W_j IBM_j (base + w δ). Skinning
    first and adding the deltas after gives other vertices (the test could tell)."""
    path = write(tmp_path, morph_doc(skinned=True))
    asset = bones.load(path)
    ref = Reference(path)
    anim = ref.g.animations[0]
    world = np.stack([ref.world(j, anim, t) for j in (0, 1)])
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[1, :3, 3] = [0.0, -1.0, 0.0]
    mats = world @ ibm
    vw = np.array([[1 - y / 2, y / 2] for y in BASE[:, 1]], dtype=np.float32)
    blended = np.einsum("vj,jab->vab", vw.astype(np.float64), mats)
    w = spec_weights(t, np.array([[0.0], [1.0], [0.5]]), "LINEAR")
    morphed = spec_morphed(w)
    want = np.einsum("vab,vb->va", blended[:, :3, :3], morphed) + blended[:, :3, 3]
    got = bones_vertices(asset, t)
    np.testing.assert_allclose(got, want, atol=TOL, rtol=0)
    base = BASE.astype(np.float64)
    skinned_first = np.einsum("vab,vb->va", blended[:, :3, :3], base) + blended[:, :3, 3]
    skinned_first += morphed - base
    if t > 0:
        assert np.abs(got - skinned_first).max() > 1e-3


def test_default_weights_apply_without_an_animation(tmp_path):
    asset = bones.load(write(tmp_path, morph_doc(animate=False)))
    skin = asset.skins[0]
    node = Reference(tmp_path / "morph.gltf").world(0)
    want = spec_morphed(np.array([0.25])) @ node[:3, :3].T + node[:3, 3]
    got = skin.deform(bones.fk(asset.skeleton, asset.skeleton.rest_pose()))
    np.testing.assert_allclose(got, want, atol=TOL, rtol=0)


def test_node_weights_override_the_mesh_weights(tmp_path):
    doc = morph_doc(animate=False)
    doc["nodes"][0]["weights"] = [0.75]
    asset = bones.load(write(tmp_path, doc))
    np.testing.assert_array_equal(asset.skins[0].morphs.weights, [0.75])


# ------------------------------------------------------------------ Khronos sample models
def _dense_accessor(ref: Reference, i: int) -> np.ndarray:
    """An accessor as floats, sparse substitution included (independent of bones)."""
    a = ref.g.accessors[i]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[a.type]
    out = ref.accessor(i) if a.bufferView is not None else np.zeros((a.count, width))
    if a.sparse is not None:
        s = a.sparse
        iv, vv = ref.g.bufferViews[s.indices.bufferView], ref.g.bufferViews[s.values.bufferView]
        dt = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32}[s.indices.componentType]
        idx = np.frombuffer(ref.buffers[iv.buffer], dt, s.count,
                            (iv.byteOffset or 0) + (s.indices.byteOffset or 0))
        vals = np.frombuffer(ref.buffers[vv.buffer], np.float32, s.count * width,
                             (vv.byteOffset or 0) + (s.values.byteOffset or 0))
        out = out.copy()
        out[idx.astype(np.int64)] = vals.reshape(-1, width)
    return out


def _sample_weights(ref: Reference, sampler, t: float, count: int) -> np.ndarray:
    times = _dense_accessor(ref, sampler.input)[:, 0]
    out = _dense_accessor(ref, sampler.output).reshape(-1)
    cubic = sampler.interpolation == "CUBICSPLINE"
    keys = out.reshape(len(times), 3 if cubic else 1, count)
    return spec_weights(t, keys[:, 1 if cubic else 0], sampler.interpolation or "LINEAR",
                        keys[:, 0], keys[:, 2 if cubic else 0], times=times)


def check_against_spec(path: Path) -> int:
    """Every unskinned morphed mesh node of a file, at 7 times over its first clip, against
    base + Σ w δ from the file's accessors and the node's world matrix; the number of
    (primitive, time) pairs checked."""
    asset = bones.load(path)
    ref = Reference(path)
    anim = ref.g.animations[0] if ref.g.animations else None
    clip = next(iter(asset.clips.values()), None)
    duration = clip.duration if clip is not None else 0.0
    skins = iter(asset.skins)
    checked = 0
    for n, node in enumerate(ref.g.nodes):
        if node.mesh is None:
            continue
        mesh = ref.g.meshes[node.mesh]
        for prim in mesh.primitives:
            skin = next(skins)
            if node.skin is not None or not prim.targets:
                continue
            base = _dense_accessor(ref, prim.attributes.POSITION)
            deltas = np.stack([_dense_accessor(ref, tg["POSITION"]) for tg in prim.targets])
            size = np.ptp(base, axis=0).max()
            for t in np.linspace(0.0, duration, 7):
                w = np.array(getattr(node, "weights", None) or mesh.weights or [0.0] * len(deltas),
                             float)
                for ch in (anim.channels if anim else []):
                    if ch.target.node == n and ch.target.path == "weights":
                        w = _sample_weights(ref, anim.samplers[ch.sampler], t, len(deltas))
                world = ref.world(n, anim, t)
                want = (base + np.einsum("t,tvd->vd", w, deltas)) @ world[:3, :3].T \
                    + world[:3, 3]
                pose = clip.sample(t) if clip is not None else asset.skeleton.rest_pose()
                morph_w = clip.sample_morphs(t).get(skin.morphs.mesh) if clip else None
                got = skin.deform(bones.fk(asset.skeleton, pose), morph_weights=morph_w)
                np.testing.assert_allclose(got, want, atol=1e-6 * size, rtol=0)
                checked += 1
    return checked


@pytest.mark.parametrize("name", ["AnimatedMorphCube.glb", "MorphPrimitivesTest.glb",
                                  "MorphStressTest.glb"])
def test_khronos_morph_samples_follow_the_spec(name):
    assert check_against_spec(data_file("gltf", name)) > 0


@pytest.mark.parametrize("interpolation", ["STEP", "LINEAR", "CUBICSPLINE"])
def test_the_file_evaluator_agrees_on_written_files(tmp_path, interpolation):
    """The evaluator the sample models are checked with, on this module's own file and on
    that file as bones writes it (GLB)."""
    values = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.25]])
    tangents = (np.full((3, 2), 0.5), np.full((3, 2), -0.25))
    doc = morph_doc(targets=2, interpolation=interpolation, values=values,
                    tangents=tangents if interpolation == "CUBICSPLINE" else None)
    path = write(tmp_path, doc, "grid.gltf")
    assert check_against_spec(path) == 7
    bones.save(bones.load(path), tmp_path / "again.glb")
    assert check_against_spec(tmp_path / "again.glb") == 7


# ------------------------------------------------------------------ bad input
def _error(tmp_path: Path, doc: dict) -> str:
    with pytest.raises(FormatError) as e:
        bones.load(write(tmp_path, doc, "bad.gltf"))
    return str(e.value)


def test_a_target_of_another_vertex_count_names_mesh_and_target(tmp_path):
    doc = morph_doc(targets=2)
    doc["accessors"][doc["meshes"][0]["primitives"][0]["targets"][1]["POSITION"]]["count"] = 8
    message = _error(tmp_path, doc)
    assert "mesh 0" in message and "'pinch'" in message
    assert "meshes[0].primitives[0].targets[1]" in message and "bad.gltf" in message
    assert "8 elements" in message and "9" in message


def test_a_sparse_target_of_another_count_is_refused(tmp_path):
    doc = morph_doc()
    doc["accessors"][doc["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]]["count"] = 10
    message = _error(tmp_path, doc)
    assert "targets[0]" in message and "'lift'" in message and "count" in message


def test_more_weights_than_targets_names_the_mesh(tmp_path):
    doc = morph_doc(default_weights=[0.1, 0.2])
    message = _error(tmp_path, doc)
    assert "meshes[0].weights" in message and "1 numbers" in message


def test_weights_on_a_mesh_without_targets_are_refused(tmp_path):
    doc = morph_doc(animate=False, default_weights=[0.5])
    del doc["meshes"][0]["primitives"][0]["targets"]
    message = _error(tmp_path, doc)
    assert "meshes[0].weights" in message and "no morph targets" in message


def test_a_weight_track_on_a_mesh_without_targets_is_refused(tmp_path):
    doc = morph_doc()
    del doc["meshes"][0]["primitives"][0]["targets"]
    del doc["meshes"][0]["weights"]
    message = _error(tmp_path, doc)
    assert "animations[0].channels[0]" in message and "'grid'" in message
    assert "no morph targets" in message


def test_nan_deltas_are_refused_naming_the_target(tmp_path):
    doc = morph_doc()
    view = doc["accessors"][doc["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]][
        "sparse"]["values"]["bufferView"]
    raw = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",")[1]))
    start = doc["bufferViews"][view]["byteOffset"]
    raw[start + 12: start + 16] = np.float32(np.nan).tobytes()    # vertex 4's x
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(
        bytes(raw)).decode()
    message = _error(tmp_path, doc)
    assert "'lift'" in message and "not finite" in message and "vertex 4" in message


def test_dense_nan_deltas_are_refused_naming_the_target(tmp_path):
    doc = morph_doc(targets=2)
    view = doc["accessors"][doc["meshes"][0]["primitives"][0]["targets"][1]["POSITION"]][
        "bufferView"]
    raw = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",")[1]))
    start = doc["bufferViews"][view]["byteOffset"]
    raw[start: start + 4] = np.float32(np.inf).tobytes()
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(
        bytes(raw)).decode()
    message = _error(tmp_path, doc)
    assert "'pinch'" in message and "not finite" in message


def test_weight_keys_of_another_target_count_are_refused(tmp_path):
    doc = morph_doc(values=np.array([[0.0], [1.0], [0.5]]))
    doc["meshes"][0]["primitives"][0]["targets"].append(
        doc["meshes"][0]["primitives"][0]["targets"][0])
    doc["meshes"][0]["weights"] = [0.0, 0.0]
    doc["meshes"][0]["extras"]["targetNames"] = ["a", "b"]
    message = _error(tmp_path, doc)
    assert "animation 0 sampler 0" in message and "2 morph targets" in message


def test_sparse_indices_out_of_order_are_refused(tmp_path):
    doc = morph_doc()
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]]
    view = acc["sparse"]["indices"]["bufferView"]
    raw = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",")[1]))
    start = doc["bufferViews"][view]["byteOffset"]
    raw[start: start + 8] = np.array([4, 1], np.uint32).tobytes()
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(
        bytes(raw)).decode()
    message = _error(tmp_path, doc)
    assert "strictly" in message and "'lift'" in message


def test_primitives_with_different_target_counts_are_refused(tmp_path):
    doc = morph_doc(animate=False)
    prim = doc["meshes"][0]["primitives"][0]
    doc["meshes"][0]["primitives"].append({**prim, "targets": []})
    message = _error(tmp_path, doc)
    assert "mesh 0" in message and "[1, 0]" in message


def test_target_names_of_another_count_warn_and_are_not_used(tmp_path):
    doc = morph_doc(animate=False)
    doc["meshes"][0]["extras"]["targetNames"] = ["a", "b"]
    with pytest.warns(bones.FormatWarning, match="targetNames"):
        asset = bones.load(write(tmp_path, doc))
    assert asset.skins[0].morphs.names == ("target0",)
    assert any("targetNames" in w for w in asset.warnings)
    with pytest.raises(FormatError, match="targetNames"):
        bones.load(write(tmp_path, doc, "strict.gltf"), strict=True)


def test_target_attributes_bones_does_not_morph_are_named_in_a_warning(tmp_path):
    doc = morph_doc(targets=2, animate=False)
    target = doc["meshes"][0]["primitives"][0]["targets"][1]
    target["TEXCOORD_0"] = target["POSITION"]       # any accessor: it is not read
    with pytest.warns(bones.FormatWarning, match="TEXCOORD_0"):
        asset = bones.load(write(tmp_path, doc))
    (warning,) = [w for w in asset.warnings if "TEXCOORD_0" in w]
    assert "mesh 0 primitive 0" in warning and "'pinch'" in warning
    assert "'lift'" not in warning
    np.testing.assert_allclose(asset.skins[0].morphs.dense()[1], DENSE_1)


def _second_instance(doc: dict, own_mesh: bool, values: np.ndarray) -> dict:
    """`doc` (:func:`morph_doc`, one node) with a second node 5 units along x showing the
    grid (the same mesh, or a copy of it of the same name) whose weights channel has its
    own keys `values` (K, 1), in a second buffer."""
    doc = json.loads(json.dumps(doc))
    if own_mesh:
        doc["meshes"].append(json.loads(json.dumps(doc["meshes"][0])))
    doc["nodes"].append({"name": "grid2", "mesh": len(doc["meshes"]) - 1,
                         "translation": [6.0, 2.0, 3.0]})
    doc["scenes"][0]["nodes"].append(1)
    raw = np.asarray(values, np.float32).reshape(-1).tobytes()
    doc["buffers"].append({"byteLength": len(raw), "uri": "data:application/octet-stream;"
                           "base64," + base64.b64encode(raw).decode()})
    doc["bufferViews"].append({"buffer": 1, "byteOffset": 0, "byteLength": len(raw)})
    doc["accessors"].append({"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5126,
                             "count": len(raw) // 4, "type": "SCALAR"})
    anim = doc["animations"][0]
    anim["samplers"].append({"input": anim["samplers"][0]["input"],
                             "output": len(doc["accessors"]) - 1})
    anim["channels"].append({"sampler": 1, "target": {"node": 1, "path": "weights"}})
    return doc


@pytest.mark.parametrize("own_mesh", [False, True], ids=["shared-mesh", "same-name"])
def test_each_node_keeps_its_own_weights(tmp_path, own_mesh):
    """Two nodes showing one mesh, or two meshes of one name, each animated: each skin's
    weights follow its own node's channel, also after writing the asset as .glb."""
    first, second = np.array([[0.0], [1.0], [0.5]]), np.array([[1.0], [0.0], [0.25]])
    path = write(tmp_path, _second_instance(morph_doc(values=first), own_mesh, second))
    for asset in (bones.load(path), None):
        if asset is None:
            bones.save(bones.load(path), tmp_path / "two.glb")
            asset = bones.load(tmp_path / "two.glb")
        clip = asset.clips["face"]
        a, b = asset.skins
        assert a.morphs.mesh != b.morphs.mesh
        assert {t.mesh for t in clip.morph_tracks} == {a.morphs.mesh, b.morphs.mesh}
        for t in SAMPLE_TIMES:
            got = clip.sample_morphs(t)
            np.testing.assert_allclose(got[a.morphs.mesh], spec_weights(t, first, "LINEAR"))
            np.testing.assert_allclose(got[b.morphs.mesh], spec_weights(t, second, "LINEAR"))
            world = bones.fk(asset.skeleton, clip.sample(t))
            np.testing.assert_allclose(
                b.deform(world, morph_weights=got[b.morphs.mesh]),
                spec_morphed(spec_weights(t, second, "LINEAR")) + np.array([6.0, 2.0, 3.0]),
                atol=TOL)


def test_a_mesh_on_one_node_is_keyed_by_its_name(tmp_path):
    asset = bones.load(write(tmp_path, morph_doc()))
    assert asset.skins[0].morphs.mesh == "grid"
    assert [t.mesh for t in asset.clips["face"].morph_tracks] == ["grid"]
