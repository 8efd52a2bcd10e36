"""Reading glTF 2.0 (.gltf with external or base64 buffers, and .glb) into an Asset.

pygltflib reads the container (GLB chunks, JSON); everything bones takes from it is checked
here, following the specification:

- **Nodes** become bones, every node of the file (all scenes and nodes outside any scene),
  in file order where that is already parent-first, else depth-first from the roots. A
  node's TRS or matrix is its rest transform (a matrix with shear gives a warning and its
  nearest TRS). A node with two parents, a cycle or a child index out of range is a
  FormatError naming the node. Names lose their white space; a missing or repeated name
  gets ``node<i>``. Nodes that only carry a skinned mesh (no children, no joint of any skin)
  are not bones: a skinned mesh ignores its node's transform.
- **Skins and meshes** become :class:`bones.Skin` objects, one per triangle primitive:
  JOINTS_n / WEIGHTS_n (u8/u16 joints, float or normalised u8/u16 weights) of every set
  merged, renormalised after quantisation, joint indices mapped to skeleton bone ids,
  inverse bind matrices (identity where the skin gives none) placed at those bones. A mesh
  without a skin follows its node rigidly (weight 1 on the node's bone). Normals, triangles,
  TEXCOORD_0, COLOR_0 and the base colour texture (RGBA) are kept. Morph target default
  weights, and animations of them, are read into ``asset.extras["gltf"]``.
- **Animations** become one :class:`bones.Clip` each, named as in the file: translation /
  rotation / scale channels with STEP, LINEAR (slerp for rotations) or CUBICSPLINE (cubic
  Hermite with the file's tangents, scaled by the segment duration), clamped outside the
  key range.
- What bones wrote under the document's ``extras.bones`` (other formats' extras, such as
  BVH channel orders) comes back into ``asset.extras``.
"""

from __future__ import annotations

import io
import json
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.anim import Clip, Track
from bones.errors import Diagnostics, FormatError
from bones.io.asset import Asset
from bones.io.gltf.data import BinaryData, is_int
from bones.math.transform import compose, decompose
from bones.skeleton.skeleton import Skeleton
from bones.skin import Skin

_INTERPOLATION = {"STEP": "step", "LINEAR": "linear", "CUBICSPLINE": "hermite"}
_PATHS = {"translation": ("translation", 3), "rotation": ("rotation", 4),
          "scale": ("scale", 3)}
_FLOAT = (5126,)
_ROTATION_COMPONENTS = (5126, 5120, 5121, 5122, 5123)


@dataclass
class GltfExtras:
    """What bones keeps from a glTF file beyond skeleton, clips and skins.

    morph_weights: mesh name -> default morph target weights (W,); morph_animations: clip
    name -> the node's bone name, or for a skinned-mesh node outside the skeleton its mesh's
    name as in morph_weights -> (times (K,), weights (K*, W), interpolation); scenes:
    (name, root bone names) per scene; default_scene: its index or None.
    """

    morph_weights: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    morph_animations: dict[str, dict[str, tuple]] = field(default_factory=dict)
    scenes: list[tuple[str, tuple[str, ...]]] = field(default_factory=list)
    default_scene: int | None = None


class JsonView:
    """Attribute access to a glTF JSON object, with pygltflib's field names (the JSON keys);
    a missing key reads as None. Nested objects are views too, made once."""

    __slots__ = ("_d",)

    def __init__(self, d: dict) -> None:
        self._d = {k: _wrap(v) for k, v in d.items()}

    def __getattr__(self, name: str) -> Any:
        return self._d.get(name)

    def fields(self) -> dict[str, Any]:
        """The object's keys and values."""
        return dict(self._d)


def _wrap(v: Any) -> Any:
    if isinstance(v, dict):
        return JsonView(v)
    if isinstance(v, list):
        return [_wrap(x) for x in v]
    return v


_GLB_JSON, _GLB_BIN = 0x4E4F534A, 0x004E4942


