"""The tutorial's text formats: skeletons (with keyframes), ``[FRAME]`` dumps and meshes.

Skeleton line: ``<'#' × (depth+1)> x y angle length childCount flags name`` optionally followed
by keyframe triples ``time(ms) angle length``. The tutorial's keyframe dump leaves childCount
out (``x y angle length flags name ...``); both layouts are read, the first is written. The
first bone line of a skeleton (or of a ``[FRAME]``) decides its layout for every line after
it, so a line that lost a field is an error rather than a shifted reading.
Angles are radians, lengths and positions in the skeleton's units, key times in milliseconds.

Numbers are written with the tutorial's ``%4.4f``, so a file written here is written again
byte for byte after reading it back.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bones.errors import Diagnostics, FormatError, excerpt
from bones.io.files import write_text_atomic
from bones.skeleton.skeleton import ABSOLUTE, ABSOLUTE_ANGLE, ABSOLUTE_POSITION, Skeleton

FRAME_HEADER = "[FRAME]"
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_INTEGER = re.compile(r"[+-]?\d+\Z")
_LINE_BREAK = re.compile(r"\r\n|\r|\n")
_TOKEN = re.compile(r"\S+")
#: Removes the characters a keyframe number can hold (a string of only those becomes "").
_NUMBER_CHARS = str.maketrans("", "", "0123456789+-.eE \t\v\f")

#: Integers beyond this magnitude are not exact as float64 (the key time array).
_MAX_INTEGER = 2 ** 53
_MAX_INTEGER_DIGITS = len(str(_MAX_INTEGER))

PathLike = str | os.PathLike


@dataclass
class TutorialSkeleton:
    """A skeleton read from the tutorial's format, with its per-bone keyframes.

    keys maps a bone name to a (K, 3) float64 array of rows (time in ms, angle in radians,
    length); bones without keyframes are absent. warnings are ``path:line: message`` strings.
    """

    skeleton: Skeleton
    keys: dict[str, np.ndarray] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


@dataclass
class TutorialMesh:
    """A weighted mesh in the tutorial's format.

    positions (V, 2) in mesh space over the setup pose; bone_ids (V, K) int64 bone ids padded
    with -1; weights (V, K) float64 padded with 0, as written (not normalised).
    """

    positions: np.ndarray
    bone_ids: np.ndarray
    weights: np.ndarray


# --------------------------------------------------------------------------- tokens
def _tokens(line: str) -> list[tuple[str, int]]:
    """White-space separated tokens with their 1-based columns."""
    return [(m.group(), m.start() + 1) for m in _TOKEN.finditer(line)]


def _head_tokens(line: str, count: int) -> tuple[list[tuple[str, int]], int]:
    """The first `count` tokens of a line with their 1-based columns, and the index in the
    line where the rest (keyframes, which may be millions of tokens) starts."""
    toks = [(m.group(), m.start() + 1) for m in itertools.islice(_TOKEN.finditer(line), count)]
    return toks, (toks[-1][1] - 1 + len(toks[-1][0])) if toks else 0


def _number(diag: Diagnostics, tok: tuple[str, int], line: int, what: str) -> float:
    text, col = tok
    if not _NUMBER.match(text):
        raise diag.error(f"expected {what} (a finite number), got {excerpt(text)}", line, col)
    value = float(text)
    if not math.isfinite(value):
        raise diag.error(f"expected {what} (a finite number), got {excerpt(text)}, which "
                         "overflows", line, col)
    return value


def _integer(diag: Diagnostics, tok: tuple[str, int], line: int, what: str) -> int:
    text, col = tok
    if not _INTEGER.match(text):
        raise diag.error(f"expected {what} (an integer), got {excerpt(text)}", line, col)
    digits = text.lstrip("+-").lstrip("0") or "0"
    # More digits than 2**53 has cannot be in range (and int() refuses 4,300 or more).
    value = int(digits) if len(digits) <= _MAX_INTEGER_DIGITS else _MAX_INTEGER
    value = -value if text.startswith("-") else value
    if abs(value) >= _MAX_INTEGER:
        raise diag.error(f"expected {what} (an integer), got {excerpt(text)}, which is out "
                         "of range", line, col)
    return value


def _lines(text: str) -> list[tuple[int, str]]:
    """Non-blank lines with their 1-based numbers; any of LF, CR LF or CR ends a line (and
    nothing else: str.splitlines would also break at form feeds and Unicode separators)."""
    return [(i + 1, ln) for i, ln in enumerate(_LINE_BREAK.split(text)) if ln.strip()]


def _decode(data: bytes, path: PathLike | None) -> str:
    """UTF-8 text without its byte-order mark, if it has one."""
    try:
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as e:
        line = len(_LINE_BREAK.findall(data[: e.start].decode("utf-8"))) + 1
        raise FormatError(f"not UTF-8 text (byte {e.start})", path, line) from None


# --------------------------------------------------------------------------- skeleton
_LAYOUTS = {True: "x y angle length childCount flags name",
            False: "x y angle length flags name"}


def _has_child_count(toks: list[tuple[str, int]]) -> bool | None:
    """The layout a bone line's fields fit (with childCount or without), None if neither;
    with childCount where both fit."""
    if len(toks) >= 8 and all(_INTEGER.match(t[0]) for t in toks[5:7]):
        return True
    if len(toks) >= 7 and _INTEGER.match(toks[5][0]):
        return False
    return None


@dataclass
class _BoneRows:
    """One skeleton's bone lines as read: names, parent ids, (J, 5) rows of x, y, angle,
    length and flags, keyframes by bone name, and the warnings they gave."""

    names: list[str]
    parents: list[int]
    rows: np.ndarray
    keys: dict[str, np.ndarray]
    warnings: list[str]

    def skeleton(self) -> TutorialSkeleton:
        data = self.rows
        skeleton = Skeleton(self.names, self.parents, dim=2, rest_translation=data[:, :2],
                            rest_rotation=data[:, 2], rest_length=data[:, 3],
                            flags=data[:, 4].astype(np.uint8))
        return TutorialSkeleton(skeleton, self.keys, self.warnings)


def _parse_bone_lines(lines: list[tuple[int, str]], diag: Diagnostics) -> TutorialSkeleton:
    return _read_bone_rows(lines, diag).skeleton()


def _read_bone_rows(lines: list[tuple[int, str]], diag: Diagnostics) -> _BoneRows:
    first_warning = len(diag.messages)
    layout_line, (first_toks, _) = lines[0][0], _head_tokens(lines[0][1], 8)
    with_count = _has_child_count(first_toks)
    if with_count is None:
        raise diag.error(f"expected '{_LAYOUTS[True]}' after the '#'s, got "
                         + (f"{len(first_toks) - 1} field(s)" if len(first_toks) < 8
                            else "fields that fit neither layout"), layout_line,
                         first_toks[0][1])
    names: list[str] = []
    parents: list[int] = []
    depths: list[int] = []
    rows: list[tuple[float, float, float, float, int]] = []
    declared: list[tuple[int, int]] = []
    keys: dict[str, np.ndarray] = {}
    seen: dict[str, int] = {}
    fields = 8 if with_count else 7
    for number, text in lines:
        toks, rest_at = _head_tokens(text, fields)
        hashes, col = toks[0]
        if set(hashes) != {"#"}:
            raise diag.error(f"expected '#' × depth followed by a space, got {excerpt(hashes)}",
                             number, col)
        depth = len(hashes) - 1
        if len(toks) < fields:
            raise diag.error(f"expected '{_LAYOUTS[with_count]}' after the '#'s, as on line "
                             f"{layout_line}, got {len(toks) - 1} field(s)", number, col)
        x = _number(diag, toks[1], number, "x")
        y = _number(diag, toks[2], number, "y")
        angle = _number(diag, toks[3], number, "angle in radians")
        length = _number(diag, toks[4], number, "length")
        if length < 0:
            raise diag.error(f"expected a length >= 0, got {toks[4][0]}", number, toks[4][1])
        if with_count:
            count = _integer(diag, toks[5], number, "childCount")
            flag_tok, name_tok = toks[6], toks[7]
            declared.append((count, number))
        else:
            flag_tok, name_tok = toks[5], toks[6]
            declared.append((-1, number))
        flags = _integer(diag, flag_tok, number, "flags")
        if not 0 <= flags <= ABSOLUTE:
            raise diag.error(f"expected flags 0..3 (1 absolute angle, 2 absolute position), "
                             f"got {flags}", number, flag_tok[1])
        name = name_tok[0]
        if not with_count and _INTEGER.match(name):
            diag.warn(f"bone name {excerpt(name)} is a number: is a field missing? (read as "
                      f"'{_LAYOUTS[False]}')", number)
        if name in seen:
            raise diag.error(f"duplicate bone name {excerpt(name)} (first on line {seen[name]})",
                             number, name_tok[1])
        seen[name] = number
        if depth == 0:
            parent = -1
        elif not names:
            raise diag.error(f"bone {excerpt(name)} at depth {depth} comes before any root "
                             "(a root line has a single '#')", number, col)
        else:
            parent = len(names) - 1
            if depth > depths[-1] + 1:
                diag.warn(f"bone {excerpt(name)}: depth jumps from {depths[-1]} to {depth}; "
                          f"attached to {excerpt(names[-1])} as the tutorial's loader does", number)
                depth = depths[-1] + 1
            while depths[parent] >= depth:
                parent = parents[parent]
        if not text[rest_at:].isspace() and rest_at < len(text):
            keys[name] = _parse_keys(text, rest_at, number, name, diag)
        names.append(name)
        parents.append(parent)
        depths.append(depth)
        rows.append((x, y, angle, length, flags))
    _check_child_counts(names, parents, declared, diag)
    data = np.array(rows, dtype=np.float64).reshape(len(rows), 5)
    return _BoneRows(names, parents, data, keys, diag.messages[first_warning:])


def _parse_keys(text: str, start: int, line: int, name: str, diag: Diagnostics
                ) -> np.ndarray:
    """The keyframe triples of a bone line, from index `start` of its `text`: (K, 3) rows
    (time ms, angle, length). Well-formed keys are read in one vectorised pass over the
    characters (no Python object per token); anything else goes through :func:`_check_keys`,
    which names the first bad token's column."""
    rest = text[start:]
    if not rest.translate(_NUMBER_CHARS):  # only digits, signs, points, exponents, blanks
        table = _vectorised_keys(rest.encode("ascii"))
        if table is not None:
            return table
    return _check_keys(text, start, line, name, diag)


