"""One pass over a block of white-space separated decimal numbers.

Used for BVH's MOTION block: the whole block is read into one flat float64 array together
with the number of values on every non-blank line, so the caller checks the row lengths and
reshapes with NumPy instead of touching values one at a time in Python. Blocks of at least
:data:`KERNEL_MIN_BYTES` go through a Numba kernel (:func:`bones.io.bvh._kernels.scan`);
smaller ones through Python's ``float`` (Numba is not even imported for them). Both give
exactly float()'s values: the kernel computes the common numbers exactly itself and hands
the rest to float(). Where the caller knows the row width and cores are free, a large
block is cut at line ends into pieces that threads scan at once, each written where it
belongs; a block whose pieces do not fit together as one scan's is scanned again whole.
"""

from __future__ import annotations

import math
import re
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from bones.io.buffers import filled_soon

#: Blocks of this many bytes or more are scanned by the Numba kernel.
KERNEL_MIN_BYTES = 16_384

_NUMBER = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_TOKEN = re.compile(rb"[^ \t]+")
_FIELD = re.compile(rb"[^ \t\r\n]+")
_LINE_END = re.compile(rb"\r\n|\r|\n")
_WHITE_SPACE = b" \t\r\n"
#: Hard tokens (see :func:`bones.io.bvh._kernels.scan`) the kernel collects before the
#: caller converts them.
HARD_BATCH = 1024
#: Bytes of a block each thread scans at least, when a block is scanned in parallel.
MIN_BYTES_PER_THREAD = 1 << 19
#: Pieces a parallel scan cuts per thread (threads take pieces as they come free).
PIECES_PER_THREAD = 2


class Numbers(NamedTuple):
    """What :func:`scan_numbers` found.

    values (min(N, max_values),): the numbers in order; row_counts / row_lines
    (min(R, max_rows),): the value count and 0-based line of each non-blank line;
    n_values N and n_rows R: how many the whole block holds; bad: the byte offset of the first
    token that is not a finite decimal number, or -1, and bad_line its 0-based line (the
    counts then cover what came before it).
    """

    values: NDArray[np.float64]
    row_counts: NDArray[np.int64]
    row_lines: NDArray[np.int64]
    n_values: int
    n_rows: int
    bad: int
    bad_line: int


def scan_numbers(data: bytes, max_values: int | None = None, max_rows: int | None = None,
                 kernel: bool | None = None, *, start: int = 0, row_width: int = 0
                 ) -> Numbers:
    """All numbers in the block ``data[start:]`` (at most `max_values` of them stored, and
    the layout of at most `max_rows` rows), with the layout of the lines that hold them.
    Offsets and lines in the result count from `start`.

    Values are exactly ``float()``'s, on both paths. Lines end at
    LF, CR LF or CR; spaces and tabs separate values. Memory: 8 bytes per stored value and
    16 per stored row, never more than the block can fill (a value and a row take at least
    two bytes each), whatever count the caller passes. kernel: force the Numba kernel (True)
    or the Python path (False); by default the block's size chooses. row_width: the values
    the caller expects on every line (BVH's channel count), or 0; with it, the kernel
    scans pieces of a large block on several threads where cores are free
    (:data:`MIN_BYTES_PER_THREAD`), with the same result.
    """
    size = len(data) - start
    cap_values = size // 2 + 1 if max_values is None else min(max(max_values, 0), size // 2 + 1)
    if kernel is None:
        kernel = size >= KERNEL_MIN_BYTES
    if not kernel:
        return _scan_python(data[start:], cap_values, max_rows)
    # A stored row holds a value and ends at a line end: two bytes at least.
    most_rows = size // 2 + 1
    cap_rows = most_rows if max_rows is None else min(max(max_rows, 0), most_rows)
    # Values the caller expects in full are written at once; a larger cap (more than the
    # caller said or could say) is filled only as far as the block goes.
    values = filled_soon((cap_values,)) if max_values == cap_values else np.empty(cap_values)
    row_counts = np.empty(cap_rows, dtype=np.int64)
    row_lines = np.empty(cap_rows, dtype=np.int64)
    return _scan_kernel(data, start, values, row_counts, row_lines, row_width)


