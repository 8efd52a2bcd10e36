"""Biovision Hierarchy (BVH): motion capture skeletons and per-frame channel values.

Reading follows the format as exporters write it:

- ``HIERARCHY`` with one or more ``ROOT`` joints, each ``JOINT`` with ``OFFSET x y z`` and its
  own ``CHANNELS n ...`` list (any of X/Y/Zposition and X/Y/Zrotation, each at most once, in
  any order; joints of one file may use different orders). Names may hold spaces or colons;
  a name's white space becomes ``_`` in the skeleton (bones' names have none).
- Rotation channels compose in the order CHANNELS lists them, each about the already rotated
  axes (intrinsic): ``Zrotation Yrotation Xrotation`` is ``R = Rz · Ry · Rx``; degrees in
  the file, radians inside. A position channel *replaces* that axis of the joint's OFFSET
  (the root's position channels are its position in the world, as exporters mean them).
- **End Sites are kept as tips**: each becomes a leaf joint without channels named
  ``<parent>_End`` (``_End2``... where that name is taken), its OFFSET as its translation.
  The writer emits such a leaf back as ``End Site``, and any other leaf as a ``JOINT`` (with
  ``CHANNELS 0`` where it has none), keeping its name.
- ``MOTION``: ``Frames: N`` (ASCII digits), ``Frame Time: t`` (``.0083333`` style too), then
  N rows of as many values as all CHANNELS declare. The block is parsed in one pass
  (:mod:`bones.io.bvh.numtext`) and reshaped with NumPy; only the declared rows are stored.
  More rows than declared: the declared frames are kept, with a warning. Fewer rows, a short
  or long row, or a value that is not a finite number: FormatError naming the line. No
  channels at all: no frames (a warning where ``Frames:`` says more than one).
- Lines may end in LF, CR LF or CR; tabs and spaces separate fields; a UTF-8 byte-order mark
  may come first. Parsing and writing are iterative (no recursion at any depth) and linear in
  the file's size.

Every joint has length 0, rest rotation identity and its OFFSET as rest translation.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from bones.errors import Diagnostics
from bones.io.bvh.channels import CHANNEL_NAMES, Channels, channels_to_pose
from bones.io.bvh.numtext import scan_numbers
from bones.io.files import write_text_atomic
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

PathLike = str | os.PathLike

_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
_COUNT = re.compile(r"[0-9]+\Z")
#: The most digits of a frame count (10**18 frames is far beyond any file).
_MAX_COUNT_DIGITS = 18
_BOM = b"\xef\xbb\xbf"
#: The writer indents one tab per level down to this depth, then no further (so that a deep
#: chain's file grows linearly with its joints).
MAX_INDENT = 32
#: The channels the writer gives a joint it has no BVH channel list for.
DEFAULT_ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition",
                         "Zrotation", "Yrotation", "Xrotation")
DEFAULT_CHANNELS = ("Zrotation", "Yrotation", "Xrotation")


@dataclass
class BvhDocument:
    """What a BVH file holds, as arrays.

    skeleton: J joints in file order (parent first), End Sites included as leaf joints.
    channels: per joint, its channel names as written (``()`` for an End Site).
    frame_time: seconds per frame. values: (F, C) the raw MOTION numbers (degrees and file
    units), C the sum of all channel counts, columns in joint order then channel order.
    file_names: per joint, its name as the file spells it (``None`` for an End Site).
    """

    skeleton: Skeleton
    channels: Channels
    frame_time: float
    values: NDArray[np.float64]
    file_names: tuple[str | None, ...] = ()
    warnings: list[str] = field(default_factory=list)

    @property
    def n_frames(self) -> int:
        return self.values.shape[0]

    @property
    def times(self) -> NDArray[np.float64]:
        """Frame times in seconds, shape (F,)."""
        return np.arange(self.n_frames) * self.frame_time

    def poses(self) -> Pose:
        """The local pose of every frame, batch shape (F,)."""
        return channels_to_pose(self.skeleton, self.channels, self.values)


# ------------------------------------------------------------------------------- reading
@dataclass
class _Joint:
    name: str | None
    parent: int
    line: int
    offset: tuple[float, float, float] | None = None
    channels: tuple[str, ...] = ()


class _Lines:
    """The hierarchy's non-blank lines as (line number, text), with a cursor. Lines end at LF,
    CR LF or CR (as in the MOTION block); ``count`` is the number of lines."""

    def __init__(self, text: str, diag: Diagnostics) -> None:
        raw = _TEXT_LINE_END.split(text)
        if raw and raw[-1] == "":
            raw.pop()
        self.count = len(raw)
        self.items = [(i + 1, text) for i, ln in enumerate(raw) if (text := ln.strip())]
        self.pos = 0
        self.diag = diag

    def next(self, expected: str) -> tuple[int, str]:
        if self.pos >= len(self.items):
            last = self.items[-1][0] if self.items else 1
            raise self.diag.error(f"unexpected end of file: expected {expected}", last)
        item = self.items[self.pos]
        self.pos += 1
        return item


def _floats(diag: Diagnostics, toks: list[str], line: int, what: str) -> tuple[float, ...]:
    values = tuple(float(t) if _NUMBER.match(t) else math.inf for t in toks)
    for t, v in zip(toks, values, strict=True):
        if not math.isfinite(v):
            raise diag.error(f"expected {what} (finite numbers), got {t!r}", line)
    return values


def _named(diag: Diagnostics, lines: _Lines, text: str, line: int, keyword: str,
           needs_name: bool = True) -> str:
    """The name after JOINT/ROOT (`keyword`, as the line spells it) on a line, "" for an End
    Site (not `needs_name`); consumes the '{' (on this line or the next)."""
    rest = text[len(keyword):].strip()
    inline = rest.endswith("{")
    if inline:
        rest = rest[:-1].strip()
    if not rest and needs_name:
        raise diag.error(f"expected a joint name after {keyword}", line)
    if not inline:
        number, brace = lines.next("'{'")
        if brace != "{":
            raise diag.error(f"expected '{{' after {keyword} {rest}, got {brace!r}", number)
    return rest


def _parse_joint_body(lines: _Lines, joints: list[_Joint], index: int) -> None:
    """Read a joint's body up to its closing brace, children included (iteratively)."""
    diag = lines.diag
    stack = [index]
    checked: dict[tuple[str, ...], tuple[str, ...]] = {}  # CHANNELS lines seen, their names
    while stack:
        me = joints[stack[-1]]
        line, text = lines.next("OFFSET, CHANNELS, JOINT, End Site or '}'")
        if text == "}":
            if me.offset is None:
                raise diag.error(f"joint {me.name or 'End Site'!r} has no OFFSET", me.line)
            stack.pop()
            continue
        toks = text.split()
        head = toks[0].upper()
        if head == "OFFSET":
            if len(toks) != 4:
                raise diag.error(f"expected OFFSET x y z, got {len(toks) - 1} value(s)", line)
            me.offset = _floats(diag, toks[1:], line, "OFFSET x y z")  # type: ignore[assignment]
        elif head == "CHANNELS":
            key = tuple(toks)
            known = checked.get(key) if me.name is not None else None
            me.channels = known if known is not None else _channels(diag, me, toks, line)
            checked[key] = me.channels
        elif head == "JOINT" or (end := _END_SITE.match(text)):
            if me.name is None:
                raise diag.error("an End Site cannot have children", line)
            joint = head == "JOINT"
            keyword = text[:5] if joint else end.group()
            name = _named(diag, lines, text, line, keyword, needs_name=joint)
            joints.append(_Joint(name if joint else None, stack[-1], line))
            stack.append(len(joints) - 1)
        else:
            raise diag.error(f"expected OFFSET, CHANNELS, JOINT, End Site or '}}', got "
                             f"{toks[0]!r}", line)


