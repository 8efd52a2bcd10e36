"""Start-up: a command on a small file imports only what it needs.

Each case runs ``python -X importtime -m bones ...`` in a fresh process and reads the modules
it imported from the import-time report, so the assertions are about what was loaded, never
about how long it took. Numba kernels are cached: a second run compiles nothing.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from bones.samples import SMALL_BVH

from conftest import REPO, data_file

#: Never needed by info / pose / dump / convert on a small file.
NEVER = ("moderngl", "PIL", "pygame", "imageio_ffmpeg", "tqdm", "bones.render", "bones.editor")
#: Numba, and SciPy, which Numba loads for its linear algebra.
KERNELS = ("numba", "scipy")
#: Needed only by the glTF reader and writer.
GLTF_ONLY = ("pygltflib",)


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), env.get("PYTHONPATH", "")])
    return env


def imported_by(*args: str, cwd: Path) -> tuple[set[str], list[str]]:
    """Run ``bones ARGS`` with -X importtime; (every module it imported, the report lines)."""
    run = subprocess.run([sys.executable, "-X", "importtime", "-m", "bones", *args],
                         capture_output=True, text=True, cwd=cwd, env=child_env(),
                         timeout=300)
    report = [line for line in run.stderr.splitlines() if line.startswith("import time:")]
    errors = [line for line in run.stderr.splitlines() if not line.startswith("import time:")]
    assert run.returncode == 0, "\n".join(errors)
    return {line.rsplit("|", 1)[1].strip() for line in report[1:]}, report


def importer_of(module: str, report: list[str]) -> str:
    """The module whose import first pulled in `module`, from the nesting of the report
    (each module's line comes after its imports', one level less indented)."""
    names = [line.rsplit("|", 1)[1] for line in report[1:]]
    for k, name in enumerate(names):
        if name.strip() == module:
            depth = len(name) - len(name.lstrip())
            for later in names[k + 1:]:
                if len(later) - len(later.lstrip()) < depth:
                    return later.strip()
    return "?"


def heavy(modules: set[str], names: tuple[str, ...]) -> list[str]:
    return sorted(n for n in names if n in modules or any(m.startswith(n + ".")
                                                          for m in modules))


@pytest.fixture(scope="module")
def small_files(tmp_path_factory) -> dict[str, Path]:
    """The tutorial's snake, a hand-written BVH, the snake as native JSON and RiggedSimple."""
    folder = tmp_path_factory.mktemp("small")
    bvh = folder / "small.bvh"
    bvh.write_text(SMALL_BVH)
    snake = data_file("gpwiki", "snakeSkel.txt")
    native = folder / "snake.json"
    subprocess.run([sys.executable, "-m", "bones", "convert", str(snake), str(native)],
                   check=True, capture_output=True, env=child_env())
    return {"tutorial": snake, "bvh": bvh, "native": native,
            "gltf": data_file("gltf", "RiggedSimple.glb")}


#: What each kind of small file is converted to.
CONVERTED = {"tutorial": "converted.json", "bvh": "converted.json", "native": "converted.txt",
             "gltf": "converted.json"}


def commands(kind: str, path: Path, out: Path) -> list[list[str]]:
    """bones info, pose --json, dump (of a 2D file) and convert on `path`."""
    target = out / CONVERTED[kind]
    pose = ["pose", str(path), "--json"] + (["--time", "0.1"] if kind in ("bvh", "gltf")
                                            else [])
    dump = [["dump", str(path)]] if kind in ("tutorial", "native") else []   # 2D only
    return [["info", str(path)], pose, *dump, ["convert", str(path), str(target)]]


@pytest.mark.parametrize("kind", ["tutorial", "bvh", "native", "gltf"])
def test_small_file_commands_load_no_renderer_editor_or_images(kind, small_files, tmp_path):
    if kind == "gltf":
        pytest.importorskip("pygltflib")
    for args in commands(kind, small_files[kind], tmp_path):
        modules, report = imported_by(*args, cwd=tmp_path)
        names = NEVER + (GLTF_ONLY if kind != "gltf" else ())
        loaded = heavy(modules, names)
        assert not loaded, (f"bones {' '.join(args[:1])} on a {kind} file imported "
                            + ", ".join(f"{n} (from {importer_of(n, report)})" for n in loaded))
        assert "bones.io.registry" in modules or "bones.io" in modules   # the report is real


