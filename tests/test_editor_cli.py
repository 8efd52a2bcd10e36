"""``bones edit`` as a command: its help, and a real editor process killed with SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from bones.cli.app import main
from bones.editor.files import open_document
from bones.io.tutorial import text as tutorial
from bones.samples import human_skeleton

SRC = Path(__file__).resolve().parent.parent / "src"


def test_edit_help_lists_the_keys(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["edit", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for part in ("usage: bones edit", "[file]", "--mesh", "n / p", "ctrl+z", "left click"):
        assert part in out


@pytest.mark.parametrize("size,message", [("big", "--size must be WIDTHxHEIGHT"),
                                          ("0x600", "--size must be between 1x1")])
def test_bad_size_is_one_line_error(size, message, capsys):
    assert main(["edit", "--size", size]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


@pytest.mark.skipif(sys.platform == "win32", reason="SIGTERM is POSIX")
def test_sigterm_leaves_a_loadable_recovery_file(tmp_path):
    skel = tmp_path / "puppet.txt"
    tutorial.write_skeleton(skel, human_skeleton())
    # The child runs the real `bones edit` loop; one frame in, it turns a bone (an unsaved
    # change) and says it is ready; then it is killed with SIGTERM.
    script = textwrap.dedent(f"""
        import sys
        from bones.editor import window
        original = window.EditorWindow.frame
        def frame(self, dt, flip=True):
            original(self, dt, flip)
            if not getattr(self, "ready", False):
                self.ready = True
                self.controller.doc.select("LArm")
                self.controller.doc.rotate_selected(0.3)
                print("ready", flush=True)
        window.EditorWindow.frame = frame
        from bones.cli.app import main
        sys.exit(main(["edit", "--size", "200x150", {str(skel)!r}]))
    """)
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen", "SDL_AUDIODRIVER": "dummy",
           "PYGAME_HIDE_SUPPORT_PROMPT": "1", "PYTHONPATH": str(SRC),
           "XDG_CACHE_HOME": str(tmp_path / "cache")}
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        lines = iter(child.stdout.readline, "")
        if not any(line.strip() == "ready" for line in lines):
            child.kill()
            pytest.skip(f"the editor window did not open here: {child.stderr.read()[-500:]}")
        child.send_signal(signal.SIGTERM)
        child.wait(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 128 + signal.SIGTERM
    recovery = tmp_path / "puppet.txt.recovery.json"
    doc = open_document(recovery)
    b = doc.skeleton.index("LArm")
    assert doc.pose.rotation[b] == pytest.approx(human_skeleton().rest_rotation[b] + 0.3,
                                                 abs=5e-5)
    assert open_document(skel).pose.rotation[b] == pytest.approx(
        human_skeleton().rest_rotation[b], abs=5e-5)       # the original is untouched
