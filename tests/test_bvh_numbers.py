"""The MOTION number scanner is exact: every value is the double Python's float() gives.

Checked bit for bit on every token of every real BVH file and on generated tokens (signs,
leading zeros, '.5' and '5.', long mantissas, exponents far out, subnormals, the edges of the
largest double), through the Numba kernel and the small-block Python path, and through
:func:`bones.io.bvh.document.parse` on blocks large enough for the kernel. A token that is
not a finite number is a FormatError naming the file, its line and column.
"""

from __future__ import annotations

import contextlib
import re
import warnings

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import bones
from bones.io.bvh import document as bvh
from bones.io.bvh import numtext
from bones.io.bvh.numtext import HARD_BATCH, KERNEL_MIN_BYTES, scan_numbers

from conftest import data_file

FILES = ["01_01.bvh", "Boxing_Toes.bvh", "test_mocapbank.bvh", "test_freebvh.bvh"]


def _bits(values) -> np.ndarray:
    """The doubles' bit patterns (so -0.0 differs from 0.0 and equality is exact)."""
    return np.asarray(values, dtype=np.float64).view(np.int64)


def _motion_block(data: bytes) -> bytes:
    """A BVH file's frame rows: everything after the ``Frame Time`` line."""
    at = data.index(b"Frame Time")
    return data[re.compile(rb"\r\n|\r|\n").search(data, at).end():]


@pytest.mark.parametrize("name", FILES)
@pytest.mark.parametrize("kernel", [True, False])
def test_every_token_of_every_real_file_is_floats_value(name, kernel):
    block = _motion_block(data_file("bvh", name).read_bytes())
    tokens = block.split()
    found = scan_numbers(block, kernel=kernel)
    assert found.bad == -1 and found.n_values == len(tokens)
    np.testing.assert_array_equal(_bits(found.values), _bits([float(t) for t in tokens]))
    rows = [line.split() for line in re.split(rb"\r\n|\r|\n", block)]
    assert found.row_counts.tolist() == [len(r) for r in rows if r]


@pytest.mark.parametrize("name", FILES)
def test_parsed_values_are_floats_values(name):
    data = data_file("bvh", name).read_bytes()
    with warnings.catch_warnings():  # Boxing_Toes has a row more than it declares
        warnings.simplefilter("ignore", bones.FormatWarning)
        doc = bvh.parse(data, name)
    rows = [line.split() for line in re.split(rb"\r\n|\r|\n", _motion_block(data))]
    expected = [[float(t) for t in r] for r in rows if r][:doc.n_frames]
    np.testing.assert_array_equal(_bits(doc.values), _bits(expected))


_EDGES = [
    "0", "-0", "+0", "0.0", "-0.0e-999", "00000000000000000000000000.000000000000000000001",
    ".5", "5.", "+.5", "-5.", "007", "-0007.2500", "1e22", "1e23", "-9007199254740992",
    "9007199254740993", "9007199254740993e-22", "123456789012345678", "1234567890123456789",
    "12345678901234567890", "0.1", "0.30000000000000004", "2.2250738585072011e-308",
    "2.2250738585072014e-308", "4.9406564584124654e-324", "2.4703282292062327e-324",
    "2.4703282292062328e-324", "5e-324", "1e-400", "1.7976931348623157e308",
    "1.7976931348623158e308", "17976931348623157e292", "1e308", "9.999999999999999e307",
    "8.98846567431158e307", "4.35e-2", "1E+3", "1e-22", "1e-23", "3.14159265358979323846",
]


@pytest.mark.parametrize("kernel", [True, False])
def test_edge_tokens_are_floats_values(kernel):
    found = scan_numbers(" ".join(_EDGES).encode() + b"\n", kernel=kernel)
    assert found.bad == -1
    np.testing.assert_array_equal(_bits(found.values), _bits([float(t) for t in _EDGES]))


_DIGITS = st.text("0123456789", max_size=30)


@st.composite
def _tokens(draw) -> str:
    """A decimal token as BVH's grammar spells them: sign, integer digits (leading zeros
    too), an optional point and fraction, an optional exponent (out to +-400)."""
    sign = draw(st.sampled_from(["", "", "-", "+"]))
    whole = draw(_DIGITS)
    point = draw(st.booleans())
    fraction = draw(_DIGITS) if point else ""
    if not whole and not fraction:
        whole = draw(st.sampled_from(["0", "7", "9" * 17]))
    exponent = ""
    if draw(st.booleans()):
        exponent = (draw(st.sampled_from("eE")) + draw(st.sampled_from(["", "+", "-"]))
                    + str(draw(st.integers(0, 400))).zfill(draw(st.integers(1, 4))))
    return sign + whole + ("." if point else "") + fraction + exponent