def _any_of(chars: np.ndarray, among: bytes) -> np.ndarray:
    """Where the bytes `chars` are any of `among` (a few comparisons: np.isin would widen
    every byte to 64 bits)."""
    out = chars == among[0]
    for c in among[1:]:
        out |= chars == c
    return out


def _vectorised_keys(data: bytes) -> np.ndarray | None:
    """Keyframe triples from ASCII number text, or None where anything is off: a token count
    not a multiple of 3, a token NumPy does not read, a time with a point or an exponent, a
    value out of range or keys out of order."""
    chars = np.frombuffer(data, dtype=np.uint8)
    blank = _any_of(chars, b" \t\v\f")
    starts = np.flatnonzero(~blank & np.concatenate(([True], blank[:-1])))
    if starts.size == 0 or starts.size % 3:
        return None
    try:
        with warnings.catch_warnings():  # NumPy before 2.3 warns where it stops reading
            warnings.simplefilter("ignore", DeprecationWarning)
            values = np.fromstring(data, dtype=np.float64, sep=" ")
    except ValueError:  # text it cannot read to the end
        return None
    if values.size != starts.size:
        return None
    marked = np.searchsorted(starts, np.flatnonzero(_any_of(chars, b".eE")),
                             side="right") - 1
    if np.any(marked % 3 == 0):
        return None  # a time (every third token) written with a point or an exponent
    table = values.reshape(-1, 3)
    ok = (np.isfinite(table).all() and (table[:, 0] >= 0).all()
          and (table[:, 0] < _MAX_INTEGER).all() and (table[:, 2] >= 0).all()
          and (np.diff(table[:, 0]) > 0).all())
    return table if ok else None


