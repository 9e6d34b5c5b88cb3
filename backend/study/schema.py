"""The pydantic schema of an experiment file (``experiments/*.toml``).

Field-level rules live here; rules that need the model (every combination must be a valid,
safe render model; a named component or preset must exist) are checked by
:mod:`backend.study.design`. The format is documented in ``docs/experiments.md``.

Factors and fixed values are named in one of three ways:

* a paper symbol, ``J``, ``k_r``, ``T_k``, ``T_smax``: the crepitus-only model of the paper
  (a file without ``[model]``, all four given);
* ``component.parameter`` (``"crepitus.T_k"``, ``"rigidity.torque"``, ``"crepitus.window"``,
  ``"crepitus.extension.T_k"``): a parameter of a named component of the file's render model;
* ``preset`` (factors only): each level a preset name, the whole model of the combination.
"""

from __future__ import annotations

import math
import re
from decimal import Decimal
from typing import Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from backend.model.params import SYMBOLS, UNITS
from backend.study.cases import CaseSpec, Mode, check_cases
from backend.study.questions import QuestionSpec, unique_ids
from backend.study.scale import Anchor, RatingScale

_ACCEPTED_SYMBOLS = ", ".join(SYMBOLS)

#: One level of a factor, or a fixed value: a number (an integer stays one, e.g. a ``seed``), a
#: word (``direction = "flexion"``, a preset name), a switch, or a list of numbers
#: (``window = [0.6, 1.4]``). The paper's symbols are always floats.
Level = bool | int | float | str | list[float]

#: The factor whose levels are preset names.
PRESET_FACTOR: Final = "preset"
#: ``component.parameter`` (a nested table's field: ``component.table.field``).
_DOTTED = re.compile(r"^[a-z][a-z0-9_]{0,39}(\.[A-Za-z_][A-Za-z0-9_]{0,39}){1,2}$")
_ACCEPTED_NAMES = (
    f"the paper's symbols {_ACCEPTED_SYMBOLS} (crepitus-only files), 'component.parameter' "
    "of the [model] (e.g. 'crepitus.T_k', 'rigidity.torque') or, for factors, 'preset'"
)

#: At most this many decimal places in a scale's step (0.05 has 2).
MAX_STEP_DECIMALS = 6
#: At most this many steps from a scale's min to its max (the paper's has 40).
MAX_SCALE_STEPS = 10_000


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
    """One anchor statement of the rating scale: the statement ``text`` at ``value``."""

    value: float
    text: str = Field(min_length=1, max_length=500)


