"""The shared headless context survives a pygame OpenGL window opened and closed in the same
process: SDL makes its own context current, and its EGL teardown can end the process's other
contexts, after which drawing went nowhere (a picture of background only)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from render_support import headless

SCRIPT = """
import numpy as np, pygame
from bones.render import Camera2D, Renderer

def covered():
    r = Renderer.headless((64, 64))
    r.begin(Camera2D(-1, 1, -1, 1))
    r.draw_triangles([[-1, -1], [1, -1], [0, 1]], [[0, 1, 2]], (1, 1, 1, 1))
    img = r.read()
    r.release()
    return int((img[..., :3].max(-1) > 64).sum())

before = covered()
pygame.init()
pygame.display.set_mode((64, 64), pygame.OPENGL | pygame.DOUBLEBUF)
during = covered()
pygame.quit()
print(before, during, covered())
"""


def test_headless_drawing_after_a_pygame_window_closed():
    headless()                      # skips, saying why, where no context opens
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen", "SDL_AUDIODRIVER": "dummy",
           "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                          text=True, timeout=120)
    if "OPENGL" in done.stderr and done.returncode:
        pytest.skip(f"no pygame OpenGL window here: {done.stderr.strip().splitlines()[-1]}")
    assert done.returncode == 0, done.stderr
    before, during, after = (int(v) for v in done.stdout.split()[-3:])
    assert before > 1000                # half of the 64x64 picture is the triangle
    assert during == before and after == before
