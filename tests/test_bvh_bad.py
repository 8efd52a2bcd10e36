"""BVH bad input: a FormatError naming the file and line, never a crash; and fuzzing."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import bones
from bones.io.bvh import document as bvh

from conftest import data_file

GOOD = (
    "HIERARCHY\n"
    "ROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation "
    "Yrotation Xrotation\n"
    "  JOINT Leg\n  {\n    OFFSET 0 -1 0\n    CHANNELS 3 Zrotation Yrotation Xrotation\n"
    "    End Site\n    {\n      OFFSET 0 -1 0\n    }\n  }\n}\n"
    "MOTION\nFrames: 2\nFrame Time: 0.1\n"
    "0 1 2 3 4 5 6 7 8\n"
    "1 2 3 4 5 6 7 8 9\n"
)


def test_frame_times_beyond_a_double_are_a_format_error():
    three = GOOD.replace("Frames: 2", "Frames: 3") + "2 3 4 5 6 7 8 9 10\n"
    assert bvh.parse(three.replace("Frame Time: 0.1", "Frame Time: 8e307").encode(),
                     "x.bvh").n_frames == 3  # the last frame at 1.6e308 s is still a double
    _bad(three.replace("Frame Time: 0.1", "Frame Time: 1e308"), "largest time a double", 18)


def _bad(text: str, match: str, line: int | None):
    with pytest.raises(bones.FormatError, match=match) as e:
        bvh.parse(text.encode(), "x.bvh")
    assert e.value.path == "x.bvh"
    assert e.value.line == line
    return e.value


def test_the_good_file_reads():
    doc = bvh.parse(GOOD.encode(), "x.bvh")
    assert doc.values.shape == (2, 9)


def test_truncated_file():
    _bad(GOOD.rsplit("\n", 2)[0] + "\n", "says 2 but only 1", 17)


def test_frame_count_errors_name_the_frames_line_after_blank_lines():
    spaced = GOOD.replace("MOTION\n", "MOTION\n\n\n")
    _bad(spaced.rsplit("\n", 2)[0] + "\n", "says 2 but only 1", 19)
    with pytest.warns(bones.FormatWarning, match=r"x\.bvh:19: Frames: says 1 but 2"):
        bvh.parse(spaced.replace("Frames: 2", "Frames: 1").encode(), "x.bvh")


def test_truncated_inside_the_hierarchy():
    _bad(GOOD[:80], "no MOTION", None)
    _bad(GOOD.split("  JOINT")[0] + "MOTION\nFrames: 0\nFrame Time: 1\n", "end of file", 5)


def test_row_with_too_few_values():
    _bad(GOOD.replace("0 1 2 3 4 5 6 7 8\n", "0 1 2 3 4 5 6 7\n"),
         "frame 0: expected 9 values.*got 8", 19)


def test_row_with_too_many_values():
    _bad(GOOD.replace("1 2 3 4 5 6 7 8 9\n", "1 2 3 4 5 6 7 8 9 10\n"), "frame 1.*got 10", 20)


def test_last_row_cut_short():
    _bad(GOOD[:-4], "frame 1.*got 7", 20)


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "1e999", "1.2.3", "abc", "1e", "--1",
                                   "0x10"])
def test_non_numeric_values(value):
    _bad(GOOD.replace(" 5 6 7 8 9", f" 5 {value} 7 8 9"), "expected a finite number", 20)


def test_huge_declared_count_does_not_allocate():
    _bad(GOOD.replace("Frames: 2", "Frames: 999999999999999"), "only 2 frame row", 17)


@pytest.mark.parametrize(("old", "new", "match", "line"), [
    ("Frames: 2", "Frames: two", "frame count", 17),
    ("Frames: 2", "Frame: 2", "Frames:", 17),
    ("Frame Time: 0.1", "Frame Time: 0", "frame time", 18),
    ("Frame Time: 0.1", "Frame Time: nan", "frame time", 18),
    ("OFFSET 0 -1 0\n    CH", "OFFSET 0 -1\n    CH", "OFFSET x y z", 8),
    ("OFFSET 0 -1 0\n    CH", "OFFSET 0 x 0\n    CH", "finite numbers", 8),
    ("OFFSET 0 -1 0\n    CH", "OFFSET 0 1e999 0\n    CH", "finite numbers", 8),
    ("CHANNELS 3 Z", "CHANNELS 4 Z", "says 4 but lists 3", 9),
    ("Zrotation Yrotation Xrotation\n    End", "Zrotation Yrotation Wrotation\n    End",
     "unknown channel", 9),
    ("Zrotation Yrotation Xrotation\n    End", "Zrotation Zrotation Xrotation\n    End",
     "twice", 9),
    ("HIERARCHY", "HIERARCHIE", "expected HIERARCHY", 1),
    ("ROOT Hips", "RUT Hips", "ROOT", 2),
    ("  JOINT Leg\n  {", "  JOINT Leg\n  (", "'{'", 7),
    ("  JOINT Leg", "  JOINT", "joint name", 6),
    ("      OFFSET 0 -1 0\n    }", "      OFFSET 0 -1 0\n      CHANNELS 1 Xrotation\n    }",
     "End Site has no CHANNELS", 13),
    ("    OFFSET 0 -1 0\n    CHANNELS", "    CHANNELS", "has no OFFSET", 6),
    ("  OFFSET 0 0 0\n  CHANNELS 6", "  WHAT 0 0 0\n  CHANNELS 6", "expected OFFSET", 4),
])
def test_bad_hierarchy_and_header(old, new, match, line):
    assert old in GOOD
    _bad(GOOD.replace(old, new, 1), match, line)


@pytest.mark.parametrize("spelling", ["end site", "END  SITE", "EndSite", "End Site {"])
def test_end_site_spellings_read(spelling):
    text = GOOD.replace("End Site\n    {", spelling if "{" in spelling else f"{spelling}\n    {{")
    doc = bvh.parse(text.encode(), "x.bvh")
    assert doc.skeleton.names == ("Hips", "Leg", "Leg_End")
    assert doc.channels[2] == () and doc.skeleton.rest_translation[2].tolist() == [0, -1, 0]


def test_not_utf8():
    with pytest.raises(bones.FormatError, match="UTF-8"):
        bvh.parse(GOOD.replace("Hips", "H\udcffps").encode("utf-8", "surrogateescape"), "x")


def test_load_of_a_bad_file_names_it(tmp_path):
    p = tmp_path / "cut.bvh"
    p.write_text(GOOD[:-10])
    with pytest.raises(bones.FormatError, match=r"cut\.bvh:20:"):
        bones.load(p)


# ------------------------------------------------------------------------------- fuzzing
def _fuzz(data: bytes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        try:
            bvh.parse(data, "fuzz.bvh")
        except bones.FormatError:
            pass
        except ValueError as e:  # a Skeleton rule (e.g. duplicate names) worded as ValueError
            raise AssertionError(f"ValueError instead of FormatError: {e}") from e


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=400))
def test_random_bytes(data):
    _fuzz(b"HIERARCHY\n" + data)
    _fuzz(data)


@pytest.fixture(scope="module", params=["test_mocapbank.bvh", "test_freebvh.bvh"])
def real_head(request):
    """The start of a real file (hierarchy and first frames; tabs and CR LF in mocapbank),
    or all of it (freebvh, 99 kB)."""
    data = data_file("bvh", request.param).read_bytes()
    return data[:20000] if request.param == "test_mocapbank.bvh" else data


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow,
                                                  HealthCheck.function_scoped_fixture])
@given(st.data())
def test_mutations_of_a_real_file(real_head, data):
    buf = bytearray(real_head)
    for _ in range(data.draw(st.integers(1, 6))):
        op = data.draw(st.sampled_from(["flip", "cut", "dup", "insert"]))
        i = data.draw(st.integers(0, len(buf) - 1))
        if op == "flip":
            buf[i] = data.draw(st.sampled_from(b" \t\r\n{}-.e0123456789ABCXYZ:"))
        elif op == "cut":
            del buf[i: i + data.draw(st.integers(1, 200))]
        elif op == "dup":
            j = data.draw(st.integers(i, min(len(buf), i + 300)))
            buf[i:i] = buf[i:j]
        else:
            buf[i:i] = data.draw(st.sampled_from([b"nan", b" ", b"\n", b"}", b"{",
                                                  b"JOINT x\n", b"End Site\n", b"1e999"]))
        if not buf:
            break
    _fuzz(bytes(buf))


# ------------------------------------------------------------------------------- numbers
@pytest.mark.parametrize("kernel", [False, True])
def test_number_scanner_reads_what_float_reads(kernel):
    from bones.io.bvh.numtext import scan_numbers

    tokens = ["0e999", "-0e500", "0.000e400", "1e-400", "12345678901234567890123e-5", "+.5",
              "-7.", "1E+3", "123456789012345678901234567890", "2.2250738585072014e-308"]
    found = scan_numbers(" ".join(tokens).encode() + b"\n", kernel=kernel)
    assert found.bad == -1 and found.row_counts.tolist() == [len(tokens)]
    np.testing.assert_array_equal(found.values, [float(t) for t in tokens])
    assert np.signbit(found.values[1])


@settings(max_examples=60)
@given(st.lists(st.floats(-1e307, 1e307), min_size=1, max_size=8),  # rounded, still finite
       st.sampled_from(["%r", "%.6f", "%.10g", "%.3e"]))
@example([0.0007068603058063148], "%r")  # leading zeros hold no significant digits
def test_number_scanner_matches_float_on_any_finite_value(xs, spelling):
    from bones.io.bvh.numtext import scan_numbers

    text = " ".join(repr(x) if spelling == "%r" else spelling % x for x in xs)
    for kernel in (False, True):
        found = scan_numbers(text.encode(), kernel=kernel)
        assert found.bad == -1
        np.testing.assert_array_equal(found.values, [float(t) for t in text.split()])


@settings(max_examples=80, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(st.sampled_from(["1", "-2.5", ".5", "7.", "1e3", "0", "  ", "\t",
                                          "nan", "1e999", "x", "--1", "1e"]),
                         max_size=6).map(" ".join), max_size=8),
       st.sampled_from(["\n", "\r\n", "\r"]),
       st.one_of(st.none(), st.integers(0, 20)), st.one_of(st.none(), st.integers(0, 5)))
def test_both_scanner_paths_agree(rows, newline, max_values, max_rows):
    """The Python path (small blocks) and the Numba kernel give the same values, layout,
    counts and first bad token, with and without storage caps."""
    from bones.io.bvh.numtext import scan_numbers

    block = newline.join(rows).encode()
    small = scan_numbers(block, max_values, max_rows, kernel=False)
    large = scan_numbers(block, max_values, max_rows, kernel=True)
    assert small[3:] == large[3:]
    for a, b in zip(small[:3], large[:3], strict=True):
        np.testing.assert_array_equal(a, b)


def test_scanner_stores_no_more_than_asked():
    from bones.io.bvh.numtext import scan_numbers

    block = b"1 2 3\n4 5 6\n7 8 9\n"
    for kernel in (False, True):
        found = scan_numbers(block, max_values=4, max_rows=1, kernel=kernel)
        assert found.values.tolist() == [1, 2, 3, 4]
        assert found.row_counts.tolist() == [3] and found.n_rows == 3 and found.n_values == 9


# ------------------------------------------------------------------------------- generated
_NAMES = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="{}\r\n"),
                 min_size=0, max_size=6)
_CHANNEL_LISTS = st.lists(st.sampled_from(["Xposition", "Yposition", "Zposition", "Xrotation",
                                           "Yrotation", "Zrotation", "xROTATION", "Wrotation"]),
                          max_size=7)
_NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                     st.integers(-10**30, 10**30).map(str),
                     st.sampled_from(["1e999", "-0", ".5", "5.", "1e", "\u0661", "0x1", ""]))


@st.composite
def _hierarchies(draw):
    """A BVH file from a random joint tree: names, channel lists, offsets, End Sites, a
    declared frame count and rows of random numbers, each piece sometimes wrong."""
    n = draw(st.integers(1, 8))
    parents = [-1] + [draw(st.integers(-1, k - 1)) for k in range(1, n)]
    kids: list[list[int]] = [[] for _ in range(n)]
    for k, p in enumerate(parents):
        if p >= 0:
            kids[p].append(k)
    lines, width = ["HIERARCHY"], 0
    stack = [(k, False) for k in reversed(range(n)) if parents[k] < 0]
    while stack:
        k, closing = stack.pop()
        if closing:
            if draw(st.booleans()):
                lines += ["End Site", "{", "OFFSET " + " ".join(draw(st.lists(
                    _NUMBERS, min_size=3, max_size=3))), "}"]
            lines.append("}")
            continue
        chans = draw(_CHANNEL_LISTS)
        width += len(chans)
        lines += [("ROOT " if parents[k] < 0 else "JOINT ") + draw(_NAMES), "{",
                  "OFFSET " + " ".join(draw(st.lists(_NUMBERS, min_size=3, max_size=3))),
                  f"CHANNELS {draw(st.sampled_from([len(chans), len(chans), 99]))} "
                  + " ".join(chans)]
        stack.append((k, True))
        stack.extend((c, False) for c in reversed(kids[k]))
    frames = draw(st.integers(0, 4))
    declared = draw(st.sampled_from([frames, frames, frames + 1, 10**18, 0]))
    lines += ["MOTION", f"Frames: {declared}",
              "Frame Time: " + draw(st.sampled_from(["0.0333", "1e-300", "1e308", "0", "-1"]))]
    for _ in range(frames):
        row = width + draw(st.sampled_from([0, 0, 0, 1, -1]))
        lines.append(" ".join(draw(st.lists(st.one_of(st.floats(-1e3, 1e3).map(repr), _NUMBERS),
                                            min_size=max(row, 0), max_size=max(row, 0)))))
    return draw(st.sampled_from(["\n", "\r\n", "\r"])).join(lines) + "\n"


@settings(max_examples=150, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(_hierarchies())
def test_generated_hierarchies_give_a_document_or_a_format_error(text):
    """Only FormatError (and FormatWarning) escape; what loads converts to an asset whose
    clip samples, and writes back as BVH that reads again with the same joint names."""
    from bones.io.bvh import asset as bvh_asset

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        try:
            doc = bvh.parse(text.encode(), "gen.bvh")
        except bones.FormatError:
            return
        clips = {}
        if doc.n_frames:
            clips["gen"] = bvh_asset.document_clip(doc, "gen")
            clips["gen"].sample(np.linspace(0, clips["gen"].duration, 3))
        out, _ = bvh_asset.asset_document(bones.Asset(doc.skeleton, clips))
        again = bvh.parse(bvh.format_document(out).encode(), "again.bvh")
    assert again.skeleton.names == doc.skeleton.names