def _glb_chunks(path: Path, data: bytes) -> tuple[bytes, bytes | None]:
    """The JSON and BIN chunks of a GLB file, checked against the header's lengths."""
    if len(data) < 20:
        raise FormatError(f"GLB header needs 20 bytes, the file has {len(data)}", path)
    version, length = struct.unpack_from("<II", data, 4)
    if version != 2:
        raise FormatError(f"GLB version must be 2, got {version}", path)
    if length > len(data):
        raise FormatError(f"GLB header says {length} bytes, the file has {len(data)} "
                          "(truncated?)", path)
    chunks: list[tuple[int, bytes]] = []
    pos = 12
    while pos + 8 <= length:
        size, kind = struct.unpack_from("<II", data, pos)
        if pos + 8 + size > length:
            raise FormatError(f"GLB chunk {len(chunks)} at byte {pos} says {size} bytes, "
                              f"only {length - pos - 8} remain", path)
        chunks.append((kind, data[pos + 8: pos + 8 + size]))
        pos += 8 + size
    if not chunks or chunks[0][0] != _GLB_JSON:
        raise FormatError("GLB: the first chunk must be JSON", path)
    blob = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == _GLB_BIN else None
    return chunks[0][1], blob


def load_container(path: Path, data: bytes) -> tuple[JsonView, bytes | None]:
    """The glTF JSON (as a :class:`JsonView`) and the GLB binary chunk (None for .gltf).

    pygltflib writes bones' files; reading decodes the JSON directly, because pygltflib's
    dataclass decoding takes seconds on files with thousands of objects (RecursiveSkeletons)
    and accepts values of any type, which bones checks itself.
    """
    text, blob = _glb_chunks(path, data) if data[:4] == b"glTF" else (data, None)
    try:
        doc = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise FormatError(f"the glTF JSON does not parse ({e})"[:300], path) from None
    if not isinstance(doc, dict):
        raise FormatError("the glTF JSON must be an object", path)
    gltf = JsonView(doc)
    asset = gltf.asset
    version = asset.version if isinstance(asset, JsonView) else None
    if not isinstance(version, str) or not version.startswith("2."):
        raise FormatError(f"asset.version must be '2.x', got {version!r}", path)
    for name in ("nodes", "scenes", "skins", "meshes", "accessors", "bufferViews", "buffers",
                 "animations", "materials", "textures", "images"):
        items = getattr(gltf, name)
        if items is not None and (not isinstance(items, list)
                                  or not all(isinstance(x, JsonView) for x in items)):
            raise FormatError(f"{name} must be a list of objects", path)
    _check_nesting(gltf, path)
    required = gltf.extensionsRequired or []
    if not isinstance(required, list):
        raise FormatError("extensionsRequired must be a list", path)
    geometry = sorted(str(e) for e in required if e in _GEOMETRY_EXTENSIONS)
    if geometry:
        raise FormatError(f"the file requires {', '.join(geometry)}, which bones cannot "
                          "decode (its meshes are compressed or quantised)", path)
    return gltf, blob


#: Required extensions that change how geometry is stored: bones cannot read those files.
#: Other required extensions (materials, lights...) do not touch what bones reads.
_GEOMETRY_EXTENSIONS = ("KHR_draco_mesh_compression", "EXT_meshopt_compression",
                        "KHR_mesh_quantization")


#: (top-level list, field, "object" | "objects" | "list") of the nested values bones reads.
_NESTED = (("nodes", "children", "list"), ("nodes", "weights", "list"),
           ("scenes", "nodes", "list"), ("skins", "joints", "list"),
           ("meshes", "primitives", "objects"), ("meshes", "weights", "list"),
           ("animations", "samplers", "objects"), ("animations", "channels", "objects"),
           ("materials", "pbrMetallicRoughness", "object"), ("accessors", "sparse", "object"))
_DEEPER = (("primitives", "attributes", "object"), ("primitives", "targets", "list"),
           ("channels", "target", "object"), ("pbrMetallicRoughness", "baseColorTexture",
                                              "object"),
           ("sparse", "indices", "object"), ("sparse", "values", "object"))