def _channels(diag: Diagnostics, me: _Joint, toks: list[str], line: int) -> tuple[str, ...]:
    if me.name is None:
        raise diag.error("an End Site has no CHANNELS", line)
    if len(toks) < 2 or not _COUNT.match(toks[1]):
        raise diag.error("expected CHANNELS <count> <names...> (the count in digits 0-9)",
                         line)
    names = tuple(toks[2:])
    if toks[1].lstrip("0") != str(len(names)).lstrip("0"):
        raise diag.error(f"CHANNELS says {toks[1][:20]} but lists {len(names)} channel(s)",
                         line)
    bad = [c for c in names if c.lower() not in CHANNEL_NAMES]
    if bad:
        raise diag.error(f"unknown channel {bad[0]!r}; expected X/Y/Zposition or "
                         "X/Y/Zrotation", line)
    if len({c.lower() for c in names}) != len(names):
        raise diag.error("a channel is listed twice", line)
    return names


class _NameTable:
    """Unique names as the reader gives them: a name already taken gets the first free
    number after it (``_End2``, ``_End3``...). Each base name remembers the last number it
    tried, so many End Sites of one joint take linear time."""

    def __init__(self) -> None:
        self.taken: set[str] = set()
        self.next_number: dict[str, int] = {}

    def peek(self, base: str) -> str:
        """The name `base` would get now."""
        if base not in self.taken:
            return base
        k = self.next_number.get(base, 2)
        while f"{base}{k}" in self.taken:
            k += 1
        self.next_number[base] = k  # the numbers before k are taken for good
        return f"{base}{k}"

    def claim(self, base: str) -> str:
        """The name `base` gets, now taken."""
        name = self.peek(base)
        self.taken.add(name)
        return name


