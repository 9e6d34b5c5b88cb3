"""API bodies of training mode (issue 13): questions, answers, feedback and the exam score.

Blinding is structural as for parameters: :class:`ParticipantTraining` has a field for the
truth (``feedback``) and one for the score, and :mod:`backend.api.training_views` fills them
only when the session's mode allows (:mod:`backend.study.scoring`).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

#: An answer: a number (rating), a label or note (choice, ordinal_grade, direction, text), or
#: ``[lo, hi]`` knee angle [rad] (range); null for an optional question left blank.
AnswerJson = float | str | list[float] | None


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid")


class QuestionOut(_Out):
    """One question as the participant's screen renders it."""

    id: str
    prompt: str
    type: Literal["rating", "choice", "ordinal_grade", "range", "direction", "text"]
    options: list[str] = Field(description="choice, ordinal_grade, direction: the labels")
    required: bool
    min: float | None = Field(description="range: lowest angle offered [rad]")
    max: float | None = Field(description="range: highest angle offered [rad]")


class ResultOut(_Out):
    """One answer beside the case's truth (practice feedback)."""

    question_id: str
    type: str
    prompt: str
    answer: AnswerJson
    truth: AnswerJson
    correct: bool | None


class ScoreOut(_Out):
    """The score of one question type: ``correct`` of ``n`` scored answers."""

    type: str
    n: int
    correct: int
    rate: float


class ParticipantTraining(_Out):
    """The training part of the participant's screen: the questions; in practice the last
    answered case's feedback; the score where the mode allows it (an exam: once complete)."""

    mode: Literal["practice", "exam", "grading", "rating"]
    questions: list[QuestionOut]
    answered_trial_id: str | None = Field(
        description="The trial whose answers the server committed last."
    )
    feedback: list[ResultOut] | None = Field(
        description="Practice only: the last answered case's truth and right/wrong."
    )
    feedback_trial_number: int | None
    score: list[ScoreOut] | None = Field(
        description="Per question type; an exam's only once the session is complete."
    )
    can_feel_again: bool = Field(
        description="Practice, between cases: the last answered case may be felt again."
    )
    again_truth: list[ResultOut] | None = Field(
        description="Practice: the truth of the case being felt again (the current trial)."
    )


class AnswersIn(BaseModel):
    """A trial's answers, by question id. Strict: no coercion."""

    model_config = ConfigDict(extra="forbid", strict=True)

    trial_id: Annotated[str, StringConstraints(min_length=1, max_length=100)]
    answers: dict[Annotated[str, StringConstraints(min_length=1, max_length=64)], AnswerJson] = (
        Field(max_length=50)
    )
    idempotency_key: Annotated[str, StringConstraints(min_length=8, max_length=128)]


class AgainIn(BaseModel):
    """Feel an answered practice case again (its truth shown)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    trial_id: Annotated[str, StringConstraints(min_length=1, max_length=100)]


class AgainAck(_Out):
    """The case is queued next, as trial ``trial_id``."""

    trial_id: str


class AnswersAck(_Out):
    """Sent only after the answers are committed."""

    trial_id: str
    answers: dict[str, AnswerJson]
    saved: Literal[True]
    duplicate: bool


class ProportionOut(_Out):
    """``correct`` of ``n`` with the 95 % Wilson interval; null rate / interval when n = 0."""

    n: int
    correct: int
    rate: float | None
    ci95_low: float | None
    ci95_high: float | None


class TruthAccuracyOut(ProportionOut):
    question: str
    truth: str


class ConfusionOut(_Out):
    """Rows the truth, columns the answer, in ``levels`` order."""

    question: str
    levels: list[str]
    matrix: list[list[int]]


class KappaOut(_Out):
    question: str
    n: int
    linear: float | None
    quadratic: float | None
    skipped_reason: str | None


class CurvePointOut(_Out):
    session_index: int
    n: int
    correct: int
    rate: float


class TraineeOut(_Out):
    """One trainee (a pseudonymous code) over all their practice and exam sessions."""

    participant: str
    sessions: int
    accuracy: ProportionOut
    per_truth: list[TruthAccuracyOut]
    confusion: list[ConfusionOut]
    weighted_kappa: list[KappaOut]
    seconds_per_case: float | None = Field(
        description="Median time from a case's end to the commit of its answers [s]."
    )
    curve: list[CurvePointOut]


class ConfusedCaseOut(_Out):
    """How often a case's question is answered wrongly across the class."""

    case: str
    question: str
    truth: str
    n: int
    wrong: int
    wrong_rate: float
    most_given_wrong: str | None


class TraineesOut(_Out):
    """The instructor's Trainees page: per trainee, and the class's most confused cases."""

    n_answers: int
    trainees: list[TraineeOut]
    cases: list[ConfusedCaseOut]
