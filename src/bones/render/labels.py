"""Bone names as text: labels rasterised by Pillow into one texture atlas, one row per label."""

from __future__ import annotations

import moderngl
import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont


class LabelAtlas:
    """A texture holding the last set of labels drawn (the bone names rarely change)."""

    def __init__(self, ctx: moderngl.Context, font_size: int = 12) -> None:
        self.ctx = ctx
        self.font = ImageFont.load_default(size=font_size)
        self.texture: moderngl.Texture | None = None
        self._key: tuple[str, ...] | None = None
        self._rects = self._uvs = np.zeros((0, 4), np.float32)

    def layout(self, texts: list[str]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Per label: its pixel rectangle (0, 0, width, height) and its atlas (u0, v0, u1, v1),
        rebuilding the atlas when the texts differ from the last call."""
        key = tuple(texts)
        if key != self._key:
            self._build(key)
        return self._rects.copy(), self._uvs.copy()

    def _build(self, texts: tuple[str, ...]) -> None:
        boxes = [self.font.getbbox(t or " ") for t in texts]
        widths = np.array([max(b[2], 1) + 2 for b in boxes])
        line = int(max(b[3] for b in boxes)) + 3
        image = Image.new("L", (int(widths.max()), line * len(texts)), 0)
        draw = ImageDraw.Draw(image)
        for k, t in enumerate(texts):
            draw.text((1, k * line + 1), t, fill=255, font=self.font)
        if self.texture is not None:
            self.texture.release()
        self.texture = self.ctx.texture(image.size, 1, image.tobytes())
        self.texture.filter = moderngl.NEAREST, moderngl.NEAREST
        w, h = image.size
        k = np.arange(len(texts))
        self._rects = np.stack([np.zeros(len(k)), np.zeros(len(k)), widths,
                                np.full(len(k), line)], 1).astype(np.float32)
        self._uvs = np.stack([np.zeros(len(k)), k * line / h, widths / w, (k + 1) * line / h],
                             1).astype(np.float32)
        self._key = texts
