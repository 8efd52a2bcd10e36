"""Drawing the editor through :mod:`bones.render`: skin, onion skins, bones, the selected
bone's angle limits, the timeline strip, the status line and the overlays.

Everything is drawn in world coordinates of the controller's :class:`View`; screen-fixed
parts (text, the timeline strip) are placed by turning window pixels into world points.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from bones.editor import keys as keyops
from bones.editor.controller import TIMELINE_HEIGHT, Controller, help_rows
from bones.editor.skin_overlay import SkinOverlay
from bones.pose.fk import fk, heads, parent_frames
from bones.skeleton.skeleton import ABSOLUTE_ANGLE

if TYPE_CHECKING:
    from bones.render import Renderer

LIMIT_COLOR = (0.2, 0.8, 1.0, 0.9)
WALL_COLOR = (0.85, 0.55, 0.2, 1.0)
TOUCH_COLOR = (1.0, 0.2, 0.2, 1.0)
ONION_ALPHA = 0.3
PANEL_COLOR = (0.1, 0.1, 0.12, 0.85)
TEXT_COLOR = (1.0, 1.0, 1.0, 1.0)
ERROR_COLOR = (1.0, 0.35, 0.3, 1.0)
KEY_COLOR = (0.6, 0.6, 0.6, 1.0)
SELECTED_KEY_COLOR = (1.0, 1.0, 0.0, 1.0)
LINE_HEIGHT = 15
LIMIT_RADIUS = 24.0
HELP_KEY_WIDTH = 130


def draw(renderer: Renderer, ctl: Controller, skin: SkinOverlay) -> None:
    """One frame of the editor into the renderer's target (after ``renderer.begin``)."""
    doc = ctl.doc
    skeleton, pose = doc.skeleton, ctl.shown_pose()
    world = fk(skeleton, pose)
    skin.draw(renderer, ctl.skin_mode, skeleton, pose, world, doc.skins,
              morph_weights=doc.playback().clip.sample_morphs(doc.timeline.time))
    if ctl.onion:
        for ghost in doc.onion_poses():
            renderer.draw_bones(skeleton, fk(skeleton, ghost), ghost.length, joints=False,
                                alpha=ONION_ALPHA)
    renderer.draw_bones(skeleton, world, pose.length, selected=doc.selected)
    _draw_limits(renderer, ctl, world)
    _draw_physics(renderer, ctl)
    _draw_timeline(renderer, ctl)
    _draw_text(renderer, ctl)


def _pixels(ctl: Controller, px: np.ndarray) -> np.ndarray:
    """World points under window pixels (N, 2)."""
    px = np.asarray(px, dtype=np.float64).reshape(-1, 2)
    return np.stack(ctl.view.to_world(px[:, 0], px[:, 1]), axis=-1)


