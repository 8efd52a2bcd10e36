"""What a bone's name says: its side, and the body part its words name.

Names from the common rigs are read alike: Mixamo (``mixamorig:LeftForeArm``), CMU / cgspeed
BVH (``LeftUpLeg``, ``LHipJoint``, ``RThumb``), Unreal's mannequin (``upperarm_l``,
``calf_r``), Rigify's deform bones (``DEF-upper_arm.L.001``), SMPL / SMPL-X (``left_hip``,
``spine1``), VRoid (``J_Bip_L_UpperArm``), 3ds Max Biped (``Bip01 L Thigh``), the Khronos
glTF samples (``leg_joint_R_1``) and the tutorial's 2D fighters (``LArm2``). A name is cut
into words (namespace prefixes, ``camelCase``, ``_ . - :`` and digits), a side word (``Left``,
``L``, ``l``, ``right``, ...) is taken out, and the rest is matched against the part words
below. Nothing is guessed from a name that matches nothing.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

#: Words that carry no meaning of their own (rig prefixes, "joint", "bone", ...).
_FILLER = frozenset({"mixamorig", "def", "org", "mch", "b", "j", "bip", "bip01", "bip001",
                     "skeleton", "joint", "jnt", "bone", "bn", "cc", "base", "c", "sk",
                     "character", "armature", "rig", "ctrl", "deform"})
#: Words of a leaf that marks where a chain ends (BVH End Sites, Mixamo ``HeadTop_End``).
_END_WORDS = frozenset({"end", "nub", "tip", "top", "site", "null"})
#: Words of bones beside a chain that no humanoid part names (twist and roll helpers, IK
#: targets, tails, props).
_EXTRA_WORDS = frozenset({"twist", "roll", "ik", "pole", "target", "tail", "weapon", "prop",
                          "helper", "corrective", "breast", "hair", "cape", "skirt"})

#: Joined part words -> (kind, role). Kinds: hips, spine, neck, head, eye, jaw, arm, leg,
#: finger. Roles name a position in a limb chain (see :mod:`bones.retarget.profile`); None
#: where the word says only the kind ("leg").
_PARTS: dict[str, tuple[str, str | None]] = {
    "hips": ("hips", None), "hip": ("hips", None), "pelvis": ("hips", None),
    "spine": ("spine", None), "chest": ("spine", None), "upperchest": ("spine", None),
    "back": ("spine", None), "lowerback": ("spine", None), "upperback": ("spine", None),
    "ab": ("spine", None), "abdomen": ("spine", None), "torso": ("spine", None),
    "waist": ("spine", None), "stomach": ("spine", None),
    "neck": ("neck", None), "head": ("head", None), "eye": ("eye", None),
    "jaw": ("jaw", None),
    "shoulder": ("arm", "Shoulder"), "clavicle": ("arm", "Shoulder"),
    "collar": ("arm", "Shoulder"), "collarbone": ("arm", "Shoulder"),
    "upperarm": ("arm", "UpperArm"), "uparm": ("arm", "UpperArm"), "arm": ("arm", "UpperArm"),
    "humerus": ("arm", "UpperArm"),
    "forearm": ("arm", "LowerArm"), "lowerarm": ("arm", "LowerArm"), "elbow": ("arm", "LowerArm"),
    "hand": ("arm", "Hand"), "wrist": ("arm", "Hand"), "palm": ("arm", "Hand"),
    "upleg": ("leg", "UpperLeg"), "upperleg": ("leg", "UpperLeg"), "thigh": ("leg", "UpperLeg"),
    "leg": ("leg", None), "lowerleg": ("leg", "LowerLeg"), "shin": ("leg", "LowerLeg"),
    "calf": ("leg", "LowerLeg"), "knee": ("leg", "LowerLeg"), "crus": ("leg", "LowerLeg"),
    "foot": ("leg", "Foot"), "ankle": ("leg", "Foot"),
    "toe": ("leg", "Toes"), "toes": ("leg", "Toes"), "toebase": ("leg", "Toes"),
    "ball": ("leg", "Toes"),
}
#: Finger words -> the humanoid finger.
_FINGERS = {"thumb": "Thumb", "index": "Index", "indexfinger": "Index", "middle": "Middle",
            "middlefinger": "Middle", "ring": "Ring", "ringfinger": "Ring", "pinky": "Little",
            "pinkie": "Little", "little": "Little", "littlefinger": "Little"}

_WORDS = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
_LEFT, _RIGHT = frozenset({"left", "l", "lft"}), frozenset({"right", "r", "rt", "rgt"})


@dataclass(frozen=True)
class NameInfo:
    """What one bone name says.

    side: ``"L"``, ``"R"`` or None; words: the lower-case words left after the side and the
    filler are taken out (digits dropped); kind / role: the body part, see ``_PARTS`` (None
    where no word names one); finger: ``"Thumb"`` ... ``"Little"`` for a finger bone; end:
    the name marks a chain's end; extra: a helper bone beside a chain (twist, IK, tail).
    """

    side: str | None
    words: tuple[str, ...]
    kind: str | None
    role: str | None
    finger: str | None
    end: bool
    extra: bool

    @property
    def core(self) -> str:
        """The words joined, e.g. ``"upleg"`` for ``mixamorig:LeftUpLeg``."""
        return "".join(self.words)


def read_name(name: str) -> NameInfo:
    """Side, words and body part of a bone name (see the module's description)."""
    base = re.split(r"[:|]", name)[-1]
    raw = [w for w in _WORDS.findall(base)]
    side = None
    words: list[str] = []
    for w in raw:
        low = w.lower()
        if side is None and (low in _LEFT or low in _RIGHT):
            side = "L" if low in _LEFT else "R"
            continue
        if low.isdigit() or low in _FILLER:
            continue
        # "Leftarm", "rightfoot": a side glued to the word in lower case
        for prefix, s in (("left", "L"), ("right", "R")):
            if side is None and low.startswith(prefix) and len(low) > len(prefix):
                side, low = s, low[len(prefix):]
        words.append(low)
    end = bool(words) and words[-1] in _END_WORDS
    extra = any(w in _EXTRA_WORDS for w in words)
    meaning = [w for w in words if w not in _END_WORDS]
    kind, role, finger = _part(meaning)
    if kind == "hips" and side is not None:           # "LeftHip", "left_hip": a thigh
        kind, role = "leg", "UpperLeg"
    return NameInfo(side, tuple(words), kind, role, finger, end, extra)


def _part(words: list[str]) -> tuple[str | None, str | None, str | None]:
    """(kind, role, finger) of a name's meaningful words."""
    for w in words:
        if w in _FINGERS:
            return "finger", None, _FINGERS[w]
    if "finger" in words or "fingers" in words:
        return "finger", None, None
    joined = "".join(words)
    if joined in _PARTS:
        kind, role = _PARTS[joined]
        return kind, role, None
    # the last word that names a part decides ("LeftHandIndex" was caught above; "UpperArm"
    # split in two is joined; "arm" in "ForeArm" is caught by the join)
    for i in range(len(words)):
        tail = "".join(words[i:])
        if tail in _PARTS:
            kind, role = _PARTS[tail]
            return kind, role, None
    for w in reversed(words):
        if w in _PARTS:
            kind, role = _PARTS[w]
            return kind, role, None
    return None, None, None
