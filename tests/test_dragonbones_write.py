"""Writing DragonBones JSON: round trips bones -> DragonBones -> bones, and the written files
evaluated by the independent DragonBones evaluator (what DragonBones itself would show)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import bones
from bones.anim.deform import DeformTrack
from bones.anim.slot_tracks import DrawOrderTrack, SlotTrack
from bones.ik.constraint import IKConstraint
from bones.skin.slots import MeshAttachment, RegionAttachment, Slot, SlotLayer
from dragonbones_reference import Armature, flip

from conftest import data_file

FILES = ["Dragon_ske.json", "dragon_boy_ske.json", "mecha_1406_ske.json",
         "mecha_1004d_ske.json", "you_xin_body_ske.json", "progress_bar_ske.json"]


def _quiet_load(path, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bones.load(path, **options)


def _same_motion(a, b, clips=None):
    np.testing.assert_allclose(bones.fk(b.skeleton, b.skeleton.rest_pose()),
                               bones.fk(a.skeleton, a.skeleton.rest_pose()), atol=1e-7)
    for name, clip in (clips or a.clips).items():
        other = b.clips[name]
        assert other.duration == pytest.approx(clip.duration)
        assert other.wrap == clip.wrap
        t = np.linspace(0.0, clip.duration, 53)
        np.testing.assert_allclose(bones.fk(b.skeleton, other.sample(t)),
                                   bones.fk(a.skeleton, clip.sample(t)), atol=1e-6,
                                   err_msg=name)


@pytest.mark.parametrize("name", FILES)
def test_shared_files_round_trip(tmp_path, name):
    a = _quiet_load(data_file("dragonbones", name))
    out = tmp_path / name
    assert bones.save(a, out, format="dragonbones") == []
    b = _quiet_load(out, format="dragonbones")
    assert b.skeleton.names == a.skeleton.names
    np.testing.assert_array_equal(b.skeleton.inherit, a.skeleton.inherit)
    _same_motion(a, b)
    assert [s.name for s in b.slots.slots] == [s.name for s in a.slots.slots]
    for sa, sb in zip(a.slots.slots, b.slots.slots, strict=True):
        assert (sa.bone, sa.blend, sa.attachment) == (sb.bone, sb.blend, sb.attachment)
        np.testing.assert_allclose(sb.color, sa.color)
    assert len(b.skins) == len(a.skins)
    world = bones.fk(a.skeleton, a.skeleton.rest_pose())
    for (slot, att_name), att in a.slots.skins["default"].items():
        other = b.slots.attachment(slot, att_name)
        assert type(other) is type(att)
        if hasattr(att, "skin"):
            np.testing.assert_allclose(b.skins[other.skin].deform(world),
                                       a.skins[att.skin].deform(world), atol=1e-6)
            np.testing.assert_allclose(b.skins[other.skin].uv, a.skins[att.skin].uv)
    assert [c.label() for c in b.constraints] == [c.label() for c in a.constraints]
    for clip in a.clips.values():
        assert [(e.time, e.name) for e in b.clips[clip.name].events] == \
            [(e.time, e.name) for e in clip.events]
        t = np.linspace(0.0, clip.duration, 17)
        for s in t:
            ka, kb = clip.sample_slots(s, a.slots), b.clips[clip.name].sample_slots(s, b.slots)
            assert ka.attachments == kb.attachments
            np.testing.assert_allclose(kb.colors, ka.colors, atol=1e-9)
            assert list(ka.order) == list(kb.order)
            assert ka.deform.keys() == kb.deform.keys()
            for k in ka.deform:
                np.testing.assert_allclose(kb.deform[k], ka.deform[k], atol=1e-6)


@pytest.mark.parametrize("name", ["humanSkel.txt", "snakeSkel.txt", "starSkel.txt"])
def test_tutorial_files_round_trip(tmp_path, name):
    """The tutorial's skeletons (absolute flags included) and keyframes: bones with no slots
    are written with none; DragonBones' evaluator shows the tutorial's world."""
    a = bones.load(data_file("gpwiki", name))
    out = tmp_path / "tutorial_ske.json"
    notes = bones.save(a, out, format="dragonbones")
    assert all("skin" in n for n in notes)
    b = _quiet_load(out, format="dragonbones")
    _same_motion(a, b)
    raw = Armature(json.loads(out.read_text())["armature"][0])
    assert "slot" not in raw.raw
    world = bones.fk(a.skeleton, a.skeleton.rest_pose())
    for j, m in enumerate(raw.world(raw.local(None, 0.0))):
        np.testing.assert_allclose(flip(m), world[j], atol=1e-6)


def _built_asset():
    """A hand-built 2D asset using what DragonBones holds: shear x and y, inherit bits,
    step / linear / Bézier / sine in-out keys, slots, a rigid mesh, attachment, colour, draw
    order and deform keys, IK, events."""
    from bones.skeleton.skeleton import INHERIT_ALL, INHERIT_SCALE

    skel = bones.Skeleton(
        ["root", "upper", "lower", "hand", "aim"], [-1, 0, 1, 2, 0],
        rest_translation=[[0, 0], [0, 5], [2, 0.5], [1, 0], [30, 10]],
        rest_rotation=[0.1, 0.4, -0.6, 0.2, 0.0], rest_length=[5, 10, 8, 3, 0],
        rest_scale=[[1, 1], [1.2, 0.9], [1, 1], [0.8, 0.8], [1, 1]],
        rest_shear=[[0, 0], [0.1, -0.2], [0, 0.15], [0, 0], [0, 0]],
        inherit=[INHERIT_ALL, INHERIT_ALL, INHERIT_ALL & ~INHERIT_SCALE, INHERIT_ALL,
                 INHERIT_ALL])
    tracks = [
        bones.Track("upper", "angle", [0, 0.5, 1.0, 2.0], [0.4, 1.4, -2.9, 0.4],
                    ["bezier", "sine_in_out", "linear"], bezier=[[0.3, 0.0, 0.7, 1.2],
                                                                 [0, 0, 1, 1], [0, 0, 1, 1]]),
        bones.Track("lower", "translation", [0, 1, 2], [[2, 0.5], [4, 1.5], [2, 0.5]],
                    ["step", "linear"]),
        bones.Track("hand", "scale", [0.25, 1.5], [[0.8, 0.8], [1.6, 0.4]]),
        bones.Track("lower", "shear_y", [0, 2], [0.15, -0.3]),
        bones.Track("hand", "shear_x", [0, 1], [0.0, 0.3]),
    ]
    verts = np.array([[0, 0], [4, 0], [4, 2], [0, 2.0]])
    world = bones.fk(skel, skel.rest_pose())
    pos = (world[2, :2, :2] @ verts.T).T + world[2, :2, 2]
    inv = np.tile(np.eye(3), (5, 1, 1))
    inv[2] = np.linalg.inv(world[2])
    skin = bones.Skin(pos, np.full((4, 1), 2), np.ones((4, 1)), inv,
                      triangles=[[0, 1, 2], [0, 2, 3]], uv=[[0, 1], [1, 1], [1, 0], [0, 0]])
    layer = SlotLayer(
        [Slot("arm", 1, (1, 0.5, 0.25, 0.8), None, "additive", "arm_a"),
         Slot("fore", 2, (1, 1, 1, 1), None, "normal", "fore_mesh"),
         Slot("hand", 3, (1, 1, 1, 1), None, "screen", None)],
        {"default": {(0, "arm_a"): RegionAttachment("arm_a", "", 5, 1, 0.3, 1, 1, 10, 4),
                     (0, "arm_b"): RegionAttachment("arm_b", "img/b", 4, 0, -0.2, 1.5, 1, 8,
                                                    3),
                     (1, "fore_mesh"): MeshAttachment("fore_mesh", "", 0, 4),
                     (2, "fist"): RegionAttachment("fist", "", 0, 0, 0, 1, 1, 2, 2)}})
    slot_tracks = [SlotTrack("arm", "attachment", [0, 1], ["arm_a", "arm_b"]),
                   SlotTrack("hand", "attachment", [0.5, 1.5], ["fist", None]),
                   SlotTrack("arm", "rgba", [0, 1, 2], [[1, 0.5, 0.25, 0.8], [0, 1, 1, 1],
                                                        [1, 0.5, 0.25, 0.2]],
                             ["linear", "step"])]
    order = DrawOrderTrack([0, 1.25], [[0, 1, 2], [2, 0, 1]])
    deform = DeformTrack("fore", "fore_mesh", [0, 1, 2], np.array(
        [np.zeros((4, 2)), [[0, 0], [1, 0.5], [0, -0.5], [0.2, 0.2]], np.zeros((4, 2))]))
    clip = bones.Clip("move", skel, tracks, duration=2.0, wrap="loop",
                      events=[(0.5, "step", {"kind": "event", "ints": [3]}),
                              (1.0, "thump", {"kind": "sound"})],
                      slot_tracks=slot_tracks, draw_order=order, deform_tracks=[deform])
    hold = bones.Clip("hold", skel, [bones.Track("hand", "angle", [0.2], [1.0])],
                      duration=0.5)
    ik = [IKConstraint("upper", "lower", target_bone="aim", method="two_bone", mix=0.75,
                       bend=1.0, name="arm_ik"),
          IKConstraint("hand", "hand", target_bone="aim", method="aim", name="look")]
    return bones.Asset(skel, clips={"move": clip, "hold": hold}, skins=[skin], slots=layer,
                       constraints=ik)


def test_a_built_asset_round_trips(tmp_path):
    a = _built_asset()
    out = tmp_path / "built_ske.json"
    notes = bones.save(a, out, format="dragonbones")
    assert len(notes) == 1 and "arm_a, arm_b, fist" in notes[0]
    b = _quiet_load(out, format="dragonbones")
    _same_motion(a, b)
    clip, other = a.clips["move"], b.clips["move"]
    assert [(e.time, e.name, e.value["kind"]) for e in other.events] == \
        [(0.5, "step", "event"), (1.0, "thump", "sound")]
    assert other.events[0].value["ints"] == [3]
    for t in np.linspace(0, 2, 41):
        sa, sb = clip.sample_slots(t, a.slots), other.sample_slots(t, b.slots)
        assert sa.attachments == sb.attachments, t
        np.testing.assert_allclose(sb.colors, sa.colors, atol=1e-9)
        assert list(sa.order) == list(sb.order)
        np.testing.assert_allclose(sb.deform[(1, "fore_mesh")], sa.deform[(1, "fore_mesh")],
                                   atol=1e-9)
    ik = {c.name: c for c in b.constraints}
    assert (ik["arm_ik"].root, ik["arm_ik"].tip, ik["arm_ik"].method, ik["arm_ik"].mix,
            ik["arm_ik"].bend) == ("upper", "lower", "two_bone", 0.75, 1.0)
    assert (ik["look"].root, ik["look"].method) == ("hand", "aim")
    assert [s.blend for s in b.slots.slots] == ["additive", "normal", "screen"]
    world = bones.fk(a.skeleton, a.skeleton.rest_pose())
    np.testing.assert_allclose(b.skins[0].deform(world), a.skins[0].deform(world), atol=1e-9)


def test_the_written_file_shows_in_dragonbones_what_bones_shows(tmp_path):
    """The built asset written and evaluated by DragonBones' rules (the test's evaluator,
    which reads the written JSON itself): bone world matrices equal bones' at and between
    frames, so DragonBones plays what bones plays."""
    a = _built_asset()
    out = tmp_path / "built_ske.json"
    bones.save(a, out, format="dragonbones")
    doc = json.loads(out.read_text())
    assert doc["version"] == "5.5"
    raw = Armature(doc["armature"][0])
    for name, clip in a.clips.items():
        for t in np.linspace(0.0, clip.duration, 29)[:-1]:
            world = bones.fk(a.skeleton, clip.sample(t))
            for j, m in enumerate(raw.world(raw.local(name, float(t)))):
                np.testing.assert_allclose(flip(m), world[j], atol=1e-6,
                                           err_msg=f"{name} t={t} bone {j}")


def test_curves_dragonbones_lacks_are_written_frame_by_frame(tmp_path):
    skel = bones.Skeleton(["root"], [-1])
    clip = bones.Clip("ease", skel, [bones.Track("root", "x", [0, 1], [0, 10], "expo_in")])
    out = tmp_path / "e_ske.json"
    notes = bones.save(bones.Asset(skel, clips={"ease": clip}), out, format="dragonbones")
    assert len(notes) == 1 and "every frame" in notes[0] and "'root'" in notes[0]
    frames = json.loads(out.read_text())["armature"][0]["animation"][0]["bone"][0][
        "translateFrame"]
    rate = json.loads(out.read_text())["frameRate"]
    assert len(frames) == rate + 1
    b = _quiet_load(out, format="dragonbones")
    t = np.arange(rate + 1) / rate
    np.testing.assert_allclose(b.clips["ease"].sample(t).translation[:, 0, 0],
                               clip.sample(t).translation[:, 0, 0], atol=1e-9)


def test_what_dragonbones_cannot_hold_is_noted(tmp_path):
    skel = bones.Skeleton(["root", "tip"], [-1, 0], rest_length=[2, 1],
                          min_angle=[-1, -np.inf], max_angle=[1, np.inf])
    clip = bones.Clip("c", skel, [bones.Track("tip", "length", [0, 1], [1, 2])],
                      wrap="pingpong")
    notes = bones.save(bones.Asset(skel, clips={"c": clip}), tmp_path / "n_ske.json",
                       format="dragonbones")
    text = " ".join(notes)
    assert "joint limits" in text and "lengths" in text and "ping-pong" in text
    with pytest.raises(ValueError, match="2D"):
        bones.save(bones.load(data_file("bvh", "test_mocapbank.bvh")),
                   tmp_path / "x_ske.json", format="dragonbones")


def test_skins_round_trip(tmp_path):
    """A second skin overriding one attachment and adding another: looked up per skin (with
    bones' fall back to the default skin) as before."""
    a = _built_asset()
    layer = a.slots
    alt = {(0, "arm_a"): RegionAttachment("arm_a", "img/alt", 1, 2, 0.5, 1, 1, 6, 6),
           (0, "arm_c"): RegionAttachment("arm_c", "", 0, 0, 0, 2, 2, 1, 1)}
    a.slots = SlotLayer(layer.slots, {**layer.skins, "alt": alt})
    out = tmp_path / "skins_ske.json"
    notes = bones.save(a, out, format="dragonbones")
    assert any("atlas" in n and "sizes" in n for n in notes)
    b = _quiet_load(out, format="dragonbones")
    assert list(b.slots.skins) == ["default", "alt"]
    for skin in ("default", "alt"):
        for name in ("arm_a", "arm_b", "arm_c"):
            got, want = b.slots.attachment(0, name, skin), a.slots.attachment(0, name, skin)
            assert (got is None) == (want is None), (skin, name)
            if want is not None:
                assert got.image == want.image
                assert (got.x, got.y, got.rotation) == pytest.approx(
                    (want.x, want.y, want.rotation), abs=1e-9)


@pytest.mark.parametrize("curve", [[0.25, 0, 0.75, 1] * 4,
                                   [0.25, 0, 0.75, 1, 0.1, 0, 0.2, 1, 0.9, 0, 0.95, 1,
                                    0.5, 0.5, 0.5, 0.5]])
def test_a_slot_colour_curve_is_written(tmp_path, curve):
    """A colour track keeps Bezier points per component: one curve shared by all is
    written as a curve, differing ones frame by frame; either way the colour follows."""

    doc = {"skeleton": {"spine": "4.2.11"}, "bones": [{"name": "root"}],
           "slots": [{"name": "s", "bone": "root"}],
           "animations": {"a": {"slots": {"s": {"rgba": [
               {"color": "ffffffff", "curve": curve}, {"time": 1, "color": "00000000"}]}}}}}
    (tmp_path / "c.json").write_text(json.dumps(doc))
    asset = bones.load(tmp_path / "c.json")
    bones.save(asset, tmp_path / "c_ske.json", format="dragonbones")
    back = bones.load(tmp_path / "c_ske.json")
    for t in (0.0, 0.3, 0.5, 0.8):
        want = asset.clips["a"].sample_slots(t, asset.slots).colors
        got = back.clips["a"].sample_slots(t, back.slots).colors
        np.testing.assert_allclose(got, want, atol=0.02)


def test_a_mesh_linked_across_skins_is_written_whole(tmp_path):
    """hero.json's 'red' skin links the default skin's head mesh: DragonBones shares only
    within one skin, so the red head is written with its own geometry."""
    from pathlib import Path

    asset = bones.load(Path(__file__).parent / "data" / "spine" / "hero.json")
    asset.clips.clear()
    bones.save(asset, tmp_path / "x_ske.json", format="dragonbones")
    back = bones.load(tmp_path / "x_ske.json")
    slot = next(i for i, s in enumerate(back.slots.slots) if s.name == "head")
    for skin in ("default", "red"):
        was = asset.slots.skins[skin][(slot, "head")]
        now = back.slots.skins[skin][(slot, "head")]
        assert isinstance(now, MeshAttachment) and now.path == was.path
        a, b = asset.skins[was.skin], back.skins[now.skin]
        np.testing.assert_allclose(b.uv, a.uv, atol=1e-6)
        assert np.array_equal(b.triangles, a.triangles)
