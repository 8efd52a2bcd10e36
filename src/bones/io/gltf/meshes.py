"""glTF meshes and skins as :class:`bones.Skin` objects, one per triangle primitive.

JOINTS_n / WEIGHTS_n (u8/u16 joints, float or normalised u8/u16 weights) of every set are
merged and renormalised after quantisation; joint indices are mapped to skeleton bone ids and
the inverse bind matrices (identity where the skin gives none) placed at those bones. A mesh
without a skin follows its node rigidly (weight 1 on the node's bone). Normals, triangles,
TEXCOORD_0 (or the set the material's texture samples), COLOR_0 and the material
(:mod:`bones.io.gltf.materials`) are kept. Morph targets become the skin's
:class:`bones.skin.Morphs` (:mod:`bones.io.gltf.targets`), keyed for weight tracks by
:func:`bones.io.gltf.morph_keys.morph_keys` (all primitives of a mesh instance share its
weights).
"""

from __future__ import annotations

import itertools
import re
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.io.gltf.container import JsonView, fields
from bones.io.gltf.document import Document
from bones.io.gltf.materials import MaterialReader, texcoord_set
from bones.io.gltf.morph_keys import morph_keys
from bones.io.gltf.targets import TargetReader, default_weights, target_count, target_names
from bones.io.notes import listed
from bones.skeleton.skeleton import Skeleton
from bones.skin import Skin

FLOAT = (5126,)
#: A skinning attribute's name: JOINTS_n or WEIGHTS_n, n written without leading zeros.
_SET = re.compile(r"(JOINTS|WEIGHTS)_(0|[1-9][0-9]{0,3})")
#: How far a vertex's weights may sum from 1 before renormalising them is worth a warning,
#: per four weights of a set, by component type: the rounding of float32 and of normalised
#: u8 / u16 weights as exporters quantise them.
WEIGHT_SUM_TOLERANCE = {5126: 4e-6, 5121: 2.0 / 255, 5123: 2.0 / 65535}
_OPTIONAL = (("NORMAL", "normals", ("VEC3",)), ("TEXCOORD_0", "uv", ("VEC2",)),
             ("COLOR_0", "colors", ("VEC3", "VEC4")))

#: The inverse bind matrix of a bone that no joint names.
_IDENTITY = np.eye(4)
_IDENTITY.setflags(write=False)


