"""Corpus specs: one TOML file that says what a training corpus holds and how every sample is drawn.

A spec names the corpus, its root seed and size, the window (duration, sampling rate), the catalog bearings,
the shares of the fault classes, the distributions of the defect's size, position and profile, of the operating
point (speed, its profile over the window, load and its direction) and of any sensor/interference parameter, the
train/validation/test split design and the Parquet shard size::

    name = "demo"
    root_seed = 7
    n_samples = 48
    [faults]
    healthy = 0.5
    outer_race = 0.5
    [defect]
    length_mm = {dist = "loguniform", low = 0.3, high = 3.0}
    depth_mm = {dist = "uniform", low = 0.1, high = 0.3}
    [operating]
    rpm = {dist = "uniform", low = 900, high = 1800}
    load_n = 1000                                   # a bare number is a fixed value

:func:`load_spec` and :func:`load_preset` return a validated, immutable :class:`CorpusSpec` or raise one
:class:`ValueError` listing every bad field, one line each (``operating.rpm.low=-5.0 is out of range; valid
range is (0, 60000)``). Both take ``overrides``, ``KEY=VALUE`` strings applied on top of the file
(:func:`apply_overrides`, the command line's ``--set``). :func:`spec_table_markdown` documents every key from the
models themselves.

The spec is this module (:class:`CorpusSpec`: the top-level keys, ``[faults]``, ``[sensor]`` and the checks across
sections; loading; the error messages) and the modules it assembles, whose names it re-exports:
:mod:`~spallsim.gen.distributions` (the ``{dist = ...}`` tables, :class:`Bounds`, :class:`Names`),
:mod:`~spallsim.gen.spec_sections` (``[window]``, ``[bearings]``, ``[defect]``, ``[operating]``, ``[splits]``),
:mod:`~spallsim.gen.plan` (seeds and streams, the sampling plan :meth:`CorpusSpec.plan`),
:mod:`~spallsim.gen.overrides` (``--set``), :mod:`~spallsim.gen.spec_errors` (the one-line messages),
:mod:`~spallsim.gen.toml_writer` (:meth:`CorpusSpec.to_toml`) and :mod:`~spallsim.gen.spec_docs` (the key table).
"""

import difflib
import importlib.resources
import keyword
import math
import os
import re
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

import numpy as np
import pandas as pd
from pydantic import AfterValidator, BaseModel, Field, TypeAdapter, ValidationError, field_validator

from spallsim.gen.distributions import (
    _SUM_TOL,
    DIST_MODELS,
    NAME_MODELS,
    Bounds,
    Choice,
    ChoiceName,
    Distribution,
    Fixed,
    FixedName,
    Integer,
    LogUniform,
    NameDistribution,
    Names,
    Normal,
    Number,
    Share,
    Uniform,
    _bounds_of,
    _Dist,
    _is_names,
    _Model,
    _names_of,
    _tags,
    _unwrap,
)
from spallsim.gen.overrides import apply_overrides
from spallsim.gen.plan import (
    DEFECT_KIND_NAMES,
    FAULT_CLASSES,
    HEALTHY,
    MULTIPLE,
    MULTIPLE_PAIRS,
    PLAN_COLUMNS,
    sample_seed_sequence,
    sampling_plan,
)
from spallsim.gen.sensor import PARAM_RANGES
from spallsim.gen.spec_docs import key_table_markdown
from spallsim.gen.spec_errors import _NO_VALUE, SpecError, _line, _unknown
from spallsim.gen.spec_sections import (
    HOLDOUT_KEYS,
    MAX_DEFECT_LENGTH_MM,
    PROFILE_NAMES,
    SPEED_PROFILES,
    SPLITS,
    Bearings,
    CustomBearing,
    Defect,
    HoldoutKey,
    HoldoutSplit,
    OperatingSection,
    RandomSplit,
    Splits,
    Window,
)
from spallsim.gen.toml_writer import _toml_document

