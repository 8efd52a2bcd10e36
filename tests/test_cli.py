"""The command line: info, dump, pose --json, demo, --help, and errors in one line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from bones.cli import main
from bones.io.tutorial import text as tutorial

from conftest import REPO, data_file


@pytest.mark.parametrize("command", ["info", "dump", "pose", "demo"])
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    assert f"usage: bones {command}" in capsys.readouterr().out


def test_info_lists_the_tree_and_warnings(capsys):
    path = data_file("gpwiki", "human18Skel.txt")
    assert main(["info", str(path)]) == 0
    captured = capsys.readouterr()
    out = captured.out
    assert "bones: 18 (roots: Root; 5 levels)" in out
    assert "      LFoot (id 6, length 30)" in out
    assert "warnings: 7" in out and "human18Skel.txt:2: bone 'Neck'" in out
    # each warning also goes to stderr as it is found, one line each
    err = captured.err.splitlines()
    assert len(err) == 7 and all(line.startswith("bones: warning: ") for line in err)
    assert err[0].startswith(f"bones: warning: {path}:2: bone 'Neck'")


def test_dump_prints_the_tutorial_format(capsys):
    path = data_file("gpwiki", "snakeSkel.txt")
    assert main(["dump", str(path)]) == 0
    assert capsys.readouterr().out == path.read_text()


def test_pose_json_layout_and_values(capsys):
    path = data_file("gpwiki", "humanSkel.txt")
    assert main(["pose", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    skel = tutorial.read_skeleton(path).skeleton
    assert set(doc) == {"dim", "clip", "time", "bones"} and doc["dim"] == 2
    assert [b["name"] for b in doc["bones"]] == list(skel.names)
    assert doc["bones"][0]["parent"] is None and doc["bones"][1]["parent"] == "Root"
    # The head: 30 units straight up (angle 1.5708).
    np.testing.assert_allclose(doc["bones"][1]["tail"], [30 * np.cos(1.5708),
                                                         30 * np.sin(1.5708)])


def test_pose_of_a_clip_in_a_file_without_clips_is_a_clear_error(capsys):
    path = data_file("gpwiki", "starSkel.txt")
    assert main(["pose", str(path), "--time", "1", "--json"]) == 2
    assert "has no clips" in capsys.readouterr().err


def test_missing_file_is_one_line_exit_2(capsys, tmp_path):
    assert main(["info", str(tmp_path / "nope.txt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bones: error:") and "nope.txt" in err and err.count("\n") == 1


def test_unknown_format_is_a_clear_error(capsys, tmp_path):
    path = tmp_path / "thing.xyz"
    path.write_bytes(b"\x00\x01binary")
    assert main(["info", str(path)]) == 2
    assert "unknown file format" in capsys.readouterr().err


def test_the_console_script_runs_as_a_module():
    done = subprocess.run([sys.executable, "-m", "bones", "demo"], capture_output=True,
                          text=True, cwd=REPO, env={"PYTHONPATH": str(REPO / "src")},
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert "LShin" in done.stdout
