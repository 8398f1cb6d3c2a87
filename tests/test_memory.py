"""Freed memory handed back to the system (glibc), or nothing done elsewhere."""

from __future__ import annotations

import platform

from lab.server.memory import release_freed_memory


def test_freed_memory_is_handed_back_on_glibc_and_nothing_breaks_elsewhere() -> None:
    released = release_freed_memory()
    assert released == (platform.libc_ver()[0] == "glibc")
