"""Writing Spine 4.2 JSON: the documented shape, and round trips bones -> Spine -> bones."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import bones
from bones.anim import Track

from conftest import data_file

DATA = Path(__file__).parent / "data" / "spine"
TIMES = np.linspace(0.0, 1.0, 101)


def _load(path, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bones.load(path, **options)


@pytest.fixture(scope="module")
def trip(tmp_path_factory):
    hero = _load(DATA / "hero.json")
    out = tmp_path_factory.mktemp("trip") / "hero.json"
    notes = bones.save(hero, out, format="spine")
    return hero, _load(out), out, notes


def test_written_document_follows_the_format(trip):
    _hero, _, out, notes = trip
    doc = json.loads(out.read_text())
    assert doc["skeleton"]["spine"].startswith("4.2")
    seen = set()
    for bone in doc["bones"]:
        assert isinstance(bone["name"], str)
        assert bone.get("parent") is None or bone["parent"] in seen  # parents first
        seen.add(bone["name"])
    for slot in doc["slots"]:
        assert slot["bone"] in seen
    assert isinstance(doc["skins"], list) and doc["skins"][0]["name"] == "default"
    walk = doc["animations"]["walk"]
    for timelines in walk["bones"].values():
        for name, keys in timelines.items():
            width = 2 if name in ("translate", "scale", "shear") else 1
            for key in keys:
                curve = key.get("curve")
                assert curve is None or curve == "stepped" or len(curve) == 4 * width
    rgba2 = walk["slots"]["head"]["rgba2"]
    assert all(len(k["light"]) == 8 and len(k["dark"]) == 6 for k in rgba2)
    assert all(len(k["curve"]) == 28 for k in rgba2[1:-1])
    assert (out.parent / "hero.atlas").exists()
    assert notes == []


def test_round_trip_skeleton_slots_and_skins(trip):
    a, b, _, _ = trip
    assert b.skeleton == a.skeleton
    assert [s.__dict__ for s in b.slots.slots] == [s.__dict__ for s in a.slots.slots]
    assert list(b.slots.skins) == list(a.slots.skins)
    for name, table in a.slots.skins.items():
        other = b.slots.skins[name]
        assert list(other) == list(table)
        for key, att in table.items():
            back = other[key]
            assert type(back) is type(att)
            for field, value in att.__dict__.items():
                if field == "skin":
                    continue
                got = back.__dict__[field]
                if isinstance(value, (np.ndarray, tuple)):
                    assert np.allclose(np.asarray(got, float), np.asarray(value, float),
                                       atol=1e-9), (key, field)
                else:
                    assert got == value, (key, field)
    assert len(b.skins) == len(a.skins)
    for sa, sb in zip(a.skins, b.skins, strict=True):
        assert sb.positions == pytest.approx(sa.positions, abs=1e-9)
        assert (sb.bone_ids == sa.bone_ids).all()
        assert sb.weights == pytest.approx(sa.weights)
        assert (sb.triangles == sa.triangles).all() and (sb.uv == sa.uv).all()
    assert b.constraints == a.constraints
    assert len(b.atlas.regions) == len(a.atlas.regions) == 7
    for ra, rb in zip(a.atlas.regions, b.atlas.regions, strict=True):
        assert (rb.name, rb.x, rb.y, rb.width, rb.height, rb.rotated_degrees, rb.offset_x,
                rb.offset_y, rb.original_width, rb.original_height) == (
            ra.name, ra.x, ra.y, ra.width, ra.height, ra.rotated_degrees, ra.offset_x,
            ra.offset_y, ra.original_width, ra.original_height)


def test_round_trip_clips_sample_the_same(trip):
    a, b, _, _ = trip
    ca, cb = a.clips["walk"], b.clips["walk"]
    assert [(t.bone, t.channel, t.interpolation) for t in cb.tracks] == \
        [(t.bone, t.channel, t.interpolation) for t in ca.tracks]
    pa, pb = ca.sample(TIMES), cb.sample(TIMES)
    for field in ("translation", "rotation", "scale", "shear", "length"):
        assert getattr(pb, field) == pytest.approx(getattr(pa, field), abs=1e-9), field
    for t in TIMES:
        sa, sb = ca.sample_slots(t, a.slots), cb.sample_slots(t, b.slots)
        assert list(sb.attachments) == list(sa.attachments)
        assert sb.colors == pytest.approx(sa.colors, abs=1e-9)
        assert sb.dark == pytest.approx(sa.dark, abs=1e-9)
        assert (sb.order == sa.order).all()
        assert sb.deform.keys() == sa.deform.keys()
        for key, offsets in sa.deform.items():
            assert sb.deform[key] == pytest.approx(offsets, abs=1e-9)
    assert cb.events == ca.events
    assert cb.duration == ca.duration


def test_tutorial_skeleton_with_length_keys(tmp_path):
    """Spine bones have no length timeline: children's translate keys follow the tip, so
    every bone's world origin moves as in bones (linear keys: exactly)."""
    human = bones.load(data_file("gpwiki", "humanSkel.txt"))
    s = human.skeleton
    parent = next(j for j in range(len(s.names)) if s.children(j))
    clip = bones.Clip("grow", s, [
        Track(s.names[parent], "length", [0, 0.5, 1], [s.rest_length[parent],
                                                       2 * s.rest_length[parent] + 1, 3.0]),
        Track(s.names[parent], "angle", [0, 1], [0.0, 1.0]),
    ])
    asset = bones.Asset(s, clips={"grow": clip})
    out = tmp_path / "human.json"
    notes = bones.save(asset, out, format="spine")
    assert any("length" in n for n in notes)
    back = _load(out)
    assert back.skeleton.names == s.names
    heads_a = bones.fk(s, clip.sample(TIMES))[..., :2, 2]
    heads_b = bones.fk(back.skeleton, back.clips["grow"].sample(TIMES))[..., :2, 2]
    assert heads_b == pytest.approx(heads_a, abs=1e-9)


