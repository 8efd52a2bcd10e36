"""The command line end to end on the built-in sample and on the tutorial's files."""

from __future__ import annotations

import json

import imageio_ffmpeg
from PIL import Image

from bones.cli import main
from render_support import headless

from conftest import data_file


def test_demo_prints_the_tree_and_renders_the_walk_to_gif_and_mp4(capsys, tmp_path):
    headless((64, 64))  # skips, saying why, where no OpenGL context opens
    assert main(["demo", "--output-dir", str(tmp_path), "--size", "96x80"]) == 0
    out = capsys.readouterr().out
    assert "LForearm" in out and "setup pose" in out
    gif, mp4 = tmp_path / "walk.gif", tmp_path / "walk.mp4"
    assert str(gif.resolve()) in out and str(mp4.resolve()) in out
    with Image.open(gif) as im:
        assert im.size == (96, 80) and im.n_frames > 1
    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    assert tuple(meta["size"]) == (96, 80) and sum(1 for _ in reader) > 1


def test_pose_json_of_the_star_has_five_arms_of_length_100(capsys):
    assert main(["pose", str(data_file("gpwiki", "starSkel.txt")), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["dim"] == 2 and doc["clip"] is None and doc["time"] is None
    arms = [b for b in doc["bones"] if b["parent"] == "Root"]
    assert len(arms) == 5
    for b in arms:
        dx = b["tail"][0] - b["head"][0]
        dy = b["tail"][1] - b["head"][1]
        assert abs((dx * dx + dy * dy) ** 0.5 - 100.0) < 1e-9
