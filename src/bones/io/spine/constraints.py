"""Spine's constraints: IK onto :class:`bones.ik.IKConstraint`, the others kept as data.

An IK constraint of one bone turns it to point its x axis at the target bone (``aim``); of
two bones, solves the parent and child so the child's tip reaches the target
(``two_bone``), bending the positive way (counter-clockwise) where ``bendPositive`` is true
(the default) and the other way where false. ``mix`` is the constraint's blend. Spine's
``softness``, ``compress``, ``stretch`` and ``uniform`` have no bones counterpart: they are
kept with the constraint's JSON in ``asset.extras["spine"]["ik"]``, with a warning where
set. Constraints apply in their ``order``.

Transform, path and physics constraints are read (their bones and targets checked) and kept
in ``asset.extras["spine"]``, with a warning: bones has no layer that applies them.
"""

from __future__ import annotations

from typing import Any

from bones.ik.constraint import IKConstraint
from bones.io.spine.bones_section import SpineBones
from bones.io.spine.document import Document
from bones.skeleton.skeleton import Skeleton

_IK_EXTRAS = {"softness": 0.0, "compress": False, "stretch": False, "uniform": False}


def read_ik(doc: Document, bones: SpineBones, skeleton: Skeleton) -> list[IKConstraint]:
    """The ``ik`` array as IK constraints in application order."""
    found = []
    for i, raw in enumerate(doc.field_arr(doc.root, "ik", "")):
        where = f"ik[{i}]"
        c = doc.obj(raw, where)
        name = doc.name_of(c, where)
        where = f"ik[{i}] ({name!r})"
        chain = [_bone(doc, bones, b, f"{where}.bones[{k}]")
                 for k, b in enumerate(doc.field_arr(c, "bones", where))]
        if len(chain) not in (1, 2):
            raise doc.error(f"{where}.bones", f"an IK constraint has 1 or 2 bones, got "
                            f"{len(chain)}")
        if len(chain) == 2 and bones.parents[chain[1]] != chain[0]:
            raise doc.error(f"{where}.bones", "the second bone must be the first one's child")
        target = _bone(doc, bones, doc.text(c, "target", None, where), f"{where}.target")
        mix = doc.num(c, "mix", 1.0, where)
        if not 0.0 <= mix <= 1.0:
            raise doc.error(f"{where}.mix", f"mix {mix:g} must lie in 0..1")
        bend = 1.0 if doc.flag(c, "bendPositive", True, where) else -1.0
        unkept = [k for k, default in _IK_EXTRAS.items() if c.get(k, default) != default]
        if unkept:
            doc.warn(where, f"IK {', '.join(unkept)} have no bones counterpart; kept as "
                     "data only")
        names = skeleton.names
        options: dict[str, Any] = {"aim_axis": (1.0, 0.0)} if len(chain) == 1 else {}
        found.append((doc.int_(c, "order", i, where), i, IKConstraint(
            names[chain[0]], names[chain[-1]], target_bone=names[target],
            method="aim" if len(chain) == 1 else "two_bone", mix=mix,
            bend=None if len(chain) == 1 else bend, options=options, name=name)))
    found.sort(key=lambda item: (item[0], item[1]))
    return [c for _, _, c in found]


def kept_constraints(doc: Document, bones: SpineBones, slots: dict[str, int]
                     ) -> dict[str, list[dict[str, Any]]]:
    """The ``transform``, ``path`` and ``physics`` constraints as the file gives them (their
    bones, targets and slots checked), with a warning that they are not applied."""
    out: dict[str, list[dict[str, Any]]] = {}
    for kind in ("transform", "path", "physics"):
        items = doc.field_arr(doc.root, kind, "")
        for i, raw in enumerate(items):
            where = f"{kind}[{i}]"
            c = doc.obj(raw, where)
            doc.name_of(c, where)
            names = doc.field_arr(c, "bones", where) if kind != "physics" else \
                [c.get("bone")]
            for k, b in enumerate(names):
                _bone(doc, bones, b, f"{where}.bones[{k}]" if kind != "physics"
                      else f"{where}.bone")
            target = c.get("target")
            if kind == "transform":
                _bone(doc, bones, target, f"{where}.target")
            elif kind == "path" and target not in slots:
                raise doc.error(f"{where}.target", f"slot {target!r} is not a slot of the "
                                "skeleton")
        if items:
            out[kind] = items
            doc.warn(kind, f"{len(items)} {kind} constraint(s) are kept as data; bones does "
                     "not apply them")
    return out


def _bone(doc: Document, bones: SpineBones, name: object, where: str) -> int:
    if not isinstance(name, str) or name not in bones.index:
        raise doc.error(where, f"bone {name!r} is not a bone of the skeleton")
    return bones.index[name]
