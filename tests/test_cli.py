"""The command line: info, dump, pose --json, demo, --help, and errors in one line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from bones.cli import main
from bones.io.tutorial import text as tutorial
from bones.samples import SMALL_BVH

from conftest import REPO, data_file


@pytest.mark.parametrize("command", ["info", "dump", "pose", "skin", "convert", "render",
                                     "demo"])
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


# ------------------------------------------------------------------- argparse, one line each

@pytest.mark.parametrize("argv,expected", [
    (["pose"], "bones pose: error: the following arguments are required: file "
               "(see bones pose --help)"),
    (["pose", "x.txt", "--time", "soon"], "bones pose: error: argument --time: invalid "
                                          "finite number value: 'soon'"),
    (["pose", "x.txt", "--time", "inf"], "bones pose: error: argument --time: invalid "
                                         "finite number value: 'inf'"),
    (["info", "x.txt", "--colour"], "bones: error: unrecognized arguments: --colour"),
    (["infoo", "x.txt"], "bones: error: argument COMMAND: invalid choice: 'infoo'"),
    ([], "bones: error: the following arguments are required: COMMAND"),
    (["render", "x.txt", "--method", "slerp", "-o", "x.png"],
     "bones render: error: argument --method: invalid choice: 'slerp'"),
])
def test_a_command_line_argparse_cannot_read_is_one_line_and_exit_2(argv, expected, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert captured.err.startswith(expected), captured.err
    assert "usage:" not in captured.err


def test_the_skinning_methods_of_the_options_are_the_skins(capsys):
    from bones.cli.common import SKINNING_METHODS
    from bones.skin.skin import METHODS

    assert SKINNING_METHODS == METHODS


@pytest.mark.parametrize("time", ["-1", "-0.25", "-2.5e-1", "-1E0"])
def test_a_negative_time_is_a_value_not_an_option(time, capsys, tmp_path):
    path = tmp_path / "walk.bvh"
    path.write_text(SMALL_BVH)
    assert main(["pose", str(path), "--time", time, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["time"] == float(time) and doc["clip"] is not None
    import bones

    asset = bones.load(path)
    expected = bones.heads(bones.fk(asset.skeleton, asset.clips[doc["clip"]].sample(
        float(time))))
    np.testing.assert_allclose([b["head"] for b in doc["bones"]], expected, atol=1e-12)


def test_pose_json_refuses_positions_that_are_not_finite(capsys, monkeypatch):
    import bones
    import bones.cli.pose as pose_cli

    builder = bones.SkeletonBuilder(2)
    builder.add_child(None, 0, 0, 0, 1e308, name="Long")
    builder.add_child("Long", 1e308, 0, 0, 1.0, name="Beyond")   # 2e308: infinity
    asset = bones.Asset(builder.build(), source="huge.txt")
    monkeypatch.setattr(pose_cli, "open_asset", lambda args: asset)
    assert main(["pose", "huge.txt", "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert captured.err.startswith("bones: error: huge.txt: bone 'Beyond' has no finite "
                                   "world position in the setup pose")


def test_allow_path_goes_to_the_reader_only_when_given(monkeypatch, capsys, tmp_path):
    import bones.io.registry as registry

    seen = []
    real_load = registry.load

    def load(path, **options):
        seen.append(options)
        return real_load(path, strict=options["strict"])

    monkeypatch.setattr(registry, "load", load)
    snake = str(data_file("gpwiki", "snakeSkel.txt"))
    assert main(["info", snake]) == 0
    assert main(["pose", snake, "--json", "--allow-path", str(tmp_path), "--allow-path",
                 "/srv/textures"]) == 0
    assert seen == [{"strict": False},
                    {"strict": False, "allow_paths": [str(tmp_path), "/srv/textures"]}]
    capsys.readouterr()


def test_allow_path_on_a_format_that_reads_no_other_files_is_harmless(capsys, tmp_path):
    snake = data_file("gpwiki", "snakeSkel.txt")
    assert main(["dump", str(snake), "--allow-path", str(tmp_path)]) == 0
    assert capsys.readouterr().out == snake.read_text()
