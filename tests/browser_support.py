"""Headless Chromium for the viewer's tests: Debian's /usr/bin/chromium driven by Playwright.

WebGL runs on SwiftShader (``--use-angle=swiftshader``). Playwright never downloads a
browser here: it is pointed at the installed one (``BONES_CHROMIUM`` overrides the path), and
a test module that needs it skips, saying why, where Chromium or Playwright is missing.
"""

from __future__ import annotations

import base64
import os
import shutil
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
        "--disable-background-networking", "--disable-dev-shm-usage",
        "--disable-renderer-backgrounding", "--disable-background-timer-throttling",
        "--ignore-gpu-blocklist"]


def chromium_path() -> str:
    """The Chromium to drive; skips the test where there is none."""
    path = os.environ.get("BONES_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(path).exists():
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium; or set "
                    "BONES_CHROMIUM): the browser tests need it")
    return path


@contextmanager
def browser() -> Iterator[Any]:
    """A headless Chromium (Playwright Browser) for the length of the block."""
    path = chromium_path()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip('Playwright is missing: pip install "bones[test]"')
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, args=ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


def new_page(b: Any, width: int = 640, height: int = 480) -> Any:
    """A page whose console errors and uncaught exceptions are kept in ``page.errors``."""
    page = b.new_page(viewport={"width": width, "height": height})
    page.set_default_timeout(60_000)           # SwiftShader on a busy machine is slow
    page.errors = []
    page.on("console", lambda m: m.type == "error" and page.errors.append(m.text))
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    return page


@contextmanager
def serving(path: str | os.PathLike, **options: Any) -> Iterator[Any]:
    """A :class:`bones.view.ViewServer` for `path` on a free port, served on a thread."""
    from bones.view.server import ViewServer

    server = ViewServer(path, 0, **options)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05},
                              daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


def open_viewer(page: Any, url: str, timeout_ms: float = 60_000) -> None:
    """Go to the viewer page and wait until it has drawn a frame of the model."""
    page.goto(url)
    page.wait_for_function("window.bonesView && window.bonesView.framesDrawn > 0",
                           timeout=timeout_ms)


def sampled_world(page: Any, clip: str, times: list[float], n_bones: int) -> np.ndarray:
    """Bone world matrices (T, J, 4, 4) that three.js's AnimationMixer gives at `times`."""
    flat = page.evaluate("([c, t]) => window.bonesView.sample(c, t)", [clip, times])
    # three.js stores matrices column-major: each 16 numbers are the transpose
    return np.asarray(flat, dtype=np.float64).reshape(len(times), n_bones, 4, 4
                                                      ).transpose(0, 1, 3, 2)


def silhouette(page: Any, clip: str, t: float, view_projection: np.ndarray,
               size: tuple[int, int]) -> np.ndarray:
    """The viewer's meshes in white on black at (clip, t) under a 4×4 view-projection, as
    (H, W, 4) uint8, top row first (as :meth:`bones.render.Renderer.read` returns)."""
    w, h = size
    text = page.evaluate("([c, t, m, w, h]) => window.bonesView.silhouette(c, t, m, w, h)",
                         [clip, t, [float(v) for v in view_projection.T.reshape(-1)], w, h])
    rows = np.frombuffer(base64.b64decode(text), np.uint8).reshape(h, w, 4)
    return rows[::-1]
