"""Counting work instead of timing it: how many Python-level calls a piece of code makes.

Tests of linear growth compare the counts at two sizes, which a loaded machine cannot disturb.
"""

from __future__ import annotations

import cProfile
import pstats
from collections.abc import Callable


def profiled_calls(call: Callable[[], object]) -> int:
    """The number of Python-level function calls `call()` makes (cProfile's total)."""
    profile = cProfile.Profile()
    profile.enable()
    call()
    profile.disable()
    return pstats.Stats(profile).total_calls
