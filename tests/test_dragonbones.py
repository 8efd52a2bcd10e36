"""The DragonBones reader against the shared DragonBones Pro exports and an independent
evaluator of DragonBones' transform rules (tests/dragonbones_reference.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import bones
from dragonbones_reference import Armature, flip

from conftest import data_file

FILES = ["Dragon_ske.json", "bullet_01_ske.json", "dragon_boy_ske.json",
         "mecha_1002_101d_show_ske.json", "mecha_1004d_ske.json", "mecha_1406_ske.json",
         "progress_bar_ske.json", "you_xin_body_ske.json"]


def _load(name: str, **options):
    return bones.load(data_file("dragonbones", name), format="dragonbones", **options)


def _raw(name: str, armature: int = 0) -> Armature:
    doc = json.loads(data_file("dragonbones", name).read_text(encoding="utf-8"))
    return Armature(doc["armature"][armature])


@pytest.mark.parametrize("name", FILES)
def test_every_file_loads(name):
    asset = _load(name)
    raw = _raw(name)
    assert asset.format == "dragonbones"
    assert list(asset.skeleton.names) == [b["name"] for b in raw.bones]
    assert sorted(asset.clips) == sorted(a["name"] for a in raw.raw.get("animation", []))
    for clip in asset.clips.values():
        anim = raw.animation(clip.name)
        assert clip.duration == pytest.approx(anim.get("duration", 1) / raw.rate)
        assert clip.wrap == ("loop" if anim.get("playTimes", 1) == 0 else "clamp")


@pytest.mark.parametrize("name", FILES)
def test_setup_pose_world_matches_the_evaluator(name):
    asset = _load(name)
    raw = _raw(name)
    expected = raw.world(raw.local(None, 0.0))
    world = bones.fk(asset.skeleton, asset.skeleton.rest_pose())
    for j, m in enumerate(expected):
        np.testing.assert_allclose(flip(world[j]), m, atol=1e-6 * max(1.0, np.abs(m).max()),
                                   err_msg=f"{name} bone {raw.bones[j]['name']}")


CASES = [("Dragon_ske.json", a) for a in ("stand", "walk", "jump", "fall")] + \
    [("dragon_boy_ske.json", a) for a in ("stand", "walk")] + \
    [("mecha_1406_ske.json", a) for a in ("idle", "walk", "attack_01", "skill_01")] + \
    [("mecha_1004d_ske.json", a) for a in ("walk", "death", "skill_03")] + \
    [("you_xin_body_ske.json", a) for a in ("idle", "laugh")] + \
    [("progress_bar_ske.json", "idle"), ("bullet_01_ske.json", "idle")]


@pytest.mark.parametrize(("name", "animation"), CASES)
def test_sampled_world_matches_the_evaluator(name, animation):
    """Bone world matrices at times on, between and just before keys, against DragonBones'
    rules evaluated frame by frame from the JSON (no IK on either side)."""
    asset = _load(name)
    raw = _raw(name)
    clip = asset.clips[animation]
    rate = raw.rate
    frames = raw.animation(animation).get("duration", 1)
    times = np.unique(np.concatenate([np.linspace(0.0, frames / rate, 13),
                                      (np.arange(frames) + 0.37) / rate,
                                      np.arange(frames + 1) / rate]))
    world = bones.fk(asset.skeleton, clip.sample(times))
    for i, t in enumerate(times):
        expected = raw.world(raw.local(animation, float(t)))
        for j, m in enumerate(expected):
            np.testing.assert_allclose(
                flip(world[i, j]), m, atol=1e-6 * max(1.0, np.abs(m).max()),
                err_msg=f"{name} {animation} t={t:.4f} bone {raw.bones[j]['name']}")


def _mesh_displays(raw: Armature):
    slots = {s["name"]: s for s in raw.raw["slot"]}
    for s in raw.raw["skin"][0]["slot"]:
        for d in s["display"]:
            if d.get("type") == "mesh":
                yield slots[s["name"]], s["name"], d


@pytest.mark.parametrize("animation", [None, "idle", "laugh"])
def test_weighted_mesh_vertices_match_the_evaluator(animation):
    """you_xin_body's weighted meshes (up to 4 bones a vertex) through bones' skins and slot
    deforms against DragonBones' weighting of slotPose / bonePose, with its free-form keys."""
    from dragonbones_reference import mesh_vertices, sample, starts

    asset = _load("you_xin_body_ske.json")
    raw = _raw("you_xin_body_ske.json")
    layer = asset.slots
    times = [0.0] if animation is None else [0.0, 0.31, 0.77, 1.0]
    anim = raw.animation(animation) if animation else {}
    for t in times:
        pose = asset.skeleton.rest_pose() if animation is None else asset.clips[animation].sample(t)
        world = bones.fk(asset.skeleton, pose)
        state = None if animation is None else asset.clips[animation].sample_slots(t, layer)
        mats = raw.world(raw.local(animation, t))
        checked = 0
        for slot_raw, slot_name, d in _mesh_displays(raw):
            s = layer.slot_index(slot_name)
            att = layer.attachment(s, d["name"])
            skin = asset.skins[att.skin]
            offsets = None
            positions = skin.positions
            if state is not None and (s, d["name"]) in state.deform:
                positions = positions + state.deform[(s, d["name"])]
                ffd = next(f for f in anim["ffd"] if f["slot"] == slot_name
                           and f["name"] == d["name"])
                frames = ffd["frame"]
                n = len(d["vertices"])
                full = []
                for f in frames:
                    row = [0.0] * n
                    o = f.get("offset", 0)
                    for i, x in enumerate(f.get("vertices", [])):
                        row[o + i] = x
                    full.append(row)
                assert starts(frames)[-1] <= anim["duration"]
                span = anim["duration"] / raw.rate
                p = (t % span if anim.get("playTimes", 1) == 0 else min(t, span)) * raw.rate
                offsets = sample(frames, full, p, anim["duration"],
                                 anim.get("playTimes", 1) == 0)
            moved = bones.Skin(positions, skin.bone_ids, skin.weights, skin.inverse_bind)
            got = moved.deform(world) * [1.0, -1.0]
            expected = mesh_vertices(raw, slot_raw, d, mats, offsets)
            np.testing.assert_allclose(got, expected, atol=1e-6 * np.abs(expected).max(),
                                       err_msg=f"{slot_name} {d['name']} t={t}")
            checked += 1
        assert checked >= 7


