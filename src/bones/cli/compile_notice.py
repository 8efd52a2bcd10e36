"""A one-line notice with a spinner on a terminal while Numba compiles kernels on first use.

Every kernel is cached (``cache=True``), so a warm machine loads kernels instead of compiling
them and sees nothing; the first run after an install compiles, which takes seconds. The
notice listens to Numba's ``numba:compile`` events (fired for real compiles only, not cache
loads) and is installed the moment Numba is first imported: a command that never touches a
kernel never imports Numba for it.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
import threading
import time
from collections.abc import Callable
from types import ModuleType
from typing import TextIO

#: The spinner's frames, one per :data:`INTERVAL`.
SPINNER = "⠋⠙⠹⠸⠼⠴⠦⠧⠇⠏"
#: Seconds of compiling before the notice shows.
DELAY = 1.0
#: Seconds between spinner frames.
INTERVAL = 0.1


class CompileNotice:
    """The notice on `stream`: shown once Numba has been compiling for `delay` seconds
    (:data:`DELAY` by default; a kernel compiling the kernels it calls counts once),
    spinning every `interval` seconds (:data:`INTERVAL`) while it compiles, and finished
    with the time taken as soon as compiling stops, before the command prints anything
    more. Thread-safe: Numba fires its events on whatever thread compiles."""

    def __init__(self, stream: TextIO, *, delay: float | None = None,
                 interval: float | None = None) -> None:
        self.stream = stream
        self.delay = DELAY if delay is None else delay
        self.interval = INTERVAL if interval is None else interval
        self._lock = threading.Lock()
        self._depth = 0                 # compiles running now (they nest)
        self._since: float | None = None    # when this stretch of compiling began
        self._shown = False
        self._frame = 0
        self._thread: threading.Thread | None = None

    def started(self) -> None:
        """A compile began."""
        with self._lock:
            self._depth += 1
            if self._since is None:
                self._since = time.monotonic()
            if self._thread is None:
                self._thread = threading.Thread(target=self._spin, name="bones-compile-notice",
                                                daemon=True)
                self._thread.start()

    def ended(self) -> None:
        """A compile ended."""
        with self._lock:
            self._depth = max(0, self._depth - 1)
            if self._depth == 0:
                self._finish()

    def close(self) -> None:
        """Finish the notice's line, if it is showing."""
        with self._lock:
            self._finish()

    def _spin(self) -> None:
        while True:
            time.sleep(self.interval)
            with self._lock:
                since = self._since
                if self._depth and since is not None and time.monotonic() - since >= self.delay:
                    self._write(f"\rbones: compiling Numba kernels, first run only (later runs "
                                f"load them from the cache) {SPINNER[self._frame]}")
                    self._frame = (self._frame + 1) % len(SPINNER)
                    self._shown = True

    def _finish(self) -> None:
        """End a stretch of compiling (under the lock): a line that shows gets the time
        taken and ends."""
        if self._shown and self._since is not None:
            seconds = time.monotonic() - self._since
            self._write(f"\rbones: compiled Numba kernels in {seconds:.1f} s (cached for "
                        "later runs)\x1b[K\n")
        self._shown = False
        self._since = None

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):   # the terminal went away, or the stream was closed
            pass


def listen(notice: CompileNotice) -> None:
    """Feed Numba's compile events to `notice` (Numba must be importable)."""
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            notice.started()

        def on_end(self, ev: event.Event) -> None:
            notice.ended()

    event.register("numba:compile", _Listener())


class _AfterImport(importlib.abc.MetaPathFinder):
    """A finder that calls `callback(module)` once the module `name` has been imported, and
    then steps aside (it finds nothing itself: the other finders load the module)."""

    def __init__(self, name: str, callback: Callable[[ModuleType], None]) -> None:
        self.name, self.callback = name, callback

    def find_spec(self, fullname, path, target=None):
        if fullname != self.name:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module
        callback = self.callback

        def exec_then_call(module: ModuleType) -> None:
            exec_module(module)
            callback(module)

        spec.loader.exec_module = exec_then_call
        return spec


def after_import(name: str, callback: Callable[[ModuleType], None]) -> None:
    """Call `callback(module)` once the top-level module `name` is imported: now if it
    already is, else right after its import completes (without importing it here)."""
    if name in sys.modules:
        callback(sys.modules[name])
    else:
        sys.meta_path.insert(0, _AfterImport(name, callback))


def install(stream: TextIO, *, delay: float | None = None) -> CompileNotice:
    """Show a :class:`CompileNotice` on `stream` whenever Numba compiles for more than
    `delay` seconds (:data:`DELAY` by default), from the moment Numba is imported; the
    notice's line is finished at exit."""
    import atexit

    notice = CompileNotice(stream, delay=delay)
    after_import("numba", lambda module: listen(notice))
    atexit.register(notice.close)
    return notice


def install_on_terminal(stream: TextIO) -> CompileNotice | None:
    """:func:`install` on `stream` where it is a terminal (never into a pipe or a file)."""
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):
        tty = False
    return install(stream) if tty else None