def test_curves_spine_has_no_form_for_are_sampled_with_a_note(tmp_path):
    b = bones.SkeletonBuilder()
    b.add_bone("root", length=2.0)
    b.add_bone("arm", parent="root", length=1.0)
    s = b.build()
    clip = bones.Clip("c", s, [Track("arm", "angle", [0, 1], [0.0, 1.0], "sine_in_out")],
                      wrap="loop")
    out = tmp_path / "s.json"
    notes = bones.save(bones.Asset(s, clips={"c": clip}), out, format="spine")
    assert any("sampled" in n for n in notes) and any("wrap" in n for n in notes)
    back = _load(out).clips["c"]
    t = np.linspace(0, 1, 61)  # the sample times: exact there
    assert back.sample(t).rotation[:, 1] == pytest.approx(clip.sample(t, wrap="clamp")
                                                          .rotation[:, 1], abs=1e-9)


def test_bezier_segments_write_as_absolute_handles(tmp_path):
    b = bones.SkeletonBuilder()
    b.add_bone("root")
    s = b.build()
    clip = bones.Clip("c", s, [Track("root", "angle", [0, 2], [0.0, 1.0], "bezier",
                                     bezier=[0.25, 0.1, 0.75, 0.9])])
    out = tmp_path / "b.json"
    assert bones.save(bones.Asset(s, clips={"c": clip}), out, format="spine") == []
    key = json.loads(out.read_text())["animations"]["c"]["bones"]["root"]["rotate"][0]
    deg = math.degrees(1.0)
    assert key["curve"] == pytest.approx([0.5, 0.1 * deg, 1.5, 0.9 * deg])
    assert _load(out).clips["c"].sample(TIMES * 2).rotation[:, 0] == pytest.approx(
        clip.sample(TIMES * 2).rotation[:, 0], abs=1e-12)


def test_three_d_assets_are_refused(tmp_path):
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("root")
    with pytest.raises(ValueError, match="2D"):
        bones.save(bones.Asset(b.build()), tmp_path / "x.json", format="spine")


def test_clipping_and_path_attachments_round_trip(tmp_path):
    from bones.skin.slots import ClippingAttachment, PathAttachment, Slot, SlotLayer

    b = bones.SkeletonBuilder()
    b.add_bone("root", length=2.0)
    s = b.build()
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    layer = SlotLayer([Slot("clip", 0, attachment="c"), Slot("curve", 0, attachment="p")],
                      {"default": {(0, "c"): ClippingAttachment("c", None, square),
                                   (1, "p"): PathAttachment("p", square[:3], lengths=(1.5,),
                                                            closed=True)}})
    out = tmp_path / "c.json"
    bones.save(bones.Asset(s, slots=layer), out, format="spine")
    clip = json.loads(out.read_text())["skins"][0]["attachments"]["clip"]["c"]
    assert clip["end"] == "curve" and clip["vertexCount"] == 4
    back = _load(out).slots
    c, p = back.attachment(0, "c"), back.attachment(1, "p")
    assert c.end_slot == 1 and (c.vertices == square).all()
    assert p.closed and p.lengths == (1.5,) and (p.vertices == square[:3]).all()


def test_json_numbers_are_compact():
    from bones.io.json_numbers import json_number

    assert json_number(3.0) == 3 and type(json_number(3.0)) is int
    assert json_number(0.1 + 0.2) == 0.1 + 0.2  # exact unless rounding is asked for
    assert json_number(0.1 + 0.2, 10) == 0.3
    assert json_number(-1e-12, 10) == 0 and type(json_number(-1e-12, 10)) is int
    assert type(json_number(2.0**60)) is float
