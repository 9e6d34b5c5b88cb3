"""Answers to a trial's questions (training mode, issue 13): SQL and the submit action.

A submission carries the answers to every question the trial asks; it is checked against the
session's stored design (:func:`backend.study.questions.check_answers`) and written as one row
per (trial, question) in the same transaction that moves the trial to ``rated``, with the audit
entry (:class:`~backend.store.acting.Act`). The same guarantees as a rating: the caller's
method returns only after the COMMIT; a retry with the same idempotency key and the same answers
returns the original receipt; the key with anything else is a conflict that does not say what
the key was used for; a trial is answered once.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime

from backend.store import repository
from backend.store.acting import Act
from backend.study.errors import IdempotencyConflict, InvalidInput, InvalidTransition
from backend.study.questions import AnswerValue, check_answers, effective
from backend.study.scoring import AGAIN_REASON
from backend.study.states import Action, SessionState, TrialStatus
from backend.study.transitions import TrialFacts, decide


@dataclass(frozen=True, slots=True)
class AnswerRow:
    """One stored answer; ``value`` None for an optional question left blank."""

    answer_id: int
    session_id: str
    trial_id: str
    question_id: str
    value: AnswerValue | None
    idempotency_key: str
    actor: str
    recorded_at: str
    answer_seconds: float | None


@dataclass(frozen=True, slots=True)
class AnswersReceipt:
    """Proof that a trial's answers are committed. ``replayed`` for a retried submission."""

    session_id: str
    trial_id: str
    answers: dict[str, AnswerValue]
    idempotency_key: str
    recorded_at: str
    replayed: bool
    session_state: SessionState


def _row(row: sqlite3.Row) -> AnswerRow:
    return AnswerRow(
        answer_id=int(row["answer_id"]),
        session_id=row["session_id"],
        trial_id=row["trial_id"],
        question_id=row["question_id"],
        value=json.loads(row["value_json"]),
        idempotency_key=row["idempotency_key"],
        actor=row["actor"],
        recorded_at=row["recorded_at"],
        answer_seconds=None if row["answer_seconds"] is None else float(row["answer_seconds"]),
    )


def by_key(connection: sqlite3.Connection, key: str) -> list[AnswerRow]:
    rows = connection.execute(
        "SELECT * FROM answers WHERE idempotency_key = ? ORDER BY answer_id", (key,)
    )
    return [_row(row) for row in rows]


def of_session(connection: sqlite3.Connection, session_id: str) -> list[AnswerRow]:
    """The session's answers, in commit order."""
    rows = connection.execute(
        "SELECT * FROM answers WHERE session_id = ? ORDER BY answer_id", (session_id,)
    )
    return [_row(row) for row in rows]


def by_trial(
    connection: sqlite3.Connection, session_id: str
) -> dict[str, dict[str, AnswerRow]]:
    """The session's answers by trial id, then question id."""
    found: dict[str, dict[str, AnswerRow]] = {}
    for answer in of_session(connection, session_id):
        found.setdefault(answer.trial_id, {})[answer.question_id] = answer
    return found


def _seconds_since(ended_at: str | None, now: str) -> float | None:
    if ended_at is None:
        return None
    spent = (
        datetime.fromisoformat(now.replace("Z", "+00:00"))
        - datetime.fromisoformat(ended_at.replace("Z", "+00:00"))
    ).total_seconds()
    return max(0.0, spent)


