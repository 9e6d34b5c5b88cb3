"""The training part of the participant's state (issue 13), from the session's design, view and
stored answers. The truth goes in only where :mod:`backend.study.scoring` allows it: practice
feedback after a case, an exam's score once the session is complete, never for grading.
"""

from __future__ import annotations

from dataclasses import replace

from backend.api.training_models import ParticipantTraining, QuestionOut, ResultOut, ScoreOut
from backend.store.answers import AnswerRow
from backend.store.service import SessionService
from backend.study.design import ExperimentDesign
from backend.study.questions import AnswerValue, QuestionSpec
from backend.study.scoring import (
    AGAIN_REASON,
    QuestionResult,
    feedback_allowed,
    results,
    score,
    score_allowed,
)
from backend.study.snapshots import SessionView
from backend.study.states import SessionState, TrialStatus


def question_out(question: QuestionSpec) -> QuestionOut:
    bounds = question.angle_bounds if question.type == "range" else (None, None)
    return QuestionOut(
        id=question.id,
        prompt=question.prompt,
        type=question.type,
        options=list(question.levels),
        required=question.is_required,
        min=bounds[0],
        max=bounds[1],
    )


def _result(result: QuestionResult) -> ResultOut:
    return ResultOut(
        question_id=result.question_id, type=result.type, prompt=result.prompt,
        answer=result.answer, truth=result.truth, correct=result.correct,
    )


def _values(rows: dict[str, AnswerRow]) -> dict[str, AnswerValue | None]:
    return {question_id: row.value for question_id, row in rows.items()}


def participant_training(
    view: SessionView, design: ExperimentDesign, answers: dict[str, dict[str, AnswerRow]]
) -> ParticipantTraining | None:
    """None for an experiment without questions (today's rating screen)."""
    if not design.spec.questions:
        return None
    mode = design.spec.session_mode
    rated = {t.trial_id: t for t in view.trials if t.status is TrialStatus.RATED}
    counted = {k: t for k, t in rated.items() if t.reason != AGAIN_REASON}
    answered = [(trial_id, rows) for trial_id, rows in answers.items() if trial_id in counted]
    last = max(
        ((tid, rows) for tid, rows in answers.items() if tid in rated),
        key=lambda item: min(r.answer_id for r in item[1].values()),
        default=None,
    )
    feedback = None
    number = None
    if last is not None and feedback_allowed(mode):
        trial = rated[last[0]]
        number = trial.overall_index
        feedback = [_result(r) for r in results(design, trial.combination, _values(last[1]))]
    scores = None
    if score_allowed(mode, view.state is SessionState.COMPLETED):
        scores = [
            ScoreOut(type=s.type, n=s.n, correct=s.correct, rate=s.rate)
            for s in score(
                design, ((counted[tid].combination, _values(rows)) for tid, rows in answered)
            )
        ]
    current = view.current_trial
    again_truth = None
    if (
        feedback_allowed(mode)
        and current is not None
        and current.reason == AGAIN_REASON
        and current.status in (TrialStatus.RUNNING, TrialStatus.AWAITING_RATING)
    ):
        again_truth = [
            _result(replace(r, correct=None))  # the truth alone: nothing is answered yet
            for r in results(design, current.combination, {})
        ]
    return ParticipantTraining(
        mode=mode,
        can_feel_again=bool(
            feedback_allowed(mode) and last is not None and view.state is SessionState.READY
            and not any(t.repeat_of == last[0] and t.status is TrialStatus.PENDING
                        for t in view.trials)
        ),
        again_truth=again_truth,
        questions=[question_out(q) for q in design.spec.questions],
        answered_trial_id=None if last is None else last[0],
        feedback=feedback,
        feedback_trial_number=number,
        score=scores,
    )


def training_state(service: SessionService, view: SessionView) -> ParticipantTraining | None:
    """The training part of ``view``'s participant state, read from the service."""
    design = service.design_of(view.session_id)
    if not design.spec.questions:
        return None
    return participant_training(view, design, service.session_answers(view.session_id))
