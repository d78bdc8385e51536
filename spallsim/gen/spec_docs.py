"""The key table of a spec (README's "Spec keys", written by ``scripts/readme_tables.py``): one row per key with
its type, unit and range, default and meaning, read from the pydantic models themselves (field descriptions,
:class:`~spallsim.gen.distributions.Bounds`, :class:`~spallsim.gen.distributions.Names`), so that it cannot drift
from what the spec accepts. :func:`spallsim.gen.spec.spec_table_markdown` is the corpus spec's."""

from collections.abc import Mapping, Sequence
from typing import Literal, get_args, get_origin

from pydantic import BaseModel

from spallsim.gen.distributions import DIST_MODELS, NAME_MODELS, _bounds_of, _is_names, _names_of, _tags, _unwrap
from spallsim.gen.toml_writer import _toml_value


def _type_text(tp) -> str:
    tp = _unwrap(tp)
    origin = get_origin(tp)
    if _is_names(tp):
        return "name distribution"
    if _tags(tp):
        return "distribution" if "fixed" in _tags(tp) else "table"
    if origin is Literal:
        return " \\| ".join(f'"{a}"' for a in get_args(tp))
    if origin is list:
        return f"list of {_type_text(get_args(tp)[0])}"
    if origin is tuple:
        return f"[{_type_text(get_args(tp)[0])}, {_type_text(get_args(tp)[0])}]"
    if origin is dict:
        return f"table of {_type_text(get_args(tp)[1])}"
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return "table"
    return getattr(tp, "__name__", str(tp))


def _default_text(field) -> str:
    if field.is_required():
        return "required"
    value = field.get_default(call_default_factory=True)
    if isinstance(value, BaseModel):
        data = value.model_dump(exclude_none=True)
        return "`" + (_toml_value(data["value"]) if set(data) == {"dist", "value"} else _toml_value(data)) + "`"
    return "none" if value is None else f"`{_toml_value(value)}`"


def _row(section: str, key: str, field, annotation=None) -> str:
    annotation = field.annotation if annotation is None else annotation
    bounds, names = _bounds_of(annotation, field.metadata), _names_of(annotation, field.metadata)
    unit = f"[{bounds.unit}] " if bounds and bounds.unit else ""
    rng = unit + (bounds.text() if bounds else names.text() if names else "")
    return _md_row(section, f"`{key}`", _type_text(annotation), rng.strip() or "–", _default_text(field),
                   field.description or "")


def _md_row(*cells) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") if i == 5 else c for i, c in enumerate(cells)) + " |"


def _section_row(key: str, field) -> str:
    """The row of a table-valued key itself: whether it may be omitted, and what it holds."""
    return _md_row(key, f"`[{key}]`", "table", "–", _default_text(field), field.description or "")


def _section_rows(section: str, model) -> list[str]:
    return [_row(section, k, f) for k, f in model.model_fields.items()]


def key_table_markdown(root: type[BaseModel], key_names: Mapping[str, Sequence[str]]) -> str:
    """A Markdown table of every key of ``root`` and its sections (section, key, type, unit/range, default,
    meaning), then of every distribution's keys; ``key_names`` names the keys a table of names takes (its
    dict-valued fields), ``<name>`` for the others."""
    top, sections = [], []
    for key, field in root.model_fields.items():
        tp = _unwrap(field.annotation)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            sections += [_section_row(key, field)] + _section_rows(key, tp)
        elif _tags(tp):
            sections.append(_section_row(key, field))
            for tag, model in _tags(tp).items():
                sections += _section_rows(f'{key} (method = "{tag}")', model)
        elif get_origin(tp) is dict:
            name = " / ".join(key_names[key]) if key in key_names else "<name>"
            sections.append(_row(key, name, field, get_args(tp)[1]))
        else:
            top.append(_row("(top level)", key, field))
    rows = ["| section | key | type | unit / range | default | meaning |", "|---|---|---|---|---|---|"] + top + sections
    for model in DIST_MODELS:
        rows += _section_rows(f'distribution `{model.model_fields["dist"].default}`', model)
    for model in NAME_MODELS:
        rows += _section_rows(f'name distribution `{model.model_fields["dist"].default}`', model)
    return "\n".join(rows) + "\n"
