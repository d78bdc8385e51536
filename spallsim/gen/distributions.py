"""The distributions a spec draws its numbers and names from, and the ranges a key's values must lie in.

A number key takes a bare number (:class:`Fixed`) or a ``{dist = ...}`` table (:class:`Uniform`,
:class:`LogUniform`, :class:`Normal`, :class:`Choice`); a name key a bare string (:class:`FixedName`) or
``{dist = "choice", values = [...]}`` (:class:`ChoiceName`). Every draw is an inverse transform of one uniform
(``ppf``, ``pick``), so that a sample's stream (:mod:`spallsim.gen.plan`) gives the same value whatever else the
spec holds. :class:`Bounds` and :class:`Names` annotate a key with what it takes; they check it and the key table
and the error messages print them (the readers at the end of this module find them in an annotation).
"""

import math
from dataclasses import dataclass
from types import UnionType
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import numpy as np
from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, Strict, field_validator
from pydantic import model_validator as _model_validator
from pydantic_core import core_schema
from scipy.special import ndtr, ndtri

from spallsim import _libm
from spallsim.gen.spec_errors import SpecError, _unknown

_SUM_TOL = 1e-9  # shares written as decimals (0.8 + 0.1 + 0.1) sum to 1 within a few ulps


# --- ranges ------------------------------------------------------------------------------------------------------