def submit(act: Act, trial_id: str, given: Mapping[str, object], key: str) -> AnswersReceipt:
    """Store the answers of the trial awaiting them, or replay a retried submission.

    Raises:
        InvalidTransition: the experiment asks no questions (it takes ratings), or the trial
            does not await answers. InvalidInput: naming ``answers.<id>``.
            IdempotencyConflict: the key was used for another submission.
    """
    connection, session_id = act.connection, act.session.session_id
    questions = act.design.spec.questions
    if not questions:
        raise InvalidTransition(
            f"session {session_id} asks for a rating, not answers; submit it to "
            "/api/participant/ratings"
        )
    previous = by_key(connection, key)
    if previous:
        return _replay(act, previous, trial_id, given)
    trial = repository.trial(connection, session_id, trial_id)
    awaiting = repository.open_trial(connection, session_id)
    outcome = decide(
        Action.SUBMIT_ANSWERS,
        act.facts(awaiting=None if awaiting is None else awaiting.trial_id),
        TrialFacts(trial.trial_id, trial.status),
        others_pending=act.others_pending(trial.trial_id),
    )
    answers = check_answers(effective(questions), given, act.design.scale)
    now = act.now()
    seconds = _seconds_since(trial.ended_at, now)
    connection.executemany(
        "INSERT INTO answers (session_id, trial_id, question_id, value_json, idempotency_key,"
        " actor, recorded_at, answer_seconds) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
        [
            (session_id, trial_id, q.id, json.dumps(answers.get(q.id)), key, act.actor, now,
             seconds)
            for q in questions
        ],
    )
    act.apply(Action.SUBMIT_ANSWERS, outcome, trial_id, extra={"answers": dict(answers)})
    return AnswersReceipt(session_id, trial_id, answers, key, now, False, outcome.state)


def _replay(
    act: Act, previous: list[AnswerRow], trial_id: str, given: Mapping[str, object]
) -> AnswersReceipt:
    first = previous[0]
    stored = {a.question_id: a.value for a in previous if a.value is not None}
    try:
        same = check_answers(effective(act.design.spec.questions), given, act.design.scale)
    except InvalidInput:
        same = None
    if (first.session_id, first.trial_id) != (act.session.session_id, trial_id) or same != stored:
        raise IdempotencyConflict(
            f"idempotency key {first.idempotency_key!r} was already used for a different "
            "answers submission; use a new key for each new submission (a retry must repeat "
            "the trial and the answers exactly)"
        )
    return AnswersReceipt(
        first.session_id, trial_id, stored, first.idempotency_key, first.recorded_at, True,
        act.session.state,
    )


def require_rating(act: Act) -> None:
    """Raises InvalidTransition when the session's experiment asks questions (answers, not a
    rating, end its trials)."""
    if act.design.spec.questions:
        raise InvalidTransition(
            f"session {act.session.session_id} asks questions "
            f"({', '.join(q.id for q in act.design.spec.questions)}), not a single rating; "
            "submit the answers to /api/participant/answers"
        )


def again(act: Act, trial_id: str) -> str:
    """Queue the case of an answered practice trial to be felt again, next, with its truth
    shown (:data:`~backend.study.scoring.AGAIN_REASON`); returns the new trial's id.

    Raises:
        InvalidTransition: not a practice session, the trial is not answered, the session is
            not between cases, or the case is queued again already.
    """
    connection, session_id = act.connection, act.session.session_id
    if act.design.spec.session_mode != "practice":
        raise InvalidTransition(
            f"session {session_id} is {act.design.spec.session_mode}: a case can be felt again "
            "only in practice"
        )
    trial = repository.trial(connection, session_id, trial_id)
    if trial.status is not TrialStatus.RATED or not by_trial(connection, session_id).get(trial_id):
        raise InvalidTransition(
            f"trial {trial_id} is {trial.status.value}; only an answered case can be felt again"
        )
    if act.session.state is not SessionState.READY:
        raise InvalidTransition(
            f"session {session_id} is {act.session.state.value}; a case can be felt again only "
            "between cases (ready)"
        )
    if any(a.status is TrialStatus.PENDING for a in repository.attempts_of(connection, trial_id)):
        raise InvalidTransition(f"the case of trial {trial_id} is queued to be felt again already")
    new_id = repository.queue_attempt(connection, trial, "next")
    repository.set_trial(connection, new_id, TrialStatus.PENDING, reason=AGAIN_REASON)
    act.audit("feel_again", {}, {"queued_next": new_id}, trial_id=trial_id, detail=AGAIN_REASON)
    return new_id