def _check_keys(text: str, start: int, line: int, name: str, diag: Diagnostics
                ) -> np.ndarray:
    """Keyframe triples read token by token, raising a FormatError at the first bad one."""
    toks = ((m.group(), m.start() + 1) for m in _TOKEN.finditer(text, start))
    rows: list[tuple[float, float, float]] = []
    for k, key in enumerate(itertools.zip_longest(toks, toks, toks)):
        t, a, n = key
        if a is None or n is None:
            count = 3 * k + (a is not None) + 1
            raise diag.error(f"bone {excerpt(name)}: keyframes are triples 'time(ms) angle "
                             f"length', got {count} value(s) after the name", line,
                             _tokens(text[start:])[0][1] + start)
        row = (_integer(diag, t, line, f"bone {excerpt(name)} key {k} time in milliseconds"),
               _number(diag, a, line, f"bone {excerpt(name)} key {k} angle"),
               _number(diag, n, line, f"bone {excerpt(name)} key {k} length"))
        if row[0] < 0:
            raise diag.error(f"bone {excerpt(name)} key {k}: time must be >= 0 ms", line, t[1])
        if row[2] < 0:
            raise diag.error(f"bone {excerpt(name)} key {k}: length must be >= 0", line, n[1])
        if rows and row[0] <= rows[-1][0]:
            raise diag.error(f"bone {excerpt(name)} key {k}: time {row[0]} ms must come "
                             f"after {rows[-1][0]} ms (keys in time order, no duplicates)",
                             line, t[1])
        rows.append(row)
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def _check_child_counts(names: list[str], parents: list[int],
                        declared: list[tuple[int, int]], diag: Diagnostics) -> None:
    actual = np.bincount([p for p in parents if p >= 0], minlength=len(names))
    for i, (count, line) in enumerate(declared):
        if count >= 0 and count != actual[i]:
            diag.warn(f"bone {excerpt(names[i])}: childCount says {count} but the '#' depths give "
                      f"{actual[i]} child(ren); the depths are used", line)