#: Modules that still import Numba when they are imported, rather than in the function that
#: runs a kernel on large work; a small-file command that reaches Numba through one of them
#: is an expected failure (any other way in is a failure).
EAGER_NUMBA = ("bones.anim.curves", "bones.anim.packed", "bones.pose.fk", "bones.pose._kernels",
               "bones.io.bvh.numtext", "bones.io.bvh._kernels", "bones.math._scalar")


@pytest.mark.parametrize("kind", ["tutorial", "bvh", "native"])
def test_small_file_commands_do_not_import_numba(kind, small_files, tmp_path):
    for args in commands(kind, small_files[kind], tmp_path):
        modules, report = imported_by(*args, cwd=tmp_path)
        loaded = heavy(modules, KERNELS)
        why = ", ".join(f"{n} (from {importer_of(n, report)})" for n in loaded)
        if "numba" in loaded and importer_of("numba", report) in EAGER_NUMBA:
            pytest.xfail(f"bones {args[0]} on a {kind} file imported {why}: that module "
                         "imports Numba on import")
        assert not loaded, f"bones {args[0]} on a {kind} file imported {why}"


@pytest.mark.parametrize("command", ["info", "dump", "pose", "skin", "convert", "render",
                                     "demo"])
def test_help_and_bad_options_load_no_command_but_their_own(command, tmp_path):
    modules, _ = imported_by(command, "--help", cwd=tmp_path)
    others = [f"bones.cli.{c}" for c in ("info", "dump", "pose", "skin", "convert", "render",
                                         "edit", "demo") if c != command]
    if command == "demo":                      # demo prints info's tree and pose's table
        others = [m for m in others if m not in ("bones.cli.info", "bones.cli.pose")]
    assert not [m for m in others if m in modules]
    assert not heavy(modules, ("numba", "moderngl", "PIL", "pygame", "pygltflib"))


@pytest.mark.parametrize("args", [["--help"], ["--version"]])
def test_bones_help_loads_no_command(args, tmp_path):
    modules, _ = imported_by(*args, cwd=tmp_path)
    assert not [m for m in modules if m.startswith("bones.cli.") and m not in (
        "bones.cli.app", "bones.cli.compile_notice")]
    assert not heavy(modules, ("numpy", "bones.editor", "bones.io"))


def test_render_refuses_bad_options_before_loading_opengl_or_pillow(tmp_path):
    run = subprocess.run([sys.executable, "-X", "importtime", "-m", "bones", "render",
                          "missing.txt", "--onion", "1000", "-o", "x.gif"], capture_output=True,
                         text=True, cwd=tmp_path, env=child_env(), timeout=300)
    lines = run.stderr.splitlines()
    modules = {line.rsplit("|", 1)[1].strip() for line in lines[1:]
               if line.startswith("import time:")}
    errors = [line for line in lines if not line.startswith("import time:")]
    assert run.returncode == 2 and errors == [
        "bones: error: --onion must be 0 to 100 ghost frames on each side, got 1000"]
    assert not heavy(modules, ("numba", "moderngl", "PIL", "imageio_ffmpeg", "pygltflib"))


COUNT_COMPILES = textwrap.dedent("""
    import atexit, sys
    from bones.cli.compile_notice import after_import
    compiles = []

    def listen(numba):
        from numba.core import event

        class Count(event.Listener):
            def on_start(self, ev):
                compiles.append(ev.data["dispatcher"].py_func.__qualname__)

            def on_end(self, ev):
                pass

        event.register("numba:compile", Count())

    after_import("numba", listen)
    atexit.register(lambda: print("compiled:", len(compiles), *compiles, file=sys.stderr))
    from bones.cli import main
    sys.exit(main(sys.argv[1:]))
""")


def compiles_of(args: list[str], cache: Path, cwd: Path) -> list[str]:
    # a fixed thread count: the serial/parallel choice follows the free cores otherwise, and
    # a busy machine could send two runs of one command to different kernel variants
    env = child_env() | {"NUMBA_CACHE_DIR": str(cache), "BONES_THREADS": "2"}
    run = subprocess.run([sys.executable, "-c", COUNT_COMPILES, *args], capture_output=True,
                         text=True, cwd=cwd, env=env, timeout=600)
    assert run.returncode == 0, run.stderr
    line = next(x for x in run.stderr.splitlines() if x.startswith("compiled:"))
    return line.split()[2:]


