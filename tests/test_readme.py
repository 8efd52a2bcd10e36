"""README.md's examples run as written, in order.

The python blocks run in one namespace, in a temporary folder holding the sample files the
README names; the ``bones ...`` commands of its shell blocks run there too, between them, as
a reader would type them (``pip install`` and the test command are left to CI, and ``bones
edit`` opens a window).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, data_file

README = REPO / "README.md"
#: The sample files the README's examples open, by the folder of the shared data.
SAMPLES = {"Fox.glb": "gltf", "CesiumMan.glb": "gltf", "snakeSkel.txt": "gpwiki"}
#: Commands that need an OpenGL context.
RENDERING = ("render", "demo")

_BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def blocks(text: str) -> list[tuple[str, str]]:
    """Every fenced code block as (language, source), in order."""
    return [(m.group(1), m.group(2)) for m in _BLOCK.finditer(text)]


def bones_commands(source: str) -> list[list[str]]:
    """The ``bones ...`` commands of a shell block (each line, split at ``&&``)."""
    commands = []
    for line in source.splitlines():
        for part in line.split("&&"):
            words = shlex.split(part, comments=True)
            if words[:1] == ["bones"] and words[1:2] != ["edit"]:
                commands.append(words[1:])
    return commands


def test_the_readme_has_python_and_shell_examples():
    kinds = [kind for kind, _ in blocks(README.read_text())]
    assert kinds.count("python") >= 6 and kinds.count("sh") >= 3
    assert set(kinds) <= {"python", "sh", "text"}, "a block without a language is not run"


def test_the_test_command_is_the_one_ci_runs():
    commands = [src.strip() for kind, src in blocks(README.read_text()) if kind == "sh"
                and "pytest" in src]
    assert commands == ['pip install -e ".[test]" && python -m pytest -n auto']
    assert commands[0] in (REPO / ".ci" / "run").read_text().splitlines()


def test_every_example_runs_as_written_in_order(tmp_path, monkeypatch):
    for name, folder in SAMPLES.items():
        (tmp_path / name).symlink_to(data_file(folder, name))
    monkeypatch.chdir(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"), TMPDIR=str(tmp_path))
    namespace: dict = {"__name__": "readme"}
    gl = None
    ran = 0
    for k, (kind, source) in enumerate(blocks(README.read_text())):
        if kind == "python":
            exec(compile(source, f"README.md block {k}", "exec"), namespace)
            ran += 1
        elif kind == "sh":
            for args in bones_commands(source):
                if args[0] in RENDERING:
                    if gl is None:
                        gl = _gl_reason()
                    if gl:
                        pytest.skip(f"README block {k}: bones {args[0]} needs OpenGL: {gl}")
                run = subprocess.run([sys.executable, "-m", "bones", *args], cwd=tmp_path,
                                     env=env, capture_output=True, text=True, timeout=600)
                assert run.returncode == 0, f"bones {shlex.join(args)}: {run.stderr}"
                ran += 1
    assert ran >= 10
    # what the examples say they make is there
    assert Path("fox.json").is_file() and Path("fox.bvh").is_file()
    assert Path("snake.png").is_file() and Path("run.gif").is_file()
    assert namespace["crowd_poses"].shape == (1000,)
    assert namespace["results"].reached.shape == (1000,)


def _gl_reason() -> str:
    """Why no headless OpenGL context opens here ('' where one does)."""
    from bones.render import NoContextError, headless_context

    try:
        headless_context()
    except NoContextError as e:
        return str(e)
    return ""
