"""glTF nodes as the skeleton's bones, and the file's scenes.

Every node of the file becomes a bone (all scenes, and nodes outside any scene), in file
order where that is already parent-first, else depth-first from the roots; nodes that only
carry a skinned mesh (no children, no joint of any skin) are not bones, since a skinned mesh
ignores its node's transform. A node's TRS or matrix is its rest transform (a matrix with
shear gives a warning and its nearest TRS). A node with two parents, a cycle or a child
index out of range is a FormatError naming the node. Names lose their white space; a
missing or repeated name gets ``node<i>``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.io.gltf.data import is_int
from bones.io.gltf.document import Document
from bones.math.transform import decompose
from bones.skeleton.skeleton import Skeleton

#: The Python types of JSON numbers (bool is not one).
_NUMBER_TYPES = frozenset((float, int))


def numbers(doc: Document, value: Any, size: int, what: str | Callable[[], str]) -> list:
    """`value` checked as a list of `size` JSON numbers; `what` names it (or gives its name,
    asked only for the message)."""
    if type(value) is not list or len(value) != size or not _NUMBER_TYPES.issuperset(
            map(type, value)):
        name = what if isinstance(what, str) else what()
        raise doc.error(f"{name} must be {size} numbers, got {value!r}"[:200])
    return value


def finite(doc: Document, values: list, what: str) -> NDArray[np.float64]:
    """A list of JSON numbers as float64, refused where a value is not finite (1e400, or an
    integer too large for a double)."""
    return _finite_rows(doc, [values], [what])[0]


def _finite_rows(doc: Document, rows: list[list], what: list[str] | Callable[[int], str]
                 ) -> NDArray[np.float64]:
    """Lists of JSON numbers of one length as a float64 array, one row each; `what` names
    each row (a list, or a function of the row asked only for the message) where a value
    is not finite."""
    try:
        out = np.array(rows, dtype=np.float64)
    except OverflowError:
        out = np.array([[float(v) if abs(v) < 1e308 else np.inf for v in row] for row in rows])
    if not np.isfinite(out).all():
        k = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
        raise doc.error(f"{what[k] if isinstance(what, list) else what(k)} is not finite")
    return out


def _parents(doc: Document) -> list[int]:
    """Each node's parent node, -1 for a root."""
    nodes = doc.nodes
    parents = [-1] * len(nodes)
    for i, node in enumerate(nodes):
        for c in node.children or ():  # a list: load_container checked
            doc.data.index(c, nodes, "node", f"node {i} children")
            if parents[c] >= 0:
                raise doc.error(f"node {c} has two parents (nodes {parents[c]} and {i})")
            if c == i:
                raise doc.error(f"node {i} is its own child (a cycle)")
            parents[c] = i
    return parents


def _order(doc: Document, parents: list[int]) -> list[int]:
    """Node indices parent first: file order where it already is, else depth-first."""
    n = len(parents)
    if all(p < i for i, p in enumerate(parents)):
        return list(range(n))
    kids: list[list[int]] = [[] for _ in range(n)]
    for i, p in enumerate(parents):
        if p >= 0:
            kids[p].append(i)
    order: list[int] = []
    stack = [i for i, p in enumerate(parents) if p < 0][::-1]
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(kids[i]))
    if len(order) < n:
        stuck = sorted(set(range(n)) - set(order))[0]
        raise doc.error(f"node {stuck} is in a cycle of children (it is its own ancestor)")
    return order


