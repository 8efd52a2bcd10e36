"""Slots, attachments and skins as data: construction, look-up with the default skin's
fallback, and bad input (ValueError naming the slot, attachment or key).

`character()` builds the small 2D character the other slot tests use."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.anim import DeformTrack, DrawOrderTrack, SlotState, SlotTrack
from bones.skeleton.skeleton import Skeleton
from bones.skin import (
    Atlas,
    AtlasPage,
    AtlasRegion,
    BoundingBoxAttachment,
    ClippingAttachment,
    MeshAttachment,
    PathAttachment,
    PointAttachment,
    RegionAttachment,
    Skin,
    Slot,
    SlotLayer,
)


def character() -> tuple[Skeleton, SlotLayer, list[Skin], Atlas]:
    """root at the origin; arm from (10, 0) turned 0.3 rad, length 20; hand at the arm's tip
    turned -0.5 rad. Slots in setup draw order: body (root), arm (arm), sleeve (a mesh over
    arm and hand), hand (additive), gun (a point). Skins: default, and "armored" whose
    body shows the atlas image "armor"."""
    skeleton = Skeleton(["root", "arm", "hand"], [-1, 0, 1], dim=2,
                        rest_translation=[[0, 0], [10, 0], [0, 0]],
                        rest_rotation=[0, 0.3, -0.5], rest_length=[0, 20, 5])
    page = AtlasPage("char.png", "char.png", 128, 64)
    other = AtlasPage("extra.png", "extra.png", 32, 32)
    regions = [AtlasRegion("body", page, 0, 0, 32, 16),
               AtlasRegion("arm", page, 40, 0, 8, 24, 90, offset_x=2, offset_y=1,
                           original_width=28, original_height=10),
               AtlasRegion("hand", page, 60, 10, 16, 12, 270),
               AtlasRegion("sleeve", page, 80, 0, 40, 20),
               AtlasRegion("armor", other, 0, 0, 20, 20)]
    atlas = Atlas([page, other], regions)
    world = bones.fk(skeleton, skeleton.rest_pose())
    # a quad over the arm, bound at the rest pose: left half on the arm, right on the hand
    local = np.array([[0.0, -3.0], [25.0, -3.0], [25.0, 3.0], [0.0, 3.0]])
    bind = local @ world[1, :2, :2].T + world[1, :2, 2]
    sleeve = Skin.from_rest(skeleton, bind, [[1, 2], [2, 1], [2, 1], [1, 2]],
                            [[0.75, 0.25], [0.6, 0.4], [0.6, 0.4], [0.75, 0.25]],
                            triangles=[[0, 1, 2], [2, 3, 0]],
                            uv=[[0, 1], [1, 1], [1, 0], [0, 0]], name="sleeve")
    slots = [Slot("body", 0, attachment="body"),
             Slot("arm", 1, color=(1.0, 0.5, 0.25, 0.8), attachment="arm"),
             Slot("sleeve", 1, dark=(0.1, 0.2, 0.3), attachment="sleeve"),
             Slot("hand", 2, blend="additive", attachment="hand"),
             Slot("gun", 2, attachment="muzzle")]
    default = {
        (0, "body"): RegionAttachment("body", width=32, height=16),
        (1, "arm"): RegionAttachment("arm", x=10, y=1, rotation=0.1, scale_x=1.0,
                                     scale_y=1.5, width=28, height=10,
                                     color=(0.5, 1.0, 1.0, 1.0)),
        (1, "arm_alt"): RegionAttachment("arm_alt", path="body", width=8, height=4),
        (2, "sleeve"): MeshAttachment("sleeve", skin=0, hull=4),
        (3, "hand"): RegionAttachment("hand", width=12, height=16),
        (4, "muzzle"): PointAttachment("muzzle", x=5, y=0, rotation=0.2),
    }
    armored = {(0, "body"): RegionAttachment("body", path="armor", width=20, height=20)}
    layer = SlotLayer(slots, {"default": default, "armored": armored})
    layer.check(skeleton.n_bones, [sleeve])
    return skeleton, layer, [sleeve], atlas


def test_layer_keeps_slots_and_skins_default_first():
    _, layer, _, _ = character()
    assert [s.name for s in layer.slots] == ["body", "arm", "sleeve", "hand", "gun"]
    assert list(layer.skins) == ["default", "armored"]
    again = SlotLayer([Slot("a", 0)], {"armored": {}, "gold": {}})
    assert list(again.skins) == ["default", "armored", "gold"]
    assert again.skins["default"] == {}


def test_attachment_falls_back_to_the_default_skin():
    _, layer, _, _ = character()
    assert layer.attachment("body", "body").path == ""
    assert layer.attachment("body", "body", "armored").path == "armor"
    # the armored skin has no arm: the default skin's
    assert layer.attachment(1, "arm", "armored") is layer.skins["default"][(1, "arm")]
    assert layer.attachment(1, "nothing") is None
    assert layer.attachment(1, None) is None
    assert layer.skin_of(0, "body", "armored") == "armored"
    assert layer.skin_of(1, "arm", "armored") == "default"
    with pytest.raises(ValueError, match="no skin named 'gold'"):
        layer.attachment(0, "body", "gold")


def test_setup_state_reads_the_slots():
    _, layer, _, _ = character()
    state = SlotState.setup(layer)
    assert state.attachments == ["body", "arm", "sleeve", "hand", "muzzle"]
    np.testing.assert_array_equal(state.colors[1], [1.0, 0.5, 0.25, 0.8])
    np.testing.assert_array_equal(state.dark[2], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(state.dark[0], [0, 0, 0])
    np.testing.assert_array_equal(state.order, np.arange(5))


@pytest.mark.parametrize("kwargs, message", [
    ({"blend": "overlay"}, "slot 's': unknown blend mode 'overlay'"),
    ({"color": (1, 1, 1)}, "slot 's': a colour is 4 numbers"),
    ({"color": (1, 1, 1, 1.5)}, r"slot 's': colour \[1.0, 1.0, 1.0, 1.5\] must lie in 0..1"),
    ({"color": (1, -0.1, 1, 1)}, "must lie in 0..1"),
    ({"color": (1, float("nan"), 1, 1)}, "must lie in 0..1"),
    ({"dark": (1, 1, 1, 1)}, "slot 's' dark: a colour is 3 numbers"),
    ({"bone": -1}, "slot 's': bone must be a bone id"),
    ({"bone": 1.5}, "slot 's': bone must be a bone id"),
])
def test_bad_slots(kwargs, message):
    args = {"name": "s", "bone": 0, **kwargs}
    with pytest.raises(ValueError, match=message):
        Slot(**args)


@pytest.mark.parametrize("make, message", [
    (lambda: RegionAttachment("r", color=(2, 0, 0, 1)), "region attachment 'r': colour"),
    (lambda: RegionAttachment("r", width=-1), "region attachment 'r': width and height"),
    (lambda: RegionAttachment("r", x=float("inf")), "region attachment 'r': x must be finite"),
    (lambda: MeshAttachment("m", skin=-1), "mesh attachment 'm': skin must be an index"),
    (lambda: MeshAttachment("m", edges=[[0, 1, 2]]), "mesh attachment 'm': edges"),
    (lambda: BoundingBoxAttachment("b"), "bounding box attachment 'b': give vertices"),
    (lambda: BoundingBoxAttachment("b", [[0, 0, 0]]), r"vertices must have shape \(V, 2\)"),
    (lambda: BoundingBoxAttachment("b", [[0, 0]], skin=1), "exactly one"),
    (lambda: ClippingAttachment("c", end_slot=-2, vertices=[[0, 0]]), "end_slot"),
    (lambda: PathAttachment("p", [[0, 0]], lengths=[-1]), "lengths must be finite"),
    (lambda: PointAttachment("p", rotation="a"), "rotation must be a number"),
])
def test_bad_attachments(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_bad_layers():
    region = RegionAttachment("r", width=1, height=1)
    with pytest.raises(ValueError, match="slot 1: a second slot named 'a'"):
        SlotLayer([Slot("a", 0), Slot("a", 0)])
    with pytest.raises(ValueError, match="attachment 'r': slot 3 out of range"):
        SlotLayer([Slot("a", 0)], {"default": {(3, "r"): region}})
    with pytest.raises(ValueError, match="slot 'a': key 'q' holds attachment 'r'"):
        SlotLayer([Slot("a", 0)], {"default": {(0, "q"): region}})
    with pytest.raises(ValueError, match="slot 'a': setup attachment 'x' is in no skin"):
        SlotLayer([Slot("a", 0, attachment="x")], {"default": {(0, "r"): region}})
    with pytest.raises(ValueError, match="not an attachment"):
        SlotLayer([Slot("a", 0)], {"default": {(0, "r"): "r"}})
    # an attachment of another skin is enough for the setup attachment
    SlotLayer([Slot("a", 0, attachment="r")], {"x": {(0, "r"): region}})


def test_check_against_an_asset():
    skeleton, layer, skins, _ = character()
    with pytest.raises(ValueError, match="slot 'hand': bone 2 out of range \\(2 bones\\)"):
        layer.check(2, skins)
    with pytest.raises(ValueError, match="attachment 'sleeve': mesh skin 0 out of range"):
        layer.check(skeleton.n_bones, [])
    flat = skins[0].replace(triangles=None)
    with pytest.raises(ValueError, match="needs triangles and uv"):
        layer.check(skeleton.n_bones, [flat])


def test_bad_slot_tracks():
    with pytest.raises(ValueError, match="slot 'arm' channel 'hue': unknown slot channel"):
        SlotTrack("arm", "hue", [0], [[1, 1, 1, 1]])
    with pytest.raises(ValueError, match="slot 'arm' channel 'rgba' key 1: colour "
                       r"\[1.0, 2.0, 1.0, 1.0\] must lie in 0..1"):
        SlotTrack("arm", "rgba", [0, 1], [[1, 1, 1, 1], [1, 2, 1, 1]])
    with pytest.raises(ValueError, match=r"values must have shape \(2, 3\)"):
        SlotTrack("arm", "rgb", [0, 1], [[1, 1, 1, 1], [1, 1, 1, 1]])
    with pytest.raises(ValueError, match=r"slot 'arm' channel 'alpha' key 1: time 0\.5 s comes "
                       r"before key 0's time 1\.0 s"):
        SlotTrack("arm", "alpha", [1.0, 0.5], [1, 0])
    with pytest.raises(ValueError, match="duplicates"):
        SlotTrack("arm", "alpha", [1.0, 1.0], [1, 0])
    with pytest.raises(ValueError, match=r"3 interpolation name\(s\) for 1 segment"):
        SlotTrack("arm", "alpha", [0, 1], [1, 0], ["linear", "step", "step"])
    with pytest.raises(ValueError, match=r"bezier must have shape \(2, 4\)"):
        SlotTrack("arm", "alpha", [0, 1, 2], [1, 0, 1], "bezier", bezier=np.zeros((3, 4)))
    with pytest.raises(ValueError, match=r"per component, \(1, 4, 4\)"):
        SlotTrack("arm", "rgba", [0, 1], [[1] * 4, [0] * 4], "bezier",
                  bezier=np.zeros((1, 3, 4)))
    with pytest.raises(ValueError, match="key 0: a bezier segment needs control points"):
        SlotTrack("arm", "alpha", [0, 1], [1, 0], "bezier")
    with pytest.raises(ValueError, match="curve 'smooth' is for bone tracks"):
        SlotTrack("arm", "alpha", [0, 1], [1, 0], "smooth")
    with pytest.raises(ValueError, match="channel 'attachment': 1 attachment names for 2 keys"):
        SlotTrack("arm", "attachment", [0, 1], ["a"])
    with pytest.raises(ValueError, match="channel 'attachment' key 1: an attachment name"):
        SlotTrack("arm", "attachment", [0, 1], ["a", 3])


def test_bad_draw_orders_and_deforms():
    with pytest.raises(ValueError, match=r"draw order key 1: \[0, 0, 2\] is not a permutation"):
        DrawOrderTrack([0, 1], [[0, 1, 2], [0, 0, 2]])
    with pytest.raises(ValueError, match=r"orders must have shape \(2, S\)"):
        DrawOrderTrack([0, 1], [[0, 1, 2]])
    with pytest.raises(ValueError, match=r"draw order key 1: time 0\.0 s duplicates"):
        DrawOrderTrack([0, 0], [[0, 1], [1, 0]])
    with pytest.raises(ValueError, match=r"deform of slot 2 attachment 'sleeve': offsets must "
                       r"have shape \(2, V, 2\)"):
        DeformTrack(2, "sleeve", [0, 1], np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match="deform of slot 2 attachment 'sleeve' key 1: offset "
                       "of vertex 3 is not finite"):
        DeformTrack(2, "sleeve", [0, 1], np.r_[np.zeros((1, 4, 2)),
                                                [[[0, 0]] * 3 + [[np.nan, 0]]]])


def test_clips_check_their_slot_tracks_against_the_layer():
    skeleton, layer, skins, _ = character()

    def clip(**kwargs):
        return bones.Clip("c", skeleton, [], **kwargs)

    with pytest.raises(ValueError, match="clip 'c' slot 'arm' channel 'attachment' key 1: "
                       "attachment 'sword' is in no skin"):
        clip(slot_tracks=[SlotTrack("arm", "attachment", [0, 1], ["arm", "sword"])]
             ).sample_slots(0, layer)
    with pytest.raises(ValueError, match="slot track 0: no slot named 'leg'"):
        clip(slot_tracks=[SlotTrack("leg", "alpha", [0], [1])]).sample_slots(0, layer)
    with pytest.raises(ValueError, match="slot track 0: slot 9 out of range"):
        clip(slot_tracks=[SlotTrack(9, "alpha", [0], [1])]).sample_slots(0, layer)
    with pytest.raises(ValueError, match="slot 'arm' channel 'alpha': keys the same colour "
                       "component as its 'rgba' track"):
        clip(slot_tracks=[SlotTrack(1, "rgba", [0], [[1] * 4]),
                          SlotTrack("arm", "alpha", [0], [1])]).sample_slots(0, layer)
    with pytest.raises(ValueError, match="draw order keys place 3 slots, the layer has 5"):
        clip(draw_order=DrawOrderTrack([0], [[0, 1, 2]])).sample_slots(0, layer)
    with pytest.raises(ValueError, match="deform of slot 'arm' attachment 'arm' skin "
                       "'default': the skin has no mesh attachment of that name"):
        clip(deform_tracks=[DeformTrack(1, "arm", [0], np.zeros((1, 4, 2)))]
             ).sample_slots(0, layer)
    wrong = clip(deform_tracks=[DeformTrack("sleeve", "sleeve", [0], np.zeros((1, 5, 2)))])
    with pytest.raises(ValueError, match="clip 'c' deform of slot 'sleeve' attachment 'sleeve' "
                       "skin 'default': offsets of 5 vertices for a mesh of 4"):
        layer.check(skeleton.n_bones, skins, [wrong])
    with pytest.raises(TypeError, match="slot track 0 is a str"):
        clip(slot_tracks=["alpha"])


def test_clip_duration_and_counts_include_slot_tracks():
    skeleton, _, _, _ = character()
    c = bones.Clip("c", skeleton, [bones.Track("arm", "angle", [0, 1], [0, 1])],
                   slot_tracks=[SlotTrack(1, "alpha", [0, 2.5], [1, 0])],
                   draw_order=DrawOrderTrack([0, 3], [[0, 1, 2, 3, 4], [4, 3, 2, 1, 0]]),
                   deform_tracks=[DeformTrack(2, "sleeve", [0.5], np.zeros((1, 4, 2)))])
    assert c.duration == 3.0
    assert c.key_count == 2 + 2 + 2 + 1
    assert c.with_slots().duration == 3.0
    assert bones.Clip("c", skeleton, [], slot_tracks=[SlotTrack(1, "alpha", [0, 2.5], [1, 0])]
                      ).duration == 2.5
    with pytest.raises(ValueError, match=r"duration 1\.0 s must be finite and at least the "
                       r"last key time 2\.5 s"):
        bones.Clip("c", skeleton, [], duration=1.0,
                   slot_tracks=[SlotTrack(1, "alpha", [0, 2.5], [1, 0])])