def parse_skeleton(text: str, path: PathLike | None = None, strict: bool = False
                   ) -> TutorialSkeleton:
    """Read a skeleton (with any keyframes) from the tutorial's text format.

    Accepts what the tutorial's loader accepts, warning (FormatWarning, also in the result's
    warnings) where a childCount disagrees with the depths or a depth jumps by more than one;
    strict=True makes those warnings FormatErrors. Anything else wrong is a FormatError.
    """
    diag = Diagnostics(path, strict)
    lines = _lines(text)
    if not lines:
        raise diag.error("empty file: expected bone lines '# x y angle length childCount "
                         "flags name'", 1)
    if lines[0][1].strip() == FRAME_HEADER:
        raise diag.error(f"this is a {FRAME_HEADER} dump; read it with parse_frames", lines[0][0])
    return _parse_bone_lines(lines, diag)


def parse_frames(text: str, path: PathLike | None = None, strict: bool = False
                 ) -> list[TutorialSkeleton]:
    """Read the editor's dumps: skeletons each headed by a ``[FRAME]`` line, all with the same
    bones and hierarchy."""
    return [frame.skeleton() for frame in _read_frames(text, path, strict)]


def parse_frame_poses(text: str, path: PathLike | None = None, strict: bool = False
                      ) -> tuple[TutorialSkeleton, np.ndarray]:
    """A ``[FRAME]`` dump as the first frame's skeleton (its warnings: every frame's) and
    every frame's rows, shape (F, J, 5): x, y, angle, length, flags. One Skeleton is built,
    however many frames there are."""
    frames = _read_frames(text, path, strict)
    first = frames[0].skeleton()
    first.warnings = [w for f in frames for w in f.warnings]
    return first, np.stack([f.rows for f in frames])


def _read_frames(text: str, path: PathLike | None, strict: bool) -> list[_BoneRows]:
    diag = Diagnostics(path, strict)
    lines = _lines(text)
    if not lines:
        raise diag.error(f"empty file: expected {FRAME_HEADER} lines each followed by bones", 1)
    if lines[0][1].strip() != FRAME_HEADER:
        raise diag.error(f"expected {FRAME_HEADER} before the first bone", lines[0][0])
    blocks: list[tuple[int, list[tuple[int, str]]]] = []
    for number, text_line in lines:
        if text_line.strip() == FRAME_HEADER:
            blocks.append((number, []))
        else:
            blocks[-1][1].append((number, text_line))
    frames: list[_BoneRows] = []
    for number, block in blocks:
        if not block:
            raise diag.error(f"{FRAME_HEADER} without bones after it", number)
        frame = _read_bone_rows(block, diag)
        first = frames[0] if frames else frame
        if frame.names != first.names or frame.parents != first.parents:
            raise diag.error(f"this frame's bones or hierarchy differ from the first frame's "
                             f"(line {blocks[0][0]})", number)
        frames.append(frame)
    return frames


