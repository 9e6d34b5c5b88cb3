"""Scoring a trainee's answers against the case set's truth (practice feedback, exam score).

Pure: the design (its questions, cases and mode) and the stored answers in, results out. What a
trainee's screen may see of it is decided by :func:`feedback_allowed` and
:func:`score_allowed`: practice shows the truth after each case, an exam only its score once
the session is complete, grading never.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Final

from backend.study.cases import CASE_MODES, CaseSpec, Mode, truth_of
from backend.study.design import ExperimentDesign
from backend.study.errors import InvalidInput
from backend.study.questions import QUESTION_TYPES, AnswerValue, is_correct


@dataclass(frozen=True, slots=True)
class QuestionResult:
    """One answer beside the truth: ``correct`` None when not scored."""

    question_id: str
    type: str
    prompt: str
    answer: AnswerValue | None
    truth: AnswerValue | None
    correct: bool | None


@dataclass(frozen=True, slots=True)
class TypeScore:
    """The score of one question type over a session: ``correct`` of ``n`` scored answers."""

    type: str
    n: int
    correct: int

    @property
    def rate(self) -> float:
        return self.correct / self.n if self.n else 0.0


#: The reason a practice trial carries when the trainee asked to feel its case again: it shows
#: the truth while it runs, and it counts in no score or export.
AGAIN_REASON: Final = "feel it again (practice: the truth shown)"


def case_of(design: ExperimentDesign, combination: int) -> CaseSpec | None:
    """The case a trial presents (its combination indexes the case list), if a case set."""
    cases = design.spec.cases
    return cases[combination] if 0 <= combination < len(cases) else None


def results(
    design: ExperimentDesign, combination: int, answers: Mapping[str, AnswerValue | None]
) -> list[QuestionResult]:
    """Each question of the trial with its answer, the case's truth and whether it is right."""
    case = case_of(design, combination)
    found: list[QuestionResult] = []
    for question in design.spec.questions:
        truth = None if case is None else truth_of(case, question)
        answer = answers.get(question.id)
        found.append(
            QuestionResult(
                question.id, question.type, question.prompt, answer, truth,
                is_correct(question, truth, answer),
            )
        )
    return found


def score(
    design: ExperimentDesign, answered: Iterable[tuple[int, Mapping[str, AnswerValue | None]]]
) -> list[TypeScore]:
    """Per question type (in :data:`QUESTION_TYPES` order), the scored answers and how many
    are right, over ``answered`` = (combination, answers) of each answered trial."""
    totals: dict[str, list[int]] = {}
    for combination, answers in answered:
        for result in results(design, combination, answers):
            if result.correct is None:
                continue
            tally = totals.setdefault(result.type, [0, 0])
            tally[0] += 1
            tally[1] += int(result.correct)
    return [TypeScore(t, *totals[t]) for t in QUESTION_TYPES if t in totals]


def feedback_allowed(mode: Mode) -> bool:
    """The truth may be shown after each case (practice only)."""
    return mode == "practice"


def score_allowed(mode: Mode, completed: bool) -> bool:
    """The score may be shown: an exam that is complete, or practice."""
    return mode == "practice" or (mode == "exam" and completed)


def with_mode(design: ExperimentDesign, mode: str | None) -> ExperimentDesign:
    """The design a session is created with: its file's mode, or ``mode`` (a case set only).

    Raises:
        InvalidInput: field ``mode``.
    """
    if mode is None or mode == design.spec.session_mode:
        return design
    if not design.spec.cases or mode not in CASE_MODES:
        accepted = ", ".join(CASE_MODES) if design.spec.cases else "none (not a case set)"
        raise InvalidInput(
            "mode",
            f"experiment {design.name} cannot run in mode {mode!r}",
            f"{accepted}, or leave it out for the file's mode ({design.spec.session_mode})",
        )
    spec = design.spec.model_copy(update={"mode": mode})
    return replace(design, spec=spec)

