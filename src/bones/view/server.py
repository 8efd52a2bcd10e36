"""The local server of ``bones view``: one file, a fixed route table, reload on change.

Only the routes of :data:`ROUTES` exist: the page, its scripts and three.js (package data,
read once), ``/state`` (JSON: the version, the figure facts or the file's error) and
``/model.glb`` (bones' glTF export of the file). The request's path never reaches the file
system: it is looked up in the table (its query string ignored but for ``/model.glb?v=N``,
the export of version N only), so ``../``, absolute paths
and every other path get 404, and a request for another host (DNS rebinding) gets 403.
``/state`` checks the file's modification time and size, and a change re-reads it: the
page polls ``/state`` and reloads when the version moves.
"""

from __future__ import annotations

import json
import os
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

#: URL path -> (package data file in bones/view/static, content type).
ROUTES: dict[str, tuple[str, str]] = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/static/page.js": ("page.js", "text/javascript; charset=utf-8"),
    "/static/viewer.js": ("viewer.js", "text/javascript; charset=utf-8"),
    "/static/three.js": ("three.js", "text/javascript; charset=utf-8"),
    "/static/three-LICENSE": ("three-LICENSE", "text/plain; charset=utf-8"),
}
STATE_PATH = "/state"
MODEL_PATH = "/model.glb"
HOST = "127.0.0.1"


def static_bytes(name: str) -> bytes:
    """A file of the viewer's package data (bones/view/static/NAME)."""
    return resources.files("bones.view").joinpath("static", name).read_bytes()


class WatchedFile:
    """The file being viewed, re-read when its modification time or size changes.

    ``current()`` returns (version, payload or None, error message or None); the version
    grows by one at every change seen. Thread-safe: requests arrive on many threads.
    """

    def __init__(self, path: str | os.PathLike, **load_options: Any) -> None:
        self.path = Path(path)
        self.load_options = load_options
        self.version = 0
        self.payload = None
        self.error: str | None = None
        self._stamp: tuple[int, int] | None = None
        self._lock = threading.Lock()

    def _signature(self) -> tuple[int, int] | None:
        try:
            st = self.path.stat()
        except OSError:
            return None
        return st.st_mtime_ns, st.st_size

    def current(self) -> tuple[int, object, str | None]:
        """(version, payload, error) after re-reading the file if it changed: the payload
        (:func:`bones.view.payload.payload_of`) is None exactly when the error message
        (``"TypeName: message"``) is not."""
        with self._lock:
            stamp = self._signature()
            if self.version == 0 or stamp != self._stamp:
                self._stamp = stamp
                self.version += 1
                self._reload()
            return self.version, self.payload, self.error

    def _reload(self) -> None:
        from bones.view.payload import payload_of

        self.payload, self.error = None, None
        try:
            self.payload = payload_of(self.path, **self.load_options)
        except Exception as e:  # the page shows whatever failure loading the file meets
            self.error = f"{type(e).__name__}: {e}"


class ViewServer(ThreadingHTTPServer):
    """``bones view``'s HTTP server on 127.0.0.1:`port` (0: any free port) for one file.

    `load_options` go to :func:`bones.load`. ``serve_forever()`` serves until
    ``shutdown()``; ``url`` is the page's address. Binding
    a port in use raises OSError (errno EADDRINUSE).
    """

    daemon_threads = True
    allow_reuse_address = True       # a restart right after Ctrl+C binds again
    allow_reuse_port = False         # but never beside another server on the port

    def __init__(self, path: str | os.PathLike, port: int = 0, *, quiet: bool = True,
                 **load_options: Any) -> None:
        self.watched = WatchedFile(path, **load_options)
        self.quiet = quiet
        self._static = {route: (static_bytes(name), kind)
                        for route, (name, kind) in ROUTES.items()}
        super().__init__((HOST, port), _Handler)

    @property
    def port(self) -> int:
        """The TCP port the server listens on (the one chosen when 0 was asked)."""
        return int(self.server_address[1])

    @property
    def url(self) -> str:
        """The page's address, ``http://127.0.0.1:PORT/``."""
        return f"http://{HOST}:{self.port}/"

    def respond(self, path: str) -> tuple[HTTPStatus, bytes, str]:
        """(status, body, content type) for a request path. The query string is ignored
        but for ``/model.glb?v=N``: the export only while the file's version is N (409,
        Conflict, once it has moved on or where the file does not load; the page then
        reads ``/state`` again); without ``v``, the current export."""
        parts = urlsplit(path) if path.startswith("/") else None
        route = parts.path if parts is not None else None
        if route in self._static:
            body, kind = self._static[route]
            return HTTPStatus.OK, body, kind
        if route == STATE_PATH:
            version, payload, error = self.watched.current()
            state = {"version": version, "source": self.watched.path.name, "error": error,
                     "meta": None if payload is None else payload.meta}
            return HTTPStatus.OK, json.dumps(state).encode(), "application/json"
        if route == "/favicon.ico":
            return HTTPStatus.NO_CONTENT, b"", "image/x-icon"
        if route == MODEL_PATH:
            version, payload, error = self.watched.current()
            wanted = parse_qs(parts.query).get("v", [str(version)])[-1]
            if payload is None or wanted != str(version):
                why = error or f"the file is at version {version}, not {wanted}"[:200]
                return HTTPStatus.CONFLICT, why.encode(), "text/plain; charset=utf-8"
            return HTTPStatus.OK, payload.glb, "model/gltf-binary"
        return HTTPStatus.NOT_FOUND, b"not found\n", "text/plain; charset=utf-8"


class _Handler(BaseHTTPRequestHandler):
    server: ViewServer
    server_version = "bones-view"

    def do_GET(self) -> None:
        self._answer(send_body=True)

    def do_HEAD(self) -> None:
        self._answer(send_body=False)

    def _answer(self, send_body: bool) -> None:
        host = (self.headers.get("Host") or "").rsplit(":", 1)[0]
        if host not in (HOST, "localhost"):
            status, body, kind = HTTPStatus.FORBIDDEN, b"wrong host\n", "text/plain"
        else:
            status, body, kind = self.server.respond(self.path)
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        if send_body:
            self.wfile.write(body)

    def log_message(self, format: str, *args) -> None:
        if not self.server.quiet:
            super().log_message(format, *args)
