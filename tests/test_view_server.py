"""``bones view``'s server: a fixed route table for one file, reload on change, clean stops.

Requests go through a raw socket where a client library would tidy the path (``../``),
so the server sees exactly what a hostile page or program could send.
"""

from __future__ import annotations

import http.client
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time

import pytest

import bones
from bones import samples
from bones.view.server import ROUTES, static_bytes
from browser_support import serving

from conftest import REPO


def _get(server, path: str, host: str | None = None) -> tuple[int, bytes]:
    """Status and body of a GET of `path`, sent as written (no normalisation)."""
    with socket.create_connection(("127.0.0.1", server.port), timeout=30) as s:
        s.sendall(f"GET {path} HTTP/1.1\r\nHost: {host or f'127.0.0.1:{server.port}'}\r\n"
                  "Connection: close\r\n\r\n".encode())
        raw = b""
        while chunk := s.recv(65536):
            raw += chunk
    head, _, body = raw.partition(b"\r\n\r\n")
    return int(head.split()[1]), body


@pytest.fixture
def figure(tmp_path):
    path = tmp_path / "figure.json"
    bones.save(samples.animated_human(), path)
    return path


def test_serves_the_page_its_scripts_and_the_export(figure):
    with serving(figure) as server:
        status, page = _get(server, "/")
        assert status == 200 and b"/static/page.js" in page
        for route, (name, _) in ROUTES.items():
            assert _get(server, route) == (200, static_bytes(name))
        status, body = _get(server, "/state")
        state = json.loads(body)
        assert status == 200 and state["error"] is None and state["source"] == "figure.json"
        assert state["meta"]["names"] == list(samples.human_skeleton().names)
        assert state["meta"]["dim"] == 2 and state["meta"]["clips"] == [["walk", 1.0]]
        status, glb = _get(server, "/model.glb?v=1")
        assert status == 200
        assert glb[:4] == b"glTF" and struct.unpack("<I", glb[8:12])[0] == len(glb)
        doc = json.loads(glb[20:20 + struct.unpack("<I", glb[12:16])[0]])
        assert [n["name"] for n in doc["nodes"][:16]] == state["meta"]["names"]


@pytest.mark.parametrize("path", [
    "/../figure.json", "/static/../../figure.json", "/static/%2e%2e/figure.json",
    "../figure.json", "/etc/passwd", "//etc/passwd", "/figure.json", "/static/",
    "/static", "/index.html", "/static/three-VERSION", "/model.glb/..", "/nothing",
    "http://127.0.0.1/etc/passwd",
])
def test_refuses_every_other_path(figure, path):
    with serving(figure) as server:
        status, body = _get(server, path)
        assert status in (400, 404)
        assert b"walk" not in body and b"root" not in body


def test_refuses_other_hosts(figure):
    with serving(figure) as server:
        assert _get(server, "/state", host="evil.example:80")[0] == 403
        assert _get(server, "/state", host=f"localhost:{server.port}")[0] == 200


def test_state_follows_the_file_and_shows_its_error(figure):
    with serving(figure) as server:
        first = json.loads(_get(server, "/state")[1])
        assert json.loads(_get(server, "/state")[1])["version"] == first["version"]
        figure.write_text('{"bones": oops}')
        os.utime(figure, ns=(time.time_ns(), time.time_ns() + 10**9))
        state = json.loads(_get(server, "/state")[1])
        assert state["version"] == first["version"] + 1
        assert state["error"].startswith("FormatError") and "figure.json" in state["error"]
        assert state["meta"] is None
        assert _get(server, "/model.glb")[0] == 409


def _start_cli(*args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"))
    return subprocess.Popen([sys.executable, "-m", "bones", "view", *args],
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_line(proc: subprocess.Popen) -> str:
    line = proc.stderr.readline()
    assert "http://127.0.0.1:" in line, line
    return line


def test_cli_serves_then_stops_cleanly_on_ctrl_c(figure):
    proc = _start_cli(str(figure), "--port", "0")
    try:
        line = _wait_for_line(proc)
        port = int(line.split("http://127.0.0.1:")[1].split("/")[0])
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        conn.request("GET", "/state")
        assert json.loads(conn.getresponse().read())["source"] == "figure.json"
        conn.close()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0
    assert "stopped" in err and "Traceback" not in err


def test_cli_port_in_use_is_one_line_and_exit_2(figure):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        run = subprocess.run([sys.executable, "-m", "bones", "view", str(figure), "--port",
                              str(port)], capture_output=True, text=True, timeout=120,
                             env=dict(os.environ, PYTHONPATH=str(REPO / "src")))
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and f"port {port}" in lines[0] and "in use" in lines[0]


def test_cli_file_that_does_not_load_still_serves_its_error(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT\n")
    proc = _start_cli(str(bad), "--port", "0")
    try:
        line = _wait_for_line(proc)
        error = proc.stderr.readline()
        assert "bad.bvh" in error and "FormatError" in error
        port = int(line.split("http://127.0.0.1:")[1].split("/")[0])
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        conn.request("GET", "/state")
        assert "bad.bvh" in json.loads(conn.getresponse().read())["error"]
        conn.close()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    assert proc.returncode == 0


def test_view_help_and_import_stay_light(tmp_path):
    """``bones view --help`` and ``import bones.view`` load no NumPy, glTF writer, anywidget
    or Playwright (they load when a file is served or a widget is made)."""
    from test_startup import imported_by

    light = ("numpy", "pygltflib", "anywidget", "playwright", "bones.io.gltf")
    modules, _ = imported_by("view", "--help", cwd=tmp_path)
    assert [m for m in modules if m.startswith(light)] == []
    code = "import json, sys, bones.view; print(json.dumps(sorted(sys.modules)))"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env=dict(os.environ, PYTHONPATH=str(REPO / "src")))
    assert [m for m in json.loads(run.stdout) if m.startswith(light)] == []


def _touch_later(path) -> None:
    """Move the file's modification time a second on (a change the server sees)."""
    os.utime(path, ns=(time.time_ns(), time.time_ns() + 10**9))


def test_model_is_served_only_for_the_version_asked(figure):
    with serving(figure) as server:
        first = json.loads(_get(server, "/state")[1])["version"]
        assert _get(server, f"/model.glb?v={first}")[0] == 200
        bones.save(samples.animated_human(), figure)   # the same figure, written again
        _touch_later(figure)
        status, body = _get(server, f"/model.glb?v={first}")
        assert status == 409 and f"version {first + 1}".encode() in body
        state = json.loads(_get(server, "/state")[1])
        assert state["version"] == first + 1
        status, glb = _get(server, f"/model.glb?v={state['version']}")
        assert status == 200 and glb[:4] == b"glTF"


def test_any_failure_to_load_is_the_state_error_and_drops_the_old_model(figure, monkeypatch):
    from bones.view import payload
    from bones.view.server import WatchedFile

    watched = WatchedFile(figure)
    version, model, error = watched.current()
    assert model is not None and error is None

    def broken(path, **options):
        raise RuntimeError(f"cannot export {path.name}")

    monkeypatch.setattr(payload, "payload_of", broken)
    _touch_later(figure)
    assert watched.current() == (version + 1, None, "RuntimeError: cannot export figure.json")
