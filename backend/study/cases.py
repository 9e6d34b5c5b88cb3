"""Case sets: the cases of a training experiment, each a preset with its truth (issue 13).

A training experiment file lists ``[[cases]]`` instead of ``factors``: each case names a preset
of the symptom library (``presets/<name>.toml``) and its truth for the questions that are scored
(``choice``, ``ordinal_grade``, ``direction``, ``range``). Sampling is the design's: the
protocol's ``sets`` repeat every case, each set a fresh seeded permutation
(:func:`backend.study.trials.set_orders`).

The ``mode`` says how a session treats the truth: ``practice`` shows it and whether each
answer was right after every case; ``exam`` shows nothing until the session ends, then a score
per question type; ``grading`` (clinicians grading what the simulator renders) never shows it.
A session may be created in another mode than its file's (practice or exam).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field

from backend.model import render
from backend.model.render import RenderModel, RenderModelError
from backend.study.errors import DesignError, InvalidInput
from backend.study.presets import PRESETS_DIR, preset_document
from backend.study.questions import QuestionSpec, check_answer
from backend.study.scale import RatingScale

Mode = Literal["rating", "practice", "exam", "grading"]
#: Modes of a case set; ``rating`` is the factorial rating experiment.
CASE_MODES: Final = ("practice", "exam", "grading")
#: Question types a case's truth may be given for (scored).
SCORED_TYPES: Final = ("choice", "ordinal_grade", "direction", "range")

Truth = str | list[float]
#: The control period a case's model is validated at on load [s] (the default 1 kHz loop).
LOAD_PERIOD_S: Final = 0.001


class CaseSpec(BaseModel):
    """One case of a case set (a ``[[cases]]`` table)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,47}$", description="unique within the file")
    preset: str = Field(
        pattern=r"^[a-z0-9][a-z0-9_-]{0,63}$", description="a preset of presets/, by name"
    )
    truth: dict[str, Truth] = Field(
        default_factory=dict,
        description="question id → the true label, or [lo, hi] rad for a range question",
    )
    model: dict[str, Any] | None = Field(
        default=None,
        description="the preset's render model (``[[component]]`` tables), filled from "
        "presets/ at load so a stored session keeps what it rendered; not written by hand",
    )


def check_cases(
    cases: Sequence[CaseSpec], questions: Sequence[QuestionSpec], scale: RatingScale
) -> None:
    """Each case id unique, each truth for a scored question and a valid answer to it.

    Raises:
        ValueError: naming ``cases[<i>].truth.<question>`` (pydantic adds the location).
    """
    ids = [c.id for c in cases]
    repeated = sorted({i for i in ids if ids.count(i) > 1})
    if repeated:
        raise ValueError(f"case id(s) {', '.join(repeated)} are used twice; ids are unique")
    by_id = {q.id: q for q in questions}
    for index, case in enumerate(cases):
        where = f"cases[{index}] ({case.id}).truth"
        for key, value in case.truth.items():
            question = by_id.get(key)
            if question is None or question.type not in SCORED_TYPES:
                scored = [q.id for q in questions if q.type in SCORED_TYPES]
                raise ValueError(
                    f"{where}.{key}: not a scored question of this file; accepted: "
                    f"{', '.join(scored) or 'none (declare a choice, ordinal_grade, direction '}"
                    f"{'' if scored else 'or range question)'}"
                )
            try:
                check_answer(question, value, scale)
            except InvalidInput as error:
                raise ValueError(f"{where}.{key}: {error}") from None


def truth_of(case: CaseSpec, question: QuestionSpec) -> Truth | None:
    """The case's truth for ``question`` (a range as two floats), or None."""
    value = case.truth.get(question.id)
    if isinstance(value, list):
        return [float(v) for v in value]
    return value


def truths(case: CaseSpec, questions: Sequence[QuestionSpec]) -> Mapping[str, Truth]:
    """The case's truth by question id, for the questions that have one."""
    found = {q.id: truth_of(case, q) for q in questions}
    return {key: value for key, value in found.items() if value is not None}


def case_models(
    cases: Sequence[CaseSpec], source: str, presets_dir: Path = PRESETS_DIR
) -> tuple[tuple[CaseSpec, ...], tuple[RenderModel, ...]]:
    """Each case with its preset's model snapshotted into it, and the models, validated for
    the default device at the 1 kHz loop (the controller checks again before each trial).

    Raises:
        DesignError: naming the file, ``cases[<i>].preset`` and what is wrong.
    """
    snapshotted: list[CaseSpec] = []
    models: list[RenderModel] = []
    for index, case in enumerate(cases):
        where = f"{source}: cases[{index}] ({case.id}).preset"
        try:
            document = case.model
            if document is None:
                full = preset_document(case.preset, presets_dir)
                document = {"name": case.preset, "component": full["component"]}
            model = render.from_dict(document)
            render.validate(model, LOAD_PERIOD_S)
        except RenderModelError as error:
            raise DesignError(f"{where}: {error}") from None
        snapshotted.append(case.model_copy(update={"model": document}))
        models.append(model)
    return tuple(snapshotted), tuple(models)
