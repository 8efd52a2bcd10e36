"""Arrays that a reader fills completely right after making them.

A fresh array's memory is mapped page by page as it is first written, one page fault per
4 KiB; where faults are dear (virtual machines and sandboxes: 2-5 µs each, more than the
writing itself), a reader's large outputs cost more to touch than to compute. :func:`filled_soon`
maps arrays of :data:`PREFAULT_MIN_BYTES` or more with all their pages at once
(``MAP_POPULATE``, one system call) where the platform has it, and makes smaller ones with
NumPy. The memory is the array's own: it goes back to the system when the last view of the
array goes.
"""

from __future__ import annotations

import mmap

import numpy as np
from numpy.typing import DTypeLike, NDArray

#: Arrays of this many bytes or more are mapped with their pages present.
PREFAULT_MIN_BYTES = 1 << 20
_POPULATE = getattr(mmap, "MAP_POPULATE", 0)


def filled_soon(shape: tuple[int, ...], dtype: DTypeLike = np.float64) -> NDArray:
    """An uninitialised, writable, C-contiguous array like ``np.empty(shape, dtype)``, for
    a caller that writes all of it at once: its pages come mapped in one go where the array
    is large and the platform can (Linux), so the writing takes no page faults."""
    dtype = np.dtype(dtype)
    count = 1
    for n in shape:
        count *= int(n)
    size = count * dtype.itemsize
    if size < PREFAULT_MIN_BYTES or not _POPULATE:
        return np.empty(shape, dtype)
    try:
        memory = mmap.mmap(-1, size, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | _POPULATE)
    except OSError:  # no address space or mapping left: let NumPy say so, or manage
        return np.empty(shape, dtype)
    return np.frombuffer(memory, dtype=dtype, count=count).reshape(shape)
