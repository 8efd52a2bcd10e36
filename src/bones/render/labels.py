"""Text labels (bone names, status lines) rasterised by Pillow into texture atlases, one row
per label; the last few sets of labels stay cached, as they rarely change between frames."""

from __future__ import annotations

from collections import OrderedDict

import moderngl
import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

#: How many different sets of labels keep their atlas textures.
CACHED_SETS = 16


class LabelAtlas:
    """Atlas textures of label sets, made on first use and kept for the most recent sets."""

    def __init__(self, ctx: moderngl.Context, font_size: int = 12) -> None:
        self.ctx = ctx
        self.font = ImageFont.load_default(size=font_size)
        self._sets: OrderedDict[tuple[str, ...], tuple[moderngl.Texture, NDArray, NDArray]] = (
            OrderedDict())

    def layout(self, texts: list[str]
               ) -> tuple[moderngl.Texture, NDArray[np.float32], NDArray[np.float32]]:
        """The atlas holding `texts`, and per label its pixel rectangle (0, 0, width,
        height) (N, 4) and its atlas coordinates (u0, v0, u1, v1) (N, 4)."""
        key = tuple(texts)
        if key in self._sets:
            self._sets.move_to_end(key)
        else:
            self._sets[key] = self._build(key)
            if len(self._sets) > CACHED_SETS:
                self._sets.popitem(last=False)[1][0].release()
        texture, rects, uvs = self._sets[key]
        return texture, rects.copy(), uvs.copy()

    def _build(self, texts: tuple[str, ...]
               ) -> tuple[moderngl.Texture, NDArray[np.float32], NDArray[np.float32]]:
        boxes = [self.font.getbbox(t or " ") for t in texts]
        widths = np.array([max(b[2], 1) + 2 for b in boxes])
        line = int(max(b[3] for b in boxes)) + 3
        image = Image.new("L", (int(widths.max()), line * len(texts)), 0)
        draw = ImageDraw.Draw(image)
        for k, t in enumerate(texts):
            draw.text((1, k * line + 1), t, fill=255, font=self.font)
        texture = self.ctx.texture(image.size, 1, image.tobytes())
        texture.filter = moderngl.NEAREST, moderngl.NEAREST
        w, h = image.size
        k = np.arange(len(texts))
        rects = np.stack([np.zeros(len(k)), np.zeros(len(k)), widths,
                          np.full(len(k), line)], 1).astype(np.float32)
        uvs = np.stack([np.zeros(len(k)), k * line / h, widths / w, (k + 1) * line / h],
                       1).astype(np.float32)
        return texture, rects, uvs

    def release(self) -> None:
        """Free every cached atlas texture."""
        for texture, _, _ in self._sets.values():
            texture.release()
        self._sets.clear()