class ScaleSpec(_Strict):
    """The rating scale: ``min`` to ``max`` in steps of ``step``, with anchor statements.

    The participant's screen and the console show exactly this (through the API); a rating is
    accepted only on its grid. ``step`` has at most :data:`MAX_STEP_DECIMALS` decimal places, so
    ratings display exactly, and the scale has at most :data:`MAX_SCALE_STEPS` steps.
    """

    min: float = Field(description="the lowest rating")
    max: float = Field(description="the highest rating")
    step: float = Field(gt=0, description="the resolution; (max - min) / step must be whole")
    anchors: list[AnchorSpec] = Field(
        min_length=1, description="anchor statements, on the grid, distinct values"
    )

    @model_validator(mode="after")
    def _consistent(self) -> ScaleSpec:
        if not all(math.isfinite(v) for v in (self.min, self.max, self.step)):
            raise ValueError("min, max and step must be finite numbers")
        if not self.min < self.max:
            raise ValueError(f"min ({self.min}) must be < max ({self.max})")
        places = -int(Decimal(repr(self.step)).normalize().as_tuple().exponent)
        if places > MAX_STEP_DECIMALS:
            raise ValueError(
                f"step {self.step} has {places} decimal places; accepted: at most "
                f"{MAX_STEP_DECIMALS}, e.g. 0.05 or 1"
            )
        steps = (self.max - self.min) / self.step
        if round(steps) < 1 or abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise ValueError(
                f"(max - min) / step must be a whole number, got ({self.max} - {self.min}) / "
                f"{self.step} = {steps}"
            )
        if round(steps) > MAX_SCALE_STEPS:
            raise ValueError(
                f"the scale has {round(steps)} steps; accepted: at most {MAX_SCALE_STEPS} "
                "(make step larger)"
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


    def as_scale(self) -> RatingScale:
        """The scale as the study engine uses it (anchors lowest first)."""
        return RatingScale(
            minimum=self.min,
            maximum=self.max,
            step=self.step,
            anchors=tuple(
                Anchor(value=a.value, text=a.text)
                for a in sorted(self.anchors, key=lambda a: a.value)
            ),
        )


#: The paper's scale (section 4.2): 1 to 3 in 0.05 steps, with its three anchor statements.
#: An experiment file without a ``[scale]`` table uses it.
PAPER_SCALE = ScaleSpec(
    min=1.0,
    max=3.0,
    step=0.05,
    anchors=[
        AnchorSpec(
            value=3.0,
            text="I have treated patients with symptoms similar to the simulated resistances",
        ),
        AnchorSpec(
            value=2.0, text="The simulated resistance is partly similar to that of real crepitus"
        ),
        AnchorSpec(
            value=1.0, text="The simulated resistance is not at all similar to that of crepitus"
        ),
    ],
)


class ModelSpec(_Strict):
    """The render model of an experiment (``[model]``): presets, then inline components.

    Attributes:
        preset: a preset name, or several whose components are composed in order.
        component: ``[[model.component]]`` tables (``kind``, optional ``name``, parameters,
            as in a ``--model`` file), after the presets' components.
    """

    preset: str | list[str] | None = Field(
        default=None, description="a preset name (presets/*.toml), or a list to compose"
    )
    component: list[dict[str, Any]] = Field(
        default_factory=list, description="inline [[model.component]] tables"
    )

    @property
    def presets(self) -> tuple[str, ...]:
        if self.preset is None:
            return ()
        return (self.preset,) if isinstance(self.preset, str) else tuple(self.preset)

    @model_validator(mode="after")
    def _something(self) -> ModelSpec:
        if not self.presets and not self.component:
            raise ValueError(
                "a [model] needs a preset (a name or a list of names) or [[model.component]] "
                "tables"
            )
        if len(set(self.presets)) != len(self.presets):
            raise ValueError(f"preset lists a preset twice: {list(self.presets)}")
        return self


def _key(level: Level) -> object:
    return tuple(level) if isinstance(level, list) else (type(level).__name__, level)


def _check_value(section: str, name: str, value: Level) -> Level:
    """A symbol's value is a finite number (as a float); any float or list entry is finite."""
    if name in SYMBOLS:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{section} {name} must be a number in {UNITS[name]}, got {value!r}")
        value = float(value)
    if isinstance(value, float) and not math.isfinite(value):
        unit = f" in {UNITS[name]}" if name in SYMBOLS else ""
        if section == "factor":
            raise ValueError(f"factor {name} levels must be finite numbers{unit}")
        raise ValueError(f"fixed {name} must be a finite number{unit}")
    if isinstance(value, list) and not all(math.isfinite(v) for v in value):
        raise ValueError(f"{section} {name}: a list level must hold finite numbers, got {value}")
    return value


def _check_name(section: str, name: str) -> None:
    if name in SYMBOLS or _DOTTED.match(name) or (section == "factor" and name == PRESET_FACTOR):
        return
    word = "factor" if section == "factor" else "fixed parameter"
    raise ValueError(f"unknown {word} {name!r}; accepted: {_ACCEPTED_NAMES}")


class ExperimentSpec(_Strict):
    """A whole experiment file.

    Attributes:
        model: the render model; None for the paper's crepitus-only model of the symbols.
        factors: each factor's levels (symbols, ``component.parameter`` or ``preset``).
        fixed: values that are not factors (symbols or ``component.parameter``).
        presets: render-model documents by preset name: any the file defines itself, and every
            preset it names, read from ``presets/`` when it is loaded, so that a session's
            stored design does not change when a preset file does.
    """

    name: str = Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,63}$")
    version: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,31}$")
    title: str = Field(min_length=1, max_length=200)
    description: str = ""
    protocol: ProtocolSpec
    model: ModelSpec | None = None
    factors: dict[str, list[Level]] = Field(
        default_factory=dict, description="the factorial design; not with cases"
    )
    fixed: dict[str, Level] = Field(default_factory=dict)
    presets: dict[str, dict[str, Any]] = Field(default_factory=dict)
    scale: ScaleSpec = PAPER_SCALE
    mode: Mode | None = Field(
        default=None,
        description="rating (the default without cases), practice (the default with cases), "
        "exam or grading; see backend/study/cases.py",
    )
    questions: list[QuestionSpec] = Field(
        default_factory=list, description="what each trial asks; none: the single rating"
    )
    cases: list[CaseSpec] = Field(
        default_factory=list, description="a case set: presets with their truth, instead of factors"
    )

    @property
    def session_mode(self) -> Mode:
        """The mode a session runs in unless created in another."""
        if self.mode is not None:
            return self.mode
        return "practice" if self.cases else "rating"

    @field_validator("factors")
    @classmethod
    def _levels(cls, factors: dict[str, list[Level]]) -> dict[str, list[Level]]:
        for name, levels in factors.items():
            _check_name("factor", name)
            if not levels:
                raise ValueError(f"factor {name} needs at least one level")
            for index, level in enumerate(levels):
                levels[index] = _check_value("factor", name, level)
                if name == PRESET_FACTOR and not isinstance(level, str):
                    raise ValueError(f"factor preset levels must be preset names, got {level!r}")
            keys = [_key(level) for level in levels]
            if len(set(keys)) != len(keys):
                raise ValueError(f"factor {name} has repeated levels {levels}; list each once")
        return factors

    @field_validator("fixed")
    @classmethod
    def _fixed(cls, fixed: dict[str, Level]) -> dict[str, Level]:
        for name, value in fixed.items():
            if name == PRESET_FACTOR:
                raise ValueError(
                    "fixed preset: name the model's preset in [model] (preset = \"…\") instead"
                )
            _check_name("fixed", name)
            fixed[name] = _check_value("fixed", name, value)
        return fixed

    @property
    def crepitus_only(self) -> bool:
        """The file renders the paper's crepitus-only model of the bare symbols."""
        return self.model is None and PRESET_FACTOR not in self.factors

    @model_validator(mode="after")
    def _questions_and_cases(self) -> ExperimentSpec:
        unique_ids(self.questions)
        if self.cases:
            if self.factors or self.fixed:
                raise ValueError("a case set lists cases, not factors or fixed; choose one")
            if self.mode == "rating":
                raise ValueError("mode rating is for factorial experiments; a case set is "
                                 "practice, exam or grading")
            check_cases(self.cases, self.questions, self.scale.as_scale())
        elif self.mode not in (None, "rating"):
            raise ValueError(f"mode {self.mode} needs [[cases]] with their truth")
        return self

    @model_validator(mode="after")
    def _every_parameter_once(self) -> ExperimentSpec:
        if self.cases:
            return self
        if not self.factors:
            raise ValueError("factors: give at least one factor (or [[cases]] for a case set)")
        both = sorted(set(self.factors) & set(self.fixed))
        if both:
            raise ValueError(f"{', '.join(both)} is both a factor and fixed; choose one")
        names = [*self.factors, *self.fixed]
        if not self.crepitus_only:
            bare = [n for n in names if n in SYMBOLS]
            if bare:
                raise ValueError(
                    f"{', '.join(bare)}: with a [model] or a preset factor, name the "
                    f"component: e.g. 'crepitus.{bare[0]}' (the bare symbols {_ACCEPTED_SYMBOLS} "
                    "are for files of the paper's crepitus-only model)"
                )
            if self.model is not None and PRESET_FACTOR in self.factors:
                raise ValueError(
                    "a preset factor gives each combination its whole model; leave out [model]"
                )
            return self
        dotted = [n for n in names if n not in SYMBOLS]
        if dotted:
            raise ValueError(
                f"{', '.join(dotted)}: component parameters need a [model] (a preset or "
                "[[model.component]] tables) naming the components"
            )
        missing = [s for s in SYMBOLS if s not in self.factors and s not in self.fixed]
        if missing:
            raise ValueError(
                f"model parameter(s) {', '.join(missing)} are neither a factor nor fixed; every "
                f"one of {_ACCEPTED_SYMBOLS} must be given"
            )
        return self
