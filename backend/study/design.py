"""Loading and validating experiment definitions into immutable designs.

:func:`load_design` reads one TOML file, checks it against :class:`~backend.study.schema.
ExperimentSpec` and builds every factor combination as a
:class:`~backend.model.render.RenderModel`: the paper's crepitus-only model of the symbols
J, k_r, T_k, T_smax, or the file's ``[model]`` (presets and ``[[model.component]]`` tables)
with its ``component.parameter`` factors set, or a ``preset`` factor's preset. Every
combination is built at load, so an invalid one (T_k ≥ T_smax, an unknown parameter) is
rejected naming the file, the combination, the component and the field. A render-model
combination is also validated against the default device
(:data:`~backend.model.components.RE35_LIMITS`) at the default 1 kHz loop period (a torque the
motor cannot present, a spring too stiff for the period). A crepitus-only file keeps the rules
it had: its torque levels are checked against the actual device's profile when a session is
created (``backend.api.limits``). The controller validates every trial against the actual
device before it starts.

The presets a file names are read from ``presets/`` at load and kept in the design's JSON
snapshot (``spec.presets``), so a stored session does not change when a preset file does.
A design of more than :data:`MAX_TRIALS` trials is refused before any combination is built
(a 6.4-million-trial file once froze the server for minutes).
"""

from __future__ import annotations

import copy
import itertools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from pydantic import ValidationError

from backend.model import render
from backend.model.components import RE35_LIMITS
from backend.model.params import SYMBOLS, StickSlipParams
from backend.model.render import RenderModel, RenderModelError
from backend.study.cases import case_models
from backend.study.errors import DesignError
from backend.study.presets import PRESETS_DIR, preset_document
from backend.study.scale import RatingScale
from backend.study.schema import PRESET_FACTOR, ExperimentSpec, Level

#: The most trials one session may plan (combinations × sets).
MAX_TRIALS = 10_000
#: The control period combinations are validated at on load [s] (the default 1 kHz loop).
LOAD_PERIOD_S: Final = 0.001


@dataclass(frozen=True, slots=True)
class ExperimentDesign:
    """A validated experiment: factors, protocol and scale.

    Attributes:
        spec: the validated file contents (kept to snapshot the design into each session).
        source: where it was loaded from, for messages.
        combinations: the paper model's parameters (J, k_r, T_k, T_smax) of each factor
            combination, in factor-major order (the first factor varies slowest), where the
            combination's model is the paper's crepitus-only model, else None.
        scale: the rating scale.
        models: the render model of each combination, in the same order; for a case set
            (:mod:`backend.study.cases`), of each case, in the order of ``spec.cases``.
        levels: each combination's factor levels (factor name → level), in the same order;
            empty for a case set.
    """

    spec: ExperimentSpec
    source: str
    combinations: tuple[StickSlipParams | None, ...]
    scale: RatingScale
    models: tuple[RenderModel, ...] = ()
    levels: tuple[Mapping[str, Level], ...] = ()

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
    def kind(self) -> str:
        """The design's ``kind``: ``"grid"`` here; the adaptive designs say their own."""
        return "grid"

    @property
    def trial_count(self) -> int:
        """Planned trials: combinations × sets (27 × 2 = 54 for the paper)."""
        return (len(self.models) or len(self.combinations)) * self.sets

    def to_json(self) -> str:
        """The design as JSON, stored with each session so it is restorable without the file."""
        return self.spec.model_dump_json()

    @classmethod
    def from_json(cls, text: str, source: str) -> ExperimentDesign:
        """The design of a stored snapshot; its presets come from the snapshot, not the files."""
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


def _number(value: Level) -> float:
    """A paper symbol's value (the schema made it a float)."""
    assert isinstance(value, float)
    return value


def _shown(values: Mapping[str, Level]) -> str:
    return ", ".join(f"{name}={value}" for name, value in values.items())


def _with_presets(spec: ExperimentSpec, source: str, directory: Path) -> ExperimentSpec:
    """``spec`` with the document of every preset it names in ``spec.presets``."""
    wanted: list[tuple[str, str]] = []
    if spec.model is not None:
        wanted += [("model.preset", name) for name in spec.model.presets]
    for level in spec.factors.get(PRESET_FACTOR, ()):
        wanted.append(("factors.preset", str(level)))
    documents = dict(spec.presets)
    for where, name in wanted:
        if name in documents:
            continue
        try:
            documents[name] = preset_document(name, directory)
        except RenderModelError as error:
            raise DesignError(f"{source}: {where}: {error}") from None
    if documents == spec.presets:
        return spec
    return spec.model_copy(update={"presets": documents})