__all__ = [
    "DEFECT_KIND_NAMES", "DIST_MODELS", "FAULT_CLASSES", "HEALTHY", "HOLDOUT_KEYS", "MAX_DEFECT_LENGTH_MM", "MULTIPLE",
    "MULTIPLE_PAIRS",
    "NAME_MODELS", "PLAN_COLUMNS", "PROFILE_NAMES", "SPEED_PROFILES", "SPLITS", "Bearings", "Bounds", "Choice",
    "ChoiceName", "CorpusSpec", "CustomBearing", "Defect", "Distribution", "Fixed", "FixedName", "HoldoutKey",
    "HoldoutSplit", "LogUniform", "NameDistribution", "Names", "Normal", "Number", "OperatingSection", "RandomSplit",
    "SpecError", "Uniform", "Window", "apply_overrides", "format_validation_error", "list_presets", "load_preset",
    "load_spec", "spec_table_markdown",
]


def _fault_class(name: str) -> str:
    if name not in FAULT_CLASSES:
        raise ValueError(_unknown(name, FAULT_CLASSES))
    return name


def _parameter_name(name: str) -> str:
    if not name.isidentifier() or keyword.iskeyword(name):
        raise ValueError("is not a valid parameter name; use a Python identifier")
    if name in PLAN_COLUMNS:
        raise ValueError("is a reserved plan column; choose another name")
    if name not in PARAM_RANGES:  # a misspelt key would silently keep its default
        raise ValueError(_unknown(name, PARAM_RANGES))
    return name


# Checked as dict keys, so that a bad name is reported even when some value is bad too.
FaultClass = Annotated[str, AfterValidator(_fault_class)]
ParameterName = Annotated[str, AfterValidator(_parameter_name)]


# --- the spec ----------------------------------------------------------------------------------------------------

