"""Loading and validating experiment definitions into immutable designs.

:func:`load_design` reads one TOML file, checks it against :class:`~backend.study.schema.
ExperimentSpec` and builds every factor combination as a :class:`StickSlipParams`, so an unsafe
combination (e.g. T_k ≥ T_smax) is rejected at load, naming the file and the combination.
A design of more than :data:`MAX_TRIALS` trials is refused before any combination is built
(a 6.4-million-trial file once froze the server for minutes).
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from backend.model.params import SYMBOLS, StickSlipParams
from backend.model.render import RenderModel
from backend.study.cases import case_models
from backend.study.errors import DesignError
from backend.study.scale import RatingScale
from backend.study.schema import ExperimentSpec

#: The most trials one session may plan (combinations × sets).
MAX_TRIALS = 10_000


@dataclass(frozen=True, slots=True)
class ExperimentDesign:
    """A validated experiment: factors, protocol and scale.

    Attributes:
        spec: the validated file contents (kept to snapshot the design into each session).
        source: where it was loaded from, for messages.
        combinations: every factor combination, in factor-major order (the first factor varies
            slowest), each a full :class:`StickSlipParams` (J, k_r, T_k, T_smax).
        scale: the rating scale.
        models: a case set's render model of each case (:mod:`backend.study.cases`), in the
            order of ``spec.cases``; empty for a factorial design.
    """

    spec: ExperimentSpec
    source: str
    combinations: tuple[StickSlipParams, ...]
    scale: RatingScale
    models: tuple[RenderModel, ...] = ()

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def version(self) -> str:
        return self.spec.version

    @property
    def sets(self) -> int:
        return self.spec.protocol.sets

    @property
    def trial_count(self) -> int:
        """Planned trials: combinations × sets (27 × 2 = 54 for the paper)."""
        return (len(self.models) or len(self.combinations)) * self.sets

    def to_json(self) -> str:
        """The design as JSON, stored with each session so it is restorable without the file."""
        return self.spec.model_dump_json()

    @classmethod
    def from_json(cls, text: str, source: str) -> ExperimentDesign:
        try:
            spec = ExperimentSpec.model_validate_json(text)
        except ValidationError as error:
            raise DesignError(_format_validation(source, error)) from None
        return _build(spec, source)


def _format_validation(source: str, error: ValidationError) -> str:
    problems = []
    for item in error.errors(include_url=False):
        location = ".".join(str(part) for part in item["loc"]) or "(file)"
        message = item["msg"].removeprefix("Value error, ")
        if item["type"] == "extra_forbidden":
            message = "unknown field; see docs/experiments.md for the accepted fields"
        problems.append(f"{location}: {message}")
    return f"{source}: invalid experiment: " + "; ".join(problems)


def _build(spec: ExperimentSpec, source: str) -> ExperimentDesign:
    if spec.cases:
        cases, models = case_models(spec.cases, source)
        spec = spec.model_copy(update={"cases": list(cases)})
        return ExperimentDesign(spec, source, (), spec.scale.as_scale(), models)
    factor_names = list(spec.factors)
    planned = math.prod(len(spec.factors[name]) for name in factor_names) * spec.protocol.sets
    if planned > MAX_TRIALS:
        sizes = " × ".join(f"{len(spec.factors[n])} ({n})" for n in factor_names)
        raise DesignError(
            f"{source}: factors: the design has {sizes} × {spec.protocol.sets} sets = "
            f"{planned} trials; at most {MAX_TRIALS} are accepted"
        )
    combinations: list[StickSlipParams] = []
    for levels in itertools.product(*(spec.factors[name] for name in factor_names)):
        values = dict(spec.fixed)
        values.update(zip(factor_names, levels, strict=True))
        try:
            combinations.append(StickSlipParams.from_symbols(values))
        except ValueError as error:
            shown = ", ".join(f"{s}={values[s]}" for s in SYMBOLS)
            raise DesignError(
                f"{source}: factors: combination ({shown}) is not a valid model: {error}"
            ) from None
    scale = spec.scale.as_scale()
    return ExperimentDesign(spec=spec, source=source, combinations=tuple(combinations), scale=scale)


def parse_design(text: str, source: str) -> ExperimentDesign:
    """Validate TOML text; ``source`` names it in errors.

    Raises:
        DesignError: naming the source, the field, what is wrong and what is accepted.
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise DesignError(f"{source}: not valid TOML: {error}") from None
    try:
        spec = ExperimentSpec.model_validate(raw)
    except ValidationError as error:
        raise DesignError(_format_validation(source, error)) from None
    return _build(spec, source)


def load_design(path: Path) -> ExperimentDesign:
    """Read and validate one experiment file.

    Raises:
        DesignError: unreadable file, bad TOML, schema violation or an invalid combination.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise DesignError(f"{path}: cannot read the experiment file: {error}") from None
    return parse_design(text, str(path))


def load_designs(directory: Path) -> tuple[dict[str, ExperimentDesign], dict[str, str]]:
    """Every ``*.toml`` in ``directory``: valid designs by name, and errors by file.

    A duplicate name is an error for the later file (sorted by file name).
    """
    designs: dict[str, ExperimentDesign] = {}
    errors: dict[str, str] = {}
    for path in sorted(directory.glob("*.toml")):
        try:
            design = load_design(path)
        except DesignError as error:
            errors[str(path)] = str(error)
            continue
        if design.name in designs:
            errors[str(path)] = (
                f"{path}: name: {design.name!r} is already used by "
                f"{designs[design.name].source}; experiment names must be unique"
            )
            continue
        designs[design.name] = design
    return designs, errors
