"""Writers read back: GIF, MP4, PNG sequences and sprite sheets, from synthetic frames (no
OpenGL), and their argument checks."""

from __future__ import annotations

import json

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from bones.render import export


def frames(n: int, w: int = 64, h: int = 48) -> list[np.ndarray]:
    """n frames: a white square moving right over a dark blue background; frame k's square
    starts at x = 4k."""
    out = []
    for k in range(n):
        f = np.zeros((h, w, 4), np.uint8)
        f[..., 2], f[..., 3] = 90, 255
        f[10:26, 4 * k:4 * k + 16, :3] = 255
        out.append(f)
    return out


def test_gif_reads_back_with_every_frame_its_size_delay_and_colours(tmp_path):
    path = export.write_gif(tmp_path / "a.gif", iter(frames(9)), fps=20)
    with Image.open(path) as im:
        assert im.n_frames == 9 and im.size == (64, 48)
        assert im.info["duration"] == 50 and im.info["loop"] == 0
        for k in range(9):
            im.seek(k)
            rgb = np.asarray(im.convert("RGB")).astype(int)
            assert np.abs(rgb[18, 4 * k + 8] - [255, 255, 255]).max() <= 8
            assert np.abs(rgb[40, 60] - [0, 0, 90]).max() <= 8


def test_mp4_reads_back_as_h264_with_every_frame_and_its_size(tmp_path):
    path = export.write_mp4(tmp_path / "a.mp4", iter(frames(12)), fps=24, size=(64, 48))
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    got = [np.frombuffer(f, np.uint8).reshape(48, 64, 3) for f in reader]
    assert meta["size"] == (64, 48) and meta["codec"].startswith("h264")
    assert abs(meta["fps"] - 24) < 0.01
    assert len(got) == 12
    assert np.abs(got[5][18, 28].astype(int) - 255).max() < 40     # the square, at 4·5+8
    assert np.abs(got[5][40, 60].astype(int) - [0, 0, 90]).max() < 40


def test_mp4_of_an_odd_size_is_padded_to_even(tmp_path):
    path = export.write_mp4(tmp_path / "odd.mp4", iter(frames(3, 63, 47)), fps=10,
                            size=(63, 47))
    reader = imageio_ffmpeg.read_frames(str(path))
    assert next(reader)["size"] == (64, 48)
    assert sum(1 for _ in reader) == 3


def test_sprite_sheet_rectangles_cut_the_frames_back_out_of_the_atlas(tmp_path):
    src = frames(7)
    json_path, png_path = export.write_sprite_sheet(tmp_path / "walk.json", iter(src), 12,
                                                    name="walk")
    doc = json.loads(json_path.read_text())
    atlas = np.asarray(Image.open(png_path))
    assert doc["meta"]["image"] == "walk.png" and doc["meta"]["frameCount"] == 7
    assert atlas.shape == (doc["meta"]["size"]["h"], doc["meta"]["size"]["w"], 4)
    names = sorted(doc["frames"])
    assert names[0] == "walk_0000" and len(names) == 7
    for k, name in enumerate(names):
        r = doc["frames"][name]["frame"]
        assert np.array_equal(atlas[r["y"]:r["y"] + r["h"], r["x"]:r["x"] + r["w"]], src[k])
        assert doc["frames"][name]["duration"] == pytest.approx(1000 / 12, abs=1e-3)


def test_png_sequence_is_numbered_beside_the_name(tmp_path):
    paths = export.write_png_sequence(tmp_path / "run.png", iter(frames(3)), 3)
    assert [p.name for p in paths] == ["run_0000.png", "run_0001.png", "run_0002.png"]
    assert np.array_equal(np.asarray(Image.open(paths[2])), frames(3)[2])


@pytest.mark.parametrize("name,kind", [("a.png", "png"), ("a.GIF", "gif"), ("a.mp4", "mp4"),
                                       ("a.json", "sheet")])
def test_output_kind_from_the_suffix(name, kind):
    assert export.output_kind(name) == kind


@pytest.mark.parametrize("name", ["a.webm", "a", "a.jpg.txt"])
def test_unknown_suffix_is_refused_naming_the_known_ones(name):
    with pytest.raises(ValueError, match=r"unknown output suffix.*\.gif"):
        export.output_kind(name)


