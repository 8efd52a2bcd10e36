"""The example game (examples/mecha_walk.py) played for a few hundred frames under SDL's
offscreen driver with posted key events: the mecha walks right, turns and walks left, jumps
and shoots, and the frames show it moving."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
pygame = pytest.importorskip("pygame")

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "mecha_walk.py"
DT = 1.0 / 60.0


def load_example():
    spec = importlib.util.spec_from_file_location("mecha_walk", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def key(kind, k):
    pygame.event.post(pygame.event.Event(kind, key=k, mod=0, unicode="", scancode=0))


def snapshot(screen):
    return pygame.surfarray.array3d(screen).transpose(1, 0, 2).copy()


def test_example_game_walks_turns_jumps_and_shoots():
    game_module = load_example()
    pygame.init()
    screen = pygame.display.set_mode(game_module.SIZE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # the IK constraints the solver refuses
        game = game_module.Game(screen)
        script = {0: [(pygame.KEYDOWN, pygame.K_RIGHT)], 90: [(pygame.KEYUP, pygame.K_RIGHT)],
                  100: [(pygame.KEYDOWN, pygame.K_SPACE)], 140: [(pygame.KEYDOWN, pygame.K_x)],
                  230: [(pygame.KEYDOWN, pygame.K_LEFT)], 330: [(pygame.KEYUP, pygame.K_LEFT)]}
        x0 = game.mecha.x
        xs, clips, frames = [], [], {}
        for frame in range(360):
            for kind, k in script.get(frame, ()):
                key(kind, k)
            game.step(DT)
            xs.append(game.mecha.x)
            clips.append(game.mecha.mixer.layer(0).current.clip.name)
            if frame in (10, 60, 200, 300):
                frames[frame] = snapshot(screen)
    xs = np.array(xs)
    # right for 90 frames at SPEED px/s (from the first frame the key is seen)
    assert xs[89] - x0 == pytest.approx(90 * DT * game_module.SPEED, rel=0.02)
    assert np.all(np.diff(xs[:90]) > 0) and np.all(xs[92:228] == xs[91])
    assert xs[329] < xs[229] - 50 and game.mecha.flip_x         # walked left, facing left
    assert "jump" in clips[100:140] and "attack_01" in clips[140:230]
    assert clips[-1] == "idle" and clips[50] == "walk"
    # the mecha is drawn (not sky) and moves between frames
    sky = np.round(255 * np.array(game_module.SKY))
    drawn = {f: np.abs(img[:game_module.GROUND].astype(int) - sky).max(-1) > 30
             for f, img in frames.items()}
    for f, mask in drawn.items():
        assert mask.sum() > 2000, f"frame {f}: the mecha covers only {mask.sum()} pixels"
    cols = {f: np.flatnonzero(mask.any(axis=0)).mean() for f, mask in drawn.items()}
    assert cols[60] > cols[10] + 50 * 60 * DT * 0.5           # moved right on screen
    assert cols[300] < cols[200]                             # and back left
    assert np.abs(frames[10].astype(int) - frames[60]).max() > 100


def test_example_game_runs_as_a_program_in_a_gl_window(tmp_path):
    """The script itself, --gl (an OpenGL window drawn by moderngl), in its own process."""
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen", "SDL_AUDIODRIVER": "dummy",
           "PYTHONPATH": str(EXAMPLE.parent.parent / "src")}
    out = subprocess.run([sys.executable, str(EXAMPLE), "--frames", "20", "--gl"], env=env,
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    if out.returncode != 0 and "context" in out.stderr.lower():
        pytest.skip(f"no OpenGL window context here: {out.stderr.strip().splitlines()[-1]}")
    assert out.returncode == 0, out.stderr
