"""Helpers of the rendering tests: a headless renderer or a stated skip, and golden images
compared by a per-pixel difference statistic with a tolerance (Mesa versions rasterise a few
edge pixels differently, so exact hashes would break for nothing)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

GOLDEN = Path(__file__).resolve().parent / "golden"


def headless(size=(400, 400), samples=0):
    """A headless renderer, or skip saying why no OpenGL context opens here."""
    from bones.render import NoContextError, Renderer

    try:
        return Renderer.headless(size, samples=samples)
    except NoContextError as e:
        pytest.skip(f"no OpenGL context: {e}")


def difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(mean absolute difference over pixels and RGB channels in 0..255, fraction of the
    drawn pixels (those differing from the corner's background in either image) whose
    largest channel difference exceeds 64). The second is what notices a missing bone in a
    picture that is mostly background."""
    a3, b3 = a[..., :3].astype(np.int16), b[..., :3].astype(np.int16)
    d = np.abs(a3 - b3).max(axis=-1)
    ink = (np.abs(a3 - a3[0, 0]).max(-1) > 16) | (np.abs(b3 - b3[0, 0]).max(-1) > 16)
    return float(np.abs(a3 - b3).mean()), float((d > 64).sum() / max(ink.sum(), 1))


def assert_golden(image: np.ndarray, name: str, mean_tol: float = 1.5,
                  frac_tol: float = 0.04) -> None:
    """Compare with tests/golden/NAME.png. BONES_UPDATE_GOLDEN=1 rewrites the golden; a
    missing one is written and the test fails, asking for it to be looked at."""
    path = GOLDEN / f"{name}.png"
    if os.environ.get("BONES_UPDATE_GOLDEN") or not path.exists():
        GOLDEN.mkdir(exist_ok=True)
        Image.fromarray(image).save(path, optimize=True)
        if not os.environ.get("BONES_UPDATE_GOLDEN"):
            pytest.fail(f"{path} did not exist; written now: look at it before trusting it")
        return
    golden = np.asarray(Image.open(path).convert("RGBA"))
    assert golden.shape == image.shape, f"{name}: size {image.shape} vs golden {golden.shape}"
    mean, frac = difference(image, golden)
    assert mean <= mean_tol and frac <= frac_tol, (
        f"{name}: mean difference {mean:.3f} (tolerance {mean_tol}), {100 * frac:.3f}% of "
        f"the drawn pixels off by more than 64 (tolerance {100 * frac_tol:.2f}%)")
