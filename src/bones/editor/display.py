"""Whether there is a screen to open the editor's window on, decided before and after SDL
starts, so that ``bones edit`` with no display says so instead of running in a window no one
can see.

SDL picks its video driver from ``SDL_VIDEODRIVER`` or, unset, from the first that works; on
X11 / Wayland systems a desktop session announces itself with ``DISPLAY`` or
``WAYLAND_DISPLAY``. The ``offscreen`` and ``dummy`` drivers draw into memory only: the tests
and benchmarks ask for them by name, and nobody else should end up on them.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping

#: SDL's video drivers that show nothing on a screen.
HEADLESS_DRIVERS = ("offscreen", "dummy")
#: The platforms whose windows need an X11 or Wayland session (not Windows, not macOS).
_SESSION_PLATFORMS = ("linux", "freebsd", "openbsd", "netbsd", "dragonfly", "sunos")


class NoDisplayError(OSError):
    """There is no screen for the editor's window; the message says why and what to do."""


def requested_drivers(environ: Mapping[str, str]) -> tuple[str, ...]:
    """The video drivers ``SDL_VIDEODRIVER`` names (a comma-separated list), lower case."""
    value = environ.get("SDL_VIDEODRIVER", "")
    return tuple(d.strip().lower() for d in value.split(",") if d.strip())


def check_session(environ: Mapping[str, str] | None = None, platform: str | None = None
                  ) -> None:
    """NoDisplayError where SDL would find no screen: on an X11 / Wayland platform, with
    neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` set and no driver asked for in
    ``SDL_VIDEODRIVER`` (a driver asked for by name, such as ``kmsdrm`` on a console or
    ``offscreen`` in tests, is left to SDL)."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if not platform.startswith(_SESSION_PLATFORMS):
        return
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY") or requested_drivers(environ):
        return
    raise NoDisplayError("no display to open the editor's window on (neither DISPLAY nor "
                         "WAYLAND_DISPLAY is set): run it in a desktop session, or set "
                         "SDL_VIDEODRIVER to the video driver to use")


def check_driver(driver: str, environ: Mapping[str, str] | None = None) -> None:
    """NoDisplayError when SDL started on a driver that shows nothing (``offscreen``,
    ``dummy``) that ``SDL_VIDEODRIVER`` did not ask for."""
    environ = os.environ if environ is None else environ
    name = driver.lower()
    if name in HEADLESS_DRIVERS and name not in requested_drivers(environ):
        raise NoDisplayError(f"no display to open the editor's window on: SDL fell back to "
                             f"its {name!r} video driver, which shows nothing; run it in a "
                             "desktop session, or set SDL_VIDEODRIVER to the video driver "
                             "to use")
