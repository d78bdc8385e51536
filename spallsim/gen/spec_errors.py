"""The one-line messages every spec check reports in: ``key.path=value message``, one line per bad field.

:class:`SpecError` carries such lines out of a pydantic validator (each with its key path relative to the field
validated); :func:`spallsim.gen.spec.format_validation_error` prefixes the field's own location. The same format
serves the ``--set`` overrides (:mod:`spallsim.gen.overrides`).
"""

import difflib
import json
import re

#: The value of a line that names no value (a missing key, a whole-section message).
_NO_VALUE = object()


class SpecError(ValueError):
    """Bad fields found by a check, each ``(relative key path, value, message)``.

    Raised inside validators; :func:`spallsim.gen.spec.format_validation_error` prefixes each path with the
    location pydantic reports, so that a check can name sub-keys (``low``, ``values[2]``) of the field it validates.
    """

    def __init__(self, lines):
        self.lines = [(tuple(p) if isinstance(p, (tuple, list)) else (p,), v, m) for p, v, m in lines]
        super().__init__("; ".join(_line(p, v, m) for p, v, m in self.lines))


def _path_text(parts) -> str:
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
            continue
        p = p if re.fullmatch(r"[A-Za-z0-9_-]+", p) else json.dumps(p)  # as TOML would quote the key
        out += f".{p}" if out else p
    return out or "spec"


def _line(path, value, message) -> str:
    if value is _NO_VALUE:
        return f"{_path_text(path)} {message}"
    text = repr(value)
    return f"{_path_text(path)}={text if len(text) <= 80 else text[:77] + '...'} {message}"


def _unknown(value, choices) -> str:
    """The message for a name that is not one of ``choices``, with the closest match."""
    choices = [str(c) for c in choices]
    close = difflib.get_close_matches(str(value), choices, n=1, cutoff=0.3)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"is unknown; valid values are {', '.join(map(repr, choices))}{hint}"
