"""Rendering: a moderngl renderer for a window or headless (EGL), cameras, and export.

::

    from bones.render import Renderer, Camera2D
    r = Renderer.headless((400, 400))
    r.begin(Camera2D())                         # the tutorial's glOrtho(-200, 200, -200, 200)
    r.draw_bones(skeleton, bones.fk(skeleton, pose), pose.length, selected="Head")
    image = r.read()                            # (400, 400, 4) uint8, top row first

``import bones.render`` is light: each name below loads its module (and moderngl, for the
renderer and the context) the first time it is used, so cameras and the checks of
:mod:`bones.render.limits` cost no OpenGL.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bones import _lazy_exports

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "Camera2D": "bones.render.camera",
    "OrbitCamera": "bones.render.camera",
    "pixel_to_world": "bones.render.camera",
    "project": "bones.render.camera",
    "INSTALL_HINT": "bones.render.context",
    "NoContextError": "bones.render.context",
    "headless_context": "bones.render.context",
    "Renderer": "bones.render.renderer",
}

__all__ = [
    "INSTALL_HINT",
    "Camera2D",
    "NoContextError",
    "OrbitCamera",
    "Renderer",
    "headless_context",
    "pixel_to_world",
    "project",
]


__getattr__, __dir__ = _lazy_exports("bones.render", _EXPORTS, globals())


if TYPE_CHECKING:
    from bones.render.camera import Camera2D, OrbitCamera, pixel_to_world, project
    from bones.render.context import INSTALL_HINT, NoContextError, headless_context
    from bones.render.renderer import Renderer