@pytest.mark.parametrize("fps", [0, -1, float("nan"), float("inf")])
def test_fps_must_be_positive(fps):
    with pytest.raises(ValueError, match="fps"):
        export.check_fps(fps)


@pytest.mark.parametrize("fps,kind,message", [
    (0.001, "gif", "fps 0.001 is too slow for a GIF: a frame would last 1000 s"),
    (1e-9, "gif", "a GIF frame lasts at most 655.35 s"),
    (0.0015258, "gif", "too slow for a GIF"),
    (0.0009, "mp4", "fps 0.0009 is too slow for an MP4"),
    (1e-9, "mp4", "MP4s are written at fps 0.001 or more"),
    (5e-324, "sheet", "is too small"),
    (5e-324, "png", "is too small"),
])
def test_fps_too_slow_for_the_kind_is_refused(fps, kind, message):
    with pytest.raises(ValueError, match=message):
        export.check_fps(fps, kind)


@pytest.mark.parametrize("fps,kind", [(0.00153, "gif"), (0.001, "mp4"), (1e-9, "png"),
                                      (1e-9, "sheet"), (1e-9, None)])
def test_slow_fps_a_kind_can_store_is_kept(fps, kind):
    assert export.check_fps(fps, kind) == fps


def test_slow_gif_and_mp4_at_their_limits_read_back(tmp_path):
    path = export.write_gif(tmp_path / "slow.gif", iter(frames(2)), fps=0.00153)
    with Image.open(path) as im:
        assert im.n_frames == 2 and im.info["duration"] == 653590     # round(100/fps) cs
    path = export.write_mp4(tmp_path / "slow.mp4", iter(frames(3)), fps=0.001, size=(64, 48))
    reader = imageio_ffmpeg.read_frames(str(path))
    assert next(reader)["duration"] == pytest.approx(3000) and sum(1 for _ in reader) == 3


def test_writers_refuse_fps_their_format_cannot_store_before_reading_a_frame(tmp_path):
    def never():
        raise AssertionError("a frame was asked for")
        yield

    with pytest.raises(ValueError, match="too slow for a GIF"):
        export.write_gif(tmp_path / "a.gif", never(), fps=0.001)
    with pytest.raises(ValueError, match="too slow for an MP4"):
        export.write_mp4(tmp_path / "a.mp4", never(), fps=1e-9, size=(8, 8))
    assert list(tmp_path.iterdir()) == []


def test_gif_refuses_a_still_stretch_longer_than_one_gif_frame_can_last(tmp_path):
    # 3 identical frames of 500 s each are stored as one frame of 1500 s: too long
    with pytest.raises(ValueError, match="frames 0 to 2 are identical, 1500 s"):
        export.write_gif(tmp_path / "still.gif", iter(frames(1) * 3), fps=0.002)
    assert list(tmp_path.iterdir()) == []
    path = export.write_gif(tmp_path / "ok.gif", iter(frames(1) * 3 + frames(2)[1:]),
                            fps=0.005)             # 3 x 200 s = 600 s still fits
    with Image.open(path) as im:
        assert im.n_frames == 2 and im.info["duration"] == 600000


def test_output_folder_must_exist(tmp_path):
    assert export.check_output_folder(tmp_path / "a.gif") == tmp_path
    assert str(export.check_output_folder("a.gif")) == "."
    missing = tmp_path / "nodir" / "x.gif"
    with pytest.raises(ValueError, match=f"{missing}: cannot write there: no folder"):
        export.check_output_folder(missing)
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="file is not a folder"):
        export.check_output_folder(tmp_path / "file" / "x.gif")
    from bones.render.frames import export_animation
    from bones.samples import animated_human

    with pytest.raises(ValueError, match="cannot write there"):     # before any rendering
        export_animation(animated_human(), missing)


def test_writers_leave_no_file_when_there_are_no_frames(tmp_path):
    for write in (lambda p: export.write_gif(p, iter([]), 10),
                  lambda p: export.write_mp4(p, iter([]), 10, (8, 8))):
        with pytest.raises(ValueError, match="no frames"):
            write(tmp_path / "x.out")
    assert list(tmp_path.iterdir()) == []