_FINITE_TEXT = st.floats(allow_nan=False, allow_infinity=False).flatmap(
    lambda x: st.sampled_from([repr(x), f"{x:.17g}", f"{x:.10g}", f"{x:.25e}", f"{x:f}"]))


@settings(max_examples=300)
@given(st.lists(st.one_of(_tokens(), _FINITE_TEXT), min_size=1, max_size=40),
       st.sampled_from([" ", "\t", "  \t"]))
@example(["1.7976931348623159e308", "2"], " ")
@example(["9" * 400, "1"], " ")
def test_generated_tokens_are_floats_values(tokens, space):
    """Finite ones are float()'s bit for bit; the first one float() makes infinite is the
    bad token, at its offset, and both scanner paths say the same."""
    values = [float(t) for t in tokens]
    first_inf = next((k for k, v in enumerate(values) if not np.isfinite(v)), None)
    block = space.join(tokens).encode() + b"\n"
    for kernel in (True, False):
        found = scan_numbers(block, kernel=kernel)
        if first_inf is None:
            assert found.bad == -1
            np.testing.assert_array_equal(_bits(found.values), _bits(values))
        else:
            assert found.bad == len(space.join([*tokens[:first_inf], ""]).encode())
            np.testing.assert_array_equal(_bits(found.values), _bits(values[:first_inf]))
            assert found.n_values == first_inf


def test_many_hard_tokens_are_converted_batch_after_batch():
    """More tokens than the kernel's batch that need float() (17 significant digits,
    exponents past 22, subnormals), some unstored beyond max_values."""
    rng = np.random.default_rng(7)
    count = 3 * HARD_BATCH + 5
    xs = rng.standard_normal(count) * 10.0 ** rng.integers(-320, 300, count)
    text = "\n".join(" ".join(repr(float(x)) for x in row) for row in np.array_split(xs, 400))
    found = scan_numbers(text.encode(), max_values=xs.size - 3, kernel=True)
    assert found.bad == -1 and found.n_values == xs.size and found.n_rows == 400
    np.testing.assert_array_equal(_bits(found.values), _bits(xs[:-3]))


@pytest.mark.parametrize("kernel", [True, False])
def test_a_number_just_below_the_overflow_edge_reads_on(kernel):
    """1e308 <= |x| < 1e309: float() decides finite or not; the scan goes on after a finite
    one and stops at an infinite one with the counts before it."""
    block = b"1 1.7976931348623158e308 -1.79769313486231580793e308 2\n3 1.8e308 4\n"
    found = scan_numbers(block, kernel=kernel)
    assert found.bad == block.index(b"1.8e308") and found.bad_line == 1
    assert found.values.tolist() == [1.0, 1.7976931348623157e308, -1.7976931348623157e308,
                                     2.0, 3.0]
    assert found.n_values == 5 and found.row_counts.tolist() == [4, 1]


