"""The questions a trial asks, and the checking of their answers (issue 13, training mode).

An experiment file declares its questions as ``[[questions]]`` tables (see
``docs/experiments.md``); a file without any asks today's single rating on its scale
(:data:`RATING_QUESTION`). Each question has an ``id``, a ``prompt`` and a ``type``:

* ``rating``: a number on the experiment's ``[scale]`` (the paper's 1–3 by 0.05);
* ``choice``: one of the labelled ``options`` (e.g. the symptom);
* ``ordinal_grade``: one of the ``options`` in grade order (e.g. MAS ``0, 1, 1+, 2, 3, 4``);
* ``range``: an interval ``[lo, hi]`` of knee angle [rad] with ``min ≤ lo ≤ hi ≤ max``, where
  ``min`` / ``max`` default to the device's joint range and must lie inside it;
* ``direction``: ``flexion``, ``extension`` or ``both``;
* ``text``: an optional free note (never scored).

:func:`check_answers` validates one trial's submission against its questions; every refusal
is an :class:`~backend.study.errors.InvalidInput` naming the field (``answers.<id>``) and what
it accepts. Pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Final, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.model.components.base import RE35_LIMITS
from backend.study.errors import InvalidInput, RatingRejected
from backend.study.scale import RatingScale

QuestionType = Literal["rating", "choice", "ordinal_grade", "range", "direction", "text"]
#: Every question type, in the order the docs list them.
QUESTION_TYPES: Final = ("rating", "choice", "ordinal_grade", "range", "direction", "text")
#: The options of a ``direction`` question, fixed.
DIRECTIONS: Final = ("flexion", "extension", "both")
#: The device's safe joint range [rad] (``profiles/re35_dummy.toml``): a ``range`` question's
#: default bounds and the interval they must lie in.
JOINT_MIN: Final = RE35_LIMITS.joint_min
JOINT_MAX: Final = RE35_LIMITS.joint_max
#: A range answer is correct when each end is within this of the truth's, unless the question
#: sets its own ``tolerance`` [rad] (0.2 rad ≈ 11°).
RANGE_TOLERANCE: Final = 0.2
#: At most this many characters in a ``text`` answer.
MAX_NOTE: Final = 2000
_ID = r"^[a-z][a-z0-9_]{0,31}$"

#: A JSON-able answer value: a number, a label, a note or ``[lo, hi]`` [rad].
AnswerValue = float | str | list[float]


class QuestionSpec(BaseModel):
    """One question of an experiment file (a ``[[questions]]`` table)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str = Field(pattern=_ID, description="unique within the file, e.g. symptom")
    prompt: str = Field(min_length=1, max_length=300, description="what the screen asks")
    type: QuestionType
    options: tuple[str, ...] = Field(
        default=(),
        description="choice and ordinal_grade: the labels (grade order for ordinal_grade); "
        "not given for other types (direction's are flexion, extension, both)",
    )
    min: float | None = Field(default=None, description="range: lowest angle offered [rad]")
    max: float | None = Field(default=None, description="range: highest angle offered [rad]")
    tolerance: float | None = Field(
        default=None,
        gt=0,
        le=1.0,
        description="range: an answer is correct when each end is within this of the truth's "
        "[rad]; default 0.2",
    )
    required: bool | None = Field(
        default=None, description="must be answered; default true, false for text"
    )

    @model_validator(mode="after")
    def _consistent(self) -> QuestionSpec:
        labelled = self.type in ("choice", "ordinal_grade")
        if labelled:
            if len(self.options) < 2:
                raise ValueError(f"a {self.type} question needs at least two options")
            stripped = [o.strip() for o in self.options]
            if any(not o or "|" in o or len(o) > 80 for o in stripped):
                raise ValueError("options must be non-empty labels of at most 80 characters "
                                 "without '|'")
            if stripped != list(self.options):
                raise ValueError("options must not start or end with spaces")
            if len(set(self.options)) != len(self.options):
                raise ValueError(f"options must be distinct, got {list(self.options)}")
        elif self.options:
            raise ValueError(
                f"a {self.type} question takes no options (only choice and ordinal_grade do)"
            )
        if self.type == "range":
            lo, hi = self.angle_bounds
            if not (math.isfinite(lo) and math.isfinite(hi)) or not (
                JOINT_MIN <= lo < hi <= JOINT_MAX
            ):
                raise ValueError(
                    f"min ({lo}) and max ({hi}) must satisfy {JOINT_MIN} ≤ min < max ≤ "
                    f"{JOINT_MAX} rad (the device's joint range)"
                )
        elif self.min is not None or self.max is not None or self.tolerance is not None:
            raise ValueError("min, max and tolerance are for range questions only")
        if self.type == "text" and self.required:
            raise ValueError("a text question is an optional note; leave out required")
        return self

    @property
    def is_required(self) -> bool:
        return self.type != "text" if self.required is None else self.required

    @property
    def angle_bounds(self) -> tuple[float, float]:
        """A range question's ``(min, max)`` [rad], the joint range unless given."""
        return (
            JOINT_MIN if self.min is None else self.min,
            JOINT_MAX if self.max is None else self.max,
        )

    @property
    def range_tolerance(self) -> float:
        """A range answer's allowed error at each end [rad]."""
        return RANGE_TOLERANCE if self.tolerance is None else self.tolerance

    @property
    def levels(self) -> tuple[str, ...]:
        """The labels an answer may take (choice, ordinal_grade, direction); empty otherwise."""
        return DIRECTIONS if self.type == "direction" else self.options


