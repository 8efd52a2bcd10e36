"""Running a reader on a hostile file in a child process with capped memory and time.

A hostile file must give a FormatError (or the CLI's one clean line), never exhaust the
machine: each case runs ``bones.load`` (or a ``bones`` command) in a fresh interpreter whose
address space and CPU time are limited with ``resource.setrlimit``, and reports what happened.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

#: Default caps: 1 GiB of address space and 60 s of CPU time per case.
MEMORY_CAP = 1 << 30
TIME_CAP = 60

_LOAD = """
import json, sys
import bones
try:
    asset = bones.load(sys.argv[1], **json.loads(sys.argv[2]))
except bones.FormatError as e:
    print(json.dumps({"outcome": "FormatError", "message": str(e)}))
except BaseException as e:
    print(json.dumps({"outcome": type(e).__name__, "message": str(e)}))
else:
    print(json.dumps({"outcome": "ok", "message": "", "bones": asset.skeleton.n_bones}))
"""


@dataclass(frozen=True)
class Outcome:
    """What a capped child reported: ``outcome`` is "ok", "FormatError", another exception's
    class name, or "killed" (over a cap); ``message`` its text; ``output`` all it printed."""

    outcome: str
    message: str
    output: str
    returncode: int


def _capper(memory: int, seconds: int):
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        resource.setrlimit(resource.RLIMIT_CPU, (seconds, seconds))
    return limit


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def run_capped(args: list[str], *, memory: int = MEMORY_CAP, seconds: int = TIME_CAP,
               cwd: str | os.PathLike | None = None) -> subprocess.CompletedProcess[str]:
    """Run ``python ARGS...`` under the caps; the wall clock is cut at twice the CPU cap."""
    return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                          preexec_fn=_capper(memory, seconds), env=_env(), cwd=cwd,
                          timeout=2 * seconds + 30, check=False)


def load_capped(path: str | os.PathLike, *, memory: int = MEMORY_CAP, seconds: int = TIME_CAP,
                **options: object) -> Outcome:
    """``bones.load(path, **options)`` in a capped child: what came of it."""
    proc = run_capped(["-c", _LOAD, os.fspath(path), json.dumps(options)], memory=memory,
                      seconds=seconds)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        return Outcome("killed", proc.stderr[-2000:], proc.stdout + proc.stderr,
                       proc.returncode)
    report = json.loads(lines[-1])
    return Outcome(report["outcome"], report["message"], proc.stdout + proc.stderr,
                   proc.returncode)


def cli_capped(*args: str, memory: int = MEMORY_CAP, seconds: int = TIME_CAP,
               cwd: str | os.PathLike | None = None) -> subprocess.CompletedProcess[str]:
    """``bones ARGS...`` (as ``python -m bones``) in a capped child."""
    return run_capped(["-m", "bones", *args], memory=memory, seconds=seconds, cwd=cwd)
