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

Seeds and streams
-----------------
Sample ``i`` owns the child ``numpy.random.SeedSequence(root_seed).spawn(n)[i]``, which equals
``SeedSequence(root_seed, spawn_key=(i,))`` whatever ``n`` is. Its parameters come from its own stream,
``numpy.random.default_rng(child_i).random(K)``: K uniforms in [0, 1), one per *slot* in the fixed order
``split, fault, bearing, defect length, depth, angle, rpm, load_n, cage_slip, speed_ripple`` and then the sensor
parameters in table order, each mapped through its distribution's quantile function (:meth:`Fixed.ppf` ...).
Quantities added later (the second defect of a ``multiple`` sample, profiles, the ball index, the load angle,
the speed profile) draw from a second parameter stream, ``default_rng(SeedSequence(root_seed, spawn_key=(i, 2)))``,
in the fixed slot order of ``_SLOTS_2``, so that they moved none of the draws of the specs written before them
(whose plans are unchanged, column by column). Hence a sample's parameters depend on neither ``n_samples`` nor the
other samples; every slot is drawn even when unused (a healthy sample's defect, the split slot of a hold-out
design), so changing one distribution, a class share or adding a sensor parameter at the end never moves another
parameter's draw. ``plan()`` records ``seed_entropy`` and ``seed_spawn_key`` so that one row can be regenerated
alone (``spec.plan([i])``); anything else random about sample ``i`` (phase, slip, sensor noise) draws from
``SeedSequence(root_seed, spawn_key=(i, 1))``, never from the parameter streams.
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
from pydantic import (
    AfterValidator,
    BaseModel,
    Field,
    TypeAdapter,
    ValidationError,
    field_validator,
)

from spallsim import _libm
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
    _pick,
    _tags,
    _unwrap,
)
from spallsim.gen.overrides import apply_overrides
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

#: Fault classes a corpus may hold, in slot order; append (do not insert) so that existing specs keep drawing
#: the same classes for the same seeds.
FAULT_CLASSES: tuple[str, ...] = ("healthy", "outer_race", "inner_race", "ball", "multiple")
#: The one class without a defect; every other class needs the ``[defect]`` section.
HEALTHY = "healthy"
#: The classes with one defect, each named after the defect's ``kind`` (spallsim.gen.parameters).
DEFECT_KIND_NAMES: tuple[str, ...] = ("outer_race", "inner_race", "ball")
#: The class with two defects of two different kinds.
MULTIPLE = "multiple"
#: The defect pairs of a ``multiple`` sample, drawn with equal probability; the first listed is the first defect.
MULTIPLE_PAIRS: tuple[tuple[str, str], ...] = (("outer_race", "inner_race"), ("outer_race", "ball"),
                                               ("inner_race", "ball"))
#: The plan's fixed columns; sensor parameters follow, one column each. New columns are appended.
PLAN_COLUMNS: tuple[str, ...] = (
    "sample_id", "seed_entropy", "seed_spawn_key", "split", "fault", "bearing", "defect_length_mm",
    "defect_depth_mm", "defect_angle_deg", "rpm", "load_n", "cage_slip", "speed_ripple", "duration_s", "fs_hz",
    # the first defect's kind, profile and ball; the second defect of a ``multiple`` sample
    "defect_kind", "defect_profile", "defect_edge_fraction", "defect_ball", "defect2_kind", "defect2_length_mm",
    "defect2_depth_mm", "defect2_angle_deg", "defect2_profile", "defect2_edge_fraction",
    # the load's direction and the speed profile over the window
    "load_angle_deg", "speed_profile", "ramp_fraction", "fluctuation", "fluctuation_hz", "fluctuation_phase_deg",
    "rpm_start", "rpm_end", "ball_diameter_variation_um",
)
#: Slot of each drawn quantity in a sample's uniform stream; sensor parameters take slots from _N_FIXED_SLOTS on.
_SLOTS = {"split": 0, "fault": 1, "bearing": 2, "length": 3, "depth": 4, "angle": 5, "rpm": 6, "load_n": 7,
          "cage_slip": 8, "speed_ripple": 9}
_N_FIXED_SLOTS = len(_SLOTS)
#: Slots of the second parameter stream (spawn_key (i, 2)): quantities added after the first stream was fixed.
#: Append new ones; never reorder.
_SLOTS_2 = {"pair": 0, "length_2": 1, "depth_2": 2, "angle_2": 3, "profile": 4, "profile_2": 5, "edge_fraction": 6,
            "edge_fraction_2": 7, "ball": 8, "load_angle": 9, "speed_profile": 10, "ramp_fraction": 11,
            "fluctuation": 12, "fluctuation_hz": 13, "fluctuation_phase": 14, "ball_diameter_variation": 15}
