"""Adaptive designs as lab sessions (issue 14, item 4): the design the session engine runs.

The session engine (:mod:`backend.store.service`) runs :class:`ExperimentDesign` objects. An
``optimize`` design becomes an :class:`AdaptiveDesign`: an :class:`ExperimentDesign` whose grid
is only a *shell* (the box's corners as "factors", so the torque check of the API and the model
check of every corner apply unchanged), with

- ``trial_count``: the design's budget (the trial list grows by one trial after each answer);
- ``protocol.interrupted = "repeat"``: a cut trial is presented again next, with the same
  stimulus (the chooser has no answer for it);
- ``to_json()``: the adaptive design itself, kept with the session, so a session is restorable
  without the file.

The chooser's seed is the design's ``seed``: two sessions of one file with the same ratings are
given the same trials (what the crash test relies on).

Adaptive files sit beside the grid files in ``<experiments>/*.toml``, told apart by their
``kind`` (or in ``<experiments>/adaptive/``); :func:`load_all_designs` reads them all. A
threshold design becomes a :class:`~backend.study.adaptive.lab_threshold.ThresholdDesign`
(two-interval trials).

Pure and thread-safe (no clock, no I/O except reading the design files). Nothing here imports
scikit-learn, so the store can import it at start-up cheaply.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

from backend.study.adaptive.lab_threshold import threshold_design
from backend.study.adaptive.schema import (
    DeviceLimits,
    OptimizeSpec,
    ThresholdSpec,
    load_adaptive,
    spec_from_json,
)
from backend.study.design import ADAPTIVE_KINDS, ExperimentDesign, design_kind, load_designs
from backend.study.errors import DesignError
from backend.study.schema import ExperimentSpec, ProtocolSpec

#: A folder of adaptive designs only, inside the experiments folder (they may also sit beside
#: the grid files).
ADAPTIVE_FOLDER: Final = "adaptive"

#: Checks used when the caller gives no device limits: the RE35 dummy's 2.8 N·m, a 1 ms period
#: and the relaxed leg's passive damping 0.3 N·m·s/rad (as ``crepitus adaptive simulate``).
DEFAULT_LIMITS: Final = DeviceLimits(torque_limit=2.8, period=0.001, damping=0.3)


@dataclass(frozen=True, slots=True)
class AdaptiveDesign(ExperimentDesign):
    """An ``optimize`` design run as a session (see the module docstring).

    Attributes:
        adaptive: the validated adaptive design (bounds, budget, seed, chooser options).
    """

    adaptive: OptimizeSpec = field(kw_only=True)

    @property
    def kind(self) -> str:
        return "optimize"

    @property
    def trial_count(self) -> int:
        """The budget: the most answers the chooser asks for."""
        return self.adaptive.budget

    @property
    def searched(self) -> tuple[str, ...]:
        """The searched parameters (paper symbols), in file order."""
        return tuple(self.adaptive.parameters)

    @property
    def pooled(self) -> bool:
        """Group mode: the sessions of this design share one surrogate (docs/adaptive.md)."""
        return self.adaptive.mode == "group"

    def to_json(self) -> str:
        return self.adaptive.model_dump_json()

    def stimulus_of(self, params: Mapping[str, float]) -> dict[str, float]:
        """The searched part of a trial's full model (paper symbol → value)."""
        return {symbol: float(params[symbol]) for symbol in self.searched}

    def params_of(self, stimulus: Mapping[str, float]) -> dict[str, float]:
        """The full model (J, k_r, T_k, T_smax) of a stimulus: the fixed values added."""
        return {**self.adaptive.fixed, **{k: float(v) for k, v in stimulus.items()}}


def adaptive_design(spec: OptimizeSpec, source: str) -> AdaptiveDesign:
    """The session design of ``spec`` (its shell grid built and every corner checked).

    Raises:
        DesignError: a corner of the box is not a valid model.
    """
    shell = ExperimentSpec(
        name=spec.name,
        version=spec.version,
        title=spec.title,
        description=spec.description,
        protocol=ProtocolSpec(
            sets=1,
            method="random",
            trial_seconds=spec.trial_seconds,
            early_end=True,
            interrupted="repeat",
        ),
        factors={
            symbol: list(p.levels) if p.levels is not None else [p.lower, p.upper]
            for symbol, p in spec.parameters.items()
        },
        fixed=dict(spec.fixed),
        scale=spec.scale,
    )
    built = ExperimentDesign.from_json(shell.model_dump_json(), source)
    return AdaptiveDesign(
        spec=built.spec,
        source=source,
        combinations=built.combinations,
        scale=built.scale,
        models=built.models,
        levels=built.levels,
        adaptive=spec,
    )


def design_from_json(text: str, source: str) -> ExperimentDesign:
    """A session's stored design: an adaptive one (it has a ``kind``) or a grid one."""
    try:
        kind = json.loads(text).get("kind")
    except (ValueError, AttributeError):
        kind = None
    if kind == "optimize":
        spec = spec_from_json(text)
        assert isinstance(spec, OptimizeSpec)
        return adaptive_design(spec, source)
    if kind == "threshold":
        threshold = spec_from_json(text)
        assert isinstance(threshold, ThresholdSpec)
        return threshold_design(threshold, source)
    return ExperimentDesign.from_json(text, source)


def is_adaptive_file(path: Path) -> bool:
    """Whether the design file at ``path`` is an adaptive one: in ``adaptive/``, or of an
    adaptive ``kind``."""
    return path.parent.name == ADAPTIVE_FOLDER or design_kind(path) in ADAPTIVE_KINDS


def adaptive_files(directory: Path) -> list[Path]:
    """The adaptive design files of the experiments folder ``directory``: those of an adaptive
    ``kind`` in ``directory/*.toml``, then ``directory/adaptive/*.toml``, each sorted by name."""
    top = [path for path in directory.glob("*.toml") if design_kind(path) in ADAPTIVE_KINDS]
    return sorted(top) + sorted((directory / ADAPTIVE_FOLDER).glob("*.toml"))


def load_all_designs(
    directory: Path, limits: DeviceLimits = DEFAULT_LIMITS
) -> tuple[dict[str, ExperimentDesign], dict[str, str]]:
    """Every design of ``directory/*.toml`` (grid, ``optimize`` and ``threshold`` files, told
    apart by their ``kind``) and of ``directory/adaptive/*.toml`` (adaptive files only): valid
    designs by name, and errors by file.

    A name used twice is an error for the later file (grid files first, then adaptive files,
    each sorted by file name). An adaptive design is checked against ``limits`` (torque limit,
    passivity bound).
    """
    designs, errors = load_designs(directory)
    for path in adaptive_files(directory):
        try:
            spec = load_adaptive(path, limits)
        except DesignError as error:
            errors[str(path)] = str(error)
            continue
        if spec.name in designs:
            errors[str(path)] = (
                f"{path}: name: {spec.name!r} is already used by {designs[spec.name].source}; "
                "experiment names must be unique"
            )
            continue
        try:
            if isinstance(spec, ThresholdSpec):
                designs[spec.name] = threshold_design(spec, str(path))
            else:
                designs[spec.name] = adaptive_design(spec, str(path))
        except DesignError as error:
            errors[str(path)] = str(error)
    return designs, errors
