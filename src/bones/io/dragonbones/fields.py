"""Typed access to the objects of a DragonBones document, with errors that name the place.

Every value the reader takes from the JSON goes through a :class:`Place`: it knows the file,
the armature and the JSON path (``armature[0].bone[3].transform.skX``), so a wrong type or
a missing entry is a :class:`bones.FormatError` saying where and what was expected.
DragonBones' own parser takes missing numbers as their defaults; so does this one.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from bones.errors import FormatError, excerpt


@dataclass(frozen=True)
class Place:
    """A JSON value's place: the file, the armature's name (or None above armatures) and the
    JSON path from the document's root."""

    file: str | os.PathLike | None
    armature: str | None
    path: str

    def at(self, key: str | int) -> Place:
        """The place of member `key` (a name) or item `key` (an index) below this one."""
        step = f"[{key}]" if isinstance(key, int) else (f".{key}" if self.path else key)
        return Place(self.file, self.armature, self.path + step)

    def within(self, armature: str) -> Place:
        """This place inside the armature called `armature`."""
        return Place(self.file, armature, self.path)

    def error(self, message: str) -> FormatError:
        """A FormatError at this place, for the caller to raise."""
        where = f"armature {self.armature!r}: " if self.armature is not None else ""
        return FormatError(f"{where}{self.path or '<root>'}: {message}", self.file)


def _finite(v: Any) -> bool:
    """Whether `v` is a JSON number that is a finite float."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def obj(value: Any, place: Place) -> dict[str, Any]:
    """`value` as a JSON object."""
    if not isinstance(value, dict):
        raise place.error(f"expected an object, got {excerpt(value)}")
    return value


def items(value: Any, place: Place) -> Iterator[tuple[Place, Any]]:
    """The (place, item) pairs of `value`, a JSON array."""
    if not isinstance(value, list):
        raise place.error(f"expected an array, got {excerpt(value)}")
    for i, item in enumerate(value):
        yield place.at(i), item


def member(raw: dict[str, Any], key: str, place: Place) -> Any:
    """The required member `key` of `raw`."""
    if key not in raw:
        raise place.error(f"missing {key!r}")
    return raw[key]


def number(raw: dict[str, Any], key: str, place: Place, default: float = 0.0) -> float:
    """The finite number `raw[key]` (`default` when missing or null, as DragonBones reads it)."""
    value = raw.get(key)
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise place.at(key).error(f"expected a number, got {excerpt(value)}")
    try:
        out = float(value)
    except OverflowError:
        raise place.at(key).error("a number too large for a float") from None
    if not math.isfinite(out):
        raise place.at(key).error(f"expected a finite number, got {excerpt(value)}")
    return out


def integer(raw: dict[str, Any], key: str, place: Place, default: int = 0,
            low: int = 0, high: int = 2**31 - 1) -> int:
    """The whole number `raw[key]` within [low, high] (`default` when missing)."""
    value = number(raw, key, place, float(default))
    if value != int(value) or not low <= value <= high:
        raise place.at(key).error(f"expected a whole number in [{low}, {high}], got "
                                  f"{excerpt(raw.get(key))}")
    return int(value)


def text(raw: dict[str, Any], key: str, place: Place, default: str | None = None) -> str:
    """The string `raw[key]` (`default` when missing; required when `default` is None)."""
    value = raw.get(key)
    if value is None:
        if default is None:
            raise place.error(f"missing {key!r}")
        return default
    if not isinstance(value, str):
        raise place.at(key).error(f"expected a string, got {excerpt(value)}")
    return value


def flag(raw: dict[str, Any], key: str, place: Place, default: bool) -> bool:
    """The boolean `raw[key]` (`default` when missing); 0 and 1 count as booleans."""
    value = raw.get(key)
    if value is None:
        return default
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    raise place.at(key).error(f"expected true or false, got {excerpt(value)}")


def numbers(raw: dict[str, Any], key: str, place: Place, multiple: int = 1,
            required: bool = True) -> list[float] | None:
    """The array of finite numbers `raw[key]`, its length a multiple of `multiple` (None when
    missing and not `required`)."""
    value = raw.get(key)
    if value is None:
        if required:
            raise place.error(f"missing {key!r}")
        return None
    where = place.at(key)
    if not isinstance(value, list):
        raise where.error(f"expected an array of numbers, got {excerpt(value)}")
    for i, v in enumerate(value):
        if not _finite(v):
            raise where.at(i).error(f"expected a finite number, got {excerpt(v)}")
    if len(value) % multiple:
        raise where.error(f"expected a multiple of {multiple} numbers, got {len(value)}")
    return value