def _preset_tables(spec: ExperimentSpec, source: str, where: str, name: str) -> list[Any]:
    document = spec.presets[name]
    try:
        render.from_dict(document)
    except RenderModelError as error:
        raise DesignError(f"{source}: {where}: preset {name!r}: {error}") from None
    tables = document.get("component")
    assert isinstance(tables, list)  # from_dict accepted it
    return list(tables)


def _base_tables(
    spec: ExperimentSpec, source: str, preset: str | None
) -> tuple[list[dict[str, Any]], str | None]:
    """The model's component tables, each with its name, and the model's label."""
    label: str | None
    if preset is not None:
        tables, label = _preset_tables(spec, source, "factors.preset", preset), preset
    else:
        assert spec.model is not None
        tables = []
        for name in spec.model.presets:
            tables += _preset_tables(spec, source, "model.preset", name)
        tables += spec.model.component
        only = spec.model.presets
        label = only[0] if len(only) == 1 and not spec.model.component else None
    try:
        names = render.from_dict({"component": tables}).names
    except RenderModelError as error:
        where = "factors.preset" if preset is not None else "model"
        raise DesignError(f"{source}: {where}: {error}") from None
    return [dict(table, name=name) for table, name in zip(tables, names, strict=True)], label


def _assign(
    tables: list[dict[str, Any]], source: str, section: str, key: str, value: Level
) -> None:
    """Set ``component.parameter`` (or ``component.table.field``) to ``value`` in ``tables``."""
    component, *path = key.split(".")
    table = next((t for t in tables if t["name"] == component), None)
    if table is None:
        raise DesignError(
            f"{source}: {section}.{key}: the model has no component {component!r} "
            f"(its components: {', '.join(t['name'] for t in tables)})"
        )
    if path[0] in ("kind", "name"):
        raise DesignError(
            f"{source}: {section}.{key}: a component's {path[0]} cannot be a factor; "
            "accepted: its parameters"
        )
    if len(path) == 2:
        inner = table.get(path[0])
        if inner is None:
            inner = table[path[0]] = {}
        if not isinstance(inner, dict):
            raise DesignError(
                f"{source}: {section}.{key}: {component}.{path[0]} is not a table of fields"
            )
        table[path[0]] = inner = dict(inner)
        inner[path[1]] = copy.deepcopy(value)
    else:
        table[path[0]] = copy.deepcopy(value)


def _combination_model(
    spec: ExperimentSpec,
    source: str,
    levels: Mapping[str, Level],
    bases: dict[str | None, tuple[list[dict[str, Any]], str | None]],
) -> RenderModel:
    preset = levels.get(PRESET_FACTOR)
    key = None if preset is None else str(preset)
    if key not in bases:
        bases[key] = _base_tables(spec, source, key)
    base, label = bases[key]
    tables = copy.deepcopy(base)
    for name, value in spec.fixed.items():
        _assign(tables, source, "fixed", name, value)
    for name, value in levels.items():
        if name != PRESET_FACTOR:
            _assign(tables, source, "factors", name, value)
    document: dict[str, Any] = {"component": tables}
    if label is not None:
        document["name"] = label
    return render.from_dict(document)


def _model_for(
    spec: ExperimentSpec,
    source: str,
    levels: Mapping[str, Level],
    bases: dict[str | None, tuple[list[dict[str, Any]], str | None]],
) -> RenderModel:
    """The render model of one combination of factor ``levels``, validated; DesignError names
    the file and the combination."""
    if spec.crepitus_only:
        values = {name: _number(value) for name, value in {**spec.fixed, **levels}.items()}
        try:
            return render.from_stick_slip(StickSlipParams.from_symbols(values))
        except ValueError as error:
            shown = ", ".join(f"{s}={values[s]}" for s in SYMBOLS)
            raise DesignError(
                f"{source}: factors: combination ({shown}) is not a valid model: {error}"
            ) from None
    try:
        model = _combination_model(spec, source, levels, bases)
    except RenderModelError as error:
        raise DesignError(
            f"{source}: factors: combination ({_shown(levels)}) is not a valid render "
            f"model: {error}"
        ) from None
    try:
        render.validate(model, LOAD_PERIOD_S, RE35_LIMITS)
    except RenderModelError as error:
        raise DesignError(
            f"{source}: factors: combination ({_shown(levels)}) cannot be rendered safely "
            f"on the default device at {1 / LOAD_PERIOD_S:g} Hz: {error}"
        ) from None
    return model


