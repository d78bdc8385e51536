"""``--set KEY=VALUE`` overrides: a raw spec (the parsed TOML, before validation) with dotted keys replaced.

:func:`apply_overrides` is what :func:`spallsim.gen.spec.load_spec` applies before validating, so an override is
refused like a key of the file; a bad override itself (not ``KEY=VALUE``, a value that is not TOML) is refused
first, one line each.
"""

import copy
import re
import tomllib
from collections.abc import Iterable

from spallsim.gen.spec_errors import _line, _path_text

_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.+-]*")  # what a user meant as a string but did not quote
# tomllib's position is in "v = VALUE", not in what the user typed
_TOML_POSITION = re.compile(r"\s*\(at (line \d+, column \d+|end of document)\)$")


def apply_overrides(data: dict, overrides: Iterable[str]) -> dict:
    """A raw spec (the parsed TOML, before validation) with ``KEY=VALUE`` overrides applied in order.

    Parameters
    ----------
    data : dict
        The spec as ``tomllib`` parses it; not modified.
    overrides : sequence of str
        Each ``KEY=VALUE``: ``KEY`` a dotted key path (``n_samples``, ``window.fs_hz``, ``sensor.snr_db``,
        ``bearings.custom.b.n_balls``), ``VALUE`` one TOML value (``12000``, ``'"sinusoid"'``, ``'["6203"]'``,
        ``'{dist = "uniform", low = 0, high = 10}'``). The value replaces what the key held, a whole section
        too (``bearings={names = ["b"], custom = {...}}``); missing tables on the path are created.

    Returns
    -------
    dict
        A new raw spec; :meth:`CorpusSpec.from_dict` validates it like a file (unknown keys get a close match,
        bad values their range).

    Raises
    ------
    ValueError
        One line per bad override: not ``KEY=VALUE``, a key that is no dotted key path, a value that is not
        TOML (a bare word is told to quote itself), or a path through a key that holds no table.
    """
    out, lines = copy.deepcopy(data), []
    for item in overrides:
        try:
            path, value = _parse_override(item)
            _set_path(out, path, value)
        except ValueError as exc:
            lines.append(str(exc))
    if lines:
        raise ValueError("\n".join(lines))
    return out


def _parse_override(item: str) -> tuple[tuple, object]:
    """``(key path, value)`` of one ``KEY=VALUE``, or a one-line ValueError."""
    key, sep, text = str(item).partition("=")
    if not sep or not key.strip():
        raise ValueError(f"--set {item!r} is not KEY=VALUE, e.g. --set window.fs_hz=12000")
    path = _key_path(key.strip())
    return path, _override_value(path, text.strip())


def _key_path(key: str) -> tuple:
    """The parts of a dotted TOML key (``operating.rpm``, ``bearings.custom."my b"``)."""
    try:
        node = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        node = None
    path = []
    while isinstance(node, dict) and len(node) == 1:
        (part, node), = node.items()
        path.append(part)
    if node != 0 or not path:
        raise ValueError(f"--set key {key!r} is not a dotted key path such as operating.rpm or sensor.snr_db")
    return tuple(path)


def _override_value(path: tuple, text: str):
    """The TOML value ``text`` of the key at ``path``, or a one-line ValueError."""
    try:
        doc = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError as exc:
        if _BARE_WORD.fullmatch(text):
            raise ValueError(_line(path, text, f"is not a TOML value; quote a string: --set "
                                               f"'{_path_text(path)}=\"{text}\"'")) from None
        reason = _TOML_POSITION.sub("", str(exc))
        raise ValueError(_line(path, text, f"is not a TOML value ({reason}); give a number, a \"quoted string\", "
                                           "a [list] or an {inline = table}")) from None
    if set(doc) != {"v"}:
        raise ValueError(_line(path, text, "is not one TOML value"))
    return doc["v"]


def _set_path(data: dict, path: tuple, value) -> None:
    """Set ``data[path[0]]...[path[-1]] = value``, creating missing tables; a non-table on the way is refused."""
    node = data
    for i, part in enumerate(path[:-1]):
        if part not in node:
            node[part] = {}
        elif i == 0 and part == "bearings" and isinstance(node[part], list):  # `bearings = [...]` means names
            node[part] = {"names": node[part]}
        if not isinstance(node[part], dict):
            here = path[:i + 1]
            raise ValueError(_line(here, node[part], f"is not a table, so {_path_text(path)} cannot be set; set "
                                                     f"{_path_text(here)} itself"))
        node = node[part]
    node[path[-1]] = value
