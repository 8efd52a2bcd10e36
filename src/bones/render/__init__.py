"""Rendering: a moderngl renderer for a window or headless (EGL), cameras, and export.

::

    from bones.render import Renderer, Camera2D
    r = Renderer.headless((400, 400))
    r.begin(Camera2D())                         # the tutorial's glOrtho(-200, 200, -200, 200)
    r.draw_bones(skeleton, bones.fk(skeleton, pose), pose.length, selected="Head")
    image = r.read()                            # (400, 400, 4) uint8, top row first
"""

from bones.render.camera import Camera2D, OrbitCamera, pixel_to_world, project
from bones.render.context import INSTALL_HINT, NoContextError, headless_context
from bones.render.renderer import Renderer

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
