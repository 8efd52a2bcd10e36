"""A software rasteriser of :class:`bones.render.slots.SlotFrame` s, for pygame-ce without
OpenGL.

It draws what the GL path draws: each triangle in order, texture coordinates, light and dark
colours interpolated across it (barycentric, at pixel centres), the two-colour tint and the
four blend modes of :mod:`bones.render.slots`, into a Surface's pixels. Texels are sampled
nearest (no filtering), edges are not antialiased, and every pixel is computed in float32
and rounded to 8 bits once per triangle that covers it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.render.slots import BLEND_MODES, SlotFrame


class Rasterizer:
    """Draws frames into pygame Surfaces on the CPU (the atlas pages are converted once)."""

    def __init__(self) -> None:
        self._pages: dict[tuple[int, int], tuple[NDArray[np.uint8], bool]] = {}

    def _textures(self, frame: SlotFrame) -> tuple[NDArray[np.uint8], NDArray[np.int64]]:
        """All pages of the frame in one flat RGBA array and (P, 4) rows of (offset, width,
        height, premultiplied); a page without a picture has width 0 (white texels)."""
        meta = np.zeros((max(len(frame.pages), 1), 4), np.int64)
        chunks, offset = [], 0
        for k, page in enumerate(frame.pages):
            if page.pixels is None:
                continue
            pix = np.ascontiguousarray(page.pixels).reshape(-1)
            meta[k] = (offset, page.pixels.shape[1], page.pixels.shape[0], page.premultiplied)
            chunks.append(pix)
            offset += len(pix)
        data = np.concatenate(chunks) if chunks else np.zeros(4, np.uint8)
        return data, meta

    def draw(self, frame: SlotFrame, surface: Any) -> None:
        """Rasterise the frame (pixel coordinates, y down) into the Surface."""
        import pygame

        if not frame.runs:
            return
        from bones.runtime import _raster_kernels

        runs = np.array([(r.first, r.count, -1 if r.texture is None else r.texture,
                          BLEND_MODES.index(r.blend)) for r in frame.runs], np.int64)
        data, meta = self._textures(frame)
        alpha = bool(surface.get_flags() & pygame.SRCALPHA)
        rgb = pygame.surfarray.pixels3d(surface)
        a = pygame.surfarray.pixels_alpha(surface) if alpha else np.zeros((1, 1), np.uint8)
        try:
            _raster_kernels.rasterize(frame.vertices, frame.indices, runs, data, meta, rgb, a,
                                      alpha)
        finally:
            del rgb, a          # unlock the Surface
