"""Opening an OpenGL context without a window: EGL (Mesa's llvmpipe where there is no GPU)."""

from __future__ import annotations

import moderngl

#: What to install where no headless context opens (Debian / Ubuntu package names).
INSTALL_HINT = ("no headless OpenGL context could be opened through EGL; install Mesa's EGL and "
                "OpenGL libraries (Debian/Ubuntu: apt-get install libegl1 libgl1 libgl1-mesa-dri)")


class NoContextError(OSError):
    """No OpenGL 3.3 context could be opened. An OSError, so the ``bones`` command prints it as
    one line and exits with status 2."""


_shared: moderngl.Context | None = None


def headless_context(*, shared: bool = True) -> moderngl.Context:
    """A standalone OpenGL ≥ 3.3 context through EGL, without a window or display.

    shared: reuse one context per process (opening one costs ~0.2 s on llvmpipe); pass False
    for a fresh context. Raises :class:`NoContextError` naming what to install where EGL or a
    GL driver is missing.
    """
    global _shared
    if shared and _shared is not None:
        if _alive(_shared):
            return _shared
        _shared = None
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=330)
    except Exception as e:  # glcontext raises plain Exceptions with loader messages
        raise NoContextError(f"{INSTALL_HINT} ({str(e).strip() or type(e).__name__})") from None
    if shared:
        _shared = ctx
    return ctx


def window_context() -> moderngl.Context:
    """The moderngl context of the window whose OpenGL context is current (pygame-ce's after
    ``set_mode(..., pygame.OPENGL)``): found through GLX / WGL / CGL as usual, or through
    EGL (SDL's offscreen and Wayland windows, or after a headless EGL context in the same
    process)."""
    try:
        return moderngl.create_context(require=330)
    except Exception:  # glcontext raises plain Exceptions when it finds no current context
        return moderngl.create_context(require=330, backend="egl")


def _alive(ctx: moderngl.Context) -> bool:
    """Make `ctx` current again and say whether it still works: a pygame OpenGL window opened
    since makes its own context current on this thread, and closing it (SDL's EGL teardown)
    can end every context of the process's EGL display."""
    try:
        ctx.__enter__()
        ctx.renderbuffer((1, 1)).release()
    except Exception:  # moderngl.Error, or glcontext's plain Exceptions
        return False
    return True

