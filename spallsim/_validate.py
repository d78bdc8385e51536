"""One-line input checks shared by every public constructor.

Each check raises :class:`ValueError` whose message names the field, the value and the valid
range, so that bad input is refused before any work starts.
"""

from __future__ import annotations

import difflib
import math


def check_range(name: str, value, low=None, high=None, *, low_open=True, high_open=True) -> float:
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


def check_positive(name: str, value) -> float:
    """``value`` must be a finite number > 0."""
    return check_range(name, value, 0.0, math.inf)


def check_choice(name: str, value: str, choices) -> str:
    """``value`` must be one of ``choices``; the error suggests the closest match."""
    choices = list(choices)
    if value in choices:
        return value
    close = difflib.get_close_matches(str(value), [str(c) for c in choices], n=1, cutoff=0.3)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(f"{name}={value!r} is unknown; valid values are {', '.join(map(repr, choices))}{hint}")
