"""``bones edit`` with no screen says so in one line (exit 2), and the editor loads pygame and
OpenGL only for its window."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from bones.editor.display import NoDisplayError, check_driver, check_session

SRC = Path(__file__).resolve().parent.parent / "src"
#: What the environment tells SDL about a screen.
SCREEN_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")


def no_screen_env(tmp_path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in SCREEN_VARIABLES}
    return {**env, "PYTHONPATH": str(SRC), "PYGAME_HIDE_SUPPORT_PROMPT": "1",
            "XDG_CACHE_HOME": str(tmp_path / "cache"), "SDL_AUDIODRIVER": "dummy"}


@pytest.mark.parametrize("environ", [{}, {"SDL_VIDEODRIVER": ""}, {"SDL_VIDEODRIVER": " , "},
                                     {"DISPLAY": ""}, {"XDG_SESSION_TYPE": "tty"}])
@pytest.mark.parametrize("platform", ["linux", "freebsd14"])
def test_no_session_and_no_driver_asked_for_is_no_display(environ, platform):
    with pytest.raises(NoDisplayError, match=r"no display .* DISPLAY nor WAYLAND_DISPLAY"):
        check_session(environ, platform)


@pytest.mark.parametrize("environ", [{"DISPLAY": ":0"}, {"WAYLAND_DISPLAY": "wayland-0"},
                                     {"SDL_VIDEODRIVER": "kmsdrm"},
                                     {"SDL_VIDEODRIVER": "offscreen"},
                                     {"SDL_VIDEODRIVER": "wayland,x11"}])
def test_a_session_or_a_driver_asked_for_goes_on(environ):
    check_session(environ, "linux")


@pytest.mark.parametrize("platform", ["darwin", "win32"])
def test_platforms_with_their_own_window_systems_need_no_session_variables(platform):
    check_session({}, platform)


@pytest.mark.parametrize("driver", ["offscreen", "dummy", "OFFSCREEN"])
def test_a_headless_driver_nobody_asked_for_is_no_display(driver):
    with pytest.raises(NoDisplayError, match=f"{driver.lower()!r} video driver"):
        check_driver(driver, {})
    with pytest.raises(NoDisplayError):
        check_driver(driver, {"SDL_VIDEODRIVER": "x11"})


@pytest.mark.parametrize("driver,environ", [("offscreen", {"SDL_VIDEODRIVER": "offscreen"}),
                                            ("dummy", {"SDL_VIDEODRIVER": "x11, Dummy"}),
                                            ("x11", {}), ("wayland", {}),
                                            ("cocoa", {"SDL_VIDEODRIVER": "offscreen"})])
def test_a_real_driver_or_one_asked_for_goes_on(driver, environ):
    check_driver(driver, environ)


def test_no_display_error_is_an_oserror_the_command_line_reports():
    assert issubclass(NoDisplayError, OSError)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11 / Wayland sessions")
def test_bones_edit_without_a_display_is_one_line_and_exit_2(tmp_path):
    done = subprocess.run([sys.executable, "-m", "bones", "edit"], env=no_screen_env(tmp_path),
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.count("\n") == 1
    assert done.stderr.startswith("bones: error: no display to open the editor's window on")
    assert not list(tmp_path.iterdir())                    # no recovery, no cache, nothing


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11 / Wayland sessions")
def test_the_window_refuses_a_driver_sdl_fell_back_to(tmp_path):
    # Past the session check (the window's own run), SDL with no screen and no driver asked
    # for picks what it can; where that is a headless driver, the window refuses it.
    pytest.importorskip("pygame")
    script = textwrap.dedent("""
        import pygame
        pygame.display.init()
        print("driver", pygame.display.get_driver(), flush=True)
        pygame.quit()
        from bones.editor.window import run
        try:
            run(None, (64, 64))
        except OSError as e:
            print(type(e).__name__, e, flush=True)
    """)
    done = subprocess.run([sys.executable, "-c", script], env=no_screen_env(tmp_path),
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    lines = done.stdout.splitlines()
    assert lines and lines[0].startswith("driver "), done.stderr[-2000:]
    driver = lines[0].split()[1]
    if driver not in ("offscreen", "dummy"):
        pytest.skip(f"SDL found a screen here ({driver}) with no DISPLAY set")
    assert lines[-1].startswith(f"NoDisplayError no display to open the editor's window on: "
                                f"SDL fell back to its {driver!r} video driver")


STARTUP = textwrap.dedent("""
    import argparse, contextlib, io, sys
    import bones.cli.edit, bones.editor, bones.editor.display, bones.editor.draw
    import bones.editor.skin_overlay
    parser = argparse.ArgumentParser(prog="bones")
    bones.cli.edit.register(parser.add_subparsers())
    with contextlib.redirect_stdout(io.StringIO()) as out, contextlib.suppress(SystemExit):
        parser.parse_args(["edit", "--help"])
    assert "ctrl+z" in out.getvalue()
    print(" ".join(m for m in ("pygame", "moderngl") if m in sys.modules))
""")


def test_the_editor_and_edit_help_load_neither_pygame_nor_moderngl(tmp_path):
    done = subprocess.run([sys.executable, "-c", STARTUP], env=no_screen_env(tmp_path),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == ""


def test_bones_edit_help_loads_no_pygame(tmp_path):
    script = ("import sys\nfrom bones.cli.app import main\n"
              "try:\n    main(['edit', '--help'])\nexcept SystemExit:\n    pass\n"
              "print('pygame' in sys.modules, file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", script], env=no_screen_env(tmp_path),
                          capture_output=True, text=True, timeout=120)
    assert "usage: bones edit" in done.stdout
    assert done.stderr.strip().splitlines()[-1] == "False"
