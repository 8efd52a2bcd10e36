"""Slot drawing (bones.render.slots) with hand-built draw lists: blend modes, two-colour tint,
premultiplied pages, draw order and untextured pages, checked pixel by pixel against colours
computed by hand, on both pygame-ce paths that draw them: moderngl off-screen (EGL) and the
software rasteriser."""

from __future__ import annotations

import os
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
pygame = pytest.importorskip("pygame")

from bones.render.slots import SlotFrame  # noqa: E402
from bones.skin.slot_geometry import Batch  # noqa: E402

SIZE = 64
BACKGROUND = (0.2, 0.4, 0.6)


def quad(x0, y0, x1, y1, color, blend="normal", page=None, dark=(0.0, 0.0, 0.0),
         uv=((0, 1), (1, 1), (1, 0), (0, 0))):
    """A draw list of one rectangle in pixels (y down), one colour, one batch."""
    return SimpleNamespace(
        positions=np.array([[x0, y1], [x1, y1], [x1, y0], [x0, y0]], np.float32),
        uv=np.array(uv, np.float32), colors=np.tile(np.float32(color), (4, 1)),
        dark=np.tile(np.float32(dark), (4, 1)), indices=np.array([0, 1, 2, 0, 2, 3], np.uint32),
        batches=(Batch(0, 6, -1 if page is None else page, blend),))


def page_atlas(tmp_path, pixels, premultiplied=False, name="page.png"):
    """An atlas (duck-typed like bones.skin.atlas.Atlas) of one page holding `pixels`."""
    from PIL import Image

    Image.fromarray(np.asarray(pixels, np.uint8)).save(tmp_path / name)
    page = SimpleNamespace(name=name, image_path=str(tmp_path / name), width=pixels.shape[1],
                           height=pixels.shape[0], filter="nearest",
                           premultiplied=premultiplied)
    return SimpleNamespace(pages=[page], regions=())


@pytest.fixture(params=["surface", "software"])
def painter(request):
    """Draws a frame onto a SIZE × SIZE pygame Surface cleared to BACKGROUND, returning its
    pixels (H, W, 3) in 0..1, top row first."""
    from bones.runtime.pygame import Renderer

    pygame.init()
    surface = pygame.Surface((SIZE, SIZE))
    if request.param == "surface":
        from bones.render import NoContextError, headless_context
        try:
            headless_context()
        except NoContextError as e:
            pytest.skip(f"no OpenGL context: {e}")
    r = Renderer(surface, mode=request.param)

    def draw(frame):
        r.draw_frame(frame, background=BACKGROUND)
        return pygame.surfarray.array3d(surface).transpose(1, 0, 2) / 255.0

    yield draw
    r.release()


def blend(mode, s_rgb, s_a, d):
    """The blend formulas written out: premultiplied source s_rgb · s_a over d."""
    s, d = np.asarray(s_rgb) * s_a, np.asarray(d)
    return {"normal": s + d * (1 - s_a), "additive": np.minimum(s + d, 1.0),
            "multiply": s * d + d * (1 - s_a), "screen": s + d * (1 - s)}[mode]


@pytest.mark.parametrize("mode", ["normal", "additive", "multiply", "screen"])
def test_blend_modes_match_their_formulas(painter, mode):
    frame = SlotFrame()
    frame.add(quad(8, 8, 56, 56, (1.0, 0.5, 0.25, 0.6), mode))
    img = painter(frame)
    expected = blend(mode, (1.0, 0.5, 0.25), 0.6, BACKGROUND)
    np.testing.assert_allclose(img[32, 32], expected, atol=1.5 / 255)
    np.testing.assert_allclose(img[2, 2], BACKGROUND, atol=1 / 255)


def test_draw_order_is_the_order_added(painter):
    red, blue = (1.0, 0.0, 0.0, 1.0), (0.0, 0.0, 1.0, 1.0)
    frame = SlotFrame()
    frame.add(quad(0, 0, 40, 40, red))
    frame.add(quad(20, 20, 64, 64, blue))
    img = painter(frame)
    np.testing.assert_allclose(img[30, 30], (0, 0, 1), atol=1 / 255)   # the overlap
    np.testing.assert_allclose(img[10, 10], (1, 0, 0), atol=1 / 255)
    assert len(frame.runs) == 1                         # same page, same blend: one call
    frame.clear()
    frame.add(quad(20, 20, 64, 64, blue))
    frame.add(quad(0, 0, 40, 40, red))
    np.testing.assert_allclose(painter(frame)[30, 30], (1, 0, 0), atol=1 / 255)


