"""`bones batch` without a cluster: finding inputs, bad command lines and bad input (one
line, exit status 2, before any cluster starts), the per-file time limit, and that nothing of
Dask, pandas or pyarrow loads with `import bones` or the batch command's module."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

import bones.batch
from bones.batch.inputs import discover
from bones.batch.sample_library import write_library
from bones.batch.task import TimeLimitError, limited_time
from bones.cli.app import main

from conftest import REPO


@pytest.fixture
def small_library(tmp_path):
    files = write_library(tmp_path / "lib", 6, 0, per_folder=3)
    return tmp_path / "lib", files["good"]


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_discover_folders_globs_and_manifests(tmp_path, small_library):
    root, files = small_library
    (root / "notes.md").write_text("not motion")
    (root / "part000" / ".hidden.bvh").write_text("")
    found = discover([root])
    assert [str(i.rel) for i in found] == sorted(str(p.relative_to(root)) for p in files)
    assert [i.rel.name for i in discover([str(root / "part001" / "*.bvh")])] == \
        sorted(p.name for p in files[3:])
    listing = tmp_path / "list.txt"
    listing.write_text(f"# two files and a folder\n\nlib/{files[0].relative_to(root)}\n"
                       f"{files[4]}\nlib/part001\n")
    assert {i.path.resolve() for i in discover([f"@{listing}"])} == \
        {files[0].resolve(), *(p.resolve() for p in files[3:])}
    assert [i.path for i in discover([root], exclude=root / "part000")] == \
        [i.path for i in discover([root / "part001"])]
    assert discover([root, files[0]]) == found            # each file once
    with pytest.raises(FileNotFoundError):
        discover([root / "missing"])
    with pytest.raises(FileNotFoundError):
        discover([str(root / "*.glb")])


def test_missing_input_is_one_line(tmp_path, capsys):
    assert main(["batch", "info", str(tmp_path / "nothing.bvh"), "--no-progress"]) == 2
    line = one_error_line(capsys)
    assert line.startswith("bones: error:") and "nothing.bvh" in line


def test_output_that_is_a_file_is_one_line(tmp_path, small_library, capsys):
    root, _ = small_library
    target = tmp_path / "out.txt"
    target.write_text("keep me")
    assert main(["batch", "convert", str(root), "--to", "json", "-o", str(target)]) == 2
    assert "is a file" in one_error_line(capsys)
    assert target.read_text() == "keep me"


def test_unreachable_scheduler_is_one_line_after_a_short_timeout(small_library, capsys):
    root, _ = small_library
    start = time.monotonic()
    assert main(["batch", "info", str(root), "--scheduler", "tcp://127.0.0.1:9",
                 "--connect-timeout", "1", "--no-progress"]) == 2
    assert time.monotonic() - start < 30
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in one_error_line(capsys)


@pytest.mark.parametrize("argv, expected", [
    (["info", "X", "--to", "json"], "unrecognized arguments: --to json"),
    (["convert", "X", "-o", "out"], "the following arguments are required: --to"),
    (["convert", "X", "--to", "png", "-o", "out"], "convert needs --to FORMAT"),
    (["features", "X", "--format", "csv", "-o", "out"], "invalid choice: 'csv'"),
    (["features", "X", "--fps", "0", "-o", "out"], "--fps must be a positive number"),
    (["render", "X", "--size", "0x10", "-o", "out"], "size"),
    (["convert", "X", "--to", "json"], "give an output folder"),
    (["retarget", "X", "--target", "rig.bvh"], "bones.retarget"),
    (["info", "X", "--group", "0"], "--group must be at least 1"),
    (["info", "X", "--workers", "2", "--scheduler", "tcp://127.0.0.1:9"], "local cluster"),
])
def test_bad_command_lines_are_one_line(argv, expected, small_library, tmp_path,
                                        monkeypatch, capsys):
    root, _ = small_library
    monkeypatch.chdir(tmp_path)
    argv = [str(root) if a == "X" else a for a in argv]
    assert main(["batch", *argv, "--no-progress"]) == 2
    assert expected in one_error_line(capsys)


def test_library_refuses_unknown_job_options_and_jobs(small_library, tmp_path):
    root, _ = small_library
    with pytest.raises(ValueError, match="the convert job has no option 'colour'; its "
                       "options: strict, to"):
        bones.batch.run("convert", [root], tmp_path, to="json", colour="red")
    with pytest.raises(ValueError, match="unknown batch job 'dance'"):
        bones.batch.run("dance", [root], tmp_path)


def test_outputs_that_would_collide_are_refused(tmp_path, small_library, capsys):
    _, files = small_library
    twin = tmp_path / "elsewhere" / files[0].name
    twin.parent.mkdir()
    twin.write_bytes(files[0].read_bytes())
    assert main(["batch", "convert", str(files[0]), str(twin), "--to", "json",
                 "-o", str(tmp_path / "out")]) == 2
    assert "would both write" in one_error_line(capsys)


def test_time_limit_interrupts_python_code():
    start = time.monotonic()
    with pytest.raises(TimeLimitError, match=r"took longer than the time limit of 0\.2 s"),\
            limited_time(0.2, "slow.bvh"):
        while time.monotonic() - start < 30:
            time.sleep(0.005)
    assert time.monotonic() - start < 5
    with limited_time(5.0, "quick.bvh"):                   # no limit reached: no error
        sum(range(1000))


def test_the_thread_runs_at_full_speed_after_a_time_limit_fires():
    """After the limit fired, the thread's later code, profiled too, is not slowed: an eval
    breaker left set made a profiled list comprehension of a thousand items run for many
    minutes under CPython 3.11."""
    code = ("import cProfile, time\n"
            "from bones.batch.task import TimeLimitError, limited_time\n"
            "for limit in (0.05,):\n"
            "    try:\n"
            "        with limited_time(limit, 'x'):\n"
            "            end = time.monotonic() + 0.2\n"
            "            while time.monotonic() < end: pass\n"
            "    except TimeLimitError: pass\n"
            "profile = cProfile.Profile(); profile.enable()\n"
            "digits = [str(i) for i in range(1000)]\n"
            "profile.disable(); print(len(digits))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONPATH": str(REPO / "src")})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["1000"]


def test_nothing_heavy_loads_with_bones_or_the_batch_command():
    code = ("import sys, bones, bones.batch, bones.cli.batch, bones.batch.runner\n"
            "heavy = [m for m in ('dask', 'distributed', 'pandas', 'pyarrow') "
            "if m in sys.modules]\n"
            "print(','.join(heavy))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO, env={"PYTHONPATH": str(REPO / "src"), "PATH": ""},
                         timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == ""


def test_the_command_runs_a_local_cluster_and_writes_the_report(tmp_path):
    files = write_library(tmp_path / "lib", 4, 1)
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "bones", "batch", "validate",
                          str(tmp_path / "lib"), "-o", str(out), "--workers", "1",
                          "--memory-limit", "1GiB", "--time-limit", "60", "--no-progress"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=300,
                         env={**os.environ, "PYTHONPATH": str(REPO / "src")})
    assert run.returncode == 1, run.stderr                 # finished, with one bad file
    assert "validate: 5 files: 4 done, 1 failed" in run.stdout
    assert f"FormatError: {files['bad'][0]}" in run.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["counts"] == {"files": 5, "ok": 4, "error": 1, "skipped": 0}
    assert report["workers"] == 1 and report["options"] == {"strict": False}
    assert [r["status"] for r in report["rows"]].count("ok") == 4