def _skeleton_names(joints: list[_Joint]) -> list[str]:
    """Unique skeleton names: white space runs become ``_``, an End Site is named
    ``<parent>_End``, numbered where taken (:class:`_NameTable`)."""
    names: list[str] = []
    table = _NameTable()
    for j in joints:
        names.append(table.claim(_SPACES.sub("_", j.name) if j.name is not None
                                 else f"{names[j.parent]}_End"))
    return names


def _header_value(diag: Diagnostics, line: tuple[int, str], key: str) -> str:
    number, text = line
    if not text.lower().replace(" ", "").startswith(key.lower().replace(" ", "") + ":"):
        raise diag.error(f"expected '{key}: ...', got {text!r}", number)
    return text.split(":", 1)[1].strip()


_END_SITE = re.compile(r"end\s*site\b", re.IGNORECASE)
_SPACES = re.compile(r"\s+")
_BLANK = re.compile(rb"[ \t]*\Z")
_BLANK_TO_LINE_END = re.compile(rb"[ \t]*(?=\r|\n|\Z)")
_LINE_END = re.compile(rb"\r\n|\r|\n")
_TEXT_LINE_END = re.compile(r"\r\n|\r|\n")


def parse(data: bytes, path: PathLike | None = None, strict: bool = False) -> BvhDocument:
    """Read a BVH file's bytes. See the module docstring for what is accepted."""
    diag = Diagnostics(path, strict)
    data = data.removeprefix(_BOM)
    found = _motion_line(data)
    if found is None:
        raise diag.error("no MOTION line: expected HIERARCHY ... MOTION", None)
    start, motion_end = found
    try:
        head = data[:start].decode("utf-8")
    except UnicodeDecodeError as e:
        raise diag.error(f"the hierarchy is not UTF-8 text (byte {e.start})",
                         len(_LINE_END.findall(data, 0, e.start)) + 1) from None
    lines = _Lines(head, diag)
    number, text = lines.next("HIERARCHY")
    if text != "HIERARCHY":
        raise diag.error(f"expected HIERARCHY, got {text!r}", number)
    joints: list[_Joint] = []
    while lines.pos < len(lines.items):
        number, text = lines.next("ROOT")
        if text.split()[0] != "ROOT":
            raise diag.error(f"expected 'ROOT name', got {text!r}", number)
        joints.append(_Joint(_named(diag, lines, text, number, "ROOT"), -1, number))
        _parse_joint_body(lines, joints, len(joints) - 1)
    if not joints:
        raise diag.error("expected at least one ROOT before MOTION", len(lines.items) + 1)
    names = _skeleton_names(joints)
    skeleton = Skeleton(names, [j.parent for j in joints], dim=3,
                        rest_translation=[j.offset for j in joints])
    channels = tuple(j.channels for j in joints)
    width = sum(len(c) for c in channels)
    frame_time, values = _parse_motion(data, motion_end, lines.count + 1, width, diag)
    return BvhDocument(skeleton, channels, frame_time, values,
                       tuple(j.name for j in joints), list(diag.messages))


def _motion_line(data: bytes) -> tuple[int, int] | None:
    """The first line that holds the word MOTION alone (spaces and tabs may stand around
    it): (where the line starts, where the blanks after the word end), or None. Each
    occurrence of the word is checked where it stands; every byte is looked at a bounded
    number of times."""
    after_last = 0  # where the previous occurrence ended (a line end must come after it)
    at = data.find(b"MOTION")
    while at >= 0:
        line_start = max(data.rfind(b"\n", after_last, at), data.rfind(b"\r", after_last, at)) + 1
        alone_before = (line_start > 0 or after_last == 0) and _BLANK.match(data, line_start, at)
        after = _BLANK_TO_LINE_END.match(data, at + 6) if alone_before else None
        if after is not None:
            return line_start, after.end()
        after_last = at + 6
        at = data.find(b"MOTION", after_last)
    return None


