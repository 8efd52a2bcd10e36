"""Shared test fixtures: where other people's files live, and Hypothesis profiles."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

REPO = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("BONES_DATA", REPO.parent / "shared" / "data"))

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=100)
settings.register_profile("dev", deadline=None, max_examples=100)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


def data_file(*parts: str) -> Path:
    """A file from the shared test data; the test skips, saying so, where it is missing."""
    path = DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"test data {path} is missing (set BONES_DATA to the shared data folder)")
    return path


@pytest.fixture
def user_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The test's own user cache folder (``$XDG_CACHE_HOME`` under tmp_path), so nothing a
    test keeps there (the editor's files for the built-in human) reaches the real one; the
    path returned is its ``bones`` folder."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache" / "bones"
