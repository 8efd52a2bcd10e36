"""``bones render`` and ``bones demo`` end to end, and their refusals before any work."""

from __future__ import annotations

import json

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

import bones.cli.render as render_cli
from bones.cli import main
from bones.samples import animated_human
from render_support import headless

from conftest import data_file


@pytest.fixture
def walker(monkeypatch):
    """`bones render` opening the built-in walker whatever FILE says."""
    headless((8, 8))                       # skip where no context opens
    monkeypatch.setattr(render_cli, "open_asset", lambda args: animated_human())
    return "walker.json"


@pytest.mark.parametrize("args,message", [
    (["-o", "x.webm"], "unknown output suffix '.webm'"),
    (["-o", "x.gif", "--size", "0x100"], "--size must be between"),
    (["-o", "x.gif", "--size", "big"], "--size must be WIDTHxHEIGHT"),
    (["-o", "x.mp4", "--fps", "0"], "fps must be a positive number"),
    (["-o", "x.gif", "--fps", "0.001"], "fps 0.001 is too slow for a GIF"),
    (["-o", "x.gif", "--fps", "1e-9"], "a GIF frame lasts at most 655.35 s"),
    (["-o", "x.mp4", "--fps", "1e-9"], "fps 1e-09 is too slow for an MP4"),
    (["-o", "x.gif", "--onion", "-1"], "--onion must be 0 to 100 ghost frames"),
    (["-o", "x.gif", "--onion", "101"], "--onion must be 0 to 100 ghost frames"),
    (["-o", "x.gif", "--size", "16385x10"], "--size must be between 1x1 and 16384x16384"),
    (["-o", "x.gif", "--size", "10000x10000"], "--size 10000x10000 is 100 Mpx; at most 67 Mpx"),
    (["-o", "x.gif", "--time", "nan"], "argument --time: invalid finite number value"),
])
def test_bad_arguments_are_refused_before_the_file_is_even_read(args, message, capsys,
                                                                 tmp_path):
    status = main(["render", str(tmp_path / "missing.txt"), *args])
    err = capsys.readouterr().err
    assert status == 2 and message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_a_missing_output_folder_is_refused_before_the_file_is_even_read(capsys, tmp_path):
    out = tmp_path / "nodir" / "x.gif"
    status = main(["render", str(tmp_path / "missing.txt"), "-o", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert err == f"bones: error: {out}: cannot write there: no folder {out.parent}\n"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("camera", ["auto", "30,10"])
def test_an_absurd_frame_count_is_refused_before_any_rendering(camera, capsys, tmp_path,
                                                               monkeypatch):
    def render_frames(*args, **kwargs):
        raise AssertionError("rendering started")

    monkeypatch.setattr("bones.render.frames.render_frames", render_frames)
    fox = data_file("gltf", "Fox.glb")
    out = tmp_path / "big.gif"
    status = main(["render", str(fox), "--fps", "1e9", f"--camera={camera}", "-o", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert "fps 1e+09 over the clip's 3.41667 s makes 3,416,666,746 frames" in err
    assert "at most 100,000 are rendered" in err
    assert list(tmp_path.iterdir()) == []


def test_no_egl_says_what_to_install_in_one_line_and_exits_2(monkeypatch, capsys, tmp_path):
    import moderngl

    from bones.render import context

    def broken(*args, **kwargs):
        raise Exception("libEGL.so.1: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_context", broken)
    monkeypatch.setattr(context, "_shared", None)
    star = data_file("gpwiki", "starSkel.txt")
    status = main(["render", str(star), "-o", str(tmp_path / "star.png")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("bones: error: no headless OpenGL context") and err.count("\n") == 1
    assert "libegl1 libgl1 libgl1-mesa-dri" in err and "Traceback" not in err
    assert not (tmp_path / "star.png").exists()


def test_one_png_of_the_star_in_the_tutorial_view(tmp_path, capsys):
    headless((8, 8))
    out = tmp_path / "star.png"
    assert main(["render", str(data_file("gpwiki", "starSkel.txt")), "--camera", "tutorial",
                 "--size", "200x100", "-o", str(out)]) == 0
    image = np.asarray(Image.open(out))
    assert image.shape == (100, 200, 4)
    assert image[50, 100:140, 1].max() > 150         # arm One along +x from the centre
    assert "wrote 1 frame of 200x100" in capsys.readouterr().out


def test_gif_of_a_clip_has_duration_times_fps_frames(walker, tmp_path):
    out = tmp_path / "walk.gif"
    assert main(["render", walker, "--fps", "12", "--size", "96x80", "-o", str(out)]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 12 and im.size == (96, 80)


def test_mp4_of_a_clip_reads_back_with_its_frame_count_and_size(walker, tmp_path):
    out = tmp_path / "walk.mp4"
    assert main(["render", walker, "--fps", "15", "--size", "96x80", "--onion", "2",
                 "--grid", "-o", str(out)]) == 0
    reader = imageio_ffmpeg.read_frames(str(out))
    assert next(reader)["size"] == (96, 80)
    assert sum(1 for _ in reader) == 15


def test_png_sequence_and_sprite_sheet_of_a_clip(walker, tmp_path):
    assert main(["render", walker, "--fps", "4", "--size", "40x40", "-o",
                 str(tmp_path / "w.png")]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"w_000{k}.png" for k in range(4)]
    assert main(["render", walker, "--fps", "5", "--size", "40x30", "--transparent",
                 "--sheet", "-o", str(tmp_path / "sheet.png")]) == 0
    doc = json.loads((tmp_path / "sheet.json").read_text())
    assert len(doc["frames"]) == 5 and doc["meta"]["clip"] == "walk"
    atlas = np.asarray(Image.open(tmp_path / "sheet.png"))
    assert atlas.shape == (60, 120, 4) and atlas[0, 0, 3] == 0


def test_one_frame_at_a_time_and_unknown_clip_or_bone(walker, tmp_path, capsys):
    out = tmp_path / "t.png"
    assert main(["render", walker, "--time", "0.25", "--names", "--select", "Head", "-o",
                 str(out)]) == 0
    assert Image.open(out).size == (400, 400)
    assert main(["render", walker, "--clip", "run", "-o", str(out)]) == 2
    assert "no clip named 'run'" in capsys.readouterr().err
    assert main(["render", walker, "--select", "Tail", "-o", str(out)]) == 2
    assert "no bone named 'Tail'" in capsys.readouterr().err
    for camera in ("1,2", "-inf,100,-100,100"):
        assert main(["render", walker, f"--camera={camera}", "-o", str(out)]) == 2
        assert "--camera must be" in capsys.readouterr().err


def test_demo_renders_the_walker_to_gif_and_mp4(tmp_path, capsys):
    headless((8, 8))
    assert main(["demo", "--output-dir", str(tmp_path), "--size", "64x64"]) == 0
    out = capsys.readouterr().out
    assert str(tmp_path / "walk.gif") in out and str(tmp_path / "walk.mp4") in out
    with Image.open(tmp_path / "walk.gif") as im:
        assert im.n_frames == 30
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "walk.mp4"))
    assert next(reader)["size"] == (64, 64) and sum(1 for _ in reader) == 30


def test_quads_give_a_skeleton_file_the_tutorials_rigid_body(tmp_path, capsys):
    headless((8, 8))
    human = str(data_file("gpwiki", "humanSkel.txt"))
    bare, quads = tmp_path / "bare.png", tmp_path / "quads.png"
    assert main(["render", human, "--size", "120x120", "-o", str(bare)]) == 0
    assert main(["render", human, "--size", "120x120", "--quads", "10", "-o", str(quads)]) == 0
    lit = lambda p: (np.asarray(Image.open(p))[..., :3].max(-1) > 20).sum()  # noqa: E731
    assert lit(quads) > 2 * lit(bare)
    bvh = str(data_file("bvh", "01_01.bvh"))
    assert main(["render", bvh, "--quads", "10", "-o", str(tmp_path / "b.png")]) == 2
    assert "2D" in capsys.readouterr().err


@pytest.mark.parametrize("suffix", [".gif", ".json"])
def test_frames_a_gif_or_sheet_cannot_hold_in_memory_are_refused_before_rendering(
        suffix, capsys, tmp_path, monkeypatch):
    def render_frames(*args, **kwargs):
        raise AssertionError("rendering started")

    monkeypatch.setattr("bones.render.frames.render_frames", render_frames)
    fox = str(data_file("gltf", "Fox.glb"))
    args = ["render", fox, "--fps", "600", "--size", "1024x1024", "-o"]
    assert main([*args, str(tmp_path / f"big{suffix}")]) == 2  # 2,050 frames of 4 MiB
    err = capsys.readouterr().err
    assert "2,050 frames of 1024x1024 would hold 8.0 GiB in memory" in err
    assert err.count("\n") == 1 and list(tmp_path.iterdir()) == []
    with pytest.raises(AssertionError, match="rendering started"):  # an MP4 streams them
        main([*args, str(tmp_path / "big.mp4")])


def test_onion_ghosts_that_draw_too_many_poses_are_refused_before_rendering(
        capsys, tmp_path, monkeypatch):
    def render_frames(*args, **kwargs):
        raise AssertionError("rendering started")

    monkeypatch.setattr("bones.render.frames.render_frames", render_frames)
    fox = str(data_file("gltf", "Fox.glb"))       # 3.41667 s: 10,250 frames at 3,000 fps
    out = tmp_path / "ghosts.mp4"
    assert main(["render", fox, "--fps", "3000", "--onion", "100", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == ("bones: error: 10,250 frames with 100 onion ghosts on each side draw "
                   "2,060,250 poses; at most 2,000,000 are drawn (lower --fps or --onion)\n")
    assert list(tmp_path.iterdir()) == []


def test_a_size_beyond_the_gl_drivers_maximum_is_refused_before_rendering(
        walker, capsys, tmp_path, monkeypatch):
    from bones.render import limits
    from bones.render.context import headless_context

    ctx = headless_context()
    largest = limits.gl_max_size(ctx)
    assert largest[0] <= int(ctx.info["GL_MAX_RENDERBUFFER_SIZE"]) and min(largest) >= 1024
    monkeypatch.setattr(limits, "gl_max_size", lambda ctx: (256, 200))
    out = tmp_path / "big.gif"
    assert main(["render", walker, "--size", "300x100", "-o", str(out)]) == 2
    assert capsys.readouterr().err == ("bones: error: size 300x100 is more than this OpenGL "
                                       "driver renders (256x200 at most)\n")
    assert main(["render", walker, "--size", "256x200", "--fps", "2", "-o", str(out)]) == 0
    assert Image.open(out).size == (256, 200)


def test_frames_rendered_in_batches_are_the_frames_rendered_at_once(monkeypatch):
    from bones.render import frames as frames_module
    from bones.render.scene import Scene, View

    headless((8, 8))
    scene = Scene(animated_human(), "walk")
    times = scene.times(10)
    view = View(onion=2)
    whole = list(frames_module.render_frames(scene, times, (48, 40), view=view, fps=10))
    monkeypatch.setattr(frames_module, "FRAMES_PER_BATCH", 3)
    batched = list(frames_module.render_frames(scene, times, (48, 40), view=view, fps=10))
    assert len(whole) == len(batched) == len(times) > 3
    assert all(np.array_equal(a, b) for a, b in zip(whole, batched, strict=True))
    assert len({a.tobytes() for a in whole}) > 1                  # the walk moves