def _motion_header(data: bytes, pos: int, line: int, diag: Diagnostics
                   ) -> tuple[int, float, int, int, int]:
    """Frames and Frame Time after MOTION (which ends at byte `pos`, on line `line` - 1):
    (frames, frame_time, byte offset after, line after, line of ``Frames:``)."""
    header: list[tuple[int, str]] = []
    while len(header) < 2:
        end = _LINE_END.search(data, pos)
        stop = len(data) if end is None else end.start()
        text = data[pos:stop].decode("utf-8", "replace").strip()
        if text:
            header.append((line, text))
        elif end is None:
            what = "Frames: N" if not header else "Frame Time: t"
            raise diag.error(f"unexpected end of file: expected '{what}'", line)
        pos = len(data) if end is None else end.end()
        line += 1
    frames_text = _header_value(diag, header[0], "Frames")
    if not _COUNT.match(frames_text):
        raise diag.error(f"expected a frame count (digits 0-9), got {frames_text[:40]!r}",
                         header[0][0])
    if len(frames_text.lstrip("0")) > _MAX_COUNT_DIGITS:
        raise diag.error(f"a frame count of {len(frames_text.lstrip('0'))} digits is more "
                         "than any file holds", header[0][0])
    time_text = _header_value(diag, header[1], "Frame Time")
    if not _NUMBER.match(time_text) or not 0 < float(time_text) < np.inf:
        raise diag.error(f"expected a frame time in seconds > 0, got {time_text[:40]!r}",
                         header[1][0])
    frames, frame_time = int(frames_text), float(time_text)
    if not math.isfinite(max(frames - 1, 0) * frame_time):
        raise diag.error(f"Frames: {frames} at Frame Time: {time_text[:40]} s run past the "
                         "largest time a double holds", header[1][0])
    return frames, frame_time, pos, line, header[0][0]


def _parse_motion(data: bytes, pos: int, motion_line: int, width: int, diag: Diagnostics
                  ) -> tuple[float, NDArray[np.float64]]:
    """Frame time and the (F, width) values of the MOTION block after byte `pos`. Only what
    the declared frames use is stored; rows beyond them are counted."""
    frames, frame_time, pos, first, frames_line = _motion_header(data, pos, motion_line, diag)
    numbers = scan_numbers(data, max_values=frames * width, max_rows=frames + 1, start=pos,
                           row_width=width)
    if numbers.bad >= 0:
        at = pos + numbers.bad
        token = re.match(rb"\S*", data[at: at + 40]).group()
        line_start = max(data.rfind(b"\n", pos, at), data.rfind(b"\r", pos, at), pos - 1) + 1
        column = len(data[line_start:at].decode("utf-8", "replace")) + 1
        raise diag.error(f"expected a finite number, got {token[:20].decode('utf-8', 'replace')!r}",
                         first + numbers.bad_line, column)
    if width == 0:
        if numbers.n_values:
            raise diag.error("the frame rows hold values but no joint has CHANNELS",
                             first + int(numbers.row_lines[0]))
        if frames > 1:
            diag.warn(f"Frames: says {frames} but no joint has CHANNELS: the motion holds no "
                      "data and is read as no frames", frames_line)
        return frame_time, np.zeros((0, 0))
    counts = numbers.row_counts
    used = min(frames, counts.size)
    wrong = np.flatnonzero(counts[:used] != width)
    if wrong.size:
        r = int(wrong[0])
        raise diag.error(f"frame {r}: expected {width} values (the CHANNELS add up to "
                         f"{width}), got {int(counts[r])}", first + int(numbers.row_lines[r]))
    if numbers.n_rows < frames:
        raise diag.error(f"Frames: says {frames} but only {numbers.n_rows} frame row(s) follow "
                         "(truncated file?)", frames_line)
    if numbers.n_rows > frames:
        diag.warn(f"Frames: says {frames} but {numbers.n_rows} frame rows follow; the first "
                  f"{frames} are used", frames_line)
    return frame_time, numbers.values[: frames * width].reshape(frames, width)


