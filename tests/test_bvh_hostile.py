"""Hostile BVH files, written by the tests, read in a child under a 1 GiB address-space cap
and a CPU-time cap (tests/hostile.py): a FormatError naming file and line, or a clean load,
never a crash, a hang or an exhausted machine."""

from __future__ import annotations

import json

import pytest

from bones.io.bvh.document import MAX_INDENT
from hostile import load_capped, run_capped

HEAD = ("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n"
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
        "  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\n")
ROW = "0 1 2 3 4 5\n"


def _file(tmp_path, text: str | bytes, name: str = "h.bvh"):
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


_LOAD = """
import json, sys, warnings
import bones
warnings.simplefilter("ignore")
a = bones.load(sys.argv[1])
print(json.dumps({"bones": a.skeleton.n_bones, "clips": len(a.clips), "warnings": a.warnings}))
"""


def _load(path) -> dict:
    """What ``bones.load`` of a file that should load gives, in a capped child."""
    proc = run_capped(["-c", _LOAD, str(path)])
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _format_error(path, line: int | None):
    out = load_capped(path)
    assert out.outcome == "FormatError", out.output
    assert path.name in out.message
    if line is not None:
        assert f":{line}:" in out.message, out.message
    return out.message


@pytest.mark.parametrize(("motion", "line", "what"), [
    ("Frames: \u00b2\nFrame Time: 0.1\n" + ROW, 12, "frame count"),
    ("Frames: \u0661\nFrame Time: 0.1\n" + ROW, 12, "frame count"),  # Arabic-Indic one
    ("Frames: " + "9" * 5000 + "\nFrame Time: 0.1\n" + ROW, 12, "digits"),
    ("Frames: 1\nFrame Time: " + "9" * 5000 + "\n" + ROW, 13, "frame time"),
    ("Frames: 1\nFrame Time: 1e999\n" + ROW, 13, "frame time"),
    ("Frames: 3\nFrame Time: 1e308\n" + ROW * 3, 13, "largest time a double"),
    ("Frames: 1\nFrame Time: 0.1\n0 1 2 3 4 " + "9" * 5000 + "\n", 14, "finite number"),
    ("Frames: 1\nFrame Time: 0.1\n0 1 2 3 4 \u0665\n", 14, "finite number"),
    ("Frames: 999999999999999999\nFrame Time: 0.1\n" + ROW, 12, "only 1 frame row"),
])
def test_bad_counts_and_numbers_are_format_errors(tmp_path, motion, line, what):
    path = _file(tmp_path, HEAD + "MOTION\n" + motion)
    assert what in _format_error(path, line)


@pytest.mark.parametrize("count", ["\uff16", "\u00b3", "1" + "0" * 5000, "-6"])
def test_a_channel_count_that_is_not_ascii_digits_is_a_format_error(tmp_path, count):
    text = HEAD.replace("CHANNELS 6", f"CHANNELS {count}")
    path = _file(tmp_path, text + "MOTION\nFrames: 1\nFrame Time: 0.1\n" + ROW)
    assert "CHANNELS" in _format_error(path, 5)


def test_an_offset_of_5000_digits_is_a_format_error(tmp_path):
    text = HEAD.replace("OFFSET 0 1 0", "OFFSET 0 " + "7" * 5000 + " 0")
    path = _file(tmp_path, text + "MOTION\nFrames: 1\nFrame Time: 0.1\n" + ROW)
    assert "finite numbers" in _format_error(path, 8)


def test_a_huge_frame_count_without_channels_allocates_nothing(tmp_path):
    text = HEAD.replace("  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation "
                        "Xrotation\n", "")
    path = _file(tmp_path, text + "MOTION\nFrames: 999999999999999999\nFrame Time: 0.1\n")
    report = _load(path)
    assert report["bones"] == 2 and report["clips"] == 0
    assert any("no joint has CHANNELS" in w for w in report["warnings"])  # what was dropped


def test_a_huge_frame_count_over_a_short_block_allocates_nothing(tmp_path):
    path = _file(tmp_path, HEAD + "MOTION\nFrames: 123456789012345678\nFrame Time: 0.1\n"
                 + ROW * 1000)
    assert "only 1000 frame row" in _format_error(path, 12)


def test_a_byte_order_mark_loads(tmp_path):
    path = _file(tmp_path, b"\xef\xbb\xbf" + (HEAD + "MOTION\nFrames: 1\nFrame Time: 0.1\n"
                                               + ROW).encode())
    report = _load(path)
    assert report == {"bones": 2, "clips": 1, "warnings": []}


_ROUND_TRIP = """
import json, sys, warnings
import bones
warnings.simplefilter("ignore")
a = bones.load(sys.argv[1])
bones.save(a, sys.argv[2])
b = bones.load(sys.argv[2])
print(json.dumps({"bones": a.skeleton.n_bones, "again": b.skeleton.n_bones,
                  "same_names": a.skeleton.names == b.skeleton.names}))
"""


def _load_save_load(tmp_path, text: str) -> dict:
    src = _file(tmp_path, text)
    proc = run_capped(["-c", _ROUND_TRIP, str(src), str(tmp_path / "out.bvh")])
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_ten_thousand_end_sites_load_and_save(tmp_path):
    sites = "".join(f"  End Site\n  {{\n    OFFSET {k} 1 0\n  }}\n" for k in range(10_000))
    text = HEAD.replace("  End Site\n  {\n    OFFSET 0 1 0\n  }\n", sites)
    report = _load_save_load(tmp_path, text + "MOTION\nFrames: 2\nFrame Time: 0.1\n" + ROW * 2)
    assert report == {"bones": 10_001, "again": 10_001, "same_names": True}
    assert (tmp_path / "out.bvh").read_text().count("End Site") == 10_000


def test_a_chain_of_100000_joints_loads_and_saves(tmp_path):
    """Iterative parser and writer, linear name handling: within the caps, no RecursionError.
    (The joints below the root have no channels, so the time measured is the parser's and the
    writer's, not that of 100,000 animation tracks.)"""
    n = 100_000
    body = "".join(f"JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n" for k in range(1, n))
    text = (HEAD.split("  End Site")[0] + body + "End Site\n{\nOFFSET 0 1 0\n}\n"
            + "}\n" * n + "MOTION\nFrames: 2\nFrame Time: 0.1\n" + ROW * 2)
    report = _load_save_load(tmp_path, text)
    assert report == {"bones": n + 1, "again": n + 1, "same_names": True}
    out = (tmp_path / "out.bvh").read_text()
    # indentation stops growing (a tab per level would make 5e10 bytes): linear in the joints
    assert len(out) < (5 * MAX_INDENT + 100) * n