def _matrices(doc: Document, nodes: list[int], m: NDArray[np.float64]
              ) -> tuple[NDArray, NDArray, NDArray]:
    """Translation, rotation (w, x, y, z) and scale of the column-major 4×4 matrices of
    `nodes` (finite float64 (M, 16) as in the file), shape (M, 3), (M, 4), (M, 3). A matrix
    whose columns are not orthogonal (shear) or that is singular gets a warning and its
    nearest rotation and scale."""
    m = m.reshape(-1, 4, 4).transpose(0, 2, 1)
    off = np.abs(m[:, 3] - _AFFINE_ROW) > 1e-6
    if off.any():
        k = int(np.flatnonzero(off.any(axis=1))[0])
        raise doc.error(f"node {nodes[k]}: matrix last row must be 0 0 0 1, got {m[k, 3]}")
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        t, r, s = decompose(m)
    # The translations are the finite values themselves; a scale (a column's length)
    # overflows where the column's squares do.
    if not np.isfinite(s).all():
        huge = ~np.isfinite(s).all(axis=1)
        raise doc.error(f"node {nodes[int(np.flatnonzero(huge)[0])]}: matrix does not "
                        "decompose into a finite translation and scale (values too large "
                        "for a double)")
    nonzero = bool(s.all())
    # Columns scaled to unit length (or left as they are where zero): entries within ±1,
    # so their products cannot overflow. Orthonormal columns give the identity.
    lin = m[:, :3, :3] / (s if nonzero else np.where(s == 0.0, 1.0, s))[:, None, :]
    gram = np.einsum("nij,nik->njk", lin, lin)
    gram -= _EYE3
    if nonzero and np.abs(gram).max() <= 1e-6:
        return t, r, s
    singular = ~s.all(axis=1)
    sound = (np.abs(gram).max(axis=(1, 2)) <= 1e-6) & ~singular
    for k in np.flatnonzero(~sound).tolist():
        doc.diag.warn(f"node {nodes[k]}: matrix has shear or is singular; its nearest "
                      "rotation and scale are used")
    r[singular | ~np.isfinite(r).all(axis=1)] = [1.0, 0.0, 0.0, 0.0]
    return t, r, s


_EYE3 = np.eye(3)
_EYE3.setflags(write=False)
_AFFINE_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_AFFINE_ROW.setflags(write=False)

#: The node properties of the rest pose, in the order they are checked to be numbers:
#: field, width, first column of a node's row (:func:`_rest`), default value.
_PROPERTIES = (("translation", 3, 0, [0.0, 0.0, 0.0]), ("rotation", 4, 3, [0.0, 0.0, 0.0, 1.0]),
               ("scale", 3, 7, [1.0, 1.0, 1.0]))
#: The order in which a value that is not finite is looked for (the first named).
_FINITE_ORDER = ("translation", "scale", "rotation")
#: A node row's columns: translation, rotation (x, y, z, w), scale, matrix (column-major).
_ROW = 26
_MATRIX_COLUMN = 10
#: Columns x, y, z, w of a quaternion taken in the order w, x, y, z.
_WXYZ = (3, 0, 1, 2)
_TRS_DEFAULTS = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]
_IDENTITY_MATRIX = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
                    0.0, 0.0, 0.0, 1.0]


def _not_finite(doc: Document, order: list[int], values: list[list], has_matrix: list[bool]
                ) -> Exception:
    """The FormatError naming the first node property of `values` (rows of :func:`_rest`)
    that is not finite (1e400, or an integer too large for a double): translations first,
    then scales, rotations and matrices."""
    nodes = doc.nodes
    columns = {field: (start, width) for field, width, start, _ in _PROPERTIES}
    columns["matrix"] = (_MATRIX_COLUMN, 16)
    for field in (*_FINITE_ORDER, "matrix"):
        start, width = columns[field]
        rows = [k for k, i in enumerate(order) if has_matrix[k] == (field == "matrix")
                and getattr(nodes[i], field) is not None]
        if rows:
            _finite_rows(doc, [values[k][start:start + width] for k in rows],
                         lambda j, rows=rows, field=field: f"node {order[rows[j]]} {field}")
    return doc.error("a node's transform is not finite")


