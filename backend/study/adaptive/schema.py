"""The pydantic schema of an adaptive experiment file (``kind`` optimize or threshold).

An adaptive design states its ``kind`` (``optimize`` or ``threshold``; ``grid`` files are read by
:mod:`backend.study.design`), its parameters with continuous bounds (``min``/``max``, optionally
``scale = "log"``) or discrete ``levels``, the model parameters held fixed, a budget in trials and
a seed. :func:`check_device` checks every stimulus the design can ask for against the device:

- the torque limit: the largest T_smax [N·m] the design can render must not exceed it (the
  model's presented torque is bounded by T_smax, docs/model.md);
- the passivity bound (Colgate): rendering a stiffness k_r [N·m/rad] at a control period T [s]
  needs a physical damping b [N·m·s/rad] with b > k_r·T/2.

The study layer never reads a device profile: the caller supplies :class:`DeviceLimits`.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from backend.model.params import SYMBOLS, UNITS, StickSlipParams
from backend.study.adaptive.options import OptimizeOptions
from backend.study.errors import DesignError
from backend.study.schema import ScaleSpec

_ACCEPTED_SYMBOLS = ", ".join(SYMBOLS)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ParameterSpec(_Strict):
    """One searched model parameter: a continuous range ``min``…``max`` or a list of ``levels``.

    ``scale = "log"`` makes the search uniform in log(value), natural for J and k_r, whose ratio
    sets the slipping object's frequency √(k_r/J).
    """

    min: float | None = None
    max: float | None = None
    levels: list[float] | None = None
    scale: Literal["linear", "log"] = "linear"

    @model_validator(mode="after")
    def _range_or_levels(self) -> ParameterSpec:
        if self.levels is not None:
            if self.min is not None or self.max is not None:
                raise ValueError("give either min and max, or levels, not both")
            if len(self.levels) < 2:
                raise ValueError("levels needs at least two values")
            if not all(math.isfinite(v) for v in self.levels):
                raise ValueError("levels must be finite numbers")
            if len(set(self.levels)) != len(self.levels):
                raise ValueError(f"levels has repeated values {self.levels}; list each once")
            values = self.levels
        else:
            if self.min is None or self.max is None:
                raise ValueError("a continuous parameter needs both min and max (or levels)")
            if not (math.isfinite(self.min) and math.isfinite(self.max)):
                raise ValueError("min and max must be finite numbers")
            if not self.min < self.max:
                raise ValueError(f"min ({self.min}) must be < max ({self.max})")
            values = [self.min, self.max]
        if self.scale == "log" and min(values) <= 0:
            raise ValueError("scale = 'log' needs values > 0")
        return self

    @property
    def lower(self) -> float:
        return min(self.levels) if self.levels is not None else float(self.min or 0.0)

    @property
    def upper(self) -> float:
        return max(self.levels) if self.levels is not None else float(self.max or 0.0)


class _Common(_Strict):
    name: str = Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,63}$")
    version: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,31}$")
    title: str = Field(min_length=1, max_length=200)
    description: str = ""
    budget: int = Field(ge=2, le=1000, description="trials per session (the budget)")
    seed: int = Field(ge=0, lt=2**32, description="seed of every random choice of the chooser")
    trial_seconds: float = Field(default=60.0, gt=0, le=3600, description="per stimulus [s]")
    fixed: dict[str, float] = Field(default_factory=dict)


class OptimizeSpec(_Common):
    """``kind = "optimize"``: find the best-rated stimulus in a continuous box.

    ``mode = "group"`` pools the sessions of the design in the lab: each next trial is chosen
    from one surrogate over every participant's answers, each participant with an offset
    (``optimize.participant_sd``); the budget and the stopping rule stay per session.
    """

    kind: Literal["optimize"]
    mode: Literal["individual", "group"] = Field(
        default="individual",
        description=(
            "individual: each session's surrogate holds its own answers; group: the sessions of "
            "this design (name and version) share one surrogate, with a per-participant offset "
            "(docs/adaptive.md, 'Group mode')"
        ),
    )
    parameters: dict[str, ParameterSpec] = Field(min_length=1)
    optimize: OptimizeOptions = Field(default_factory=OptimizeOptions)
    scale: ScaleSpec

    @model_validator(mode="after")
    def _every_parameter_once(self) -> OptimizeSpec:
        _check_symbols(self.parameters, self.fixed)
        if self.optimize.initial_trials > self.budget:
            raise ValueError(
                f"optimize.initial_trials ({self.optimize.initial_trials}) must not exceed "
                f"budget ({self.budget})"
            )
        options = self.optimize
        planned = options.initial_trials + options.final_trials
        if planned > self.budget:
            raise ValueError(
                f"optimize.initial_trials + optimize.final_trials ({planned}) must not exceed "
                f"budget ({self.budget})"
            )
        if options.replicate_trials and planned + options.replicate_trials > self.budget:
            raise ValueError(
                "optimize.initial_trials + optimize.final_trials + optimize.replicate_trials "
                f"({planned + options.replicate_trials}) must not exceed budget ({self.budget})"
            )
        return self


class ThresholdOptions(_Strict):
    """The QUEST+ two-interval procedure.

    Attributes:
        parameter: the model parameter whose difference is discriminated (e.g. T_smax).
        reference: its reference value, in its unit (e.g. 0.65 N·m).
        max_difference: largest comparison − reference difference tested (its unit).
        steps: number of difference levels QUEST+ chooses from (log-spaced up to
            ``max_difference``).
        slope_min / slope_max: the Weibull slope β range of the posterior grid.
        lapse_rate: fixed lapse rate λ of the psychometric function.
        question: what the participant answers after both intervals.
        pause_seconds: the pause between the reference and the comparison [s].
    """

    parameter: str
    reference: float
    max_difference: float = Field(gt=0)
    steps: int = Field(default=40, ge=5, le=200)
    slope_min: float = Field(default=1.0, gt=0)
    slope_max: float = Field(default=8.0, gt=0)
    lapse_rate: float = Field(default=0.02, ge=0, lt=0.5)
    question: Literal["stronger", "more_like_crepitus"] = "stronger"
    pause_seconds: float = Field(default=1.0, ge=0, le=60)

    @model_validator(mode="after")
    def _consistent(self) -> ThresholdOptions:
        if self.parameter not in SYMBOLS:
            raise ValueError(
                f"parameter: unknown {self.parameter!r}; accepted: {_ACCEPTED_SYMBOLS}"
            )
        if not self.slope_min < self.slope_max:
            raise ValueError(
                f"slope_min ({self.slope_min}) must be < slope_max ({self.slope_max})"
            )
        return self


class ThresholdSpec(_Common):
    """``kind = "threshold"``: the discrimination threshold of one parameter (QUEST+)."""

    kind: Literal["threshold"]
    threshold: ThresholdOptions

    @model_validator(mode="after")
    def _every_parameter_once(self) -> ThresholdSpec:
        _check_symbols({self.threshold.parameter: None}, self.fixed)
        return self


AdaptiveSpec = Annotated[OptimizeSpec | ThresholdSpec, Field(discriminator="kind")]
_ADAPTER: TypeAdapter[OptimizeSpec | ThresholdSpec] = TypeAdapter(AdaptiveSpec)


def _check_symbols(searched: Mapping[str, object], fixed: Mapping[str, float]) -> None:
    for symbol in [*searched, *fixed]:
        if symbol not in SYMBOLS:
            raise ValueError(
                f"unknown model parameter {symbol!r}; accepted: {_ACCEPTED_SYMBOLS}"
            )
    for symbol, value in fixed.items():
        if not math.isfinite(value):
            raise ValueError(f"fixed {symbol} must be a finite number in {UNITS[symbol]}")
    both = sorted(set(searched) & set(fixed))
    if both:
        raise ValueError(f"{', '.join(both)} is both searched and fixed; choose one")
    missing = [s for s in SYMBOLS if s not in searched and s not in fixed]
    if missing:
        raise ValueError(
            f"model parameter(s) {', '.join(missing)} are neither searched nor fixed; every one "
            f"of {_ACCEPTED_SYMBOLS} must be given"
        )


@dataclass(frozen=True, slots=True)
class DeviceLimits:
    """What the device can render, supplied by the caller (from the device profile).

    Attributes:
        torque_limit: largest joint torque the actuator delivers [N·m] (RE35 dummy: 1.5 A ×
            1.87 N·m/A = 2.8 N·m).
        period: control period T [s] (1 ms).
        damping: physical damping b available to the rendered spring [N·m·s/rad]; passivity
            needs b > k_r·T/2 (Colgate).
    """

    torque_limit: float
    period: float
    damping: float

    def __post_init__(self) -> None:
        for name, unit in (("torque_limit", "N·m"), ("period", "s"), ("damping", "N·m·s/rad")):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"DeviceLimits.{name} must be a finite number > 0 {unit}")


def _bounds(spec: OptimizeSpec | ThresholdSpec) -> dict[str, tuple[float, float, str]]:
    """Each model symbol → (smallest, largest, field) the design can render."""
    out: dict[str, tuple[float, float, str]] = {
        symbol: (value, value, f"fixed.{symbol}") for symbol, value in spec.fixed.items()
    }
    if isinstance(spec, OptimizeSpec):
        for symbol, parameter in spec.parameters.items():
            out[symbol] = (parameter.lower, parameter.upper, f"parameters.{symbol}")
    else:
        options = spec.threshold
        out[options.parameter] = (
            options.reference,
            options.reference + options.max_difference,
            "threshold.reference/max_difference",
        )
    return out


def check_device(spec: OptimizeSpec | ThresholdSpec, limits: DeviceLimits, source: str) -> None:
    """Reject a design that could ask for a stimulus the device cannot render safely.

    Every corner of the parameter box must be a valid :class:`StickSlipParams` (T_k < T_smax
    holds in the whole box exactly when it holds at its corners), its T_smax must not exceed the
    torque limit, and its k_r must satisfy the passivity bound b > k_r·T/2.

    Raises:
        DesignError: naming the source, the field, the rule and the accepted values.
    """
    bounds = _bounds(spec)
    t_low, t_high, t_field = bounds["T_smax"]
    if t_high > limits.torque_limit:
        raise DesignError(
            f"{source}: {t_field}: T_smax up to {t_high:g} N·m exceeds the device's torque "
            f"limit {limits.torque_limit:g} N·m; accepted: T_smax ≤ {limits.torque_limit:g} N·m"
        )
    _, k_high, k_field = bounds["k_r"]
    k_allowed = 2.0 * limits.damping / limits.period
    if not k_high < k_allowed:
        raise DesignError(
            f"{source}: {k_field}: k_r up to {k_high:g} N·m/rad is not passive at the control "
            f"period {limits.period:g} s with damping {limits.damping:g} N·m·s/rad (Colgate: "
            f"b > k_r·T/2); accepted: k_r < {k_allowed:g} N·m/rad"
        )
    tk_low, tk_high, tk_field = bounds["T_k"]
    if not tk_high < t_low:
        raise DesignError(
            f"{source}: {tk_field}: T_k up to {tk_high:g} N·m is not below the smallest T_smax "
            f"{t_low:g} N·m ({t_field}); every stimulus needs T_k < T_smax"
        )
    corner = {symbol: low for symbol, (low, _, _) in bounds.items()}
    try:
        StickSlipParams.from_symbols(corner)
        StickSlipParams.from_symbols({symbol: high for symbol, (_, high, _) in bounds.items()})
    except ValueError as error:
        raise DesignError(
            f"{source}: parameters: the box holds an invalid model: {error}"
        ) from None
    if tk_low < 0:
        raise DesignError(f"{source}: {tk_field}: T_k must be ≥ 0 N·m, got {tk_low:g}")


def _format(source: str, error: ValidationError) -> str:
    problems = []
    for item in error.errors(include_url=False):
        location = ".".join(str(part) for part in item["loc"]) or "(file)"
        message = item["msg"].removeprefix("Value error, ")
        if item["type"] == "extra_forbidden":
            message = "unknown field; see docs/adaptive.md for the accepted fields"
        elif item["type"] == "union_tag_invalid":
            location = "kind"
            message = (
                "must be 'optimize' or 'threshold' (a grid design has no kind, or kind 'grid')"
            )
        elif item["type"] == "union_tag_not_found":
            location = "kind"
            message = "missing; accepted: 'optimize' or 'threshold'"
        problems.append(f"{location}: {message}")
    return f"{source}: invalid adaptive experiment: " + "; ".join(problems)


def parse_adaptive(text: str, source: str, limits: DeviceLimits) -> OptimizeSpec | ThresholdSpec:
    """Validate TOML text of an adaptive design and check it against ``limits``.

    Raises:
        DesignError: bad TOML, a schema violation (naming the field) or an unrenderable box.
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise DesignError(f"{source}: not valid TOML: {error}") from None
    if raw.get("kind", "grid") == "grid":
        raise DesignError(
            f"{source}: kind: this is a grid design (kind 'grid' or no kind): it runs in the "
            "lab as it is (crepitus serve) and needs no simulation; accepted here: "
            "kind = 'optimize' or 'threshold'"
        )
    try:
        spec = _ADAPTER.validate_python(raw)
    except ValidationError as error:
        raise DesignError(_format(source, error)) from None
    check_device(spec, limits, source)
    return spec


def load_adaptive(path: Path, limits: DeviceLimits) -> OptimizeSpec | ThresholdSpec:
    """Read and validate one adaptive experiment file."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise DesignError(f"{path}: cannot read the experiment file: {error}") from None
    return parse_adaptive(text, str(path), limits)


def spec_from_json(text: str) -> OptimizeSpec | ThresholdSpec:
    """The design back from :meth:`BaseModel.model_dump_json` (as kept in a chooser state)."""
    return _ADAPTER.validate_json(text)
