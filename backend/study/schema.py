"""The pydantic schema of an experiment file (``experiments/*.toml``).

Field-level rules live here; rules that need the model (every combination must be a valid
:class:`~backend.model.params.StickSlipParams`) are checked by :mod:`backend.study.design`.
The format is documented in ``docs/experiments.md``.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from backend.model.params import SYMBOLS, UNITS

_ACCEPTED_SYMBOLS = ", ".join(SYMBOLS)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ProtocolSpec(_Strict):
    """How trials are sequenced and timed."""

    sets: int = Field(
        ge=1, le=100, description="repetitions; each a fresh order of all combinations"
    )
    method: Literal["random"] = Field(
        description="PsychoPy's name: each set is a fresh random permutation of all combinations"
    )
    trial_seconds: float = Field(gt=0, le=3600, description="trial duration [s]")
    early_end: bool = Field(default=True, description="the experimenter may end a trial early")
    interrupted: Literal["append", "repeat"] = Field(
        default="append",
        description="an interrupted trial is re-queued at the end of its set (append, PsychoPy's "
        "abortCurrentTrial(action='append')) or repeated at once (repeat)",
    )
    forbid_boundary_repeat: bool = Field(
        default=False,
        description="never run the same combination last in one set and first in the next",
    )


class AnchorSpec(_Strict):
    """One anchor statement of the rating scale."""

    value: float
    text: str = Field(min_length=1, max_length=500)


class ScaleSpec(_Strict):
    """The rating scale: ``min`` to ``max`` in steps of ``step``, with anchor statements."""

    min: float
    max: float
    step: float = Field(gt=0)
    anchors: list[AnchorSpec] = Field(min_length=1)

    @model_validator(mode="after")
    def _consistent(self) -> ScaleSpec:
        if not all(math.isfinite(v) for v in (self.min, self.max, self.step)):
            raise ValueError("min, max and step must be finite numbers")
        if not self.min < self.max:
            raise ValueError(f"min ({self.min}) must be < max ({self.max})")
        steps = (self.max - self.min) / self.step
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise ValueError(
                f"(max - min) / step must be a whole number, got ({self.max} - {self.min}) / "
                f"{self.step} = {steps}"
            )
        values = [anchor.value for anchor in self.anchors]
        if len(set(values)) != len(values):
            raise ValueError(f"anchor values must be distinct, got {values}")
        for value in values:
            position = (value - self.min) / self.step
            if not self.min <= value <= self.max or abs(position - round(position)) > 1e-9 * max(
                1.0, position
            ):
                raise ValueError(
                    f"anchor value {value} must lie on the scale, {self.min} to {self.max} in "
                    f"steps of {self.step}"
                )
        return self


class ExperimentSpec(_Strict):
    """A whole experiment file."""

    name: str = Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,63}$")
    version: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,31}$")
    title: str = Field(min_length=1, max_length=200)
    description: str = ""
    protocol: ProtocolSpec
    factors: dict[str, list[float]] = Field(min_length=1)
    fixed: dict[str, float] = Field(default_factory=dict)
    scale: ScaleSpec

    @field_validator("factors")
    @classmethod
    def _levels(cls, factors: dict[str, list[float]]) -> dict[str, list[float]]:
        for symbol, levels in factors.items():
            if symbol not in SYMBOLS:
                raise ValueError(
                    f"unknown factor {symbol!r}; accepted model parameters: {_ACCEPTED_SYMBOLS}"
                )
            if not levels:
                raise ValueError(f"factor {symbol} needs at least one level")
            if not all(math.isfinite(level) for level in levels):
                raise ValueError(
                    f"factor {symbol} levels must be finite numbers in {UNITS[symbol]}"
                )
            if len(set(levels)) != len(levels):
                raise ValueError(f"factor {symbol} has repeated levels {levels}; list each once")
        return factors

    @field_validator("fixed")
    @classmethod
    def _fixed(cls, fixed: dict[str, float]) -> dict[str, float]:
        for symbol, value in fixed.items():
            if symbol not in SYMBOLS:
                raise ValueError(
                    f"unknown fixed parameter {symbol!r}; accepted model parameters: "
                    f"{_ACCEPTED_SYMBOLS}"
                )
            if not math.isfinite(value):
                raise ValueError(f"fixed {symbol} must be a finite number in {UNITS[symbol]}")
        return fixed

    @model_validator(mode="after")
    def _every_parameter_once(self) -> ExperimentSpec:
        both = sorted(set(self.factors) & set(self.fixed))
        if both:
            raise ValueError(f"{', '.join(both)} is both a factor and fixed; choose one")
        missing = [s for s in SYMBOLS if s not in self.factors and s not in self.fixed]
        if missing:
            raise ValueError(
                f"model parameter(s) {', '.join(missing)} are neither a factor nor fixed; every "
                f"one of {_ACCEPTED_SYMBOLS} must be given"
            )
        return self