def _build(
    spec: ExperimentSpec, source: str, presets_dir: Path = PRESETS_DIR
) -> ExperimentDesign:
    if spec.cases:
        cases, case_set = case_models(spec.cases, source)
        spec = spec.model_copy(update={"cases": list(cases)})
        return ExperimentDesign(
            spec,
            source,
            tuple(render.paper_params(m) for m in case_set),
            spec.scale.as_scale(),
            tuple(case_set),
        )
    factor_names = list(spec.factors)
    planned = math.prod(len(spec.factors[name]) for name in factor_names) * spec.protocol.sets
    if planned > MAX_TRIALS:
        sizes = " × ".join(f"{len(spec.factors[n])} ({n})" for n in factor_names)
        raise DesignError(
            f"{source}: factors: the design has {sizes} × {spec.protocol.sets} sets = "
            f"{planned} trials; at most {MAX_TRIALS} are accepted"
        )
    spec = _with_presets(spec, source, presets_dir)
    models: list[RenderModel] = []
    all_levels: list[Mapping[str, Level]] = []
    bases: dict[str | None, tuple[list[dict[str, Any]], str | None]] = {}
    for combination in itertools.product(*(spec.factors[name] for name in factor_names)):
        levels = dict(zip(factor_names, combination, strict=True))
        models.append(_model_for(spec, source, levels, bases))
        all_levels.append(levels)
    scale = spec.scale.as_scale()
    return ExperimentDesign(
        spec=spec,
        source=source,
        combinations=tuple(render.paper_params(m) for m in models),
        scale=scale,
        models=tuple(models),
        levels=tuple(all_levels),
    )


#: The ``kind`` of a design file that :func:`load_designs` leaves to the adaptive loader
#: (:func:`backend.study.adaptive.lab.load_all_designs`).
ADAPTIVE_KINDS: Final = ("optimize", "threshold")


def parse_design(text: str, source: str, presets_dir: Path = PRESETS_DIR) -> ExperimentDesign:
    """Validate TOML text; ``source`` names it in errors; presets are read from ``presets_dir``.

    Raises:
        DesignError: naming the source, the field, what is wrong and what is accepted.
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise DesignError(f"{source}: not valid TOML: {error}") from None
    kind = raw.pop("kind", "grid")
    if kind in ADAPTIVE_KINDS:
        raise DesignError(
            f"{source}: kind: an {kind!r} design is not a grid design, which is what is read "
            "here (kind 'grid' or no kind); the lab and crepitus adaptive read adaptive designs"
        )
    if kind != "grid":
        raise DesignError(
            f"{source}: kind: {kind!r} is not a design kind; accepted: 'grid' (the default), "
            "'optimize', 'threshold'"
        )
    try:
        spec = ExperimentSpec.model_validate(raw)
    except ValidationError as error:
        raise DesignError(_format_validation(source, error)) from None
    return _build(spec, source, presets_dir)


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


def design_kind(path: Path) -> str:
    """The ``kind`` a design file states (``"grid"`` if none, or if the file cannot be read:
    the grid loader then reports what is wrong with it)."""
    try:
        kind = tomllib.loads(path.read_text(encoding="utf-8")).get("kind", "grid")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return "grid"
    return kind if isinstance(kind, str) else "grid"


def load_designs(directory: Path) -> tuple[dict[str, ExperimentDesign], dict[str, str]]:
    """Every grid design (``kind = "grid"`` or no kind) among ``directory/*.toml``: valid
    designs by name, and errors by file. Files of an adaptive kind (:data:`ADAPTIVE_KINDS`)
    are skipped.

    A duplicate name is an error for the later file (sorted by file name).
    """
    designs: dict[str, ExperimentDesign] = {}
    errors: dict[str, str] = {}
    for path in sorted(directory.glob("*.toml")):
        if design_kind(path) in ADAPTIVE_KINDS:
            continue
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