def test_slots_displays_and_colours_of_mecha_1004d():
    """Slot setup (draw order, shown display, colour) and displayFrame / colorFrame keys."""
    asset = _load("mecha_1004d_ske.json")
    raw = _raw("mecha_1004d_ske.json")
    layer = asset.slots
    assert [s.name for s in layer.slots] == [s["name"] for s in raw.raw["slot"]]
    skin = {s["name"]: s["display"] for s in raw.raw["skin"][0]["slot"]}
    for slot, s_raw in zip(layer.slots, raw.raw["slot"], strict=True):
        assert slot.bone == raw.index[s_raw["parent"]]
        shown = s_raw.get("displayIndex", 0)
        displays = skin.get(s_raw["name"], [])
        if 0 <= shown < len(displays) and displays[shown].get("type", "image") == "image":
            assert slot.attachment == displays[shown]["name"]
    for anim in raw.raw["animation"]:
        clip = asset.clips[anim["name"]]
        for tl in anim.get("slot", []):
            s = layer.slot_index(tl["name"])
            if "displayFrame" in tl:
                frames = tl["displayFrame"]
                at = 0
                for f in frames:
                    state = clip.sample_slots(at / raw.rate + 1e-6, layer)
                    index = f.get("value", 0)
                    displays = skin[tl["name"]]
                    want = displays[index]["name"] if 0 <= index < len(displays) else None
                    if want is None or displays[index].get("type", "image") == "image":
                        assert state.attachments[s] == want, (anim["name"], tl["name"], at)
                    at += f.get("duration", 1)
            if "colorFrame" in tl:
                frames = tl["colorFrame"]
                at = 0
                for f in frames:
                    if at >= anim["duration"]:
                        break
                    state = clip.sample_slots(at / raw.rate, layer)
                    alpha = f.get("value", {}).get("aM", 100) / 100
                    assert state.colors[s, 3] == pytest.approx(alpha), (anim["name"], at)
                    at += f.get("duration", 1)


def test_dbbin_reads_as_its_json_twin():
    """mecha_1406_ske.dbbin is the binary export of mecha_1406_ske.json: the same skeleton,
    slots and clips (to float32, which the binary stores)."""
    js = _load("mecha_1406_ske.json")
    binary = bones.load(data_file("dragonbones", "mecha_1406_ske.dbbin"))
    assert binary.format == "dragonbones"
    assert binary.skeleton.names == js.skeleton.names
    np.testing.assert_array_equal(binary.skeleton.parents, js.skeleton.parents)
    np.testing.assert_array_equal(binary.skeleton.inherit, js.skeleton.inherit)
    for field in ("rest_translation", "rest_rotation", "rest_scale", "rest_shear"):
        np.testing.assert_allclose(getattr(binary.skeleton, field), getattr(js.skeleton, field))
    assert [s.name for s in binary.slots.slots] == [s.name for s in js.slots.slots]
    assert [c.label() for c in binary.constraints] == [c.label() for c in js.constraints]
    assert sorted(binary.clips) == sorted(js.clips)
    for name, clip in js.clips.items():
        other = binary.clips[name]
        assert other.duration == clip.duration and other.wrap == clip.wrap
        t = np.linspace(0.0, clip.duration, 41)
        a, b = clip.sample(t), other.sample(t)
        for field in ("translation", "rotation", "scale", "shear"):
            np.testing.assert_allclose(getattr(b, field), getattr(a, field), atol=2e-5,
                                       err_msg=f"{name} {field}")
