"""The editor's window: pygame-ce with an OpenGL context, drawn through :mod:`bones.render`.

:class:`EditorWindow` turns pygame events into :class:`Controller` calls and draws a frame;
:func:`run` is ``bones edit``: it opens the window and runs the loop, writing the recovery
file on every way out that is not a clean quit (an exception in the loop, an uncaught
exception anywhere, Ctrl+C, SIGTERM, SIGHUP, SIGQUIT).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType

import moderngl
import numpy as np
import pygame

from bones.editor.controller import Controller
from bones.editor.display import check_driver
from bones.editor.draw import draw
from bones.editor.files import attach_mesh, new_document, recovery_path
from bones.editor.skin_overlay import SkinOverlay
from bones.editor.view import View
from bones.errors import FormatError
from bones.render import Renderer
from bones.render.context import window_context

DEFAULT_SIZE = (800, 600)
TITLE = "bones edit"


def _mods(event: pygame.event.Event) -> tuple[bool, bool]:
    mod = getattr(event, "mod", None)
    if mod is None:
        mod = pygame.key.get_mods()
    return bool(mod & pygame.KMOD_SHIFT), bool(mod & (pygame.KMOD_CTRL | pygame.KMOD_META))


class EditorWindow:
    """A pygame-ce OpenGL window showing `controller` (its view takes the window's size).

    NoDisplayError (see :func:`bones.editor.display.check_driver`) where SDL found no screen
    and fell back to a driver that shows nothing without being asked for it."""

    def __init__(self, controller: Controller, size: tuple[int, int] = DEFAULT_SIZE) -> None:
        self.controller = controller
        pygame.display.init()
        check_driver(pygame.display.get_driver())
        pygame.display.gl_set_attribute(pygame.GL_CONTEXT_MAJOR_VERSION, 3)
        pygame.display.gl_set_attribute(pygame.GL_CONTEXT_MINOR_VERSION, 3)
        pygame.display.gl_set_attribute(pygame.GL_CONTEXT_PROFILE_MASK,
                                        pygame.GL_CONTEXT_PROFILE_CORE)
        pygame.display.set_mode(size, pygame.OPENGL | pygame.DOUBLEBUF | pygame.RESIZABLE)
        pygame.display.set_caption(TITLE)
        pygame.key.set_repeat(300, 40)
        pygame.key.start_text_input()
        self.ctx = window_context()
        self.renderer = Renderer(self.ctx)
        self.skin = SkinOverlay()
        controller.view.resize(*size)
        self.clock = pygame.time.Clock()

    # ----------------------------------------------------------------- events
    def handle(self, event: pygame.event.Event) -> None:
        """One pygame event to the controller."""
        ctl = self.controller
        if event.type == pygame.QUIT:
            ctl.quit(False)
        elif event.type == pygame.KEYDOWN:
            shift, ctrl = _mods(event)
            ctl.key(pygame.key.name(event.key), shift=shift, ctrl=ctrl)
        elif event.type == pygame.TEXTINPUT:
            ctl.text(event.text)
        elif event.type == pygame.MOUSEBUTTONDOWN and getattr(event, "button", 1) == 1:
            ctl.press(*event.pos, shift=_mods(event)[0])
        elif event.type == pygame.MOUSEMOTION:
            buttons = getattr(event, "buttons", (0, 0, 0))
            if buttons[1] or buttons[2]:
                ctl.pan(*event.rel)
            else:
                ctl.motion(*event.pos, shift=_mods(event)[0])
        elif event.type == pygame.MOUSEBUTTONUP and getattr(event, "button", 1) == 1:
            ctl.release(*event.pos, shift=_mods(event)[0])
        elif event.type == pygame.MOUSEWHEEL:
            ctl.wheel(event.y)
        elif event.type in (pygame.VIDEORESIZE, pygame.WINDOWSIZECHANGED):
            ctl.view.resize(*pygame.display.get_window_size())

    def frame(self, dt: float, flip: bool = True) -> None:
        """Handle the waiting events, advance the clock by `dt` seconds and draw a frame;
        `flip` shows it (leave it False to read the drawing back first)."""
        for event in pygame.event.get():
            self.handle(event)
            if not self.controller.running:
                return
        self.controller.tick(dt)
        view = self.controller.view
        self.renderer.begin(view.camera(), size=(view.width, view.height))
        draw(self.renderer, self.controller, self.skin)
        if flip:
            pygame.display.flip()

    def read(self) -> np.ndarray:
        """The frame drawn (before it is flipped), (height, width, 4) uint8, top row first."""
        return self.renderer.read()

    def loop(self, fps: int = 60) -> None:
        """Run until the controller stops."""
        while self.controller.running:
            dt = self.clock.tick(fps) / 1000.0
            self.frame(dt)

    def close(self) -> None:
        self.renderer.release()
        pygame.quit()


def start(path: str | Path | None, mesh: str | Path | None = None) -> Controller:
    """The controller for `path` (the built-in human when None), with the tutorial mesh file
    `mesh` as its skin. A file that does not open leaves the built-in human up (or the
    skeleton without the mesh) with the error in the window."""
    ctl = Controller(new_document())
    if path is not None:
        ctl.open_file(str(path))
        if ctl.error:
            return ctl
    recovery = recovery_path(ctl.doc)
    if recovery.exists():
        ctl.tell(f"unsaved work from an earlier run is in {recovery} (ctrl+o opens it)")
    if mesh is not None:
        try:
            attach_mesh(ctl.doc, mesh)
        except (FormatError, ValueError, OSError) as e:
            ctl.tell(f"cannot open the mesh: {e}", error=True)
    return ctl


#: The signals that end the editor through :func:`crash_guard`, writing the recovery file:
#: SIGTERM (kill), SIGHUP (the terminal that started it closed) and SIGQUIT (Ctrl+\\), where
#: the platform has them.
_GUARDED_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP", "SIGQUIT")
                         if hasattr(signal, name))


@contextlib.contextmanager
def crash_guard(ctl: Controller) -> Iterator[None]:
    """Write the recovery file, where there are unsaved changes, on every way out of the block
    but a clean quit: an exception (Ctrl+C included), SIGTERM, SIGHUP or SIGQUIT (the process
    then exits with 128 + the signal's number; a signal it was started ignoring, as under
    nohup, stays ignored), and an exception no one catches while the block runs. The previous
    signal handlers and excepthook are put back on the way out."""
    previous_hook = sys.excepthook

    def hook(kind: type[BaseException], value: BaseException,
             tb: TracebackType | None) -> None:
        with contextlib.suppress(Exception):
            if ctl.doc.dirty:
                ctl.autosaver.save_now()
        previous_hook(kind, value, tb)

    def on_term(signum: int, frame: object) -> None:
        raise SystemExit(128 + signum)

    sys.excepthook = hook
    previous_signals = {}
    if threading.current_thread() is threading.main_thread():
        for sig in _GUARDED_SIGNALS:
            previous = signal.getsignal(sig)
            if previous is not signal.SIG_IGN:      # started under nohup: stays ignored
                previous_signals[sig] = signal.signal(sig, on_term)
    try:
        yield
    except BaseException:
        if ctl.doc.dirty:
            with contextlib.suppress(Exception):
                path = ctl.autosaver.save_now()
                print(f"bones edit: unsaved work written to {path}", file=sys.stderr)
        raise
    finally:
        sys.excepthook = previous_hook
        for sig, previous in previous_signals.items():
            # None: a handler not set from Python, which cannot be put back; the default
            signal.signal(sig, signal.SIG_DFL if previous is None else previous)


def run(path: str | Path | None = None, size: tuple[int, int] = DEFAULT_SIZE,
        mesh: str | Path | None = None) -> int:
    """``bones edit [FILE]``: open the editor on `path` and run it until it is closed.
    OSError (NoDisplayError where there is no screen) when the window does not open."""
    ctl = start(path, mesh)
    ctl.view = View(*size, zoom=min(size) / 400.0)
    with crash_guard(ctl):
        try:
            window = EditorWindow(ctl, size)
        except OSError:
            pygame.quit()
            raise
        except (pygame.error, moderngl.Error) as e:
            pygame.quit()
            raise OSError(f"cannot open the editor's OpenGL window: {e}") from None
        try:
            window.loop()
        finally:
            window.close()
    return 0
