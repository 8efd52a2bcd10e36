"""Hostile files in the tutorial's text format, each read by `bones.load` in a child process
capped at 1 GiB of address space and a minute of CPU time: every one is a FormatError naming
the file and line, or loads, and none exhausts the machine."""

from __future__ import annotations

from hostile import load_capped


def _expect(tmp_path, text: str, outcome: str, match: str = "", bones: int | None = None):
    path = tmp_path / "h.txt"
    path.write_text(text)
    got = load_capped(path)
    assert got.outcome == outcome, got.output[-2000:]
    if outcome == "FormatError":
        assert got.message.startswith(f"{path}:"), got.message
        assert match in got.message and len(got.message) < 400, got.message
    if bones is not None:
        assert f'"bones": {bones}' in got.output
    return got


def test_a_million_level_depth_mark(tmp_path):
    _expect(tmp_path, "# 0 0 0 1 1 0 A\n" + "#" * 1_000_000 + " 0 0 0 1 0 0 B\n", "ok",
            bones=2)


def test_a_million_level_depth_mark_before_any_root(tmp_path):
    _expect(tmp_path, "#" * 1_000_000 + " 0 0 0 1 0 0 B\n", "FormatError", "before any root")


def test_a_5000_digit_number(tmp_path):
    _expect(tmp_path, "# 0 0 0 1 " + "1" * 5000 + " 0 A\n", "FormatError", "out of range")


def test_a_5000_character_token_as_a_number(tmp_path):
    _expect(tmp_path, "# 0 0 " + "9." * 2500 + " 1 0 0 A\n", "FormatError",
            "expected angle in radians")


def test_a_name_of_ten_million_characters(tmp_path):
    _expect(tmp_path, "# 0 0 0 1 0 0 " + "n" * 10_000_000 + "\n", "ok", bones=1)


def test_a_million_keyframes_on_one_line(tmp_path):
    keys = " ".join(f"{t} 0.5 1" for t in range(1_000_000))
    _expect(tmp_path, "# 0 0 0 1 0 0 A " + keys + "\n", "ok", bones=1)


def test_two_hundred_thousand_bones(tmp_path):
    _expect(tmp_path, "# 0 0 0 1 199999 0 R\n"
            + "".join(f"## 0 0 0 1 0 0 b{i}\n" for i in range(199_999)), "ok", bones=200_000)


def test_a_3000_level_chain(tmp_path):
    """4.5 MB of '#': a chain's depth marks grow with the square of its depth."""
    _expect(tmp_path, "".join("#" * (i + 1) + f" 0 0 0 1 {int(i < 2999)} 0 b{i}\n"
                              for i in range(3000)), "ok", bones=3000)


def test_a_hundred_thousand_frames(tmp_path):
    _expect(tmp_path, "[FRAME]\n# 0 0 0.5 1 0 0 A\n" * 100_000, "ok", bones=1)


def test_overflowing_chain_is_refused(tmp_path):
    _expect(tmp_path, "".join("#" * (i + 1) + f" 1e307 0 0 1e307 {int(i < 29)} 0 b{i}\n"
                              for i in range(30)), "FormatError", "its rest pose's world")