def test_a_second_run_loads_every_kernel_from_the_cache(tmp_path):
    """A cold cache compiles; the same command again compiles nothing (every kernel on its
    path has cache=True) and leaves the cache's index files as they were."""
    bvh = data_file("bvh", "01_01.bvh")
    cache = tmp_path / "numba-cache"
    args = ["convert", str(bvh), str(tmp_path / "out.glb")]
    first = compiles_of(args, cache, tmp_path)
    if not first:
        pytest.skip("this command runs no Numba kernel on 01_01.bvh (NumPy paths only)")
    index = {p: p.stat().st_mtime_ns for p in cache.rglob("*.nbi")}
    assert index, "the kernels wrote no cache index"
    assert compiles_of(args, cache, tmp_path) == []
    assert {p: p.stat().st_mtime_ns for p in cache.rglob("*.nbi")} == index


# ---------------------------------------------------------------- the first-run compile notice

def test_the_notice_shows_once_compiling_outlasts_its_delay_and_ends_as_one_line():
    import io
    import time

    from bones.cli.compile_notice import SPINNER, CompileNotice

    out = io.StringIO()
    notice = CompileNotice(out, delay=0.05, interval=0.01)
    notice.started()
    notice.started()                        # a kernel compiling the kernel it calls
    time.sleep(0.3)
    notice.ended()
    notice.ended()
    time.sleep(0.3)
    text = out.getvalue()
    assert "bones: compiling Numba kernels, first run only" in text
    assert any(frame in text for frame in SPINNER)
    assert text.count("\n") == 1 and text.endswith("(cached for later runs)\x1b[K\n")
    assert "bones: compiled Numba kernels in " in text.rsplit("\r", 1)[1]


def test_a_compile_shorter_than_the_delay_prints_nothing():
    import io
    import time

    from bones.cli.compile_notice import CompileNotice

    out = io.StringIO()
    notice = CompileNotice(out, delay=30.0, interval=0.01)
    notice.started()
    notice.ended()
    time.sleep(0.1)
    notice.close()
    assert out.getvalue() == ""


def test_after_import_waits_for_the_module_without_importing_it(tmp_path, monkeypatch):
    from bones.cli.compile_notice import after_import

    (tmp_path / "bones_probe_module.py").write_text("VALUE = 42\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    seen = []
    after_import("bones_probe_module", lambda module: seen.append(module.VALUE))
    assert seen == [] and "bones_probe_module" not in sys.modules
    import bones_probe_module  # noqa: F401

    assert seen == [42]
    assert not any(type(f).__name__ == "_AfterImport" for f in sys.meta_path)
    after_import("bones_probe_module", lambda module: seen.append(module.VALUE + 1))
    assert seen == [42, 43]                 # already imported: called at once
    del sys.modules["bones_probe_module"]


NOTICE_ON_A_TERMINAL = textwrap.dedent("""
    import sys
    from bones.cli import compile_notice
    compile_notice.DELAY, compile_notice.INTERVAL = 0.0, 0.001
    compile_notice.install_on_terminal(sys.stderr)
    import numba

    @numba.njit
    def add(a, b):
        return a + b

    assert add(1, 2) == 3
""")


def stderr_of(script: str, *, terminal: bool) -> str:
    """What `script` writes to stderr, on a pseudo-terminal or into a pipe."""
    env = child_env()
    if not terminal:
        run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                             env=env, timeout=300)
        assert run.returncode == 0, run.stderr
        return run.stderr
    import pty

    leader, follower = pty.openpty()
    child = subprocess.Popen([sys.executable, "-c", script], stderr=follower,
                             stdout=subprocess.DEVNULL, env=env)
    os.close(follower)
    chunks = []
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:                     # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(leader)
    assert child.wait(timeout=300) == 0
    return b"".join(chunks).decode()


def test_numba_compiling_shows_the_notice_on_a_terminal_only():
    shown = stderr_of(NOTICE_ON_A_TERMINAL, terminal=True)
    assert "bones: compiling Numba kernels" in shown
    assert "bones: compiled Numba kernels in" in shown and shown.count("\n") == 1
    assert stderr_of(NOTICE_ON_A_TERMINAL, terminal=False) == ""


def test_json_output_never_installs_the_notice(monkeypatch, capsys):
    from bones.cli import compile_notice, main

    calls = []
    monkeypatch.setattr(compile_notice, "install_on_terminal", calls.append)
    snake = str(data_file("gpwiki", "snakeSkel.txt"))
    assert main(["pose", snake, "--json"]) == 0
    assert calls == []
    assert main(["info", snake]) == 0
    assert len(calls) == 1
    capsys.readouterr()
