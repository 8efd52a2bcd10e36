"""``bones render`` and ``bones info`` on DragonBones files with slots: the textured mecha
against a golden image, its slots' colours checked in the picture against the atlas page's
own pixels, a missing atlas PNG drawn untextured with the reader's warning, and the slots,
skins and attachments listed."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from PIL import Image

import bones
from bones.cli import main
from bones.cli.info import describe
from render_support import assert_golden, headless

from conftest import data_file


def render(tmp_path, path, *args):
    headless()                               # skips, saying why, where no context opens
    out = tmp_path / "out.png"
    assert main(["render", str(path), *args, "-o", str(out)]) == 0
    return np.asarray(Image.open(out).convert("RGBA"))


def test_textured_mecha_walk_golden(tmp_path):
    img = render(tmp_path, data_file("dragonbones", "mecha_1406_ske.json"), "--clip", "walk",
                 "--time", "0.4", "--no-bones")
    assert_golden(img, "dragonbones_mecha_1406_walk")
    # the automatic camera frames the images, not only the bones: the border is background
    border = np.concatenate([img[0], img[-1], img[:, 0], img[:, -1]])
    assert np.abs(border[:, :3].astype(int)).max() < 8


def test_hand_written_spine_file_golden(tmp_path):
    """A Spine 4.2 file written by hand (tests/data/spine/hero.json with its .atlas and page):
    its regions and weighted mesh drawn textured mid-walk, against a golden image."""
    from pathlib import Path
    hero = Path(__file__).parent / "data" / "spine" / "hero.json"
    img = render(tmp_path, hero, "--clip", "walk", "--time", "0.3", "--no-bones",
                 "--size", "320x320")
    assert_golden(img, "spine_hero_walk")
    assert (img[..., :3].max(-1) > 24).mean() > 0.05     # the figure covers the picture


def test_slot_pixels_come_from_the_atlas_page(tmp_path):
    """Colours in the picture are the page's: the drawn pixels' palette lies within the
    page's opaque texels' colours (up to filtering), and both are far from untextured
    white."""
    path = data_file("dragonbones", "mecha_1406_ske.json")
    img = render(tmp_path, path, "--time", "0", "--no-bones", "--size", "300x300")
    page = np.asarray(Image.open(data_file("dragonbones", "mecha_1406_tex.png"))
                      .convert("RGBA"))
    drawn = img[..., :3][img[..., :3].max(-1) > 24].astype(float)
    texels = page[..., :3][page[..., 3] > 250].astype(float)
    assert len(drawn) > 5000
    np.testing.assert_allclose(drawn.mean(0), texels.mean(0), atol=25)
    assert (drawn.min(-1) > 240).mean() < 0.02         # hardly any white


def test_atlas_png_missing_at_render_time_draws_untextured_with_a_warning(tmp_path,
                                                                          capsys):
    for name in ("mecha_1406_ske.json", "mecha_1406_tex.json", "mecha_1406_tex.png"):
        shutil.copy(data_file("dragonbones", name), tmp_path / name)
    headless()
    asset = bones.load(tmp_path / "mecha_1406_ske.json")
    (tmp_path / "mecha_1406_tex.png").unlink()
    from bones.render.frames import export_animation
    from bones.render.scene import View

    out = tmp_path / "out.png"
    with pytest.warns(UserWarning, match="drawn untextured"):
        export_animation(asset, out, time=0.0, view=View(bones=False))
    img = np.asarray(Image.open(out).convert("RGB"))
    ink = img.max(-1) > 24
    assert ink.sum() > 5000
    assert (img[ink].min(-1) > 240).mean() > 0.9     # white quads: the slots' colours only


def test_missing_atlas_png_renders_untextured_with_the_readers_warning(tmp_path):
    for name in ("mecha_1406_ske.json", "mecha_1406_tex.json"):
        shutil.copy(data_file("dragonbones", name), tmp_path / name)
    with pytest.warns(bones.FormatWarning, match="untextured"):
        asset = bones.load(tmp_path / "mecha_1406_ske.json")
    assert any("mecha_1406_tex.png" in w and "untextured" in w for w in asset.warnings)
    (tmp_path / "out").mkdir()
    img = render(tmp_path / "out", tmp_path / "mecha_1406_ske.json", "--time", "0",
                 "--no-bones")[..., :3]
    ink = img.max(-1) > 24
    assert ink.sum() > 5000
    assert (img[ink].min(-1) > 240).mean() > 0.9


def test_info_lists_slots_skins_attachments_and_constraints():
    asset = bones.load(data_file("dragonbones", "mecha_1406_ske.json"))
    text = describe(asset)
    assert "slots: 13 (in setup draw order)" in text
    assert "slot skins: default" in text
    assert "atlas: 1 pages, 13 regions" in text
    assert "IK constraints: 4" in text
    for slot in asset.slots.slots:
        assert f": {slot.name} on {asset.skeleton.names[slot.bone]}" in text
    regions = [line for line in text.splitlines() if ": region '" in line]
    assert len(regions) == 13


@pytest.mark.parametrize("name", ["Dragon_ske.json", "you_xin_body_ske.json"])
def test_other_dragonbones_files_render_textured(tmp_path, name):
    img = render(tmp_path, data_file("dragonbones", name), "--time", "0.1", "--no-bones",
                 "--size", "200x200")
    ink = img[..., :3].max(-1) > 24
    assert ink.sum() > 2000
    assert (img[..., :3][ink].min(-1) > 240).mean() < 0.5     # textured, not all white