def _rest(doc: Document, order: list[int]) -> tuple[NDArray, NDArray, NDArray]:
    """Rest translation (B, 3), rotation (B, 4) w-first and scale (B, 3) of nodes `order`.

    Each node gives one row of translation, rotation (x, y, z, w), scale and matrix, with
    the defaults of those the file leaves out, and all rows are converted and checked
    finite as one array."""
    values: list[list] = []
    has_matrix: list[bool] = []
    nodes = doc.nodes
    for i in order:
        node = nodes[i]
        if node.matrix is not None:
            has_matrix.append(True)
            values.append(_TRS_DEFAULTS + numbers(doc, node.matrix, 16,
                                                  lambda i=i: f"node {i} matrix"))
            continue
        row: list = []
        for field, width, _, default in _PROPERTIES:
            value = getattr(node, field)
            row += default if value is None else numbers(
                doc, value, width, lambda i=i, field=field: f"node {i} {field}")
        has_matrix.append(False)
        values.append(row + _IDENTITY_MATRIX)
    try:
        every = np.array(values, dtype=np.float64).reshape(len(order), _ROW)
        # A finite sum means every value is finite; one that overflows looks closer.
        finite_all = math.isfinite(np.add.reduce(every, axis=None)) or bool(
            np.isfinite(every).all())
    except OverflowError:
        finite_all = False
    if not finite_all:
        raise _not_finite(doc, order, values, has_matrix)
    xyzw = every[:, 3:7]
    squares = np.einsum("ij,ij->i", xyzw, xyzw)
    # The extreme norms, from the extreme squares (the square root is monotone and
    # correctly rounded, so these are the extremes of the norms themselves).
    low = math.sqrt(squares.min(initial=1.0))
    high = math.sqrt(squares.max(initial=1.0))
    if not (low > 0.9 and high < 1.1):
        norm = np.sqrt(squares)
        k = int(np.flatnonzero(~((norm > 0.9) & (norm < 1.1)))[0])
        raise doc.error(f"node {order[k]}: rotation {xyzw[k].tolist()} is not a unit "
                        "quaternion")
    if high - 1.0 > 1e-12 or 1.0 - low > 1e-12:   # exact differences near 1
        norm = np.sqrt(squares)
        xyzw = xyzw / np.where(np.abs(norm - 1.0) > 1e-12, norm, 1.0)[:, None]
    # take: a copy of the chosen columns (or rows), far cheaper than fancy indexing
    # on arrays this small.
    t, r, s = every[:, 0:3].copy(), xyzw.take(_WXYZ, axis=1), every[:, 7:10].copy()
    if True in has_matrix:
        rows = [k for k, matrix in enumerate(has_matrix) if matrix]
        found = _matrices(doc, [order[k] for k in rows],
                          every.take(rows, axis=0)[:, _MATRIX_COLUMN:])
        if len(rows) == len(order):
            return found
        t[rows], r[rows], s[rows] = found
    return t, r, s


def _mesh_only(doc: Document, parents: list[int]) -> set[int]:
    joints = {j for skin in doc.gltf.skins or [] for j in (skin.joints or []) if is_int(j)}
    has_kids = set(parents)
    return {i for i, n in enumerate(doc.nodes)
            if n.mesh is not None and n.skin is not None and i not in joints
            and i not in has_kids}


def _names(doc: Document, order: list[int]) -> list[str]:
    names: list[str] = []
    taken: set[str] = set()
    for node in order:
        raw = doc.nodes[node].name
        name = "_".join(raw.split()) if isinstance(raw, str) else ""
        if not name or name in taken:
            name = f"node{node}" if not name else f"{name}_node{node}"
        while name in taken:
            name += "_"
        taken.add(name)
        names.append(name)
    return names


def skeleton(doc: Document) -> tuple[Skeleton, dict[int, int]]:
    """The skeleton of the file's nodes, and the map from node index to bone id."""
    parents = _parents(doc)
    mesh_only = _mesh_only(doc, parents)
    order = [i for i in _order(doc, parents) if i not in mesh_only]
    bone_of = {node: b for b, node in enumerate(order)}
    t, r, s = _rest(doc, order)
    bone_parents = [bone_of[parents[i]] if parents[i] >= 0 else -1 for i in order]
    # The names are unique and without white space (_names), every parent comes before
    # its children (_order; a mesh-only node is nobody's parent), and _rest gives finite
    # values and unit quaternions: nothing is left for the Skeleton to check.
    return Skeleton.from_checked(tuple(_names(doc, order)),
                                 np.array(bone_parents, dtype=np.int64), dim=3,
                                 rest_translation=t, rest_rotation=r, rest_scale=s), bone_of


def scenes(doc: Document, skeleton: Skeleton, bone_of: dict[int, int]) -> None:
    """Each scene's name and root bones, and the default scene, into ``doc.extras``."""
    for k, scene in enumerate(doc.gltf.scenes or []):
        roots = []
        for n in scene.nodes or []:
            doc.data.index(n, doc.nodes, "node", f"scene {k} nodes")
            if n in bone_of:
                roots.append(skeleton.names[bone_of[n]])
        name = scene.name if isinstance(scene.name, str) and scene.name else f"scene{k}"
        doc.extras.scenes.append((name, tuple(roots)))
    if doc.gltf.scene is not None:
        doc.extras.default_scene = doc.data.index(doc.gltf.scene, doc.gltf.scenes, "scene",
                                                  "scene")
