"""The training part of the participant's state (issue 13), from the session's design, view and
stored answers. The truth goes in only where :mod:`backend.study.scoring` allows it: practice
feedback after a case, an exam's score once the session is complete, never for grading.
"""

from __future__ import annotations

from backend.api.training_models import ParticipantTraining, QuestionOut, ResultOut, ScoreOut
from backend.store.answers import AnswerRow
from backend.store.service import SessionService
from backend.study.design import ExperimentDesign
from backend.study.questions import AnswerValue, QuestionSpec
from backend.study.scoring import feedback_allowed, results, score, score_allowed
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


def _values(rows: dict[str, AnswerRow]) -> dict[str, AnswerValue | None]:
    return {question_id: row.value for question_id, row in rows.items()}


def participant_training(
    view: SessionView, design: ExperimentDesign, answers: dict[str, dict[str, AnswerRow]]
) -> ParticipantTraining | None:
    """None for an experiment without questions (today's rating screen)."""
    if not design.spec.questions:
        return None
    mode = design.spec.session_mode
    counted = {t.trial_id: t for t in view.trials if t.status is TrialStatus.RATED}
    answered = [(trial_id, rows) for trial_id, rows in answers.items() if trial_id in counted]
    last = max(answered, key=lambda item: min(r.answer_id for r in item[1].values()), default=None)
    feedback = None
    number = None
    if last is not None and feedback_allowed(mode):
        trial = counted[last[0]]
        number = trial.overall_index
        feedback = [
            ResultOut(
                question_id=r.question_id, type=r.type, prompt=r.prompt, answer=r.answer,
                truth=r.truth, correct=r.correct,
            )
            for r in results(design, trial.combination, _values(last[1]))
        ]
    scores = None
    if score_allowed(mode, view.state is SessionState.COMPLETED):
        scores = [
            ScoreOut(type=s.type, n=s.n, correct=s.correct, rate=s.rate)
            for s in score(
                design, ((counted[tid].combination, _values(rows)) for tid, rows in answered)
            )
        ]
    return ParticipantTraining(
        mode=mode,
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