def test_two_colour_tint_maps_white_to_light_and_black_to_dark(painter, tmp_path):
    # a 4-texel page: white, black, mid grey, and half-transparent white
    pixels = np.array([[[255, 255, 255, 255], [0, 0, 0, 255]],
                       [[128, 128, 128, 255], [255, 255, 255, 128]]], np.uint8)
    atlas = page_atlas(tmp_path, pixels)
    light, dark = (1.0, 0.2, 0.0, 1.0), (0.0, 0.0, 1.0)
    frame = SlotFrame()
    # the page's top-left quarter (v = 0 is its top row) on the left half, and so on
    cells = {(0, 0): (0, 0, 32, 32), (1, 0): (32, 0, 64, 32), (0, 1): (0, 32, 32, 64),
             (1, 1): (32, 32, 64, 64)}
    for (cu, cv), (x0, y0, x1, y1) in cells.items():
        u0, u1, v0, v1 = cu / 2 + 0.1, cu / 2 + 0.4, cv / 2 + 0.1, cv / 2 + 0.4
        frame.add(quad(x0, y0, x1, y1, light, page=0, dark=dark,
                       uv=((u0, v1), (u1, v1), (u1, v0), (u0, v0))), atlas)
    img = painter(frame)

    def tinted(c, a):                   # D + (L - D) c, alpha a · L.a, blended normally
        rgb = np.asarray(dark) + (np.asarray(light[:3]) - dark) * c
        return rgb * a + np.asarray(BACKGROUND) * (1 - a)

    np.testing.assert_allclose(img[16, 16], tinted(1.0, 1.0), atol=1.5 / 255)
    np.testing.assert_allclose(img[16, 48], tinted(0.0, 1.0), atol=1.5 / 255)
    np.testing.assert_allclose(img[48, 16], tinted(128 / 255, 1.0), atol=1.5 / 255)
    np.testing.assert_allclose(img[48, 48], tinted(1.0, 128 / 255), atol=1.5 / 255)


def test_premultiplied_page_draws_like_its_straight_twin(painter, tmp_path):
    straight = np.array([[[255, 64, 0, 128]]], np.uint8)
    pm = straight.astype(np.float64)
    pm[..., :3] = np.round(pm[..., :3] * 128 / 255)
    a1 = page_atlas(tmp_path, straight, name="straight.png")
    a2 = page_atlas(tmp_path, pm.astype(np.uint8), premultiplied=True, name="pm.png")
    frame = SlotFrame()
    frame.add(quad(0, 0, 32, 64, (1, 1, 1, 1), page=0), a1)
    frame.add(quad(32, 0, 64, 64, (1, 1, 1, 1), page=0), a2)
    assert len(frame.runs) == 2                         # two pages: two calls
    img = painter(frame)
    expected = blend("normal", (1.0, 64 / 255, 0.0), 128 / 255, BACKGROUND)
    np.testing.assert_allclose(img[32, 16], expected, atol=2 / 255)
    np.testing.assert_allclose(img[32, 48], expected, atol=2 / 255)


def test_missing_page_draws_untextured_with_a_warning(painter, tmp_path):
    page = SimpleNamespace(name="gone.png", image_path=str(tmp_path / "gone.png"),
                           width=8, height=8, filter="linear", premultiplied=False)
    atlas = SimpleNamespace(pages=[page], regions=())
    frame = SlotFrame()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        frame.add(quad(0, 0, 64, 64, (0.0, 1.0, 0.0, 1.0), page=0), atlas)
    assert any("gone.png" in str(w.message) and "untextured" in str(w.message)
               for w in caught)
    np.testing.assert_allclose(painter(frame)[32, 32], (0, 1, 0), atol=1 / 255)


def test_frame_merges_runs_across_draw_lists_and_offsets_indices():
    frame = SlotFrame()
    for k in range(3):
        frame.add(quad(k, 0, k + 1, 1, (1, 1, 1, 1)), transform=np.array([[2, 0, 10],
                                                                          [0, 2, 0]]))
    assert [(r.first, r.count) for r in frame.runs] == [(0, 18)]
    np.testing.assert_array_equal(frame.indices[12:], [8, 9, 10, 8, 10, 11])
    np.testing.assert_allclose(frame.vertices[8, :2], (2 * 2 + 10, 2 * 1))
    frame.add(quad(0, 0, 1, 1, (1, 1, 1, 1), blend="additive"))
    assert [r.blend for r in frame.runs] == ["normal", "additive"]
    with pytest.raises(ValueError, match="blend mode"):
        frame.add(quad(0, 0, 1, 1, (1, 1, 1, 1), blend="overlay"))


@pytest.mark.parametrize("where", ["climbing", "absolute", "link"])
def test_a_page_outside_the_folder_is_not_read(tmp_path, where):
    from PIL import Image

    from bones.render.slots import page_pixels

    Image.fromarray(np.full((4, 4, 4), 200, np.uint8)).save(tmp_path / "secret.png")
    folder = tmp_path / "asset"
    folder.mkdir()
    image = {"climbing": "../secret.png", "absolute": str(tmp_path / "secret.png"),
             "link": "link.png"}[where]
    (folder / "link.png").symlink_to(tmp_path / "secret.png")
    page = SimpleNamespace(name="p", image_path=image)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert page_pixels(page, folder) is None
    assert any("drawn untextured" in str(w.message) for w in caught)
    # inside the folder the same picture is read
    Image.fromarray(np.full((4, 4, 4), 200, np.uint8)).save(folder / "own.png")
    assert page_pixels(SimpleNamespace(name="p", image_path="own.png"), folder).shape == (4, 4, 4)
    assert page_pixels(SimpleNamespace(name="p", image_path=""), folder) is None
