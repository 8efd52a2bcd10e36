"""Physics after animation and IK, before FK: contacts with world colliders, spring chains
(secondary motion) and ragdolls.

Every piece keeps its state in an object the caller steps once per frame::

    contacts = bones.physics.Contacts(skeleton, [bones.physics.Plane((40, 0), (-1, 0))],
                                      bones=["RThigh", "RShin", "RFoot"])
    springs = bones.physics.Springs(skeleton, [("Hair1", "Hair4")], gravity=(0, -300))
    pose = contacts.apply(mixer.pose(), time=t, mixer=mixer)
    pose = springs.step(pose, dt, mixer=mixer)
    world = bones.fk(skeleton, pose)

Names load on first use (``import bones.physics`` imports no NumPy kernels, no Numba).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any


class SimulationError(RuntimeError):
    """A simulation left the finite numbers (it blew up); the message names the body or
    bone."""


#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "Box": "bones.physics.colliders",
    "BoneCapsule": "bones.physics.colliders",
    "BoneSphere": "bones.physics.colliders",
    "Capsule": "bones.physics.colliders",
    "Plane": "bones.physics.colliders",
    "Segment": "bones.physics.colliders",
    "Sphere": "bones.physics.colliders",
    "ContactEvent": "bones.physics.contacts",
    "ContactState": "bones.physics.contacts",
    "Contacts": "bones.physics.contacts",
    "Springs": "bones.physics.springs",
    "Ragdoll": "bones.physics.ragdoll",
    "skeleton_mjcf": "bones.physics.mjcf",
    "VrmSprings": "bones.physics.vrm",
    "springs_from_vrm": "bones.physics.vrm",
}

__all__ = ["BoneCapsule", "BoneSphere", "Box", "Capsule", "ContactEvent", "ContactState",
           "Contacts", "Plane", "Segment", "SimulationError", "Sphere", "Springs", "VrmSprings",
           "springs_from_vrm"]
__all__ += ["Ragdoll", "skeleton_mjcf"]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'bones.physics' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:
    from bones.physics.colliders import (
        BoneCapsule,
        BoneSphere,
        Box,
        Capsule,
        Plane,
        Segment,
        Sphere,
    )
    from bones.physics.contacts import ContactEvent, Contacts, ContactState
    from bones.physics.mjcf import skeleton_mjcf
    from bones.physics.ragdoll import Ragdoll
    from bones.physics.springs import Springs
    from bones.physics.vrm import VrmSprings, springs_from_vrm