def _num(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


@dataclass(frozen=True)
class Bounds:
    """Valid range of a number, or of every value a distribution can take, with its unit.

    Used as ``Annotated[float, Bounds(0, 60)]`` or ``Annotated[Distribution, Bounds(0, 60)]``: pydantic runs
    :meth:`check` after the type's own validation, and :func:`spec_table_markdown` prints :meth:`text`.
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = True
    high_open: bool = True
    unit: str = ""

    def __get_pydantic_core_schema__(self, source, handler):
        return core_schema.no_info_after_validator_function(self.check, handler(source))

    def contains(self, x: float) -> bool:
        """Whether ``x`` lies in the range."""
        if self.low is not None and not (x > self.low if self.low_open else x >= self.low):
            return False
        return self.high is None or (x < self.high if self.high_open else x <= self.high)

    def text(self) -> str:
        """The range as an interval, e.g. ``(0, 60000)``."""
        lo = "-inf" if self.low is None else _num(self.low)
        hi = "inf" if self.high is None else _num(self.high)
        return ("(" if self.low_open else "[") + f"{lo}, {hi}" + (")" if self.high_open else "]")

    def check(self, value):
        """Return ``value`` if it (or every value of its distribution) is in range, else raise SpecError."""
        items = value.bound_items() if isinstance(value, _Dist) else [((), value)]
        bad = [(p, v, f"is out of range; valid range is {self.text()}") for p, v in items if not self.contains(v)]
        if bad:
            raise SpecError(bad)
        return value


Number = Annotated[float, Strict(), AllowInfNan(False)]  # strict: TOML strings and booleans are not numbers
Integer = Annotated[int, Strict()]
Share = Annotated[Number, Bounds(0.0, 1.0, low_open=False, high_open=False)]


def _check_weights(weights, n: int, what: str) -> list:
    """Error lines for optional weights over ``n`` items: same length, non-negative, summing to 1."""
    if weights is None:
        return []
    if len(weights) != n:
        return [(("weights",), weights, f"has {len(weights)} entries for {n} {what}; give one weight each")]
    lines: list[tuple[tuple[Any, ...], Any, str]] = [
        (("weights", i), w, "is out of range; valid range is [0, 1]") for i, w in enumerate(weights) if not 0 <= w <= 1]
    if not lines and abs(sum(weights) - 1) > _SUM_TOL:
        lines.append((("weights",), weights, f"sum to {sum(weights):.6g}; they must sum to 1"))
    return lines


def _pick(u: np.ndarray, weights) -> np.ndarray:
    """Indices drawn by inverse transform of uniforms ``u`` over (unnormalised) ``weights``."""
    cum = np.cumsum(np.asarray(weights, dtype=float))
    cum /= cum[-1]  # exactly 1 at the end, so u < 1 never runs past the last positive weight
    return np.minimum(np.searchsorted(cum, u, side="right"), len(cum) - 1)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --- distributions -----------------------------------------------------------------------------------------------

class _Dist(_Model):
    """A distribution of one number, sampled by inverse transform of one uniform per draw."""

    def ppf(self, u) -> np.ndarray:
        """Quantile function: the values at cumulative probabilities ``u`` in [0, 1)."""
        raise NotImplementedError

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` draws using exactly ``n`` uniforms of ``rng`` (numpy only), whatever the distribution."""
        return self.ppf(rng.random(n))

    def bound_items(self) -> list:
        """``(relative key path, value)`` of every key bounding the support (checked against field ranges)."""
        return [(("low",), self.low), (("high",), self.high)]  # type: ignore[attr-defined]  # subclasses' fields

    def support(self) -> tuple[float, float]:
        """Smallest and largest value a draw can take."""
        values = [v for _, v in self.bound_items()]
        return min(values), max(values)

    def upper_item(self) -> tuple:
        """``(relative key path, value)`` of the key that sets the largest value."""
        return max(self.bound_items(), key=lambda item: item[1])


def _check_high(high: float, info) -> float:
    low = info.data.get("low")
    if low is not None and not high > low:
        raise ValueError(f"must be > low={low:g}")
    return high


class Fixed(_Dist):
    """Always ``value``; a bare number in TOML means this."""

    dist: Literal["fixed"] = Field("fixed", description="distribution tag; a bare number is a fixed value")
    value: Number = Field(description="the value")

    def ppf(self, u) -> np.ndarray:
        return np.full(np.shape(u), self.value)

    def bound_items(self) -> list:
        return [((), self.value)]


class Uniform(_Dist):
    """Uniform on [low, high]."""

    dist: Literal["uniform"] = Field("uniform", description="distribution tag")
    low: Number = Field(description="lower end")
    high: Number = Field(description="upper end, > low")
    _high = field_validator("high")(_check_high)

    def ppf(self, u) -> np.ndarray:
        return self.low + (self.high - self.low) * np.asarray(u, dtype=float)


class LogUniform(_Dist):
    """Log-uniform on [low, high] (uniform in log space), low > 0."""

    dist: Literal["loguniform"] = Field("loguniform", description="distribution tag")
    low: Annotated[Number, Bounds(0.0, None)] = Field(description="lower end, > 0")
    high: Number = Field(description="upper end, > low")
    _high = field_validator("high")(_check_high)

    def ppf(self, u) -> np.ndarray:
        lo, hi = math.log(self.low), math.log(self.high)
        return np.clip(_libm.exp(lo + (hi - lo) * np.asarray(u, dtype=float)), self.low, self.high)


class Normal(_Dist):
    """Normal(mean, std) truncated to [low, high] (both required, so every parameter stays bounded)."""

    dist: Literal["normal"] = Field("normal", description="distribution tag")
    mean: Number = Field(description="mean before truncation")
    std: Annotated[Number, Bounds(0.0, None)] = Field(description="standard deviation before truncation, > 0")
    low: Number = Field(description="lower truncation bound")
    high: Number = Field(description="upper truncation bound, > low")
    _high = field_validator("high")(_check_high)

    def _standard_bounds(self) -> tuple[float, float, bool]:
        """Bounds in units of std; mirrored into the lower tail, where ndtr keeps its precision."""
        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return (-b, -a, True) if a > 0 else (a, b, False)

    @_model_validator(mode="after")
    def _enough_mass(self):
        a, b, _ = self._standard_bounds()
        mass = float(ndtr(b) - ndtr(a))
        if mass < 1e-9:
            raise SpecError([((), {"mean": self.mean, "std": self.std, "low": self.low, "high": self.high},
                              f"keeps only {mass:.1e} of the normal's mass in [low, high]; widen it")])
        return self

    def ppf(self, u) -> np.ndarray:
        a, b, mirrored = self._standard_bounds()
        u = np.asarray(u, dtype=float)
        pa, pb = ndtr(a), ndtr(b)
        z = ndtri(pa + (1.0 - u if mirrored else u) * (pb - pa))
        return np.clip(self.mean + self.std * (-z if mirrored else z), self.low, self.high)


class _Weighted(_Model):
    """``values`` with optional ``weights`` (equal by default; each subclass declares both, so that they
    follow its ``dist`` in the key table), drawn by inverse transform."""

    @_model_validator(mode="after")
    def _weights_ok(self):
        lines = _check_weights(self.weights, len(self.values), "values")
        if lines:
            raise SpecError(lines)
        return self

    def _drawn(self, u, dtype) -> np.ndarray:
        """The values at cumulative probabilities ``u``."""
        values, weights = self.values, self.weights  # type: ignore[attr-defined]  # each subclass declares both
        return np.asarray(values, dtype=dtype)[_pick(np.asarray(u, dtype=float), weights or [1.0] * len(values))]


class Choice(_Dist, _Weighted):
    """One of ``values``, with optional ``weights`` (equal by default)."""

    dist: Literal["choice"] = Field("choice", description="distribution tag")
    values: list[Number] = Field(min_length=1, description="the possible values")
    weights: list[Number] | None = Field(None, description="probability of each value, summing to 1; "
                                                           "equal if omitted")

    def ppf(self, u) -> np.ndarray:
        return self._drawn(u, float)

    def bound_items(self) -> list:
        return [(("values", i), v) for i, v in enumerate(self.values)]


def _bare_number_is_fixed(value):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return {"dist": "fixed", "value": value}
    return value


class _BareNumber:
    """Annotated marker: a bare number before the tagged union becomes ``{dist = "fixed", value = x}``."""

    def __get_pydantic_core_schema__(self, source, handler):
        return core_schema.no_info_before_validator_function(_bare_number_is_fixed, handler(source))


DIST_MODELS = (Fixed, Uniform, LogUniform, Normal, Choice)
Distribution = Annotated[
    Annotated[Union[Fixed, Uniform, LogUniform, Normal, Choice], Field(discriminator="dist")],  # noqa: UP007
    _BareNumber(),
]


# --- distributions of a name -------------------------------------------------------------------------------------

class FixedName(_Model):
    """Always ``value``; a bare string in TOML means this."""

    dist: Literal["fixed"] = Field("fixed", description="distribution tag; a bare string is a fixed name")
    value: Annotated[str, Strict()] = Field(description="the name")

    def pick(self, u) -> np.ndarray:
        """The names at cumulative probabilities ``u`` in [0, 1) (object array)."""
        return np.full(np.shape(u), self.value, dtype=object)

    def name_items(self) -> list:
        """``(relative key path, name)`` of every name given (checked against the valid names)."""
        return [((), self.value)]

    def possible(self) -> set:
        """The names a draw can take."""
        return {self.value}


class ChoiceName(_Weighted):
    """One of ``values``, with optional ``weights`` (equal by default)."""

    dist: Literal["choice"] = Field("choice", description="distribution tag")
    values: list[Annotated[str, Strict()]] = Field(min_length=1, description="the possible names")
    weights: list[Number] | None = Field(None, description="probability of each name, summing to 1; "
                                                           "equal if omitted")

    def pick(self, u) -> np.ndarray:
        return self._drawn(u, object)

    def name_items(self) -> list:
        return [(("values", i), v) for i, v in enumerate(self.values)]

    def possible(self) -> set:
        weights = self.weights or [1.0] * len(self.values)
        return {v for v, w in zip(self.values, weights, strict=True) if w > 0}


def _bare_string_is_fixed(value):
    return {"dist": "fixed", "value": value} if isinstance(value, str) else value


@dataclass(frozen=True)
class Names:
    """The valid names of a name distribution, e.g. ``Annotated[NameDistribution, Names(("a", "b"))]``.

    pydantic runs :meth:`check` after the union's own validation; :func:`spec_table_markdown` prints :meth:`text`.
    """

    choices: tuple[str, ...]

    def __get_pydantic_core_schema__(self, source, handler):
        return core_schema.no_info_after_validator_function(
            self.check, core_schema.no_info_before_validator_function(_bare_string_is_fixed, handler(source)))

    def text(self) -> str:
        """The valid names, e.g. ``"rectangular" \\| "sloped"`` (escaped for a Markdown table)."""
        return " \\| ".join(f'"{c}"' for c in self.choices)

    def check(self, value):
        """Return ``value`` if every name it gives is valid, else raise SpecError suggesting the closest."""
        bad = [(p, v, _unknown(v, self.choices)) for p, v in value.name_items() if v not in self.choices]
        if bad:
            raise SpecError(bad)
        return value


NAME_MODELS = (FixedName, ChoiceName)
NameDistribution = Annotated[Union[FixedName, ChoiceName], Field(discriminator="dist")]  # noqa: UP007


# --- what an annotation says (for the error messages and the key table) ------------------------------------------

def _unwrap(tp):
    """Strip Annotated and Optional around a type."""
    while get_origin(tp) is Annotated:
        tp = get_args(tp)[0]
    if get_origin(tp) in (Union, UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return _unwrap(args[0])
    return tp


def _tags(tp) -> dict:
    """Tag value -> model, if ``tp`` is a union of models tagged by ``dist`` or ``method``."""
    if get_origin(tp) not in (Union, UnionType):
        return {}
    return {m.model_fields[k].default: m for m in get_args(tp) if isinstance(m, type) and issubclass(m, BaseModel)
            for k in ("dist", "method") if k in m.model_fields}


def _is_names(tp) -> bool:
    """Whether ``tp`` is the union of the name distributions."""
    tags = _tags(tp)
    return bool(tags) and set(tags.values()) <= set(NAME_MODELS)


def _bounds_of(annotation, metadata=()) -> Bounds | None:
    found = [m for m in metadata if isinstance(m, Bounds)]
    while not found and get_origin(annotation) is Annotated:
        found = [m for m in annotation.__metadata__ if isinstance(m, Bounds)]
        annotation = get_args(annotation)[0]
    return found[0] if found else None


def _names_of(annotation, metadata=()) -> Names | None:
    found = [m for m in metadata if isinstance(m, Names)]
    while not found and get_origin(annotation) is Annotated:
        found = [m for m in annotation.__metadata__ if isinstance(m, Names)]
        annotation = get_args(annotation)[0]
    return found[0] if found else None
