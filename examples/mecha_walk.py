"""A DragonBones mecha walking under keyboard control, drawn by bones.runtime in pygame-ce.

    python examples/mecha_walk.py [--frames N] [--gl]

Left / right arrows walk (the mecha turns to face the way it goes), up or space jumps,
X shoots, Escape quits. The character is ``examples/assets/mecha_1406_ske.json`` (see
``assets/LICENSE-DragonBones.txt``); it idles when no arrow is held, and after a jump or a
shot it goes back to walking or idling. The game draws its sky and ground with pygame and
the mecha over them with :class:`bones.runtime.pygame.Renderer` (onto the Surface through an
off-screen OpenGL context, or the software rasteriser where there is none; ``--gl`` opens
an OpenGL window and draws into it directly).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pygame

import bones
from bones.runtime import Character
from bones.runtime.pygame import Renderer

ASSET = Path(__file__).resolve().parent / "assets" / "mecha_1406_ske.json"
SIZE = (800, 480)
GROUND = 400                    # screen y of the ground line, pixels
SPEED = 160.0                   # walking speed, pixels per second
FADE = 0.15                     # crossfade between clips, seconds
SKY = (0.45, 0.62, 0.8)


class Game:
    """The mecha, its controls and the drawing of one frame."""

    def __init__(self, screen: pygame.Surface, *, gl: bool = False) -> None:
        self.screen = screen
        self.gl = gl
        self.mecha = Character(bones.load(ASSET), x=SIZE[0] / 2, y=GROUND, scale=0.8)
        self.mecha.play("idle")
        self.renderer = Renderer(None if gl else screen)
        self.direction = 0          # -1 left, 0 still, 1 right
        self.action: str | None = None   # "jump" or "attack_01" while it plays
        self.running = True
        self.held: set[int] = set()     # arrow keys held down
        self.events: list = []

    # ------------------------------------------------------------ input
    def handle(self, event: pygame.event.Event) -> None:
        """React to one pygame event."""
        if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN
                                         and event.key == pygame.K_ESCAPE):
            self.running = False
        elif event.type in (pygame.KEYDOWN, pygame.KEYUP) and event.key in (pygame.K_LEFT,
                                                                              pygame.K_RIGHT):
            (self.held.add if event.type == pygame.KEYDOWN else self.held.discard)(event.key)
        elif event.type == pygame.KEYDOWN and event.key in (pygame.K_UP, pygame.K_SPACE):
            self.start_action("jump")
        elif event.type == pygame.KEYDOWN and event.key == pygame.K_x:
            self.start_action("attack_01")

    def start_action(self, clip: str) -> None:
        if self.action is None:
            self.action = clip
            self.mecha.crossfade(clip, FADE, loop=False)

    def steer(self) -> None:
        """Walk while an arrow is held; idle when none is."""
        direction = int(pygame.K_RIGHT in self.held) - int(pygame.K_LEFT in self.held)
        if direction != self.direction and self.action is None:
            self.mecha.crossfade("walk" if direction else "idle", FADE)
        self.direction = direction
        if direction:
            self.mecha.flip_x = direction < 0

    # ------------------------------------------------------------ frame
    def step(self, dt: float) -> None:
        """Advance the game by dt seconds and draw the frame."""
        for event in pygame.event.get():
            self.handle(event)
        self.steer()
        m = self.mecha
        if self.action is not None:
            entry = m.mixer.layer(0).current
            if entry is not None and entry.time >= entry.clip.duration:
                self.action = None
                m.crossfade("walk" if self.direction else "idle", FADE)
        if self.direction and self.action != "attack_01":
            m.x = min(max(m.x + self.direction * SPEED * dt, 60.0), SIZE[0] - 60.0)
        self.events.extend(m.update(dt))
        self.draw()

    def draw(self) -> None:
        if self.gl:
            self.renderer.draw([self.mecha], background=SKY)
            return
        self.screen.fill([round(255 * c) for c in SKY])
        pygame.draw.rect(self.screen, (70, 90, 60), (0, GROUND, SIZE[0], SIZE[1] - GROUND))
        self.renderer.draw([self.mecha])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, help="quit after this many frames")
    parser.add_argument("--gl", action="store_true", help="draw into an OpenGL window")
    args = parser.parse_args()
    pygame.init()
    flags = pygame.OPENGL | pygame.DOUBLEBUF if args.gl else 0
    screen = pygame.display.set_mode(SIZE, flags)
    pygame.display.set_caption("bones.runtime: mecha_1406")
    game = Game(screen, gl=args.gl)
    clock = pygame.time.Clock()
    frame = 0
    while game.running and (args.frames is None or frame < args.frames):
        game.step(min(clock.tick(60) / 1000.0, 0.05))
        pygame.display.flip()
        frame += 1
    pygame.quit()


if __name__ == "__main__":
    main()
