"""Counting work instead of timing it: how many Python-level calls a piece of code makes.

Tests of linear growth compare the counts at two sizes, which a loaded machine cannot disturb.
"""

from __future__ import annotations

import cProfile
import pstats
from collections.abc import Callable


def profiled_calls(call: Callable[[], object]) -> int:
    """The number of Python-level function calls `call()` makes (cProfile's total).

    `call()` runs once unprofiled first, so that a Numba kernel it compiles or loads from the
    cache on first use is neither counted nor compiled under the profiler (which slows Numba's
    compiler by orders of magnitude)."""
    call()
    profile = cProfile.Profile()
    profile.enable()
    call()
    profile.disable()
    return pstats.Stats(profile).total_calls
