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
  The writer emits a leaf joint without channels back as ``End Site``.
- ``MOTION``: ``Frames: N``, ``Frame Time: t`` (``.0083333`` style too), then N rows of as
  many values as all CHANNELS declare. The block is parsed in one pass by a Numba kernel
  (:mod:`bones.io.bvh.numtext`) and reshaped with NumPy. More rows than declared: the declared
  frames are kept, with a warning. Fewer rows, a short or long row, or a value that is not a
  finite number: FormatError naming the line.
- Lines may end in LF, CR LF or CR; tabs and spaces separate fields.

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
from bones.io.bvh import _kernels as _bvh_kernels
from bones.io.bvh.numtext import scan_numbers
from bones.io.files import write_text_atomic
from bones.math import euler
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton

PathLike = str | os.PathLike

_CHANNEL = {f"{a}{kind}": (kind, i) for i, a in enumerate("xyz")
            for kind in ("position", "rotation")}
#: The channel names BVH knows, in lower case.
CHANNEL_NAMES = frozenset(_CHANNEL)
_AXES = "XYZ"
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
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
    channels: tuple[tuple[str, ...], ...]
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


# ------------------------------------------------------------------------------- channels
def _layout(channels: tuple[tuple[str, ...], ...]) -> list[tuple[int, int, str, int]]:
    """(column, joint, kind, axis) of every channel, in column order."""
    out = []
    col = 0
    for j, chans in enumerate(channels):
        for c in chans:
            kind, axis = _CHANNEL[c.lower()]
            out.append((col, j, kind, axis))
            col += 1
    return out


def _rotation_groups(channels: tuple[tuple[str, ...], ...]
                     ) -> dict[tuple[int, ...], tuple[list[int], list[list[int]]]]:
    """Joints grouped by their rotation axis sequence: axes -> (joints, columns per joint)."""
    groups: dict[tuple[int, ...], tuple[list[int], list[list[int]]]] = {}
    per_joint: dict[int, tuple[list[int], list[int]]] = {}
    for col, j, kind, axis in _layout(channels):
        if kind == "rotation":
            axes, cols = per_joint.setdefault(j, ([], []))
            axes.append(axis)
            cols.append(col)
    for j, (axes, cols) in per_joint.items():
        joints, columns = groups.setdefault(tuple(axes), ([], []))
        joints.append(j)
        columns.append(cols)
    return groups


