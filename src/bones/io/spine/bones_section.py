"""The ``bones`` section of a Spine skeleton: names, parents and setup transforms.

Spine lists bones parent first, each with ``x``/``y`` (an offset from the parent's ORIGIN in
the parent's frame), ``rotation``, ``shearX``/``shearY`` (degrees), ``scaleX``/``scaleY``,
``length`` and an inherit mode (``inherit`` from 4.2, ``transform`` before). bones measures a
child's translation from its parent's TIP, so the setup x is stored as ``x - parent length``
(:data:`bones.skeleton.skeleton.SPINE_INHERIT` maps the modes to inherit bits). Both are
y-up with counter-clockwise angles, so nothing else changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bones.io.spine.document import Document
from bones.skeleton.skeleton import SPINE_INHERIT, Skeleton, unique_names

#: Spine's inherit modes, as the files spell them.
INHERIT_MODES = tuple(SPINE_INHERIT)


@dataclass(frozen=True)
class SpineBones:
    """The bones as the file gives them, J in file order.

    names: the Spine names (may hold spaces); index: Spine name -> bone id; parents (J,);
    x, y: the file's setup offsets from the parent's origin (J, 2); rotation, shear
    (J,), (J, 2) radians; scale (J, 2); length (J,); inherit: the modes' names.
    """

    names: tuple[str, ...]
    index: dict[str, int]
    parents: NDArray[np.int64]
    offset: NDArray[np.float64]
    rotation: NDArray[np.float64]
    scale: NDArray[np.float64]
    shear: NDArray[np.float64]
    length: NDArray[np.float64]
    inherit: tuple[str, ...]

    def skeleton(self) -> Skeleton:
        """The bones as a 2D :class:`bones.Skeleton` (names without white space: runs of it
        become ``_``)."""
        translation = self.offset.copy()
        child = self.parents >= 0
        translation[child, 0] -= self.length[self.parents[child]]
        return Skeleton(unique_names(self.names), self.parents, dim=2,
                        rest_translation=translation, rest_rotation=self.rotation,
                        rest_scale=self.scale, rest_length=self.length,
                        rest_shear=self.shear,
                        inherit=np.array([SPINE_INHERIT[m] for m in self.inherit], np.uint8))


def read_bones(doc: Document) -> SpineBones:
    """The ``bones`` array: FormatError for a bone without a name, a repeated name, a
    parent that is unknown or listed after its child, an unknown inherit mode or a value
    that is not a finite number."""
    items = doc.field_arr(doc.root, "bones", "")
    if not items:
        raise doc.error("bones", "a skeleton needs at least one bone")
    count = len(items)
    index: dict[str, int] = {}
    parents = np.full(count, -1, dtype=np.int64)
    values = np.empty((count, 8))
    inherit = []
    inherit_key = "inherit" if doc.version >= (4, 2) else "transform"
    for j, raw in enumerate(items):
        where = f"bones[{j}]"
        bone = doc.obj(raw, where)
        name = doc.name_of(bone, where)
        where = f"bones[{j}] ({name!r})"
        if name in index:
            raise doc.error(where, f"bone name {name!r} repeats bones[{index[name]}]")
        parent = doc.text(bone, "parent", None, where)
        if parent is not None:
            if parent not in index:
                later = any(isinstance(b, dict) and b.get("name") == parent
                            for b in items[j + 1:])
                raise doc.error(f"{where}.parent", f"parent {parent!r} "
                                + ("is listed after its child (Spine lists parents first)"
                                   if later else "is not a bone of the skeleton"))
            parents[j] = index[parent]
        values[j] = [doc.num(bone, "x", 0.0, where), doc.num(bone, "y", 0.0, where),
                     doc.num(bone, "rotation", 0.0, where),
                     doc.num(bone, "scaleX", 1.0, where), doc.num(bone, "scaleY", 1.0, where),
                     doc.num(bone, "shearX", 0.0, where), doc.num(bone, "shearY", 0.0, where),
                     doc.num(bone, "length", 0.0, where)]
        key = inherit_key if inherit_key in bone else ("transform" if "transform" in bone
                                                        else "inherit")
        inherit.append(doc.choice(bone, key, "normal", INHERIT_MODES, where))
        index[name] = j
    if (values[:, 7] < 0).any():
        j = int(np.flatnonzero(values[:, 7] < 0)[0])
        raise doc.error(f"bones[{j}].length", "a bone's length must not be negative")
    return SpineBones(tuple(index), index, parents, values[:, 0:2].copy(),
                      np.radians(values[:, 2]), values[:, 3:5].copy(),
                      np.radians(values[:, 5:7]), values[:, 7].copy(), tuple(inherit))