def _scan_kernel(data: bytes, start: int, values: NDArray[np.float64],
                 row_counts: NDArray[np.int64], row_lines: NDArray[np.int64],
                 row_width: int) -> Numbers:
    """:func:`scan_numbers` by the Numba kernel into the arrays given; hard tokens (see
    :func:`bones.io.bvh._kernels.scan`) are converted here with float(), a batch at a time."""
    from bones.io.bvh import _kernels as k

    if len(data) > start and data[-1] in _WHITE_SPACE:
        base = start
        buf = np.frombuffer(data, dtype=np.uint8, offset=start)
    else:  # the kernel reads up to white space: a copy with a space after the last token
        data = data[start:] + b" "
        base = 0
        buf = np.frombuffer(data, dtype=np.uint8)
    if row_width > 0:
        split = _scan_split(data, base, buf, values, row_counts, row_lines, row_width)
        if split is not None:
            return split
    state = np.zeros(k.STATE_SIZE, dtype=np.int64)
    hard = np.empty((3, HARD_BATCH), dtype=np.int64)
    bad = -1
    while True:
        status = k.scan(buf, k.POW10, values, row_counts, row_lines, state, hard)
        if state[k.N_HARD]:
            index, first, stop = hard[:, :state[k.N_HARD]].tolist()
            values[index] = [float(data[base + a:base + b])
                             for a, b in zip(first, stop, strict=True)]
            state[k.N_HARD] = 0
        if status == k.CHECK:
            at = base + int(state[k.AT])
            if math.isfinite(float(_FIELD.match(data, at).group())):
                state[k.APPROVED] = 1
                continue
            status = k.BAD
        if status != k.FULL:
            break
    if status == k.BAD:
        bad = int(state[k.AT])
    nv, nrows, line = (int(state[i]) for i in (k.N_VALUES, k.N_ROWS, k.LINE))
    kept_rows = min(nrows, row_counts.size)
    return Numbers(values[:min(nv, values.size)], row_counts[:kept_rows], row_lines[:kept_rows],
                   nv, nrows, bad, line if bad >= 0 else line + 1)


def _scan_split(data: bytes, base: int, buf: NDArray[np.uint8], values: NDArray[np.float64],
                row_counts: NDArray[np.int64], row_lines: NDArray[np.int64], row_width: int
                ) -> Numbers | None:
    """The kernel's scan of `buf` in pieces on several threads
    (:func:`bones.io.bvh._kernels.scan_split`), or None where one thread is to do it: the
    block is small or the cores are busy, or the pieces did not come out as one scan's
    (blank lines or rows of other widths, CR line ends, hard tokens, a bad token: the
    caller's serial scan then says what it says)."""
    from bones import _threads
    from bones.io.bvh import _kernels as k

    threads = _threads.parallel_for(buf.size, MIN_BYTES_PER_THREAD)
    if threads < 2:
        return None
    bounds = [0]
    for p in range(1, threads * PIECES_PER_THREAD):
        cut = data.find(b"\n", base + buf.size * p // (threads * PIECES_PER_THREAD))
        if cut < 0 or cut + 1 - base >= buf.size:
            break
        if cut + 1 - base > bounds[-1]:
            bounds.append(cut + 1 - base)
    bounds.append(buf.size)
    pieces = len(bounds) - 1
    if pieces < 2:
        return None
    states = np.zeros((pieces, k.STATE_SIZE), dtype=np.int64)
    statuses = np.empty(pieces, dtype=np.int64)
    hards = np.empty((pieces, 3, HARD_BATCH), dtype=np.int64)
    line_feeds = _threads.run_parallel(k.scan_split, threads, buf, k.POW10,
                                       np.array(bounds, dtype=np.int64), row_width, values,
                                       row_counts, row_lines, states, hards, statuses)
    rows = np.diff(line_feeds)[:-1]
    if (statuses != k.DONE).any() or states[:, k.N_HARD].any() \
            or (states[:-1, k.N_ROWS] != rows).any() \
            or (states[:-1, k.N_VALUES] != rows * row_width).any() \
            or (states[:-1, k.LINE] != line_feeds[1:-1]).any():
        return None
    nv, nrows = (int(n) for n in states[:, [k.N_VALUES, k.N_ROWS]].sum(axis=0))
    kept_rows = min(nrows, row_counts.size)
    return Numbers(values[:min(nv, values.size)], row_counts[:kept_rows], row_lines[:kept_rows],
                   nv, nrows, -1, int(states[-1, k.LINE]) + 1)


def _scan_python(block: bytes, cap_values: int, max_rows: int | None) -> Numbers:
    """:func:`scan_numbers` with Python's float, line by line (for small blocks)."""
    values: list[float] = []
    counts: list[int] = []
    lines: list[int] = []
    n_values = n_rows = 0
    pos = line = 0
    bad = -1
    ends = [*_LINE_END.finditer(block), None]
    for end in ends:
        stop = len(block) if end is None else end.start()
        row = 0
        for tok in _TOKEN.finditer(block, pos, stop):
            text = tok.group()
            v = float(text) if _NUMBER.fullmatch(text) else math.inf
            if not math.isfinite(v):
                bad = tok.start()
                break
            if len(values) < cap_values:
                values.append(v)
            n_values += 1
            row += 1
        if row:
            if max_rows is None or n_rows < max_rows:
                counts.append(row)
                lines.append(line)
            n_rows += 1
        if bad >= 0:
            break
        line += 1
        pos = stop if end is None else end.end()
    return Numbers(np.array(values, dtype=np.float64), np.array(counts, dtype=np.int64),
                   np.array(lines, dtype=np.int64), n_values, n_rows, bad,
                   line if bad >= 0 else len(ends))
