"""The parsed Spine JSON document: typed field access that names the JSON path of every error.

Every reader module takes a :class:`Document` and asks it for fields: ``doc.num(obj, "x",
0.0, where)`` returns a float or raises a :class:`bones.FormatError` naming the file, the
skeleton and the JSON path (``bones[3].rotation``). Number lists (vertices, uvs, curves)
become float64 arrays in one conversion, checked finite.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.errors import Diagnostics, FormatError, excerpt

#: The Spine versions read (major, minor): 4.0-4.2, and 3.8 with its own curve encoding.
VERSIONS = ((3, 8), (4, 0), (4, 1), (4, 2))
_VERSION = re.compile(r"\s*(\d+)\.(\d+)")
#: Arrays that the file's numbers expand to (draw orders of every key, deform offsets of
#: every vertex) may hold this many values per byte of the file, and at least
#: :data:`MIN_EXPANSION` values: a small file cannot ask for gigabytes.
EXPANSION_PER_BYTE = 16
MIN_EXPANSION = 1 << 22
_NUMBER_TYPES = frozenset({int, float})


class Document:
    """One Spine JSON file: its root object, version, and where errors and warnings go.

    path: the file; name: the skeleton's name (the file's stem, as Spine names it);
    version: (major, minor); diag: the warnings (strict turns them into errors);
    budget: values the reader may still expand the file's data into (see
    :data:`EXPANSION_PER_BYTE`).
    """

    def __init__(self, path: Path, root: object, size: int, strict: bool) -> None:
        self.path = path
        self.name = path.name.removesuffix(".json")
        self.diag = Diagnostics(path, strict)
        self.budget = max(MIN_EXPANSION, EXPANSION_PER_BYTE * size)
        self.root = self.obj(root, "the document")
        skeleton = self.obj(self.root.get("skeleton", {}), "skeleton")
        spine = skeleton.get("spine")
        if not isinstance(spine, str):
            raise self.error("skeleton.spine", "the Spine version string (\"4.2.11\") is "
                             f"missing, got {excerpt(spine)}")
        m = _VERSION.match(spine)
        version = (int(m.group(1)), int(m.group(2))) if m else None
        if version not in VERSIONS:
            raise self.error("skeleton.spine", f"Spine version {excerpt(spine)} is not read; "
                             "bones reads Spine JSON 3.8 and 4.0-4.2")
        self.version: tuple[int, int] = version
        self.version_text = spine
        self.skeleton_info = skeleton

    @property
    def v4(self) -> bool:
        """Whether the file is Spine 4.x (else 3.8)."""
        return self.version >= (4, 0)

    # ----------------------------------------------------------------- errors
    def error(self, where: str, message: str) -> FormatError:
        """A FormatError at JSON path `where` of this skeleton, for the caller to raise."""
        return FormatError(f"skeleton {self.name!r}, {where}: {message}", self.path)

    def warn(self, where: str, message: str) -> None:
        """A warning at JSON path `where` (a FormatError in strict mode)."""
        self.diag.warn(f"skeleton {self.name!r}, {where}: {message}")

    def spend(self, values: int, where: str) -> None:
        """Take `values` from the expansion budget; a FormatError once it is spent."""
        self.budget -= values
        if self.budget < 0:
            raise self.error(where, "the file expands to more data than its size allows "
                             f"({EXPANSION_PER_BYTE} values per byte)")

    # ----------------------------------------------------------------- typed fields
    def obj(self, value: object, where: str) -> dict[str, Any]:
        """`value` as a JSON object."""
        if not isinstance(value, dict):
            raise self.error(where, f"expected an object, got {excerpt(value)}")
        return value

    def arr(self, value: object, where: str) -> list[Any]:
        """`value` as a JSON array."""
        if not isinstance(value, list):
            raise self.error(where, f"expected an array, got {excerpt(value)}")
        return value

    def field_obj(self, parent: dict[str, Any], key: str, where: str) -> dict[str, Any]:
        """The object at `parent[key]`, empty where absent."""
        return self.obj(parent.get(key, {}), f"{where}.{key}" if where else key)

    def field_arr(self, parent: dict[str, Any], key: str, where: str) -> list[Any]:
        """The array at `parent[key]`, empty where absent."""
        return self.arr(parent.get(key, []), f"{where}.{key}" if where else key)

    def num(self, parent: dict[str, Any], key: str, default: float, where: str) -> float:
        """The finite number at `parent[key]` (`default` where absent)."""
        value = parent.get(key, default)
        if type(value) not in _NUMBER_TYPES or not math.isfinite(value):
            raise self.error(f"{where}.{key}", f"expected a finite number, got "
                             f"{excerpt(value)}")
        return float(value)

    def int_(self, parent: dict[str, Any], key: str, default: int, where: str) -> int:
        """The integer at `parent[key]` (`default` where absent)."""
        value = parent.get(key, default)
        if type(value) is not int:
            raise self.error(f"{where}.{key}", f"expected an integer, got {excerpt(value)}")
        return value

    def text(self, parent: dict[str, Any], key: str, default: str | None, where: str
             ) -> str | None:
        """The string at `parent[key]` (`default` where absent)."""
        value = parent.get(key, default)
        if value is not None and not isinstance(value, str):
            raise self.error(f"{where}.{key}", f"expected a string, got {excerpt(value)}")
        return value

    def name_of(self, parent: dict[str, Any], where: str) -> str:
        """The required non-empty ``name`` string of an element."""
        value = parent.get("name")
        if not isinstance(value, str) or not value:
            raise self.error(f"{where}.name", f"expected a non-empty name, got "
                             f"{excerpt(value)}")
        return value

    def flag(self, parent: dict[str, Any], key: str, default: bool, where: str) -> bool:
        """The boolean at `parent[key]` (`default` where absent)."""
        value = parent.get(key, default)
        if not isinstance(value, bool):
            raise self.error(f"{where}.{key}", f"expected true or false, got "
                             f"{excerpt(value)}")
        return value

    def choice(self, parent: dict[str, Any], key: str, default: str, choices: tuple[str, ...],
               where: str) -> str:
        """The string at `parent[key]`, one of `choices`."""
        value = parent.get(key, default)
        if value not in choices:
            raise self.error(f"{where}.{key}", f"expected one of {', '.join(choices)}, got "
                             f"{excerpt(value)}")
        return value

    def numbers(self, value: object, where: str, length: int | None = None
                ) -> NDArray[np.float64]:
        """A JSON array of finite numbers as float64 (N,); `length` requires N."""
        items = self.arr(value, where)
        if length is not None and len(items) != length:
            raise self.error(where, f"expected {length} numbers, got {len(items)}")
        if not set(map(type, items)) <= _NUMBER_TYPES:
            bad = next(x for x in items if type(x) not in _NUMBER_TYPES)
            raise self.error(where, f"expected numbers, got {excerpt(bad)}")
        try:
            out = np.array(items, dtype=np.float64)
        except OverflowError:
            raise self.error(where, "a number beyond float64's range") from None
        if not np.isfinite(out).all():
            raise self.error(f"{where}[{int(np.flatnonzero(~np.isfinite(out))[0])}]",
                             "expected a finite number")
        return out

    def color(self, parent: dict[str, Any], key: str, default: str | None, where: str,
              width: int = 4) -> NDArray[np.float64] | None:
        """A ``RRGGBBAA`` (`width` 4) or ``RRGGBB`` (3) hex colour as floats 0..1, or None
        where absent without a default."""
        value = self.text(parent, key, default, where)
        if value is None:
            return None
        if len(value) != 2 * width or not re.fullmatch(r"[0-9A-Fa-f]+", value):
            form = "RRGGBBAA" if width == 4 else "RRGGBB"
            raise self.error(f"{where}.{key}", f"expected a {form} hex colour, got "
                             f"{excerpt(value)}")
        return np.array([int(value[i:i + 2], 16) for i in range(0, 2 * width, 2)]) / 255.0


def color_hex(rgba: NDArray[np.float64]) -> str:
    """Colour components 0..1 as Spine's ``rrggbbaa`` (or ``rrggbb``) hex string."""
    return "".join(f"{round(float(np.clip(c, 0.0, 1.0)) * 255):02x}" for c in rgba)