class CorpusSpec(_Model):
    """A validated corpus spec; see the module docstring for the TOML form and :mod:`spallsim.gen.plan` for the
    seeding scheme."""

    name: str = Field(description="corpus name, used in file names: letters, digits, `_`, `.`, `-`")
    root_seed: Annotated[Integer, Bounds(0, 2**63 - 1, low_open=False, high_open=False)] = Field(
        description="root of every sample's SeedSequence")
    n_samples: Annotated[Integer, Bounds(1, 10**8, low_open=False, high_open=False)] = Field(
        description="number of samples")
    window: Window = Field(default_factory=Window, description="recorded window")
    bearings: Bearings = Field(default_factory=lambda: Bearings(names=["6205"]),
                               description="bearings to draw from (catalog or custom)")
    faults: dict[FaultClass, Share] = Field(description=f"share of each fault class ({', '.join(FAULT_CLASSES)}); "
                                                        f"absent classes have share 0; the shares sum to 1")
    defect: Defect | None = Field(None, validate_default=True,
                                  description="required when a class other than healthy has a share")
    operating: OperatingSection = Field(description="operating point")
    sensor: dict[ParameterName, Distribution] = Field(
        default_factory=dict, description="any sensor/interference parameter (a field of SensorParams, see "
                                          "Sensor keys) -> its distribution, every value it can draw inside "
                                          "that field's range; one plan column each")
    splits: Splits = Field(default_factory=RandomSplit, description="train/validation/test design")
    shard_size: Annotated[Integer, Bounds(1, 10**6, low_open=False, high_open=False)] = Field(
        256, description="samples per Parquet shard")

    @field_validator("name")
    @classmethod
    def _file_name(cls, value):
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,127}", value):
            raise ValueError("is not a valid name; use up to 128 letters, digits, '_', '.', '-' (it names files)")
        return value

    @field_validator("bearings", mode="before")
    @classmethod
    def _bare_list(cls, value):
        return {"names": value} if isinstance(value, list) else value

    @field_validator("faults")
    @classmethod
    def _faults(cls, value):
        if not value:
            raise ValueError("is empty; give the share of at least one class")
        if abs(sum(value.values()) - 1) > _SUM_TOL:
            raise ValueError(f"shares sum to {sum(value.values()):.6g}; they must sum to 1")
        return value

    @field_validator("defect")
    @classmethod
    def _defect(cls, value, info):
        faults, bearings = info.data.get("faults"), info.data.get("bearings")
        faulty = [k for k, v in (faults or {}).items() if k != HEALTHY and v > 0]
        if value is None:
            if faulty:
                raise SpecError([((), _NO_VALUE, f"is missing; it is required because faults.{faulty[0]} > 0")])
            return value
        lines = [] if bearings is None else _defect_fit_lines(value.depth_mm, value.length_mm, bearings,
                                                               _defect_kinds(faults))
        if lines:
            raise SpecError(lines)
        return value

    @field_validator("sensor")
    @classmethod
    def _sensor_in_range(cls, value, info):
        window = info.data.get("window")
        lines = [line for name, dist in value.items() for line in _sensor_lines(name, dist, window)]
        if lines:
            raise SpecError(lines)
        return value

    @field_validator("splits")
    @classmethod
    def _holdout_inside(cls, value, info):
        if not isinstance(value, HoldoutSplit):
            return value
        operating, defect = info.data.get("operating"), info.data.get("defect")
        if value.by == "defect_length_mm":
            if defect is None and "defect" in info.data:  # validated fine and absent, not merely invalid
                raise SpecError([(("by",), value.by, "needs a [defect] section to split on")])
            dist = defect.length_mm if defect is not None else None
        else:
            dist = getattr(operating, value.by) if operating is not None else None
        lines = [] if dist is None else _holdout_lines(value, dist)
        if lines:
            raise SpecError(lines)
        return value

    # --- use ---------------------------------------------------------------------------------------------------

    def __init__(self, **data: Any) -> None:
        """Keyword construction, refused like :meth:`from_dict` (one ValueError line per bad field)."""
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise _refusal(exc, data) from None

    @classmethod
    def from_dict(cls, data: dict) -> "CorpusSpec":
        """Validate a parsed spec; every bad field is reported in one ValueError (see :func:`load_spec`)."""
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise _refusal(exc, data) from None

    def seed_sequence(self, sample_id: int) -> np.random.SeedSequence:
        """Sample ``sample_id``'s child seed, ``SeedSequence(root_seed).spawn(n_samples)[sample_id]``."""
        return sample_seed_sequence(self.root_seed, sample_id)

    def plan(self, sample_ids: Iterable[int] | None = None) -> pd.DataFrame:
        """The sampling plan: one row per sample with its seed, split, class and parameters
        (:func:`spallsim.gen.plan.sampling_plan`, which lists the columns).

        Parameters
        ----------
        sample_ids : sequence of int, optional
            Rows to compute (default all, ``0 .. n_samples - 1``); a row is the same whichever others are asked.

        Returns
        -------
        pandas.DataFrame
            :data:`PLAN_COLUMNS` then one float column per sensor parameter.
        """
        return sampling_plan(self, sample_ids)

    def to_toml(self) -> str:
        """The spec as TOML that :func:`load_spec` reads back equal (for dataset cards)."""
        return f"# spallsim corpus spec {self.name!r}\n" + _toml_document(self.model_dump(exclude_none=True))


def _defect_kinds(faults) -> tuple:
    """The defect kinds (surfaces) the classes with a non-zero share cut defects into."""
    classes = {k for k, v in (faults or {}).items() if v > 0}
    kinds = tuple(k for k in DEFECT_KIND_NAMES if k in classes or MULTIPLE in classes)
    return kinds or ("outer_race",)  # no faulty class: the check the outer race would need


def _defect_fit_lines(depth, length, bearings: Bearings, kinds=("outer_race",)) -> list:
    """Error lines if the defect can reach the ball radius, or a 45 deg span of the smallest surface of ``kinds``,
    on one of the bearings."""
    lines = [] if depth is None else _fit_lines("depth_mm", depth, bearings.ball_radii_mm(), "the ball radius")
    if length is not None and kinds:
        limits = bearings.max_lengths_mm(kinds)
        surface = min(bearings._spans_mm(min(limits, key=lambda k: limits[k]), kinds))[1]
        lines += _fit_lines("length_mm", length, limits, f"a 45 deg span of {surface}")
    return lines


