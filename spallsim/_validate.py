"""One-line input checks shared by every public constructor.

Each check raises :class:`ValueError` whose message names the field, the value and the valid
range, so that bad input is refused before any work starts.
"""

from __future__ import annotations

import difflib
import math
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TypeVar

_T = TypeVar("_T")

GIB = 2.0**30


def check_range(name: str, value: Any, low: float | None = None, high: float | None = None, *, low_open: bool = True,
                high_open: bool = True) -> float:
    """Return ``float(value)`` or raise a one-line ``ValueError`` naming ``name`` and the range.

    ``low_open``/``high_open`` say whether the bound itself is excluded.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} is not a number") from None
    ok = not math.isnan(x)
    if ok and low is not None:
        ok = x > low if low_open else x >= low
    if ok and high is not None:
        ok = x < high if high_open else x <= high
    if not ok:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        bracket = ("(" if low_open else "[") + f"{lo}, {hi}" + (")" if high_open else "]")
        raise ValueError(f"{name}={value!r} is out of range; valid range is {bracket}")
    return x


def check_positive(name: str, value: Any) -> float:
    """``value`` must be a finite number > 0."""
    return check_range(name, value, 0.0, math.inf)


def check_choice(name: str, value: _T, choices: Iterable[_T]) -> _T:
    """``value`` must be one of ``choices``; the error suggests the closest match."""
    choices = list(choices)
    if value in choices:
        return value
    close = difflib.get_close_matches(str(value), [str(c) for c in choices], n=1, cutoff=0.3)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(f"{name}={value!r} is unknown; valid values are {', '.join(map(repr, choices))}{hint}")


def available_memory_bytes() -> float:
    """Memory this machine can give a new allocation now [bytes]: psutil's ``available`` where installed (it
    counts reclaimable caches), else the free physical pages."""
    try:
        import psutil
    except ImportError:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    return float(psutil.virtual_memory().available)


def check_memory(what: str, n_bytes: float, hint: str) -> None:
    """Refuse, before allocating, a request for more memory than is available (one line, in GiB).

    Only requests that cannot succeed are refused (the limit is all the memory available now, not a share of
    it), so that the check does not depend on what else happens to run.
    """
    limit = available_memory_bytes()
    if n_bytes > limit:
        raise ValueError(f"{what} needs about {n_bytes / GIB:.4g} GiB, more than the {limit / GIB:.4g} GiB of memory "
                         f"available; {hint}")


def check_output_folder(name: str, folder: str | os.PathLike[str],
                        shown: str | os.PathLike[str] | None = None) -> Path:
    """Refuse, before any work, an output folder that cannot be created or written into.

    ``folder`` need not exist; its nearest existing ancestor must be a folder in which a folder can be made
    (tried with an empty temporary folder, removed at once: permission bits alone say nothing for root or a
    read-only mount). ``shown`` is the path named in the message (default ``folder``).
    """
    folder = Path(folder)
    label = f"{name}={str(shown if shown is not None else folder)!r}"
    try:
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"{label}: {str(folder)!r} is a file; give a folder")
        base = next(p for p in (folder, *folder.parents) if p.exists())
    except OSError as exc:  # e.g. a name too long for the file system
        raise ValueError(f"{label} is not a usable path ({exc.strerror or exc})") from None
    if not base.is_dir():
        raise ValueError(f"{label} lies under {str(base)!r}, which is a file")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".spallsim-write-check-", dir=base))
    except OSError as exc:
        raise ValueError(f"{label}: cannot write into the folder {str(base)!r} ({exc.strerror or exc})") from None
    return folder
