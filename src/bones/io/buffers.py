"""Arrays that a reader fills completely right after making them.

A fresh array's memory is mapped page by page as it is first written, one page fault per
4 KiB; where faults are dear (virtual machines and sandboxes: 2-5 µs each, more than the
writing itself), a reader's large outputs cost more to touch than to compute. :func:`filled_soon`
maps arrays of :data:`PREFAULT_MIN_BYTES` or more with all their pages at once
(``MAP_POPULATE``, one system call) where the platform has it, and makes smaller ones with
NumPy. The memory is the array's own while any view of it lives; after that the mapping is
kept (up to :data:`POOL_MAX_BYTES` in all) and handed to the next large array of about its
size, whose pages are then already there: reading file after file maps nothing new.
"""

from __future__ import annotations

import mmap
import sys
import threading

import numpy as np
from numpy.typing import DTypeLike, NDArray

#: Arrays of this many bytes or more are mapped with their pages present.
PREFAULT_MIN_BYTES = 1 << 20
#: Mappings kept for reuse hold at most this many bytes together; larger arrays than a
#: quarter of it are not kept.
POOL_MAX_BYTES = 64 << 20
_POPULATE = getattr(mmap, "MAP_POPULATE", 0)
_pool: list[mmap.mmap] = []
_pool_lock = threading.Lock()


def _references(memory: mmap.mmap) -> int:
    return sys.getrefcount(memory)


def _unused_references() -> int:
    """What :func:`_references` says of a pooled mapping no array uses (CPython counts
    the pool's reference, the caller's and the call's)."""
    probe = [mmap.mmap(-1, mmap.PAGESIZE)]
    for memory in probe:
        return _references(memory)
    raise AssertionError("unreachable")


_UNUSED = _unused_references()


def _take(size: int) -> mmap.mmap | None:
    """A kept mapping of `size` to 2 * `size` bytes that no array uses, or None."""
    for memory in _pool:
        if size <= len(memory) <= 2 * size and _references(memory) <= _UNUSED:
            return memory
    return None


def _keep(memory: mmap.mmap) -> None:
    """Keep `memory` for reuse if it fits, dropping unused mappings to make room."""
    if len(memory) > POOL_MAX_BYTES // 4:
        return
    held = sum(len(m) for m in _pool)
    for old in list(_pool):
        if held + len(memory) <= POOL_MAX_BYTES:
            break
        if _references(old) <= _UNUSED + 1:  # the loop holds one more reference
            _pool.remove(old)
            held -= len(old)
    if held + len(memory) <= POOL_MAX_BYTES:
        _pool.append(memory)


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
    with _pool_lock:
        memory = _take(size)
        if memory is None:
            try:
                memory = mmap.mmap(-1, size,
                                   flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | _POPULATE)
            except OSError:  # no address space or mapping left: let NumPy say so, or manage
                return np.empty(shape, dtype)
            _keep(memory)
    return np.frombuffer(memory, dtype=dtype, count=count).reshape(shape)
