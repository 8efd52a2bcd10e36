"""The Numba kernel of :mod:`bones.runtime.raster`: textured, tinted triangles blended into
8-bit pixels. Blend codes are indices into :data:`bones.render.slots.BLEND_MODES` (normal,
additive, multiply, screen); the formulas are those of :mod:`bones.render.slots`."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def _edge(ax, ay, bx, by, px, py):
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@nb.njit(cache=True, nogil=True)
def rasterize(vertices, indices, runs, tex, meta, rgb, alpha, has_alpha):
    """Draw runs (R, 4) of (first index, count, page or -1, blend code) of triangles
    indices (M,) into vertices (N, 11) (x, y pixels; u, v; light RGBA; dark RGB) over the
    pixels rgb (W, H, 3) uint8 (pygame's surfarray order) and, where has_alpha, alpha
    (W, H). tex: every page's RGBA bytes; meta (P, 4): offset, width, height,
    premultiplied (width 0: white texels)."""
    width, height = rgb.shape[0], rgb.shape[1]
    inv = np.float32(1.0 / 255.0)
    for r in range(runs.shape[0]):
        first, count, page, blend = runs[r, 0], runs[r, 1], runs[r, 2], runs[r, 3]
        tw = th = 0
        off = 0
        pm = False
        if page >= 0:
            off, tw, th, pm = meta[page, 0], meta[page, 1], meta[page, 2], meta[page, 3] != 0
        for t in range(first, first + count - 2, 3):
            i0, i1, i2 = indices[t], indices[t + 1], indices[t + 2]
            x0, y0 = vertices[i0, 0], vertices[i0, 1]
            x1, y1 = vertices[i1, 0], vertices[i1, 1]
            x2, y2 = vertices[i2, 0], vertices[i2, 1]
            area = _edge(x0, y0, x1, y1, x2, y2)
            if area == 0.0:
                continue
            lo_x = max(int(np.floor(min(x0, x1, x2))), 0)
            hi_x = min(int(np.ceil(max(x0, x1, x2))), width - 1)
            lo_y = max(int(np.floor(min(y0, y1, y2))), 0)
            hi_y = min(int(np.ceil(max(y0, y1, y2))), height - 1)
            inv_area = np.float32(1.0) / area
            for py in range(lo_y, hi_y + 1):
                cy = np.float32(py + 0.5)
                for px in range(lo_x, hi_x + 1):
                    cx = np.float32(px + 0.5)
                    b0 = _edge(x1, y1, x2, y2, cx, cy) * inv_area
                    b1 = _edge(x2, y2, x0, y0, cx, cy) * inv_area
                    b2 = _edge(x0, y0, x1, y1, cx, cy) * inv_area
                    if b0 < 0.0 or b1 < 0.0 or b2 < 0.0:
                        continue
                    ta = tr = tg = tb = np.float32(1.0)
                    if tw > 0:
                        u = b0 * vertices[i0, 2] + b1 * vertices[i1, 2] + b2 * vertices[i2, 2]
                        v = b0 * vertices[i0, 3] + b1 * vertices[i1, 3] + b2 * vertices[i2, 3]
                        sx = min(max(int(u * tw), 0), tw - 1)
                        sy = min(max(int(v * th), 0), th - 1)
                        k = off + 4 * (sy * tw + sx)
                        ta = tex[k + 3] * inv
                        tr, tg, tb = tex[k] * inv, tex[k + 1] * inv, tex[k + 2] * inv
                        if not pm:
                            tr, tg, tb = tr * ta, tg * ta, tb * ta
                    la = b0 * vertices[i0, 7] + b1 * vertices[i1, 7] + b2 * vertices[i2, 7]
                    sa = ta * la
                    src = (tr, tg, tb)
                    for c in range(3):
                        light = (b0 * vertices[i0, 4 + c] + b1 * vertices[i1, 4 + c]
                                 + b2 * vertices[i2, 4 + c])
                        dark = (b0 * vertices[i0, 8 + c] + b1 * vertices[i1, 8 + c]
                                + b2 * vertices[i2, 8 + c])
                        s = (dark * (ta - src[c]) + light * src[c]) * la
                        d = rgb[px, py, c] * inv
                        if blend == 0:
                            d = s + d * (1.0 - sa)
                        elif blend == 1:
                            d = s + d
                        elif blend == 2:
                            d = s * d + d * (1.0 - sa)
                        else:
                            d = s + d * (1.0 - s)
                        rgb[px, py, c] = np.uint8(min(max(d, 0.0), 1.0) * 255.0 + 0.5)
                    if has_alpha:
                        da = alpha[px, py] * inv
                        alpha[px, py] = np.uint8(min(sa + da * (1.0 - sa), 1.0) * 255.0 + 0.5)