def _writable_name(name: str, path: PathLike | None, line: int) -> str:
    """`name` if the format can hold it (one token); else a FormatError at the output's line."""
    if not name or any(c.isspace() for c in name):
        raise FormatError(f"bone name {excerpt(name)} is empty or has white space, which the "
                          "tutorial's format cannot hold", path, line)
    return name


def tutorial_flags(skeleton: Skeleton, i: int) -> int:
    """The tutorial's flags for bone i: its own flags, with the inherit bits the tutorial can
    say folded in (no rotation, scale and reflection inherited is flag 1, absolute angle; no
    translation inherited is flag 2, absolute position). Other inherit modes have no flags
    (:func:`bones.io.tutorial.asset.skeleton_notes` says so)."""
    if skeleton.parents[i] < 0:
        return int(skeleton.flags[i])
    bits = int(skeleton.effective_inherit[i])
    angle = ABSOLUTE_ANGLE if (bits & 14) == 0 else 0
    return angle | (ABSOLUTE_POSITION if (bits & 1) == 0 else 0)


def _bone_line(skeleton: Skeleton, i: int, keys: np.ndarray | None,
               path: PathLike | None, line: int) -> str:
    name = _writable_name(skeleton.names[i], path, line)
    x, y = skeleton.rest_translation[i]
    line = "#" * (skeleton.depth(i) + 1) + (
        f" {x:4.4f} {y:4.4f} {skeleton.rest_rotation[i]:4.4f} {skeleton.rest_length[i]:4.4f}"
        f" {len(skeleton.children(i))} {tutorial_flags(skeleton, i)} {name}")
    if keys is not None:
        line += "".join(f" {round(float(t))} {a:4.4f} {n:4.4f}" for t, a, n in keys)
    return line + "\n"


def format_skeleton(skeleton: Skeleton, keys: dict[str, np.ndarray] | None = None,
                    path: PathLike | None = None, first_line: int = 1) -> str:
    """The tutorial's dump (``boneDumpTree``) of a 2D skeleton, bones in tree order, with
    keyframe triples (time in ms, angle, length) appended where `keys` has them.

    A bone name the format cannot hold (empty or with white space) is a FormatError naming
    `path` (the file being written) and the line the bone would take (counted from
    `first_line`)."""
    if skeleton.dim != 2:
        raise ValueError(f"the tutorial's format holds 2D skeletons; this one is "
                         f"{skeleton.dim}D")
    keys = keys or {}
    unknown = set(keys) - set(skeleton.names)
    if unknown:
        raise ValueError(f"keyframes for unknown bone(s): {sorted(unknown)}")
    return "".join(_bone_line(skeleton, i, keys.get(skeleton.names[i]), path, first_line + k)
                   for k, i in enumerate(skeleton.tree_order))


def format_frames(skeletons: list[Skeleton], path: PathLike | None = None,
                  first_line: int = 1) -> str:
    """Several skeletons (frames of one puppet) each headed by ``[FRAME]``; `path` and
    `first_line` place a name the format cannot hold, as in :func:`format_skeleton`."""
    out, line = [], first_line
    for s in skeletons:
        out.append(f"{FRAME_HEADER}\n" + format_skeleton(s, path=path, first_line=line + 1))
        line += 1 + len(s.names)
    return "".join(out)


