"""The slot layer in bones JSON: an exact round trip of slots, skins, every attachment
type, the atlas, IK constraints and the slot/draw-order/deform tracks; bad values named by
their JSON place; and a Hypothesis fuzz of the reader."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.anim import DeformTrack, DrawOrderTrack, SlotTrack
from bones.ik import IKConstraint
from bones.io.asset import Asset
from bones.io.native.document import document
from bones.skin import (
    Atlas,
    BoundingBoxAttachment,
    ClippingAttachment,
    MeshAttachment,
    PathAttachment,
    PointAttachment,
    Skin,
    SlotLayer,
    draw_list,
)
from test_slots import character


def full_asset() -> Asset:
    skeleton, layer, skins, atlas = character()
    weighted_box = Skin(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), [[1]] * 3,
                        [[1.0]] * 3, np.tile(np.eye(3), (3, 1, 1)), name="box")
    extra = {
        (4, "box"): BoundingBoxAttachment("box", [[0, 0], [1, 0], [0.5, 2.0 / 3.0]],
                                          color=(0.1, 0.2, 0.3, 0.4)),
        (4, "weighted"): BoundingBoxAttachment("weighted", skin=1),
        (4, "clip"): ClippingAttachment("clip", end_slot=3, vertices=[[0, 0], [1, 0], [1, 1]]),
        (4, "path"): PathAttachment("path", [[0, 0], [1, 1], [2, 0], [3, 3]], lengths=(4.5,),
                                    closed=True, constant_speed=False),
        (4, "spawn"): PointAttachment("spawn", x=0.1, y=-0.3, rotation=1e-17),
        (2, "sleeve2"): MeshAttachment("sleeve2", path="sleeve", skin=0, hull=3,
                                       edges=[[0, 1], [1, 2]], color=(1, 1, 1, 0.5),
                                       parent="sleeve", deform_from_parent=False),
    }
    skins_table = {name: dict(table) for name, table in layer.skins.items()}
    skins_table["default"].update(extra)
    skins_table["alt"] = {(2, "sleeve"): MeshAttachment("sleeve", skin=0)}
    layer = SlotLayer(layer.slots, skins_table)
    rng = np.random.default_rng(7)
    clip = bones.Clip("dance", skeleton, [bones.Track("arm", "angle", [0, 1], [0.0, 0.7])],
                      slot_tracks=[
                          SlotTrack("arm", "rgba", [0, 0.4, 1.1], rng.uniform(size=(3, 4)),
                                    ["bezier", "step"],
                                    bezier=np.concatenate([rng.uniform(size=(1, 4, 4)),
                                                           np.zeros((1, 4, 4))])),
                          SlotTrack(3, "alpha", [0.1, 0.2], [0.3, 1.0 / 3.0], "expo_out"),
                          SlotTrack("sleeve", "dark", [0], [[0.5, 0.25, 0.125]]),
                          SlotTrack("body", "attachment", [0, 0.5], [None, "body"])],
                      draw_order=DrawOrderTrack([0, 0.3], [[0, 1, 2, 3, 4], [4, 2, 3, 1, 0]]),
                      deform_tracks=[
                          DeformTrack("sleeve", "sleeve", [0, 1], rng.normal(size=(2, 4, 2)),
                                      "bezier", bezier=[0.2, 0.1, 0.8, 0.9]),
                          DeformTrack(2, "sleeve", [0.5], rng.normal(size=(1, 4, 2)),
                                      skin="alt")],
                      events=[(0.5, "step")], wrap="loop")
    plain = bones.Clip("idle", skeleton, [bones.Track("root", "x", [0, 2], [0, 1])])
    constraints = [IKConstraint("arm", "hand", target=np.array([20.0, 5.0]), method="two_bone",
                                mix=0.75, bend=-1.0, name="reach"),
                   IKConstraint("root", "arm", target_bone="hand", method="aim",
                                mix_from=("root", "x"), options={"tolerance": 1e-3})]
    return Asset(skeleton, {"dance": clip, "idle": plain}, [*skins, weighted_box],
                 slots=layer, atlas=atlas, constraints=constraints)


def same_attachment(a, b):
    assert type(a) is type(b)
    for f in a.__dataclass_fields__:
        x, y = getattr(a, f), getattr(b, f)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            np.testing.assert_array_equal(x, y)
            assert np.asarray(x).dtype == np.asarray(y).dtype
        else:
            assert x == y, f


def same_track(a, b):
    assert type(a) is type(b)
    for f in a.__slots__:
        x, y = getattr(a, f), getattr(b, f)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y, f


def test_round_trip_is_exact(tmp_path):
    asset = full_asset()
    bones.save(asset, tmp_path / "a.json")
    back = bones.load(tmp_path / "a.json")
    assert [s.__dict__ for s in back.slots.slots] == [s.__dict__ for s in asset.slots.slots]
    assert list(back.slots.skins) == list(asset.slots.skins)
    for name, table in asset.slots.skins.items():
        assert list(back.slots.skins[name]) == list(table)
        for key, att in table.items():
            same_attachment(att, back.slots.skins[name][key])
    assert [p.__dict__ for p in back.atlas.pages] == [p.__dict__ for p in asset.atlas.pages]
    for r, s in zip(asset.atlas.regions, back.atlas.regions, strict=True):
        assert {**r.__dict__, "page": r.page.name} == {**s.__dict__, "page": s.page.name}
        assert back.atlas.page_index(s) == asset.atlas.page_index(r)
    for c, d in zip(asset.constraints, back.constraints, strict=True):
        same_attachment(c, d)
    clip, again = asset.clips["dance"], back.clips["dance"]
    for a, b in zip((*clip.slot_tracks, clip.draw_order, *clip.deform_tracks),
                    (*again.slot_tracks, again.draw_order, *again.deform_tracks), strict=True):
        same_track(a, b)
    assert again.duration == clip.duration and again.events == clip.events
    assert back.clips["idle"].slot_tracks == () and back.clips["idle"].draw_order is None
    # the same file again, byte for byte, and the same sampled slots and draw lists
    bones.save(back, tmp_path / "b.json")
    assert (tmp_path / "a.json").read_text() == (tmp_path / "b.json").read_text()
    world = bones.fk(asset.skeleton, clip.sample(0.7))
    for skin in (None, "alt", "armored"):
        s, t = clip.sample_slots(0.7, asset.slots, skin=skin), \
            again.sample_slots(0.7, back.slots, skin=skin)
        np.testing.assert_array_equal(s.colors, t.colors)
        assert s.attachments == t.attachments
        assert s.deform.keys() == t.deform.keys()
        d1 = draw_list(asset.slots, asset.skins, world, s, asset.atlas)
        d2 = draw_list(back.slots, back.skins, world, t, back.atlas)
        np.testing.assert_array_equal(d1.positions, d2.positions)
        np.testing.assert_array_equal(d1.uv, d2.uv)
        assert d1.batches == d2.batches


def test_a_file_without_slots_has_no_slot_keys(tmp_path):
    skeleton, _, _, _ = character()
    bones.save(Asset(skeleton), tmp_path / "p.json")
    doc = json.loads((tmp_path / "p.json").read_text())
    assert not {"slots", "atlas", "constraints"} & set(doc)
    back = bones.load(tmp_path / "p.json")
    assert back.slots is None and back.atlas is None and back.constraints == []


def test_unstorable_constraint_options_are_a_note(tmp_path):
    asset = full_asset()
    asset.constraints.append(IKConstraint("arm", "hand", target=[0, 0], options={"f": print}))
    notes = bones.save(asset, tmp_path / "n.json")
    assert any("options cannot be stored as JSON" in n for n in notes)
    assert len(bones.load(tmp_path / "n.json").constraints) == 2


DOC, _ = document(full_asset())


def _att(doc, i):
    return doc["slots"]["skins"][0]["attachments"][i]


@pytest.mark.parametrize("change, place", [
    (lambda d: d["slots"]["slots"][1].update(blend="overlay"),
     r"slots\.slots\[1\]: slot 'arm': unknown blend mode 'overlay'"),
    (lambda d: d["slots"]["slots"][1].update(color=[1, 1, 1]),
     r"slots\.slots\[1\]: slot 'arm': a colour is 4 numbers"),
    (lambda d: d["slots"]["slots"][1].update(color=[1, 1, "1", 1]),
     r"slots\.slots\[1\]\.color: expected a list of numbers"),
    (lambda d: d["slots"]["slots"][0].update(bone=7), r"slots: slot 'body': bone 7 out of range"),
    (lambda d: d["slots"]["slots"][0].update(attachment="cape"),
     r"slots: slot 'body': setup attachment 'cape' is in no skin"),
    (lambda d: _att(d, 0).update(type="sprite"),
     r"slots\.skins\[0\]\.attachments\[0\]: unknown attachment type 'sprite'"),
    (lambda d: _att(d, 0).update(slot=9), r"slots: skin 'default' attachment 'body': slot 9"),
    (lambda d: _att(d, 0).pop("width"), r"slots\.skins\[0\]\.attachments\[0\]: missing 'width'"),
    (lambda d: _att(d, 3).update(skin=5), r"slots: .*attachment 'sleeve': mesh skin 5 out of"),
    (lambda d: d["atlas"]["regions"][0].update(page=4), r"atlas\.regions\[0\]\.page: page 4"),
    (lambda d: d["atlas"]["regions"][1].update(rotated_degrees=45),
     r"atlas\.regions\[1\]: atlas region 'arm': rotated_degrees must be one of"),
    (lambda d: d["atlas"]["pages"][0].update(width=-3),
     r"atlas\.pages\[0\]: atlas page 'char.png': width must be"),
    (lambda d: d["constraints"][0].update(tip="toe"), r"constraints\[0\]\.tip: no bone 'toe'"),
    (lambda d: d["constraints"][1].update(mix_from=["root"]),
     r"constraints\[1\]\.mix_from: expected \[bone, channel\]"),
    (lambda d: d["clips"][0]["slot_tracks"][3].update(values=[None, "cape"]),
     r"clips\[0\]: clip 'dance' slot 'body' channel 'attachment' key 1: attachment 'cape'"),
    (lambda d: d["clips"][0]["slot_tracks"][1].update(interpolation=["linear"] * 3),
     r"clips\[0\]\.slot_tracks\[1\]: slot 3 channel 'alpha': 3 interpolation name"),
    (lambda d: d["clips"][0]["slot_tracks"][1]["times"].update(data=[0.2, 0.1]),
     r"clips\[0\]\.slot_tracks\[1\]: slot 3 channel 'alpha' key 1: time 0\.1 s comes before"),
    (lambda d: d["clips"][0]["draw_order"]["orders"].update(data=[0, 1, 2, 3, 4] * 2,
                                                            shape=[2, 5]) or
     d["clips"][0]["draw_order"]["orders"].update(data=[0, 1, 2, 3, 3, 0, 1, 2, 3, 4]),
     r"clips\[0\]\.draw_order: draw order key 0: \[0, 1, 2, 3, 3\] is not a permutation"),
    (lambda d: d["clips"][0]["deform_tracks"][0].update(slot="cape"),
     r"clips\[0\]: .*deform track 0: no slot named 'cape'"),
    (lambda d: d["clips"][0]["deform_tracks"][1]["offsets"].update(shape=[1, 2, 2], data=[0.0] * 4),
     r"clips\[0\]: clip 'dance' deform of slot 'sleeve' attachment 'sleeve' skin 'alt': "
     r"offsets of 2 vertices for a mesh of 4"),
    (lambda d: d["clips"][1].update(slot_tracks=[{"slot": 0}]),
     r"clips\[1\]\.slot_tracks\[0\]: missing 'channel'"),
])
def test_bad_values_are_named_by_their_place(tmp_path, change, place):
    doc = copy.deepcopy(DOC)
    change(doc)
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(bones.FormatError, match=place) as info:
        bones.load(tmp_path / "bad.json")
    assert "bad.json" in str(info.value)


def _paths(value, path=()):
    """Every (container path) in the slot parts of the document."""
    yield path
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, (*path, k))
    elif isinstance(value, list):
        for i, v in enumerate(value[:6]):
            yield from _paths(v, (*path, i))


SLOT_PARTS = [("slots",), ("atlas",), ("constraints",)] + [
    ("clips", 0, k) for k in ("slot_tracks", "draw_order", "deform_tracks")]
PATHS = [p for part in SLOT_PARTS for p in _paths(
    DOC[part[0]] if len(part) == 1 else DOC["clips"][0][part[2]], part)]
JSON = st.recursive(st.none() | st.booleans() | st.integers(-3, 10) | st.floats(-2, 2)
                    | st.sampled_from(["", "body", "arm", "sleeve", "float64", "int64",
                                       "region", "mesh", "default", "alt"]),
                    lambda inner: st.lists(inner, max_size=5)
                    | st.dictionaries(st.sampled_from(["dtype", "shape", "data", "name",
                                                       "type", "slot", "x"]), inner,
                                      max_size=4), max_leaves=10)


def _set(doc, path, value):
    target = doc
    for k in path[:-1]:
        target = target[k]
    if isinstance(target, list) and value is None:
        del target[path[-1]]
    else:
        target[path[-1]] = value


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(st.tuples(st.sampled_from(PATHS[1:]), JSON), min_size=1, max_size=4))
def test_fuzzed_slot_parts_load_or_raise_format_error(tmp_path, edits):
    doc = copy.deepcopy(DOC)
    for path, value in edits:
        try:
            _set(doc, path, value)
        except (KeyError, IndexError, TypeError):
            continue            # an earlier edit removed the place
    (tmp_path / "fuzz.json").write_text(json.dumps(doc))
    try:
        asset = bones.load(tmp_path / "fuzz.json")
    except bones.FormatError:
        return
    # what loads is whole: its clips sample against its layer, and it draws
    for clip in asset.clips.values():
        if asset.slots is not None:
            state = clip.sample_slots(0.3, asset.slots)
            draw_list(asset.slots, asset.skins, bones.fk(asset.skeleton, clip.sample(0.3)),
                      state, asset.atlas)


def test_atlas_survives_alone(tmp_path):
    skeleton, _, _, atlas = character()
    bones.save(Asset(skeleton, atlas=Atlas(atlas.pages[:1])), tmp_path / "atlas.json")
    back = bones.load(tmp_path / "atlas.json")
    assert back.atlas.pages == atlas.pages[:1] and back.atlas.regions == ()


@pytest.mark.parametrize("image", ["../secret.png", "/etc/hostname", "a/../../secret.png"])
def test_a_page_picture_outside_the_folder_is_refused(tmp_path, image):
    (tmp_path / "secret.png").write_bytes(b"\x89PNG")
    inner = tmp_path / "inner"
    inner.mkdir()
    bones.save(full_asset(), inner / "a.json")
    doc = json.loads((inner / "a.json").read_text())
    doc["atlas"]["pages"][0]["image_path"] = image
    (inner / "a.json").write_text(json.dumps(doc))
    with pytest.raises(bones.FormatError, match=r"atlas\.pages\[0\]\.image_path"):
        bones.load(inner / "a.json")


def test_a_missing_page_picture_inside_the_folder_is_kept(tmp_path):
    bones.save(full_asset(), tmp_path / "a.json")
    doc = json.loads((tmp_path / "a.json").read_text())
    doc["atlas"]["pages"][0]["image_path"] = "gone/page.png"
    (tmp_path / "a.json").write_text(json.dumps(doc))
    assert bones.load(tmp_path / "a.json").atlas.pages[0].image_path == "gone/page.png"