def _column_tables(channels: tuple[tuple[str, ...], ...]
                   ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """(pos_cols, rot_cols, rot_axes), each (J, 3) -1 padded, for the kernel."""
    j = len(channels)
    pos = np.full((j, 3), -1, dtype=np.int64)
    rot = np.full((j, 3), -1, dtype=np.int64)
    axes = np.full((j, 3), -1, dtype=np.int64)
    filled = np.zeros(j, dtype=np.int64)
    for col, joint, kind, axis in _layout(channels):
        if kind == "position":
            pos[joint, axis] = col
        else:
            rot[joint, filled[joint]] = col
            axes[joint, filled[joint]] = axis
            filled[joint] += 1
    return pos, rot, axes


def channels_to_arrays(skeleton: Skeleton, channels: tuple[tuple[str, ...], ...],
                       values: NDArray[np.float64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Local translations (F, J, 3) and unit quaternions (F, J, 4) from raw channel values
    (F, C), in one kernel over frames.

    A joint's rotation is the product of its rotation channels in CHANNELS order (degrees),
    its translation the OFFSET with the axes it has position channels for replaced.
    """
    frames = values.shape[0]
    j = skeleton.n_bones
    translation = np.empty((frames, j, 3))
    translation[:] = skeleton.rest_translation
    rotation = np.empty((frames, j, 4))
    pos, rot, axes = _column_tables(channels)
    _bvh_kernels.channels_to_trs(np.ascontiguousarray(values, dtype=np.float64), pos, rot,
                                 axes, translation, rotation)
    return translation, rotation


def channels_to_pose(skeleton: Skeleton, channels: tuple[tuple[str, ...], ...],
                     values: NDArray[np.float64]) -> Pose:
    """Local poses (batch (F,)) from raw channel values (F, C): see channels_to_arrays."""
    translation, rotation = channels_to_arrays(skeleton, channels, values)
    frames, j = translation.shape[:2]
    return Pose(translation, rotation, np.ones((frames, j, 3)), np.zeros((frames, j)))


def pose_to_channels(channels: tuple[tuple[str, ...], ...], pose: Pose) -> NDArray[np.float64]:
    """Raw channel values (F, C) of local poses (batch (F,)): the inverse of channels_to_pose.

    Rotations go back to each joint's own order; a joint with fewer than three rotation
    channels gets the angles of the full order with the missing axes last (exact when its
    rotation has no part about them). Each angle is unwrapped over frames.
    """
    layout = _layout(channels)
    frames = pose.shape[0]
    out = np.empty((frames, len(layout)))
    for col, j, kind, axis in layout:
        if kind == "position":
            out[:, col] = pose.translation[:, j, axis]
    for axes, (joints, columns) in _rotation_groups(channels).items():
        full = list(axes) + [a for a in range(3) if a not in axes]
        order = "".join(_AXES[a] for a in full)
        angles = np.rad2deg(np.unwrap(euler.to_euler(pose.rotation[:, joints], order), axis=0))
        out[:, np.array(columns)] = angles[..., : len(axes)]
    return out


# ------------------------------------------------------------------------------- reading
@dataclass
class _Joint:
    name: str | None
    parent: int
    line: int
    offset: tuple[float, float, float] | None = None
    channels: tuple[str, ...] = ()


class _Lines:
    """The hierarchy's non-blank lines as (line number, text), with a cursor."""

    def __init__(self, text: str, diag: Diagnostics) -> None:
        self.items = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())
                      if ln.strip()]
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
    for t in toks:
        if not (_NUMBER.match(t) and math.isfinite(float(t))):
            raise diag.error(f"expected {what} (finite numbers), got {t!r}", line)
    return tuple(float(t) for t in toks)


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
    while stack:
        me = joints[stack[-1]]
        line, text = lines.next("OFFSET, CHANNELS, JOINT, End Site or '}'")
        toks = text.split()
        head = toks[0].upper()
        if text == "}":
            if me.offset is None:
                raise diag.error(f"joint {me.name or 'End Site'!r} has no OFFSET", me.line)
            stack.pop()
        elif head == "OFFSET":
            if len(toks) != 4:
                raise diag.error(f"expected OFFSET x y z, got {len(toks) - 1} value(s)", line)
            me.offset = _floats(diag, toks[1:], line, "OFFSET x y z")  # type: ignore[assignment]
        elif head == "CHANNELS":
            me.channels = _channels(diag, me, toks, line)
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
    if len(toks) < 2 or not toks[1].isdigit():
        raise diag.error("expected CHANNELS <count> <names...>", line)
    names = tuple(toks[2:])
    if int(toks[1]) != len(names):
        raise diag.error(f"CHANNELS says {int(toks[1])} but lists {len(names)} channel(s)", line)
    bad = [c for c in names if c.lower() not in _CHANNEL]
    if bad:
        raise diag.error(f"unknown channel {bad[0]!r}; expected X/Y/Zposition or "
                         "X/Y/Zrotation", line)
    if len({c.lower() for c in names}) != len(names):
        raise diag.error("a channel is listed twice", line)
    return names


def _skeleton_names(joints: list[_Joint]) -> list[str]:
    names: list[str] = []
    taken: set[str] = set()
    for j in joints:
        base = (re.sub(r"\s+", "_", j.name) if j.name is not None
                else f"{names[j.parent]}_End")
        name, k = base, 2
        while name in taken:
            name, k = f"{base}{k}", k + 1
        taken.add(name)
        names.append(name)
    return names


def _header_value(diag: Diagnostics, line: tuple[int, str], key: str) -> str:
    number, text = line
    if not text.lower().replace(" ", "").startswith(key.lower().replace(" ", "") + ":"):
        raise diag.error(f"expected '{key}: ...', got {text!r}", number)
    return text.split(":", 1)[1].strip()


_END_SITE = re.compile(r"end\s*site\b", re.IGNORECASE)
_MOTION = re.compile(rb"(?:\A|[\r\n])[ \t]*MOTION[ \t]*(?=\r|\n|\Z)")
_LINE_END = re.compile(rb"\r\n|\r|\n")


def parse(data: bytes, path: PathLike | None = None, strict: bool = False) -> BvhDocument:
    """Read a BVH file's bytes. See the module docstring for what is accepted."""
    diag = Diagnostics(path, strict)
    match = _MOTION.search(data)
    if match is None:
        raise diag.error("no MOTION line: expected HIERARCHY ... MOTION", None)
    start = match.start() + (data[match.start():match.start() + 1] in (b"\r", b"\n"))
    try:
        head = data[:start].decode("utf-8")
    except UnicodeDecodeError as e:
        raise diag.error(f"the hierarchy is not UTF-8 text (byte {e.start})",
                         len(data[: e.start].splitlines()) or 1) from None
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
    frame_time, values = _parse_motion(data[match.end():], len(head.splitlines()) + 1, width,
                                       diag)
    return BvhDocument(skeleton, channels, frame_time, values,
                       tuple(j.name for j in joints), list(diag.messages))


def _motion_header(block: bytes, line: int, diag: Diagnostics
                   ) -> tuple[int, float, int, int, int]:
    """Frames and Frame Time after MOTION: (frames, frame_time, byte offset after, line
    after, line of ``Frames:``)."""
    header: list[tuple[int, str]] = []
    pos = 0
    while len(header) < 2:
        end = _LINE_END.search(block, pos)
        stop = len(block) if end is None else end.start()
        text = block[pos:stop].decode("utf-8", "replace").strip()
        if text:
            header.append((line, text))
        elif end is None:
            what = "Frames: N" if not header else "Frame Time: t"
            raise diag.error(f"unexpected end of file: expected '{what}'", line)
        pos = len(block) if end is None else end.end()
        line += 1
    frames_text = _header_value(diag, header[0], "Frames")
    if not frames_text.isdigit():
        raise diag.error(f"expected a frame count, got {frames_text!r}", header[0][0])
    time_text = _header_value(diag, header[1], "Frame Time")
    if not _NUMBER.match(time_text) or not 0 < float(time_text) < np.inf:
        raise diag.error(f"expected a frame time in seconds > 0, got {time_text!r}",
                         header[1][0])
    frames, frame_time = int(frames_text), float(time_text)
    if not math.isfinite(max(frames - 1, 0) * frame_time):
        raise diag.error(f"Frames: {frames} at Frame Time: {time_text} s run past the largest "
                         "time a double holds", header[1][0])
    return frames, frame_time, pos, line, header[0][0]


def _parse_motion(block: bytes, motion_line: int, width: int, diag: Diagnostics
                  ) -> tuple[float, NDArray[np.float64]]:
    frames, frame_time, pos, first, frames_line = _motion_header(block, motion_line, diag)
    values, counts, row_lines, bad, bad_line = scan_numbers(block[pos:])
    if bad >= 0:
        token = re.match(rb"\S*", block[pos + bad:]).group()[:20].decode("utf-8", "replace")
        raise diag.error(f"expected a finite number, got {token!r}", first + bad_line)
    if width == 0:
        return frame_time, np.zeros((frames, 0))
    used = min(frames, counts.size)
    wrong = np.flatnonzero(counts[:used] != width)
    if wrong.size:
        r = int(wrong[0])
        raise diag.error(f"frame {r}: expected {width} values (the CHANNELS add up to "
                         f"{width}), got {int(counts[r])}", first + int(row_lines[r]))
    if counts.size < frames:
        raise diag.error(f"Frames: says {frames} but only {counts.size} frame row(s) follow "
                         "(truncated file?)", frames_line)
    if counts.size > frames:
        diag.warn(f"Frames: says {frames} but {counts.size} frame rows follow; the first "
                  f"{frames} are used", frames_line)
    return frame_time, values[: frames * width].reshape(frames, width)


def read_document(path: PathLike, strict: bool = False) -> BvhDocument:
    """:func:`parse` of a file."""
    return parse(Path(path).read_bytes(), path, strict)


# ------------------------------------------------------------------------------- writing
def _fmt(v: float) -> str:
    return f"{v:.10g}"


def format_document(doc: BvhDocument) -> str:
    """A BVH file's text: the hierarchy with each joint's channels, then the MOTION rows.

    Leaf joints without channels are written as ``End Site``. Values are written with ten
    significant digits.
    """
    s = doc.skeleton
    check_skeleton(s)
    names = doc.file_names or tuple(s.names)
    out = ["HIERARCHY\n"]
    stack: list[tuple[int, bool]] = [(r, False) for r in reversed(s.roots)]
    while stack:
        j, closing = stack.pop()
        depth = int(s.depths[j])
        pad = "\t" * depth
        if closing:
            out.append(f"{pad}}}\n")
            continue
        kids = s.children(j)
        end_site = not kids and not doc.channels[j] and s.parents[j] >= 0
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
        row = " ".join(["%.10g"] * values.shape[1]) + "\n"
        out.append((row * doc.n_frames) % tuple(values.ravel().tolist()))
    return "".join(out)


def write_document(path: PathLike, doc: BvhDocument) -> None:
    """Write :func:`format_document` atomically."""
    write_text_atomic(path, format_document(doc))


def check_skeleton(skeleton: Skeleton) -> None:
    """ValueError where a skeleton cannot be written as BVH (it must be 3D)."""
    if skeleton.dim != 3:
        raise ValueError(f"BVH holds 3D skeletons; this one is {skeleton.dim}D")


__all__ = ["DEFAULT_CHANNELS", "DEFAULT_ROOT_CHANNELS", "BvhDocument", "channels_to_arrays",
           "channels_to_pose", "check_skeleton", "format_document", "parse",
           "pose_to_channels", "read_document", "write_document"]