def _sensor_lines(name: str, dist, window: Window | None) -> list:
    """Error lines if a ``[sensor]`` distribution can draw a value its SensorParams field refuses.

    The range comes from the table SensorParams itself checks (spallsim.gen.sensor.PARAM_RANGES), so a bad
    draw is refused here, before any work, and not in a worker after some shards are written.
    """
    valid = PARAM_RANGES[name]
    discrete = isinstance(dist, (Fixed, Choice))
    if (valid.integer or valid.values is not None) and not discrete:
        return [((name, "dist"), dist.dist, f"draws any real number, but {name} takes only {valid.text()}; give a "
                                            "bare number or {dist = \"choice\", values = [...]}")]
    lines = [((name,) + p, v, f"is out of range; valid {'values are' if valid.values else 'range is'} {valid.text()}")
             for p, v in dist.bound_items() if not valid.contains(v)]
    nyquist = math.inf if window is None else window.fs_hz / 2
    if name == "highpass_hz" and not lines and window is not None and dist.support()[1] > nyquist:
        path, v = dist.upper_item()  # the accelerometer's high-pass must lie below the Nyquist frequency
        lines.append(((name,) + path, v, f"is out of range at window.fs_hz={window.fs_hz:g}; valid range is "
                                         f"[0, {nyquist:g}] (below the Nyquist frequency)"))
    return lines


def _holdout_lines(split: HoldoutSplit, dist) -> list:
    """Error lines for hold-out ranges outside the support of the distribution of ``split.by``."""
    lo, hi = dist.support()
    source = "defect.length_mm" if split.by == "defect_length_mm" else f"operating.{split.by}"
    return [((k,), list(r), f"lies outside the sampled range [{lo:g}, {hi:g}] of {source}")
            for k, r in (("validation", split.validation), ("test", split.test)) if r[0] < lo or r[1] > hi]


def _valid_or_none(adapter: TypeAdapter, value):
    try:
        return adapter.validate_python(value)
    except (ValidationError, ValueError, TypeError):
        return None


_BEARINGS, _DIST, _HOLDOUT = TypeAdapter(Bearings), TypeAdapter(Distribution), TypeAdapter(HoldoutSplit)


def _cross_check_lines(data) -> list[str]:
    """The cross-section checks of the parts that are valid on their own, for a spec that failed elsewhere.

    The model's validators run a cross check only when every field it reads is valid; this reruns the same
    checks on whatever parts validate alone, so that one error still lists every bad field.
    """
    if not isinstance(data, dict):
        return []
    def raw(key: str) -> dict:
        value = data.get(key)
        return value if isinstance(value, dict) else {}

    names = data.get("bearings", {"names": ["6205"]})
    bearings = _valid_or_none(_BEARINGS, {"names": names} if isinstance(names, list) else names)
    defect, operating = raw("defect"), raw("operating")
    depth, length = (_valid_or_none(_DIST, defect[k]) if k in defect else None for k in ("depth_mm", "length_mm"))
    faults = {k: v for k, v in raw("faults").items() if k in FAULT_CLASSES and isinstance(v, (int, float))}
    kinds = _defect_kinds(faults)
    lines = [(("defect",) + p, v, m) for p, v, m in _defect_fit_lines(depth, length, bearings, kinds)] if bearings \
        else []
    split = _valid_or_none(_HOLDOUT, data.get("splits"))
    if split is not None:
        source = defect.get("length_mm") if split.by == "defect_length_mm" else operating.get(split.by)
        dist = None if source is None else _valid_or_none(_DIST, source)
        lines += [] if dist is None else [(("splits",) + p, v, m) for p, v, m in _holdout_lines(split, dist)]
    return [_line(p, v, m) for p, v, m in lines]


def _refusal(exc: ValidationError, data) -> ValueError:
    """The ValueError for a refused spec: pydantic's errors, then the cross checks they kept from running."""
    lines = format_validation_error(exc).split("\n")
    return ValueError("\n".join(lines + [line for line in _cross_check_lines(data) if line not in lines]))


