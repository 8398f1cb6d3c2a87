"""Hand memory that closed sessions freed back to the system.

A closed tab's session frees its MuJoCo data, meshes and message buffers, but glibc keeps the
freed pages in its per-thread arenas: measured over 300 connect/disconnect cycles, the server's
RSS grew by ~685 MB with no session or Python object left alive, and ``malloc_trim(0)`` brought
it back to ~90 MB above the start, flat from one hundred cycles to the next (benchmark 6). So the
server collects and trims after tabs close (a full collection, at most every
``TRIM_PERIOD_S``).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import gc
import logging

LOGGER = logging.getLogger("lab.server")


@functools.cache
def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        libc.malloc_trim  # noqa: B018  (glibc only)
    except (OSError, AttributeError):
        return None
    return libc


def release_freed_memory() -> bool:
    """Collect the garbage closed sessions left in reference cycles, then return freed heap
    pages to the system (glibc's ``malloc_trim``); False where there is no glibc."""
    gc.collect()
    libc = _libc()
    if libc is None:
        return False
    libc.malloc_trim(0)
    return True
