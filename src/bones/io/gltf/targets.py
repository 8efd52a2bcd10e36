"""glTF morph targets of a mesh primitive as :class:`bones.skin.Morphs`, kept sparse.

Each target's POSITION, NORMAL and TANGENT accessors hold per-vertex deltas (other
attributes, such as TEXCOORD_0, are not kept: a warning names them). A sparse
accessor without a bufferView (the form exporters use for targets that move few vertices)
is read as its indices and values, never made dense; a dense accessor keeps the rows that
are not zero. Target names come from the mesh's ``extras.targetNames``, default weights
from the node's or the mesh's ``weights``. Messages name the mesh, primitive and target and
their JSON place, e.g. ``meshes[0].primitives[1].targets[2].POSITION``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.io.gltf.container import JsonView, fields
from bones.io.gltf.data import is_int
from bones.io.gltf.document import Document
from bones.io.gltf.nodes import finite, numbers
from bones.io.notes import listed
from bones.skin.morphs import Morphs

FLOAT = (5126,)
#: Target attribute -> (Morphs attribute, accessor type).
_ATTRIBUTES = {"POSITION": ("positions", "VEC3"), "NORMAL": ("normals", "VEC3"),
               "TANGENT": ("tangents", "VEC3")}


def target_count(doc: Document, m: int, prims: list[Any]) -> int:
    """T, the number of morph targets of mesh m, which every primitive must share."""
    counts = []
    for p, prim in enumerate(prims):
        targets = prim.targets
        if targets is not None and (type(targets) is not list or not all(
                isinstance(t, JsonView) for t in targets)):
            raise doc.error(f"mesh {m} primitive {p}: targets must be a list of objects "
                            f"(meshes[{m}].primitives[{p}].targets)")
        counts.append(len(targets or ()))
    if len(set(counts)) > 1:
        raise doc.error(f"mesh {m}: its primitives have {counts} morph targets; glTF "
                        f"needs the same number in each (meshes[{m}].primitives[*].targets)")
    return counts[0] if counts else 0


def target_names(doc: Document, m: int, mesh: Any, count: int) -> tuple[str, ...] | None:
    """The mesh's ``extras.targetNames`` (None where it gives none, or gives another number
    of names than targets: a warning)."""
    extras = mesh.extras
    names = fields(extras).get("targetNames") if isinstance(extras, JsonView) else None
    if names is None:
        return None
    if type(names) is not list or not all(isinstance(n, str) for n in names):
        raise doc.error(f"mesh {m}: extras.targetNames must be a list of strings "
                        f"(meshes[{m}].extras.targetNames)")
    if len(names) != count:
        doc.diag.warn(f"mesh {m}: extras.targetNames has {len(names)} names for {count} "
                      "morph targets; the names are not used")
        return None
    return tuple(names)


def default_weights(doc: Document, node: int, m: int, count: int) -> NDArray[np.float64]:
    """The default morph weights (T,) of node's instance of mesh m: the node's ``weights``,
    else the mesh's, else zeros; exactly one per target."""
    n, mesh = doc.nodes[node], doc.gltf.meshes[m]
    given, where = ((n.weights, f"node {node} weights (nodes[{node}].weights)")
                    if n.weights is not None else
                    (mesh.weights, f"mesh {m} weights (meshes[{m}].weights)"))
    if given is None:
        return np.zeros(count)
    if count == 0:
        raise doc.error(f"{where}: the mesh has no morph targets to weight")
    return finite(doc, numbers(doc, given, count, f"{where}, one per morph target"), where)


