"""Physics settings as JSON (``bones render --physics FILE.json``, the native format's
``extras.physics``, the editor): world colliders, contacts, spring chains and a ragdoll.

::

    {
      "colliders": [{"type": "plane", "point": [40, 0], "normal": [-1, 0], "name": "wall"},
                    {"type": "sphere", "center": [0, 80], "radius": 10},
                    {"type": "capsule", "a": [0, 0], "b": [10, 0], "radius": 2},
                    {"type": "segment", "a": [0, 0], "b": [10, 0]},
                    {"type": "box", "center": [0, -5], "half_size": [50, 5], "rotation": 0}],
      "contacts": {"bones": ["RThigh", "RShin", "RFoot"], "radius": {"RFoot": 4}},
      "springs": [{"chains": [["Hair1", "Hair4"]], "stiffness": 120, "damping": 5,
                   "gravity": [0, -300]}],
      "ragdoll": {"start": 1.5, "gravity": [0, -981], "radius": 6, "strength": 0}
    }

Every section is optional. ``contacts`` takes the keyword arguments of
:class:`bones.physics.Contacts` (the colliders are the file's), each ``springs`` entry those
of :class:`bones.physics.Springs` (``chains`` required; a bone, ``[root, tip]`` or ``[root,
tip, end]`` each), ``ragdoll`` those of :class:`bones.physics.Ragdoll` plus ``start``: the
clip time (seconds) at which the character becomes a ragdoll, limp or powered (``strength``,
``root_strength``: its motors then track the clip), carrying its velocities; ``limp``: the
time its motors let go; ``after``: seconds simulated past the clip's end (default 0).
Springs run last, on top of the contacts' or the ragdoll's pose.

Reading (:meth:`PhysicsSettings.from_json`) checks the document's shape and numbers and
raises :class:`bones.FormatError` naming the source and the JSON place (``colliders[1].
radius``); :meth:`PhysicsSettings.build` checks it against a skeleton, a ValueError naming the
place (an unknown bone, say). Per frame, :class:`PhysicsRun` applies contacts, then springs,
and from ``ragdoll.start`` on the ragdoll.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from bones.errors import FormatError
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

if TYPE_CHECKING:
    from bones.anim.clip import Clip
    from bones.physics.ragdoll import Ragdoll

#: The collider types and their fields: (name, kind) with kind "vector", "number" or
#: "rotation" (a number in 2D, a quaternion in 3D).
COLLIDER_FIELDS: dict[str, tuple[tuple[str, str], ...]] = {
    "plane": (("point", "vector"), ("normal", "vector")),
    "sphere": (("center", "vector"), ("radius", "number")),
    "capsule": (("a", "vector"), ("b", "vector"), ("radius", "number")),
    "segment": (("a", "vector"), ("b", "vector")),
    "box": (("center", "vector"), ("half_size", "vector"), ("rotation", "rotation?")),
}
CONTACT_KEYS = {"bones": "bones", "radius": "per_bone", "reach": "whole", "iterations": "whole",
                "tolerance": "number"}
SPRING_KEYS = {"chains": "chains", "stiffness": "per_bone", "damping": "per_bone",
               "mass": "per_bone", "inertia": "per_bone", "limit": "per_bone",
               "drag": "per_bone", "hit_radius": "per_bone", "mix": "per_bone",
               "gravity": "vectors", "wind": "vectors", "model": "models", "rate": "number"}
RAGDOLL_KEYS = {"start": "number", "limp": "number", "after": "number", "radius": "per_bone",
                "density": "per_bone", "gravity": "vector", "strength": "number",
                "root_strength": "number", "frequency": "number", "rate": "number",
                "iterations": "whole", "friction": "number", "joint_damping": "number",
                "kinematic": "bones"}


class _Checker:
    """Shape and type checks of a JSON document, FormatError naming `source` and the place."""

    def __init__(self, source: str | None) -> None:
        self.source = source

    def fail(self, where: str, what: str) -> FormatError:
        return FormatError(f"{where}: {what}", self.source)

    def obj(self, value: Any, where: str, keys: Mapping[str, str]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected an object, got {type(value).__name__}")
        unknown = sorted(set(value) - set(keys))
        if unknown:
            raise self.fail(f"{where}.{unknown[0]}", f"unknown key (expected one of "
                            f"{', '.join(sorted(keys))})")
        return {k: self.value(v, f"{where}.{k}", keys[k]) for k, v in value.items()}

    def number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            raise self.fail(where, f"expected a finite number, got {value!r}")
        return float(value)

    def vector(self, value: Any, where: str) -> list[float]:
        if not isinstance(value, list) or len(value) not in (2, 3):
            raise self.fail(where, f"expected a vector of 2 or 3 numbers, got {value!r}")
        return [self.number(v, f"{where}[{k}]") for k, v in enumerate(value)]

    def name(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(where, f"expected a bone name, got {value!r}")
        return value

    def value(self, value: Any, where: str, kind: str) -> Any:
        if kind == "number":
            return self.number(value, where)
        if kind == "whole":
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.fail(where, f"expected a whole number, got {value!r}")
            return value
        if kind == "vector":
            return self.vector(value, where)
        if kind == "bones":
            if not isinstance(value, list):
                raise self.fail(where, "expected a list of bone names")
            return [self.name(v, f"{where}[{k}]") for k, v in enumerate(value)]
        if kind in ("per_bone", "vectors", "models"):
            one = {"per_bone": self.number, "vectors": self.vector,
                   "models": self.model}[kind]
            if isinstance(value, dict):
                return {self.name(b, where): one(v, f"{where}.{b}") for b, v in value.items()}
            return one(value, where)
        if kind == "chains":
            if not isinstance(value, list) or not value:
                raise self.fail(where, "expected a list of chains (a bone, [root, tip] or "
                                "[root, tip, end])")
            return [self.chain(v, f"{where}[{k}]") for k, v in enumerate(value)]
        raise AssertionError(kind)

    def model(self, value: Any, where: str) -> str:
        if value not in ("spine", "vrm"):
            raise self.fail(where, f'expected "spine" or "vrm", got {value!r}')
        return value

    def chain(self, value: Any, where: str) -> str | list[str]:
        if isinstance(value, str):
            return self.name(value, where)
        if not isinstance(value, list) or len(value) not in (2, 3):
            raise self.fail(where, f"expected a bone or [root, tip] or [root, tip, end], got "
                            f"{value!r}")
        return [self.name(v, f"{where}[{k}]") for k, v in enumerate(value)]

    def collider(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected an object, got {type(value).__name__}")
        kind = value.get("type")
        if not isinstance(kind, str) or kind not in COLLIDER_FIELDS:
            raise self.fail(f"{where}.type", f"expected one of {', '.join(COLLIDER_FIELDS)}, "
                            f"got {kind!r}")
        fields = dict(COLLIDER_FIELDS[kind])
        keys = {**{k: v.rstrip("?") for k, v in fields.items()}, "type": "type",
                "name": "name"}
        unknown = sorted(set(value) - set(keys))
        if unknown:
            raise self.fail(f"{where}.{unknown[0]}", f"unknown key for a {kind} (expected "
                            f"{', '.join(sorted(keys))})")
        out: dict[str, Any] = {"type": kind}
        for key, k in fields.items():
            here = f"{where}.{key}"
            if key not in value:
                if k.endswith("?"):
                    continue
                raise self.fail(here, f"missing (a {kind} needs {', '.join(fields)})")
            v = value[key]
            if k == "rotation?":
                out[key] = self.vector(v, here) if isinstance(v, list) else self.number(v, here)
            else:
                out[key] = self.value(v, here, k)
        if "name" in value:
            if not isinstance(value["name"], str):
                raise self.fail(f"{where}.name", "expected a string")
            out["name"] = value["name"]
        return out


def make_collider(doc: Mapping[str, Any]) -> Any:
    """The :mod:`bones.physics.colliders` object of one checked collider entry."""
    from bones.physics import colliders as c

    kind = doc["type"]
    name = {"name": doc["name"]} if "name" in doc else {}
    if kind == "plane":
        return c.Plane(doc["point"], doc["normal"], **name)
    if kind == "sphere":
        return c.Sphere(doc["center"], doc["radius"], **name)
    if kind == "capsule":
        return c.Capsule(doc["a"], doc["b"], doc["radius"], **name)
    if kind == "segment":
        return c.Segment(doc["a"], doc["b"], **name)
    return c.Box(doc["center"], doc["half_size"], doc.get("rotation"), **name)


@dataclass
class PhysicsSettings:
    """A checked physics description (see the module docstring); each part is its JSON
    form. ``source`` names where it came from, for messages."""

    colliders: list[dict[str, Any]] = field(default_factory=list)
    contacts: dict[str, Any] | None = None
    springs: list[dict[str, Any]] = field(default_factory=list)
    ragdoll: dict[str, Any] | None = None
    source: str | None = None

    @classmethod
    def from_json(cls, doc: Any, source: str | None = None, where: str = "") -> PhysicsSettings:
        """Settings from a parsed JSON document; FormatError naming `source` and the place
        (`where` prefixes the places, e.g. ``extras.physics``)."""
        check = _Checker(source)
        at = f"{where}." if where else ""
        top = where or "the document"
        if not isinstance(doc, dict):
            raise check.fail(top, f"expected an object, got {type(doc).__name__}")
        unknown = sorted(set(doc) - {"colliders", "contacts", "springs", "ragdoll"})
        if unknown:
            raise check.fail(f"{at}{unknown[0]}", "unknown key (expected colliders, contacts, "
                             "springs, ragdoll)")
        raw = doc.get("colliders", [])
        if not isinstance(raw, list):
            raise check.fail(f"{at}colliders", "expected a list")
        colliders = [check.collider(c, f"{at}colliders[{k}]") for k, c in enumerate(raw)]
        for k, c in enumerate(colliders):
            try:
                make_collider(c)
            except ValueError as e:
                raise check.fail(f"{at}colliders[{k}]", str(e)) from None
        contacts = (None if doc.get("contacts") is None
                    else check.obj(doc["contacts"], f"{at}contacts", CONTACT_KEYS))
        springs_doc = doc.get("springs", [])
        if isinstance(springs_doc, dict):
            springs_doc = [springs_doc]
        if not isinstance(springs_doc, list):
            raise check.fail(f"{at}springs", "expected an object or a list of objects")
        springs = [check.obj(s, f"{at}springs[{k}]", SPRING_KEYS)
                   for k, s in enumerate(springs_doc)]
        for k, s in enumerate(springs):
            if "chains" not in s:
                raise check.fail(f"{at}springs[{k}].chains", "missing")
        ragdoll = (None if doc.get("ragdoll") is None
                   else check.obj(doc["ragdoll"], f"{at}ragdoll", RAGDOLL_KEYS))
        if ragdoll is not None:
            for key in ("start", "limp", "after"):
                if ragdoll.get(key, 0.0) < 0:
                    raise check.fail(f"{at}ragdoll.{key}", "expected seconds >= 0, got "
                                     f"{ragdoll[key]}")
        return cls(colliders, contacts, springs, ragdoll, source)

    def to_json(self) -> dict[str, Any]:
        """The JSON document (what :meth:`from_json` reads back)."""
        doc: dict[str, Any] = {}
        if self.colliders:
            doc["colliders"] = [dict(c) for c in self.colliders]
        if self.contacts is not None:
            doc["contacts"] = dict(self.contacts)
        if self.springs:
            doc["springs"] = [dict(s) for s in self.springs]
        if self.ragdoll is not None:
            doc["ragdoll"] = dict(self.ragdoll)
        return doc

    def world_colliders(self) -> list[Any]:
        """The colliders as :mod:`bones.physics.colliders` objects."""
        return [make_collider(c) for c in self.colliders]

    def build(self, skeleton: Skeleton) -> PhysicsRun:
        """The stepping objects for `skeleton`; ValueError naming the source and JSON place
        of what does not fit it (an unknown bone, a collider of the other dimension)."""
        return PhysicsRun(self, skeleton)

    def _fail(self, where: str, error: Exception) -> ValueError:
        prefix = f"{self.source}: " if self.source else ""
        return ValueError(f"{prefix}{where}: {error}")


class PhysicsRun:
    """The physics of one character, stepped frame by frame: :meth:`step` takes the
    animated pose and returns it with contacts, springs and (from ``ragdoll.start`` on) the
    ragdoll applied. ``contacts``, ``springs`` and ``ragdoll`` are the stepping objects."""

    def __init__(self, settings: PhysicsSettings, skeleton: Skeleton) -> None:
        from bones.physics.contacts import Contacts
        from bones.physics.springs import Springs

        self.settings = settings
        self.skeleton = skeleton
        colliders = []
        for k, c in enumerate(settings.colliders):
            made = make_collider(c)
            if made.dim != skeleton.dim:
                raise settings._fail(f"colliders[{k}]", ValueError(
                    f"a {made.dim}D collider for a {skeleton.dim}D skeleton"))
            colliders.append(made)
        self.colliders = colliders
        self.contacts = None
        if settings.contacts is not None:
            self.contacts = _made(settings, "contacts", lambda: Contacts(
                skeleton, colliders, **_tuples(settings.contacts)))
        self.springs = [_made(settings, f"springs[{k}]", lambda s=s: Springs(
            skeleton, [tuple(c) if isinstance(c, list) else c for c in s["chains"]],
            colliders=colliders, **_tuples({k: v for k, v in s.items() if k != "chains"})))
            for k, s in enumerate(settings.springs)]
        self.ragdoll: Ragdoll | None = None
        rag = settings.ragdoll
        self.start = None if rag is None else float(rag.get("start", 0.0))
        self.after = 0.0 if rag is None else float(rag.get("after", 0.0))
        self.limp = None if rag is None or "limp" not in rag else float(rag["limp"])
        self._ragdoll_args = {} if rag is None else _tuples(
            {k: v for k, v in rag.items() if k not in ("start", "limp", "after")})
        if rag is not None:  # checked now, against this skeleton
            self._new_ragdoll()
        self._last: Pose | None = None

    def _new_ragdoll(self) -> Ragdoll:
        from bones.physics.ragdoll import Ragdoll

        return _made(self.settings, "ragdoll", lambda: Ragdoll(
            self.skeleton, colliders=self.colliders, **self._ragdoll_args))

    @property
    def events(self) -> list[Any]:
        """The contact events of the last :meth:`step`."""
        return [] if self.contacts is None else list(self.contacts.events)

    def reset(self) -> None:
        """Start again from the next pose: springs at rest, no ragdoll."""
        for s in self.springs:
            s.reset()
        if self.contacts is not None:
            self.contacts.reset()
        self.ragdoll = None
        self._last = None

    def step(self, pose: Pose, time: float, dt: float) -> Pose:
        """The animated `pose` (unbatched) at clip `time` seconds, `dt` seconds after the
        previous call, with the physics applied: contacts (until the ragdoll starts), the
        ragdoll (from ``ragdoll.start``; its motors off from ``ragdoll.limp``), then the
        springs."""
        out = pose
        if self.ragdoll is None:
            if self.contacts is not None:
                out = self.contacts.apply(out, time=time)
            if self.start is not None and time >= self.start - 1e-9:
                self.ragdoll = self._new_ragdoll()
                self.ragdoll.start(out, self._last, dt if self._last is not None else None)
                self._last = out
                out = self.ragdoll.pose()
            else:
                self._last = out
        else:
            if self.limp is not None and time >= self.limp - 1e-9:
                self.ragdoll.strength = self.ragdoll.root_strength = 0.0
            strong = self.ragdoll.strength > 0 or self.ragdoll.root_strength > 0
            out = self.ragdoll.step(dt, pose if strong else None)
        for s in self.springs:
            out = s.step(out, dt)
        return out

    def bake(self, clip: Clip, fps: float, *, name: str | None = None) -> Clip:
        """`clip` played at `fps` through the physics (from a :meth:`reset`), as a clip with
        a key per frame, ``ragdoll.after`` seconds longer than `clip`."""
        from bones.anim.from_poses import clip_from_poses

        if not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive number, got {fps}")
        self.reset()
        frames = math.floor(clip.duration * fps + 1e-9) + 1
        frames += math.ceil(self.after * fps - 1e-9)
        times = np.arange(frames) / fps
        sampled = clip.sample(np.minimum(times, clip.duration))
        dt = 1.0 / fps
        poses = [self.step(sampled[f], float(times[f]), dt) for f in range(frames)]
        return clip_from_poses(name or clip.name, self.skeleton, Pose.stack(poses), fps=fps)


def _tuples(args: Mapping[str, Any]) -> dict[str, Any]:
    """JSON lists of numbers as tuples (vectors), mappings kept."""
    return {k: tuple(v) if isinstance(v, list) and all(isinstance(x, float) for x in v)
            else v for k, v in args.items()}


def _made(settings: PhysicsSettings, where: str, make: Callable[[], Any]) -> Any:
    try:
        return make()
    except (ValueError, KeyError) as e:
        raise settings._fail(where, e) from None
