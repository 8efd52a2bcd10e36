"""The canonical humanoid: the bone names of the VRM humanoid (VRM 1.0 ``humanoid.humanBones``)
and the tree they form.

A :class:`bones.retarget.BoneMap` names, for one skeleton, the bone that plays each of these
parts; retargeting moves a clip between two skeletons part by part.
"""

from __future__ import annotations

#: Limb chains in order from the body outwards, by side-free role name.
ARM_ROLES = ("Shoulder", "UpperArm", "LowerArm", "Hand")
LEG_ROLES = ("UpperLeg", "LowerLeg", "Foot", "Toes")
SPINE_ROLES = ("spine", "chest", "upperChest")
FINGER_NAMES = ("Thumb", "Index", "Middle", "Ring", "Little")
FINGER_ROLES = {"Thumb": ("Metacarpal", "Proximal", "Distal"),
                **{f: ("Proximal", "Intermediate", "Distal") for f in FINGER_NAMES[1:]}}


def _tree() -> dict[str, str | None]:
    parents: dict[str, str | None] = {
        "hips": None, "spine": "hips", "chest": "spine", "upperChest": "chest",
        "neck": "upperChest", "head": "neck", "leftEye": "head", "rightEye": "head",
        "jaw": "head",
    }
    for side in ("left", "right"):
        parents.update({
            f"{side}UpperLeg": "hips", f"{side}LowerLeg": f"{side}UpperLeg",
            f"{side}Foot": f"{side}LowerLeg", f"{side}Toes": f"{side}Foot",
            f"{side}Shoulder": "upperChest", f"{side}UpperArm": f"{side}Shoulder",
            f"{side}LowerArm": f"{side}UpperArm", f"{side}Hand": f"{side}LowerArm",
        })
        for finger, parts in FINGER_ROLES.items():
            up = f"{side}Hand"
            for part in parts:
                parents[f"{side}{finger}{part}"] = up
                up = f"{side}{finger}{part}"
    return parents


#: Every humanoid bone -> its parent in the canonical tree (None for the hips).
HUMANOID_PARENTS: dict[str, str | None] = _tree()


#: The humanoid bone names in canonical (parent-first) order.
HUMANOID_BONES: tuple[str, ...] = tuple(HUMANOID_PARENTS)

#: The bones VRM requires of every humanoid.
REQUIRED: frozenset[str] = frozenset({
    "hips", "spine", "head",
    "leftUpperArm", "leftLowerArm", "leftHand", "rightUpperArm", "rightLowerArm", "rightHand",
    "leftUpperLeg", "leftLowerLeg", "leftFoot", "rightUpperLeg", "rightLowerLeg", "rightFoot",
})

#: The bones retargeting needs on both skeletons: the hips (root motion) and both legs
#: (the scale of root motion, foot planting).
RETARGET_REQUIRED: tuple[str, ...] = (
    "hips", "leftUpperLeg", "leftLowerLeg", "leftFoot",
    "rightUpperLeg", "rightLowerLeg", "rightFoot",
)


def side_name(side: str, role: str) -> str:
    """The humanoid name of a sided role: ``side_name("L", "UpperArm")`` is
    ``"leftUpperArm"``."""
    return ("left" if side == "L" else "right") + role


def mirrored(name: str) -> str:
    """The humanoid bone on the other side (``leftHand`` <-> ``rightHand``); unsided names
    come back as they are."""
    if name.startswith("left"):
        return "right" + name[4:]
    if name.startswith("right"):
        return "left" + name[5:]
    return name


#: What retargeting does with the hips' motion: scaled by the ratio of leg lengths, kept as
#: it is, or kept in place (no travel over the ground).
ROOT_MODES = ("scale", "keep", "in_place")
