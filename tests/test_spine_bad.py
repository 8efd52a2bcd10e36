"""Bad Spine input: FormatErrors naming the file, the skeleton and the JSON path; bounded
memory; and a Hypothesis fuzz of the reader."""

from __future__ import annotations

import copy
import json
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from hostile import load_capped

DATA = Path(__file__).parent / "data" / "spine"
HERO = json.loads((DATA / "hero.json").read_text())


def _write(tmp_path: Path, doc: object, name: str = "hero.json", atlas: bool = True) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    if atlas:
        (tmp_path / name.replace(".json", ".atlas")).write_bytes(
            (DATA / "hero.atlas").read_bytes())
    return path


def _error(tmp_path: Path, doc: object, *parts: str) -> bones.FormatError:
    path = _write(tmp_path, doc)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        with pytest.raises(bones.FormatError) as info:
            bones.load(path, format="spine")
    message = str(info.value)
    assert str(path) in message and "skeleton 'hero'" in message
    for part in parts:
        assert part in message, message
    return info.value


def _hero(**changes):
    doc = copy.deepcopy(HERO)
    for where, value in changes.items():
        node = doc
        keys = where.split("__")
        for key in keys[:-1]:
            node = node[int(key)] if isinstance(node, list) else node[key]
        last = keys[-1]
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
    return doc


@pytest.mark.parametrize("version", ["3.7.94", "2.1.27", "5.0.1", "4.3.0", "", "beta"])
def test_unknown_versions(tmp_path, version):
    _error(tmp_path, _hero(skeleton__spine=version), "skeleton.spine", "is not read",
           repr(version))


def test_missing_version(tmp_path):
    doc = _hero()
    del doc["skeleton"]["spine"]
    _error(tmp_path, doc, "skeleton.spine", "missing")


def test_parent_listed_after_its_child(tmp_path):
    doc = _hero()
    doc["bones"][1], doc["bones"][2] = doc["bones"][2], doc["bones"][1]
    _error(tmp_path, doc, "bones[1] ('torso').parent", "listed after its child")


def test_unknown_parent_and_inherit(tmp_path):
    _error(tmp_path, _hero(bones__3__parent="neck"), "bones[3] ('head').parent",
           "'neck' is not a bone")
    _error(tmp_path, _hero(bones__3__inherit="sideways"), "bones[3] ('head').inherit",
           "noScale")


def test_missing_atlas_region(tmp_path):
    doc = _hero()
    doc["skins"][0]["attachments"]["body"]["body"]["path"] = "torso image"
    _error(tmp_path, doc, "skins[0].attachments.body.body", "no region 'torso image'")


def test_weights_naming_missing_bones(tmp_path):
    doc = _hero()
    mesh = doc["skins"][0]["attachments"]["legs"]["leg"]
    mesh["vertices"][1] = 40
    _error(tmp_path, doc, "skins[0].attachments.legs.leg.vertices", "bone index 40")


def test_weighted_vertices_that_do_not_add_up(tmp_path):
    doc = _hero()
    mesh = doc["skins"][0]["attachments"]["legs"]["leg"]
    mesh["vertices"] = mesh["vertices"][:-2]
    _error(tmp_path, doc, "skins[0].attachments.legs.leg.vertices")


@pytest.mark.parametrize("curve, expect", [([0.1, 0, 0.2], "expected 8 numbers"),
                                           ("smooth", "or 8 numbers"),
                                           ([0.1, 0, 0.2, "x", 0, 0, 0, 0], "numbers")])
def test_curves_of_the_wrong_length_or_kind(tmp_path, curve, expect):
    doc = _hero()
    doc["animations"]["walk"]["bones"]["hips"]["translate"][0]["curve"] = curve
    _error(tmp_path, doc, "animations.walk.bones.hips.translate[0].curve", expect)


def test_key_times_out_of_order(tmp_path):
    doc = _hero()
    doc["animations"]["walk"]["bones"]["hips"]["rotate"][2]["time"] = 0.25
    _error(tmp_path, doc, "animations.walk.bones.hips.rotate[2].time", "increase")


def test_bad_draw_order_events_and_deform(tmp_path):
    doc = _hero()
    doc["animations"]["walk"]["drawOrder"][0]["offsets"][0]["offset"] = 9
    _error(tmp_path, doc, "animations.walk.drawOrder[0].offsets[0]", "place 9")
    doc = _hero()
    doc["animations"]["walk"]["events"][0]["name"] = "jump"
    _error(tmp_path, doc, "animations.walk.events[0].name", "'jump'")
    doc = _hero()
    key = doc["animations"]["walk"]["attachments"]["default"]["head"]["head"]["deform"][1]
    key["offset"] = 6
    _error(tmp_path, doc, "deform[1]", "run past")


def test_unknown_slot_bone_and_attachment_type(tmp_path):
    _error(tmp_path, _hero(slots__0__bone="tail"), "slots[0] ('legs').bone", "'tail'")
    doc = _hero()
    doc["skins"][0]["attachments"]["body"]["body"]["type"] = "sprite"
    _error(tmp_path, doc, "skins[0].attachments.body.body.type", "linkedmesh")


def test_bad_ik(tmp_path):
    _error(tmp_path, _hero(ik__0__target="nowhere"), "ik[0] ('leg ik').target", "'nowhere'")
    _error(tmp_path, _hero(ik__0__bones=["hips", "leg lower"]), "ik[0] ('leg ik').bones",
           "child")