def test_gif_palette_holds_colours_that_only_appear_in_later_frames(tmp_path):
    src = [np.zeros((16, 16, 4), np.uint8) for _ in range(10)]
    for k, f in enumerate(src):
        f[..., 3] = 255
        f[15, k, :3] = 255                             # each frame differs from the last
    src[9][:8, :, :3] = (255, 40, 0)                   # orange only in the last frame
    path = export.write_gif(tmp_path / "late.gif", iter(src), fps=10)
    with Image.open(path) as im:
        im.seek(9)
        assert np.abs(np.asarray(im.convert("RGB"))[2, 2].astype(int) - (255, 40, 0)).max() < 12


def test_gif_stores_a_still_stretch_once_with_its_delays_summed(tmp_path):
    still = frames(1) * 4 + frames(2)[1:]
    path = export.write_gif(tmp_path / "still.gif", iter(still), fps=10)
    with Image.open(path) as im:
        delays = []
        for k in range(im.n_frames):
            im.seek(k)
            delays.append(im.info["duration"])
    assert delays == [400, 100]                        # 5 frames of 0.1 s in all


def test_a_frame_source_that_fails_midway_leaves_no_mp4_and_no_temporary(tmp_path):
    def failing():
        yield from frames(2)
        raise RuntimeError("renderer lost")

    with pytest.raises(RuntimeError, match="renderer lost"):
        export.write_mp4(tmp_path / "a.mp4", failing(), 10, (64, 48))
    assert list(tmp_path.iterdir()) == []
    assert "ffmpeg" not in " ".join(_child_commands())     # the encoder was ended


def _child_commands() -> list[str]:
    """Command names of this process's live child processes (Linux /proc; empty elsewhere)."""
    import os
    from pathlib import Path

    kids = " ".join(p.read_text() for p in Path(f"/proc/{os.getpid()}/task").glob("*/children")
                    if p.exists()).split()
    names = []
    for pid in kids:
        stat = Path(f"/proc/{pid}/stat")
        if stat.exists() and stat.read_text().split()[2] != "Z":
            names.append(Path(f"/proc/{pid}/comm").read_text().strip())
    return names


def gif_delays(path) -> list[int]:
    """Every stored frame's delay in milliseconds, read back with Pillow."""
    with Image.open(path) as im:
        delays = []
        for k in range(im.n_frames):
            im.seek(k)
            delays.append(im.info["duration"])
    return delays


@pytest.mark.parametrize("fps,n", [(30, 30), (30, 45), (24, 24), (7, 10), (12.5, 5),
                                   (60, 60), (100, 50), (144, 30)])
def test_a_gif_lasts_as_long_as_its_frames_do(fps, n, tmp_path):
    path = export.write_gif(tmp_path / "t.gif", iter(frames(n, w=4 * n + 16)), fps=fps)
    delays = gif_delays(path)
    # n frames at fps last n / fps seconds: that, to the centisecond GIF counts in
    assert sum(delays) == round(100 * n / fps) * 10
    assert min(delays) >= 20                           # browsers slow shorter frames down
    if fps <= 50:
        assert len(delays) == n
        assert set(delays) <= {10 * (100 // fps), 10 * (100 // fps + 1)}
    else:
        assert len(delays) == round(100 * n / fps) // 2    # a frame every 2 cs


def test_at_30_fps_the_rounding_is_spread_over_the_frames():
    shown, delays = export.gif_timing(9, 30)
    assert shown.tolist() == list(range(9))
    assert delays.tolist() == [3, 4, 3, 3, 4, 3, 3, 4, 3]       # 30 cs: 0.3 s


def test_above_50_fps_a_gif_shows_the_frame_current_every_2_cs():
    shown, delays = export.gif_timing(12, 60)       # frames begin at 0, 2, 3, 5, 7, 8, ... cs
    assert delays.tolist() == [2] * 10
    starts = np.round(np.arange(12) * 100 / 60)
    for at, k in zip(np.arange(0, 20, 2), shown, strict=True):
        assert starts[k] <= at < (starts[k + 1] if k + 1 < 12 else 20)


@pytest.mark.parametrize("fps,n", [(1000, 2), (150, 1), (50, 1)])
def test_an_animation_shorter_than_a_gif_frame_is_one_frame_of_2_cs(fps, n, tmp_path):
    path = export.write_gif(tmp_path / "blink.gif", iter(frames(n)), fps=fps)
    assert gif_delays(path) == [20]
