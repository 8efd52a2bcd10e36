"""A player of 2D characters for the game's own loop, and drawing back-ends for it.

::

    import bones
    from bones.runtime.pygame import Renderer          # or bones.runtime.arcade / .pyglet

    hero = bones.runtime.Character(bones.load("mecha_1406_ske.json"), x=400, y=500)
    hero.play("walk")
    renderer = Renderer(screen)
    while running:
        events = hero.update(dt)                        # clips, IK, FK, slots
        renderer.draw([hero], background=(0.1, 0.1, 0.1))

``import bones.runtime`` loads no game library: each back-end module imports its own
(pygame-ce, arcade, pyglet) when it is imported.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bones import _lazy_exports

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "Character": "bones.runtime.character",
    "update_all": "bones.runtime.crowd",
}

__all__ = ["Character", "update_all"]

__getattr__, __dir__ = _lazy_exports("bones.runtime", _EXPORTS, globals())

if TYPE_CHECKING:
    from bones.runtime.character import Character
    from bones.runtime.crowd import update_all
