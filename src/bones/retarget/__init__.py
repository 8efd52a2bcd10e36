"""Retargeting: a humanoid profile and bone maps between naming schemes, clips moved from one
skeleton onto another, and clips fitted to joint positions or SMPL parameters.

The package is callable: ``bones.retarget(clip, source, target, ...)`` is
:func:`bones.retarget.transfer.retarget`, so the package and the function share one name.
Every name below loads its module on first use.
"""

from __future__ import annotations

import sys
import types
from typing import Any

from bones import _lazy_exports

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "retarget": "bones.retarget.transfer",
    "key_times": "bones.retarget.transfer",
    "BoneMap": "bones.retarget.bonemap",
    "map_bones": "bones.retarget.bonemap",
    "HUMANOID_BONES": "bones.retarget.profile",
    "HUMANOID_PARENTS": "bones.retarget.profile",
    "read_name": "bones.retarget.names",
    "tpose": "bones.retarget.reference",
    "body_frame": "bones.retarget.reference",
    "leg_length": "bones.retarget.reference",
    "find_contacts": "bones.retarget.planting",
    "plant_feet": "bones.retarget.planting",
    "fit_pose": "bones.retarget.fit",
    "from_positions": "bones.retarget.fit",
    "from_smpl": "bones.retarget.smpl",
    "read_smpl_npz": "bones.retarget.smpl",
    "smpl_skeleton": "bones.retarget.smpl",
}

__getattr__, __dir__ = _lazy_exports("bones.retarget", _EXPORTS, globals())


class _CallablePackage(types.ModuleType):
    """This package's module type: calling it calls :func:`retarget`."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.retarget(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