def _fit_lines(key: str, dist, limits: dict, what: str) -> list:
    """Error lines if the distribution's largest value reaches the smallest of the bearings' ``limits`` [mm]."""
    name = min(limits, key=lambda k: limits[k])
    path, value = dist.upper_item()
    if value < limits[name]:
        return []
    among = f"bearing {name}" if len(limits) == 1 else f"bearing {name}, the smallest of {', '.join(limits)}"
    return [((key,) + path, value, f"is out of range; valid range is (0, {limits[name]:.4g}): it must stay below "
                                   f"{what} ({among})")]


# --- loading -----------------------------------------------------------------------------------------------------

def _presets_dir():
    return importlib.resources.files("spallsim.gen").joinpath("presets")


def list_presets() -> list[str]:
    """Names of the presets shipped in ``spallsim/gen/presets/``."""
    return sorted(p.name[:-5] for p in _presets_dir().iterdir() if p.name.endswith(".toml"))


def load_preset(name: str, overrides: Iterable[str] = ()) -> CorpusSpec:
    """The shipped preset ``name`` (``quick``, ``size_regression``, ``detection``, ``size_evaluation``,
    ``faults``, ``sim2real``) with ``overrides`` applied (see :func:`load_spec`); unknown names suggest one."""
    names = list_presets()
    if name not in names:
        raise ValueError(f"preset={name!r} {_unknown(name, names)}")
    return load_spec(_presets_dir().joinpath(f"{name}.toml").read_text(encoding="utf-8"), overrides)


def _is_path(source: str | os.PathLike[str]) -> bool:
    if isinstance(source, os.PathLike):
        return True
    if "\n" in source:
        return False
    try:
        return source.strip().endswith(".toml") or Path(source).is_file()
    except OSError:  # e.g. a long one-line TOML text is not a valid file name
        return False


def load_spec(source: str | os.PathLike[str], overrides: Iterable[str] = ()) -> CorpusSpec:
    """Read and validate a corpus spec.

    Parameters
    ----------
    source : str or os.PathLike
        A path to a TOML file, or the TOML text itself.
    overrides : sequence of str, optional
        ``KEY=VALUE`` strings applied, in order, to the parsed TOML before validation (:func:`apply_overrides`),
        e.g. ``["window.fs_hz=12000", 'bearings.names=["6203"]']``.

    Returns
    -------
    CorpusSpec

    Raises
    ------
    ValueError
        Malformed TOML, or one line per bad field naming its key path, value and valid range, e.g.
        ``operating.rpm.low=-5.0 is out of range; valid range is (0, 60000)``; nothing half-validated is returned.
        A bad override is refused the same way, before the spec is validated.
    """
    text = Path(source).read_text(encoding="utf-8") if _is_path(source) else str(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"spec TOML is malformed: {exc}") from None
    return CorpusSpec.from_dict(apply_overrides(data, overrides))


# --- error messages ----------------------------------------------------------------------------------------------

def _walk(loc) -> tuple[list, object]:
    """The user's key path for a pydantic ``loc`` (union tags dropped) and the type found there."""
    path, tp, _ = _walk_ranged(loc)
    return path, tp


def _walk_ranged(loc) -> tuple[list, object, str]:
    """:func:`_walk` plus what the innermost ranged key on the path takes (:func:`_range_text`)."""
    tp: Any = CorpusSpec
    path: list = []
    rng = ""
    for part in loc:
        if part == "[key]":  # pydantic's marker for an error in a dict key, which is the path's last part
            continue
        tp = _unwrap(tp)
        tags = _tags(tp)
        if part in tags:
            tp = tags[part]
            continue
        path.append(part)
        meta: Any = ()
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if issubclass(tp, _Dist) and part not in _RANGED_DIST_KEYS:  # std, weights: not in the key's range
                rng = ""
            field = tp.model_fields.get(part)
            tp, meta = (field.annotation, field.metadata) if field else (None, ())
        elif get_origin(tp) in (dict, list, tuple) and get_args(tp):
            tp = get_args(tp)[-1 if get_origin(tp) is dict else 0]
        else:
            tp = None
        rng = _range_text(path, tp, meta) or rng
    return path, _unwrap(tp), rng


#: The keys of a distribution whose values must lie in the range of the key it is given to (``bound_items``).
_RANGED_DIST_KEYS = ("value", "low", "high", "values")