def test_a_file_without_a_final_line_end_reads_its_last_number():
    block = b"1 2\n" * (KERNEL_MIN_BYTES // 4) + b"3 4.25e-1"
    for kernel in (True, False):
        found = scan_numbers(block, kernel=kernel)
        assert found.bad == -1 and found.values[-2:].tolist() == [3.0, 0.425]
        assert found.n_rows == KERNEL_MIN_BYTES // 4 + 1


# ------------------------------------------------------------------------------- documents
HEAD = ("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition "
        "Zrotation Yrotation Xrotation\n  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\nMOTION\n")
ROW = "0.125 -1.5e1 3 4.000001 .5 -6.\n"
FRAMES = 4000  # a block of 120 kB: the kernel's path


def _large(row_with_bad: str, at: int, newline: str = "\n") -> bytes:
    rows = [ROW] * FRAMES
    rows[at] = row_with_bad
    text = HEAD + f"Frames: {FRAMES}\nFrame Time: 0.01\n" + "".join(rows)
    return text.replace("\n", newline).encode()


def test_a_large_document_reads_floats_values():
    doc = bvh.parse(_large(ROW, 0), "big.bvh")
    assert doc.values.shape == (FRAMES, 6)
    np.testing.assert_array_equal(doc.values, np.tile([float(t) for t in ROW.split()],
                                                      (FRAMES, 1)))


@pytest.mark.parametrize("value", ["nan", "inf", "1e999", "1.8e308", "1.2.3", "abc", "1e",
                                   "--1", "0x10", "+", ".", "1e+", "5_0", "\u0665"])
@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_a_bad_number_in_a_large_document_names_its_line_and_column(value, newline):
    """The same FormatError as on a small file (tests/test_bvh_bad.py), with the column."""
    row = f"0 1 2  {value} 4 5\n"
    with pytest.raises(bones.FormatError, match="expected a finite number") as e:
        bvh.parse(_large(row, 2500, newline), "big.bvh")
    assert e.value.path == "big.bvh"
    assert e.value.line == HEAD.count("\n") + 3 + 2500
    assert e.value.column == 8
    assert repr(value[:20]) in e.value.message


# ------------------------------------------------------------------------------- the MOTION line
#: The MOTION line as a regular expression: the specification :func:`bvh._motion_line`
#: follows (it finds the same line without trying the pattern at every byte).
_MOTION_SPEC = re.compile(rb"(?:\A|[\r\n])[ \t]*MOTION[ \t]*(?=\r|\n|\Z)")


@settings(max_examples=400)
@given(st.lists(st.sampled_from([b"MOTION", b"MOTION", b" ", b"\t", b"\r", b"\n", b"\r\n",
                                 b"x", b"MOTIO", b"OTION", b"M"]), max_size=14).map(b"".join))
@example(b"MOTIONMOTION\nMOTION")
@example(b"xMOTION \t\r\n MOTION")
def test_the_motion_line_is_found_where_the_pattern_finds_it(data):
    spec = _MOTION_SPEC.search(data)
    expected = None if spec is None else (
        spec.start() + (data[spec.start():spec.start() + 1] in (b"\r", b"\n")), spec.end())
    assert bvh._motion_line(data) == expected


# ------------------------------------------------------------------------------- in pieces
@contextlib.contextmanager
def _two_threads():
    """Blocks of any size scanned in pieces on two threads (whatever the load)."""
    from bones import _threads
    from bones.io.bvh import numtext

    least = numtext.MIN_BYTES_PER_THREAD
    numtext.MIN_BYTES_PER_THREAD = 8
    _threads.set_threads(2)
    try:
        yield
    finally:
        _threads.set_threads(None)
        numtext.MIN_BYTES_PER_THREAD = least


def _same(a, b) -> None:
    assert a[3:] == b[3:]
    for x, y in zip(a[:3], b[:3], strict=True):
        np.testing.assert_array_equal(_bits(x) if x.dtype == np.float64 else x,
                                      _bits(y) if y.dtype == np.float64 else y)


@pytest.mark.parametrize("name", FILES)
def test_real_files_scanned_in_pieces_read_as_in_one(name):
    data = data_file("bvh", name).read_bytes()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        frames, width = bvh.parse(data, name).values.shape
    block = _motion_block(data)
    whole = scan_numbers(block, frames * width, frames + 1, kernel=True)
    with _two_threads():
        pieces = scan_numbers(block, frames * width, frames + 1, kernel=True, row_width=width)
        taken = numtext._scan_split(block, 0, np.frombuffer(block, dtype=np.uint8),
                                    np.empty(frames * width), np.empty(frames + 1, np.int64),
                                    np.empty(frames + 1, np.int64), width)
    assert taken is not None   # the pieces came out as one scan: no serial rescan
    _same(pieces, whole)
    _same(taken, whole)
    np.testing.assert_array_equal(_bits(pieces.values),
                                  _bits([float(t) for t in block.split()][:frames * width]))


_GOOD = ["1", "-2.5", ".5", "7.", "1e3", "0", "-0", "123.456789"]
_ODD = ["1e-30", "0.30000000000000004", "1.7976931348623158e308", "nan", "1e999", "x"]


@st.composite
def _rows(draw) -> tuple[list[str], int]:
    """Rows of `width` plain numbers, now and then one that is blank, of another width or
    holds a token for float() or a bad one."""
    width = draw(st.integers(1, 4))
    good = st.lists(st.sampled_from(_GOOD), min_size=width, max_size=width).map(" ".join)
    odd = st.lists(st.sampled_from(_GOOD + _ODD), max_size=5).map(" ".join)
    rows = draw(st.lists(st.one_of(good, good, good, good, good, odd), min_size=1,
                         max_size=40))
    return rows, width


@settings(max_examples=200)
@given(_rows(), st.sampled_from(["\n", "\r\n", "\n", "\r"]),
       st.one_of(st.none(), st.integers(0, 160)), st.one_of(st.none(), st.integers(0, 40)),
       st.booleans())
def test_a_block_scanned_in_pieces_reads_as_in_one(rows_width, newline, max_values,
                                                   max_rows, final_newline):
    """Blank lines, rows of other widths, CR line ends, tokens for float(), bad tokens and
    storage caps: the pieces give what one scan and the Python path give."""
    rows, width = rows_width
    block = newline.join(rows).encode() + (newline.encode() if final_newline else b"")
    whole = scan_numbers(block, max_values, max_rows, kernel=True)
    with _two_threads():
        _same(scan_numbers(block, max_values, max_rows, kernel=True, row_width=width), whole)
    _same(scan_numbers(block, max_values, max_rows, kernel=False), whole)
