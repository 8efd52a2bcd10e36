"""The editor's window tests (``editor_window_cases.py``), run in a fresh process and
reported here case by case.

A pygame window's OpenGL context must be the first context of its process: once another test
has opened a headless EGL context (the renderer's tests do), moderngl cannot find the
window's. So the cases run together in one child pytest of their own, whatever ran before in
this one, and each case here asserts how it went there.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

CASES_FILE = Path(__file__).with_name("editor_window_cases.py")
CASES = [node.name for node in ast.parse(CASES_FILE.read_text()).body
         if isinstance(node, ast.FunctionDef) and node.name.startswith("test_")]


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory) -> dict[str, tuple[str, str]]:
    """Each case's outcome ("passed", "failed", "skipped") and message, from one child run."""
    report = tmp_path_factory.mktemp("editor-window") / "cases.xml"
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen", "SDL_AUDIODRIVER": "dummy",
           "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:xdist",
         "-o", "addopts=", f"--junitxml={report}", str(CASES_FILE)],
        cwd=CASES_FILE.parent.parent, env=env, capture_output=True, text=True, timeout=900)
    if not report.exists():
        pytest.fail(f"the window cases did not run (status {run.returncode}):\n"
                    f"{run.stdout[-3000:]}\n{run.stderr[-3000:]}")
    found: dict[str, tuple[str, str]] = {}
    for case in ET.parse(report).iter("testcase"):
        outcome, message = "passed", ""
        for kind in ("failure", "error", "skipped"):
            node = case.find(kind)
            if node is not None:
                outcome = "skipped" if kind == "skipped" else "failed"
                message = f"{node.get('message', '')}\n{node.text or ''}"
                break
        found[case.get("name", "")] = (outcome, message)
    return found


@pytest.mark.parametrize("case", CASES)
def test_editor_window(case: str, outcomes: dict[str, tuple[str, str]]) -> None:
    outcome, message = outcomes.get(case, ("failed", "the case did not run in the child"))
    if outcome == "skipped":
        pytest.skip(message.strip().splitlines()[0] if message.strip() else "skipped")
    assert outcome == "passed", message
