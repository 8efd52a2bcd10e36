"""The browser viewer: time from ``bones view FILE`` to the first frame drawn, and frame rate.

Run:  BONES_DATA=/work/shared/data PYTHONPATH=src python benchmarks/bench_view.py [--busy N]

First frame: wall-clock seconds from starting ``bones view FILE --port 0`` (a fresh process)
to the page in headless Chromium (launched once before, not counted) reporting its first
frame of the model drawn, for Fox (glTF) and CMU 01_01 (BVH); beside it, ``bones render FILE
--time 0 -o OUT.png`` (bones' own first picture of the file, a fresh process too) and the
ratio. Frame rate: frames the page draws per second over 2 s with 1 and 100 instances of Fox
playing (``?instances=N``), WebGL on SwiftShader (software: a real GPU is far faster).
Each figure is the median and range of three runs.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from common import DATA, REPO, busy, busy_from_argv, header, spread, three_runs

sys.path.insert(0, str(REPO / "tests"))
from browser_support import ARGS, chromium_path

ENV = dict(os.environ, PYTHONPATH=str(REPO / "src"))


def first_frame(page, path: Path) -> float:
    """Seconds from starting ``bones view`` to the page's first frame of the model."""
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "bones", "view", str(path), "--port", "0"],
                            stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        line = proc.stderr.readline()
        while "http://" not in line:
            if not line:
                sys.exit("bones view stopped before serving")
            line = proc.stderr.readline()
        url = "http://" + line.split("http://")[1].split()[0]
        page.goto(url)
        page.wait_for_function("window.bonesView && window.bonesView.framesDrawn > 0",
                               timeout=120_000)
        return time.perf_counter() - start
    finally:
        proc.terminate()
        proc.wait(30)


def render_once(path: Path, out: Path) -> None:
    subprocess.run([sys.executable, "-m", "bones", "render", str(path), "--time", "0", "-o",
                    str(out)], check=True, capture_output=True, env=ENV)


def frame_rate(page, url: str, instances: int, seconds: float = 2.0) -> float:
    page.goto(f"{url}?instances={instances}")
    page.wait_for_function(f"window.bonesView && window.bonesView.instances === {instances}"
                           " && window.bonesView.framesDrawn > 5", timeout=120_000)
    a = page.evaluate("[window.bonesView.framesDrawn, performance.now()]")
    page.wait_for_timeout(seconds * 1000)
    b = page.evaluate("[window.bonesView.framesDrawn, performance.now()]")
    return (b[0] - a[0]) / ((b[1] - a[1]) / 1000.0)


def main() -> None:
    from playwright.sync_api import sync_playwright

    from bones.view.server import ViewServer

    header("bones view: time to the first frame in the browser, and frame rate")
    files = {"Fox.glb": DATA / "gltf" / "Fox.glb", "01_01.bvh": DATA / "bvh" / "01_01.bvh"}
    for path in files.values():
        if not path.exists():
            sys.exit(f"missing {path}: set BONES_DATA to the shared data folder")
    with busy(busy_from_argv()), sync_playwright() as p, tempfile.TemporaryDirectory() as tmp:
        browser = p.chromium.launch(executable_path=chromium_path(), args=ARGS)
        page = browser.new_page(viewport={"width": 800, "height": 600})
        png = Path(tmp) / "frame.png"
        print(f"{'file':<11} {'view: first frame (s)':>26} {'render: first PNG (s)':>26}"
              f" {'view / render':>14}")
        for name, path in files.items():
            first_frame(page, path)                      # warm the kernels' caches
            shown = three_runs(lambda path=path: first_frame(page, path), repeat=1, warmup=0)
            drawn = three_runs(lambda path=path: render_once(path, png), repeat=1, warmup=0)
            print(f"{name:<11} {spread(shown):>26} {spread(drawn):>26}"
                  f" {shown[0] / drawn[0]:>13.2f}x")
        server = ViewServer(files["Fox.glb"], 0)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        print(f"{'Fox instances':<14} {'frames per second':>26}")
        for n in (1, 100):
            rates = sorted(frame_rate(page, server.url, n) for _ in range(3))
            runs = (statistics.median(rates), rates[0], rates[-1])
            print(f"{n:<14} {spread(runs):>26}")
        server.shutdown()
        server.server_close()
        browser.close()


if __name__ == "__main__":
    main()
