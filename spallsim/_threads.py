"""One thread count pinned for a block and restored after it, for numba and torch alike; the cores this process may
use."""

from __future__ import annotations

import contextlib
import os


@contextlib.contextmanager
def pinned_threads(get_threads, set_threads, n: int = 1):
    """Run the block with ``set_threads(n)``, then restore what ``get_threads()`` gave before."""
    before = get_threads()
    set_threads(n)
    try:
        yield
    finally:
        set_threads(before)


def default_workers() -> int:
    """Cores this process may use."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)