#: The question of an experiment without ``[[questions]]``: today's single rating.
RATING_QUESTION: Final = QuestionSpec(
    id="rating", prompt="How similar was it to crepitus?", type="rating"
)


def unique_ids(questions: Sequence[QuestionSpec]) -> None:
    """Raises ValueError when two questions share an id."""
    ids = [q.id for q in questions]
    repeated = sorted({i for i in ids if ids.count(i) > 1})
    if repeated:
        raise ValueError(f"question id(s) {', '.join(repeated)} are used twice; ids are unique")


def effective(questions: Sequence[QuestionSpec]) -> tuple[QuestionSpec, ...]:
    """The questions a trial asks: the declared ones, or the single rating."""
    return tuple(questions) or (RATING_QUESTION,)


def _refuse(question: QuestionSpec, message: str, accepted: str) -> InvalidInput:
    return InvalidInput(f"answers.{question.id}", message, accepted)


def accepted(question: QuestionSpec, scale: RatingScale) -> str:
    """What a question accepts, for messages and the screen."""
    if question.type == "rating":
        return scale.describe()
    if question.type == "range":
        lo, hi = question.angle_bounds
        return f"[lo, hi] in rad with {lo} ≤ lo ≤ hi ≤ {hi}"
    if question.type == "text":
        return f"a note of at most {MAX_NOTE} characters"
    return "one of " + ", ".join(repr(label) for label in question.levels)


def check_answer(question: QuestionSpec, value: object, scale: RatingScale) -> AnswerValue:
    """One answer, checked and normalised (a rating on the grid, a stripped note, a range as
    two floats).

    Raises:
        InvalidInput: naming ``answers.<id>``.
    """
    what = accepted(question, scale)
    if question.type == "rating":
        try:
            return scale.validate(value)
        except RatingRejected as error:
            raise _refuse(question, str(error), what) from None
    if question.type == "range":
        if (
            not isinstance(value, list | tuple)
            or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        ):
            raise _refuse(question, f"must be two numbers [lo, hi], got {value!r}", what)
        lo, hi = float(value[0]), float(value[1])
        low, high = question.angle_bounds
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise _refuse(question, f"lo and hi must be finite, got [{lo}, {hi}]", what)
        if lo > hi:
            raise _refuse(question, f"lo ({lo}) is greater than hi ({hi})", what)
        if lo < low or hi > high:
            raise _refuse(
                question, f"[{lo}, {hi}] is outside the joint range [{low}, {high}] rad", what
            )
        return [lo, hi]
    if not isinstance(value, str):
        raise _refuse(question, f"must be a text, got {value!r}", what)
    if question.type == "text":
        if len(value) > MAX_NOTE:
            raise _refuse(question, f"the note is {len(value)} characters", what)
        return value.strip()
    if value not in question.levels:
        raise _refuse(question, f"{value!r} is not an option", what)
    return value


def check_answers(
    questions: Sequence[QuestionSpec], answers: Mapping[str, object], scale: RatingScale
) -> dict[str, AnswerValue]:
    """A trial's submission, checked: every key a question the trial asks, every required one
    answered; returns the normalised answers by question id (an empty note is left out).

    Raises:
        InvalidInput: ``answers.<id>`` for an unknown question or a bad answer; ``answers``
            for a missing required one.
    """
    asked = {q.id: q for q in questions}
    for key in answers:
        if key not in asked:
            raise InvalidInput(
                f"answers.{key}",
                f"the trial does not ask a question {key!r}",
                "the question ids " + ", ".join(asked),
            )
    checked: dict[str, AnswerValue] = {}
    for question in questions:
        if question.id not in answers or answers[question.id] is None:
            if question.is_required:
                raise InvalidInput(
                    "answers",
                    f"question {question.id!r} ({question.type}) is not answered",
                    f"an answer to each of {', '.join(q.id for q in questions if q.is_required)}",
                )
            continue
        value = check_answer(question, answers[question.id], scale)
        if value != "":
            checked[question.id] = value
    return checked


def truth_label(value: AnswerValue | None) -> str:
    """A truth or answer as the answers CSV writes it: a label, a number, ``lo|hi`` [rad]."""
    if value is None:
        return ""
    if isinstance(value, list):
        return "|".join(repr(float(v)) for v in value)
    return str(value)


def is_correct(
    question: QuestionSpec, truth: AnswerValue | None, answer: AnswerValue | None
) -> bool | None:
    """Whether ``answer`` matches the case's ``truth``; None when not scored (no truth, a
    rating or a note); a blank answer to a question with a truth is wrong. A range is correct
    when each end is within the question's tolerance of the truth's."""
    if truth is None or question.type in ("rating", "text"):
        return None
    if answer is None:
        return False  # the case has a truth and the trainee left the question blank
    if question.type == "range":
        assert isinstance(truth, list) and isinstance(answer, list)
        tolerance = question.range_tolerance
        return all(abs(a - t) <= tolerance + 1e-12 for a, t in zip(answer, truth, strict=True))
    return answer == truth
