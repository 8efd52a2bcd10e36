"""The DragonBones reader against the shared DragonBones Pro exports and an independent
evaluator of DragonBones' transform rules (tests/dragonbones_reference.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import data_file
from dragonbones_reference import Armature, flip

import bones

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