# --------------------------------------------------------------------------- mesh
def parse_mesh(text: str, skeleton: Skeleton, path: PathLike | None = None) -> TutorialMesh:
    """Read a mesh: a vertex count line, then ``x y BoneName weight BoneName weight ...``."""
    diag = Diagnostics(path)
    lines = _lines(text)
    if not lines:
        raise diag.error("empty file: expected a vertex count line", 1)
    count_line, count_text = lines[0]
    count_toks = _tokens(count_text)
    if len(count_toks) != 1:
        raise diag.error("expected a single vertex count on the first line", count_line)
    count = _integer(diag, count_toks[0], count_line, "vertex count")
    rows = lines[1:]
    if count < 0 or count != len(rows):
        raise diag.error(f"the count line says {count} vertices but {len(rows)} vertex row(s) "
                         "follow", count_line, count_toks[0][1])
    positions = np.empty((len(rows), 2))
    influences: list[list[tuple[int, float]]] = []
    for v, (number, text_line) in enumerate(rows):
        toks = _tokens(text_line)
        if len(toks) < 4 or len(toks) % 2:
            raise diag.error(f"vertex {v}: expected 'x y BoneName weight [BoneName weight ...]'",
                             number)
        positions[v] = [_number(diag, toks[0], number, f"vertex {v} x"),
                        _number(diag, toks[1], number, f"vertex {v} y")]
        pairs: list[tuple[int, float]] = []
        for name_tok, w_tok in zip(toks[2::2], toks[3::2], strict=True):
            bone = skeleton.find(name_tok[0])
            if bone is None:
                raise diag.error(f"vertex {v}: unknown bone {excerpt(name_tok[0])}", number,
                                 name_tok[1])
            w = _number(diag, w_tok, number, f"vertex {v} weight for {excerpt(name_tok[0])}")
            if w < 0:
                raise diag.error(f"vertex {v}: weight {w:g} for "
                                 f"{excerpt(name_tok[0])} must be >= 0", number, w_tok[1])
            pairs.append((bone, w))
        if sum(w for _, w in pairs) <= 0:
            raise diag.error(f"vertex {v}: weights sum to 0; a vertex needs some influence",
                             number)
        influences.append(pairs)
    width = max((len(p) for p in influences), default=0)
    bone_ids = np.full((len(rows), width), -1, dtype=np.int64)
    weights = np.zeros((len(rows), width))
    for v, pairs in enumerate(influences):
        for k, (b, w) in enumerate(pairs):
            bone_ids[v, k], weights[v, k] = b, w
    return TutorialMesh(positions, bone_ids, weights)


def format_mesh(mesh: TutorialMesh, skeleton: Skeleton, path: PathLike | None = None) -> str:
    """The tutorial's mesh text: the vertex count, then one row per vertex (a bone name the
    format cannot hold is a FormatError naming `path` and the row's line)."""
    out = [f"{len(mesh.positions)}\n"]
    for v in range(len(mesh.positions)):
        x, y = mesh.positions[v]
        pairs = "".join(f" {_writable_name(skeleton.names[b], path, v + 2)} {w:4.4f}"
                        for b, w in zip(mesh.bone_ids[v], mesh.weights[v], strict=True)
                        if b >= 0)
        out.append(f"{x:4.4f} {y:4.4f}{pairs}\n")
    return "".join(out)


# --------------------------------------------------------------------------- files
def read_text(path: PathLike) -> str:
    """A file's text, decoded as UTF-8 (FormatError naming the line otherwise)."""
    return _decode(Path(path).read_bytes(), path)


def read_skeleton(path: PathLike, strict: bool = False) -> TutorialSkeleton:
    """:func:`parse_skeleton` of a file."""
    return parse_skeleton(read_text(path), path, strict)


def read_frames(path: PathLike, strict: bool = False) -> list[TutorialSkeleton]:
    """:func:`parse_frames` of a file."""
    return parse_frames(read_text(path), path, strict)


def read_frame_poses(path: PathLike, strict: bool = False
                     ) -> tuple[TutorialSkeleton, np.ndarray]:
    """:func:`parse_frame_poses` of a file."""
    return parse_frame_poses(read_text(path), path, strict)


def read_mesh(path: PathLike, skeleton: Skeleton) -> TutorialMesh:
    """:func:`parse_mesh` of a file."""
    return parse_mesh(read_text(path), skeleton, path)


def write_skeleton(path: PathLike, skeleton: Skeleton,
                   keys: dict[str, np.ndarray] | None = None) -> None:
    """Write :func:`format_skeleton` atomically."""
    write_text_atomic(path, format_skeleton(skeleton, keys, path))


def write_frames(path: PathLike, skeletons: list[Skeleton]) -> None:
    """Write :func:`format_frames` atomically."""
    write_text_atomic(path, format_frames(skeletons, path))


def write_mesh(path: PathLike, mesh: TutorialMesh, skeleton: Skeleton) -> None:
    """Write :func:`format_mesh` atomically."""
    write_text_atomic(path, format_mesh(mesh, skeleton, path))