def _panel(renderer: Renderer, ctl: Controller, x0: float, y0: float, x1: float, y1: float,
           color: tuple[float, ...] = PANEL_COLOR) -> None:
    corners = _pixels(ctl, np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
    renderer.draw_triangles(corners, [[0, 1, 2], [0, 2, 3]], color)


def _draw_limits(renderer: Renderer, ctl: Controller, world: np.ndarray) -> None:
    """The selected bone's angle limits: an arc about its head with rays at each finite
    limit."""
    doc = ctl.doc
    b = doc.selected
    lo, hi = float(doc.skeleton.min_angle[b]), float(doc.skeleton.max_angle[b])
    if math.isinf(lo) and math.isinf(hi):
        return
    base = 0.0
    if doc.skeleton.parents[b] >= 0 and not doc.skeleton.flags[b] & ABSOLUTE_ANGLE:
        frame = parent_frames(doc.skeleton, world, doc.state.length)[b]
        base = math.atan2(frame[1, 0], frame[0, 0])
    head = heads(world)[b]
    radius = LIMIT_RADIUS / ctl.view.zoom
    start = lo if math.isfinite(lo) else hi - math.pi
    end = hi if math.isfinite(hi) else lo + math.pi
    angles = base + np.linspace(start, end, 33)
    arc = head + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    renderer.draw_lines(arc[:-1], arc[1:], LIMIT_COLOR, width=1.5)
    rays = [a for a in (lo, hi) if math.isfinite(a)]
    ends = head + 1.4 * radius * np.array([[math.cos(base + a), math.sin(base + a)]
                                           for a in rays])
    renderer.draw_lines(np.broadcast_to(head, ends.shape), ends, LIMIT_COLOR, width=1.0)


def _draw_physics(renderer: Renderer, ctl: Controller) -> None:
    """With physics on: the wall as a line down the window and a dot at every touch."""
    if not ctl.physics_on():
        return
    physics = ctl.physics
    (_, top), (_, bottom) = (ctl.view.to_world(0, 0), ctl.view.to_world(0, ctl.view.height))
    renderer.draw_lines([[physics.wall_x, top]], [[physics.wall_x, bottom]], WALL_COLOR,
                        width=3.0)
    if len(physics.touches):
        renderer.draw_points(physics.touches, TOUCH_COLOR, size=9.0)


def _draw_timeline(renderer: Renderer, ctl: Controller) -> None:
    """The strip along the bottom: every key as a grey tick, the selected bone's in yellow,
    and the play head in white."""
    w, h = ctl.view.width, ctl.view.height
    top = h - TIMELINE_HEIGHT
    _panel(renderer, ctl, 0, top, w, h)
    end = ctl.timeline_end()

    def ticks(times_ms: np.ndarray, y0: float, y1: float, color: tuple[float, ...],
              width: float) -> None:
        if not len(times_ms):
            return
        x = times_ms / 1000.0 / end * w
        a = _pixels(ctl, np.stack([x, np.full_like(x, y0)], 1))
        b = _pixels(ctl, np.stack([x, np.full_like(x, y1)], 1))
        renderer.draw_lines(a, b, color, width=width)

    ticks(ctl.doc.playback().times, top + 4, h - 4, KEY_COLOR, 1.0)
    ticks(keyops.key_times(ctl.doc.key_view, ctl.doc.selected_name), top + 8, h - 8,
          SELECTED_KEY_COLOR, 3.0)
    ticks(np.array([ctl.doc.timeline.time * 1000.0]), top, h, TEXT_COLOR, 1.5)


def _lines(renderer: Renderer, ctl: Controller, lines: list[str], x: float, y: float,
           color: tuple[float, ...]) -> None:
    if lines:
        anchors = _pixels(ctl, np.array([[x, y + i * LINE_HEIGHT] for i in range(len(lines))]))
        renderer.draw_labels(anchors, lines, color, offset=(0, 0))


def _draw_text(renderer: Renderer, ctl: Controller) -> None:
    w, h = ctl.view.width, ctl.view.height
    status = ctl.status_lines()
    _panel(renderer, ctl, 0, 0, w, LINE_HEIGHT * len(status) + 4)
    _lines(renderer, ctl, status, 4, 2, TEXT_COLOR)
    if ctl.error:
        y = LINE_HEIGHT * len(status) + 4
        _panel(renderer, ctl, 0, y, w, y + LINE_HEIGHT + 2)
        _lines(renderer, ctl, [ctl.message], 4, y + 1, ERROR_COLOR)
    if ctl.help_visible:
        rows = [("keys", "(h or f1 hides this)"), *help_rows()]
        y0 = 4 * LINE_HEIGHT
        _panel(renderer, ctl, 8, y0 - 6, w - 8, y0 + LINE_HEIGHT * len(rows) + 6)
        _lines(renderer, ctl, [k for k, _ in rows], 16, y0, TEXT_COLOR)
        _lines(renderer, ctl, [t for _, t in rows], 16 + HELP_KEY_WIDTH, y0, TEXT_COLOR)
    question = ctl.overlay_text()
    if question:
        y = h / 2 - LINE_HEIGHT
        _panel(renderer, ctl, 8, y - 8, w - 8, y + LINE_HEIGHT + 8)
        _lines(renderer, ctl, [question], 16, y, TEXT_COLOR)
