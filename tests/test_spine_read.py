"""Reading Spine JSON: the hand-written tests/data/spine files against what the published
format says they hold, and against the independent evaluator in spine_reference."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import bones
from bones.skeleton.skeleton import SPINE_INHERIT
from spine_reference import bezier_at, load

DATA = Path(__file__).parent / "data" / "spine"
HERO = DATA / "hero.json"


@pytest.fixture(scope="module")
def hero():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bones.load(HERO)


@pytest.fixture(scope="module")
def doc():
    return load(HERO)


@pytest.mark.filterwarnings("ignore::bones.FormatWarning")
def test_sniff_tells_spine_from_bones_json(tmp_path):
    from bones.io import native, spine
    from bones.io.registry import detect

    head = HERO.read_bytes()[:4096]
    assert spine.sniff(head) and not native.sniff(head)
    assert detect(HERO).name == "spine"
    out = tmp_path / "native.json"
    bones.save(bones.Asset(bones.load(HERO).skeleton), out)
    assert not spine.sniff(out.read_bytes()[:4096])


def test_bones_keep_file_order_names_and_setup_values(hero, doc):
    s = hero.skeleton
    spine_bones = doc["bones"]
    assert s.names == tuple(b["name"].replace(" ", "_") for b in spine_bones)
    length = {b["name"]: b.get("length", 0) for b in spine_bones}
    for j, b in enumerate(spine_bones):
        parent = b.get("parent")
        assert s.parents[j] == (-1 if parent is None else
                                [x["name"] for x in spine_bones].index(parent))
        # bones measure from the parent's tip: x minus the parent's length
        expect_x = b.get("x", 0) - (length[parent] if parent else 0)
        assert s.rest_translation[j] == pytest.approx([expect_x, b.get("y", 0)])
        assert s.rest_rotation[j] == pytest.approx(math.radians(b.get("rotation", 0)))
        assert s.rest_scale[j] == pytest.approx([b.get("scaleX", 1), b.get("scaleY", 1)])
        assert s.rest_shear[j] == pytest.approx(np.radians([b.get("shearX", 0),
                                                            b.get("shearY", 0)]))
        assert s.rest_length[j] == length[b["name"]]
        assert s.inherit[j] == SPINE_INHERIT[b.get("inherit", "normal")]
    assert hero.extras["spine"]["bone_names"][7] == "leg upper"


def test_slots_skins_and_attachments(hero):
    layer = hero.slots
    assert [s.name for s in layer.slots] == ["legs", "body", "head", "glow", "hand", "hitbox"]
    head = layer.slots[2]
    assert head.color == pytest.approx((1, 1, 1, 0xC0 / 255))
    assert head.dark == pytest.approx((0x10 / 255, 0x20 / 255, 0x30 / 255))
    assert layer.slots[3].blend == "additive" and layer.slots[1].attachment == "body"
    body = layer.attachment(1, "body")
    assert isinstance(body, bones.skin.slots.RegionAttachment)
    assert (body.x, body.y, body.width, body.height) == (25, 1, 40, 56)
    assert body.rotation == pytest.approx(-math.pi / 2)
    fist = layer.attachment(4, "fist")
    assert fist.scale_x == 0.8 and fist.rotation == pytest.approx(math.pi / 4)
    assert layer.attachment(4, "open").path == "hand open"
    muzzle = layer.attachment(4, "muzzle")
    assert (muzzle.x, muzzle.y) == (12, 1) and muzzle.rotation == pytest.approx(math.pi / 6)
    box = layer.attachment(5, "box")
    assert box.vertices.tolist() == [[0, -20], [50, -20], [50, 20], [0, 20]]
    glow = layer.attachment(3, "glow")
    assert glow.color == pytest.approx((1, 1, 0, 0x80 / 255))
    red = layer.skins["red"][(2, "head")]
    default_head = layer.attachment(2, "head")
    assert red.parent == "head" and red.path == "head red" and red.deform_from_parent
    assert red.skin == default_head.skin  # a linked mesh shares its parent's Skin
    assert layer.attachment(2, "head", skin="red") is red


def test_rigid_mesh_binds_in_the_slot_bones_setup_frame(hero, doc):
    head_mesh = hero.slots.attachment(2, "head")
    skin = hero.skins[head_mesh.skin]
    j = hero.skeleton.index("head")
    assert (skin.bone_ids == j).all() and (skin.weights == 1).all()
    assert skin.uv.tolist() == [[0, 1], [1, 1], [1, 0], [0, 0]]
    assert skin.triangles.tolist() == [[0, 1, 2], [2, 3, 0]]
    # the bind positions map back to the file's bone-local vertices
    local = np.einsum("ij,vj->vi", skin.inverse_bind[j],
                      np.column_stack([skin.positions, np.ones(4)]))[:, :2]
    assert local == pytest.approx(np.array([[0, -10], [20, -10], [20, 10], [0, 10]]))


def test_weighted_mesh_vertices_follow_spines_influence_formula(hero, doc):
    """Spine places a weighted vertex at sum_i w_i W_i (x_i, y_i); at a posed frame (the
    legs' bones are plain 'normal' bones) bones' skinning must give the same points."""
    leg = hero.slots.attachment(0, "leg")
    skin = hero.skins[leg.skin]
    s = hero.skeleton
    values = doc["skins"][0]["attachments"]["legs"]["leg"]["vertices"]
    influences, i = [], 0
    while i < len(values):
        n = values[i]
        influences.append([values[i + 1 + 4 * k: i + 5 + 4 * k] for k in range(n)])
        i += 1 + 4 * n
    assert len(influences) == 4 and skin.bone_ids.shape == (4, 2)
    pose = s.rest_pose()
    j_up, j_low = s.index("leg_upper"), s.index("leg_lower")
    pose.rotation[j_up] += 0.4
    pose.rotation[j_low] -= 0.7
    world = bones.fk(s, pose)
    got = skin.deform(world)
    for v, infl in enumerate(influences):
        expect = sum(w * (world[int(b)] @ [x, y, 1.0])[:2] for b, x, y, w in infl)
        assert got[v] == pytest.approx(expect, abs=1e-9)


def test_ik_constraints_and_kept_constraints(hero):
    (ik,) = hero.constraints
    assert (ik.root, ik.tip, ik.target_bone) == ("leg_upper", "leg_lower", "foot_target")
    assert ik.method == "two_bone" and ik.bend == -1.0 and ik.mix == 0.8
    assert hero.extras["spine"]["transform"][0]["name"] == "hat follow"
    assert any("transform constraint" in w for w in hero.warnings)
    from bones.ik import apply_constraints

    pose = hero.skeleton.rest_pose()
    solved, _ = apply_constraints(hero.skeleton, pose, hero.constraints)
    target = bones.fk(hero.skeleton, pose)[hero.skeleton.index("foot_target"), :2, 2]

    def tip_error(p):
        w = bones.fk(hero.skeleton, p)[hero.skeleton.index("leg_lower")]
        return np.linalg.norm((w @ [35.0, 0, 1])[:2] - target)

    assert tip_error(solved) < tip_error(pose)


# ------------------------------------------------------------------ curves
def test_rotate_bezier_with_absolute_handles_at_and_between_keys(hero, doc):
    clip = hero.clips["walk"]
    j = hero.skeleton.index("hips")
    keys = doc["animations"]["walk"]["bones"]["hips"]["rotate"]
    setup = 90.0
    cx1, cy1, cx2, cy2 = keys[0]["curve"]
    for t in (0.0, 0.05, 0.13, 0.3, 0.44, 0.5):
        expect = setup + bezier_at(t, 0.0, 0.0, cx1, cy1, cx2, cy2, 0.5, 10.0)
        assert math.degrees(clip.sample(t).rotation[j]) == pytest.approx(expect, abs=1e-9)
    # stepped from 0.5 to 1, then the last key
    for t in (0.5, 0.7, 0.999):
        assert math.degrees(clip.sample(t).rotation[j]) == pytest.approx(setup + 10)
    assert math.degrees(clip.sample(1.0).rotation[j]) == pytest.approx(setup - 5)


def test_translate_curves_each_value_on_its_own(hero, doc):
    clip = hero.clips["walk"]
    s = hero.skeleton
    j = s.index("hips")
    base = s.rest_translation[j]
    c = doc["animations"]["walk"]["bones"]["hips"]["translate"][0]["curve"]
    for t in (0.1, 0.25, 0.4):
        x = bezier_at(t, 0, 0, *c[0:4], 0.5, 5)
        y = bezier_at(t, 0, 0, *c[4:8], 0.5, 2)
        assert clip.sample(t).translation[j] == pytest.approx(base + np.array([x, y]), abs=1e-9)
    # linear from the second key to the third
    assert clip.sample(0.75).translation[j] == pytest.approx(base + np.array([2.5, 1.0]))


def test_a_bump_between_equal_keys_is_split_exactly(hero, doc):
    """shearx goes 0 -> 0 with handles at 4: no normalised form; the reader splits it."""
    track = hero.clips["walk"].track("torso", "shear_x")
    assert track.key_count == 3
    setup = math.radians(8)
    c = doc["animations"]["walk"]["bones"]["torso"]["shearx"][0]["curve"]
    from bones.anim.curves import bezier_weights

    # evaluate the track's own segments (bones' curve maths) against the cubic solve
    for t in np.linspace(0.01, 0.99, 23):
        k = int(np.searchsorted(track.times, t, side="right") - 1)
        t0, t1 = track.times[k], track.times[k + 1]
        v0, v1 = track.values[k, 0], track.values[k + 1, 0]
        w = bezier_weights(np.array([(t - t0) / (t1 - t0)]), track.bezier[k][None])[0]
        expect = setup + math.radians(bezier_at(t, 0, 0, *c, 1, 0))
        assert v0 + (v1 - v0) * w == pytest.approx(expect, abs=1e-12)


def test_scale_multiplies_and_translatey_adds(hero):
    clip = hero.clips["walk"]
    s = hero.skeleton
    torso, head = s.index("torso"), s.index("head")
    assert clip.sample(0.5).scale[torso] == pytest.approx([1.2 * 1.25, 0.9 * 0.75])
    assert clip.sample(0.25).translation[head] == pytest.approx(s.rest_translation[head]
                                                                + [0, 1.5])


def test_spine_38_curve_encoding(tmp_path):
    doc = {"skeleton": {"spine": "3.8.99"}, "bones": [{"name": "root"}],
           "animations": {"a": {"bones": {"root": {
               "rotate": [{"time": 0, "angle": 0, "curve": 0.25, "c2": 0.1, "c3": 0.75},
                          {"time": 1, "angle": 90, "curve": "stepped"}, {"time": 2,
                                                                         "angle": 0}],
               "translate": [{"time": 0, "x": 0, "curve": 0.5}, {"time": 1, "x": 10}]}}}}}
    path = tmp_path / "old.json"
    path.write_text(__import__("json").dumps(doc))
    clip = bones.load(path).clips["a"]
    for t in (0.2, 0.5, 0.9):
        # normalised handles (0.25, 0.1), (0.75, 1): time 0..1, value 0..90
        assert math.degrees(clip.sample(t).rotation[0]) == pytest.approx(
            bezier_at(t, 0, 0, 0.25, 9.0, 0.75, 90.0, 1, 90), abs=1e-9)
        assert clip.sample(t).translation[0, 0] == pytest.approx(
            bezier_at(t, 0, 0, 0.5, 0.0, 1.0, 10.0, 1, 10), abs=1e-9)
    assert math.degrees(clip.sample(1.5).rotation[0]) == pytest.approx(90)


# ------------------------------------------------------------------ slots, deform, order
def test_slot_colour_timelines_curve_each_channel(hero, doc):
    clip = hero.clips["walk"]
    c = doc["animations"]["walk"]["slots"]["body"]["rgba"][0]["curve"]
    end = [1.0, 0x80 / 255, 0.0, 1.0]
    for t in (0.1, 0.2, 0.35):
        state = clip.sample_slots(t, hero.slots)
        expect = [bezier_at(t, 0, 1.0, *c[4 * i:4 * i + 4], 0.5, end[i]) if end[i] != 1.0
                  else 1.0 for i in range(4)]
        assert state.colors[1] == pytest.approx(expect, abs=1e-9)
    head = clip.sample_slots(0.25, hero.slots)  # stepped first segment
    assert head.colors[2] == pytest.approx([1, 1, 1, 1]) and head.dark[2] == pytest.approx(0)
    assert clip.sample_slots(0.5, hero.slots).dark[2] == pytest.approx([1, 0, 0])
    glow = clip.sample_slots(0.5, hero.slots).colors[3]
    assert glow[3] == pytest.approx(0.5)


def test_attachment_keys_switch_and_hide(hero):
    clip = hero.clips["walk"]
    names = [clip.sample_slots(t, hero.slots).attachments[4] for t in (0.0, 0.3, 0.8)]
    assert names == ["fist", "open", None]


def test_draw_order_offsets(hero):
    clip = hero.clips["walk"]
    assert clip.sample_slots(0.2, hero.slots).order.tolist() == [0, 1, 2, 3, 4, 5]
    # legs moved 2 places on, hand 3 back; the others fill the free places in setup order
    assert clip.sample_slots(0.6, hero.slots).order.tolist() == [1, 4, 0, 2, 3, 5]
    assert clip.sample_slots(1.0, hero.slots).order.tolist() == [0, 1, 2, 3, 4, 5]


def test_deform_keys_in_bind_coordinates(hero):
    clip = hero.clips["walk"]
    head = hero.slots.attachment(2, "head")
    skin = hero.skins[head.skin]
    j = hero.skeleton.index("head")
    local_offsets = np.array([[0, 0], [4, 0], [4, 2], [0, 0]], dtype=float)

    def local(t):
        moved = skin.positions + clip.sample_slots(t, hero.slots).deform[(2, "head")]
        return (np.column_stack([moved, np.ones(4)]) @ skin.inverse_bind[j].T)[:, :2]

    base = np.array([[0, -10], [20, -10], [20, 10], [0, 10]], dtype=float)
    assert local(0.5) == pytest.approx(base + local_offsets)
    assert local(0.25) == pytest.approx(base + 0.5 * local_offsets)
    f = bezier_at(0.75, 0.5, 0.0, 0.6, 0.25, 0.9, 0.75, 1.0, 1.0)
    assert local(0.75) == pytest.approx(base + (1 - f) * local_offsets)


def test_weighted_deform_keys_per_influence(hero):
    clip = hero.clips["walk"]
    leg = hero.slots.attachment(0, "leg")
    skin = hero.skins[leg.skin]
    j = hero.skeleton.index("leg_upper")
    offsets = clip.sample_slots(1.0, hero.slots).deform[(0, "leg")]
    lin = np.linalg.inv(skin.inverse_bind[j][:2, :2])  # the bone's setup world linear part
    per_vertex = np.array([[0, 1], [2, 0], [2, 0], [0, 1]], dtype=float)
    assert offsets == pytest.approx(per_vertex @ lin.T)


def test_events_carry_their_values(hero):
    events = hero.clips["walk"].events
    assert [(e.time, e.name) for e in events] == [(0.25, "step"), (0.75, "step"),
                                                  (1.0, "shout")]
    assert events[0].value["string"] == "left" and events[1].value["string"] == "right"
    assert events[0].value["int"] == 1
    assert events[2].value["audio"] == "shout.ogg" and events[2].value["volume"] == 0.8


# ------------------------------------------------------------------ atlases
def test_atlas_pages_and_rotated_regions(hero):
    atlas = hero.atlas
    (page,) = atlas.pages
    assert (page.name, page.width, page.height, page.premultiplied) == ("hero.png", 128, 128,
                                                                        True)
    assert page.image_path == "hero.png"  # relative to the atlas folder
    leg = atlas.region("leg")
    # 'rotate: 90': the 10 x 70 image lies 70 x 10 in the page
    assert (leg.x, leg.y, leg.width, leg.height, leg.rotated_degrees) == (44, 2, 70, 10, 90)
    assert (leg.original_width, leg.original_height) == (10, 70)
    head = atlas.region("head")
    assert (head.offset_x, head.offset_y, head.original_width, head.original_height) == (
        1, 2, 23, 24)
    hand = atlas.region("hand open")
    assert (hand.width, hand.height, hand.rotated_degrees) == (12, 14, 270)


def test_old_atlas_line_format():
    from bones.io.spine.atlas import parse_atlas

    parsed = parse_atlas((DATA / "old.atlas").read_text(), DATA / "old.atlas")
    (page,) = parsed.pages
    assert (page.name, page.width, page.height, page.filter) == ("old.png", 64, 32,
                                                                 ("Nearest", "Nearest"))
    eye, mouth = parsed.regions
    assert (eye.name, eye.x, eye.y, eye.width, eye.height, eye.rotate) == ("eye", 2, 4, 10,
                                                                           6, 90)
    assert (eye.original_width, eye.original_height, eye.offset_x, eye.offset_y) == (12, 8,
                                                                                     1, 2)
    assert (mouth.rotate, mouth.index) == (0, 3)


@pytest.mark.filterwarnings("ignore:.*transform constraint")
def test_without_an_atlas_the_asset_says_so(tmp_path):
    path = tmp_path / "hero.json"
    path.write_bytes(HERO.read_bytes())
    with pytest.warns(bones.FormatWarning, match="no atlas"):
        asset = bones.load(path)
    assert asset.atlas is None and asset.slots is not None


@pytest.mark.filterwarnings("ignore:.*no atlas")
def test_spine_38_spellings_and_the_skin_map_form(tmp_path):
    """3.8: 'transform' for the inherit mode, the skins map, 'twoColor' slot timelines and
    'deform' under the animation."""
    doc = {"skeleton": {"spine": "3.8.95"},
           "bones": [{"name": "root"}, {"name": "a", "parent": "root", "length": 10,
                                        "transform": "noScale"}],
           "slots": [{"name": "s", "bone": "a", "attachment": "m"}],
           "skins": {"default": {"s": {"m": {"type": "mesh", "uvs": [0, 0, 1, 0, 1, 1],
                                              "triangles": [0, 1, 2],
                                              "vertices": [0, 0, 4, 0, 4, 4]}}}},
           "animations": {"a": {
               "slots": {"s": {"twoColor": [{"time": 0, "light": "ffffffff",
                                             "dark": "000000"},
                                            {"time": 1, "light": "ffffff00",
                                             "dark": "ffffff"}]}},
               "deform": {"default": {"s": {"m": [{"time": 0},
                                                  {"time": 1, "offset": 4,
                                                   "vertices": [2, 0]}]}}}}}}
    path = tmp_path / "old.json"
    path.write_text(__import__("json").dumps(doc))
    asset = bones.load(path)
    assert asset.skeleton.inherit[1] == SPINE_INHERIT["noScale"]
    state = asset.clips["a"].sample_slots(0.5, asset.slots)
    assert state.dark[0] == pytest.approx([0.5, 0.5, 0.5], abs=1 / 255)
    assert state.colors[0] == pytest.approx([1, 1, 1, 0.5], abs=1 / 255)
    local = state.deform[(0, "m")] @ np.linalg.inv(
        np.linalg.inv(asset.skins[0].inverse_bind[1])[:2, :2]).T
    assert local == pytest.approx(np.array([[0, 0], [0, 0], [1, 0]]))


@pytest.mark.filterwarnings("ignore:.*(transform constraint|renders untextured)")
def test_a_later_colour_timeline_replaces_an_earlier_one(tmp_path):
    doc = load(HERO)
    doc["animations"]["walk"]["slots"]["body"]["alpha"] = [{"value": 0.25}]
    path = tmp_path / "hero.json"
    path.write_text(__import__("json").dumps(doc))
    (tmp_path / "hero.atlas").write_bytes((DATA / "hero.atlas").read_bytes())
    with pytest.warns(bones.FormatWarning, match="the later one applies"):
        asset = bones.load(path)
    clip = asset.clips["walk"]
    assert [t.channel for t in clip.slot_tracks if t.slot == 1] == ["alpha"]
    assert clip.sample_slots(0.5, asset.slots).colors[1][3] == pytest.approx(0.25)


@pytest.mark.filterwarnings("ignore:.*(transform constraint|renders untextured)")
def test_events_may_share_a_time_and_regions_take_the_atlas_size(tmp_path):
    doc = load(HERO)
    doc["animations"]["walk"]["events"].insert(1, {"time": 0.25, "name": "shout"})
    del doc["skins"][0]["attachments"]["body"]["body"]["width"]
    del doc["skins"][0]["attachments"]["body"]["body"]["height"]
    path = tmp_path / "hero.json"
    path.write_text(__import__("json").dumps(doc))
    (tmp_path / "hero.atlas").write_bytes((DATA / "hero.atlas").read_bytes())
    asset = bones.load(path)
    assert [(e.time, e.name) for e in asset.clips["walk"].events][:2] == [(0.25, "step"),
                                                                         (0.25, "shout")]
    body = asset.slots.attachment(1, "body")
    assert (body.width, body.height) == (40, 56)


def test_an_atlas_page_outside_the_folder_is_no_image(tmp_path):
    (tmp_path / "secret.png").write_bytes((DATA / "hero.png").read_bytes())
    inner = tmp_path / "inner"
    inner.mkdir()
    (inner / "hero.json").write_bytes((DATA / "hero.json").read_bytes())
    text = (DATA / "hero.atlas").read_text().replace("hero.png", "../secret.png", 1)
    (inner / "hero.atlas").write_text(text)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        asset = bones.load(inner / "hero.json")
    assert asset.atlas.pages[0].image_path == ""
    assert any("renders untextured" in w for w in asset.warnings)
