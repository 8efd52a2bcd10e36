"""Atlas regions: texture coordinates of turned and stripped regions, checked by packing a
real image into a page (NumPy's rot90 turns it) and reading the page back at those
coordinates."""

from __future__ import annotations

import numpy as np
import pytest

from bones.skin import Atlas, AtlasPage, AtlasRegion

W, H = 64, 48


def image(width: int, height: int) -> np.ndarray:
    """An upright (height, width) image whose every pixel is unique: value = row * 1000 +
    column."""
    rows, cols = np.mgrid[0:height, 0:width]
    return (rows * 1000 + cols).astype(np.int64)


def pack(img: np.ndarray, degrees: int, x: int, y: int) -> tuple[np.ndarray, int, int]:
    """A W x H page with `img` turned counter-clockwise by `degrees` at (x, y), and the
    packed rectangle's size."""
    turned = np.rot90(img, degrees // 90)
    page = np.full((H, W), -1, dtype=np.int64)
    page[y: y + turned.shape[0], x: x + turned.shape[1]] = turned
    return page, turned.shape[1], turned.shape[0]


def read(page: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """The page's pixels at texture coordinates uv (..., 2) (u right, v down)."""
    col = np.floor(uv[..., 0] * W).astype(int)
    row = np.floor(uv[..., 1] * H).astype(int)
    return page[row, col]


@pytest.mark.parametrize("degrees", [0, 90, 180, 270])
def test_corner_uv_of_turned_regions(degrees):
    img = image(12, 7)
    page_img, w, h = pack(img, degrees, 20, 9)
    page = AtlasPage("p", "p.png", W, H)
    region = AtlasRegion("r", page, 20, 9, w, h, degrees)
    assert region.packed_size == (12, 7)
    uv = region.uv
    centre = uv.mean(axis=0)
    # corners pulled a little toward the middle land on the image's corner pixels
    inside = uv + (centre - uv) * 0.02
    got = read(page_img, inside)
    # bottom-left, bottom-right, top-right, top-left of the upright image
    want = [img[-1, 0], img[-1, -1], img[0, -1], img[0, 0]]
    np.testing.assert_array_equal(got, want)


def test_turned_uv_by_hand():
    page = AtlasPage("p", "p.png", 64, 64)
    r = AtlasRegion("r", page, 0, 0, 16, 32, 90)
    # turned counter-clockwise: the image's bottom-left corner is the page's bottom-right
    np.testing.assert_array_equal(r.uv, [[0.25, 0.5], [0.25, 0.0], [0.0, 0.0], [0.0, 0.5]])
    upright = AtlasRegion("u", page, 16, 32, 16, 32)
    np.testing.assert_array_equal(upright.uv, [[0.25, 1.0], [0.5, 1.0], [0.5, 0.5],
                                               [0.25, 0.5]])


@pytest.mark.parametrize("degrees", [0, 90, 180, 270])
def test_image_uv_maps_points_of_stripped_images(degrees):
    full = image(20, 15)
    left, bottom, right, top = 3, 2, 4, 1           # whitespace stripped on each side
    packed = full[top: 15 - bottom, left: 20 - right]
    page_img, w, h = pack(packed, degrees, 5, 30)
    page = AtlasPage("p", "p.png", W, H)
    region = AtlasRegion("r", page, 5, 30, w, h, degrees, offset_x=left, offset_y=bottom,
                         original_width=20, original_height=15)
    rows, cols = np.mgrid[top: 15 - bottom, left: 20 - right]
    uv = np.stack([(cols + 0.5) / 20, (rows + 0.5) / 15], axis=-1)   # pixel centres
    np.testing.assert_array_equal(read(page_img, region.image_uv(uv)), full[rows, cols])


def test_defaults_and_look_up():
    page = AtlasPage("p", "p.png", 64, 64)
    r = AtlasRegion("r", page, 0, 0, 16, 32, 270)
    assert (r.original_width, r.original_height) == (32, 16)
    other = AtlasPage("q", "q.png", 8, 8)
    s = AtlasRegion("s", other, 0, 0, 8, 8)
    atlas = Atlas([page, other], [r, s])
    assert atlas.region("s") is s and atlas.region("t") is None
    assert atlas.page_index(s) == 1 and atlas.page_index(r) == 0


@pytest.mark.parametrize("make, message", [
    (lambda p: AtlasPage("p", "p.png", 0, 10), "atlas page 'p': width must be > 0"),
    (lambda p: AtlasPage("p", "p.png", 10, 10, filter="cubic"), "unknown filter 'cubic'"),
    (lambda p: AtlasRegion("r", p, 0, 0, 8, 8, 45), "rotated_degrees must be one of"),
    (lambda p: AtlasRegion("r", p, 0, 0, 8, 8, True), "rotated_degrees must be one of"),
    (lambda p: AtlasRegion("r", p, 60, 0, 8, 8), "leaves page 'p'"),
    (lambda p: AtlasRegion("r", p, -1, 0, 8, 8), "x must be a finite number >= 0"),
    (lambda p: AtlasRegion("r", p, 0, 0, 8, 8, offset_x=2, original_width=9),
     "original_width 9.0 is less than the packed image"),
    (lambda p: AtlasRegion("r", "p", 0, 0, 8, 8), "page must be an AtlasPage"),
])
def test_bad_atlas_input(make, message):
    with pytest.raises(ValueError, match=message):
        make(AtlasPage("p", "p.png", 64, 64))


def test_bad_atlases():
    p = AtlasPage("p", "p.png", 64, 64)
    with pytest.raises(ValueError, match="atlas page 1: a second page named 'p'"):
        Atlas([p, AtlasPage("p", "x.png", 8, 8)])
    with pytest.raises(ValueError, match="atlas region 'r' is named twice"):
        Atlas([p], [AtlasRegion("r", p, 0, 0, 1, 1), AtlasRegion("r", p, 0, 0, 1, 1)])
    stray = AtlasPage("q", "q.png", 8, 8)
    with pytest.raises(ValueError, match="its page 'q' is not one of the atlas's pages"):
        Atlas([p], [AtlasRegion("r", stray, 0, 0, 1, 1)])