#: Plan columns holding names (None where they do not apply).
_NAME_COLUMNS = ("defect_kind", "defect_profile", "defect2_kind", "defect2_profile", "speed_profile")
_SECOND_STREAM = 2  # its spawn-key suffix (1 is the generation stream of spallsim.gen.corpus)


# --- errors and ranges -----------------------------------------------------------------------------------------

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
    """A validated corpus spec; see the module docstring for the TOML form and the seeding scheme."""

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
        return np.random.SeedSequence(self.root_seed, spawn_key=(int(sample_id),))

    def _uniforms(self, ids: np.ndarray) -> np.ndarray:
        """One row of slot uniforms per sample, each from the sample's own stream."""
        k = _N_FIXED_SLOTS + len(self.sensor)
        rows = [np.random.default_rng(self.seed_sequence(i)).random(k) for i in ids]
        return np.array(rows).reshape(len(ids), k)

    def _uniforms_2(self, ids: np.ndarray) -> np.ndarray:
        """One row of the second stream's slot uniforms per sample (``_SLOTS_2``)."""
        k = len(_SLOTS_2)
        seqs = (np.random.SeedSequence(self.root_seed, spawn_key=(int(i), _SECOND_STREAM)) for i in ids)
        return np.array([np.random.default_rng(q).random(k) for q in seqs]).reshape(len(ids), k)

    def plan(self, sample_ids: Iterable[int] | None = None) -> pd.DataFrame:
        """The sampling plan: one row per sample with its seed, split, class and parameters.

        Parameters
        ----------
        sample_ids : sequence of int, optional
            Rows to compute (default all, ``0 .. n_samples - 1``); a row is the same whichever others are asked.

        Returns
        -------
        pandas.DataFrame
            :data:`PLAN_COLUMNS` then one float column per sensor parameter: ``defect_length_mm``,
            ``defect_depth_mm`` [mm], ``defect_angle_deg`` [deg] (NaN for healthy samples), ``rpm`` [rev/min],
            ``load_n`` [N], ``duration_s`` [s], ``fs_hz`` [Hz]. Regenerate row i's stream with
            ``SeedSequence(seed_entropy, spawn_key=(seed_spawn_key,))``.

            The first defect is ``defect_kind`` (the class, or the first of a ``multiple`` sample's pair) with
            ``defect_length_mm`` ... and ``defect_profile``, ``defect_edge_fraction`` [-] (None/NaN for healthy
            samples; the edge fraction NaN unless ``sloped``); ``defect_ball`` is the defective ball's index (NaN
            without a ball defect); ``defect2_*`` the second defect of a ``multiple`` sample (None/NaN otherwise).
            ``load_angle_deg`` [deg];
            ``speed_profile`` with ``ramp_fraction`` (``ramp``), ``fluctuation``, ``fluctuation_hz`` [Hz],
            ``fluctuation_phase_deg`` [deg] (``sinusoid``; NaN where they do not apply) and the speed at the
            window's start and end, ``rpm_start``, ``rpm_end`` [rev/min].

        Notes
        -----
        One Generator per sample (about 15 us each): the price of streams that do not depend on ``n_samples``.
        """
        ids = np.arange(self.n_samples) if sample_ids is None else np.asarray(sample_ids, dtype=np.int64).ravel()
        if ids.size and (ids.min() < 0 or ids.max() >= self.n_samples):
            raise ValueError(f"sample_ids must lie in [0, {self.n_samples - 1}]")
        u = self._uniforms(ids)
        n, s = len(ids), _SLOTS
        fault = np.asarray(FAULT_CLASSES, dtype=object)[
            _pick(u[:, s["fault"]], [self.faults.get(c, 0.0) for c in FAULT_CLASSES])]
        bearing = np.asarray(self.bearings.names, dtype=object)[
            _pick(u[:, s["bearing"]], self.bearings.weights or [1.0] * len(self.bearings.names))]
        cols = {"sample_id": ids, "seed_entropy": np.full(n, self.root_seed, dtype=np.int64),
                "seed_spawn_key": ids.copy(), "split": np.full(n, "train", dtype=object), "fault": fault,
                "bearing": bearing}
        healthy = fault == HEALTHY
        for col, key, slot in (("defect_length_mm", "length_mm", "length"), ("defect_depth_mm", "depth_mm", "depth"),
                               ("defect_angle_deg", "angle_deg", "angle")):
            x = getattr(self.defect, key).ppf(u[:, s[slot]]) if self.defect else np.full(n, np.nan)
            cols[col] = np.where(healthy, np.nan, x)
        cols["rpm"] = self.operating.rpm.ppf(u[:, s["rpm"]])
        cols["load_n"] = self.operating.load_n.ppf(u[:, s["load_n"]])
        cols["cage_slip"] = self.operating.cage_slip.ppf(u[:, s["cage_slip"]])
        cols["speed_ripple"] = self.operating.speed_ripple.ppf(u[:, s["speed_ripple"]])
        cols["duration_s"] = np.full(n, self.window.duration_s)
        cols["fs_hz"] = np.full(n, self.window.fs_hz)
        cols.update(self._later_columns(ids, fault, bearing, cols))
        for k, (name, dist) in enumerate(self.sensor.items()):
            cols[name] = dist.ppf(u[:, _N_FIXED_SLOTS + k])
        frame = pd.DataFrame(cols)
        for name in _NAME_COLUMNS:  # all-None columns (a healthy row alone) get the dtype of the other names
            frame[name] = frame[name].astype(frame["fault"].dtype)
        frame["split"] = self.splits.assign(frame, u[:, s["split"]])
        return frame

    def _later_columns(self, ids, fault, bearing, cols) -> dict:
        """The plan columns drawn from the second stream: defect kinds, profiles, ball, load angle, speed."""
        v, s, n, d = self._uniforms_2(ids), _SLOTS_2, len(ids), self.defect
        pairs = np.asarray(MULTIPLE_PAIRS, dtype=object)[_pick(v[:, s["pair"]], [1.0] * len(MULTIPLE_PAIRS))]
        multiple, faulty = fault == MULTIPLE, fault != HEALTHY
        kind = np.asarray(np.where(multiple, pairs[:, 0], np.where(faulty, fault, None)), dtype=object)
        kind2 = np.asarray(np.where(multiple, pairs[:, 1], None), dtype=object)

        def draw(key, slot, mask):  # a number for the rows in mask, NaN elsewhere
            return np.where(mask, getattr(d, key).ppf(v[:, s[slot]]), np.nan) if d else np.full(n, np.nan)

        def profile(slot, mask):  # a profile name for the rows in mask, None elsewhere
            return np.where(mask, d.profile.pick(v[:, s[slot]]), None) if d else np.full(n, None, dtype=object)

        first, second = profile("profile", faulty), profile("profile_2", multiple)
        n_balls = {name: self.bearings.bearing(name).n_balls for name in self.bearings.names}
        balls = np.array([n_balls[b] for b in bearing], dtype=float).reshape(n)
        has_ball = (kind == "ball") | (kind2 == "ball")
        out = {
            "defect_kind": kind, "defect_profile": first,
            "defect_edge_fraction": draw("edge_fraction", "edge_fraction", first == "sloped"),
            "defect_ball": np.where(has_ball, np.minimum(np.floor(v[:, s["ball"]] * balls), balls - 1), np.nan),
            "defect2_kind": kind2, "defect2_length_mm": draw("length_mm", "length_2", multiple),
            "defect2_depth_mm": draw("depth_mm", "depth_2", multiple),
            "defect2_angle_deg": draw("angle_deg", "angle_2", multiple),
            "defect2_profile": second,
            "defect2_edge_fraction": draw("edge_fraction", "edge_fraction_2", second == "sloped"),
        }
        op, rpm, duration = self.operating, cols["rpm"], self.window.duration_s
        out["load_angle_deg"] = op.load_angle_deg.ppf(v[:, s["load_angle"]])
        speed = op.speed_profile.pick(v[:, s["speed_profile"]])
        ramp, sine = speed == "ramp", speed == "sinusoid"
        f = op.ramp_fraction.ppf(v[:, s["ramp_fraction"]])
        a = op.fluctuation.ppf(v[:, s["fluctuation"]])
        hz = op.fluctuation_hz.ppf(v[:, s["fluctuation_hz"]])
        phase = -180.0 + 360.0 * v[:, s["fluctuation_phase"]]
        start = 2.0 * rpm / (2.0 + f)  # the ramp's mean (start + end) / 2 is rpm
        sin0, sin1 = _libm.sin(np.radians(phase)), _libm.sin(2 * np.pi * hz * duration + np.radians(phase))
        out.update({
            "speed_profile": speed, "ramp_fraction": np.where(ramp, f, np.nan),
            "fluctuation": np.where(sine, a, np.nan), "fluctuation_hz": np.where(sine, hz, np.nan),
            "fluctuation_phase_deg": np.where(sine, phase, np.nan),
            "rpm_start": np.where(ramp, start, np.where(sine, rpm * (1 + a * sin0), rpm)),
            "rpm_end": np.where(ramp, start * (1 + f), np.where(sine, rpm * (1 + a * sin1), rpm)),
            "ball_diameter_variation_um": self.bearings.ball_diameter_variation_um.ppf(
                v[:, s["ball_diameter_variation"]]),
        })
        return out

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
