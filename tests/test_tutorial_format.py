"""The tutorial's text formats: real files, round trips, bad input and fuzzing."""

from __future__ import annotations

import contextlib
import re
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.cli import main
from bones.io.tutorial import text as tutorial
from growth import profiled_calls

from conftest import DATA, data_file

GPWIKI = ["starSkel.txt", "snakeSkel.txt", "humanSkel.txt", "human18Skel.txt"]


def seed_block(title: str) -> str:
    """A skeleton example from the tutorial itself (the seed), found under its title."""
    seed = DATA.parent / "seed" / "basic-bones-system.txt"
    if not seed.exists():
        pytest.skip(f"the tutorial text {seed} is missing")
    text = seed.read_text()
    start = text.index(title)
    return re.search(r"```\s*\n(.*?)```", text[start:], re.S).group(1)


# --------------------------------------------------------------------------- real files
@pytest.mark.parametrize("name", GPWIKI)
def test_real_files_load_and_dump_reproduces_them_byte_for_byte(name, tmp_path):
    path = data_file("gpwiki", name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        doc = tutorial.read_skeleton(path)
    once = tutorial.format_skeleton(doc.skeleton)
    again = tutorial.format_skeleton(tutorial.parse_skeleton(once).skeleton)
    assert once == again
    assert tutorial.parse_skeleton(once).skeleton == doc.skeleton
    if name != "starSkel.txt":  # the star writes '0.0' and '100'; the others use %4.4f already
        original = [ln.split() for ln in path.read_text().splitlines() if ln.strip()]
        if name != "human18Skel.txt":  # its childCounts are wrong, and dump writes the real ones
            assert once.split("\n")[:-1] == [" ".join(t) for t in original]


def test_star_values():
    s = tutorial.read_skeleton(data_file("gpwiki", "starSkel.txt")).skeleton
    assert s.names == ("Root", "One", "Two", "Three", "Four", "Five")
    np.testing.assert_allclose(s.rest_rotation, [0, 0, 1.256, 2.512, 3.768, 5.024])
    np.testing.assert_allclose(s.rest_length, [0, 100, 100, 100, 100, 100])
    assert list(s.flags) == [3, 0, 0, 0, 0, 0] and s.children("Root") == (1, 2, 3, 4, 5)


def test_human18_child_counts_disagree_with_depths_warn_with_file_and_line():
    path = data_file("gpwiki", "human18Skel.txt")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        doc = tutorial.read_skeleton(path)
    assert all(w.category is bones.FormatWarning for w in caught) and len(caught) == 7
    assert str(caught[0].message).startswith(f"{path}:2: bone 'Neck'")
    assert len(doc.warnings) == 7 and doc.skeleton.n_bones == 18
    assert doc.skeleton.parent("Head") == doc.skeleton.index("Neck")
    with pytest.raises(bones.FormatError, match=r"human18Skel.txt:2: .*childCount says 0"):
        tutorial.read_skeleton(path, strict=True)
    assert main(["info", "--strict", str(path)]) == 2


def test_the_tutorials_sort_of_human_jumps_from_depth_2_to_4():
    text = seed_block("A sort of human")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        doc = tutorial.parse_skeleton(text, "seed")
    assert any("'RArm2': depth jumps from 1 to 3" in str(w.message) for w in caught)
    s = doc.skeleton
    assert s.parent("RArm2") == s.index("RArm")  # where the tutorial's loader puts it
    assert s.parent("RLeg") == s.index("LLeg")   # '####' RLeg hangs below LLeg, as written
    with pytest.raises(bones.FormatError, match="seed:11: bone 'RArm2'"):
        tutorial.parse_skeleton(text, "seed", strict=True)


@pytest.mark.parametrize("title,warned", [("A star", 0), ("A snake?", 2)])
def test_the_tutorials_own_examples_load(title, warned):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        doc = tutorial.parse_skeleton(seed_block(title))
    assert doc.skeleton.n_bones == 6
    assert len(doc.warnings) == len(caught) == warned  # the seed's snake miscounts children


# --------------------------------------------------------------------------- round trips
_value = st.integers(-99999999, 99999999).map(lambda k: k / 10000)
_length = st.integers(0, 9999999).map(lambda k: k / 10000)
_name = st.text("abcXYZ_:0123456789-", min_size=1, max_size=12)


@st.composite
def skeletons(draw):
    n = draw(st.integers(1, 12))
    names = draw(st.lists(_name, min_size=n, max_size=n, unique=True))
    parents = [-1] + [draw(st.integers(-1, i - 1)) for i in range(1, n)]
    # Keep bones in tree order, as the format writes them.
    s = bones.Skeleton(names, parents)
    order = list(s.tree_order)
    remap = {old: new for new, old in enumerate(order)}
    names = [names[i] for i in order]
    parents = [-1 if parents[i] < 0 else remap[parents[i]] for i in order]
    return bones.Skeleton(
        names, parents,
        rest_translation=np.array(draw(st.lists(st.tuples(_value, _value), min_size=n,
                                                max_size=n))),
        rest_rotation=draw(st.lists(_value, min_size=n, max_size=n)),
        rest_length=draw(st.lists(_length, min_size=n, max_size=n)),
        flags=draw(st.lists(st.integers(0, 3), min_size=n, max_size=n)))


@given(skeletons())
def test_load_of_dump_is_the_skeleton(skel):
    text = tutorial.format_skeleton(skel)
    assert tutorial.parse_skeleton(text).skeleton == skel
    assert tutorial.format_skeleton(tutorial.parse_skeleton(text).skeleton) == text


@given(skeletons(), st.data())
def test_keyframes_round_trip(skel, data):
    keys = {}
    for name in data.draw(st.lists(st.sampled_from(skel.names), unique=True)):
        times = sorted(data.draw(st.lists(st.integers(0, 10**7), min_size=1, max_size=6,
                                          unique=True)))
        keys[name] = np.array([[t, data.draw(_value), data.draw(_length)] for t in times])
    text = tutorial.format_skeleton(skel, keys)
    doc = tutorial.parse_skeleton(text)
    assert doc.skeleton == skel
    assert doc.keys.keys() == keys.keys()
    for name in keys:
        np.testing.assert_array_equal(doc.keys[name], keys[name])
    assert tutorial.format_skeleton(doc.skeleton, doc.keys) == text


def test_the_tutorials_keyframe_dump_layout_without_child_count():
    text = ("# 0.0000 0.0000 0.0000 10.0000 3 Root 0 0.0000 10.0000 1000 1.5000 12.0000\n"
            "## 0.0000 0.0000 0.5000 5.0000 0 Arm\n")
    doc = tutorial.parse_skeleton(text)
    assert doc.skeleton.flags[0] == 3 and doc.skeleton.parent("Arm") == 0
    np.testing.assert_array_equal(doc.keys["Root"], [[0, 0, 10], [1000, 1.5, 12]])


@given(st.lists(skeletons(), min_size=1, max_size=1), st.integers(1, 4))
def test_frames_round_trip(one, count):
    base = one[0]
    frames = [base.replace(rest_rotation=[round(float(a) + k, 4) for a in base.rest_rotation])
              for k in range(count)]
    text = tutorial.format_frames(frames)
    back = tutorial.parse_frames(text)
    assert [f.skeleton for f in back] == frames
    assert text.count("[FRAME]\n") == count


def test_frames_with_different_bones_are_refused():
    text = "[FRAME]\n# 0 0 0 1 0 0 A\n[FRAME]\n# 0 0 0 1 0 0 B\n"
    with pytest.raises(bones.FormatError, match=r"dumps.txt:3: .*differ from the first"):
        tutorial.parse_frames(text, "dumps.txt")


def test_mesh_round_trip_and_the_tutorials_example():
    skel = tutorial.read_skeleton(data_file("gpwiki", "humanSkel.txt")).skeleton
    text = "2\n11.0 22.0 Root 1.0 Head 0.0 Back 0.5\n44.0 55.0 Root 1.0 Head 0.5 Back 1.0\n"
    mesh = tutorial.parse_mesh(text, skel)
    np.testing.assert_array_equal(mesh.positions, [[11, 22], [44, 55]])
    np.testing.assert_array_equal(mesh.bone_ids, [[0, 1, 2], [0, 1, 2]])
    np.testing.assert_array_equal(mesh.weights, [[1, 0, 0.5], [1, 0.5, 1]])
    again = tutorial.parse_mesh(tutorial.format_mesh(mesh, skel), skel)
    np.testing.assert_array_equal(again.weights, mesh.weights)
    np.testing.assert_array_equal(again.bone_ids, mesh.bone_ids)
    assert tutorial.format_mesh(again, skel) == tutorial.format_mesh(mesh, skel)


def test_saving_never_truncates_an_existing_file_on_error(tmp_path):
    target = tmp_path / "puppet.txt"
    target.write_text("precious\n")
    bad = bones.Skeleton(["a"], [-1], dim=3)
    with pytest.raises(ValueError, match="2D"):
        bones.save(bones.Asset(bad), target)
    assert target.read_text() == "precious\n"
    assert list(tmp_path.iterdir()) == [target]
    good = tutorial.parse_skeleton("# 0 0 0 1 0 0 A\n").skeleton
    bones.save(bones.Asset(good), target)
    assert tutorial.read_skeleton(target).skeleton == good


# --------------------------------------------------------------------------- bad input
BAD_SKELETONS = [
    ("# 0 0 zero 10 0 0 A\n", 1, "expected angle in radians"),
    ("# 0 0 0 10 A\n", 1, "expected 'x y angle length childCount flags name'"),
    ("# 0 0 0 10 0 0 A\n## 0 0 0 1 0 0 A\n", 2, "duplicate bone name 'A'"),
    ("## 0 0 0 10 0 0 A\n", 1, "before any root"),
    ("", 1, "empty file"),
    ("\n\n   \n", 1, "empty file"),
    ("# 0 0 0 -1 0 0 A\n", 1, "length >= 0"),
    ("# 0 0 0 1 0 9 A\n", 1, "flags 0..3"),
    ("# 0 0 nan 1 0 0 A\n", 1, "finite number"),
    ("#0 0 0 1 0 0 A\n", 1, "'#' × depth"),
    ("# 0 0 0 1 0 0 A 0 1.0\n", 1, "triples"),
    ("# 0 0 0 1 0 0 A 100 1.0 1 50 1.0 1\n", 1, "must come after 100 ms"),
    ("# 0 0 0 1 0 0 A 100 1.0 1 100 1.0 1\n", 1, "must come after 100 ms"),
    ("# 0 0 0 1 0 0 A\n# 0 0 0 1 x 0 B\n", 2, "childCount"),
    # a line that lost a field is not read in the other layout, shifted
    ("# 0 0 0 10 1 0 One\n## 0 0 50 1 0 Two\n", 2, "as on line 1, got 6 field(s)"),
    ("# 0 0 0 1 0 0 A 1" + "0" * 400 + " 1 1\n", 1, "out of range"),
    # only LF, CR LF and CR end lines: NEL (U+0085) does not
    ("# 0 0 0 1 0 0 A\u0085\n# 0 0 zero 1 0 0 B\n", 2, "expected angle"),
]


@pytest.mark.parametrize("text,line,message", BAD_SKELETONS)
def test_bad_skeleton_text_names_file_line_and_expectation(text, line, message, tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(bones.FormatError) as err:
        tutorial.read_skeleton(path)
    assert err.value.path == str(path) and err.value.line == line
    assert message in str(err.value) and str(err.value).startswith(f"{path}:{line}:")


@pytest.mark.parametrize("text,line,message", BAD_SKELETONS[:6])
def test_the_cli_prints_bad_input_in_one_line_and_exits_2(text, line, message, tmp_path,
                                                          capsys):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and f"{path}:{line}" in err


BAD_MESHES = [
    ("1\n0 0 Nobody 1.0\n", 2, "unknown bone 'Nobody'"),
    ("1\n0 0 Root -0.5\n", 2, "must be >= 0"),
    ("1\n0 0 Root 0.0 Head 0\n", 2, "weights sum to 0"),
    ("3\n0 0 Root 1\n1 1 Root 1\n", 1, "says 3 vertices but 2"),
    ("1\n0 0 Root 1\n1 1 Root 1\n", 1, "says 1 vertices but 2"),
    ("1\n0 0 Root\n", 2, "expected 'x y BoneName weight"),
    ("one\n0 0 Root 1\n", 1, "vertex count"),
    ("1\n0 y Root 1\n", 2, "vertex 0 y"),
    ("", 1, "empty file"),
]


@pytest.mark.parametrize("text,line,message", BAD_MESHES)
def test_bad_meshes(text, line, message):
    skel = tutorial.parse_skeleton("# 0 0 0 1 1 0 Root\n## 0 0 0 1 0 0 Head\n").skeleton
    with pytest.raises(bones.FormatError, match=re.escape(message)) as err:
        tutorial.parse_mesh(text, skel, "mesh.txt")
    assert err.value.line == line and err.value.path == "mesh.txt"


def test_a_name_with_white_space_cannot_be_written(tmp_path):
    s = bones.Skeleton(["root", "ok"], [-1, 0])
    object.__setattr__(s, "names", ("root", "two words"))  # as a foreign reader might produce
    path = tmp_path / "out.txt"
    path.write_text("kept\n")
    with pytest.raises(bones.FormatError, match="white space") as err:
        tutorial.write_skeleton(path, s)
    assert (err.value.path, err.value.line) == (str(path), 2)
    assert path.read_text() == "kept\n"  # the file the user had is untouched


@pytest.mark.parametrize("end", [b"\n", b"\r\n", b"\r"])
def test_non_utf8_text_is_a_format_error(tmp_path, end):
    path = tmp_path / "latin.txt"
    path.write_bytes(b"# 0 0 0 1 0 0 A" + end + b"# 0 0 0 1 0 0 B" + end
                     + b"# 0 0 0 1 0 0 \xe9t\xe9" + end)
    with pytest.raises(bones.FormatError, match=r"latin\.txt:3: not UTF-8"):
        tutorial.read_skeleton(path)


def test_a_number_for_a_name_in_the_layout_without_child_count_warns():
    text = "# 0 0 0 10 0 0\n"  # the name lost: read as 'x y angle length flags name' = '0'
    with pytest.warns(bones.FormatWarning, match="bone name '0' is a number"):
        assert tutorial.parse_skeleton(text, "f.txt").skeleton.names == ("0",)
    with pytest.raises(bones.FormatError, match=r"f\.txt:1: bone name '0' is a number"):
        tutorial.parse_skeleton(text, "f.txt", strict=True)


def test_each_frames_warnings_are_reported_once():
    frame = "[FRAME]\n# 0 0 0 1 5 0 A\n"  # childCount 5 disagrees with the depths
    with pytest.warns(bones.FormatWarning):
        frames = tutorial.parse_frames(frame * 2, "d.txt")
    assert [len(f.warnings) for f in frames] == [1, 1]
    assert [w.split(":")[1] for f in frames for w in f.warnings] == ["2", "4"]


def test_saving_says_what_the_tutorials_format_cannot_hold(tmp_path):
    skel = bones.Skeleton(["b", "a", "c"], [-1, -1, 1], dim=2, rest_length=[1, 2, 3],
                          rest_scale=[[1, 1], [2, 2], [1, 1]],
                          min_angle=[-1, -np.inf, -np.inf], max_angle=[1, np.inf, np.inf])
    plain = bones.Skeleton(["b", "a", "c"], [-1, -1, 1], dim=2, rest_length=[1, 2, 3])
    notes = bones.save(bones.Asset(skel), tmp_path / "s.txt")
    assert any("no joint limits" in n and "angle limits of b " in n for n in notes)
    assert any("no scale" in n and "1 bone" in n for n in notes)
    assert not any("order" in n for n in notes)  # b, a, c is already depth first
    assert bones.save(bones.Asset(plain), tmp_path / "p.txt") == []
    shuffled = bones.Skeleton(["r", "x", "y"], [-1, -1, 0], dim=2)
    notes = bones.save(bones.Asset(shuffled), tmp_path / "o.txt")
    assert notes == ["bones were written in the tutorial's depth-first tree order, not in "
                     "the skeleton's own order"]
    assert bones.load(tmp_path / "o.txt").skeleton.names == ("r", "y", "x")


def test_saving_frames_as_keyframes_says_their_times_were_rounded(tmp_path):
    base = bones.Skeleton(["A"], [-1], dim=2, rest_length=[1])
    frames = [base.replace(rest_rotation=[0.1 * k]) for k in range(3)]
    dumps = tmp_path / "d.txt"
    tutorial.write_frames(dumps, frames)
    asset = bones.load(dumps)  # 12 fps: keys at 0, 83.3, 166.7 ms
    notes = bones.save(asset, tmp_path / "k.txt")
    assert any("rounded to whole milliseconds" in n for n in notes)
    keys = tutorial.read_skeleton(tmp_path / "k.txt").keys["A"]
    np.testing.assert_array_equal(keys[:, 0], [0, 83, 167])


# --------------------------------------------------------------------------- fuzzing
def _only_format_errors(call):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        with contextlib.suppress(bones.FormatError):
            call()


@settings(suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=400))
def test_random_bytes_raise_only_format_errors(data):
    text = data.decode("utf-8", errors="replace")
    _only_format_errors(lambda: tutorial.parse_skeleton(text))
    _only_format_errors(lambda: tutorial.parse_frames(text))
    skel = tutorial.parse_skeleton("# 0 0 0 1 0 0 Root\n").skeleton
    _only_format_errors(lambda: tutorial.parse_mesh(text, skel))


def _real_texts():
    return [data_file("gpwiki", n).read_text() for n in GPWIKI]


@settings(suppress_health_check=[HealthCheck.too_slow], max_examples=200)
@given(st.data())
def test_mutations_of_real_files_raise_only_format_errors(data):
    text = data.draw(st.sampled_from(_real_texts()))
    chars = list(text)
    for _ in range(data.draw(st.integers(1, 6))):
        op = data.draw(st.sampled_from(["delete", "insert", "replace", "dupline"]))
        pos = data.draw(st.integers(0, max(0, len(chars) - 1)))
        if op == "delete" and chars:
            del chars[pos]
        elif op == "insert":
            chars.insert(pos, data.draw(st.sampled_from(list("# 0.-e\n\tAZx9[]"))))
        elif op == "replace" and chars:
            chars[pos] = data.draw(st.characters())
        else:
            lines = "".join(chars).split("\n")
            k = data.draw(st.integers(0, len(lines) - 1))
            lines.insert(k, lines[k])
            chars = list("\n".join(lines))
    mutated = "".join(chars)
    _only_format_errors(lambda: tutorial.parse_skeleton(mutated))
    _only_format_errors(lambda: tutorial.parse_frames("[FRAME]\n" + mutated))


# --------------------------------------------------------------------------- hostile text
def test_a_utf8_byte_order_mark_is_skipped(tmp_path):
    path = tmp_path / "bom.txt"
    path.write_bytes(b"\xef\xbb\xbf" + data_file("gpwiki", "humanSkel.txt").read_bytes())
    assert bones.load(path).skeleton == bones.load(data_file("gpwiki", "humanSkel.txt")).skeleton
    frames = tmp_path / "frames.txt"
    frames.write_bytes(b"\xef\xbb\xbf[FRAME]\n# 0 0 0 1 0 0 A\n")
    assert bones.load(frames).skeleton.names == ("A",)


@pytest.mark.parametrize(("text", "message"), [
    ("# 0 0 0 1 " + "1" * 5000 + " 0 A\n", "childCount (an integer)"),
    ("# 0 0 0 1 0 " + "0" * 5000 + "1 A\n", None),  # leading zeros: flags 1
    ("# 0 0 0 1 0 0 A " + "7" * 5000 + " 1 1\n", "time in milliseconds (an integer)"),
    ("# 0 0 0 1 0 0 A -" + "0" * 4999 + "5 1 1\n", "time must be >= 0 ms"),
    ("# 0 0 0 1" + "0" * 5000 + " 0 0 A\n", "length (a finite number)"),
    ("# 0 0 0 1 0 0 " + "n" * 5000 + " 1\n", "keyframes are triples"),
])
def test_huge_numbers_are_format_errors_with_short_messages(tmp_path, text, message):
    path = tmp_path / "huge.txt"
    path.write_text(text)
    if message is None:
        assert bones.load(path).skeleton.flags[0] == 1
        return
    with pytest.raises(bones.FormatError, match=re.escape(message)) as e:
        bones.load(path)
    assert (e.value.path, e.value.line) == (str(path), 1) and len(str(e.value)) < 300


def test_a_wrap_mode_the_format_cannot_hold_is_noted(tmp_path):
    skel = tutorial.parse_skeleton("# 0 0 0 1 0 0 A\n").skeleton
    for wrap in ("loop", "pingpong"):
        clip = bones.Clip("animation", skel, [bones.Track("A", "angle", [0, 1], [0, 1])],
                          wrap=wrap, duration=2.0)
        notes = bones.save(bones.Asset(skel, {"animation": clip}), tmp_path / "w.txt")
        assert any(f"plays {wrap!r}" in n for n in notes)
        assert any("2 s ends at its last key, 1 s" in n for n in notes)
    clamp = bones.Clip("animation", skel, [bones.Track("A", "angle", [0, 1], [0, 1])])
    assert bones.save(bones.Asset(skel, {"animation": clamp}), tmp_path / "c.txt") == []


def test_every_loss_of_a_rich_asset_is_noted(tmp_path):
    skel = bones.Skeleton(["A", "B"], [-1, 0], dim=2, rest_translation=[[0.123456, 0], [0, 0]])
    tracks = [bones.Track("A", "angle", [0, 1], [0, 3.0], shortest=True),
              bones.Track("B", "translation", [0, 1], [[0, 0], [1, 1]]),
              bones.Track("B", "length", [0, 0.5], [1, 1.234567])]
    clip = bones.Clip("walk", skel, tracks, events=[(0.5, "step", None)])
    other = bones.Clip("run", skel, [bones.Track("A", "angle", [0, 1], [0, 1])])
    skin = bones.Skin(np.zeros((1, 2)), [[0]], [[1.0]], np.tile(np.eye(3), (2, 1, 1)))
    asset = bones.Asset(skel, {"walk": clip, "run": other}, [skin], extras={"bvh": {}})
    notes = bones.save(asset, tmp_path / "rich.txt")
    for part in ("translation track(s) were not written", "no clip events",
                 "shortest-way turns of A", "rounded to 4 decimals", "the rest pose was rounded",
                 "holds one clip; wrote 'walk', not 'run'", "1 skin(s) were not written",
                 "the bvh extras were not written"):
        assert any(part in n for n in notes), (part, notes)
    assert len(notes) == 8


def test_a_million_level_depth_mark_is_read_in_linear_time(tmp_path):
    """A line of a million '#' after a root is a depth jump (a warning), attached to the
    bone before it; before any root it is an error. Neither walks the depth in Python."""
    path = tmp_path / "deep.txt"
    path.write_text("# 0 0 0 1 1 0 A\n" + "#" * 1_000_000 + " 0 0 0 1 0 0 B\n")
    with pytest.warns(bones.FormatWarning, match="depth jumps from 0 to 999999"):
        assert bones.load(path).skeleton.parent("B") == 0
    path.write_text("#" * 1_000_000 + " 0 0 0 1 0 0 B\n")
    with pytest.raises(bones.FormatError, match="before any root"):
        bones.load(path)


@pytest.mark.parametrize("shape", ["chain", "star"])
def test_deep_chains_and_wide_trees_load_and_save_in_linear_time(tmp_path, shape):
    """Counted, not timed. A chain of depth n takes about n²/2 bytes of '#' in this format
    (a 100,000-level chain would be a 5 GB file), so chains are measured at 1,000 and 3,000
    levels: the Python-level work must grow with the lines (3x), not with the bytes (9x). A
    star of 10,000 and 30,000 bones shows the same for many bones."""
    def calls(n):
        parents = np.arange(n) - 1 if shape == "chain" else np.minimum(np.arange(n) - 1, 0)
        skel = bones.Skeleton([f"b{i}" for i in range(n)], parents, rest_length=np.ones(n))
        path = tmp_path / f"{shape}{n}.txt"

        def round_trip():
            bones.save(bones.Asset(skel), path)
            assert bones.load(path).skeleton == skel
        return profiled_calls(round_trip)

    sizes = (1_000, 3_000) if shape == "chain" else (10_000, 30_000)
    small, large = calls(sizes[0]), calls(sizes[1])
    ratio = sizes[1] / sizes[0]
    assert large < 1.2 * ratio * small


_key_token = st.one_of(st.integers(-5, 10 ** 6).map(str), st.sampled_from(
    ["1.5", "-0.25", "1e3", "2E-2", "+7", "-0", ".5", "5.", "1e999", "1-2", "--1", "e5", "1e",
     "0007", "9" * 20]))


@given(st.lists(_key_token, max_size=12), st.sampled_from([" ", "\t", "  "]))
def test_vectorised_keys_agree_with_reading_token_by_token(tokens, blank):
    """The fast path returns exactly what the token-by-token reader returns, or hands over
    (None) where that reader raises or the text is anything unusual."""
    text = "# 0 0 0 1 0 0 A " + blank.join(tokens)
    start = len("# 0 0 0 1 0 0 A")
    diag = tutorial.Diagnostics("k.txt")
    try:
        slow = tutorial._check_keys(text, start, 1, "A", diag)
    except bones.FormatError:
        slow = None
    fast = tutorial._vectorised_keys(text[start:].encode("ascii"))
    if fast is not None:
        assert slow is not None
        np.testing.assert_array_equal(fast, slow)
    if slow is not None and slow.size:
        assert np.array_equal(tutorial._parse_keys(text, start, 1, "A", diag), slow)