class MeshReader:
    """Reads the meshes of one document; skin bindings and images are made once each."""

    def __init__(self, doc: Document, skeleton: Skeleton, bone_of: dict[int, int]) -> None:
        self.doc = doc
        self.skeleton = skeleton
        self.bone_of = bone_of
        self._bindings: dict[int, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
        self.materials = MaterialReader(doc)
        self._targets = TargetReader(doc)

    # ---------------------------------------------------------------------- skins
    def binding(self, k: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Bone id of each of skin k's joints, and the (B, 4, 4) inverse bind matrices."""
        if k in self._bindings:
            return self._bindings[k]
        doc = self.doc
        skin = doc.gltf.skins[k]
        joints = skin.joints
        if not isinstance(joints, list) or not joints:
            raise doc.error(f"skin {k}: joints must be a non-empty list of node indices")
        for j in joints:
            doc.data.index(j, doc.nodes, "node", f"skin {k} joints")
            if j not in self.bone_of:
                raise doc.error(f"skin {k}: joint node {j} carries a skinned mesh")
        if len(set(joints)) != len(joints):
            raise doc.error(f"skin {k}: a node is listed twice in joints")
        if skin.skeleton is not None:
            doc.data.index(skin.skeleton, doc.nodes, "node", f"skin {k} skeleton")
        ids = np.array([self.bone_of[j] for j in joints], dtype=np.int64)
        bind = np.empty((self.skeleton.n_bones, 4, 4))
        bind[:] = _IDENTITY
        if skin.inverseBindMatrices is not None:
            m = doc.data.accessor(skin.inverseBindMatrices, f"skin {k} inverseBindMatrices",
                                  types=("MAT4",), components=FLOAT)
            if len(m) < len(joints):
                raise doc.error(f"skin {k}: inverseBindMatrices has {len(m)} matrices for "
                                f"{len(joints)} joints")
            bind[ids] = m[: len(joints)].reshape(-1, 4, 4).transpose(0, 2, 1)
        bind.setflags(write=False)   # the Skins of every primitive share it, uncopied
        self._bindings[k] = ids, bind
        return ids, bind

    def _influences(self, attrs: dict[str, Any], where: str, count: int,
                    joint_bones: NDArray[np.int64]
                    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        doc = self.doc
        sets = set()
        for key in attrs:
            if key.startswith(("JOINTS_", "WEIGHTS_")) and attrs[key] is not None:
                found = _SET.fullmatch(key)
                if found is None:
                    raise doc.error(f"{where}: attribute {key[:40]!r} is not JOINTS_n or "
                                    "WEIGHTS_n (n a set number without leading zeros)")
                sets.add(int(found.group(2)))
        sets = sorted(s for s in sets if attrs.get(f"JOINTS_{s}") is not None)
        if not sets:
            raise doc.error(f"{where}: a skinned mesh needs JOINTS_0 and WEIGHTS_0")
        ids, weights = [], []
        tolerance = 0.0
        for s in sets:
            if attrs.get(f"WEIGHTS_{s}") is None:
                raise doc.error(f"{where}: JOINTS_{s} without WEIGHTS_{s}")
            j = doc.data.accessor(attrs[f"JOINTS_{s}"], f"{where} JOINTS_{s}",
                                  types=("VEC4",), components=(5121, 5123))
            w = doc.data.accessor(attrs[f"WEIGHTS_{s}"], f"{where} WEIGHTS_{s}",
                                  types=("VEC4",), components=(5126, 5121, 5123))
            if w.dtype.kind != "f":
                raise doc.error(f"{where}: WEIGHTS_{s} as integers must be normalized")
            tolerance += WEIGHT_SUM_TOLERANCE.get(
                doc.gltf.accessors[attrs[f"WEIGHTS_{s}"]].componentType, 0.0)
            for name, arr in ((f"JOINTS_{s}", j), (f"WEIGHTS_{s}", w)):
                if len(arr) != count:
                    raise doc.error(f"{where}: {name} has {len(arr)} elements, POSITION "
                                    f"{count}")
            if count and w.min() < 0:
                v, c = np.argwhere(w < 0)[0].tolist()
                raise doc.error(f"{where}: WEIGHTS_{s} (accessor {attrs[f'WEIGHTS_{s}']}) "
                                f"vertex {v}: weight {w[v, c]} is negative")
            used = w > 0
            n_joints = len(joint_bones)
            if count and j.max() >= n_joints:
                bad = np.argwhere(used & (j >= n_joints))
                if bad.size:
                    v, c = bad[0].tolist()
                    raise doc.error(f"{where}: JOINTS_{s} vertex {v}: joint {int(j[v, c])} "
                                    f"is out of range (the skin has {n_joints} joints)")
                j = np.minimum(j, n_joints - 1)   # unused padding past the joints
            ids.append(np.where(used, joint_bones.take(j), -1))
            weights.append(w)
        bone_ids = ids[0] if len(ids) == 1 else np.concatenate(ids, axis=1)
        w = weights[0] if len(weights) == 1 else np.concatenate(weights, axis=1)
        total = w.sum(axis=1)
        low, high = (float(total.min()), float(total.max())) if count else (1.0, 1.0)
        if low <= 0:
            raise doc.error(f"{where}: vertex {int(np.flatnonzero(total <= 0)[0])} has all "
                            "weights zero")
        # Some |total - 1| passes the tolerance exactly where an extreme's does (rounding
        # is monotone).
        if high - 1.0 > tolerance or 1.0 - low > tolerance:
            off = np.abs(total - 1.0)
            renormalised = int(np.count_nonzero(off > tolerance))
            doc.diag.warn(f"{where}: the weights of {renormalised} of {count} vertices do not "
                          f"sum to 1 (off by up to {float(off.max()):.3g}); renormalised")
        out = w / total[:, None]
        out += 0.0   # no weight is negative: -0.0 becomes 0.0
        # Read-only: the Skin takes them as they are instead of copying.
        bone_ids.setflags(write=False)
        out.setflags(write=False)
        return bone_ids, out

    # ---------------------------------------------------------------------- primitives
    def _primitive(self, node: int, mesh_index: int, p: int, prim: Any,
                   binding: tuple | None, morph: tuple | None = None) -> Skin | None:
        """Primitive p of a mesh as a Skin (None, with a warning, for one that is not
        triangles); morph: (names, default weights, weights key) of the mesh's targets, or
        None."""
        doc = self.doc
        where = f"mesh {mesh_index} primitive {p}"
        mode = 4 if prim.mode is None else prim.mode
        if mode != 4:
            doc.diag.warn(f"{where}: mode {mode!r} is not triangles; skipped"[:200])
            return None
        if not isinstance(prim.attributes, JsonView):
            raise doc.error(f"{where}: attributes must be an object")
        attrs = fields(prim.attributes)
        if attrs.get("POSITION") is None:
            raise doc.error(f"{where}: POSITION is required")
        pos = doc.data.accessor(attrs["POSITION"], f"{where} POSITION", types=("VEC3",),
                                components=FLOAT)
        count = len(pos)
        tri = None
        if prim.indices is not None:
            idx = doc.data.accessor(prim.indices, f"{where} indices", types=("SCALAR",),
                                    components=(5121, 5123, 5125))[:, 0].astype(np.int64)
            if idx.size % 3:
                raise doc.error(f"{where}: {idx.size} indices are not whole triangles")
            if idx.size and idx.max() >= count:
                raise doc.error(f"{where}: index {int(idx.max())} >= vertex count {count}")
            tri = idx.reshape(-1, 3)
            tri.setflags(write=False)   # the Skin takes read-only arrays as they are
        elif count % 3 == 0:
            tri = np.arange(count).reshape(-1, 3)
        optional: dict[str, Any] = {}
        material = self.materials.of(prim, where)
        uv_set = f"TEXCOORD_{texcoord_set(material)}"
        for key, name, types in _OPTIONAL:
            key = uv_set if name == "uv" else key
            if attrs.get(key) is not None:
                arr = doc.data.accessor(attrs[key], f"{where} {key}", types=types,
                                        components=(5126, 5121, 5123))
                if len(arr) != count or arr.dtype.kind != "f":
                    raise doc.error(f"{where}: {key} must have {count} float or normalized "
                                    "elements")
                optional[name] = arr
        if binding is None:
            ids = np.full((count, 1), self.bone_of[node], dtype=np.int64)
            weights = np.ones((count, 1))
            bind = np.broadcast_to(np.eye(4), (self.skeleton.n_bones, 4, 4))
        else:
            ids, weights = self._influences(attrs, where, count, binding[0])
            bind = binding[1]
        mesh = doc.gltf.meshes[mesh_index]
        tex = material.base_color_texture if material is not None else None
        texture = tex.image if tex is not None else None
        base = mesh.name if isinstance(mesh.name, str) and mesh.name else f"mesh{mesh_index}"
        name = base + (f".{p}" if len(mesh.primitives) > 1 else "")
        if morph is not None:
            optional["morphs"] = self._targets.morphs(mesh_index, p, prim, count, *morph,
                                                      "normals" in optional)
        try:
            # _influences and the accessors checked the per-vertex data (finite, one row
            # per vertex, ids in range with weight 0 on padding, weights of positive sum)
            # and the indices; the Skin checks the inverse bind matrices.
            return Skin.from_checked(pos, ids, weights, bind, triangles=tri,
                                     texture=texture, material=material, name=name,
                                     **optional)
        except ValueError as e:
            raise doc.error(f"{where}: {e}") from None

    def skins(self) -> list[Skin]:
        """One Skin per triangle primitive of every mesh on a bone or on a skinned node."""
        doc = self.doc
        out: list[Skin] = []
        read: list[int] = []  # the mesh of each node read, in node order
        used_skins: set[int] = set()
        keys = mesh_keys(doc)
        for i, node in enumerate(doc.nodes):
            if node.mesh is None:
                continue
            m = doc.data.index(node.mesh, doc.gltf.meshes, "mesh", f"node {i}")
            binding = None
            if node.skin is not None:
                k = doc.data.index(node.skin, doc.gltf.skins, "skin", f"node {i}")
                binding = self.binding(k)
                used_skins.add(k)
            elif i not in self.bone_of:
                continue
            read.append(m)
            mesh = doc.gltf.meshes[m]
            prims = mesh.primitives
            if not isinstance(prims, list) or not prims:
                raise doc.error(f"mesh {m}: primitives must be a non-empty list")
            targets = target_count(doc, m, prims)
            weights = default_weights(doc, i, m, targets)
            morph = ((target_names(doc, m, mesh, targets), weights, keys[i]) if targets
                     else None)
            for p, prim in enumerate(prims):
                skin = self._primitive(i, m, p, prim, binding, morph)
                if skin is not None:
                    out.append(skin)
        self._warn_unread(read, used_skins)
        return out

    def _warn_unread(self, read: list[int], used_skins: set[int]) -> None:
        """Warn of meshes and skins no node uses (not read), and of meshes read in another
        order than the file lists them (skins follow the nodes)."""
        doc = self.doc
        unread = sorted(set(range(len(doc.gltf.meshes or []))) - set(read))
        if unread:
            doc.diag.warn(f"{len(unread)} mesh(es) on no node were not read: "
                          + listed([str(m) for m in unread]))
        unused = sorted(set(range(len(doc.gltf.skins or []))) - used_skins)
        if unused:
            doc.diag.warn(f"{len(unused)} skin(s) used by no mesh node were not read (their "
                          "inverse bind matrices are lost): " + listed([str(k) for k in unused]))
        if any(b < a for a, b in itertools.pairwise(read)):
            doc.diag.warn("skins follow the order of the nodes, not of the meshes: meshes "
                          + listed([str(m) for m in read]) + " in that order")


def mesh_keys(doc: Document) -> dict[int, str]:
    """The key of the morph weights of each node with a mesh (:func:`morph_keys`)."""
    mesh_of = {n: doc.data.index(node.mesh, doc.gltf.meshes, "mesh", f"node {n}")
               for n, node in enumerate(doc.nodes) if node.mesh is not None}
    return morph_keys(mesh_of, [mesh.name for mesh in doc.gltf.meshes or []])