def test_nothing_half_loaded_and_strict_mode(tmp_path):
    path = _write(tmp_path, HERO)
    with pytest.raises(bones.FormatError, match="transform constraint"):
        bones.load(path, strict=True)


def test_atlas_errors_name_the_atlas_and_line(tmp_path):
    path = _write(tmp_path, HERO)
    (tmp_path / "hero.atlas").write_text("hero.png\nsize: 128, 128\nbody\nbounds: 2, 2, x, 5\n")
    with pytest.raises(bones.FormatError) as info:
        bones.load(path)
    assert "hero.atlas:4" in str(info.value) and "bounds" in str(info.value)


def test_small_files_cannot_expand_without_bound(tmp_path):
    """2,000 slots and 3,000 empty draw order keys would be 6 million slot places from a file
    of 100 kB: refused by the budget, inside a child with capped memory."""
    bones_ = [{"name": "root"}]
    slots = [{"name": f"s{i}", "bone": "root"} for i in range(2000)]
    doc = {"skeleton": {"spine": "4.2.0"}, "bones": bones_, "slots": slots,
           "animations": {"a": {"drawOrder": [{"time": i} for i in range(3000)]}}}
    path = _write(tmp_path, doc, atlas=False)
    result = load_capped(path, memory=1 << 30, seconds=60)
    assert result.outcome == "FormatError", result
    assert "expands to more data" in result.message


def _mutate(doc: object, draw: st.DataObject, depth: int = 0) -> object:
    """A copy of `doc` with one value somewhere replaced by something of another kind."""
    replacement = st.one_of(st.none(), st.booleans(), st.integers(-3, 1 << 40),
                            st.floats(allow_nan=True, allow_infinity=True),
                            st.text(max_size=6), st.lists(st.integers(-2, 12), max_size=6),
                            st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))
    if isinstance(doc, dict) and doc and (depth < 2 or draw.draw(st.booleans())):
        key = draw.draw(st.sampled_from(sorted(doc)))
        out = dict(doc)
        out[key] = _mutate(doc[key], draw, depth + 1)
        return out
    if isinstance(doc, list) and doc and draw.draw(st.booleans()):
        i = draw.draw(st.integers(0, len(doc) - 1))
        out = list(doc)
        if draw.draw(st.booleans()):
            del out[i]
        else:
            out[i] = _mutate(doc[i], draw, depth + 1)
        return out
    return draw.draw(replacement)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_fuzz_the_reader(tmp_path, data):
    doc = _mutate(HERO, data)
    path = _write(tmp_path, doc)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            asset = bones.load(path, format="spine")
        except bones.FormatError as e:
            assert str(path) in str(e)
        else:
            assert asset.skeleton.n_bones >= 1


def _leg(doc):
    return doc["skins"][0]["attachments"]["legs"]["leg"]


def test_values_the_attachment_classes_refuse_name_their_place(tmp_path):
    doc = _hero()
    doc["skins"][0]["attachments"]["body"]["body"]["height"] = -1
    _error(tmp_path, doc, "skins[0].attachments.body.body", "width and height must be >= 0")
    doc = _hero()
    _leg(doc)["vertices"][9] = 1e308  # a weight so large the bind position overflows
    _error(tmp_path, doc, "skins[0].attachments.legs.leg", "not finite")


def test_a_negative_weight_is_refused(tmp_path):
    doc = _hero()
    _leg(doc)["vertices"][4] = -1
    _error(tmp_path, doc, "skins[0].attachments.legs.leg.vertices[4]", "weight -1")


def test_edges_past_the_vertices_are_refused(tmp_path):
    doc = _hero()
    _leg(doc)["edges"] = [0, 2, 2, 1000]
    _error(tmp_path, doc, "skins[0].attachments.legs.leg.edges", "vertex indices times 2")


def test_an_atlas_linked_from_outside_the_folder_is_not_read(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "hero.atlas").write_bytes((DATA / "hero.atlas").read_bytes())
    inner = tmp_path / "inner"
    inner.mkdir()
    path = _write(inner, _hero(), atlas=False)
    (inner / "hero.atlas").symlink_to(outside / "hero.atlas")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        asset = bones.load(path, format="spine")
    assert asset.atlas is None
    assert any("hero.atlas" in w and "not read" in w for w in asset.warnings)
    # a link that stays inside the folder is followed
    (inner / "hero.atlas").unlink()
    (inner / "real.atlas").write_bytes((DATA / "hero.atlas").read_bytes())
    (inner / "hero.atlas").symlink_to(inner / "real.atlas")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        assert bones.load(path, format="spine").atlas is not None


@pytest.mark.parametrize("old, new, line", [("bounds: 2, 2, 40, 56", "bounds: -2, 2, 40, 56", 5),
                                            ("size: 128, 128", "size: 0, 0", 1)])
def test_atlas_values_refused_name_their_line(tmp_path, old, new, line):
    path = _write(tmp_path, _hero())
    atlas = (DATA / "hero.atlas").read_text()
    assert old in atlas and atlas.splitlines()[line - 1].strip() in ("body", "hero.png")
    (tmp_path / "hero.atlas").write_text(atlas.replace(old, new))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        with pytest.raises(bones.FormatError) as info:
            bones.load(path, format="spine")
    assert info.value.line == line and "hero.atlas" in str(info.value)
