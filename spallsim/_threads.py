"""One thread count pinned for a block and restored after it, for numba and torch alike."""

from __future__ import annotations

import contextlib


@contextlib.contextmanager
def pinned_threads(get_threads, set_threads, n: int = 1):
    """Run the block with ``set_threads(n)``, then restore what ``get_threads()`` gave before."""
    before = get_threads()
    set_threads(n)
    try:
        yield
    finally:
        set_threads(before)
