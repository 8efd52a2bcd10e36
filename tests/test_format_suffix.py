"""Saving picks the format by the longest suffix that ends the file name: ``hero_ske.json`` is
DragonBones, any other ``.json`` bones' native format, and Spine JSON is named explicitly."""

from __future__ import annotations

import json
import warnings

import pytest

import bones
from bones.cli.app import main
from bones.io.registry import format_for_suffix

from conftest import data_file


def _snake() -> bones.Asset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bones.load(data_file("gpwiki", "snakeSkel.txt"))


def _written_as(path) -> str:
    """What the JSON at `path` is, from its own keys (not through bones' sniffers)."""
    doc = json.loads(path.read_text())
    if isinstance(doc.get("armature"), list):
        return "dragonbones"
    if isinstance(doc.get("skeleton"), dict) and "spine" in doc["skeleton"]:
        return "spine"
    return "native" if doc.get("format") == "bones" else "other"


@pytest.mark.parametrize(("name", "expected"), [
    ("hero_ske.json", "dragonbones"), ("HERO_SKE.JSON", "dragonbones"),
    ("dir.v2/hero_ske.json", "dragonbones"), ("hero.json", "native"),
    ("hero_ske.json.json", "native"), ("ske.json", "native"), ("hero_ske.dbbin", "dragonbones"),
    ("hero.glb", "gltf"), ("hero.txt", "tutorial"), ("hero", None), (".json", None)])
def test_the_longest_matching_suffix_names_the_format(name, expected):
    fmt = format_for_suffix(name)
    assert (fmt.name if fmt else None) == expected


def test_save_to_a_ske_json_name_writes_dragonbones(tmp_path):
    snake = _snake()
    bones.save(snake, tmp_path / "snake_ske.json")
    bones.save(snake, tmp_path / "snake.json")
    assert _written_as(tmp_path / "snake_ske.json") == "dragonbones"
    assert _written_as(tmp_path / "snake.json") == "native"
    back = bones.load(tmp_path / "snake_ske.json")
    assert back.format == "dragonbones" and back.skeleton.names == snake.skeleton.names


def test_convert_to_a_ske_json_name_writes_dragonbones(tmp_path, capsys):
    native = tmp_path / "snake.json"
    bones.save(_snake(), native)
    out = tmp_path / "snake_ske.json"
    assert main(["convert", str(native), str(out)]) == 0
    assert "(dragonbones)" in capsys.readouterr().out
    assert _written_as(out) == "dragonbones"
    assert main(["convert", str(out), str(tmp_path / "again.json")]) == 0
    assert _written_as(tmp_path / "again.json") == "native"


def test_spine_is_written_when_named_and_the_help_says_how(tmp_path, capsys):
    out = tmp_path / "snake_spine.json"
    assert main(["convert", str(data_file("gpwiki", "snakeSkel.txt")), str(out),
                 "--to", "spine"]) == 0
    assert _written_as(out) == "spine"
    with pytest.raises(SystemExit):
        main(["convert", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--to spine" in text and "_ske.json" in text