def _kind_ok(value: Any, kind: str) -> bool:
    if value is None:
        return True
    if kind == "object":
        return isinstance(value, JsonView)
    if kind == "objects":
        return isinstance(value, list) and all(isinstance(v, JsonView) for v in value)
    return isinstance(value, list)


def _check_nesting(gltf: JsonView, path: Path) -> None:
    """Objects where objects belong and lists where lists do, before anything reads them."""
    children: dict[str, list[tuple[str, Any]]] = {}
    for top, key, kind in _NESTED:
        for i, item in enumerate(getattr(gltf, top) or []):
            value = getattr(item, key)
            if not _kind_ok(value, kind):
                what = {"object": "an object", "objects": "a list of objects",
                        "list": "a list"}[kind]
                raise FormatError(f"{top[:-1]} {i}: {key} must be {what}", path)
            if value is not None:
                children.setdefault(key, []).extend(
                    (f"{top[:-1]} {i} {key}", v) for v in (value if isinstance(value, list)
                                                          else [value]))
    for parent, key, kind in _DEEPER:
        for where, item in children.get(parent, []):
            if isinstance(item, JsonView) and not _kind_ok(getattr(item, key), kind):
                raise FormatError(f"{where}: {key} must be an {kind}" if kind == "object"
                                  else f"{where}: {key} must be a list", path)