class TargetReader:
    """Reads the morph targets of the primitives of one document."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc

    def morphs(self, m: int, p: int, prim: Any, count: int, names: tuple[str, ...] | None,
               weights: NDArray[np.float64], weights_key: str, has_normals: bool
               ) -> Morphs | None:
        """Primitive p of mesh m's targets as Morphs of `count` vertices (None for a
        primitive without targets). Normal deltas are dropped (with a warning) where the
        primitive has no normals, and attributes other than POSITION, NORMAL and TANGENT
        (TEXCOORD_n, COLOR_n) with a warning naming them and their targets."""
        targets = prim.targets or []
        if not targets:
            return None
        parts: list[dict[str, NDArray]] = []
        kept = set()
        unread: dict[str, list[str]] = {}   # attribute bones does not morph -> its targets
        for t, target in enumerate(targets):
            label = f"'{names[t]}'" if names else str(t)
            here = (f"mesh {m} primitive {p} target {label} "
                    f"(meshes[{m}].primitives[{p}].targets[{t}])")
            attrs = fields(target)
            for key in attrs.keys() - _ATTRIBUTES.keys():
                unread.setdefault(key, []).append(label)
            read: dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
            for key, (attr, kind) in _ATTRIBUTES.items():
                if attrs.get(key) is None:
                    continue
                if attr == "normals" and not has_normals:
                    kept.add("dropped normals")
                    continue
                read[attr] = self._deltas(attrs[key], f"{here} {key}", kind, count)
            parts.append(read)
            kept.update(read)
        for key in sorted(unread):
            self.doc.diag.warn(f"mesh {m} primitive {p}: morph target(s) "
                               f"{listed(unread[key])} move {key}"[:300] + ", which bones "
                               "does not morph; those deltas are not kept")
        if "dropped normals" in kept:
            self.doc.diag.warn(f"mesh {m} primitive {p}: morph targets move NORMAL but the "
                               "primitive has no NORMAL; the normal deltas are not kept")
        return _joined(count, parts, [a for a in ("positions", "normals", "tangents")
                                      if a in kept], names, weights, weights_key)

    def _deltas(self, i: Any, where: str, kind: str, count: int
                ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """(vertex ids (n,), deltas (n, 3)) of one target attribute's accessor i."""
        doc = self.doc
        data = doc.data
        accessors = doc.gltf.accessors
        data.index(i, accessors, "accessor", where)
        a = accessors[i]
        if a.bufferView is None and isinstance(a.sparse, JsonView):
            self._check_header(a, i, where, kind)
            ids, vals = self._sparse(a, f"accessor {i} ({where})", count)
        else:
            dense = data.accessor(i, where, types=(kind,), components=FLOAT)
            if len(dense) != count:
                raise doc.error(f"{where}: accessor {i} has {len(dense)} elements, the "
                                f"primitive's POSITION {count}")
            ids = np.flatnonzero(dense.any(axis=1))
            # the same accessor may serve many targets: each one's copy counts
            data.spend(len(ids) * 32, f"accessor {i} ({where})")
            vals = dense[ids]
        return ids, vals

    def _check_header(self, a: Any, i: int, where: str, kind: str) -> None:
        """The type, componentType and count of a sparse target accessor."""
        if a.type != kind or a.componentType not in FLOAT:
            raise self.doc.error(f"accessor {i} ({where}): type must be {kind} of FLOAT "
                                 f"(5126), got {a.type!r} of {a.componentType!r}"[:300])

    def _sparse(self, a: Any, here: str, count: int
                ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        doc, data = self.doc, self.doc.data
        if not is_int(a.count) or a.count != count:
            raise doc.error(f"{here}: count must be the primitive's POSITION count {count}, "
                            f"got {a.count!r}"[:300])
        sparse = a.sparse
        n = sparse.count if isinstance(sparse, JsonView) else None
        if is_int(n) and n > 0:
            data.spend(n * 8 + n * 3 * 8, here)
        idx, vals = data.sparse_parts(sparse, here, count, np.dtype("<f4"), 3)
        vals = vals.astype(np.float64)
        backwards = np.diff(idx) <= 0
        if backwards.any():
            bad = int(np.flatnonzero(backwards)[0]) + 1
            raise doc.error(f"{here}: sparse indices must increase strictly "
                            f"(index {bad}: {int(idx[bad])})")
        if not np.isfinite(vals).all():
            e = int(np.argwhere(~np.isfinite(vals))[0, 0])
            raise doc.error(f"{here}: sparse value {e} (vertex {int(idx[e])}) is "
                            f"{vals[e].tolist()}, not finite")
        return idx, vals


def _joined(count: int, parts: list[dict[str, tuple[NDArray, NDArray]]], attrs: list[str],
            names: tuple[str, ...] | None, weights: NDArray[np.float64], weights_key: str
            ) -> Morphs:
    """Morphs from each target's (ids, deltas) per attribute: a target's entries are the
    vertices any of its attributes moves (zero deltas for an attribute that does not)."""
    ids_per_target = []
    values: dict[str, list[NDArray]] = {a: [] for a in attrs}
    for read in parts:
        ids = (np.unique(np.concatenate([read[a][0] for a in read])) if read
               else np.zeros(0, dtype=np.int64))
        ids_per_target.append(ids)
        for a in attrs:
            arr = np.zeros((len(ids), 3))
            if a in read:
                arr[np.searchsorted(ids, read[a][0])] = read[a][1]
            values[a].append(arr)
    offsets = np.concatenate([[0], np.cumsum([len(i) for i in ids_per_target])])
    joined = {a: np.concatenate(v) for a, v in values.items()}
    positions = joined.pop("positions", np.zeros((int(offsets[-1]), 3)))
    return Morphs(count, offsets, np.concatenate(ids_per_target), positions, **joined,
                  names=names, weights=weights, mesh=weights_key)
