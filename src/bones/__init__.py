"""bones: skeletal animation for Python.

One import gives the public surface::

    import bones
    asset = bones.load("starSkel.txt")
    pose = asset.skeleton.rest_pose()
    world = bones.fk(asset.skeleton, pose)      # (..., J, D+1, D+1)

``import bones`` is light: each name below loads its module (and NumPy, Numba, ...) the first
time it is used, so a command pays only for what it touches.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "Clip": "bones.anim",
    "ClipBank": "bones.anim",
    "Event": "bones.anim",
    "Mixer": "bones.anim",
    "Track": "bones.anim",
    "WeightsTrack": "bones.anim",
    "SlotTrack": "bones.anim",
    "DrawOrderTrack": "bones.anim",
    "DeformTrack": "bones.anim",
    "FormatError": "bones.errors",
    "FormatWarning": "bones.errors",
    "IKConstraint": "bones.ik",
    "IKResult": "bones.ik",
    "apply_constraints": "bones.ik",
    "Asset": "bones.io",
    "load": "bones.io",
    "save": "bones.io",
    "Pose": "bones.pose",
    "bone_state": "bones.pose",
    "clamp_angles": "bones.pose",
    "fk": "bones.pose",
    "heads": "bones.pose",
    "move_to": "bones.pose",
    "pose_from_world": "bones.pose",
    "rotate": "bones.pose",
    "set_angle": "bones.pose",
    "set_length": "bones.pose",
    "tails": "bones.pose",
    "ABSOLUTE": "bones.skeleton",
    "ABSOLUTE_ANGLE": "bones.skeleton",
    "ABSOLUTE_POSITION": "bones.skeleton",
    "INHERIT_ALL": "bones.skeleton",
    "INHERIT_REFLECTION": "bones.skeleton",
    "INHERIT_ROTATION": "bones.skeleton",
    "INHERIT_SCALE": "bones.skeleton",
    "INHERIT_TRANSLATION": "bones.skeleton",
    "SPINE_INHERIT": "bones.skeleton",
    "Skeleton": "bones.skeleton",
    "SkeletonBuilder": "bones.skeleton",
    "Skin": "bones.skin",
    "Material": "bones.skin.material",
    "Morphs": "bones.skin",
    "Atlas": "bones.skin",
    "Slot": "bones.skin",
    "SlotLayer": "bones.skin",
    "draw_list": "bones.skin",
    "retarget": "bones.retarget",   # the package itself, callable as its retarget function
    "physics": "bones.physics",     # the package itself: Contacts, Springs, colliders
    "runtime": "bones.runtime",     # the package itself: Character and its back-ends
    "from_positions": "bones.retarget.fit",
    "from_smpl": "bones.retarget.smpl",
    "show": "bones.view.widget",
    "get_threads": "bones._threads",
    "set_threads": "bones._threads",
}

__all__ = [
    "ABSOLUTE",
    "ABSOLUTE_ANGLE",
    "ABSOLUTE_POSITION",
    "INHERIT_ALL",
    "INHERIT_REFLECTION",
    "INHERIT_ROTATION",
    "INHERIT_SCALE",
    "INHERIT_TRANSLATION",
    "SPINE_INHERIT",
    "Asset",
    "Atlas",
    "Clip",
    "ClipBank",
    "DeformTrack",
    "DrawOrderTrack",
    "Event",
    "FormatError",
    "FormatWarning",
    "IKConstraint",
    "IKResult",
    "Material",
    "Mixer",
    "Morphs",
    "Pose",
    "Skeleton",
    "SkeletonBuilder",
    "Skin",
    "Slot",
    "SlotLayer",
    "SlotTrack",
    "Track",
    "WeightsTrack",
    "apply_constraints",
    "bone_state",
    "clamp_angles",
    "draw_list",
    "fk",
    "from_positions",
    "from_smpl",
    "get_threads",
    "heads",
    "load",
    "move_to",
    "physics",
    "pose_from_world",
    "retarget",
    "rotate",
    "runtime",
    "save",
    "set_angle",
    "set_length",
    "set_threads",
    "show",
    "tails",
]


def _lazy_exports(package: str, exports: dict[str, str], namespace: dict[str, Any]
                  ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package's ``__getattr__`` and ``__dir__`` that import each name of `exports` (name
    -> the module that defines it, or the name's own subpackage ``package.name``, which is
    then the value) on first use and keep it in `namespace` (the package's globals), so
    later uses cost nothing."""

    def attribute(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        imported = importlib.import_module(module)
        value = imported if module == f"{package}.{name}" else getattr(imported, name)
        namespace[name] = value
        return value

    def names() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return attribute, names


__getattr__, __dir__ = _lazy_exports("bones", _EXPORTS, globals())


if TYPE_CHECKING:
    from bones import physics, retarget, runtime
    from bones._threads import get_threads, set_threads
    from bones.anim import (
        Clip,
        ClipBank,
        DeformTrack,
        DrawOrderTrack,
        Event,
        Mixer,
        SlotTrack,
        Track,
        WeightsTrack,
    )
    from bones.errors import FormatError, FormatWarning
    from bones.ik import IKConstraint, IKResult, apply_constraints
    from bones.io import Asset, load, save
    from bones.pose import (
        Pose,
        bone_state,
        clamp_angles,
        fk,
        heads,
        move_to,
        pose_from_world,
        rotate,
        set_angle,
        set_length,
        tails,
    )
    from bones.retarget.fit import from_positions
    from bones.retarget.smpl import from_smpl
    from bones.skeleton import (
        ABSOLUTE,
        ABSOLUTE_ANGLE,
        ABSOLUTE_POSITION,
        INHERIT_ALL,
        INHERIT_REFLECTION,
        INHERIT_ROTATION,
        INHERIT_SCALE,
        INHERIT_TRANSLATION,
        SPINE_INHERIT,
        Skeleton,
        SkeletonBuilder,
    )
    from bones.skin import Atlas, Morphs, Skin, Slot, SlotLayer, draw_list
    from bones.view.widget import show