class _Reader:
    def __init__(self, path: Path, strict: bool) -> None:
        self.path = path
        self.diag = Diagnostics(path, strict)
        self.gltf, blob = load_container(path, path.read_bytes())
        self.data = BinaryData(path, self.gltf, blob)
        self.nodes = self.gltf.nodes or []
        self.extras = GltfExtras()

    def error(self, message: str) -> FormatError:
        return self.data.error(message)

    # ---------------------------------------------------------------------- nodes
    def _parents(self) -> NDArray[np.int64]:
        parents = np.full(len(self.nodes), -1, dtype=np.int64)
        for i, node in enumerate(self.nodes):
            for c in node.children or []:  # a list: load_container checked
                self.data.index(c, self.nodes, "node", f"node {i} children")
                if parents[c] >= 0:
                    raise self.error(f"node {c} has two parents (nodes {parents[c]} and {i})")
                if c == i:
                    raise self.error(f"node {i} is its own child (a cycle)")
                parents[c] = i
        return parents

    def _order(self, parents: NDArray[np.int64]) -> NDArray[np.int64]:
        """Node indices parent first: file order where it already is, else depth-first."""
        n = len(parents)
        if np.all(parents < np.arange(n)):
            return np.arange(n)
        kids: list[list[int]] = [[] for _ in range(n)]
        for i in range(n):
            if parents[i] >= 0:
                kids[parents[i]].append(i)
        order: list[int] = []
        stack = [int(r) for r in np.flatnonzero(parents < 0)][::-1]
        while stack:
            i = stack.pop()
            order.append(i)
            stack.extend(reversed(kids[i]))
        if len(order) < n:
            stuck = sorted(set(range(n)) - set(order))[0]
            raise self.error(f"node {stuck} is in a cycle of children (it is its own "
                             "ancestor)")
        return np.array(order, dtype=np.int64)

    def _vector(self, value: Any, size: int, default: list[float], what: str) -> NDArray:
        if value is None:
            return np.array(default, dtype=np.float64)
        if not isinstance(value, list) or len(value) != size or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise self.error(f"{what} must be {size} numbers, got {value!r}"[:200])
        out = np.array(value, dtype=np.float64)
        if not np.all(np.isfinite(out)):
            raise self.error(f"{what} is not finite")
        return out

    def _trs(self, i: int) -> tuple[NDArray, NDArray, NDArray]:
        node = self.nodes[i]
        if node.matrix is not None:
            m = self._vector(node.matrix, 16, [], f"node {i} matrix").reshape(4, 4).T
            if not np.allclose(m[3], [0, 0, 0, 1]):
                raise self.error(f"node {i}: matrix last row must be 0 0 0 1, got {m[3]}")
            with np.errstate(over="ignore", invalid="ignore"):  # huge values: checked below
                t, r, s = decompose(m)
                det = np.linalg.det(m[:3, :3])
                exact = np.allclose(compose(t, r, s), m, atol=1e-6)
            if not (np.all(np.isfinite(t)) and np.all(np.isfinite(s))):
                raise self.error(f"node {i}: matrix does not decompose into a finite "
                                 "translation and scale (values too large for a double)")
            if det == 0 or not exact:
                self.diag.warn(f"node {i}: matrix has shear or is singular; its nearest "
                               "rotation and scale are used")
                if not np.all(np.isfinite(r)) or det == 0:
                    r = np.array([1.0, 0, 0, 0])
            return t, r, s
        t = self._vector(node.translation, 3, [0, 0, 0], f"node {i} translation")
        xyzw = self._vector(node.rotation, 4, [0, 0, 0, 1], f"node {i} rotation")
        norm = np.linalg.norm(xyzw)
        if not 0.9 < norm < 1.1:
            raise self.error(f"node {i}: rotation {xyzw.tolist()} is not a unit quaternion")
        s = self._vector(node.scale, 3, [1, 1, 1], f"node {i} scale")
        if abs(norm - 1.0) > 1e-12:
            xyzw = xyzw / norm
        return t, np.roll(xyzw, 1), s

    def _mesh_only(self, parents: NDArray[np.int64]) -> set[int]:
        joints = {j for skin in self.gltf.skins or [] for j in (skin.joints or [])
                  if is_int(j)}
        has_kids = set(int(p) for p in parents if p >= 0)
        return {i for i, n in enumerate(self.nodes)
                if n.mesh is not None and n.skin is not None and i not in joints
                and i not in has_kids}

    def skeleton(self) -> tuple[Skeleton, dict[int, int]]:
        """The skeleton and the map from node index to bone id."""
        parents = self._parents()
        mesh_only = self._mesh_only(parents)
        order = [int(i) for i in self._order(parents) if int(i) not in mesh_only]
        bone_of = {node: b for b, node in enumerate(order)}
        names: list[str] = []
        taken: set[str] = set()
        for node in order:
            raw = self.nodes[node].name
            name = re.sub(r"\s+", "_", raw.strip()) if isinstance(raw, str) else ""
            if not name or name in taken:
                name = f"node{node}" if not name else f"{name}_node{node}"
            while name in taken:
                name += "_"
            taken.add(name)
            names.append(name)
        trs = [self._trs(n) for n in order]
        try:
            skeleton = Skeleton(
                names, [bone_of[int(parents[n])] if parents[n] >= 0 else -1 for n in order],
                dim=3, rest_translation=np.array([t for t, _, _ in trs]).reshape(-1, 3),
                rest_rotation=np.array([r for _, r, _ in trs]).reshape(-1, 4),
                rest_scale=np.array([s for _, _, s in trs]).reshape(-1, 3))
        except ValueError as e:  # a Skeleton rule the node checks above did not foresee
            raise self.error(f"nodes: {e}") from None
        return skeleton, bone_of

    def scenes(self, skeleton: Skeleton, bone_of: dict[int, int]) -> None:
        for k, scene in enumerate(self.gltf.scenes or []):
            roots = []
            for n in scene.nodes or []:
                self.data.index(n, self.nodes, "node", f"scene {k} nodes")
                if n in bone_of:
                    roots.append(skeleton.names[bone_of[n]])
            self.extras.scenes.append((scene.name or f"scene{k}", tuple(roots)))
        if self.gltf.scene is not None:
            self.extras.default_scene = self.data.index(self.gltf.scene, self.gltf.scenes,
                                                        "scene", "scene")

    # ---------------------------------------------------------------------- skins
    def _skin_binding(self, k: int, n_bones: int, bone_of: dict[int, int]
                      ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Bone id of each of skin k's joints, and the (J, 4, 4) inverse bind matrices."""
        skin = self.data.gltf.skins[k]
        joints = skin.joints
        if not isinstance(joints, list) or not joints:
            raise self.error(f"skin {k}: joints must be a non-empty list of node indices")
        for j in joints:
            self.data.index(j, self.nodes, "node", f"skin {k} joints")
            if j not in bone_of:
                raise self.error(f"skin {k}: joint node {j} carries a skinned mesh")
        if len(set(joints)) != len(joints):
            raise self.error(f"skin {k}: a node is listed twice in joints")
        if skin.skeleton is not None:
            self.data.index(skin.skeleton, self.nodes, "node", f"skin {k} skeleton")
        ids = np.array([bone_of[j] for j in joints], dtype=np.int64)
        bind = np.broadcast_to(np.eye(4), (n_bones, 4, 4)).copy()
        if skin.inverseBindMatrices is not None:
            m = self.data.accessor(skin.inverseBindMatrices, f"skin {k} inverseBindMatrices",
                                   types=("MAT4",), components=_FLOAT)
            if len(m) < len(joints):
                raise self.error(f"skin {k}: inverseBindMatrices has {len(m)} matrices for "
                                 f"{len(joints)} joints")
            bind[ids] = m[: len(joints)].reshape(-1, 4, 4).transpose(0, 2, 1)
        return ids, bind

    def _influences(self, prim: Any, where: str, count: int, joint_bones: NDArray[np.int64]
                    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        attrs = self._attributes(prim, where)
        sets = sorted(int(k[7:]) for k in attrs if re.fullmatch(r"JOINTS_\d+", k)
                      and attrs[k] is not None)
        if not sets:
            raise self.error(f"{where}: a skinned mesh needs JOINTS_0 and WEIGHTS_0")
        ids, weights = [], []
        for s in sets:
            if attrs.get(f"WEIGHTS_{s}") is None:
                raise self.error(f"{where}: JOINTS_{s} without WEIGHTS_{s}")
            j = self.data.accessor(attrs[f"JOINTS_{s}"], f"{where} JOINTS_{s}",
                                   types=("VEC4",), components=(5121, 5123), normalize=False)
            w = self.data.accessor(attrs[f"WEIGHTS_{s}"], f"{where} WEIGHTS_{s}",
                                   types=("VEC4",), components=(5126, 5121, 5123))
            if not np.issubdtype(w.dtype, np.floating):
                raise self.error(f"{where}: WEIGHTS_{s} as integers must be normalized")
            for name, arr in ((f"JOINTS_{s}", j), (f"WEIGHTS_{s}", w)):
                if len(arr) != count:
                    raise self.error(f"{where}: {name} has {len(arr)} elements, POSITION "
                                     f"{count}")
            neg = np.argwhere(w < 0)
            if neg.size:
                v = int(neg[0, 0])
                raise self.error(f"{where}: WEIGHTS_{s} (accessor {attrs[f'WEIGHTS_{s}']}) "
                                 f"vertex {v}: weight {w[v, neg[0, 1]]} is negative")
            used = w > 0
            bad = np.argwhere(used & (j >= len(joint_bones)))
            if bad.size:
                v = int(bad[0, 0])
                raise self.error(f"{where}: JOINTS_{s} vertex {v}: joint {int(j[v, bad[0, 1]])}"
                                 f" is out of range (the skin has {len(joint_bones)} joints)")
            ids.append(np.where(used, joint_bones[np.minimum(j, len(joint_bones) - 1)], -1))
            weights.append(np.where(used, w, 0.0))
        bone_ids, w = np.concatenate(ids, axis=1), np.concatenate(weights, axis=1)
        total = w.sum(axis=1)
        zero = np.flatnonzero(total <= 0)
        if zero.size:
            raise self.error(f"{where}: vertex {int(zero[0])} has all weights zero")
        return bone_ids, w / total[:, None]

    def _attributes(self, prim: Any, where: str) -> dict[str, Any]:
        if not isinstance(prim, JsonView) or not isinstance(prim.attributes, JsonView):
            raise self.error(f"{where}: attributes must be an object")
        return prim.attributes.fields()

    def _texture(self, prim: Any, where: str) -> NDArray[np.uint8] | None:
        if prim.material is None:
            return None
        mat = self.gltf.materials[self.data.index(prim.material, self.gltf.materials,
                                                  "material", where)]
        pbr = mat.pbrMetallicRoughness
        info = pbr.baseColorTexture if pbr is not None else None
        if info is None or info.index is None:
            return None
        tex = self.gltf.textures[self.data.index(info.index, self.gltf.textures, "texture",
                                                 f"material {prim.material}")]
        if tex.source is None:
            return None
        k = self.data.index(tex.source, self.gltf.images, "image", f"texture {info.index}")
        image = self.gltf.images[k]
        if image.bufferView is not None:
            raw = bytes(self.data.view(image.bufferView, f"image {k}")[0])
        else:
            raw = self.data.uri_bytes(image.uri, f"image {k}")
        from PIL import Image, UnidentifiedImageError

        try:
            with Image.open(io.BytesIO(raw)) as im:
                return np.asarray(im.convert("RGBA"), dtype=np.uint8)
        except (UnidentifiedImageError, Image.DecompressionBombError, OSError,
                ValueError) as e:
            raise self.error(f"image {k}: cannot decode ({e})") from None

    def _primitive(self, node: int, mesh_index: int, p: int, prim: Any, skeleton: Skeleton,
                   bone_of: dict[int, int], binding: tuple | None) -> Skin | None:
        where = f"mesh {mesh_index} primitive {p}"
        mode = 4 if prim.mode is None else prim.mode
        if mode != 4:
            self.diag.warn(f"{where}: mode {mode} is not triangles; skipped")
            return None
        attrs = self._attributes(prim, where)
        if attrs.get("POSITION") is None:
            raise self.error(f"{where}: POSITION is required")
        pos = self.data.accessor(attrs["POSITION"], f"{where} POSITION", types=("VEC3",),
                                 components=_FLOAT)
        count = len(pos)
        tri = None
        if prim.indices is not None:
            idx = self.data.accessor(prim.indices, f"{where} indices", types=("SCALAR",),
                                     components=(5121, 5123, 5125))[:, 0].astype(np.int64)
            if idx.size % 3:
                raise self.error(f"{where}: {idx.size} indices are not whole triangles")
            if idx.size and idx.max() >= count:
                raise self.error(f"{where}: index {int(idx.max())} >= vertex count {count}")
            tri = idx.reshape(-1, 3)
        elif count % 3 == 0:
            tri = np.arange(count).reshape(-1, 3)
        optional: dict[str, Any] = {}
        for key, name, types in (("NORMAL", "normals", ("VEC3",)), ("TEXCOORD_0", "uv",
                                 ("VEC2",)), ("COLOR_0", "colors", ("VEC3", "VEC4"))):
            if attrs.get(key) is not None:
                arr = self.data.accessor(attrs[key], f"{where} {key}", types=types,
                                         components=(5126, 5121, 5123))
                if len(arr) != count or not np.issubdtype(arr.dtype, np.floating):
                    raise self.error(f"{where}: {key} must have {count} float or normalized "
                                     "elements")
                optional[name] = arr
        if binding is None:
            ids = np.full((count, 1), bone_of[node], dtype=np.int64)
            weights = np.ones((count, 1))
            bind = np.broadcast_to(np.eye(4), (skeleton.n_bones, 4, 4))
        else:
            ids, weights = self._influences(prim, where, count, binding[0])
            bind = binding[1]
        mesh = self.gltf.meshes[mesh_index]
        name = f"{mesh.name or f'mesh{mesh_index}'}" + (f".{p}" if len(mesh.primitives) > 1
                                                         else "")
        try:
            return Skin(pos, ids, weights, bind, triangles=tri,
                        texture=self._texture(prim, where), name=name, **optional)
        except ValueError as e:
            raise self.error(f"{where}: {e}") from None

    def skins(self, skeleton: Skeleton, bone_of: dict[int, int]) -> list[Skin]:
        out: list[Skin] = []
        bindings: dict[int, tuple] = {}
        for i, node in enumerate(self.nodes):
            if node.mesh is None:
                continue
            m = self.data.index(node.mesh, self.gltf.meshes, "mesh", f"node {i}")
            binding = None
            if node.skin is not None:
                k = self.data.index(node.skin, self.gltf.skins, "skin", f"node {i}")
                if k not in bindings:
                    bindings[k] = self._skin_binding(k, skeleton.n_bones, bone_of)
                binding = bindings[k]
            elif i not in bone_of:
                continue
            mesh = self.gltf.meshes[m]
            prims = mesh.primitives
            if not isinstance(prims, list) or not prims:
                raise self.error(f"mesh {m}: primitives must be a non-empty list")
            targets = max(len(p.targets or []) for p in prims)
            if targets:
                weights = node.weights if node.weights is not None else mesh.weights
                w = self.data_weights(weights, targets, f"mesh {m} weights")
                self.extras.morph_weights[mesh.name or f"mesh{m}"] = w
            for p, prim in enumerate(prims):
                skin = self._primitive(i, m, p, prim, skeleton, bone_of, binding)
                if skin is not None:
                    out.append(skin)
        return out

    def data_weights(self, weights: Any, targets: int, where: str) -> NDArray[np.float64]:
        if weights is None:
            return np.zeros(targets)
        return self._vector(weights, targets, [], where)

    # ---------------------------------------------------------------------- animations
    def _sampler(self, anim: Any, a: int, s: Any, path: str, width: int
                 ) -> tuple[NDArray, NDArray, str, NDArray | None, NDArray | None]:
        where = f"animation {a} sampler {s}"
        s = self.data.index(s, anim.samplers, "sampler", f"animation {a} channel")
        sampler = anim.samplers[s]
        interp = sampler.interpolation or "LINEAR"
        if not isinstance(interp, str) or interp not in _INTERPOLATION:
            raise self.error(f"{where}: interpolation must be STEP, LINEAR or CUBICSPLINE, "
                             f"got {interp!r}")
        times = self.data.accessor(sampler.input, f"{where} input", types=("SCALAR",),
                                   components=_FLOAT)[:, 0]
        if times.size == 0:
            raise self.error(f"{where}: input has no keys")
        if np.any(np.diff(times) <= 0) or times[0] < 0:
            k = int(np.flatnonzero(np.diff(times) <= 0)[0] + 1) if np.any(
                np.diff(times) <= 0) else 0
            raise self.error(f"{where}: input times must be >= 0 and strictly increasing "
                             f"(key {k}: {times[k]})")
        comps = _ROTATION_COMPONENTS if path == "rotation" else _FLOAT
        types = ("VEC4",) if path == "rotation" else ("VEC3",) if width == 3 else ("SCALAR",)
        out = self.data.accessor(sampler.output, f"{where} output", types=types,
                                 components=comps if path != "weights" else None)
        if not np.issubdtype(out.dtype, np.floating):
            raise self.error(f"{where}: integer output must be normalized")
        per_key = 3 if interp == "CUBICSPLINE" else 1
        values = out.reshape(-1) if path == "weights" else out
        rows = len(values) // (per_key * len(times)) if path == "weights" else width
        if path == "weights":
            if len(values) % (per_key * len(times)):
                raise self.error(f"{where}: output size {len(values)} is not a multiple of "
                                 f"{per_key} × {len(times)} keys")
            values = values.reshape(len(times) * per_key, rows)
        elif len(values) != per_key * len(times):
            raise self.error(f"{where}: output has {len(values)} elements for {len(times)} "
                             f"keys ({per_key} per key for {interp})")
        if per_key == 3:
            v3 = values.reshape(len(times), 3, -1)
            return times, v3[:, 1], interp, v3[:, 0], v3[:, 2]
        return times, values, interp, None, None

    def _morph_key(self, n: int, skeleton: Skeleton, bone_of: dict[int, int]) -> str | None:
        """Where a weights channel on node n is kept: its bone's name, or its mesh's name for
        a node outside the skeleton (None for a node with neither)."""
        if n in bone_of:
            return skeleton.names[bone_of[n]]
        m = self.nodes[n].mesh
        if m is None:
            return None
        m = self.data.index(m, self.gltf.meshes, "mesh", f"node {n}")
        return self.gltf.meshes[m].name or f"mesh{m}"

    def clips(self, skeleton: Skeleton, bone_of: dict[int, int]) -> dict[str, Clip]:
        out: dict[str, Clip] = {}
        for a, anim in enumerate(self.gltf.animations or []):
            name = anim.name if isinstance(anim.name, str) and anim.name else f"animation{a}"
            while name in out:
                name += f"_{a}"
            tracks: list[Track] = []
            morph: dict[str, tuple] = {}
            for c, channel in enumerate(anim.channels or []):
                target = channel.target
                if target is None or target.node is None:
                    continue
                n = self.data.index(target.node, self.nodes, "node",
                                    f"animation {a} channel {c} target")
                path = target.path
                if path not in (*_PATHS, "weights"):
                    raise self.error(f"animation {a} channel {c}: target path must be "
                                     f"translation, rotation, scale or weights, got {path!r}")
                if path == "weights":
                    key = self._morph_key(n, skeleton, bone_of)
                    if key is not None:
                        times, values, interp, _, _ = self._sampler(anim, a, channel.sampler,
                                                                    path, 1)
                        morph[key] = (times, values, interp)
                    continue
                if n not in bone_of:
                    continue
                bone = skeleton.names[bone_of[n]]
                times, values, interp, a_in, b_out = self._sampler(anim, a, channel.sampler,
                                                                   path, _PATHS[path][1])
                if path == "rotation":
                    values = np.roll(values, 1, axis=1)
                    a_in = None if a_in is None else np.roll(a_in, 1, axis=1)
                    b_out = None if b_out is None else np.roll(b_out, 1, axis=1)
                try:
                    tracks.append(Track(bone, _PATHS[path][0], times, values,
                                        _INTERPOLATION[interp], in_tangents=a_in,
                                        out_tangents=b_out))
                except ValueError as e:
                    raise self.error(f"animation {a} channel {c}: {e}") from None
            try:
                out[name] = Clip(name, skeleton, tracks)
            except ValueError as e:
                raise self.error(f"animation {a}: {e}") from None
            if morph:
                self.extras.morph_animations[name] = morph
        return out


def read(path: Path, strict: bool) -> Asset:
    """A glTF 2.0 file (.gltf or .glb) as an Asset; see the module docstring."""
    try:
        return _read(path, strict)
    except (TypeError, AttributeError, OverflowError) as e:
        # A value of a type the checks above did not foresee: still the file's fault.
        raise FormatError(f"malformed glTF ({type(e).__name__}: {e})"[:300], path) from None


def _read(path: Path, strict: bool) -> Asset:
    r = _Reader(path, strict)
    skeleton, bone_of = r.skeleton()
    r.scenes(skeleton, bone_of)
    skins = r.skins(skeleton, bone_of)
    clips = r.clips(skeleton, bone_of)
    extras: dict[str, Any] = {"gltf": r.extras}
    carried = r.gltf.extras.fields().get("bones") if isinstance(r.gltf.extras, JsonView) \
        else None
    if isinstance(carried, JsonView):
        extras.update({k: _plain(v) for k, v in carried.fields().items() if k != "gltf"})
    return Asset(skeleton, clips, skins, warnings=list(r.diag.messages), source=str(path),
                 format="gltf", extras=extras)


def _plain(v: Any) -> Any:
    """JSON views back to plain dicts and lists."""
    if isinstance(v, JsonView):
        return {k: _plain(x) for k, x in v.fields().items()}
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return v
