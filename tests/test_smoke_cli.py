"""The command line end to end on the built-in sample and on the tutorial's files."""

from __future__ import annotations

import json

from bones.cli import main

from conftest import data_file


def test_demo_prints_the_built_in_tree_and_pose(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "LForearm" in out and "setup pose" in out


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
