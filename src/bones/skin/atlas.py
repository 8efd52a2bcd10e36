"""Texture atlases: pages (images) and the named regions packed into them.

Each format's reader parses its own atlas file (Spine ``.atlas``, DragonBones ``_tex.json``)
into these classes; :func:`bones.skin.slot_geometry.draw_list` reads them to give every
vertex its page texture coordinates.

Pixels are those of the page as packed: x right, y down from the page's top-left corner.
Texture coordinates are normalised to the page, u right and v down (0, 0 the top-left
pixel corner: the image's first row, as PNG and glTF store it).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

#: Texture filters a page may ask for.
FILTERS = ("nearest", "linear", "mipmap")
#: Rotations (degrees, counter-clockwise) a region may be packed with.
ROTATIONS = (0, 90, 180, 270)


def _finite(value: object, what: str, low: float | None = None) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(x) or (low is not None and x < low):
        bound = f" >= {low}" if low is not None else ""
        raise ValueError(f"{what} must be a finite number{bound}, got {value!r}")
    return x


@dataclass(frozen=True)
class AtlasPage:
    """One image of an atlas.

    name: the page's name (its file name as the atlas gives it); image_path: where the image
    is, relative to the atlas file's folder (readers resolve it; renderers load it);
    width, height: the page size in pixels (> 0); filter: one of :data:`FILTERS`;
    premultiplied: whether the image's colours are premultiplied by alpha.
    """

    name: str
    image_path: str
    width: float
    height: float
    filter: str = "linear"
    premultiplied: bool = False

    def __post_init__(self) -> None:
        where = f"atlas page {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "image_path", str(self.image_path))
        for attr in ("width", "height"):
            value = _finite(getattr(self, attr), f"{where}: {attr}", 0.0)
            if value <= 0:
                raise ValueError(f"{where}: {attr} must be > 0 pixels, got {value}")
            object.__setattr__(self, attr, value)
        if self.filter not in FILTERS:
            raise ValueError(f"{where}: unknown filter {self.filter!r}; known: "
                             + ", ".join(FILTERS))
        object.__setattr__(self, "premultiplied", bool(self.premultiplied))


@dataclass(frozen=True, eq=False)
class AtlasRegion:
    """A named rectangle of a page holding one image, whitespace stripped and maybe turned.

    page: the :class:`AtlasPage` it lies on. x, y, width, height: the rectangle it occupies
    in the page, pixels as packed (a region turned by 90 or 270 degrees has its image's
    width and height swapped here). rotated_degrees: 0, 90, 180 or 270, how far the image
    was turned counter-clockwise (as seen on screen) when packed; a reader maps its
    format's flag onto this (a packer that turns images clockwise by 90 gives 270).
    offset_x, offset_y: the whitespace stripped from the image's left and bottom edges,
    pixels of the original image; original_width, original_height: the image's size before
    stripping (None: the packed size, unturned).
    """

    name: str
    page: AtlasPage
    x: float
    y: float
    width: float
    height: float
    rotated_degrees: int = 0
    offset_x: float = 0.0
    offset_y: float = 0.0
    original_width: float | None = None
    original_height: float | None = None

    def __post_init__(self) -> None:
        where = f"atlas region {self.name!r}"
        object.__setattr__(self, "name", str(self.name))
        if not isinstance(self.page, AtlasPage):
            raise ValueError(f"{where}: page must be an AtlasPage, got "
                             f"{type(self.page).__name__}")
        for attr, low in (("x", 0.0), ("y", 0.0), ("width", 0.0), ("height", 0.0),
                          ("offset_x", 0.0), ("offset_y", 0.0)):
            object.__setattr__(self, attr, _finite(getattr(self, attr), f"{where}: {attr}",
                                                   low))
        if self.rotated_degrees not in ROTATIONS or isinstance(self.rotated_degrees, bool):
            raise ValueError(f"{where}: rotated_degrees must be one of {ROTATIONS}, got "
                             f"{self.rotated_degrees!r}")
        object.__setattr__(self, "rotated_degrees", int(self.rotated_degrees))
        packed_w, packed_h = self.packed_size
        for attr, packed, offset in (("original_width", packed_w, self.offset_x),
                                     ("original_height", packed_h, self.offset_y)):
            value = getattr(self, attr)
            value = packed + offset if value is None else _finite(value, f"{where}: {attr}",
                                                                   0.0)
            if value < packed + offset - 1e-9 * max(value, 1.0):
                raise ValueError(f"{where}: {attr} {value} is less than the packed image "
                                 f"({packed}) plus its offset ({offset})")
            object.__setattr__(self, attr, value)
        if self.x + self.width > self.page.width + 1e-9 * self.page.width \
                or self.y + self.height > self.page.height + 1e-9 * self.page.height:
            raise ValueError(f"{where}: rectangle x {self.x}, y {self.y}, {self.width} x "
                             f"{self.height} leaves page {self.page.name!r} "
                             f"({self.page.width} x {self.page.height})")

    @property
    def packed_size(self) -> tuple[float, float]:
        """(width, height) of the stripped image upright (unturned), pixels."""
        if self.rotated_degrees in (90, 270):
            return self.height, self.width
        return self.width, self.height

    @cached_property
    def uv(self) -> NDArray[np.float64]:
        """(4, 2) page texture coordinates of the stripped image's corners, upright order:
        bottom-left, bottom-right, top-right, top-left (the corner order of a region
        attachment's quad). Read-only."""
        u0, v0 = self.x / self.page.width, self.y / self.page.height
        u1, v1 = (self.x + self.width) / self.page.width, (self.y + self.height) / self.page.height
        # the rectangle's corners on the page, in the same (counter-clockwise) order
        page = np.array([[u0, v1], [u1, v1], [u1, v0], [u0, v0]])
        # turning the image counter-clockwise by 90 moves each corner one place on
        turn = self.rotated_degrees // 90
        out = page[(np.arange(4) + turn) % 4]
        out.setflags(write=False)
        return out

    def image_uv(self, uv: NDArray[np.float64]) -> NDArray[np.float64]:
        """Page texture coordinates (..., 2) of points given in the original image's own
        texture coordinates uv (..., 2) (0..1 over the unstripped image, u right, v down):
        how mesh attachments' coordinates reach the page."""
        packed_w, packed_h = self.packed_size
        px = uv[..., 0] * self.original_width - self.offset_x
        top = self.original_height - packed_h - self.offset_y
        py = uv[..., 1] * self.original_height - top
        s = px / packed_w if packed_w else np.zeros_like(px)
        t = py / packed_h if packed_h else np.zeros_like(py)
        corners = self.uv            # BL, BR, TR, TL: TL is (s, t) = (0, 0)
        tl, tr, bl = corners[3], corners[2], corners[0]
        return tl + s[..., None] * (tr - tl) + t[..., None] * (bl - tl)


@dataclass(frozen=True, eq=False)
class Atlas:
    """Pages and the regions on them. Region names are unique (attachments find their
    image by name: :meth:`region`); page names are unique; every region's page is one of
    `pages`."""

    pages: tuple[AtlasPage, ...]
    regions: tuple[AtlasRegion, ...] = field(default=())

    def __init__(self, pages: Iterable[AtlasPage], regions: Iterable[AtlasRegion] = ()
                 ) -> None:
        object.__setattr__(self, "pages", tuple(pages))
        object.__setattr__(self, "regions", tuple(regions))
        index: dict[int, int] = {}
        names: set[str] = set()
        for i, p in enumerate(self.pages):
            if not isinstance(p, AtlasPage):
                raise ValueError(f"atlas page {i} is a {type(p).__name__}, not an AtlasPage")
            if p.name in names:
                raise ValueError(f"atlas page {i}: a second page named {p.name!r}")
            names.add(p.name)
            index[id(p)] = i
        by_name: dict[str, AtlasRegion] = {}
        for r in self.regions:
            if not isinstance(r, AtlasRegion):
                raise ValueError(f"atlas region {r!r} is not an AtlasRegion")
            if r.name in by_name:
                raise ValueError(f"atlas region {r.name!r} is named twice")
            if id(r.page) not in index:
                raise ValueError(f"atlas region {r.name!r}: its page {r.page.name!r} is not "
                                 "one of the atlas's pages")
            by_name[r.name] = r
        object.__setattr__(self, "_by_name", by_name)
        object.__setattr__(self, "_page_index", index)

    def region(self, name: str) -> AtlasRegion | None:
        """The region called `name`, or None."""
        return self._by_name.get(name)  # type: ignore[attr-defined]

    def page_index(self, region: AtlasRegion) -> int:
        """The index in :attr:`pages` of the region's page."""
        return self._page_index[id(region.page)]  # type: ignore[attr-defined]

    def __repr__(self) -> str:
        return f"Atlas({len(self.pages)} pages, {len(self.regions)} regions)"
