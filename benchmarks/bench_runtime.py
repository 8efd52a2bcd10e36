"""bones.runtime in a pygame-ce game loop: 100 textured characters of 30 slots, animated and
drawn every frame at 800×600.

Each frame: ``bones.runtime.update_all(characters, dt)`` (clip sampling, FK, slots, batched
over the characters that play alike), then one ``Renderer.draw`` of all of them (one vertex
buffer, one draw call per run of atlas page and blend mode) and ``pygame.display.flip()``.
The window is an OpenGL one drawn by moderngl; headless it is SDL's offscreen driver on
Mesa's llvmpipe (software GL). Reported: frames
per second, and the share of the frame spent updating and drawing, as the median and range
of three runs of FRAMES frames, beside peers in the same run:

- the characters' clip with slot timelines (an attachment switch and a colour fade) as
  well as bone tracks: slot sampling every frame;
- each character's own ``update(dt)`` instead of ``update_all``, and one draw call per
  character instead of one buffer for all (the batching's gains);
- drawing onto a plain Surface through an off-screen context (the ``surface`` mode) and
  the software rasteriser (no OpenGL).

``python benchmarks/bench_runtime.py [--busy N] [--characters C] [--frames F]``
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import pygame

from bones.runtime import Character, update_all
from bones.runtime.pygame import Renderer
from bones.runtime.sample import puppet

from common import busy, busy_from_argv, header, spread, three_runs

WIDTH, HEIGHT = 800, 600
DT = 1.0 / 60.0
BACKGROUND = (0.12, 0.12, 0.16)


def option(name: str, default: int) -> int:
    args = sys.argv[1:]
    return int(args[args.index(name) + 1]) if name in args else default


def crowd(asset, n: int, slot_tracks: bool) -> list[Character]:
    """n characters on a grid over the window, each at its own point of the clip."""
    clip = asset.clips["wave"]
    if not slot_tracks:
        clip = clip.with_slots()            # the same bone tracks, no slot timelines
    cols = int(np.ceil(np.sqrt(n * WIDTH / HEIGHT)))
    rows = int(np.ceil(n / cols))
    chars = []
    for k in range(n):
        r, c = divmod(k, cols)
        ch = Character(asset, x=(c + 0.5) * WIDTH / cols, y=(r + 0.5) * HEIGHT / rows,
                       scale=0.55, flip_x=bool(k % 2))
        ch.play(clip, start=0.037 * k)
        chars.append(ch)
    return chars


class Loop:
    """FRAMES frames of the game loop, timing the update and the drawing separately."""

    def __init__(self, chars: list[Character], renderer: Renderer, frames: int,
                 per_character: bool = False, one_by_one: bool = False) -> None:
        self.chars, self.renderer, self.frames = chars, renderer, frames
        self.per_character, self.one_by_one = per_character, one_by_one
        self.update_s = self.draw_s = 0.0

    def __call__(self) -> None:
        r = self.renderer
        for _ in range(self.frames):
            t0 = time.perf_counter()
            if self.one_by_one:
                for ch in self.chars:
                    ch.update(DT)
            else:
                update_all(self.chars, DT)
            t1 = time.perf_counter()
            if self.per_character:
                r.draw(self.chars[:1], background=BACKGROUND)
                for ch in self.chars[1:]:
                    r.draw([ch])
            else:
                r.draw(self.chars, background=BACKGROUND)
            if r.mode == "window":
                r.ctx.finish()
                pygame.display.flip()
            t2 = time.perf_counter()
            self.update_s += t1 - t0
            self.draw_s += t2 - t1

    def report(self, label: str, runs: tuple[float, float, float]) -> float:
        fps = (self.frames / runs[0], self.frames / runs[2], self.frames / runs[1])
        share = self.update_s / (self.update_s + self.draw_s)
        per_frame = runs[0] / self.frames
        print(f"  {label:<44} {fps[0]:6.1f} fps ({fps[1]:.1f}–{fps[2]:.1f}), "
              f"{spread(runs, 1e3 / self.frames, 'ms')} per frame; update "
              f"{100 * share:.0f}% / draw {100 * (1 - share):.0f}%")
        return per_frame


def measure(label: str, chars: list[Character], renderer: Renderer, frames: int,
            per_character: bool = False, one_by_one: bool = False) -> float:
    loop = Loop(chars, renderer, frames, per_character, one_by_one)
    runs = three_runs(loop, repeat=1, warmup=1)
    return loop.report(label, runs)


def main() -> None:
    n = option("--characters", 100)
    frames = option("--frames", 60)
    header(f"bones.runtime: {n} textured characters of 30 slots, animated and drawn per "
           f"frame in pygame-ce at {WIDTH}x{HEIGHT}")
    pygame.init()
    pygame.display.gl_set_attribute(pygame.GL_CONTEXT_MAJOR_VERSION, 3)
    pygame.display.gl_set_attribute(pygame.GL_CONTEXT_MINOR_VERSION, 3)
    pygame.display.gl_set_attribute(pygame.GL_CONTEXT_PROFILE_MASK,
                                    pygame.GL_CONTEXT_PROFILE_CORE)
    pygame.display.set_mode((WIDTH, HEIGHT), pygame.OPENGL | pygame.DOUBLEBUF)
    window = Renderer()
    print(f"GL: {window.ctx.info['GL_RENDERER']}; SDL video driver "
          f"{pygame.display.get_driver()}")
    with tempfile.TemporaryDirectory() as folder, busy(busy_from_argv()):
        asset = puppet(folder)
        bones_only = crowd(asset, n, slot_tracks=False)
        window.draw(bones_only)
        runs = window.placer.frame.runs
        print(f"{sum(len(c.draw_list.indices) // 3 for c in bones_only)} triangles, "
              f"{len(window.placer.frame.vertices)} vertices, {len(runs)} draw call(s) per frame")
        base = measure("window (moderngl), bone tracks", bones_only, window, frames)
        slotted = crowd(asset, n, slot_tracks=True)
        t = measure("window, bone and slot tracks", slotted, window, frames)
        print(f"    slot timelines cost {t / base:.2f}x the frame")
        t = measure("window, characters updated one by one", bones_only, window, frames,
                    one_by_one=True)
        print(f"    {t / base:.2f}x the frame of update_all")
        t = measure("window, one by one, one draw call each", bones_only, window, frames,
                    per_character=True, one_by_one=True)
        print(f"    {t / base:.2f}x the frame of update_all and one buffer for all")
        surface = pygame.Surface((WIDTH, HEIGHT))
        t = measure("plain Surface through an off-screen context", bones_only,
                    Renderer(surface, mode="surface"), frames)
        print(f"    {t / base:.2f}x the window's frame")
        t = measure("software rasteriser (no OpenGL)", bones_only,
                    Renderer(surface, mode="software"), max(frames // 4, 5))
        print(f"    {t / base:.2f}x the window's frame")


if __name__ == "__main__":
    main()
