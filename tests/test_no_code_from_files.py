"""No code from files: nothing in bones may run code that an input file carries.

The readers take data only. This walks the syntax tree of every module in ``src/bones`` and
fails on any use of Python's code-running or object-unpickling machinery, so that a later
change cannot bring it in unnoticed.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src" / "bones"

#: Modules that unpickle or otherwise rebuild arbitrary objects from bytes.
UNSAFE_MODULES = {"pickle", "cPickle", "_pickle", "marshal", "shelve", "dill", "cloudpickle",
                  "joblib", "yaml", "jsonpickle"}
#: Built-ins that run code given as text.
UNSAFE_CALLS = {"eval", "exec", "compile", "__import__", "execfile"}


def _problems(tree: ast.AST) -> list[str]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [f"import {a.name}" for a in node.names
                      if a.name.split(".")[0] in UNSAFE_MODULES]
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module.split(".")[0] in UNSAFE_MODULES:
                found.append(f"from {node.module} import ...")
        elif isinstance(node, ast.Call):
            func = node.func
            if isinstance(func, ast.Name) and func.id in UNSAFE_CALLS:
                found.append(f"{func.id}(...)")
            for kw in node.keywords:
                if (kw.arg == "allow_pickle" and isinstance(kw.value, ast.Constant)
                        and kw.value.value is not False):
                    found.append("allow_pickle=True")
    return found


def _modules() -> list[Path]:
    return sorted(SRC.rglob("*.py"))


def test_the_package_is_there() -> None:
    assert len(_modules()) > 50


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(SRC)))
def test_module_runs_no_code_from_input(path: Path) -> None:
    problems = _problems(ast.parse(path.read_text(encoding="utf-8"), str(path)))
    assert problems == [], f"{path}: {problems}"


@pytest.mark.parametrize("source, bad", [
    ("import pickle", True), ("from marshal import loads", True), ("eval(text)", True),
    ("exec(code, {})", True), ("np.load(f, allow_pickle=True)", True),
    ("np.load(f, allow_pickle=False)", False), ("json.loads(text)", False),
    ("re.compile(pattern)", False),
])
def test_the_check_itself(source: str, bad: bool) -> None:
    assert bool(_problems(ast.parse(source))) is bad
