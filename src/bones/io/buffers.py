"""Arrays that a reader fills completely right after making them.

A fresh array's memory is mapped page by page as it is first written, one page fault per
4 KiB; where faults are dear (virtual machines and sandboxes: 2-5 µs each, more than the
writing itself), a reader's large outputs cost more to touch than to compute. :func:`filled_soon`
makes arrays with NumPy (so memory the process freed is reused, already mapped) and asks
Linux to map the pages of those of :data:`PREFAULT_MIN_BYTES` or more that are not mapped
yet in one system call (``madvise(MADV_POPULATE_WRITE)``, Linux 5.14 and later; elsewhere,
or where it fails, the pages fault in as usual).
"""

from __future__ import annotations

import ctypes
import mmap
import sys
from collections.abc import Callable

import numpy as np
from numpy.typing import DTypeLike, NDArray

#: Arrays of this many bytes or more get their pages mapped at once.
PREFAULT_MIN_BYTES = 1 << 20
#: Linux's madvise advice that maps a range's pages writable, as writes would (5.14+).
MADV_POPULATE_WRITE = 23
_PAGE = mmap.PAGESIZE
_madvise: list[Callable[[int, int, int], int] | None] = []


def _libc_madvise() -> Callable[[int, int, int], int] | None:
    """The C library's madvise, or None where there is none to call (looked up once)."""
    if not _madvise:
        function = None
        if sys.platform.startswith("linux"):
            try:
                function = ctypes.CDLL(None, use_errno=True).madvise
                function.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
                function.restype = ctypes.c_int
            except (OSError, AttributeError):
                function = None
        _madvise.append(function)
    return _madvise[0]


def filled_soon(shape: tuple[int, ...], dtype: DTypeLike = np.float64) -> NDArray:
    """An uninitialised, writable, C-contiguous array like ``np.empty(shape, dtype)``, for
    a caller that writes all of it at once: where it is large and the platform can (Linux),
    the pages not yet mapped are mapped in one go, so the writing takes no page faults."""
    out = np.empty(shape, dtype)
    if out.nbytes >= PREFAULT_MIN_BYTES:
        madvise = _libc_madvise()
        if madvise is not None:
            address = out.ctypes.data
            first_page = address - address % _PAGE
            madvise(first_page, address + out.nbytes - first_page, MADV_POPULATE_WRITE)
    return out