def _range_text(path: list, tp, metadata=()) -> str:
    """What the key at ``path`` of type ``tp`` takes, ``valid range is ...`` (its Bounds, SensorParams' for a
    sensor key) or ``valid values are ...`` (the names of a name distribution); ``""`` if nothing is known."""
    if len(path) == 2 and path[0] == "sensor" and path[1] in PARAM_RANGES:
        valid = PARAM_RANGES[path[1]]
        return f"valid {'values are' if valid.values else 'range is'} {valid.text()}"
    bounds, names = _bounds_of(tp, metadata), _names_of(tp, metadata)
    if names:
        return f"valid values are {', '.join(map(repr, names.choices))}"
    return f"valid range is {bounds.text()}" if bounds else ""


_TYPE_MESSAGES = {
    "float_type": "is not a number", "finite_number": "is not a finite number", "int_type": "is not an integer",
    "string_type": "is not a string", "list_type": "is not a list", "tuple_type": "is not a list",
    "dict_type": "is not a table", "model_type": "is not a table", "model_attributes_type": "is not a table",
}


def _error_lines(err: Mapping[str, Any]) -> list[str]:
    """One line per bad field for one pydantic error."""
    typ, loc, value = err["type"], err["loc"], err.get("input", _NO_VALUE)
    path, tp, rng = _walk_ranged(loc)
    error = (err.get("ctx") or {}).get("error")
    if isinstance(error, SpecError):
        return [_line(path + list(p), v, m) for p, v, m in error.lines]
    if loc and loc[-1] == "[key]":
        return [_line(path, _NO_VALUE, str(error) if error is not None else err["msg"])]
    if typ == "extra_forbidden":
        parent = _walk(loc[:-1])[1]
        keys = list(parent.model_fields) if isinstance(parent, type) and issubclass(parent, BaseModel) else []
        close = difflib.get_close_matches(str(loc[-1]), keys, n=1, cutoff=0.3)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return [_line(path, value, f"is an unknown key; valid keys are {', '.join(keys)}{hint}")]
    if typ in ("union_tag_invalid", "union_tag_not_found"):
        key = err["ctx"]["discriminator"].strip("'\"")
        tags = list(_tags(tp))
        if typ == "union_tag_invalid":
            return [_line(path + [key], err["ctx"]["tag"], _unknown(err["ctx"]["tag"], tags))]
        bare = "" if key != "dist" else (" (or give a bare string for a fixed name)" if _is_names(tp) else
                                         " (or give a bare number for a fixed value)")
        return [_line(path + [key], _NO_VALUE, f"is missing; valid values are {', '.join(map(repr, tags))}{bare}")]
    if typ == "literal_error" and tp is not None and get_origin(tp) is Literal:
        return [_line(path, value, _unknown(value, get_args(tp)))]
    if typ == "missing":
        return [_line(path, _NO_VALUE, "is missing (required)")]
    if typ in _TYPE_MESSAGES:
        is_dist = "fixed" in _tags(tp) and typ in ("dict_type", "model_type", "model_attributes_type")
        what = "a name" if _is_names(tp) else "a number"
        message = f"is neither {what} nor a {{dist = ...}} table" if is_dist else _TYPE_MESSAGES[typ]
        return [_line(path, value, message + (f"; {rng}" if rng else ""))]
    message = str(error) if error is not None else err["msg"][0].lower() + err["msg"][1:]
    if not path:  # a whole-spec check: its message names the fields itself, the input is the whole document
        return [message]
    return [_line(path, value, message)]


def format_validation_error(exc: ValidationError) -> str:
    """pydantic's errors as lines ``key.path=value message`` (valid range, closest key), one per bad field."""
    lines = []
    for err in exc.errors():
        lines += [line for line in _error_lines(err) if line not in lines]
    return "\n".join(lines)


# --- documentation -----------------------------------------------------------------------------------------------

def spec_table_markdown() -> str:
    """A Markdown table of every spec key (section, key, type, unit/range, default, meaning), from the models."""
    return key_table_markdown(CorpusSpec, {"faults": FAULT_CLASSES})