def read_document(path: PathLike, strict: bool = False) -> BvhDocument:
    """:func:`parse` of a file."""
    return parse(Path(path).read_bytes(), path, strict)


# ------------------------------------------------------------------------------- writing
#: Ten significant digits round values from here on up to a number no double holds.
_TEN_DIGITS_MAX = 1.7976931345e308


def _fmt(v: float) -> str:
    """Ten significant digits, or all seventeen where ten would round past the largest
    double."""
    return f"{v:.10g}" if abs(v) < _TEN_DIGITS_MAX else f"{v:.17g}"


def format_document(doc: BvhDocument) -> str:
    """A BVH file's text: the hierarchy with each joint's channels, then the MOTION rows.

    A leaf joint without channels named ``<parent>_End`` (or ``_End2``..., as the reader names
    End Sites: :func:`end_sites`) is written as ``End Site``; any other joint, a leaf too, as
    ``JOINT name`` with its ``CHANNELS`` (``CHANNELS 0`` where it has none), so its name is
    kept. Values are written with ten significant digits; one tab of indent per level, down
    to :data:`MAX_INDENT` levels.
    """
    s = doc.skeleton
    check_skeleton(s)
    names = doc.file_names or tuple(s.names)
    ends = end_sites(s, doc.channels)
    out = ["HIERARCHY\n"]
    stack: list[tuple[int, bool]] = [(r, False) for r in reversed(s.roots)]
    while stack:
        j, closing = stack.pop()
        pad = "\t" * min(int(s.depths[j]), MAX_INDENT)
        if closing:
            out.append(f"{pad}}}\n")
            continue
        kids = s.children(j)
        end_site = ends[j]
        if end_site:
            out.append(f"{pad}End Site\n")
        else:
            keyword = "ROOT" if s.parents[j] < 0 else "JOINT"
            out.append(f"{pad}{keyword} {names[j] or s.names[j]}\n")
        out.append(f"{pad}{{\n")
        off = " ".join(_fmt(v) for v in s.rest_translation[j])
        out.append(f"{pad}\tOFFSET {off}\n")
        if not end_site:
            out.append(f"{pad}\tCHANNELS {len(doc.channels[j])}"
                       + "".join(f" {c}" for c in doc.channels[j]) + "\n")
        stack.append((j, True))
        stack.extend((k, False) for k in reversed(kids))
    out.append(f"MOTION\nFrames: {doc.n_frames}\nFrame Time: {doc.frame_time:.10g}\n")
    if doc.values.size:
        # The hierarchy is written depth first; the columns follow it.
        starts = np.cumsum([0, *(len(c) for c in doc.channels)])
        columns = np.concatenate([np.arange(starts[j], starts[j + 1]) for j in s.tree_order])
        values = doc.values[:, columns]
        digits = "%.10g" if np.abs(values).max() < _TEN_DIGITS_MAX else "%.17g"
        row = " ".join([digits] * values.shape[1]) + "\n"
        out.append((row * doc.n_frames) % tuple(values.ravel().tolist()))
    return "".join(out)


def end_sites(skeleton: Skeleton, channels: Channels) -> NDArray[np.bool_]:
    """(J,): the joints the writer writes as ``End Site``: leaves without channels whose name
    is the one the reader gives that End Site back (``<parent>_End``, numbered where taken, in
    the order the file lists the joints), so every name survives a round trip."""
    out = np.zeros(skeleton.n_bones, dtype=bool)
    table = _NameTable()
    for j in skeleton.tree_order:
        parent = int(skeleton.parents[j])
        name = skeleton.names[j]
        if parent >= 0 and not skeleton.children(j) and not channels[j]:
            out[j] = table.peek(skeleton.names[parent] + "_End") == name
        table.claim(name)
    return out


def write_document(path: PathLike, doc: BvhDocument) -> None:
    """Write :func:`format_document` atomically."""
    write_text_atomic(path, format_document(doc))


def check_skeleton(skeleton: Skeleton) -> None:
    """ValueError where a skeleton cannot be written as BVH (it must be 3D)."""
    if skeleton.dim != 3:
        raise ValueError(f"BVH holds 3D skeletons; this one is {skeleton.dim}D")


__all__ = ["DEFAULT_CHANNELS", "DEFAULT_ROOT_CHANNELS", "MAX_INDENT", "BvhDocument",
           "check_skeleton", "end_sites", "format_document", "parse", "read_document",
           "write_document"]
